//! `orrery bench`: time per frame of every stage over hierarchy shapes and
//! sizes, beside the copy rooflines; a table, JSON and a log–log plot.

use std::{path::PathBuf, process::ExitCode};

use anyhow::Context as _;

use super::{
    Failure,
    common::{Drawing, finish_gpu, open_gpu, usage},
};
use crate::gpu::ContextDesc;

/// Time every stage per frame over hierarchy shapes and sizes, with
/// rooflines (a CPU copy and a GPU copy kernel of the same bytes).
#[derive(clap::Args)]
pub struct Args {
    /// Node counts, e.g. 1k,10k,100k,1M.
    #[arg(long, default_value = "1k,10k,100k,1M")]
    sizes: String,
    /// Hierarchy shapes.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "crowd,chain,wide,random"
    )]
    /// (`skinned`: Fox placements, with the skinning stages.)
    shapes: Vec<crate::bench::Shape>,
    /// Measured frames per figure, at least 1 (the median is reported; on
    /// a noisy machine fewer than ~25 let the CPU figures stray).
    #[arg(long, default_value_t = 25)]
    frames: usize,
    /// Also write the results as JSON.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Also draw time per frame against nodes (log–log, one panel per
    /// shape, one line per stage) as PNG.
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
    /// Also time the samplers on the same clips with compressed keys
    /// (smallest-three rotations, half-float translations): stages
    /// `gpu_sample_compressed` and `cpu_sample_compressed_1t`.
    #[arg(long)]
    compress_keys: bool,
}

pub fn exec(desc: &ContextDesc, drawing: Drawing, args: Args) -> Result<ExitCode, Failure> {
    let sizes = crate::bench::parse_sizes(&args.sizes).map_err(usage)?;
    if args.frames == 0 {
        return Err(usage(
            "--frames must be at least 1 (each figure is the median of that many frames)".into(),
        ));
    }
    if drawing.color_by_error {
        return Err(usage("bench does not draw the error heat map".into()));
    }
    let opts = crate::bench::Options {
        frames: args.frames,
        draw_size: (640, 360),
        compress_keys: args.compress_keys,
        msaa: drawing.msaa.unwrap_or(4),
        impostors_below: drawing.impostors_below,
        lod_error: drawing.lod_error,
        skinning: drawing.skinning,
    };
    bench(
        desc,
        &args.shapes,
        &sizes,
        &opts,
        args.json.as_deref(),
        args.plot.as_deref(),
    )?;
    Ok(ExitCode::SUCCESS)
}

fn bench(
    desc: &ContextDesc,
    shapes: &[crate::bench::Shape],
    sizes: &[usize],
    opts: &crate::bench::Options,
    json: Option<&std::path::Path>,
    plot: Option<&std::path::Path>,
) -> Result<(), Failure> {
    use crate::bench;
    let ctx = open_gpu(desc)?;
    let (frames, draw_size) = (opts.frames, opts.draw_size);
    let bar = indicatif::ProgressBar::new((shapes.len() * sizes.len()) as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.set_prefix("bench");
    let (mut results, mut keys) = (Vec::new(), Vec::new());
    let mut outcome = Ok(());
    'all: for &shape in shapes {
        for &n in sizes {
            bar.set_message(format!("{shape:?} {n}"));
            match bench::measure(&ctx, Some(desc), shape, n, opts) {
                Ok((m, k)) => {
                    if let (Some(k), Some(first)) = (k, m.first()) {
                        keys.push((shape, first.nodes, k));
                    }
                    results.extend(m)
                }
                Err(e) => {
                    outcome = Err(e);
                    break 'all;
                }
            }
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let report = bench::BenchReport {
        device: ctx.info.to_string(),
        cpu: bench::cpu_name(),
        threads: rayon::current_num_threads(),
        cpu_simd: format!(
            "sampler {:?}, propagation {:?}",
            crate::bind::Lanes::best(),
            crate::cpu::Kernel::best()
        ),
        frames,
        draw_size: [draw_size.0, draw_size.1],
        draw_samples: ctx.info.samples(opts.msaa),
        impostors_below: opts.impostors_below,
        lod_error: opts.lod_error,
        skinning: opts.skinning.name().into(),
        results,
        keys,
    };
    finish_gpu(ctx)?;
    outcome.map_err(|e| match e {
        bench::BenchError::Scene(s) => Failure::from(s),
        bench::BenchError::Gpu(g) => Failure::from(g),
    })?;
    print_bench(&report);
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&report).context("serialising the bench report")?;
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, text)
            .and_then(|_| std::fs::rename(&tmp, path))
            .with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = plot {
        crate::plot::plot(&report, path).context("drawing the bench plot")?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// Prints the table of a bench report.
pub fn print_bench(r: &crate::bench::BenchReport) {
    println!("device: {}", r.device);
    println!(
        "cpu: {} ({} threads; {}); median of {} frames; draw at {}×{}, {}× MSAA, impostors below {} px, LOD error {} px, {} skinning",
        r.cpu,
        r.threads,
        r.cpu_simd,
        r.frames,
        r.draw_size[0],
        r.draw_size[1],
        r.draw_samples,
        r.impostors_below,
        r.lod_error,
        r.skinning
    );
    let stages = crate::bench::STAGES;
    print!("{:<7} {:>9}", "shape", "nodes");
    for s in stages {
        print!(" {:>16}", s);
    }
    println!(" {:>9} {:>9} {:>9}", "gpu/copy", "cpu/copy", "gpu/cpu");
    println!("{:<7} {:>9}  each stage: ns/node (ms/frame)", "", "");
    let mut keys: Vec<(crate::bench::Shape, usize)> =
        r.results.iter().map(|m| (m.shape, m.nodes)).collect();
    keys.dedup();
    for (shape, nodes) in keys {
        let get = |stage: &str| {
            r.results
                .iter()
                .find(|m| m.shape == shape && m.nodes == nodes && m.stage == stage)
        };
        print!("{:<7} {:>9}", format!("{shape:?}").to_lowercase(), nodes);
        for s in stages {
            match get(s) {
                Some(m) => print!(" {:>7.1} ({:>6.2})", m.ns_per_node, m.ms_per_frame),
                None => print!(" {:>16}", "—"),
            }
        }
        let ratio = |a: &str, b: &str| match (get(a), get(b)) {
            (Some(x), Some(y)) if y.ms_per_frame > 0.0 => {
                format!("{:.2}", x.ms_per_frame / y.ms_per_frame)
            }
            _ => "—".into(),
        };
        println!(
            " {:>9} {:>9} {:>9}",
            ratio("gpu_propagate", "gpu_copy"),
            ratio("cpu_propagate_1t", "cpu_copy_1t"),
            ratio("gpu_propagate", "cpu_propagate_1t")
        );
        // Sampling beside the copies, where the shape is animated.
        if get("gpu_sample").is_some() || get("cpu_sample_1t").is_some() {
            let fused = match (get("gpu_sample"), get("gpu_propagate"), get("gpu_copy")) {
                (Some(s), Some(p), Some(c)) if c.ms_per_frame > 0.0 => {
                    format!("{:.2}", (s.ms_per_frame + p.ms_per_frame) / c.ms_per_frame)
                }
                _ => "—".into(),
            };
            let stages: Vec<String> = crate::bench::SAMPLE_STAGES
                .iter()
                .filter_map(|s| get(s))
                .map(|m| {
                    // Characters: the time per placement beside per node.
                    let each = match (shape, m.placements) {
                        (crate::bench::Shape::Skinned | crate::bench::Shape::Morph, p) if p > 0 => {
                            format!(", {:.3} µs/placement", m.ms_per_frame * 1e3 / p as f64)
                        }
                        _ => String::new(),
                    };
                    format!(
                        "{} {:.1} ns/node ({:.2} ms{each})",
                        m.stage, m.ns_per_node, m.ms_per_frame
                    )
                })
                .collect();
            println!(
                "{:<7} {:>9}  {}; gpu_sample/gpu_copy {}, (gpu_sample+gpu_propagate)/gpu_copy {fused}, cpu_sample_1t/cpu_copy_1t {}, cpu_sample_mt/1t {}",
                "",
                "",
                stages.join(", "),
                ratio("gpu_sample", "gpu_copy"),
                ratio("cpu_sample_1t", "cpu_copy_1t"),
                ratio("cpu_sample_mt", "cpu_sample_1t")
            );
        }
        // What the draw drew.
        if let Some(d) = get("gpu_draw").and_then(|m| m.drawn) {
            print_drawn(shape, &d);
            if let (Some(a), Some(b)) = (get("gpu_draw"), get(crate::bench::DRAW_IN_SHADER)) {
                print_skin_drawn(&d, a.ms_per_frame, b.ms_per_frame);
            }
        }
        // Blended layers beside one clip.
        if get("gpu_blend").is_some() {
            println!(
                "{:<7} {:>9}  {} blended layers: gpu_blend {}, gpu_blend/gpu_sample {}, cpu_blend_1t {}, cpu_blend_1t/cpu_sample_1t {}",
                "",
                "",
                crate::bench::BLEND_LAYERS,
                get("gpu_blend").map_or("—".into(), |m| format!("{:.2} ms", m.ms_per_frame)),
                ratio("gpu_blend", "gpu_sample"),
                get("cpu_blend_1t").map_or("—".into(), |m| format!("{:.2} ms", m.ms_per_frame)),
                ratio("cpu_blend_1t", "cpu_sample_1t")
            );
        }
        // Compressed keys beside the keys as authored.
        if let Some((_, _, k)) = r.keys.iter().find(|k| k.0 == shape && k.1 == nodes) {
            let (bytes, full) = k.bytes_per_key();
            println!(
                "{:<7} {:>9}  compressed keys ({} of {} channels): {bytes:.1} bytes a key against {full:.1}; gpu_sample_compressed/gpu_sample {}, cpu_sample_compressed_1t/cpu_sample_1t {}",
                "",
                "",
                k.compressed,
                k.channels,
                ratio("gpu_sample_compressed", "gpu_sample"),
                ratio("cpu_sample_compressed_1t", "cpu_sample_1t")
            );
        }
        // The skinned shape's stages, per joint or per vertex.
        let skin: Vec<String> = crate::bench::SKIN_STAGES
            .iter()
            .filter_map(|s| get(s))
            .filter_map(|m| {
                m.per_item.map(|(item, ns)| {
                    format!("{} {ns:.1} ns/{item} ({:.2} ms)", m.stage, m.ms_per_frame)
                })
            })
            .collect();
        if !skin.is_empty() {
            println!(
                "{:<7} {:>9}  {}; vertices/copy {}, cpu/copy {}{}",
                "",
                "",
                skin.join(", "),
                ratio("gpu_skin_vertices", "gpu_skin_copy"),
                ratio("cpu_skin_1t", "cpu_skin_copy_1t"),
                if get("gpu_morph").is_some() {
                    format!(", gpu_morph/copy {}", ratio("gpu_morph", "gpu_morph_copy"))
                } else {
                    String::new()
                }
            );
        }
    }
}

/// The skin-drawn pass's vertices, and `gpu_draw` (`drawn` ms) against
/// the same frames with every drawn vertex blended in the vertex shader.
fn print_skin_drawn(d: &crate::bench::DrawnCounts, drawn: f64, in_shader: f64) {
    println!(
        "{:<7} {:>9}  skin-drawn pass: {} distinct vertices skinned once; gpu_draw {drawn:.2} ms, {} (every drawn vertex blended in the vertex shader, frames interleaved) {in_shader:.2} ms: {:.2}",
        "",
        "",
        d.skin_drawn,
        crate::bench::DRAW_IN_SHADER,
        drawn / in_shader
    );
}

/// A `gpu_draw` frame's placements by class, and its triangles.
fn print_drawn(shape: crate::bench::Shape, d: &crate::bench::DrawnCounts) {
    let culled = d.meshes.saturating_sub(d.full + d.simplified + d.impostors);
    let impostor_error = if shape == crate::bench::Shape::Skinned {
        "; skinned meshes have no impostors"
    } else {
        ""
    };
    println!(
        "{:<7} {:>9}  drawn: {} in full, {} simplified, {} impostors, {culled} culled of {} placements; {} triangles, {} vertices{impostor_error}",
        "", "", d.full, d.simplified, d.impostors, d.meshes, d.triangles, d.vertices
    );
}

//! The `orrery` command line. Errors become exit statuses here:
//! 0 success, 1 over tolerance (`validate`), 2 bad input, 3 no usable
//! Vulkan device or another failure of the machine.

use std::{
    io::{BufWriter, Write},
    path::PathBuf,
    process::ExitCode,
    time::Instant,
};

use anyhow::Context as _;
use clap::{Parser, Subcommand, ValueEnum};
use orrery::{
    anim::{Clip, Wrap, bind::Binding},
    camera::Camera,
    compare, cpu,
    flat::{self, Flat},
    gpu::{self, Context, ContextDesc, GpuError, plan::Step},
    output::{self, DumpFormat, Worlds},
    scene::{self, LoadOptions, Scene, SceneError, builtin},
};

#[derive(Parser)]
#[command(
    name = "orrery",
    version,
    after_long_help = orrery::view::CONTROLS,
    about = "Scene-graph transforms composed by Vulkan compute shaders, checked against a CPU reference",
    long_about = "Scene-graph transforms composed by Vulkan compute shaders, checked against a CPU \
                  reference.\n\nWith no command, opens a window on the default embedded scene \
                  (builtin:crowd, 1,024 walkers) when there is a display, else renders it headless to \
                  orrery-default.png and prints a summary.\n\nSCENE is a .gltf, .glb \
                  or .ron file, or builtin:NAME (crowd, solar_system, robot_arm, dag_demo).\n\nExit status: \
                  0 success, 1 over tolerance, 2 bad input, 3 no usable Vulkan device or other failure."
)]
struct Cli {
    /// Enable the Khronos validation layer (also ORRERY_VALIDATION=1).
    #[arg(long, global = true)]
    validation: bool,
    /// Use the first Vulkan device whose name contains this text.
    #[arg(long, global = true, value_name = "SUBSTRING")]
    device: Option<String>,
    /// Number of walkers of the crowd scene (builtin:crowd, the default).
    #[arg(long, global = true, value_name = "N")]
    crowd: Option<u64>,
    /// Place the loaded scene N times on a grid, each at its own clip time.
    #[arg(long, global = true, value_name = "N")]
    instances: Option<u64>,
    /// MSAA samples for drawing: 1, 2, 4 or 8 (default 4; 1 in a window on
    /// a CPU implementation such as lavapipe, where 4× costs more than half
    /// the frame rate). The device's largest supported count not above N is
    /// used. Under MSAA, impostors are shaded once per sample where the
    /// device can, so their edges are antialiased too.
    #[arg(long, global = true, value_name = "N", value_parser = parse_msaa)]
    msaa: Option<u32>,
    /// Draw a built-in shape as a ray-cast impostor (one quad, exact
    /// surface) where it covers fewer than PX pixels of radius; 0 draws
    /// every placement's triangles.
    #[arg(long, global = true, value_name = "PX", default_value_t = orrery::gpu::render::IMPOSTOR_BELOW_PIXELS, value_parser = parse_pixels)]
    impostors_below: f32,
    #[command(subcommand)]
    command: Option<Command>,
}

/// Which clip plays, and when.
#[derive(clap::Args, Debug, Clone)]
struct AnimArgs {
    /// Animation to play: index, name, or `none` for the rest pose
    /// (default: the first animation, if any).
    #[arg(long, value_name = "N|NAME|none")]
    animation: Option<String>,
    /// Global time in seconds.
    #[arg(long, default_value_t = 0.0, value_name = "T")]
    time: f64,
    /// How clip time wraps past its duration (default: the clip's own, loop for glTF).
    #[arg(long, value_enum)]
    wrap: Option<Wrap>,
}

#[derive(Subcommand)]
enum Command {
    /// Nodes, placements, depth, nodes per level, meshes, animations.
    Info {
        scene: String,
        /// glTF scene index (default: the file's default scene).
        #[arg(long = "scene", value_name = "N")]
        scene_index: Option<usize>,
    },
    /// World transform of every flattened node.
    Dump {
        scene: String,
        #[arg(long, value_enum, default_value = "gpu")]
        backend: Backend,
        /// glTF scene index (default: the file's default scene).
        #[arg(long = "scene", value_name = "N")]
        scene_index: Option<usize>,
        #[arg(long, value_enum, default_value = "json")]
        format: DumpFormat,
        #[command(flatten)]
        anim: AnimArgs,
    },
    /// Open a window and play the scene, with a trackball camera
    /// (default scene: builtin:crowd).
    #[command(after_help = orrery::view::CONTROLS)]
    View {
        scene: Option<String>,
        /// glTF scene index (default: the file's default scene).
        #[arg(long = "scene", value_name = "N")]
        scene_index: Option<usize>,
        /// Animation to play: index, name, or `none`.
        #[arg(long, value_name = "N|NAME|none")]
        animation: Option<String>,
        #[arg(long, value_enum)]
        wrap: Option<Wrap>,
        #[arg(long, value_enum, default_value = "fifo")]
        present_mode: orrery::gpu::present::PresentMode,
        #[arg(long, value_enum, default_value = "seed")]
        trackball: orrery::camera::TrackballMode,
        /// Window size.
        #[arg(long, default_value = "1280x720", value_name = "WxH")]
        size: String,
        /// Close the window after this many seconds.
        #[arg(long, value_name = "SECONDS")]
        quit_after: Option<f64>,
    },
    /// Time every stage per frame over hierarchy shapes and sizes, with
    /// rooflines (a CPU copy and a GPU copy kernel of the same bytes).
    Bench {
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
        shapes: Vec<orrery::bench::Shape>,
        /// Measured frames per figure (the median is reported; on a noisy
        /// machine fewer than ~25 let the CPU figures stray).
        #[arg(long, default_value_t = 25)]
        frames: usize,
        /// Also write the results as JSON.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
        /// Also draw time per frame against nodes (log–log, one panel per
        /// shape, one line per stage) as PNG.
        #[arg(long, value_name = "FILE.png")]
        plot: Option<PathBuf>,
    },
    /// Render one frame offscreen to a PNG.
    Render {
        scene: String,
        /// Output PNG (written atomically).
        #[arg(short, long, value_name = "FILE.png")]
        output: PathBuf,
        /// Image size.
        #[arg(long, default_value = "1280x720", value_name = "WxH")]
        size: String,
        /// glTF scene index (default: the file's default scene).
        #[arg(long = "scene", value_name = "N")]
        scene_index: Option<usize>,
        #[command(flatten)]
        anim: AnimArgs,
        /// Camera: `eye=X,Y,Z;target=X,Y,Z[;up=X,Y,Z]` or
        /// `quat=X,Y,Z,W;distance=D[;target=X,Y,Z]` (default: fit the scene).
        #[arg(long, value_name = "SPEC")]
        camera: Option<String>,
    },
    /// GPU and f32 CPU against the f64 reference, per level.
    Validate {
        scene: String,
        /// glTF scene index (default: the file's default scene).
        #[arg(long = "scene", value_name = "N")]
        scene_index: Option<usize>,
        /// Multiplies every derived tolerance (see ARCHITECTURE.md).
        #[arg(long, default_value_t = 1.0, value_name = "X")]
        tolerance_scale: f64,
        /// Print the report as JSON instead of a table.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        anim: AnimArgs,
        /// Check every frame of a range instead of one time: `A..B` (B
        /// excluded) or `A..=B`, frame numbers at --fps.
        #[arg(long, value_name = "A..B")]
        frames: Option<String>,
        /// Frames per second for --frames.
        #[arg(long, default_value_t = 30.0, value_name = "F")]
        fps: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Backend {
    /// Vulkan compute (f32).
    Gpu,
    /// CPU, the GPU's f32 formula.
    Cpu,
    /// CPU f64 reference.
    F64,
}

/// A failed command and the exit status it maps to.
struct Failure {
    status: u8,
    error: anyhow::Error,
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Failure {
        let error = e.into();
        let status = if error.downcast_ref::<SceneError>().is_some() {
            2
        } else if let Some(orrery::render::RenderError::Gpu(g)) =
            error.downcast_ref::<orrery::render::RenderError>()
        {
            if matches!(g, GpuError::TooLarge { .. }) {
                2
            } else {
                3
            }
        } else if let Some(g) = error.downcast_ref::<GpuError>() {
            if matches!(g, GpuError::TooLarge { .. }) {
                2
            } else {
                3
            }
        } else {
            3
        };
        Failure { status, error }
    }
}

fn main() -> ExitCode {
    orrery::gpu::keep_freed_memory();
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn"))
        .format_timestamp(None)
        .init();
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(f) => {
            eprintln!("error: {:#}", f.error);
            ExitCode::from(f.status)
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode, Failure> {
    let desc = ContextDesc::from_env(cli.validation, cli.device.clone());
    for (flag, v) in [("--crowd", cli.crowd), ("--instances", cli.instances)] {
        if v == Some(0) {
            return Err(usage(format!("{flag} must be at least 1")));
        }
    }
    let _ = SCENE_EDITS.set((cli.crowd, cli.instances));
    let drawing = cli.drawing();
    match cli.command {
        None => {
            let scene = edit_scene(builtin::load(builtin::default_name())?)?;
            let has_display = ["DISPLAY", "WAYLAND_DISPLAY"]
                .iter()
                .any(|v| std::env::var_os(v).is_some_and(|x| !x.is_empty()));
            if has_display {
                return view(
                    &desc,
                    &scene,
                    None,
                    None,
                    Default::default(),
                    Default::default(),
                    (1280, 720),
                    None,
                    drawing,
                );
            }
            let anim = AnimArgs {
                animation: None,
                time: 2.0,
                wrap: None,
            };
            let output = PathBuf::from("orrery-default.png");
            println!(
                "orrery: no display (DISPLAY / WAYLAND_DISPLAY unset): rendering {}{} headless",
                builtin::PREFIX,
                builtin::default_name()
            );
            let setup = Setup::new(&scene, &anim)?;
            render(
                &desc,
                &setup,
                &output,
                (1280, 720),
                anim.time,
                None,
                drawing,
            )?;
            println!(
                "open a window with `orrery view` where there is a display; `orrery --help` lists the commands"
            );
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::View {
            scene,
            scene_index,
            animation,
            wrap,
            present_mode,
            trackball,
            size,
            quit_after,
        }) => {
            let size = parse_size(&size)?;
            let scene = match scene {
                Some(s) => load(&s, scene_index)?,
                None => edit_scene(builtin::load(builtin::default_name())?)?,
            };
            view(
                &desc,
                &scene,
                animation.as_deref(),
                wrap,
                present_mode,
                trackball,
                size,
                quit_after,
                drawing,
            )
        }
        Some(Command::Info { scene, scene_index }) => {
            let scene = load(&scene, scene_index)?;
            info(&scene)?;
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Dump {
            scene,
            backend,
            scene_index,
            format,
            anim,
        }) => {
            let scene = load(&scene, scene_index)?;
            dump(&desc, &scene, backend, format, &anim)?;
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Bench {
            sizes,
            shapes,
            frames,
            json,
            plot,
        }) => {
            let sizes = orrery::bench::parse_sizes(&sizes).map_err(usage)?;
            bench(
                &desc,
                &shapes,
                &sizes,
                frames.max(1),
                json.as_deref(),
                plot.as_deref(),
            )?;
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Render {
            scene,
            output,
            size,
            scene_index,
            anim,
            camera,
        }) => {
            let size = parse_size(&size)?;
            let camera = camera
                .as_deref()
                .map(Camera::parse)
                .transpose()
                .map_err(usage)?;
            let scene = load(&scene, scene_index)?;
            let setup = Setup::new(&scene, &anim)?;
            render(&desc, &setup, &output, size, anim.time, camera, drawing)?;
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Validate {
            scene,
            scene_index,
            tolerance_scale,
            json,
            anim,
            frames,
            fps,
        }) => {
            if !(tolerance_scale.is_finite() && tolerance_scale > 0.0) {
                return Err(usage(format!(
                    "--tolerance-scale must be a positive number, not {tolerance_scale}"
                )));
            }
            let times = frame_times(frames.as_deref(), fps, anim.time)?;
            let scene = load(&scene, scene_index)?;
            validate(&desc, &scene, tolerance_scale, json, &anim, &times)
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn view(
    desc: &ContextDesc,
    scene: &Scene,
    animation: Option<&str>,
    wrap: Option<Wrap>,
    present_mode: orrery::gpu::present::PresentMode,
    trackball: orrery::camera::TrackballMode,
    size: (u32, u32),
    quit_after: Option<f64>,
    drawing: Drawing,
) -> Result<ExitCode, Failure> {
    let clip = choose_clip(scene, animation)?;
    let flat = flat::flatten(scene);
    let options = orrery::view::ViewOptions {
        present_mode,
        trackball,
        size,
        animation: clip,
        wrap,
        quit_after,
        samples: drawing.msaa,
        impostors_below: drawing.impostors_below,
    };
    let summary = orrery::view::run(scene, &flat, desc.clone(), options)?;
    println!(
        "closed after {} frames in {:.1} s ({:.1} fps) on {}",
        summary.frames,
        summary.seconds,
        summary.frames as f64 / summary.seconds.max(1e-9),
        summary.device
    );
    if let Some(t) = summary.last_times {
        println!(
            "GPU per frame: animate {:.3} ms, propagate {:.3} ms, draw {:.3} ms",
            t.sample_ms, t.propagate_ms, t.draw_ms
        );
    }
    let b = summary.backdrop;
    if b.frames() > 0 {
        let times = |n: u64| match n {
            1 => "once".to_string(),
            n => format!("{n} times"),
        };
        let frames = |n: u64| match n {
            1 => "1 frame".to_string(),
            n => format!("{n} frames"),
        };
        println!(
            "backdrop (clear colour and ground grid): copied into {} of {}, rendered {} when the view came to rest; grid drawn in the pass in {} (the view moving)",
            b.started,
            frames(b.frames()),
            times(b.rendered),
            frames(b.bypassed)
        );
    }
    if summary.validation_loaded {
        eprintln!("validation: {} errors", summary.validation_errors);
        if summary.validation_errors > 0 {
            return Err(anyhow::anyhow!(
                "the validation layer reported {} errors",
                summary.validation_errors
            )
            .into());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn parse_size(s: &str) -> Result<(u32, u32), Failure> {
    let bad = || {
        usage(format!(
            "--size {s:?}: expected WxH, e.g. 1280x720, each 1..=16384"
        ))
    };
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if !(1..=16384).contains(&w) || !(1..=16384).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// Renders one frame of `setup` at `time` to `output` and prints a summary.
fn render(
    desc: &ContextDesc,
    setup: &Setup,
    output: &std::path::Path,
    size: (u32, u32),
    time: f64,
    camera: Option<Camera>,
    drawing: Drawing,
) -> Result<(), Failure> {
    let worlds = cpu::propagate_f64(&setup.flat.parent, &setup.locals_f64(time));
    let bounds = orrery::render::scene_bounds(setup.scene, &setup.flat, &worlds);
    let camera = camera.unwrap_or_else(|| {
        let mut c = Camera::new();
        if let Some((lo, hi)) = bounds {
            c.fit_view(lo, hi, size.0 as f64 / size.1 as f64);
        }
        c
    });
    let ctx = open_gpu(desc)?;
    let binding = setup.anim.as_ref().map(|(b, _)| b);
    let clock = Instant::now();
    let shot = orrery::render::Shot {
        camera: &camera,
        bounds,
        size,
        time,
        samples: drawing
            .msaa
            .unwrap_or_else(|| ctx.info.default_samples(false)),
        impostors_below: drawing.impostors_below,
    };
    let result = orrery::render::render_png(&ctx, setup.scene, &setup.flat, binding, &shot, output);
    let wall = clock.elapsed().as_secs_f64();
    finish_gpu(ctx)?;
    let r = result?;
    println!(
        "wrote {} ({}×{}, {}× MSAA)",
        r.path.display(),
        r.width,
        r.height,
        r.samples
    );
    println!(
        "scene: {} — {} nodes, {} mesh instances, {} triangles; {} at t = {time} s",
        setup.scene.file.display(),
        setup.flat.len(),
        r.instances,
        r.triangles,
        setup.describe()
    );
    println!(
        "drawn: {} placements in full, {} as ray-cast impostors (under {} px in radius), {} culled (outside the view or under {} px); {} triangles",
        r.drawn.full,
        r.drawn.impostors,
        drawing.impostors_below,
        r.instances - r.drawn.full - r.drawn.impostors,
        orrery::gpu::render::HIDDEN_BELOW_PIXELS,
        r.drawn.triangles
    );
    let e = camera.eye();
    println!(
        "camera: eye ({:.3}, {:.3}, {:.3}), target ({:.3}, {:.3}, {:.3}), distance {:.3}",
        e.x, e.y, e.z, camera.target.x, camera.target.y, camera.target.z, camera.distance
    );
    match (r.gpu_propagate_ms, r.gpu_draw_ms) {
        (Some(p), Some(d)) => println!(
            "GPU: animate {}, propagate {p:.3} ms, draw {d:.3} ms; {:.1} ms wall for set-up, frame and readback",
            r.gpu_sample_ms
                .map(|s| format!("{s:.3} ms"))
                .unwrap_or_else(|| "—".into()),
            wall * 1e3
        ),
        _ => println!(
            "time: {:.1} ms wall for set-up, frame and readback (no GPU timestamps)",
            wall * 1e3
        ),
    }
    Ok(())
}

fn bench(
    desc: &ContextDesc,
    shapes: &[orrery::bench::Shape],
    sizes: &[usize],
    frames: usize,
    json: Option<&std::path::Path>,
    plot: Option<&std::path::Path>,
) -> Result<(), Failure> {
    use orrery::bench;
    let ctx = open_gpu(desc)?;
    let draw_size = (640u32, 360u32);
    let bar = indicatif::ProgressBar::new((shapes.len() * sizes.len()) as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.set_prefix("bench");
    let mut results = Vec::new();
    let mut outcome = Ok(());
    'all: for &shape in shapes {
        for &n in sizes {
            bar.set_message(format!("{shape:?} {n}"));
            match bench::measure(&ctx, Some(desc), shape, n, frames, draw_size) {
                Ok(m) => results.extend(m),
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
        frames,
        draw_size: [draw_size.0, draw_size.1],
        draw_samples: ctx.info.samples(4),
        results,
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
        orrery::plot::plot(&report, path).context("drawing the bench plot")?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn print_bench(r: &orrery::bench::BenchReport) {
    println!("device: {}", r.device);
    println!(
        "cpu: {} ({} threads); median of {} frames; draw at {}×{}, {}× MSAA",
        r.cpu, r.threads, r.frames, r.draw_size[0], r.draw_size[1], r.draw_samples
    );
    let stages = orrery::bench::STAGES;
    print!("{:<7} {:>9}", "shape", "nodes");
    for s in stages {
        print!(" {:>16}", s);
    }
    println!(" {:>9} {:>9} {:>9}", "gpu/copy", "cpu/copy", "gpu/cpu");
    println!("{:<7} {:>9}  each stage: ns/node (ms/frame)", "", "");
    let mut keys: Vec<(orrery::bench::Shape, usize)> =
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
    }
}

/// The drawing options every drawing command shares.
#[derive(Debug, Clone, Copy)]
struct Drawing {
    msaa: Option<u32>,
    impostors_below: f32,
}

impl Cli {
    fn drawing(&self) -> Drawing {
        Drawing {
            msaa: self.msaa,
            impostors_below: self.impostors_below,
        }
    }
}

fn parse_pixels(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "expected a number of pixels, 0 or more (such as 8), not `{s}`"
        )),
    }
}

fn parse_msaa(s: &str) -> Result<u32, String> {
    match s.parse::<u32>() {
        Ok(n @ (1 | 2 | 4 | 8)) => Ok(n),
        _ => Err(format!("{s:?} is not 1, 2, 4 or 8")),
    }
}

/// A bad command-line value: exit status 2.
fn usage(message: String) -> Failure {
    Failure {
        status: 2,
        error: anyhow::anyhow!(message),
    }
}

/// The frame times of `--frames A..B --fps F`, or the single `--time`.
fn frame_times(frames: Option<&str>, fps: f64, time: f64) -> Result<Vec<f64>, Failure> {
    if !time.is_finite() {
        return Err(usage(format!(
            "--time must be a finite number of seconds, not {time}"
        )));
    }
    let Some(spec) = frames else {
        return Ok(vec![time]);
    };
    if !(fps.is_finite() && fps > 0.0) {
        return Err(usage(format!("--fps must be a positive number, not {fps}")));
    }
    let bad = || {
        usage(format!(
            "--frames {spec:?}: expected A..B or A..=B with whole frame numbers"
        ))
    };
    let (a, b, inclusive) = match spec.split_once("..=") {
        Some((a, b)) => (a, b, true),
        None => {
            let (a, b) = spec.split_once("..").ok_or_else(bad)?;
            (a, b, false)
        }
    };
    let a: i64 = a.trim().parse().map_err(|_| bad())?;
    let b: i64 = b.trim().parse().map_err(|_| bad())?;
    let end = if inclusive { b + 1 } else { b };
    if end <= a {
        return Err(usage(format!("--frames {spec:?} is empty")));
    }
    const MAX_FRAMES: i64 = 1_000_000;
    if end - a > MAX_FRAMES {
        return Err(usage(format!(
            "--frames {spec:?} has {} frames; at most {MAX_FRAMES}",
            end - a
        )));
    }
    Ok((a..end).map(|f| f as f64 / fps).collect())
}

/// The clip `--animation` asks for (default: the first, if any).
fn choose_clip(scene: &Scene, arg: Option<&str>) -> Result<Option<usize>, Failure> {
    let n = scene.clips.len();
    match arg {
        None => Ok((n > 0).then_some(0)),
        Some("none") => Ok(None),
        Some(a) => {
            if let Ok(i) = a.parse::<usize>() {
                return if i < n {
                    Ok(Some(i))
                } else {
                    Err(usage(format!(
                        "--animation {i} is out of range: {} has {n} animations",
                        scene.file.display()
                    )))
                };
            }
            scene
                .clips
                .iter()
                .position(|c| c.name.as_deref() == Some(a))
                .map(Some)
                .ok_or_else(|| {
                    let names: Vec<String> = scene
                        .clips
                        .iter()
                        .enumerate()
                        .map(|(i, c)| format!("{i}: {}", c.name.as_deref().unwrap_or("(unnamed)")))
                        .collect();
                    usage(format!(
                        "--animation {a:?}: {} has no animation of that name (animations: {})",
                        scene.file.display(),
                        if names.is_empty() {
                            "none".into()
                        } else {
                            names.join(", ")
                        }
                    ))
                })
        }
    }
}

/// A flattened scene with its bound clip, if any.
struct Setup<'a> {
    scene: &'a Scene,
    flat: Flat,
    rest32: Vec<orrery::math::Affine32>,
    anim: Option<(Binding, &'a Clip)>,
}

impl<'a> Setup<'a> {
    fn new(scene: &'a Scene, args: &AnimArgs) -> Result<Setup<'a>, Failure> {
        let flat = flat::flatten(scene);
        let rest32 = cpu::locals_f32(&flat.local);
        let anim = match choose_clip(scene, args.animation.as_deref())? {
            Some(i) => {
                let clip = &scene.clips[i];
                let (binding, warnings) =
                    Binding::new(scene, &flat, i, args.wrap.unwrap_or(clip.wrap))?;
                for w in warnings {
                    eprintln!("warning: {w}");
                }
                Some((binding, clip))
            }
            None => None,
        };
        Ok(Setup {
            scene,
            flat,
            rest32,
            anim,
        })
    }

    fn locals_f64(&self, t: f64) -> Vec<glam::DAffine3> {
        match &self.anim {
            Some((b, clip)) => b.locals_f64(clip, &self.flat, t),
            None => self.flat.local.clone(),
        }
    }

    fn locals_f32(&self, t: f64) -> Vec<orrery::math::Affine32> {
        match &self.anim {
            Some((b, _)) => b.locals_f32(&self.rest32, t as f32),
            None => self.rest32.clone(),
        }
    }

    fn describe(&self) -> String {
        match &self.anim {
            Some((b, clip)) => format!(
                "animation {} {:?} ({:.3} s, wrap {:?}, {} animated slots)",
                b.clip,
                clip.name.as_deref().unwrap_or("(unnamed)"),
                b.duration,
                b.wrap,
                b.slots.len()
            ),
            None => "rest pose".into(),
        }
    }
}

/// `--crowd` and `--instances`, applied to every scene a command loads.
static SCENE_EDITS: std::sync::OnceLock<(Option<u64>, Option<u64>)> = std::sync::OnceLock::new();

fn load(arg: &str, scene_index: Option<usize>) -> Result<Scene, SceneError> {
    let scene = match arg.strip_prefix(builtin::PREFIX) {
        Some(name) => builtin::load(name)?,
        None => scene::load(&PathBuf::from(arg), &LoadOptions { scene: scene_index })?,
    };
    report_warnings(&scene);
    edit_scene(scene)
}

fn edit_scene(mut scene: Scene) -> Result<Scene, SceneError> {
    let (crowd, instances) = SCENE_EDITS.get().copied().unwrap_or_default();
    if let Some(n) = crowd {
        scene = scene.with_crowd(n)?;
    }
    if let Some(n) = instances {
        // Space the copies by the scene's rest-pose size.
        let f = flat::flatten(&scene);
        let w = cpu::propagate_f64(&f.parent, &f.local);
        let spacing = orrery::render::scene_bounds(&scene, &f, &w)
            .map(|(lo, hi)| {
                let d = hi - lo;
                d.x.max(d.z).max(1e-3) * 1.25
            })
            .unwrap_or(1.0);
        let phases = scene.clips.iter().map(|c| c.duration).fold(0.0, f64::max);
        scene = scene.instanced(n, spacing, phases)?;
    }
    Ok(scene)
}

fn report_warnings(scene: &Scene) {
    const SHOWN: usize = 10;
    for w in scene.warnings.iter().take(SHOWN) {
        eprintln!("warning: {w}");
    }
    if scene.warnings.len() > SHOWN {
        eprintln!(
            "warning: … and {} more warnings",
            scene.warnings.len() - SHOWN
        );
    }
}

fn open_gpu(desc: &ContextDesc) -> Result<Context, GpuError> {
    let ctx = Context::new(desc)?;
    eprintln!("device: {}", ctx.info);
    Ok(ctx)
}

/// Fails when the validation layer reported errors during the command.
fn finish_gpu(ctx: Context) -> Result<(), Failure> {
    let watch = ctx.validation_watch();
    drop(ctx);
    let report = watch.report();
    if report.layer_loaded {
        eprintln!(
            "validation: {} errors, {} warnings",
            report.errors, report.warnings
        );
        if report.errors > 0 {
            return Err(anyhow::anyhow!(
                "the validation layer reported {} errors; first: {}",
                report.errors,
                report.messages.first().map(String::as_str).unwrap_or("")
            )
            .into());
        }
    }
    Ok(())
}

fn info(scene: &Scene) -> anyhow::Result<()> {
    let flat = flat::flatten(scene);
    let mut out = std::io::stdout().lock();
    writeln!(out, "scene: {}", scene.file.display())?;
    if let Some((i, n)) = scene.scene_index {
        writeln!(out, "glTF scene: {i} of {n} (0-based)")?;
    }
    writeln!(out, "source nodes: {}", scene.nodes.len())?;
    writeln!(out, "roots: {}", scene.roots.len())?;
    writeln!(
        out,
        "placements (instances + grid cells): {}",
        flat.placements
    )?;
    writeln!(out, "flattened nodes: {}", flat.len())?;
    writeln!(out, "depth (levels): {}", flat.levels())?;
    let widths: Vec<usize> = (0..flat.levels())
        .map(|l| flat.level_range(l).len())
        .collect();
    writeln!(out, "nodes per level: {}", summarize_widths(&widths))?;
    let bytes_per_node = 4 + 2 * std::mem::size_of::<orrery::math::Affine32>();
    // Device memory: per-slot arrays, the first clip's packed keys and
    // animated-slot records, the instance lists and the shared meshes.
    let hierarchy = bytes_per_node * flat.len();
    let (anim_slots, key_bytes) = match (!scene.clips.is_empty())
        .then(|| Binding::new(scene, &flat, 0, scene.clips[0].wrap))
        .and_then(Result::ok)
    {
        Some((b, _)) => (
            b.slots.len() * std::mem::size_of::<orrery::anim::bind::AnimSlot>(),
            b.channels.len() * 16
                + b.times.len() * 4
                + b.values.len() * 16
                + b.rest.len() * 48
                + b.placements.len() * 8,
        ),
        None => (0, 0),
    };
    let (instances, mesh_bytes) = orrery::gpu::render::device_bytes(scene, &flat);
    let total = hierarchy + anim_slots + key_bytes + instances + mesh_bytes;
    writeln!(
        out,
        "GPU memory: {:.1} bytes/node in all ({bytes_per_node} for parent 4 + local 48 + world 48, \
         {:.1} for animation records, {:.1} for mesh placement lists: source and visible); \
         {total} bytes in total, of which {key_bytes} of clip keys, rest poses and placement \
         clocks, {mesh_bytes} of meshes (with batch copies)",
        total as f64 / flat.len().max(1) as f64,
        anim_slots as f64 / flat.len().max(1) as f64,
        instances as f64 / flat.len().max(1) as f64,
    )?;
    let mesh_refs = scene.nodes.iter().filter(|n| n.mesh.is_some()).count();
    writeln!(
        out,
        "meshes: {} (referenced by {mesh_refs} source nodes)",
        scene.meshes.len()
    )?;
    for (i, m) in scene.meshes.iter().enumerate() {
        let tris: usize = m.primitives.iter().map(|p| p.indices.len() / 3).sum();
        writeln!(
            out,
            "  mesh {i}: {} — {} primitives, {tris} triangles",
            m.name.as_deref().unwrap_or("(unnamed)"),
            m.primitives.len()
        )?;
    }
    writeln!(out, "animations: {}", scene.clips.len())?;
    for (i, c) in scene.clips.iter().enumerate() {
        let interps: Vec<&str> = c.interpolations().iter().map(|i| i.name()).collect();
        let keys: usize = c.channels.iter().map(|ch| ch.times.len()).sum();
        writeln!(
            out,
            "  animation {i}: {} — {:.3} s, {} channels, {keys} keys, {}, wrap {:?}",
            c.name.as_deref().unwrap_or("(unnamed)"),
            c.duration,
            c.channels.len(),
            if interps.is_empty() {
                "no keys".to_string()
            } else {
                interps.join(" + ")
            },
            c.wrap
        )?;
        for ch in &c.channels {
            if ch.path == orrery::anim::Path::Rotation
                && matches!(
                    ch.interpolation,
                    orrery::anim::Interpolation::Fitted | orrery::anim::Interpolation::Squad
                )
            {
                spline_report(&mut out, scene, ch)?;
            }
        }
    }
    Ok(())
}

/// For a SQUAD or FITTED rotation channel: on the same keys, the
/// angular-acceleration energy of piecewise slerp, squad and the fitted
/// spline, their continuity at the keys, and the fit time.
fn spline_report(
    out: &mut dyn Write,
    scene: &Scene,
    ch: &orrery::anim::Channel,
) -> anyhow::Result<()> {
    use orrery::anim::{Interpolation, Path, sample::f64s, spline};
    let keys: Vec<glam::DVec4> = (0..ch.times.len()).map(|k| ch.key_value(k)).collect();
    let times = &ch.times;
    if times.len() < 3 {
        return Ok(());
    }
    let squad = spline::squad_values(times, &keys);
    let fitted = match ch.interpolation {
        Interpolation::Fitted => ch.values.clone(),
        _ => spline::fit(times, &keys).values,
    };
    type Curve<'a> = Box<dyn Fn(f64) -> glam::DVec4 + 'a>;
    let curves: [(&str, Curve); 3] = [
        ("slerp", Box::new(|t| spline::slerp_curve(times, &keys, t))),
        (
            "squad",
            Box::new(|t| f64s::sample(times, &squad, Interpolation::Squad, Path::Rotation, t)),
        ),
        (
            "fitted",
            Box::new(|t| f64s::sample(times, &fitted, Interpolation::Fitted, Path::Rotation, t)),
        ),
    ];
    writeln!(
        out,
        "    {} rotation of {} ({} keys): ∫|angular acceleration|² dt, and the largest jumps at the keys",
        ch.interpolation.name(),
        scene.label(ch.node),
        times.len()
    )?;
    for (name, curve) in &curves {
        let m = spline::measure(times, &keys, curve.as_ref());
        writeln!(
            out,
            "      {name:<6} energy {:>12.4} rad²/s³   |Δω| {:.2e} rad/s   |Δα| {:>9.4} rad/s²   off-key {:.1e} rad",
            m.energy, m.max_velocity_jump, m.max_acceleration_jump, m.max_key_error
        )?;
    }
    if let Some(f) = &ch.fit {
        writeln!(
            out,
            "      fit: {:.2} ms, {} sweeps, covariant energy {:.4} → {:.4}",
            f.seconds * 1e3,
            f.sweeps,
            f.initial_energy,
            f.energy
        )?;
    }
    Ok(())
}

/// `1, 3, 9, … (1000 levels: min 1, max 9)` for long lists.
fn summarize_widths(widths: &[usize]) -> String {
    if widths.len() <= 24 {
        return widths
            .iter()
            .map(|w| w.to_string())
            .collect::<Vec<_>>()
            .join(", ");
    }
    let head: Vec<String> = widths[..12].iter().map(|w| w.to_string()).collect();
    format!(
        "{}, … ({} levels: min {}, max {}, last {})",
        head.join(", "),
        widths.len(),
        widths.iter().min().unwrap(),
        widths.iter().max().unwrap(),
        widths.last().unwrap()
    )
}

fn dump(
    desc: &ContextDesc,
    scene: &Scene,
    backend: Backend,
    format: DumpFormat,
    args: &AnimArgs,
) -> Result<(), Failure> {
    let setup = Setup::new(scene, args)?;
    let flat = &setup.flat;
    let t = args.time;
    let (name, worlds, ctx) = match backend {
        Backend::F64 => (
            "f64",
            Worlds::F64(cpu::propagate_f64(&flat.parent, &setup.locals_f64(t))),
            None,
        ),
        Backend::Cpu => (
            "cpu",
            Worlds::F32(cpu::propagate_f32(&flat.parent, &setup.locals_f32(t))),
            None,
        ),
        Backend::Gpu => {
            let ctx = open_gpu(desc)?;
            let anim = setup.anim.as_ref().map(|(b, _)| (b, t as f32));
            let run = gpu::propagate::propagate_once(
                &ctx,
                &flat.parent,
                &flat.level_offsets,
                &setup.rest32,
                anim,
            )?;
            ("gpu", Worlds::F32(run.worlds), Some(ctx))
        }
    };
    let stdout = std::io::stdout().lock();
    let mut out = BufWriter::new(stdout);
    output::write_dump(&mut out, format, name, scene, flat, &worlds)
        .and_then(|_| out.flush())
        .context("writing the dump to standard output")?;
    if let Some(ctx) = ctx {
        finish_gpu(ctx)?;
    }
    Ok(())
}

fn describe_steps(steps: &[Step]) -> String {
    let (mut levels, mut runs, mut columns, mut column_levels) = (0, 0, 0, 0);
    for s in steps {
        match s {
            Step::Level { .. } => levels += 1,
            Step::Run { .. } => runs += 1,
            Step::Columns { depth, .. } => {
                columns += 1;
                column_levels += depth;
            }
        }
    }
    format!(
        "{} dispatches: {levels} per-level, {runs} narrow-level runs, \
         {columns} of columns ({column_levels} levels, parent carried in registers)",
        steps.len()
    )
}

fn validate(
    desc: &ContextDesc,
    scene: &Scene,
    tolerance_scale: f64,
    json: bool,
    args: &AnimArgs,
    times: &[f64],
) -> Result<ExitCode, Failure> {
    let setup = Setup::new(scene, args)?;
    let flat = &setup.flat;
    let ctx = open_gpu(desc)?;
    let mut cpu_report = compare::Report::empty("cpu-f32");
    let mut gpu_report = compare::Report::empty("gpu");
    let mut timing = Timing::default();
    let progress = (times.len() > 1).then(|| {
        let bar = indicatif::ProgressBar::new(times.len() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix} [{bar:40}] {pos}/{len} frames, {eta} left",
            )
            .expect("a valid template")
            .progress_chars("=> "),
        );
        bar.set_prefix("validating");
        bar
    });
    let result = (|| -> Result<(), Failure> {
        let p = gpu::Propagator::new(&ctx, &flat.parent, &flat.level_offsets, &setup.rest32)?;
        let animator = setup
            .anim
            .as_ref()
            .map(|(b, _)| gpu::animate::Animator::new(&ctx, b, p.locals_buffer()))
            .transpose();
        let animator = match animator {
            Ok(a) => a,
            Err(e) => {
                p.destroy(&ctx);
                return Err(e.into());
            }
        };
        let mut frame = |t: f64| -> Result<(), Failure> {
            let clock = Instant::now();
            let locals64 = setup.locals_f64(t);
            let reference = cpu::propagate_f64(&flat.parent, &locals64);
            timing.f64_ms += clock.elapsed().as_secs_f64() * 1e3;
            let clock = Instant::now();
            let locals32 = setup.locals_f32(t);
            let cpu_worlds = cpu::propagate_f32(&flat.parent, &locals32);
            timing.f32_ms += clock.elapsed().as_secs_f64() * 1e3;
            let gt = p.run_frame(&ctx, animator.as_ref().map(|a| (a, t as f32)))?;
            timing.add_gpu(gt, setup.anim.is_some());
            let gpu_worlds = p.read_worlds(&ctx)?;
            let sampled = match &setup.anim {
                Some((b, clip)) => b.local_errors(clip, flat, t),
                None => Vec::new(),
            };
            let bounds = compare::error_bounds(&flat.parent, &locals64, &reference, &sampled);
            let c = compare::compare(
                "cpu-f32",
                &flat.level_offsets,
                &reference,
                &bounds,
                &cpu_worlds,
                tolerance_scale,
            );
            let g = compare::compare(
                "gpu",
                &flat.level_offsets,
                &reference,
                &bounds,
                &gpu_worlds,
                tolerance_scale,
            );
            cpu_report.merge(c, t);
            gpu_report.merge(g, t);
            if let Some(bar) = &progress {
                bar.inc(1);
            }
            Ok(())
        };
        let mut outcome = Ok(());
        for &t in times {
            outcome = frame(t);
            if outcome.is_err() {
                break;
            }
        }
        timing.steps = p.steps().to_vec();
        if let Some(a) = animator {
            a.destroy(&ctx);
        }
        p.destroy(&ctx);
        outcome
    })();
    if let Some(bar) = &progress {
        bar.finish_and_clear();
    }
    finish_gpu(ctx)?;
    result?;
    timing.frames = times.len();
    let pass = cpu_report.pass && gpu_report.pass;

    if json {
        let doc = serde_json::json!({
            "scene": scene.file.display().to_string(),
            "nodes": flat.len(),
            "levels": flat.levels(),
            "animation": setup.describe(),
            "frames": times.len(),
            "gpu_sample_ms_per_frame": timing.sample_ms.map(|ms| ms / times.len() as f64),
            "gpu_propagate_ms_per_frame": timing.propagate_ms.map(|ms| ms / times.len() as f64),
            "gpu_steps": timing.steps.len(),
            "reports": [cpu_report, gpu_report],
            "pass": pass,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&doc).context("serialising the report")?
        );
    } else {
        print_reports(&setup, &[&cpu_report, &gpu_report], &timing, times)?;
    }
    Ok(if pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Times summed over the validated frames.
#[derive(Default)]
struct Timing {
    frames: usize,
    f64_ms: f64,
    f32_ms: f64,
    sample_ms: Option<f64>,
    propagate_ms: Option<f64>,
    steps: Vec<Step>,
}

impl Timing {
    fn add_gpu(&mut self, t: gpu::propagate::FrameTiming, animated: bool) {
        if let Some(ns) = t.propagate_ns {
            *self.propagate_ms.get_or_insert(0.0) += ns / 1e6;
        }
        if let (Some(ns), true) = (t.sample_ns, animated) {
            *self.sample_ms.get_or_insert(0.0) += ns / 1e6;
        }
    }
}

fn print_reports(
    setup: &Setup,
    reports: &[&compare::Report],
    timing: &Timing,
    times: &[f64],
) -> anyhow::Result<()> {
    let (scene, flat) = (setup.scene, &setup.flat);
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "scene: {} — {} nodes in {} levels, extent {:.4}; {}",
        scene.file.display(),
        flat.len(),
        flat.levels(),
        reports[0].extent,
        setup.describe()
    )?;
    if times.len() == 1 {
        writeln!(out, "time: {} s", times[0])?;
    } else {
        writeln!(
            out,
            "frames: {} from {:.4} s to {:.4} s (per level: the worst over all frames)",
            times.len(),
            times[0],
            times[times.len() - 1]
        )?;
    }
    let per = |ms: f64| ms / timing.frames.max(1) as f64;
    let gpu = match timing.propagate_ms {
        Some(ms) => {
            let sample = timing
                .sample_ms
                .map(|s| format!("sample {:.3} ms + ", per(s)))
                .unwrap_or_default();
            format!("{sample}propagate {:.3} ms", per(ms))
        }
        None => "no timestamps".into(),
    };
    writeln!(
        out,
        "times per frame: CPU f64 {:.3} ms, CPU f32 {:.3} ms, GPU {gpu} ({})",
        per(timing.f64_ms),
        per(timing.f32_ms),
        describe_steps(&timing.steps)
    )?;
    writeln!(
        out,
        "tolerance: derived f32 error bound × {} (see ARCHITECTURE.md, \"Tolerances\")",
        reports[0].tolerance_scale
    )?;
    writeln!(
        out,
        "{:<13} {:>9} {:<8} {:>12} {:>12} {:>12} {:>12} {:>9}",
        "levels",
        "nodes",
        "backend",
        "pos err",
        "pos/extent",
        "rot err rad",
        "scale err",
        "err/tol"
    )?;
    // Long hierarchies are shown in at most 32 bands of levels (max over each band).
    let levels = flat.levels();
    let band = levels.div_ceil(32).max(1);
    for start in (0..levels).step_by(band) {
        let end = (start + band).min(levels);
        for r in reports {
            let ls = &r.levels[start..end];
            let max = |f: fn(&compare::LevelReport) -> f64| ls.iter().map(f).fold(0.0, f64::max);
            let name = if band == 1 {
                format!("{start}")
            } else {
                format!("{start}–{}", end - 1)
            };
            writeln!(
                out,
                "{:<13} {:>9} {:<8} {:>12.3e} {:>12.3e} {:>12.3e} {:>12.3e} {:>9.3}",
                name,
                ls.iter().map(|l| l.nodes).sum::<usize>(),
                r.backend,
                max(|l| l.max_position_error),
                max(|l| l.max_position_error_relative),
                max(|l| l.max_rotation_error_rad),
                max(|l| l.max_scale_error),
                max(|l| l.worst_ratio),
            )?;
        }
    }
    for r in reports {
        let verdict = if r.pass { "PASS" } else { "FAIL" };
        match r.worst_slot {
            Some(s) => {
                let when = match (times.len() > 1, r.worst_time) {
                    (true, Some(t)) => format!(", frame at {t:.4} s"),
                    _ => String::new(),
                };
                writeln!(
                    out,
                    "{}: {verdict} — worst error is {:.3} of its tolerance, at slot {s} ({}){when}",
                    r.backend,
                    r.worst_ratio,
                    flat.path(scene, s)
                )?
            }
            None => writeln!(out, "{}: {verdict} — no nodes", r.backend)?,
        }
    }
    Ok(())
}

//! `orrery validate SCENE`: the f32 CPU and the GPU against the f64
//! reference, per level, with a verdict; `--frames` checks every frame of a
//! range and reports the worst frame and node.

use std::{io::Write, process::ExitCode, time::Instant};

use anyhow::Context as _;

use super::{
    Failure,
    common::{AnimArgs, CheckArgs, Drawing, Setup, finish_gpu, load, open_gpu},
};
use crate::{
    compare, cpu,
    gpu::{self, ContextDesc, Guard, plan::Step},
    scene::Scene,
    skin::{self, Skinning},
};

/// GPU and f32 CPU against the f64 reference, per level.
#[derive(clap::Args)]
pub struct Args {
    scene: String,
    /// glTF scene index (default: the file's default scene).
    #[arg(long = "scene", value_name = "N")]
    scene_index: Option<usize>,
    #[command(flatten)]
    check: CheckArgs,
    /// Fail on the probabilistic bound too: Higham and Mary's model, each
    /// entry within it but with probability 2·exp(−λ²/2), λ = 8 (see
    /// ARCHITECTURE.md, "Tolerances"). Both bounds are always reported.
    #[arg(long)]
    strict: bool,
    /// Check the drawn vertices of at most N placements, evenly spaced
    /// (default: all of them, unless reading them back would take more
    /// than 1 GiB: then as many as fit, said in the report). The worlds
    /// of every slot are checked whatever N is.
    #[arg(long, value_name = "N")]
    vertex_placements: Option<u64>,
    #[command(flatten)]
    anim: AnimArgs,
}

pub fn exec(desc: &ContextDesc, drawing: Drawing, args: Args) -> Result<ExitCode, Failure> {
    let mode = drawing.skinning;
    let tolerance_scale = args.check.scale()?;
    let times = args.check.times(args.anim.time)?;
    let scene = load(&args.scene, args.scene_index)?;
    let how = How {
        tolerance_scale,
        json: args.check.json,
        strict: args.strict,
        mode,
        vertex_placements: args.vertex_placements,
    };
    validate(desc, &scene, &how, &args.anim, &times)
}

/// What a run checks against, and how it reports.
struct How {
    tolerance_scale: f64,
    json: bool,
    strict: bool,
    mode: Skinning,
    vertex_placements: Option<u64>,
}

/// Bytes of vertex readback past which `validate` samples placements.
const VERTEX_READBACK: u64 = 1 << 30;

/// The drawn primitives whose vertices are checked: those of every
/// `k`-th placement, `k` the smallest that keeps at most `limit`
/// placements (or, without one, a readback within [`VERTEX_READBACK`]);
/// said on stderr when some are left out.
fn sampled(
    scene: &Scene,
    flat: &crate::flat::Flat,
    limit: Option<u64>,
) -> Result<Vec<skin::DrawnPrimitive>, Failure> {
    let drawn = skin::drawn_primitives(scene, flat)?;
    let placements = drawn
        .iter()
        .filter_map(|d| d.placement)
        .max()
        .map_or(0, |p| p as u64 + 1);
    let vertices = |d: &skin::DrawnPrimitive| {
        scene.meshes[d.mesh as usize].primitives[d.primitive]
            .positions
            .len() as u64
    };
    let bytes: u64 = drawn.iter().map(|d| vertices(d) * 16).sum();
    let keep = match limit {
        Some(n) => n.max(1),
        None if bytes > VERTEX_READBACK => (VERTEX_READBACK * placements / bytes).max(1),
        None => placements,
    };
    if placements <= 1 || keep >= placements {
        return Ok(drawn);
    }
    let k = placements.div_ceil(keep);
    let total = distinct_placements(&drawn);
    let kept: Vec<skin::DrawnPrimitive> = drawn
        .into_iter()
        .filter(|d| d.placement.is_none_or(|p| (p as u64).is_multiple_of(k)))
        .collect();
    let why = match limit {
        Some(_) => "--vertex-placements".to_string(),
        None => format!(
            "all would read back {:.2} GiB; --vertex-placements N sets how many",
            bytes as f64 / (1u64 << 30) as f64
        ),
    };
    eprintln!(
        "vertices: checking one placement in {k} ({} of {total} with meshes; {why})",
        distinct_placements(&kept)
    );
    Ok(kept)
}

/// How many placements `drawn` draws.
fn distinct_placements(drawn: &[skin::DrawnPrimitive]) -> usize {
    let mut p: Vec<u32> = drawn.iter().filter_map(|d| d.placement).collect();
    p.sort_unstable();
    p.dedup();
    p.len()
}

fn validate(
    desc: &ContextDesc,
    scene: &Scene,
    how: &How,
    args: &AnimArgs,
    times: &[f64],
) -> Result<ExitCode, Failure> {
    let (tolerance_scale, mode) = (how.tolerance_scale, how.mode);
    let setup = Setup::new(scene, args)?;
    setup.check_times(times)?;
    let flat = &setup.flat;
    let perturb = Perturbation::from_env()?;
    let ctx = open_gpu(desc)?;
    let report = compare::Report::empty;
    let (mut cpu_report, mut gpu_report) = (report("cpu-f32"), report("gpu"));
    // The same against the probabilistic bound.
    let (mut cpu_probable, mut gpu_probable) = (report("cpu-f32"), report("gpu"));
    // Skinned scenes also check every drawn vertex (in the --skinning mode).
    let drawn = sampled(scene, flat, how.vertex_placements)?;
    let skinned = drawn.iter().any(|d| d.skin.is_some());
    let mut vertex_reports = skinned.then(|| vertex_reports(scene, &drawn, mode));
    let mut timing = Timing::default();
    let progress = (times.len() > 1).then(|| super::common::frames_bar(times.len(), "validating"));
    let result = (|| -> Result<(), Failure> {
        let binding = setup.anim.as_ref().map(|(b, _)| b);
        let bytes = gpu::memory::scene_bytes(scene, flat, binding, false);
        gpu::memory::check(&ctx, scene, flat.parent.len(), bytes)?;
        // Guards in creation order: an error destroys what was made.
        let p = Guard::new(
            &ctx,
            gpu::Propagator::new(&ctx, &flat.parent, &flat.level_offsets, &setup.rest32)?,
        );
        let animator = Guard::new(
            &ctx,
            setup
                .anim
                .as_ref()
                .map(|(b, _)| gpu::animate::Animator::new(&ctx, b, p.locals_buffer()))
                .transpose()?,
        );
        let skinner = Guard::new(
            &ctx,
            if skinned {
                gpu::skin::Skinner::new(
                    &ctx,
                    scene,
                    (&drawn, &setup.morphs),
                    p.worlds_buffer(),
                    mode,
                    true,
                )?
            } else {
                None
            },
        );
        let mut frame = |t: f64| -> Result<(), Failure> {
            let clock = Instant::now();
            let locals64 = setup.locals_f64(t);
            let reference = cpu::propagate_f64(&flat.parent, &locals64);
            timing.f64_ms += clock.elapsed().as_secs_f64() * 1e3;
            let clock = Instant::now();
            let locals32 = setup.locals_f32(t);
            let cpu_worlds = cpu::propagate_f32(&flat.parent, &locals32);
            timing.f32_ms += clock.elapsed().as_secs_f64() * 1e3;
            let (gt, mut gpu_worlds) =
                p.run_checked_frame_then(&ctx, animator.as_ref().map(|a| (a, t as f32)), |cmd| {
                    if let Some(s) = &*skinner {
                        s.record(&ctx, cmd, t as f32);
                    }
                })?;
            if let Some(k) = &perturb {
                k.apply(&mut gpu_worlds, flat)?;
            }
            timing.add_gpu(gt, setup.anim.is_some());
            let reports = [
                &mut cpu_report,
                &mut gpu_report,
                &mut cpu_probable,
                &mut gpu_probable,
            ];
            let worlds = [cpu_worlds.as_slice(), gpu_worlds.as_slice()];
            let bounds = check_frame(
                &setup,
                t,
                (&locals64, &reference),
                worlds,
                reports,
                tolerance_scale,
            );
            if let (Some(reports), Some(s)) = (&mut vertex_reports, &*skinner) {
                let read = s.read(&ctx)?;
                let gpu_vertex = |i: usize| s.output(&read, i);
                let check = VertexCheck {
                    setup: &setup,
                    drawn: &drawn,
                    mode,
                    tolerance_scale,
                };
                check.frame(
                    reports,
                    t,
                    (&reference, &bounds),
                    [&cpu_worlds, &gpu_worlds],
                    &gpu_vertex,
                );
            }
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
        timing.dispatches = p.dispatches().len();
        outcome
    })();
    if let Some(bar) = &progress {
        bar.finish_and_clear();
    }
    finish_gpu(ctx)?;
    result?;
    timing.frames = times.len();
    let strict_pass = !how.strict || (cpu_probable.pass && gpu_probable.pass);
    let pass = cpu_report.pass
        && gpu_report.pass
        && strict_pass
        && vertex_reports
            .as_ref()
            .is_none_or(|r| r.iter().all(|v| v.pass));

    let checks = Checks {
        reports: &[&cpu_report, &gpu_report],
        probable: &[&cpu_probable, &gpu_probable],
        strict: how.strict,
        vertices: vertex_reports.as_ref(),
        pass,
    };
    print_checks(&setup, &checks, how.json, &timing, times)?;
    Ok(if pass {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The run's reports, as JSON or as the tables and verdict lines.
fn print_checks(
    setup: &Setup,
    checks: &Checks,
    json: bool,
    timing: &Timing,
    times: &[f64],
) -> anyhow::Result<()> {
    if json {
        return print_json(setup, checks, timing);
    }
    print_reports(setup, [checks.reports, checks.probable], timing, times)?;
    print_probable(setup, checks.probable, checks.strict, times)?;
    if let Some(r) = checks.vertices {
        print_vertex_reports(r, times.len() > 1)?;
    }
    Ok(())
}

/// Frame `t`'s rigorous and probabilistic bounds, and the CPU's and the
/// GPU's `worlds` checked against each into `reports` (CPU, GPU, then both
/// against the probabilistic bound). Returns the rigorous bounds.
fn check_frame(
    setup: &Setup,
    t: f64,
    (locals64, reference): (&[glam::DAffine3], &[glam::DAffine3]),
    [cpu_worlds, gpu_worlds]: [&[crate::math::Affine32]; 2],
    reports: [&mut compare::Report; 4],
    tolerance_scale: f64,
) -> Vec<[[f64; 4]; 3]> {
    let flat = &setup.flat;
    let sampled = match &setup.anim {
        Some((b, _)) => b.local_errors(&setup.scene.clips, flat, t),
        None => Vec::new(),
    };
    let bounds = compare::error_bounds(&flat.parent, locals64, reference, &sampled);
    let probable = compare::probable_bounds(&flat.parent, locals64, reference, &sampled, &bounds);
    let [cpu, gpu, cpu_p, gpu_p] = reports;
    for (report, worlds, bounds) in [
        (cpu, cpu_worlds, &bounds),
        (gpu, gpu_worlds, &bounds),
        (cpu_p, cpu_worlds, &probable),
        (gpu_p, gpu_worlds, &probable),
    ] {
        let r = compare::compare(
            &report.backend,
            &flat.level_offsets,
            reference,
            bounds,
            worlds,
            tolerance_scale,
        );
        report.merge(r, t);
    }
    bounds
}

/// A run's reports and verdict.
struct Checks<'a> {
    reports: &'a [&'a compare::Report; 2],
    probable: &'a [&'a compare::Report; 2],
    strict: bool,
    vertices: Option<&'a [compare::VertexReport; 2]>,
    pass: bool,
}

/// `validate --json`: the reports, the timings and the verdict.
fn print_json(setup: &Setup, checks: &Checks, timing: &Timing) -> anyhow::Result<()> {
    let (scene, flat, frames) = (setup.scene, &setup.flat, timing.frames);
    let doc = serde_json::json!({
        "scene": scene.file.display().to_string(),
        "nodes": flat.len(),
        "levels": flat.levels(),
        "animation": setup.describe(),
        "keys": setup.anim.as_ref().map(|(b, _)| &b.keys),
        "frames": frames,
        "gpu_sample_ms_per_frame": timing.sample_ms.map(|ms| ms / frames as f64),
        "gpu_propagate_ms_per_frame": timing.propagate_ms.map(|ms| ms / frames as f64),
        "gpu_steps": timing.steps.len(),
        "reports": checks.reports,
        "probabilistic_reports": checks.probable,
        "probabilistic_lambda": compare::LAMBDA,
        "strict": checks.strict,
        "vertices": checks.vertices,
        "pass": checks.pass,
    });
    println!(
        "{}",
        serde_json::to_string_pretty(&doc).context("serialising the report")?
    );
    Ok(())
}

/// What checks each drawn vertex of a frame against f64.
struct VertexCheck<'a> {
    setup: &'a Setup<'a>,
    drawn: &'a [skin::DrawnPrimitive],
    mode: Skinning,
    tolerance_scale: f64,
}

impl VertexCheck<'_> {
    /// Adds frame `t`'s vertices to the CPU's and the GPU's reports: each
    /// primitive's f64 positions and bounds from the reference worlds, the
    /// CPU's skinned from its worlds, the GPU's as its vertex pass wrote
    /// them (`gpu_vertex(i)`), else skinned from its worlds.
    fn frame<'r>(
        &self,
        [cpu_v, gpu_v]: &mut [compare::VertexReport; 2],
        t: f64,
        (reference, bounds): (&[glam::DAffine3], &[[[f64; 4]; 3]]),
        [cpu_worlds, gpu_worlds]: [&[crate::math::Affine32]; 2],
        gpu_vertex: &dyn Fn(usize) -> Option<&'r [[f32; 4]]>,
    ) {
        let (scene, mode, k) = (self.setup.scene, self.mode, self.tolerance_scale);
        let weights32 = self.setup.morph_weights_f32(t);
        for (i, d) in self.drawn.iter().enumerate() {
            let morph = self.setup.morph_weights_f64(d.slot, t);
            let morph = morph.as_ref().map(|(w, e)| (w.as_slice(), e.as_slice()));
            let truth = skin::morphed_positions_f64(scene, d, reference, mode, morph.map(|m| m.0));
            let tol = compare::skinned_vertex_bounds(scene, d, (reference, bounds), mode, morph);
            let w32 = self.setup.morphs.of(&weights32, d.slot);
            let cpu = skin::morphed_positions_f32(scene, d, cpu_worlds, mode, w32);
            cpu_v.add(d, &truth, &cpu, &tol, k, t);
            let gpu: Vec<glam::Vec3> = match gpu_vertex(i) {
                Some(v) => v
                    .iter()
                    .map(|v| glam::Vec3::new(v[0], v[1], v[2]))
                    .collect(),
                None => skin::morphed_positions_f32(scene, d, gpu_worlds, mode, w32),
            };
            gpu_v.add(d, &truth, &gpu, &tol, k, t);
        }
    }
}

/// The CPU's and the GPU's reports of every drawn vertex, empty.
fn vertex_reports(
    scene: &Scene,
    drawn: &[skin::DrawnPrimitive],
    mode: Skinning,
) -> [compare::VertexReport; 2] {
    let mut r = [
        compare::VertexReport::new("cpu-f32", mode),
        compare::VertexReport::new("gpu", mode),
    ];
    for v in &mut r {
        v.primitives = drawn.len();
        v.skinned_primitives = drawn.iter().filter(|d| d.skin.is_some()).count();
        v.vertices = drawn
            .iter()
            .map(|d| {
                scene.meshes[d.mesh as usize].primitives[d.primitive]
                    .positions
                    .len()
            })
            .sum();
    }
    r
}

/// The tests' hook `ORRERY_TEST_PERTURB_GPU=SLOT:ROW:COL:ULPS`: every
/// frame's GPU world of `SLOT` has its entry (`ROW` 0–2, `COL` 0–3, the
/// translation in 3) moved by `ULPS` units in the last place (away from 0
/// where positive) before it is checked, so the tests can show what the
/// check detects. Announced on stderr whenever it is set.
struct Perturbation {
    slot: usize,
    row: usize,
    col: usize,
    ulps: i32,
}

impl Perturbation {
    const VAR: &str = "ORRERY_TEST_PERTURB_GPU";

    fn from_env() -> Result<Option<Perturbation>, Failure> {
        let Ok(spec) = std::env::var(Self::VAR) else {
            return Ok(None);
        };
        let bad = || {
            super::common::usage(format!(
                "{}={spec:?}: expected SLOT:ROW:COL:ULPS (ROW 0–2, COL 0–3, ULPS an integer)",
                Self::VAR
            ))
        };
        let f: Vec<&str> = spec.split(':').collect();
        let [slot, row, col, ulps] = f[..] else {
            return Err(bad());
        };
        let k = Perturbation {
            slot: slot.parse().map_err(|_| bad())?,
            row: row.parse().map_err(|_| bad())?,
            col: col.parse().map_err(|_| bad())?,
            ulps: ulps.parse().map_err(|_| bad())?,
        };
        if k.row > 2 || k.col > 3 {
            return Err(bad());
        }
        eprintln!(
            "test hook {}: the GPU world of slot {}, entry ({}, {}), moved by {} ulps in every frame",
            Self::VAR,
            k.slot,
            k.row,
            k.col,
            k.ulps
        );
        Ok(Some(k))
    }

    fn apply(
        &self,
        worlds: &mut [crate::math::Affine32],
        flat: &crate::flat::Flat,
    ) -> Result<(), Failure> {
        let Some(w) = worlds.get_mut(self.slot) else {
            return Err(super::common::usage(format!(
                "{}: slot {} is past the scene's {} slots",
                Self::VAR,
                self.slot,
                flat.len()
            )));
        };
        let v = &mut w.rows[self.row][self.col];
        // The bits of an f32 of either sign count away from 0 (a zero
        // moves to ±the smallest subnormals).
        let bits = v.to_bits() as i64 + self.ulps as i64;
        *v = f32::from_bits(bits.clamp(0, u32::MAX as i64) as u32);
        Ok(())
    }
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
    /// Dispatches the steps became, split to fit one storage binding.
    dispatches: usize,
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

/// The per-level table (the rigorous and the probabilistic bound's worst
/// ratios side by side) and the rigorous verdicts.
fn print_reports(
    setup: &Setup,
    [reports, probable]: [&[&compare::Report; 2]; 2],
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
    if let Some((b, _)) = &setup.anim
        && b.keys.keys == "compressed"
    {
        let k = &b.keys;
        let (bytes, full) = k.bytes_per_key();
        writeln!(
            out,
            "keys: compressed, {} of {} channels; {bytes:.1} bytes a key (authored, in f32: {full:.1}); largest key error {:.3e} rad (rotation), {:.3e} (translation), added to each channel's tolerance; errors are against the authored clip",
            k.compressed, k.channels, k.rotation_error, k.translation_error
        )?;
    }
    super::common::write_times(&mut out, times)?;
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
        describe_steps(&timing.steps, timing.dispatches)
    )?;
    writeln!(
        out,
        "tolerance: derived f32 error bound × {} (see ARCHITECTURE.md, \"Tolerances\"); err/ptol against the probabilistic bound (λ = {}, each entry within it with probability 1 − 2·exp(−λ²/2))",
        reports[0].tolerance_scale,
        compare::LAMBDA
    )?;
    writeln!(
        out,
        "{:<13} {:>9} {:<8} {:>12} {:>12} {:>12} {:>12} {:>9} {:>9}",
        "levels",
        "nodes",
        "backend",
        "pos err",
        "pos/extent",
        "rot err rad",
        "scale err",
        "err/tol",
        "err/ptol"
    )?;
    // Long hierarchies are shown in at most 32 bands of levels (max over each band).
    let levels = flat.levels();
    let band = levels.div_ceil(32).max(1);
    for start in (0..levels).step_by(band) {
        let end = (start + band).min(levels);
        for (r, p) in reports.iter().zip(probable) {
            let ls = &r.levels[start..end];
            let max = |f: fn(&compare::LevelReport) -> f64| ls.iter().map(f).fold(0.0, f64::max);
            let probable = p.levels[start..end]
                .iter()
                .map(|l| l.worst_ratio)
                .fold(0.0, f64::max);
            let name = if band == 1 {
                format!("{start}")
            } else {
                format!("{start}–{}", end - 1)
            };
            writeln!(
                out,
                "{:<13} {:>9} {:<8} {:>12.3e} {:>12.3e} {:>12.3e} {:>12.3e} {:>9.3} {:>9.3}",
                name,
                ls.iter().map(|l| l.nodes).sum::<usize>(),
                r.backend,
                max(|l| l.max_position_error),
                max(|l| l.max_position_error_relative),
                max(|l| l.max_rotation_error_rad),
                max(|l| l.max_scale_error),
                max(|l| l.worst_ratio),
                probable,
            )?;
        }
    }
    for r in reports.iter() {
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
                    flat.short_path(scene, s)
                )?
            }
            None => writeln!(out, "{}: {verdict} — no nodes", r.backend)?,
        }
    }
    Ok(())
}

/// The verdicts against the probabilistic bound, one line a backend.
fn print_probable(
    setup: &Setup,
    reports: &[&compare::Report; 2],
    strict: bool,
    times: &[f64],
) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    let role = if strict {
        "--strict fails on it"
    } else {
        "reported; --strict fails on it"
    };
    for r in reports {
        let verdict = match (r.pass, strict) {
            (true, _) => "PASS",
            (false, true) => "FAIL",
            (false, false) => "over",
        };
        let at = match r.worst_slot {
            Some(s) => format!(
                ", at slot {s} ({}){}",
                setup.flat.short_path(setup.scene, s),
                match (times.len() > 1, r.worst_time) {
                    (true, Some(t)) => format!(", frame at {t:.4} s"),
                    _ => String::new(),
                }
            ),
            None => String::new(),
        };
        writeln!(
            out,
            "{} against the probabilistic bound (λ = {}, {role}): {verdict} — worst error is {:.3} of its tolerance{at}",
            r.backend,
            compare::LAMBDA,
            r.worst_ratio
        )?;
    }
    Ok(())
}

fn describe_steps(steps: &[Step], dispatches: usize) -> String {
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
    let split = if dispatches > steps.len() {
        format!(", split into {dispatches} to fit one storage binding each")
    } else {
        String::new()
    };
    format!(
        "{} dispatches: {levels} per-level, {runs} narrow-level runs, \
         {columns} of columns ({column_levels} levels, parent carried in registers){split}",
        steps.len()
    )
}

/// The skinned-vertex lines: per backend, the largest distance from the
/// f64 truth and the worst error against its derived tolerance.
fn print_vertex_reports(reports: &[compare::VertexReport; 2], frames: bool) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    let r0 = &reports[0];
    writeln!(
        out,
        "vertices ({} skinning): {} drawn primitives, {} skinned, {} vertices a frame",
        r0.skinning, r0.primitives, r0.skinned_primitives, r0.vertices
    )?;
    for r in reports {
        let verdict = if r.pass { "PASS" } else { "FAIL" };
        let at = match r.worst {
            Some((node, placement, primitive)) => format!(
                ", at node {node}{} primitive {primitive}{}",
                placement
                    .map(|p| format!(" placement {p}"))
                    .unwrap_or_default(),
                match (frames, r.worst_time) {
                    (true, Some(t)) => format!(", frame at {t:.4} s"),
                    _ => String::new(),
                }
            ),
            None => String::new(),
        };
        writeln!(
            out,
            "{} vertices: {verdict} — max error {:.3e} ({:.3e} of its primitive's extent), worst error is {:.3} of its tolerance{at}",
            r.backend, r.max_error, r.max_error_relative, r.worst_ratio
        )?;
    }
    Ok(())
}

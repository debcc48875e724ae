//! Shared test helpers: one Vulkan context per test binary with the
//! validation layer on (each test fails on any validation error it caused),
//! scene builders for the stress shapes, and approximate comparisons that
//! print expected, actual and difference.
#![allow(dead_code)]

use std::{
    io::Write,
    path::PathBuf,
    sync::{Mutex, OnceLock},
};

use glam::{DQuat, DVec3};
use orrery::{
    compare, cpu,
    flat::{self, Flat},
    gpu::{Context, ContextDesc, propagate},
    scene::{Format, Grid, Local, Node, Scene, graph},
};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Path of a file in the repository.
pub fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path)
}

pub const SKIP_ENV: &str = "ORRERY_SKIP_GPU_TESTS";

/// Whether GPU tests were explicitly opted out of; prints the skip where the
/// test harness does not capture it.
pub fn gpu_skipped(test: &str) -> bool {
    if std::env::var(SKIP_ENV).is_ok_and(|v| v == "1") {
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED GPU test {test}: {SKIP_ENV}=1 is set"
        );
        return true;
    }
    false
}

/// The validation layer must really load, unless the printed opt-out
/// `ORRERY_SKIP_VALIDATION_LAYER=1` is set (a missing device always fails).
pub fn context_desc() -> ContextDesc {
    let optional = orrery::gpu::validation_layer_optional();
    if optional {
        let _ = writeln!(
            std::io::stderr(),
            "NOTE: {}=1: GPU tests run without the validation layer where it is missing",
            orrery::gpu::SKIP_VALIDATION_LAYER_ENV
        );
    }
    ContextDesc {
        validation: true,
        require_validation: !optional,
        device: std::env::var("ORRERY_TEST_DEVICE").ok(),
        surface_extensions: Vec::new(),
    }
}

pub fn new_context() -> Context {
    match Context::new(&context_desc()) {
        Ok(ctx) => ctx,
        Err(e) => panic!(
            "GPU tests need a Vulkan device: {e}\n(set {SKIP_ENV}=1 to skip GPU tests explicitly)"
        ),
    }
}

static CONTEXT: OnceLock<Mutex<Context>> = OnceLock::new();

/// Runs `f` with the shared context and fails if the validation layer
/// reported an error meanwhile. Returns `None` when GPU tests are skipped.
pub fn with_gpu<T>(test: &str, f: impl FnOnce(&Context) -> T) -> Option<T> {
    if gpu_skipped(test) {
        return None;
    }
    let lock = CONTEXT.get_or_init(|| {
        let ctx = new_context();
        let _ = writeln!(std::io::stderr(), "GPU tests on {}", ctx.info);
        Mutex::new(ctx)
    });
    let ctx = lock.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let before = ctx.validation_report();
    assert!(
        before.layer_loaded || orrery::gpu::validation_layer_optional(),
        "GPU tests run with VK_LAYER_KHRONOS_validation loaded (`apt-get install \
         vulkan-validationlayers`, or set {}=1 to run without it)",
        orrery::gpu::SKIP_VALIDATION_LAYER_ENV
    );
    let out = f(&ctx);
    let after = ctx.validation_report();
    assert_eq!(
        after.errors,
        before.errors,
        "{test}: the validation layer reported {} errors: {:#?}",
        after.errors - before.errors,
        &after.messages[before.messages.len().min(after.messages.len())..]
    );
    Some(out)
}

/// A scene built in code (no file).
pub fn scene(nodes: Vec<Node>, roots: Vec<u32>) -> Scene {
    Scene {
        file: PathBuf::from("<test>"),
        format: Format::Ron,
        nodes,
        roots,
        meshes: vec![],
        clips: vec![],
        scene_index: None,
        cameras: Vec::new(),
        skins: vec![],
        textures: vec![],
        warnings: vec![],
    }
}

pub fn trs(t: DVec3, r: DQuat, s: DVec3) -> Local {
    Local::Trs {
        translation: t,
        rotation: r,
        scale: s,
    }
}

pub fn random_quat(rng: &mut Pcg64) -> DQuat {
    let axis = DVec3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    let axis = axis.try_normalize().unwrap_or(DVec3::Y);
    DQuat::from_axis_angle(
        axis,
        rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
    )
}

/// A random local transform: translation ±1, any rotation, and (when
/// `wild_scale`) non-uniform scales in ±[0.8, 1.25] with random signs.
pub fn random_local(rng: &mut Pcg64, wild_scale: bool) -> Local {
    let t = DVec3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    let s = if wild_scale {
        let mut c = || {
            // Log-symmetric, so scale products along deep paths do not drift.
            let m = rng.random_range(-0.22f64..0.22).exp();
            if rng.random_bool(0.15) { -m } else { m }
        };
        DVec3::new(c(), c(), c())
    } else {
        DVec3::ONE
    };
    trs(t, random_quat(rng), s)
}

/// A random tree of `n` nodes: node i's parent is uniform among the
/// previous `window` nodes (small windows make deep trees).
pub fn random_tree(n: usize, window: usize, seed: u64, wild_scale: bool) -> Scene {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut nodes: Vec<Node> = (0..n)
        .map(|_| Node::new(None, random_local(&mut rng, wild_scale)))
        .collect();
    for i in 1..n {
        let lo = i.saturating_sub(window);
        let p = rng.random_range(lo..i);
        nodes[p].children.push(i as u32);
    }
    scene(nodes, if n > 0 { vec![0] } else { vec![] })
}

/// A chain of `n` nodes, each a small rotation and translation of its parent.
pub fn chain(n: usize, seed: u64) -> Scene {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut nodes: Vec<Node> = (0..n)
        .map(|_| {
            let axis = DVec3::new(
                rng.random_range(-1.0..1.0),
                1.0,
                rng.random_range(-1.0..1.0),
            )
            .normalize();
            let r = DQuat::from_axis_angle(axis, rng.random_range(-0.05..0.05));
            Node::new(None, trs(DVec3::new(0.0, 0.01, 0.0), r, DVec3::ONE))
        })
        .collect();
    for (i, node) in nodes.iter_mut().enumerate().take(n.saturating_sub(1)) {
        node.children.push(i as u32 + 1);
    }
    scene(nodes, vec![0])
}

/// One root with `n` children.
pub fn wide(n: usize, seed: u64) -> Scene {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut nodes = vec![Node::new(None, random_local(&mut rng, true))];
    for i in 0..n {
        nodes.push(Node::new(None, random_local(&mut rng, true)));
        nodes[0].children.push(i as u32 + 1);
    }
    scene(nodes, vec![0])
}

/// A walker-like prototype of `joints` nodes (a spine with two limbs),
/// placed `nx × nz` times by a grid.
pub fn dag_crowd(nx: u32, nz: u32, seed: u64) -> Scene {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut nodes = vec![Node::new(Some("crowd".into()), Local::IDENTITY)];
    nodes[0].grid = Some(Grid {
        prototype: 1,
        count: [nx, nz],
        spacing: [1.5, 1.5],
        random_yaw: true,
        seed,
        time_offset: [0.0, 2.0],
        speed: [0.8, 1.25],
        random_tint: false,
        limit: None,
        layout: orrery::scene::Layout::Rectangle,
        clips: Vec::new(),
        locomotion: None,
        path: None,
    });
    // Prototype: pelvis (1) → spine chain of 4, two legs of 3, two arms of 4.
    let mut add = |nodes: &mut Vec<Node>, parent: usize, name: String| {
        let id = nodes.len();
        nodes.push(Node::new(Some(name), random_local(&mut rng, false)));
        if parent != usize::MAX {
            nodes[parent].children.push(id as u32);
        }
        id
    };
    let pelvis = add(&mut nodes, usize::MAX, "pelvis".into());
    let mut top = pelvis;
    for k in 0..4 {
        top = add(&mut nodes, top, format!("spine{k}"));
    }
    for side in ["l", "r"] {
        let mut p = pelvis;
        for k in 0..3 {
            p = add(&mut nodes, p, format!("leg_{side}{k}"));
        }
        let mut p = top;
        for k in 0..4 {
            p = add(&mut nodes, p, format!("arm_{side}{k}"));
        }
    }
    scene(nodes, vec![0])
}

/// Validates and flattens a scene built in code.
pub fn flatten(scene: &Scene) -> Flat {
    let count = graph::validate(scene).expect("test scenes are valid");
    let flat = flat::flatten(scene);
    assert_eq!(
        flat.len() as u64,
        count,
        "flattened slot count vs graph count"
    );
    flat
}

/// GPU and CPU f32 vs the f64 reference; panics with the worst slot if
/// either exceeds its derived tolerance. Returns the GPU report.
pub fn check_against_reference(ctx: &Context, scene: &Scene, flat: &Flat) -> compare::Report {
    let reference = cpu::propagate_f64(&flat.parent, &flat.local);
    let locals = cpu::locals_f32(&flat.local);
    let run = propagate::propagate_once(ctx, &flat.parent, &flat.level_offsets, &locals, None)
        .expect("GPU propagation");
    let bounds = compare::error_bounds(&flat.parent, &flat.local, &reference, &[]);
    let cpu32 = cpu::propagate_f32(&flat.parent, &locals);
    let mut gpu_report = None;
    for (name, worlds) in [("cpu-f32", &cpu32), ("gpu", &run.worlds)] {
        let report = compare::compare(name, &flat.level_offsets, &reference, &bounds, worlds, 1.0);
        if !report.pass {
            let s = report.worst_slot.unwrap();
            let e = compare::slot_errors(&reference[s], &bounds[s], &worlds[s]);
            panic!(
                "{}: {name} exceeds tolerance at slot {s} ({}), level {:?}: {e:#?}\nexpected {:?}\nactual   {:?}",
                scene.file.display(),
                flat.short_path(scene, s),
                flat.slot_levels()[s],
                reference[s],
                worlds[s].to_daffine()
            );
        }
        if name == "gpu" {
            gpu_report = Some(report);
        }
    }
    gpu_report.unwrap()
}

/// `|expected − actual| ≤ tol`, elementwise, with a message naming `what`.
#[track_caller]
pub fn assert_close(expected: &[f64], actual: &[f64], tol: f64, what: &str) {
    assert_eq!(expected.len(), actual.len(), "{what}: lengths differ");
    for (i, (e, a)) in expected.iter().zip(actual).enumerate() {
        let d = (e - a).abs();
        assert!(
            d <= tol,
            "{what}[{i}]: expected {e}, actual {a}, difference {d:e} > {tol:e}\nexpected {expected:?}\nactual   {actual:?}"
        );
    }
}

/// An animated scene bound and ready to sample.
pub struct Animated<'a> {
    pub scene: &'a Scene,
    pub flat: Flat,
    pub binding: orrery::bind::Binding,
}

impl<'a> Animated<'a> {
    pub fn new(scene: &'a Scene, clip: usize, wrap: orrery::anim::Wrap) -> Animated<'a> {
        let flat = flatten(scene);
        let (binding, _) =
            orrery::bind::Binding::new(scene, &flat, clip, Some(wrap)).expect("bind the clip");
        Animated {
            scene,
            flat,
            binding,
        }
    }

    pub fn clip(&self) -> &orrery::anim::Clip {
        &self.scene.clips[self.binding.clip]
    }

    /// f64 reference worlds at `t`.
    pub fn reference(&self, t: f64) -> (Vec<glam::DAffine3>, Vec<glam::DAffine3>) {
        let locals = self.binding.locals_f64(&self.scene.clips, &self.flat, t);
        let worlds = cpu::propagate_f64(&self.flat.parent, &locals);
        (locals, worlds)
    }

    /// Entry-wise error bounds of the f32 worlds at `t`.
    pub fn bounds(
        &self,
        t: f64,
        locals: &[glam::DAffine3],
        worlds: &[glam::DAffine3],
    ) -> Vec<[[f64; 4]; 3]> {
        let sampled = self.binding.local_errors(&self.scene.clips, &self.flat, t);
        compare::error_bounds(&self.flat.parent, locals, worlds, &sampled)
    }

    pub fn cpu_f32(&self, t: f64) -> Vec<orrery::math::Affine32> {
        let rest = cpu::locals_f32(&self.flat.local);
        cpu::propagate_f32(&self.flat.parent, &self.binding.locals_f32(&rest, t as f32))
    }
}

/// GPU and CPU f32 frames at every time in `times` against the f64
/// reference with the derived tolerance; panics naming the frame and slot.
/// GPU resources are created once and reused for every frame.
pub fn check_animated(ctx: &Context, a: &Animated, times: &[f64]) -> f64 {
    use orrery::gpu::{Propagator, animate::Animator};
    let rest = cpu::locals_f32(&a.flat.local);
    let p = Propagator::new(ctx, &a.flat.parent, &a.flat.level_offsets, &rest).unwrap();
    let anim = Animator::new(ctx, &a.binding, p.locals_buffer()).unwrap();
    let mut worst: f64 = 0.0;
    let mut failure = None;
    for &t in times {
        let (_, gpu) = p.run_checked_frame(ctx, Some((&anim, t as f32))).unwrap();
        let (locals, reference) = a.reference(t);
        let bounds = a.bounds(t, &locals, &reference);
        let cpu32 = a.cpu_f32(t);
        for (name, worlds) in [("gpu", &gpu), ("cpu-f32", &cpu32)] {
            let r = compare::compare(
                name,
                &a.flat.level_offsets,
                &reference,
                &bounds,
                worlds,
                1.0,
            );
            worst = worst.max(r.worst_ratio);
            if !r.pass && failure.is_none() {
                let s = r.worst_slot.unwrap();
                failure = Some(format!(
                    "{}: {name} at t = {t} s exceeds tolerance at slot {s} ({}): {:#?}\nexpected {:?}\nactual   {:?}",
                    a.scene.file.display(),
                    a.flat.short_path(a.scene, s),
                    compare::slot_errors(&reference[s], &bounds[s], &worlds[s]),
                    reference[s],
                    worlds[s].to_daffine()
                ));
            }
        }
    }
    anim.destroy(ctx);
    p.destroy(ctx);
    if let Some(f) = failure {
        panic!("{f}");
    }
    worst
}

/// [`dag_crowd`] with a walk-like clip on the prototype: FITTED rotations
/// on the spine, SQUAD on the arms, LINEAR on the legs, a CUBICSPLINE bob
/// of the pelvis; each grid cell at its own time offset and speed.
pub fn animated_crowd(nx: u32, nz: u32, seed: u64) -> Scene {
    use orrery::anim::{Channel, Clip, Interpolation, Path, Wrap, spline};
    let mut s = dag_crowd(nx, nz, seed);
    let mut rng = Pcg64::seed_from_u64(seed ^ 0xC11F);
    let times: Vec<f64> = vec![0.0, 0.3, 0.55, 0.8, 1.1];
    let mut channels = Vec::new();
    for node in 1..s.nodes.len() as u32 {
        let Local::Trs {
            rotation,
            translation,
            ..
        } = s.nodes[node as usize].local
        else {
            unreachable!()
        };
        let name = s.nodes[node as usize].name.clone().unwrap_or_default();
        let mut keys: Vec<glam::DVec4> = (0..times.len())
            .map(|_| {
                let wobble = DQuat::from_axis_angle(
                    DVec3::new(
                        rng.random_range(-1.0..1.0),
                        1.0,
                        rng.random_range(-1.0..1.0),
                    )
                    .normalize(),
                    rng.random_range(-0.6..0.6),
                );
                glam::DVec4::from_array((rotation * wobble).to_array())
            })
            .collect();
        keys[times.len() - 1] = keys[0];
        let (interpolation, values) = if name.starts_with("spine") {
            (Interpolation::Fitted, spline::fit(&times, &keys).values)
        } else if name.starts_with("arm") {
            (Interpolation::Squad, spline::squad_values(&times, &keys))
        } else {
            (Interpolation::Linear, keys)
        };
        channels.push(Channel {
            node,
            path: Path::Rotation,
            interpolation,
            times: times.clone(),
            values,
            fit: None,
        });
        if name == "pelvis" {
            let v = |y: f64| glam::DVec4::new(translation.x, translation.y + y, translation.z, 0.0);
            let z = glam::DVec4::ZERO;
            let up = glam::DVec4::new(0.0, 0.4, 0.0, 0.0);
            channels.push(Channel {
                node,
                path: Path::Translation,
                interpolation: Interpolation::CubicSpline,
                times: vec![0.0, 0.55, 1.1],
                values: vec![z, v(0.0), up, z, v(0.08), z, -up, v(0.0), z],
                fit: None,
            });
        }
    }
    s.clips
        .push(Clip::new(Some("walk".into()), channels, Wrap::Loop));
    s
}

/// Whether a command's stderr says the validation layer ran and reported
/// no error; with the opt-out `ORRERY_SKIP_VALIDATION_LAYER=1`, also a run
/// that says the layer did not load.
pub fn validated(stderr: &str) -> bool {
    stderr.contains("validation: 0 errors")
        || (orrery::gpu::validation_layer_optional()
            && stderr.contains("validation: layer not loaded"))
}

/// Runs the `orrery` binary with `args` in the crate's root, with the
/// validation layer required when `validation` (`ORRERY_VALIDATION=1`).
pub fn orrery_output(args: &[&str], validation: bool) -> std::process::Output {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_orrery"));
    c.args(args).current_dir(env!("CARGO_MANIFEST_DIR"));
    if validation {
        c.env("ORRERY_VALIDATION", "1");
    }
    c.output().expect("run orrery")
}

/// [`orrery_output`] without the layer required: its exit status, stdout
/// and stderr.
pub fn orrery(args: &[&str]) -> (Option<i32>, String, String) {
    let o = orrery_output(args, false);
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Loads a scene of the repository (a path from its root), panicking with
/// the loader's message.
pub fn load(path: &str) -> orrery::scene::Scene {
    orrery::scene::load(&repo(path), &orrery::scene::LoadOptions::default())
        .unwrap_or_else(|e| panic!("{e}"))
}

/// A chain under anisotropic scale (100, 1, 0.01), for the sensitivity
/// tests of `compare` and `validate`.
pub const ANISOTROPIC: &str = r#"(
    nodes: [
        (name: "root", translation: (1, 2, 3), rotation: AxisAngle(axis: (0, 1, 0), degrees: 30), children: ["squashed"]),
        (name: "squashed", translation: (0.5, 0, 0), rotation: AxisAngle(axis: (1, 0, 0), degrees: 40), scale: (100, 1, 0.01), children: ["tip"]),
        (name: "tip", translation: (0.01, 0.3, 2), rotation: AxisAngle(axis: (0, 0, 1), degrees: 25)),
    ],
    roots: ["root"],
)"#;

/// A RON chain of `n` nodes, each a random rotation (any axis, ±40°) and a
/// translation of about 1 (seeded): deep enough for the probabilistic
/// bound to be tighter than the rigorous one.
pub fn chain_ron(n: usize, seed: u64) -> String {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut nodes = Vec::with_capacity(n);
    for i in 0..n {
        let mut r = |lo: f64, hi: f64| rng.random_range(lo..hi);
        let (t, a) = (
            [r(-1.0, 1.0), r(0.5, 1.0), r(-1.0, 1.0)],
            [r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)],
        );
        let degrees = r(-40.0, 40.0);
        let children = if i + 1 < n {
            format!(", children: [\"n{}\"]", i + 1)
        } else {
            String::new()
        };
        nodes.push(format!(
            "(name: \"n{i}\", translation: ({:.4}, {:.4}, {:.4}), rotation: AxisAngle(axis: ({:.4}, {:.4}, {:.4}), degrees: {degrees:.3}){children})",
            t[0], t[1], t[2], a[0], a[1], a[2]
        ));
    }
    format!(
        "(\n    nodes: [\n        {}\n    ],\n    roots: [\"n0\"],\n)\n",
        nodes.join(",\n        ")
    )
}

/// The bounding box `[x0, y0, x1, y1]` (pixel edges) of an image's red
/// pixels (red over 60 and over 3× green and blue), `channels` bytes a
/// pixel; `[MAX, MAX, MIN, MIN]` when there are none.
pub fn red_box(pixels: &[u8], channels: usize, width: usize, height: usize) -> [f64; 4] {
    let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    for y in 0..height {
        for x in 0..width {
            let p = &pixels[channels * (y * width + x)..];
            if p[0] > 60 && p[0] as u32 > 3 * p[1] as u32 && p[0] as u32 > 3 * p[2] as u32 {
                b = [
                    b[0].min(x as f64),
                    b[1].min(y as f64),
                    b[2].max(x as f64 + 1.0),
                    b[3].max(y as f64 + 1.0),
                ];
            }
        }
    }
    b
}

//! `orrery bench`: time per frame of every stage over hierarchy shapes and
//! sizes, beside rooflines measured in the same run (a CPU copy and a GPU
//! copy kernel of the same bytes: 48-byte locals in, 48-byte worlds out).
//! Each figure is the median over the measured frames; a stage and its
//! roofline take turns frame by frame, so a drift in the machine's speed
//! during the run does not tilt their ratio.

use std::time::Instant;

use glam::{DQuat, DVec3};
use serde::Serialize;

use crate::{
    bind::{Binding, KeySummary, Keys},
    camera::Camera,
    cpu,
    flat::{self, Flat},
    gpu::{
        Context, GpuError, Guard, Propagator, animate::Animator, draw::Offscreen,
        roofline::CopyKernel, stage::Stage,
    },
    math::Affine32,
    scene::{Local, Node, Scene, SceneError, builtin, graph},
};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// The default crowd: walkers of 21 nodes, animated.
    Crowd,
    /// One chain, every node the child of the previous.
    Chain,
    /// One root with all other nodes its children.
    Wide,
    /// A random recursive tree (each node's parent uniform among earlier nodes).
    Random,
    /// Fox.glb placements (skinned, textured, each at its own clock), as
    /// many as fit the node count.
    Skinned,
    /// MorphStressTest placements (eight morph targets a vertex, the Pulse
    /// clip's weights on each placement's own clock), three nodes each
    /// (`--sizes 3072`: 1,024 placements).
    Morph,
}

/// The Fox sample (CC0), embedded for the skinned shape.
const FOX_GLB: &[u8] = include_bytes!("../scenes/gltf/khronos/Fox/glTF-Binary/Fox.glb");
/// MorphStressTest (CC BY 4.0, © 2021 Analytical Graphics, Inc.), embedded
/// for the morph shape.
const MORPH_GLB: &[u8] =
    include_bytes!("../scenes/gltf/khronos/MorphStressTest/glTF-Binary/MorphStressTest.glb");

#[derive(Debug, Clone, Serialize)]
pub struct Measurement {
    pub shape: Shape,
    pub nodes: usize,
    pub stage: &'static str,
    pub ms_per_frame: f64,
    pub ns_per_node: f64,
    /// Placements of the shape's prototype (characters of the skinned and
    /// morph crowds; 0 where it has none).
    pub placements: usize,
    /// `gpu_draw`: the last frame's placements drawn in full, simplified
    /// and as impostors, of `meshes` placed, and its triangles and vertices.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drawn: Option<DrawnCounts>,
    /// Skinning stages: the time per palette entry ("joint") or per skinned
    /// vertex ("vertex").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub per_item: Option<(&'static str, f64)>,
}

/// What one drawn frame drew (`gpu_draw`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct DrawnCounts {
    pub full: u64,
    pub simplified: u64,
    pub impostors: u64,
    /// Placements with a mesh (the rest of them were culled).
    pub meshes: u64,
    pub triangles: u64,
    /// The drawn levels' vertices (each shaded at least once).
    pub vertices: u64,
    /// The distinct vertices the skin-drawn pass skinned.
    pub skin_drawn: u64,
}

/// Scenes with skinned levels the skin-drawn pass skins: `gpu_draw`
/// with every drawn vertex blended in the vertex shader instead
/// (`--skin-in-draw`), frames interleaved with `gpu_draw`'s.
pub const DRAW_IN_SHADER: &str = "gpu_draw_skin_in_draw";

/// Every stage `bench` measures, in table and legend order.
pub const STAGES: [&str; 7] = [
    "gpu_sample",
    "gpu_propagate",
    "gpu_copy",
    "gpu_draw",
    "cpu_propagate_1t",
    "cpu_propagate_mt",
    "cpu_copy_1t",
];

/// The animated shapes' sampling stages: the CPU sampler on one thread and
/// on all, and a whole CPU frame (sample + propagate, one thread).
pub const SAMPLE_STAGES: [&str; 3] = ["cpu_sample_1t", "cpu_sample_mt", "cpu_frame_1t"];

/// With `--compress-keys`: the GPU and one-thread CPU samplers on the same
/// clip with compressed keys, timed beside the others.
pub const COMPRESSED_STAGES: [&str; 2] = ["gpu_sample_compressed", "cpu_sample_compressed_1t"];

/// Animated shapes: the same clip as [`BLEND_LAYERS`] blended layers, each
/// on its own clock (`--blend`): the GPU's sample-and-blend pass, and the
/// CPU's f32 blend on one thread.
pub const BLEND_STAGES: [&str; 2] = ["gpu_blend", "cpu_blend_1t"];

/// Layers of the [`BLEND_STAGES`] figures.
pub const BLEND_LAYERS: usize = 4;

/// The skinned shape's own stages: GPU palette (per joint) and vertex pass
/// (per vertex) beside a GPU copy of the vertex pass's bytes, CPU f32
/// skinning on one thread beside a CPU copy of its input bytes (both in the
/// `--skinning` blend).
pub const SKIN_STAGES: [&str; 7] = [
    "gpu_skin_palette",
    "gpu_skin_vertices",
    "gpu_skin_copy",
    "gpu_morph",
    "gpu_morph_copy",
    "cpu_skin_1t",
    "cpu_skin_copy_1t",
];

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub device: String,
    pub cpu: String,
    pub threads: usize,
    /// The CPU sampler's lanes ([`crate::bind::Lanes`]) and propagation
    /// kernel ([`crate::cpu::Kernel`]) on this CPU.
    pub cpu_simd: String,
    pub frames: usize,
    pub draw_size: [u32; 2],
    /// MSAA samples of the drawing measurement.
    pub draw_samples: u32,
    /// The drawing options measured with (`--impostors-below`,
    /// `--lod-error`, `--skinning`).
    pub impostors_below: f32,
    pub lod_error: f32,
    pub skinning: String,
    pub results: Vec<Measurement>,
    /// With `--compress-keys`: per animated shape and size, how the
    /// compressed keys are stored.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub keys: Vec<(Shape, usize, KeySummary)>,
}

fn hash(seed: u64, k: u64) -> f64 {
    let mut z = seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

fn small_local(k: u64) -> Local {
    let axis = DVec3::new(hash(1, k) - 0.5, 1.0, hash(2, k) - 0.5).normalize();
    Local::Trs {
        translation: DVec3::new(hash(3, k) - 0.5, 0.05, hash(4, k) - 0.5),
        rotation: DQuat::from_axis_angle(axis, (hash(5, k) - 0.5) * 0.2),
        scale: DVec3::ONE,
    }
}

/// A scene of the given shape with about `nodes` nodes.
pub fn shape_scene(shape: Shape, nodes: usize) -> Result<Scene, SceneError> {
    let n = nodes.max(1);
    let scene_of = |nodes: Vec<Node>| Scene {
        file: format!("bench:{shape:?}").to_lowercase().into(),
        format: crate::scene::Format::Ron,
        nodes,
        roots: vec![0],
        meshes: vec![],
        clips: vec![],
        scene_index: None,
        cameras: Vec::new(),
        skins: vec![],
        textures: vec![],
        warnings: vec![],
    };
    let s = match shape {
        Shape::Crowd => builtin::load("crowd")?.with_crowd((n / 21).max(1) as u64)?,
        Shape::Skinned => {
            let fox = crate::scene::gltf::load_gltf(
                std::path::Path::new("builtin-fox.glb"),
                FOX_GLB,
                &Default::default(),
            )?;
            let per_fox = flat::flatten(&fox).len() + 1;
            let duration = fox.clips.iter().map(|c| c.duration).fold(0.0, f64::max);
            fox.instanced((n / per_fox).max(1) as u64, 250.0, duration)?
        }
        Shape::Morph => {
            let mut cubes = crate::scene::gltf::load_gltf(
                std::path::Path::new("builtin-morph-stress-test.glb"),
                MORPH_GLB,
                &Default::default(),
            )?;
            // Pulse (every target at once) as clip 0, the one bound.
            if let Some(p) = cubes
                .clips
                .iter()
                .position(|c| c.name.as_deref() == Some("Pulse"))
            {
                cubes.clips.swap(0, p);
            }
            let duration = cubes.clips.first().map_or(1.0, |c| c.duration);
            let per_cube = flat::flatten(&cubes).len() + 2;
            cubes.instanced((n / per_cube).max(1) as u64, 6.0, duration)?
        }
        Shape::Chain | Shape::Wide | Shape::Random => {
            let mut nodes: Vec<Node> = (0..n as u64)
                .map(|k| Node::new(None, small_local(k)))
                .collect();
            for i in 1..n {
                let p = match shape {
                    Shape::Chain => i - 1,
                    Shape::Wide => 0,
                    _ => (hash(6, i as u64) * i as f64) as usize,
                };
                nodes[p].children.push(i as u32);
            }
            scene_of(nodes)
        }
    };
    graph::validate(&s)?;
    Ok(s)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

/// Median milliseconds per call of each of `stages`, after one warm-up call
/// each. The stages take turns frame by frame, so a drift in the machine's
/// speed during the run shifts them alike and leaves their ratios fair.
fn time_interleaved<const N: usize>(frames: usize, stages: [&mut dyn FnMut(); N]) -> [f64; N] {
    let mut stages = stages;
    for f in stages.iter_mut() {
        f();
    }
    let mut times: [Vec<f64>; N] = std::array::from_fn(|_| Vec::with_capacity(frames));
    for _ in 0..frames {
        for (f, t) in stages.iter_mut().zip(times.iter_mut()) {
            let start = Instant::now();
            f();
            t.push(start.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.map(median)
}

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
}

/// How [`measure`] runs: frames per figure, and how it draws and skins
/// (the command line's `--msaa`, `--impostors-below`, `--lod-error` and
/// `--skinning`).
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Measured frames per figure (at least 1).
    pub frames: usize,
    pub draw_size: (u32, u32),
    /// Also sample with compressed keys (`*_compressed` stages).
    pub compress_keys: bool,
    /// MSAA samples asked for (the device's largest supported count not
    /// above it is used).
    pub msaa: u32,
    pub impostors_below: f32,
    pub lod_error: f32,
    pub skinning: crate::skin::Skinning,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            frames: 25,
            draw_size: (640, 360),
            compress_keys: false,
            msaa: 4,
            impostors_below: crate::gpu::draw::IMPOSTOR_BELOW_PIXELS,
            lod_error: crate::gpu::draw::LOD_PIXEL_ERROR,
            skinning: crate::skin::Skinning::Linear,
        }
    }
}

/// Measures every stage for one shape and size. Drawing is measured in a
/// context of its own made from `draw_desc`: on lavapipe (Mesa 22.3), once a
/// context has drawn, its compute timestamps come out near zero, so compute
/// and drawing are never timed in the same context.
pub fn measure(
    ctx: &Context,
    draw_desc: Option<&crate::gpu::ContextDesc>,
    shape: Shape,
    nodes: usize,
    opts: &Options,
) -> Result<(Vec<Measurement>, Option<KeySummary>), BenchError> {
    let (frames, compress_keys) = (opts.frames.max(1), opts.compress_keys);
    let scene = shape_scene(shape, nodes)?;
    let flat: Flat = flat::flatten(&scene);
    let n = flat.len();
    let rest: Vec<Affine32> = cpu::locals_f32(&flat.local);
    let bind = |keys| {
        (!scene.clips.is_empty())
            .then(|| Binding::with_keys(&scene, &flat, 0, None, keys))
            .transpose()
            .map(|b| b.map(|b| b.0))
    };
    let binding = bind(Keys::Full)?;
    // The clip as four blended layers, a quarter of a cycle apart.
    let blended = binding
        .as_ref()
        .map(|b| blended_binding(&scene, &flat, b))
        .transpose()?;
    // With `--compress-keys`, the same clip with compressed keys, sampled
    // beside it (`*_compressed` stages).
    let compressed = if compress_keys {
        bind(Keys::Compressed)?
    } else {
        None
    };
    let mut sink = Sink {
        shape,
        nodes: n,
        placements: flat.placement_time.len().min(flat.placements as usize),
        out: Vec::new(),
    };

    measure_cpu(
        &mut sink,
        frames,
        &flat,
        &rest,
        [binding.as_ref(), compressed.as_ref(), blended.as_ref()],
    );

    measure_gpu(
        ctx,
        &mut sink,
        (shape, &scene, &flat, &rest),
        [binding.as_ref(), compressed.as_ref(), blended.as_ref()],
        opts,
    )?;

    // Drawing, for scenes with meshes, at a fixed resolution, in its own context.
    if let Some(desc) = draw_desc
        && scene.meshes.iter().any(|m| !m.primitives.is_empty())
        && ctx.info.rendering
    {
        let dctx = Context::new(desc)?;
        let watch = dctx.validation_watch();
        let draws = measure_draw(
            &dctx,
            &scene,
            &flat,
            binding.as_ref(),
            &Options {
                frames: frames.min(5),
                ..*opts
            },
        );
        drop(dctx);
        let errors = watch.report().errors;
        if errors > 0 {
            return Err(GpuError::ValidationErrors(errors).into());
        }
        if let Some((ms, in_shader, drawn)) = draws? {
            sink.push("gpu_draw", ms, None);
            if let Some(m) = sink.out.last_mut() {
                m.drawn = Some(drawn);
            }
            if let Some(ms) = in_shader {
                sink.push(DRAW_IN_SHADER, ms, None);
            }
        }
    }
    Ok((sink.out, compressed.map(|c| c.keys)))
}

/// The measurements of one shape and size, as they are taken.
struct Sink {
    shape: Shape,
    nodes: usize,
    placements: usize,
    out: Vec<Measurement>,
}

impl Sink {
    fn push(&mut self, stage: &'static str, ms: f64, per_item: Option<(&'static str, f64)>) {
        self.out.push(Measurement {
            shape: self.shape,
            nodes: self.nodes,
            stage,
            ms_per_frame: ms,
            ns_per_node: ms * 1e6 / self.nodes as f64,
            placements: self.placements,
            drawn: None,
            per_item,
        })
    }
}

/// `b`'s clip as [`BLEND_LAYERS`] layers of equal weight, a fraction of a
/// cycle apart.
fn blended_binding(scene: &Scene, flat: &Flat, b: &Binding) -> Result<Binding, BenchError> {
    let layers = (0..BLEND_LAYERS)
        .map(|k| crate::bind::mix::LayerSpec {
            weight: crate::anim::blend::Weight::constant(1.0 / BLEND_LAYERS as f64),
            clock: crate::anim::blend::Clock::From(-(k as f64) * b.duration / BLEND_LAYERS as f64),
            ..crate::bind::mix::LayerSpec::clip(0)
        })
        .collect();
    let spec = crate::bind::mix::MixSpec {
        layers,
        mode: crate::anim::blend::BlendMode::Slerp,
        locomotion: false,
    };
    Ok(Binding::mixed(scene, flat, &spec, None, Keys::Full)?.0)
}

/// The CPU stages: propagation on one thread and on all beside a copy of
/// the same bytes; with a clip, sampling (one thread, all, a whole frame,
/// compressed keys, blended layers).
fn measure_cpu(
    sink: &mut Sink,
    frames: usize,
    flat: &Flat,
    rest: &[Affine32],
    [binding, compressed, blended]: [Option<&Binding>; 3],
) {
    let n = flat.len();
    // CPU: the GPU's f32 formula on one thread and on all, and a copy of the same bytes.
    // The cache-tiled plan is made once per layout, as a caller animating
    // every frame would.
    let plan = cpu::CpuPlan::new(&flat.parent, &flat.level_offsets);
    // One output buffer for both propagations, reused frame after frame.
    let world = std::cell::RefCell::new(Vec::with_capacity(n));
    let mut dst = vec![Affine32::IDENTITY; n];
    let [one, all, copy] = time_interleaved(
        frames,
        [
            &mut || {
                plan.run(&flat.parent, rest, &mut world.borrow_mut());
                std::hint::black_box(&world);
            },
            &mut || {
                plan.run_parallel(&flat.parent, rest, &mut world.borrow_mut());
                std::hint::black_box(&world);
            },
            &mut || {
                dst.copy_from_slice(std::hint::black_box(rest));
                std::hint::black_box(&dst);
            },
        ],
    );
    sink.push("cpu_propagate_1t", one, None);
    sink.push("cpu_propagate_mt", all, None);
    sink.push("cpu_copy_1t", copy, None);

    // CPU sampling (the GPU's f32 formula) into a locals buffer reused
    // frame after frame, on one thread and on all, and a whole CPU frame.
    if let Some(b) = &binding {
        let locals = std::cell::RefCell::new(rest.to_vec());
        let time = std::cell::Cell::new(0.0f32);
        let tick = || {
            time.set(time.get() + 1.0 / 30.0);
            time.get()
        };
        let packed = std::cell::RefCell::new(rest.to_vec());
        let mixed = std::cell::RefCell::new(rest.to_vec());
        let [one, all, frame, one_compressed, one_blend] = time_interleaved(
            frames,
            [
                &mut || {
                    b.sample_into(&mut locals.borrow_mut(), tick(), false);
                    std::hint::black_box(&locals);
                },
                &mut || {
                    b.sample_into(&mut locals.borrow_mut(), tick(), true);
                    std::hint::black_box(&locals);
                },
                &mut || {
                    let mut l = locals.borrow_mut();
                    b.sample_into(&mut l, tick(), false);
                    plan.run(&flat.parent, &l, &mut world.borrow_mut());
                    std::hint::black_box(&world);
                },
                &mut || {
                    if let Some(c) = &compressed {
                        c.sample_into(&mut packed.borrow_mut(), tick(), false);
                        std::hint::black_box(&packed);
                    }
                },
                &mut || {
                    if let Some(m) = &blended {
                        m.sample_into(&mut mixed.borrow_mut(), tick(), false);
                        std::hint::black_box(&mixed);
                    }
                },
            ],
        );
        let per_slot = |ms: f64| Some(("animated slot", ms * 1e6 / b.slots.len().max(1) as f64));
        sink.push("cpu_sample_1t", one, per_slot(one));
        sink.push("cpu_sample_mt", all, per_slot(all));
        sink.push("cpu_frame_1t", frame, None);
        if compressed.is_some() {
            sink.push(
                "cpu_sample_compressed_1t",
                one_compressed,
                per_slot(one_compressed),
            );
        }
        if blended.is_some() {
            sink.push("cpu_blend_1t", one_blend, per_slot(one_blend));
        }
    }
}

/// The GPU stages from timestamps: sampling (full keys, compressed,
/// blended), propagation, a copy kernel of the same bytes, and for the
/// skinned shape the skinning passes.
fn measure_gpu(
    ctx: &Context,
    sink: &mut Sink,
    (shape, scene, flat, rest): (Shape, &Scene, &Flat, &[Affine32]),
    [binding, compressed, blended]: [Option<&Binding>; 3],
    opts: &Options,
) -> Result<(), BenchError> {
    let (frames, n) = (opts.frames.max(1), flat.len());
    // GPU: sampling and propagation from timestamps, and the copy kernel.
    // Guards in creation order: an error destroys what was made.
    let p = Guard::new(
        ctx,
        Propagator::new(ctx, &flat.parent, &flat.level_offsets, rest)?,
    );
    let animator = Guard::new(
        ctx,
        binding
            .map(|b| Animator::new(ctx, b, p.locals_buffer()))
            .transpose()?,
    );
    // The compressed-key and the blended bindings' animators, sampled
    // beside the first.
    let mut extra: Vec<Guard<Option<Animator>>> = Vec::new();
    for b in [compressed, blended] {
        let a = b
            .map(|b| Animator::new(ctx, b, p.locals_buffer()))
            .transpose()?;
        extra.push(Guard::new(ctx, a));
    }
    let copy = Guard::new(ctx, CopyKernel::new(ctx, n)?);
    // Propagation and the copy kernel take turns frame by frame, as the CPU
    // stages do (see `time_interleaved`).
    let (mut sample, mut prop, mut copies) = (Vec::new(), Vec::new(), Vec::new());
    let mut extra_samples: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    let mut failure = None;
    for f in 0..frames + 1 {
        let t = f as f32 / 30.0;
        let times = p
            .run_frame(ctx, animator.as_ref().map(|a| (a, t)))
            .and_then(|times| Ok((times, copy.run(ctx)?)))
            .and_then(|(times, c)| {
                let mut others = [None, None];
                for (o, a) in others.iter_mut().zip(&extra) {
                    if let Some(a) = &**a {
                        *o = p.run_frame(ctx, Some((a, t)))?.sample_ns;
                    }
                }
                Ok((times, c, others))
            });
        match times {
            Ok((t, c, others)) if f > 0 => {
                sample.extend(t.sample_ns.map(|ns| ns / 1e6));
                prop.extend(t.propagate_ns.map(|ns| ns / 1e6));
                copies.extend(c);
                for (v, o) in extra_samples.iter_mut().zip(others) {
                    v.extend(o.map(|ns| ns / 1e6));
                }
            }
            Ok(_) => {}
            Err(e) => {
                failure = Some(e);
                break;
            }
        }
    }
    // Skinning: the GPU passes from timestamps beside a copy kernel of the
    // vertex pass's bytes, and the CPU's f32 linear skinning.
    let skin = if matches!(shape, Shape::Skinned | Shape::Morph) && failure.is_none() {
        Some(measure_skinning(
            ctx,
            scene,
            flat,
            &p,
            animator.as_ref().zip(binding),
            frames,
            opts.skinning,
        ))
    } else {
        None
    };
    drop((copy, extra, animator, p));
    if let Some(e) = failure {
        return Err(e.into());
    }
    let skin_stages = skin.transpose()?.unwrap_or_default();
    if binding.is_some() && !sample.is_empty() {
        sink.push("gpu_sample", median(sample), None);
    }
    let [sample_compressed, sample_blended] = extra_samples;
    if !sample_compressed.is_empty() {
        sink.push("gpu_sample_compressed", median(sample_compressed), None);
    }
    if !sample_blended.is_empty() {
        sink.push("gpu_blend", median(sample_blended), None);
    }
    if !prop.is_empty() {
        sink.push("gpu_propagate", median(prop), None);
    }
    if !copies.is_empty() {
        sink.push("gpu_copy", median(copies), None);
    }
    for (stage, ms, per) in skin_stages {
        sink.push(stage, ms, Some(per));
    }
    Ok(())
}

/// Parses `1k,10k,100k,1M,4M`.
pub fn parse_sizes(s: &str) -> Result<Vec<usize>, String> {
    s.split(',')
        .map(|p| {
            let p = p.trim();
            let (num, mul) = match p.chars().last() {
                Some('k' | 'K') => (&p[..p.len() - 1], 1_000.0),
                Some('m' | 'M') => (&p[..p.len() - 1], 1_000_000.0),
                _ => (p, 1.0),
            };
            let v: f64 = num
                .parse()
                .map_err(|_| format!("--sizes: {p:?} is not a size like 10k or 1M"))?;
            let n = (v * mul).round();
            if !(1.0..=32e6).contains(&n) {
                return Err(format!("--sizes: {p:?} must be between 1 and 32M"));
            }
            Ok(n as usize)
        })
        .collect()
}

/// The CPU's model name (Linux), for the report.
pub fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|v| v.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

fn measure_draw(
    ctx: &Context,
    scene: &Scene,
    flat: &Flat,
    binding: Option<&Binding>,
    opts: &Options,
) -> Result<Option<(f64, Option<f64>, DrawnCounts)>, GpuError> {
    let (frames, draw_size) = (opts.frames, opts.draw_size);
    let worlds = cpu::propagate_f64(&flat.parent, &flat.local);
    let bounds = crate::headless::scene_bounds(scene, flat, &worlds);
    let mut camera = Camera::new();
    if let Some((lo, hi)) = bounds {
        camera.fit(lo, hi);
    }
    let stage = Guard::new(
        ctx,
        Stage::new(
            ctx,
            scene,
            flat,
            binding,
            &crate::gpu::stage::StageDesc {
                color_format: crate::gpu::draw::OFFSCREEN_FORMAT,
                samples: ctx.info.samples(opts.msaa),
                bounds,
                skinning: opts.skinning,
            },
        )?,
    );
    let off = Guard::new(
        ctx,
        Offscreen::new(ctx, draw_size.0, draw_size.1, stage.renderer.samples)?,
    );
    let view = crate::gpu::draw::View {
        impostors_below: opts.impostors_below,
        lod_error: opts.lod_error,
        ..stage.view(&camera, draw_size.0 as f64 / draw_size.1 as f64)
    };
    // With skin-drawn levels, each frame is drawn both ways, in turn.
    let both = stage.renderer.skin_drawn_levels() > 0;
    let (mut draws, mut in_shader) = (Vec::new(), Vec::new());
    let mut result = Ok(());
    'frames: for f in 0..frames + 1 {
        for skin_drawn in [true, false].into_iter().take(1 + usize::from(both)) {
            let view = crate::gpu::draw::View { skin_drawn, ..view };
            result = ctx.submit_and_wait("bench draw", |cmd| {
                stage.record_compute_own(ctx, cmd, f as f32 / 30.0);
                off.record(ctx, cmd, &stage.renderer, &view, None);
                stage.propagator.record_end_timestamp(ctx, cmd);
            });
            if result.is_err() {
                break 'frames;
            }
            if f > 0
                && let Some(t) = stage.propagator.read_frame_times(ctx)
            {
                [&mut in_shader, &mut draws][usize::from(skin_drawn)].push(t[2]);
            }
        }
    }
    result?;
    let d = stage.renderer.read_drawn(ctx)?;
    let counts = DrawnCounts {
        full: d.full,
        simplified: d.simplified,
        impostors: d.impostors,
        meshes: stage.renderer.instance_count,
        triangles: d.triangles,
        vertices: d.vertices,
        skin_drawn: d.skin_drawn,
    };
    let in_shader = (!in_shader.is_empty()).then(|| median(in_shader));
    Ok((!draws.is_empty()).then(|| (median(draws), in_shader, counts)))
}

/// One skinning stage: its name, ms per frame, and (item, ns per item).
type SkinStage = (&'static str, f64, (&'static str, f64));

/// The skinning stages of [`SKIN_STAGES`].
fn measure_skinning(
    ctx: &Context,
    scene: &Scene,
    flat: &Flat,
    p: &Propagator,
    anim: Option<(&Animator, &Binding)>,
    frames: usize,
    mode: crate::skin::Skinning,
) -> Result<Vec<SkinStage>, BenchError> {
    use crate::{gpu::skin::Skinner, skin};
    let drawn = skin::drawn_primitives(scene, flat)?;
    let morphs = crate::bind::morph::Morphs::new(scene, flat, anim.map(|a| a.1))?;
    let animator = anim.map(|a| a.0);
    // Morph targets the vertex pass adds, summed over its vertices.
    let targets: u64 = drawn
        .iter()
        .filter(|d| d.skin.is_some())
        .map(|d| {
            let p = &scene.meshes[d.mesh as usize].primitives[d.primitive];
            (p.positions.len() * p.targets.len()) as u64
        })
        .sum();
    let Some(skinner) = Skinner::new(ctx, scene, (&drawn, &morphs), p.worlds_buffer(), mode, true)?
    else {
        return Ok(Vec::new());
    };
    let (entries, vertices) = skinner.counts();
    // The vertex pass (the compute mirror of the draw's vertex shader) reads
    // a 64-byte record and writes a 16-byte position per vertex: a copy
    // kernel of 96-byte items (48 in, 48 out), 5/6 of one per vertex. A
    // morphed vertex also reads 32 bytes of deltas and a 4-byte weight a
    // target.
    let skinner = Guard::new(ctx, skinner);
    let bytes = 80 * vertices as u64 + 36 * targets;
    let copy = Guard::new(ctx, CopyKernel::new(ctx, bytes.div_ceil(96) as usize)?);
    let (mut palette, mut verts, mut copies) = (Vec::new(), Vec::new(), Vec::new());
    let mut failure = None;
    for f in 0..frames + 1 {
        let times = skinner
            .run_timed(ctx, p, animator.map(|a| (a, f as f32 / 30.0)))
            .and_then(|t| Ok((t, copy.run(ctx)?)));
        match times {
            Ok((Some([a, b]), c)) if f > 0 => {
                palette.push(a);
                verts.push(b);
                copies.extend(c);
            }
            Ok(_) => {}
            Err(e) => {
                failure = Some(e);
                break;
            }
        }
    }
    drop((copy, skinner));
    if let Some(e) = failure {
        return Err(e.into());
    }
    let mut out = Vec::new();
    let per = |ms: f64, n: u32| ms * 1e6 / n.max(1) as f64;
    let morphed = targets > 0;
    let per_target = |ms: f64| ms * 1e6 / targets.max(1) as f64;
    if !palette.is_empty() {
        let (a, b) = (median(palette), median(verts));
        out.push(("gpu_skin_palette", a, ("joint", per(a, entries))));
        out.push(("gpu_skin_vertices", b, ("vertex", per(b, vertices))));
        if morphed {
            out.push(("gpu_morph", b, ("vertex·target", per_target(b))));
        }
    }
    if !copies.is_empty() {
        let c = median(copies);
        out.push(("gpu_skin_copy", c, ("vertex", per(c, vertices))));
        if morphed {
            out.push(("gpu_morph_copy", c, ("vertex·target", per_target(c))));
        }
    }
    // CPU: f32 skinning (morphed first, at the weights of time 0) of every
    // placement from the rest pose's worlds, beside a copy of the vertex
    // data it reads.
    let worlds = cpu::propagate_f32(&flat.parent, &cpu::locals_f32(&flat.local));
    let weights = morphs.weights_f32(anim.map(|a| a.1), 0.0);
    let mut sink = Vec::with_capacity(vertices as usize);
    let src: Vec<u8> = drawn
        .iter()
        .filter(|d| d.skin.is_some())
        .flat_map(|d| {
            let p = &scene.meshes[d.mesh as usize].primitives[d.primitive];
            bytemuck::cast_slice::<[f32; 3], u8>(&p.positions)
                .iter()
                .chain(bytemuck::cast_slice::<[u32; 8], u8>(&p.joints))
                .chain(bytemuck::cast_slice::<[f32; 8], u8>(&p.weights))
                .chain(
                    p.targets
                        .iter()
                        .flat_map(|t| bytemuck::cast_slice::<[f32; 3], u8>(&t.positions)),
                )
                .copied()
                .collect::<Vec<u8>>()
        })
        .collect();
    let mut dst = vec![0u8; src.len()];
    let [cpu_skin, cpu_copy] = time_interleaved(
        frames,
        [
            &mut || {
                sink.clear();
                for d in drawn.iter().filter(|d| d.skin.is_some()) {
                    let w = morphs.of(&weights, d.slot);
                    sink.extend(skin::morphed_positions_f32(scene, d, &worlds, mode, w));
                }
                std::hint::black_box(&sink);
            },
            &mut || {
                dst.copy_from_slice(std::hint::black_box(&src));
                std::hint::black_box(&dst);
            },
        ],
    );
    out.push(("cpu_skin_1t", cpu_skin, ("vertex", per(cpu_skin, vertices))));
    out.push((
        "cpu_skin_copy_1t",
        cpu_copy,
        ("vertex", per(cpu_copy, vertices)),
    ));
    Ok(out)
}

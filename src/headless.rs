//! Headless rendering: one frame of a scene — animation, propagation and the
//! instanced draws, in one command buffer — into an offscreen image, written
//! to a PNG atomically (a temporary file in the same folder, then a rename).

use std::{
    collections::HashMap,
    path::{Path, PathBuf},
};

use glam::{DAffine3, DVec3};

use crate::{
    bind::Binding,
    camera::Camera,
    flat::{Flat, NOT_A_CELL},
    gpu::{
        Context, GpuError,
        draw::{Offscreen, View},
        stage::Stage,
    },
    mesh::Mesh,
    scene::Scene,
};

/// Bounds of every drawn mesh instance (or of the node positions when
/// nothing is drawn) in the given world transforms. A skinned mesh is
/// bounded where its joints put it: each joint's world applied to the box
/// of the vertices it weighs ([`crate::skin::joint_bind_points`]), which
/// holds every linearly blended vertex.
pub fn scene_bounds(scene: &Scene, flat: &Flat, worlds: &[DAffine3]) -> Option<(DVec3, DVec3)> {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    let mut any = false;
    let mut add_box = |w: &DAffine3, (a, b): (DVec3, DVec3)| {
        for k in 0..8 {
            let c = DVec3::new(
                if k & 1 == 0 { a.x } else { b.x },
                if k & 2 == 0 { a.y } else { b.y },
                if k & 4 == 0 { a.z } else { b.z },
            );
            let p = w.transform_point3(c);
            lo = lo.min(p);
            hi = hi.max(p);
        }
        any = true;
    };
    let mesh_bounds: Vec<Option<(DVec3, DVec3)>> = scene.meshes.iter().map(mesh_box).collect();
    // Skinned slots: per joint (then the node's own frame) the box of the
    // points it moves, per (mesh, skin).
    let mut skinned = vec![false; flat.len()];
    if !scene.skins.is_empty()
        && let Ok(drawn) = crate::skin::drawn_primitives(scene, flat)
    {
        let mut boxes: HashMap<(u32, u32), Vec<Option<Box3>>> = HashMap::new();
        for d in &drawn {
            let Some((skin, joints)) = &d.skin else {
                continue;
            };
            if std::mem::replace(&mut skinned[d.slot], true) {
                continue;
            }
            let per_joint = boxes.entry((d.mesh, *skin)).or_insert_with(|| {
                crate::skin::joint_bind_points(scene, d.mesh, *skin)
                    .iter()
                    .map(|pts| points_box(pts))
                    .collect()
            });
            let frames = joints.iter().copied().chain([d.slot]);
            let g = DVec3::splat(morph_reach(scene, d.node, d.mesh));
            for (slot, b) in frames.zip(per_joint.iter()) {
                if let Some((lo, hi)) = b {
                    add_box(&worlds[slot], (*lo - g, *hi + g));
                }
            }
        }
    }
    let draws_meshes = scene.meshes.iter().any(|m| !m.primitives.is_empty());
    for (slot, src) in flat.source.iter().enumerate() {
        if skinned[slot] {
            continue;
        }
        let w = &worlds[slot];
        let mesh = if src.cell == NOT_A_CELL {
            scene.nodes[src.node as usize].mesh
        } else {
            None
        };
        match mesh.and_then(|m| mesh_bounds[m as usize]) {
            Some(b) => add_box(w, b),
            None if !draws_meshes => add_box(w, (DVec3::ZERO, DVec3::ZERO)),
            None => {}
        }
    }
    (any && lo.is_finite() && hi.is_finite()).then_some((lo, hi))
}

/// How far morph targets can move a vertex of `mesh` on `node`, in the
/// mesh's frame: `Σₖ wₖ·max|δₖ|`, `wₖ` bounding target k's weight (the
/// mesh's and the node's weights, and every clip's weight channel on the
/// node, its cubic tangents' reach included). 0 without targets.
fn morph_reach(scene: &Scene, node: u32, mesh: u32) -> f64 {
    let m = &scene.meshes[mesh as usize];
    let targets = m.weights.len();
    if targets == 0 {
        return 0.0;
    }
    let mut w: Vec<f64> = m.weights.iter().map(|x| (*x as f64).abs()).collect();
    let n = &scene.nodes[node as usize];
    for (k, x) in n.weights.iter().flatten().enumerate().take(targets) {
        w[k] = w[k].max((*x as f64).abs());
    }
    for c in scene.clips.iter().filter_map(|c| c.weights_of(node)) {
        for (k, r) in c.reach().into_iter().enumerate().take(targets) {
            w[k] = w[k].max(r);
        }
    }
    let longest = |d: &[[f32; 3]]| {
        d.iter()
            .map(|v| DVec3::from_array(v.map(f64::from)).length())
            .fold(0.0, f64::max)
    };
    (0..targets)
        .map(|k| {
            let delta = (m.primitives.iter())
                .filter_map(|p| p.targets.get(k))
                .map(|t| longest(&t.positions))
                .fold(0.0, f64::max);
            w[k] * delta
        })
        .sum()
}

/// An axis-aligned box `(lo, hi)`.
type Box3 = (DVec3, DVec3);

/// The box of `points`; `None` when there are none.
fn points_box(points: &[DVec3]) -> Option<Box3> {
    (!points.is_empty()).then(|| {
        points.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        )
    })
}

fn mesh_box(m: &Mesh) -> Option<(DVec3, DVec3)> {
    let mut out: Option<(DVec3, DVec3)> = None;
    for p in &m.primitives {
        if let Some((a, b)) = p.bounds() {
            let (a, b) = (
                DVec3::from_array(a.map(f64::from)),
                DVec3::from_array(b.map(f64::from)),
            );
            out = Some(match out {
                Some((lo, hi)) => (lo.min(a), hi.max(b)),
                None => (a, b),
            });
        }
    }
    out
}

/// A finished headless render.
#[derive(Debug, Clone)]
pub struct Rendered {
    pub path: PathBuf,
    pub width: u32,
    pub height: u32,
    pub instances: u64,
    pub triangles: u64,
    pub gpu_sample_ms: Option<f64>,
    pub gpu_propagate_ms: Option<f64>,
    pub gpu_draw_ms: Option<f64>,
    pub samples: u32,
    /// What survived culling: in full and as impostors.
    pub drawn: crate::gpu::draw::Drawn,
    /// With `color_by_error`: the heat map over all frames.
    pub heat: Option<Heat>,
    /// The last frame's camera (a scene camera moves with its node).
    pub camera: Camera,
}

/// One offscreen frame: what the camera sees of the scene (whose box is
/// `bounds`, for the ground grid) at global time `time`.
#[derive(Debug, Clone, Copy)]
pub struct Shot<'a> {
    pub camera: &'a Camera,
    pub bounds: Option<(DVec3, DVec3)>,
    pub size: (u32, u32),
    pub time: f64,
    /// MSAA samples (the device's largest supported count not above this).
    pub samples: u32,
    /// Impostors below this radius in pixels
    /// ([`crate::gpu::draw::IMPOSTOR_BELOW_PIXELS`]; 0: never).
    pub impostors_below: f32,
    /// Level-of-detail error in pixels ([`crate::gpu::draw::LOD_PIXEL_ERROR`]).
    pub lod_error: f32,
    /// How skinned meshes blend their joints.
    pub skinning: crate::skin::Skinning,
    /// How materials are lit.
    pub shading: crate::mesh::Shading,
    /// Skin each drawn skinned placement's distinct vertices once
    /// ([`crate::gpu::draw::View::skin_drawn`]; `false`: blend every drawn
    /// vertex in the vertex shader).
    pub skin_drawn: bool,
    /// Tint each drawn placement by its GPU error over its tolerance (the
    /// error heat map, [`crate::gpu::draw::heat_tint`]).
    pub color_by_error: bool,
    /// A scene camera and its node's slot: every frame the camera is
    /// placed at the slot's GPU world at that frame's time, with its lens
    /// at that time ([`scene_camera_frame`]).
    pub follow: Option<(u32, usize)>,
}

impl<'a> Shot<'a> {
    /// A shot of `size` pixels through `camera` at time 0 with the
    /// defaults: no ground box, 4× MSAA, impostors and levels of detail at
    /// their default pixel sizes, linear skinning, tints as authored.
    pub fn new(camera: &'a Camera, size: (u32, u32)) -> Shot<'a> {
        Shot {
            camera,
            bounds: None,
            size,
            time: 0.0,
            samples: 4,
            impostors_below: crate::gpu::draw::IMPOSTOR_BELOW_PIXELS,
            lod_error: crate::gpu::draw::LOD_PIXEL_ERROR,
            skinning: crate::skin::Skinning::Linear,
            shading: crate::mesh::Shading::Pbr,
            skin_drawn: true,
            color_by_error: false,
            follow: None,
        }
    }
}

/// Renders one frame and writes it to `path` as PNG.
pub fn render_png(
    ctx: &Context,
    scene: &Scene,
    flat: &Flat,
    binding: Option<&Binding>,
    shot: &Shot,
    path: &Path,
) -> Result<Rendered, RenderError> {
    let (pixels, stats) = render_pixels(ctx, scene, flat, binding, shot)?;
    write_png_atomically(path, shot.size.0, shot.size.1, &pixels)?;
    Ok(Rendered {
        path: path.to_path_buf(),
        ..stats
    })
}

/// Renders one frame and returns its RGBA8 (sRGB) pixels.
pub fn render_pixels(
    ctx: &Context,
    scene: &Scene,
    flat: &Flat,
    binding: Option<&Binding>,
    shot: &Shot,
) -> Result<(Vec<u8>, Rendered), RenderError> {
    let mut out = None;
    let stats = render_frames(ctx, scene, flat, binding, shot, &[shot.time], |_, px| {
        out = Some(px);
        Ok(())
    })?;
    Ok((out.expect("one frame rendered"), stats))
}

/// Renders `shot` at each time of `times` with one set of GPU objects,
/// handing frame `i`'s RGBA8 (sRGB) pixels to `each(i, pixels)` as it is
/// read back; stops at the first error. The statistics are the last
/// frame's.
pub fn render_frames(
    ctx: &Context,
    scene: &Scene,
    flat: &Flat,
    binding: Option<&Binding>,
    shot: &Shot,
    times: &[f64],
    mut each: impl FnMut(usize, Vec<u8>) -> Result<(), RenderError>,
) -> Result<Rendered, RenderError> {
    let &Shot {
        camera,
        bounds,
        size: (width, height),
        time: _,
        samples,
        impostors_below,
        lod_error,
        skinning: _,
        shading,
        skin_drawn,
        color_by_error,
        follow,
    } = shot;
    let samples = ctx.info.samples(samples);
    let mut stage = crate::gpu::Guard::new(
        ctx,
        Stage::new(
            ctx,
            scene,
            flat,
            binding,
            &crate::gpu::stage::StageDesc {
                color_format: crate::gpu::draw::OFFSCREEN_FORMAT,
                samples,
                bounds,
                skinning: shot.skinning,
            },
        )?,
    );
    let offscreen = crate::gpu::Guard::new(
        ctx,
        Offscreen::new(ctx, width, height, stage.renderer.samples)?,
    );
    let aspect = width as f64 / height as f64;
    let view_of = |stage: &Stage, c: &Camera| View {
        impostors_below,
        lod_error,
        shading,
        skin_drawn,
        ..stage.view(c, aspect)
    };
    let mut camera = *camera;
    let mut view = view_of(&stage, &camera);
    let mut stats = Rendered {
        path: PathBuf::new(),
        width,
        height,
        instances: stage.renderer.instance_count,
        triangles: stage.renderer.triangle_count,
        gpu_sample_ms: None,
        gpu_propagate_ms: None,
        gpu_draw_ms: None,
        samples: stage.renderer.samples,
        drawn: Default::default(),
        heat: color_by_error.then(Heat::default),
        camera,
    };
    let drawn_slots: Vec<usize> = if color_by_error {
        (0..flat.len())
            .filter(|&i| scene.nodes[flat.source[i].node as usize].mesh.is_some())
            .collect()
    } else {
        Vec::new()
    };
    let mut result = Ok(());
    for (i, &time) in times.iter().enumerate() {
        if let Some(followed) = follow {
            let of = (scene, flat, binding);
            match scene_camera_frame(ctx, &stage, of, followed, bounds, time) {
                Ok(c) => {
                    camera = c;
                    view = view_of(&stage, &camera);
                }
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
        }
        if let Some(heat) = &mut stats.heat {
            let coloured = gpu_error_ratios(ctx, &stage, scene, flat, binding, time).and_then(
                |(_, ratios)| {
                    for &s in &drawn_slots {
                        heat.worst = heat.worst.max(ratios[s]);
                        heat.over += usize::from(ratios[s] >= 1.0 || ratios[s].is_nan());
                    }
                    heat.slots += drawn_slots.len();
                    stage
                        .renderer
                        .recolor(ctx, &|s| Some(crate::gpu::draw::heat_tint(ratios[s])))
                },
            );
            if let Err(e) = coloured {
                result = Err(e.into());
                break;
            }
        }
        animate_materials(scene, flat, binding, &stage.renderer, time);
        let pixels = ctx
            .submit_and_wait("render", |cmd| {
                stage.record_compute_own(ctx, cmd, time as f32);
                offscreen.record(ctx, cmd, &stage.renderer, &view, None);
                stage.propagator.record_end_timestamp(ctx, cmd);
            })
            .and_then(|_| offscreen.pixels(ctx));
        let pixels = match pixels {
            Ok(p) => p,
            Err(e) => {
                result = Err(e.into());
                break;
            }
        };
        result = each(i, pixels);
        if result.is_err() {
            break;
        }
    }
    stats.camera = camera;
    // The last frame's timestamps and counts, read once.
    if result.is_ok() {
        let times = stage.propagator.read_frame_times(ctx);
        stats.gpu_sample_ms = times.map(|t| t[0]).filter(|_| binding.is_some());
        stats.gpu_propagate_ms = times.map(|t| t[1]);
        stats.gpu_draw_ms = times.map(|t| t[2]);
        stats.drawn = stage.renderer.read_drawn(ctx).unwrap_or_default();
    }
    result.map(|()| stats)
}

/// The scene camera that `key` names (its index or its name) and the slot
/// of the first node that places it; an error names what the scene has.
pub fn find_scene_camera(scene: &Scene, flat: &Flat, key: &str) -> Result<(u32, usize), String> {
    let cams = &scene.cameras;
    let listed = || {
        if cams.is_empty() {
            format!("{} has no cameras", scene.file.display())
        } else {
            let names: Vec<String> = cams
                .iter()
                .enumerate()
                .map(|(i, c)| match &c.name {
                    Some(n) => format!("{i} {n:?}"),
                    None => i.to_string(),
                })
                .collect();
            format!("{} has cameras {}", scene.file.display(), names.join(", "))
        }
    };
    let index = match key.parse::<usize>() {
        Ok(i) if i < cams.len() => i,
        Ok(i) => return Err(format!("--camera gltf:{i}: out of range; {}", listed())),
        Err(_) => cams
            .iter()
            .position(|c| c.name.as_deref() == Some(key))
            .ok_or_else(|| format!("--camera gltf:{key}: no camera of that name; {}", listed()))?,
    } as u32;
    let slot = (0..flat.len())
        .find(|&s| scene.nodes[flat.source[s].node as usize].camera == Some(index))
        .ok_or_else(|| {
            format!(
                "--camera gltf:{key}: camera {index} is placed by no node of the scene shown{}",
                scene
                    .scene_index
                    .map(|(i, n)| format!(" (scene {i} of {n}; --scene N picks another)"))
                    .unwrap_or_default()
            )
        })?;
    Ok((index, slot))
}

/// Scene camera `camera` (placed by `slot`) at global `time`: its lens at
/// that time ([`scene_lens`]) at the slot's GPU world, from a compute frame
/// of its own; `camera` here gives the lens's fallback.
pub fn scene_camera_frame(
    ctx: &Context,
    stage: &Stage,
    (scene, flat, binding): (&Scene, &Flat, Option<&Binding>),
    (camera, slot): (u32, usize),
    bounds: Option<(DVec3, DVec3)>,
    time: f64,
) -> Result<Camera, RenderError> {
    let lens = scene_lens(scene, flat, binding, (camera, slot), time);
    let world = gpu_world_at(ctx, stage, slot, time as f32)?.to_daffine();
    crate::camera::scene_camera_at(&world, lens, bounds).ok_or_else(|| {
        RenderError::Camera(format!(
            "camera {camera}'s node (slot {slot}) has a degenerate world at t = {time} s: {world:?}"
        ))
    })
}

/// Scene camera `camera`'s lens at global `time`: with the animated lens
/// properties of what its slot's placement plays, its clip or its blended
/// layers ([`Binding::property_layers`], [`Scene::lens_blended`]); the
/// file's lens where the animated numbers make it invalid (warned once).
pub fn scene_lens(
    scene: &Scene,
    flat: &Flat,
    binding: Option<&Binding>,
    (camera, slot): (u32, usize),
    time: f64,
) -> crate::camera::Lens {
    use std::sync::atomic::{AtomicBool, Ordering};
    static WARNED: AtomicBool = AtomicBool::new(false);
    let fixed = scene.cameras[camera as usize].lens;
    let animated = scene
        .clips
        .iter()
        .any(|c| c.lenses.iter().any(|l| l.camera == camera));
    let Some(b) = binding.filter(|_| animated) else {
        return fixed;
    };
    let warn = |why: &str| {
        if !WARNED.swap(true, Ordering::Relaxed) {
            eprintln!("warning: camera {camera}: {why}; drawing its lens as the file sets it");
        }
    };
    let (mode, layers) = b.property_layers(flat, flat.source[slot].placement, time);
    let (lens, dropped) = scene.lens_blended(camera, &layers, mode);
    if dropped {
        warn(&format!("its animated lens is invalid at t = {time} s"));
    }
    lens
}

/// Sets the renderer's animated glTF materials (`KHR_animation_pointer`)
/// to their state at global `time`: what placement 0 plays (materials are
/// shared by every placement), its clip or its blended layers
/// ([`Binding::property_layers`], [`Scene::material_blended`]).
pub fn animate_materials(
    scene: &Scene,
    flat: &Flat,
    binding: Option<&Binding>,
    renderer: &crate::gpu::draw::Renderer,
    time: f64,
) {
    let Some(b) = binding else {
        return;
    };
    if renderer.animated_materials().is_empty() || b.placements.is_empty() {
        return;
    }
    let (mode, layers) = b.property_layers(flat, 0, time);
    renderer.set_material_states(&|m| scene.material_blended(m, &layers, mode));
}

/// Once the frames in flight are done, a compute frame of its own
/// (animation and propagation) at global `time`, its worlds left on the GPU.
fn compute_frame_at(ctx: &Context, stage: &Stage, time: f32) -> Result<(), GpuError> {
    ctx.wait_idle()?;
    stage
        .propagator
        .run_frame(ctx, stage.animator.as_ref().map(|a| (a, time)))?;
    Ok(())
}

/// One slot's GPU world transform at global `time` ([`compute_frame_at`],
/// one world read back).
pub fn gpu_world_at(
    ctx: &Context,
    stage: &Stage,
    slot: usize,
    time: f32,
) -> Result<crate::math::Affine32, GpuError> {
    compute_frame_at(ctx, stage, time)?;
    stage.propagator.read_world(ctx, slot)
}

/// The GPU's world transforms at global `time` ([`compute_frame_at`], every
/// world read back).
pub fn gpu_worlds_at(
    ctx: &Context,
    stage: &Stage,
    time: f32,
) -> Result<Vec<crate::math::Affine32>, GpuError> {
    compute_frame_at(ctx, stage, time)?;
    stage.propagator.read_worlds(ctx)
}

/// The GPU's world transforms at global `time` ([`gpu_worlds_at`]) and, per slot, their worst error over the tolerance
/// against the f64 reference ([`crate::compare::error_ratios`], the bounds
/// `validate` uses).
pub fn gpu_error_ratios(
    ctx: &Context,
    stage: &Stage,
    scene: &Scene,
    flat: &Flat,
    binding: Option<&Binding>,
    time: f64,
) -> Result<(Vec<crate::math::Affine32>, Vec<f64>), GpuError> {
    let worlds = gpu_worlds_at(ctx, stage, time as f32)?;
    let locals = match binding {
        Some(b) => b.locals_f64(&scene.clips, flat, time),
        None => flat.local.clone(),
    };
    let reference = crate::cpu::propagate_f64(&flat.parent, &locals);
    let sampled = binding.map_or_else(Vec::new, |b| b.local_errors(&scene.clips, flat, time));
    let bounds = crate::compare::error_bounds(&flat.parent, &locals, &reference, &sampled);
    let ratios = crate::compare::error_ratios(&reference, &bounds, &worlds);
    Ok((worlds, ratios))
}

/// One slot checked against the f64 reference at global `time`: its f64
/// local, its f64 world and the errors of `world` (its GPU world) against
/// their tolerances, the same numbers as a whole-scene check (bounds depend
/// only on a slot's ancestors), computed along its chain of ancestors
/// alone, so its cost grows with the slot's depth, not the scene's size.
pub fn slot_check(
    scene: &Scene,
    flat: &Flat,
    binding: Option<&Binding>,
    time: f64,
    slot: usize,
    world: &crate::math::Affine32,
) -> (DAffine3, DAffine3, crate::compare::SlotErrors) {
    let mut chain = vec![slot];
    while let Some(&p) = chain.last().map(|&s| &flat.parent[s])
        && p != crate::flat::ROOT
    {
        chain.push(p as usize);
    }
    chain.reverse();
    let parent: Vec<u32> = (0..chain.len() as u32)
        .map(|i| i.checked_sub(1).unwrap_or(crate::flat::ROOT))
        .collect();
    let locals: Vec<DAffine3> = chain
        .iter()
        .map(|&s| {
            binding
                .and_then(|b| b.slot_local_f64(&scene.clips, flat, s, time))
                .unwrap_or(flat.local[s])
        })
        .collect();
    let sampled: Vec<(usize, crate::bind::LocalError)> = chain
        .iter()
        .enumerate()
        .filter_map(|(i, &s)| {
            binding
                .and_then(|b| b.slot_local_error(&scene.clips, flat, s, time))
                .map(|e| (i, e))
        })
        .collect();
    let reference = crate::cpu::propagate_f64(&parent, &locals);
    let bounds = crate::compare::error_bounds(&parent, &locals, &reference, &sampled);
    let last = chain.len() - 1;
    let errors = crate::compare::slot_errors(&reference[last], &bounds[last], world);
    (locals[last], reference[last], errors)
}

/// The heat map's summary over the frames rendered: the worst ratio of a
/// slot holding a mesh, and how many such slot-frames are at or over
/// their tolerance, of how many.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Heat {
    pub worst: f64,
    pub over: usize,
    pub slots: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot encode {}: {source}", path.display())]
    Encode {
        path: PathBuf,
        source: png::EncodingError,
    },
    /// A scene camera that cannot be placed.
    #[error("{0}")]
    Camera(String),
}

/// Writes RGBA8 pixels as a PNG: to a temporary file beside `path`, then
/// renamed over it, so a reader never sees a half-written file.
pub fn write_png_atomically(
    path: &Path,
    width: u32,
    height: u32,
    rgba: &[u8],
) -> Result<(), RenderError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "render.png".into());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let werr = |source| RenderError::Write {
        path: path.to_path_buf(),
        source,
    };
    let write = || -> Result<(), RenderError> {
        let file = std::fs::File::create(&tmp).map_err(werr)?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let eerr = |source| RenderError::Encode {
            path: path.to_path_buf(),
            source,
        };
        let mut w = enc.write_header().map_err(eerr)?;
        w.write_image_data(rgba).map_err(eerr)?;
        w.finish().map_err(eerr)?;
        std::fs::rename(&tmp, path).map_err(werr)
    };
    let r = write();
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

const FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans-subset.ttf");

/// Registers the compiled-in font with plotters (as "sans-serif"), once.
pub fn register_font() {
    static FONTS: std::sync::Once = std::sync::Once::new();
    FONTS.call_once(|| {
        // The font is compiled in and known to parse (a test draws a plot).
        let _ =
            plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT);
    });
}

/// Paints the error heat map's legend into the bottom-left corner of an
/// RGBA8 image `width × height`: the colour ramp of
/// [`crate::gpu::draw::HEAT`] from error / tolerance 0 to ≥ 1, labelled.
/// Images too small for it are left as they are.
pub fn heat_legend(pixels: &mut [u8], width: u32, height: u32) {
    let (w, h) = (220u32, 46u32);
    if width < w + 16 || height < h + 16 || pixels.len() != (width * height * 4) as usize {
        return;
    }
    register_font();
    use plotters::prelude::*;
    let (x0, y0) = (8u32, height - h - 8);
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    for y in 0..h {
        for x in 0..w {
            let i = (((y0 + y) * width + x0 + x) * 4) as usize;
            let o = ((y * w + x) * 3) as usize;
            rgb[o..o + 3].copy_from_slice(&pixels[i..i + 3]);
        }
    }
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        let _ = root.fill(&RGBColor(245, 245, 245));
        let (bx, by, bw, bh) = (10i32, 6i32, 200i32, 14i32);
        for x in 0..bw {
            let c = crate::gpu::draw::heat_rgb(x as f64 / (bw - 1) as f64);
            let _ = root.draw(&Rectangle::new(
                [(bx + x, by), (bx + x + 1, by + bh)],
                RGBColor(c[0], c[1], c[2]).filled(),
            ));
        }
        let style = ("sans-serif", 12).into_font().color(&BLACK);
        for (t, label) in [(0.0, "0"), (0.5, "0.5"), (1.0, "1+")] {
            let x = bx + (t * (bw - 1) as f64) as i32;
            let _ = root.draw(&Text::new(label, (x - 4, by + bh + 2), style.clone()));
        }
        let _ = root.draw(&Text::new(
            "GPU error / tolerance",
            (bx + 48, by + bh + 14),
            style,
        ));
    }
    for y in 0..h {
        for x in 0..w {
            let i = (((y0 + y) * width + x0 + x) * 4) as usize;
            let o = ((y * w + x) * 3) as usize;
            pixels[i..i + 3].copy_from_slice(&rgb[o..o + 3]);
            pixels[i + 3] = 255;
        }
    }
}

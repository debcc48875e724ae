//! `orrery info SCENE`: nodes, placements, depth, nodes per level, meshes,
//! bytes on the GPU; every clip with its duration, channels and
//! interpolations; for SQUAD and FITTED rotation channels, the
//! angular-acceleration energy of slerp, squad and the fitted spline.

use std::{io::Write, process::ExitCode};

use super::{Failure, common::load};
use crate::{bind::Binding, flat, scene::Scene};

/// Nodes, placements, depth, nodes per level, meshes, animations.
#[derive(clap::Args)]
pub struct Args {
    scene: String,
    /// glTF scene index (default: the file's default scene).
    #[arg(long = "scene", value_name = "N")]
    scene_index: Option<usize>,
}

pub fn exec(args: Args) -> Result<ExitCode, Failure> {
    let scene = load(&args.scene, args.scene_index)?;
    super::common::check_host_memory(&scene, super::common::INFO_BYTES_PER_NODE)?;
    let mut out = std::io::stdout().lock();
    write_info(&mut out, &scene)?;
    Ok(ExitCode::SUCCESS)
}

/// The shape of a scene and what it needs on the GPU: the numbers `info`
/// prints before the meshes and clips.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    pub source_nodes: usize,
    pub roots: usize,
    /// Instances and grid cells.
    pub placements: usize,
    /// Flattened slots.
    pub nodes: usize,
    /// Slots per level.
    pub widths: Vec<usize>,
    /// Parent, local and world per slot.
    pub bytes_per_node: usize,
    /// The first clip's animated-slot records.
    pub animation_record_bytes: usize,
    /// The first clip's keys, rest poses and placement clocks.
    pub key_bytes: usize,
    /// Mesh placement lists, source and visible.
    pub placement_list_bytes: usize,
    /// Meshes with their batch copies.
    pub mesh_bytes: usize,
}

impl Shape {
    pub fn of(scene: &Scene) -> Shape {
        Shape::of_flat(scene, &flat::flatten(scene))
    }

    /// [`Shape::of`] a scene already flattened.
    pub fn of_flat(scene: &Scene, flat: &flat::Flat) -> Shape {
        let widths = (0..flat.levels())
            .map(|l| flat.level_range(l).len())
            .collect();
        let (animation_record_bytes, key_bytes) = match (!scene.clips.is_empty())
            .then(|| Binding::new(scene, flat, 0, None))
            .and_then(Result::ok)
        {
            Some((b, _)) => (
                b.slots.len() * std::mem::size_of::<crate::bind::AnimSlot>(),
                b.channels.len() * 16
                    + b.times.len() * 4
                    + b.values.len() * 16
                    + b.rest.len() * 48
                    + b.placements.len() * 8,
            ),
            None => (0, 0),
        };
        let (placement_list_bytes, mesh_bytes) = crate::gpu::draw::device_bytes(scene, flat);
        Shape {
            source_nodes: scene.nodes.len(),
            roots: scene.roots.len(),
            placements: flat.placements as usize,
            nodes: flat.len(),
            widths,
            bytes_per_node: 4 + 2 * std::mem::size_of::<crate::math::Affine32>(),
            animation_record_bytes,
            key_bytes,
            placement_list_bytes,
            mesh_bytes,
        }
    }

    /// Device memory in all: per-slot arrays, the first clip's packed keys
    /// and records, the placement lists and the shared meshes.
    pub fn total_bytes(&self) -> usize {
        self.bytes_per_node * self.nodes
            + self.animation_record_bytes
            + self.key_bytes
            + self.placement_list_bytes
            + self.mesh_bytes
    }
}

/// Writes the report of `scene` to `out`.
pub fn write_info(out: &mut dyn Write, scene: &Scene) -> anyhow::Result<()> {
    let flat = flat::flatten(scene);
    let shape = Shape::of_flat(scene, &flat);
    writeln!(out, "scene: {}", scene.file.display())?;
    if let Some((i, n)) = scene.scene_index {
        writeln!(out, "glTF scene: {i} of {n} (0-based)")?;
    }
    write_shape(out, &shape)?;
    if !scene.cameras.is_empty() {
        writeln!(
            out,
            "cameras: {} (render or view --camera gltf:N or gltf:NAME)",
            scene.cameras.len()
        )?;
        for (i, c) in scene.cameras.iter().enumerate() {
            let placed: Vec<String> = (0..scene.nodes.len() as u32)
                .filter(|&n| scene.nodes[n as usize].camera == Some(i as u32))
                .map(|n| scene.label(n).to_string())
                .collect();
            writeln!(
                out,
                "  camera {i}: {} — {}; placed by {}",
                c.name.as_deref().unwrap_or("(unnamed)"),
                c.lens.describe(),
                if placed.is_empty() {
                    "no node".to_string()
                } else {
                    placed.join(", ")
                }
            )?;
        }
    }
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
            "  mesh {i}: {} — {} primitives, {tris} triangles{}",
            m.name.as_deref().unwrap_or("(unnamed)"),
            m.primitives.len(),
            if m.weights.is_empty() {
                String::new()
            } else {
                format!(
                    ", {} morph targets (default weights {:?})",
                    m.weights.len(),
                    m.weights
                )
            }
        )?;
        write_materials(out, m)?;
        let levels = m.primitives.iter().map(|p| p.lods.len()).max().unwrap_or(0);
        if levels > 0 && m.solid.is_none() {
            let (radius, lods) = (
                m.bounding_sphere().map_or(0.0, |s| s.1),
                lod_chain(m, levels),
            );
            writeln!(
                out,
                "    levels of detail: {tris} triangles → {} (error in mesh units, and as a share of the radius {radius:.4})",
                lods.iter()
                    .map(|(t, e)| format!(
                        "{t} triangles, error {e:.4} ({:.2} %)",
                        100.0 * e / radius.max(1e-30)
                    ))
                    .collect::<Vec<_>>()
                    .join(" → ")
            )?;
        }
    }
    writeln!(out, "animations: {}", scene.clips.len())?;
    for (i, c) in scene.clips.iter().enumerate() {
        let mut interps: Vec<&str> = c.interpolations().iter().map(|i| i.name()).collect();
        for w in &c.weights {
            if !interps.contains(&w.interpolation.name()) {
                interps.push(w.interpolation.name());
            }
        }
        let keys: usize = c.channels.iter().map(|ch| ch.times.len()).sum::<usize>()
            + c.weights.iter().map(|w| w.times.len()).sum::<usize>();
        let weights = other_channels(c);
        writeln!(
            out,
            "  animation {i}: {} — {:.3} s, {} channels{weights}, {keys} keys, {}, wrap {:?}",
            c.name.as_deref().unwrap_or("(unnamed)"),
            c.duration,
            c.channels.len() + c.weights.len(),
            if interps.is_empty() {
                "no keys".to_string()
            } else {
                interps.join(" + ")
            },
            c.wrap
        )?;
        match crate::bind::stride::measure(scene, &flat, i) {
            Some(st) if st.stands() => writeln!(
                out,
                "    stride: stands (ground speed {:.4} units/s, under 1 % of its height a second)",
                st.speed
            )?,
            Some(st) => {
                let feet: Vec<String> = st
                    .feet
                    .iter()
                    .map(|f| format!("{} {:.3}", f.name, f.skate))
                    .collect();
                writeln!(
                    out,
                    "    stride: ground speed {:.4} units/s heading ({:.3}, {:.3}) in x, z; \
                     foot skate {:.3} (planted feet's speed / body speed: {})",
                    st.speed,
                    st.heading.x,
                    st.heading.z,
                    st.skate(),
                    feet.join(", ")
                )?;
            }
            None => {}
        }
        for ch in &c.channels {
            if ch.path == crate::anim::Path::Rotation
                && matches!(
                    ch.interpolation,
                    crate::anim::Interpolation::Fitted | crate::anim::Interpolation::Squad
                )
            {
                spline_report(out, scene, ch)?;
            }
        }
    }
    if crate::bind::locomotion::has_locomotion(scene) {
        write_locomotion(out, scene, &flat)?;
    }
    Ok(())
}

/// A locomotion grid's gaits (each clip's measured ground speed) and the
/// foot skate of what is drawn: for the rings whose path speeds come
/// nearest each gait's speed and each midpoint between two, the feet's mean
/// horizontal world speed while planted over the body's, over 2 s at 60 fps.
fn write_locomotion(out: &mut dyn Write, scene: &Scene, flat: &flat::Flat) -> anyhow::Result<()> {
    use crate::bind::{locomotion, mix::MixSpec, stride};
    let gaits = locomotion::gaits(scene, flat)?;
    let name = |c: usize| {
        scene.clips[c]
            .name
            .clone()
            .unwrap_or_else(|| format!("clip {c}"))
    };
    let listed: Vec<String> = gaits
        .iter()
        .map(|g| {
            format!(
                "{} {:.1} units/s ({:.3} s)",
                name(g.clip),
                g.speed,
                g.duration
            )
        })
        .collect();
    writeln!(
        out,
        "locomotion: {} gaits by ground speed: {}",
        gaits.len(),
        listed.join(", ")
    )?;
    let spec = MixSpec {
        layers: Vec::new(),
        mode: crate::anim::blend::BlendMode::Slerp,
        locomotion: true,
    };
    let (unlocked, _) = Binding::mixed(scene, flat, &spec, None, crate::bind::Keys::Full)?;
    let mut binding = unlocked.clone();
    if let Err(why) = binding.lock_feet(scene, flat) {
        writeln!(out, "  foot lock: {why}")?;
    }
    let Some(travel) = &binding.travel else {
        return Ok(());
    };
    // Speeds to sample: each gait's, and each midpoint.
    let mut targets: Vec<f64> = gaits.iter().map(|g| g.speed).collect();
    for w in gaits.windows(2) {
        targets.push(0.5 * (w[0].speed + w[1].speed));
    }
    targets.sort_by(f64::total_cmp);
    let control = &travel.control;
    // Path speeds at time 0 (the measure runs over the first two seconds).
    let speed_of = |i: usize| control.cell_speed(i, 0.0);
    // One cell a speed, where the nearest to two speeds is not the same.
    let mut measured: Vec<usize> = Vec::new();
    for v in targets {
        let nearest = (0..control.cells.len())
            .min_by(|&a, &b| (speed_of(a) - v).abs().total_cmp(&(speed_of(b) - v).abs()));
        if let Some(i) = nearest.filter(|i| !measured.contains(i)) {
            measured.push(i);
        }
    }
    let placement_of = |i: usize| flat.source[control.cells[i].traveller.slot as usize].placement;
    // The measured placements' slots and the chains above them, in level
    // order.
    let mut chain: Vec<usize> = (0..flat.len())
        .filter(|&s| {
            measured
                .iter()
                .any(|&i| placement_of(i) == flat.source[s].placement)
        })
        .collect();
    for &i in &measured {
        let mut up = flat.parent[control.cells[i].traveller.slot as usize];
        while up != u32::MAX {
            chain.push(up as usize);
            up = flat.parent[up as usize];
        }
    }
    chain.sort_unstable();
    chain.dedup();
    // Their worlds at each frame, once for all (the foot lock solves a
    // whole frame at a time).
    const FRAMES: usize = 120;
    let frames_of = |b: &Binding| chain_worlds(scene, flat, b, &chain, FRAMES);
    let locked = binding.foot_lock.is_some().then(|| frames_of(&binding));
    let free = frames_of(&unlocked);
    let animated = |s: usize| binding.record(s).is_some();
    let skate = |frames: &[Vec<(usize, glam::DAffine3)>], placement: u32| {
        let worlds = |t: f64| {
            let mut w = vec![glam::DAffine3::IDENTITY; flat.len()];
            for &(s, x) in &frames[(t * 60.0).round() as usize] {
                w[s] = x;
            }
            w
        };
        let (body, feet) = stride::placement_skate(
            flat,
            &animated,
            placement,
            (0.0, 1.0 / 60.0, FRAMES),
            &worlds,
        )?;
        let mean = feet.iter().map(|f| f.1).sum::<f64>() / feet.len() as f64;
        Some((body, mean, feet.len()))
    };
    for &i in &measured {
        let placement = placement_of(i);
        let path_speed = speed_of(i);
        let blend = locomotion::blend_at(&gaits, path_speed);
        let mix: Vec<String> = gaits
            .iter()
            .zip(&blend.weights)
            .filter(|(_, w)| **w > 0.0)
            .map(|(g, w)| format!("{} {w:.2}", name(g.clip)))
            .collect();
        let unlocked_skate = skate(&free, placement);
        match locked
            .as_ref()
            .map_or(unlocked_skate, |l| skate(l, placement))
        {
            Some((body, mean, feet)) => {
                let locked = match (&locked, unlocked_skate) {
                    (Some(_), Some(u)) => format!(" with feet locked ({:.3} unlocked)", u.1),
                    _ => String::new(),
                };
                writeln!(
                    out,
                    "  at {path_speed:.1} units/s ({}; rate {:.3}): body {body:.1} units/s, foot skate {mean:.3}{locked} over {feet} feet",
                    mix.join(" + "),
                    blend.rate,
                )?;
            }
            None => writeln!(
                out,
                "  at {path_speed:.1} units/s ({}): no planted foot moves",
                mix.join(" + ")
            )?,
        }
    }
    Ok(())
}

/// The f64 worlds of `chain` (slots in level order, with their ancestors)
/// at `frames` frames of 60 fps from 0 s, by slot.
fn chain_worlds(
    scene: &Scene,
    flat: &flat::Flat,
    binding: &Binding,
    chain: &[usize],
    frames: usize,
) -> Vec<Vec<(usize, glam::DAffine3)>> {
    (0..frames)
        .map(|f| {
            let t = f as f64 / 60.0;
            let mut w: Vec<(usize, glam::DAffine3)> = Vec::with_capacity(chain.len());
            for &s in chain {
                let local = binding
                    .slot_local_f64(&scene.clips, flat, s, t)
                    .unwrap_or(flat.local[s]);
                let p = flat.parent[s];
                let above = (p != u32::MAX).then(|| w[w.partition_point(|x| x.0 < p as usize)].1);
                w.push((s, above.map_or(local, |a| a * local)));
            }
            w
        })
        .collect()
}

/// The shape and memory lines of the report.
pub fn write_shape(out: &mut dyn Write, s: &Shape) -> std::io::Result<()> {
    writeln!(out, "source nodes: {}", s.source_nodes)?;
    writeln!(out, "roots: {}", s.roots)?;
    writeln!(out, "placements (instances + grid cells): {}", s.placements)?;
    writeln!(out, "flattened nodes: {}", s.nodes)?;
    writeln!(out, "depth (levels): {}", s.widths.len())?;
    writeln!(out, "nodes per level: {}", summarize_widths(&s.widths))?;
    let per = |b: usize| b as f64 / s.nodes.max(1) as f64;
    writeln!(
        out,
        "GPU memory: {:.1} bytes/node in all ({} for parent 4 + local 48 + world 48, \
         {:.1} for animation records, {:.1} for mesh placement lists: source and visible); \
         {} bytes in total, of which {} of clip keys, rest poses and placement \
         clocks, {} of meshes (with batch copies)",
        per(s.total_bytes()),
        s.bytes_per_node,
        per(s.animation_record_bytes),
        per(s.placement_list_bytes),
        s.total_bytes(),
        s.key_bytes,
        s.mesh_bytes,
    )
}

/// For a SQUAD or FITTED rotation channel: on the same keys, the
/// angular-acceleration energy of piecewise slerp, squad and the fitted
/// spline, their continuity at the keys, and the fit time.
fn spline_report(
    out: &mut dyn Write,
    scene: &Scene,
    ch: &crate::anim::Channel,
) -> anyhow::Result<()> {
    use crate::anim::{Interpolation, Path, sample::f64s, spline};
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

/// Triangles and simplification error of each level of detail of `m` (a
/// primitive with fewer levels counts with its coarsest).
fn lod_chain(m: &crate::mesh::Mesh, levels: usize) -> Vec<(usize, f32)> {
    (0..levels)
        .map(|l| {
            let mut tris = 0;
            let mut error = 0.0f32;
            for p in &m.primitives {
                match p.lod(l + 1) {
                    Some(lod) => {
                        tris += lod.indices.len() / 3;
                        error = error.max(lod.error);
                    }
                    None => tris += p.indices.len() / 3,
                }
            }
            (tris, error)
        })
        .collect()
}

/// A clip's channels besides its node channels, as `info` lists them.
fn other_channels(c: &crate::anim::Clip) -> String {
    let mut weights = match c.weights.len() {
        0 => String::new(),
        n => format!(" (and {n} of morph weights)"),
    };
    if !c.lenses.is_empty() {
        let moved: Vec<String> = (c.lenses.iter())
            .map(|l| format!("camera {} {:?}", l.camera, l.property))
            .collect();
        weights += &format!(" (and {} of lenses: {})", c.lenses.len(), moved.join(", "));
    }
    if !c.materials.is_empty() {
        let moved: Vec<String> = (c.materials.iter())
            .map(|m| format!("material {} {:?}", m.material, m.property))
            .collect();
        weights += &format!(
            " (and {} of materials: {})",
            c.materials.len(),
            moved.join(", ")
        );
    }
    weights
}

/// Each glTF-material primitive of `m`: its material as drawn (model,
/// factors, alpha mode, sides, textures).
fn write_materials(out: &mut dyn std::io::Write, m: &crate::mesh::Mesh) -> std::io::Result<()> {
    use crate::mesh::{AlphaMode, Model};
    for (k, p) in m.primitives.iter().enumerate() {
        let mat = &p.material;
        if mat.model == Model::Flat {
            continue;
        }
        let alpha = match mat.alpha {
            AlphaMode::Opaque => "opaque".to_string(),
            AlphaMode::Mask(c) => format!("mask < {c}"),
            AlphaMode::Blend => "blend".to_string(),
        };
        let tangents = !p.tangents.is_empty();
        let textures: Vec<&str> = [
            (p.texture.is_some(), "base colour"),
            (mat.metallic_roughness.is_some(), "metallic-roughness"),
            (
                mat.normal.is_some() && tangents,
                "normal (framed by TANGENTs)",
            ),
            (mat.normal.is_some() && !tangents, "normal"),
            (mat.occlusion.is_some(), "occlusion"),
            (mat.emissive_texture.is_some(), "emissive"),
        ]
        .into_iter()
        .filter_map(|(on, name)| on.then_some(name))
        .collect();
        let c = p.base_color;
        writeln!(
            out,
            "    primitive {k}: material {} — {}, base ({:.3}, {:.3}, {:.3}, {:.3}), metallic {}, roughness {}, emissive {:?}, {alpha}{}; textures: {}",
            mat.index.map_or("(default)".to_string(), |i| i.to_string()),
            if mat.model == Model::Unlit {
                "unlit"
            } else {
                "metallic-roughness"
            },
            c[0],
            c[1],
            c[2],
            c[3],
            mat.metallic,
            mat.roughness,
            mat.emissive,
            if p.double_sided { ", double-sided" } else { "" },
            if textures.is_empty() {
                "none".to_string()
            } else {
                textures.join(", ")
            }
        )?;
    }
    Ok(())
}

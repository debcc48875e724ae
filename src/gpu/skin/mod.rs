//! The GPU skinning pass (`shaders/skin.wgsl`), recorded after propagation
//! in the same command buffer: each skinned placement's joint palette
//! (`world(joint) × inverse bind`, plus the node's own world for vertices
//! with no weight) and, in dual-quaternion mode, its rigid parts; then each
//! skinned placement's bounding sphere, which the cull pass tests and sizes
//! for the level of detail. The draw pass blends each drawn vertex from the
//! palette in its vertex shader (`draw.wgsl` `vs_skinned`), so culled
//! placements cost no vertex work and distant ones skin only their
//! simplified mesh. For readback (`dump --vertices`, `validate`, the bench)
//! a compute mirror of that vertex shader, the same `skin_matrix` from
//! `shaders/skin_blend.inc`, writes every vertex of every placement.
//!
//! Buffers: `palette_src` (joint slot, inverse-bind index per palette
//! entry), `inverse_bind` (an identity, then every skin's matrices),
//! `palette` (one `Affine32` per entry), `skin_records` (four vec4 per
//! vertex of each skinned primitive, stored once however often it is
//! placed: position, eight u16 joints, eight weights), `skin_placements`
//! (readback: the first palette entry of each placement of a primitive),
//! `skinned` (readback: one vec4 per output vertex), `joint_spheres` (per
//! palette entry, the bind-pose sphere of the vertices it moves, in its
//! joint's frame), `palette rigid parts` (dual-quaternion mode: each
//! entry's polar stretch and unit dual quaternion), `bound_src` and
//! `skin_bounds` (per skinned placement: its palette, and its world sphere).

mod readback;

use std::collections::HashMap;

use readback::split_vertex_steps;
pub use readback::vertices_once;

use ash::vk;
use glam::DVec3;

use super::{
    Buffer, Context, GpuError, VkCall, fault,
    pipeline::{Bound, ComputeLayout, StorageSet, dispatch_grid, spirv},
    propagate::Windowed,
    storage_window::Window,
};
use crate::{
    math::Affine32,
    scene::Scene,
    skin::{DrawnPrimitive, Skinning},
};

/// Push constants of the entry points, in WGSL field order.
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    a: u32,
    b: u32,
    c: u32,
    d: u32,
    e: u32,
    f: u32,
    mode: u32,
    g: u32,
    /// skin_vertices: the primitive's morph targets. morph_weights: the
    /// frame's time (f32 bits).
    h: u32,
    time: f32,
    /// skin_palette, skin_bounds: the first slot of the worlds window.
    worlds_base: u32,
    pad: u32,
}

/// u32 words per vertex record (four vec4).
const RECORD_WORDS: usize = 16;

const PALETTE: usize = 2;
const RECORDS: usize = 3;
const SKINNED: usize = 5;
const RIGID: usize = 7;
const BOUNDS: usize = 9;
const DELTAS: usize = 10;
const WEIGHTS: usize = 15;
/// Buffers (bindings after the worlds).
const BUFFERS: usize = 18;

/// Where the draw pass finds a skinned primitive's data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SkinDraw {
    /// The primitive's first vertex record.
    pub first_record: u32,
    /// Joints of its skin: a palette's last entry (the node's own world).
    pub joints: u32,
    /// 0 linear, 1 dual quaternions.
    pub mode: u32,
    /// Whether any vertex has influences 5-8 (the shader reads them only then).
    pub eight: bool,
    /// Its morph targets (0: none).
    pub targets: u32,
}

pub struct Skinner {
    layout: ComputeLayout,
    weights_pipeline: vk::Pipeline,
    palette_pipeline: vk::Pipeline,
    bounds_pipeline: vk::Pipeline,
    vertex_pipeline: vk::Pipeline,
    set: StorageSet,
    /// palette_src, inverse_bind, palette, records, placements, skinned,
    /// joint_spheres, rigid, bound_src, bounds.
    buffers: Vec<Buffer>,
    entries: u32,
    /// Skinned placements (one palette each).
    palettes: u32,
    /// 0 linear, 1 dual quaternions (`Params::mode`).
    mode: u32,
    /// Readback only: `skin_vertices` dispatches, per skinned (mesh,
    /// primitive) as many as the `skinned` window needs, each with the
    /// window's first vertex (`e` counts from it).
    steps: Vec<(Params, u32)>,
    /// The window the `skinned` output is bound through.
    skinned_window: Window,
    /// Per skinned (mesh, primitive): its first vertex record, joints,
    /// whether it has influences 5-8, and its morph targets.
    records: HashMap<(u32, usize), (u32, u32, bool, u32)>,
    /// Morphed slots whose weights are sampled each frame.
    morph_slots: u32,
    /// The worlds window's first slot and its dynamic offset: every joint
    /// of every palette lies in it.
    worlds_base: (u32, u32),
    /// Under blended layers, the morphed slots whose weights blend them:
    /// their f32 blend is computed here each frame and uploaded.
    mixed: Option<Box<crate::bind::morph::Morphs>>,
    /// Per skinned slot: its palette's index (the order of `skin_bounds`).
    palette_of: HashMap<usize, u32>,
    /// Readback only: per drawn primitive, its first output vertex and
    /// vertex count, for skinned ones.
    outputs: Vec<Option<(u32, u32)>>,
    skinned_vertices: u32,
    /// Vertices per placement summed over every skinned placement (what a
    /// full-detail frame blends).
    vertices_placed: u64,
}

/// Per palette entry a sphere, and the weights' largest slack.
type JointSpheres = (Vec<[f32; 4]>, f32);

/// The bind-pose spheres of one (mesh, skin): per joint, then the node's own
/// frame (zero-weight vertices), `(centre, radius)` with radius −1 where no
/// vertex is moved; and the largest `|Σw − 1|` of a weighted vertex's
/// blended (divided) weights.
/// A morphed mesh's vertices move up to `morph` from their rest positions
/// (`Morphs::displacement`): each joint's sphere grows by that times its
/// inverse bind's stretch.
fn joint_spheres(scene: &Scene, mesh: u32, skin: u32, joints: usize, morph: f64) -> JointSpheres {
    let points = crate::skin::joint_bind_points(scene, mesh, skin);
    let ibm = &scene.skins[skin as usize].inverse_bind;
    let stretch = |j: usize| {
        ibm.get(j)
            .map_or(1.0, |b| crate::math::rotation::frob(b.matrix3))
    };
    debug_assert_eq!(points.len(), joints + 1);
    // What the f32 division by the sum leaves of `Σw − 1`.
    let mut slack = 0.0f64;
    for p in &scene.meshes[mesh as usize].primitives {
        for w in p.weights.iter().filter(|w| w.iter().any(|&x| x != 0.0)) {
            let sum: f64 = crate::skin::blend_weights_f32(w)
                .iter()
                .map(|&x| x as f64)
                .sum();
            slack = slack.max((sum - 1.0).abs());
        }
    }
    let spheres = points
        .iter()
        .enumerate()
        .map(|(j, pts)| {
            if pts.is_empty() {
                return [0.0, 0.0, 0.0, -1.0];
            }
            let grow = morph * if j < joints { stretch(j) } else { 1.0 };
            let (lo, hi) = pts.iter().fold(
                (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                |(lo, hi), p| (lo.min(*p), hi.max(*p)),
            );
            let c = (lo + hi) * 0.5;
            let r = pts.iter().map(|p| p.distance(c)).fold(0.0, f64::max) + grow;
            // Rounded outwards for f32, and a little for its products.
            let r = (r * (1.0 + 1e-5) + 1e-6 * c.length()) as f32;
            [c.x as f32, c.y as f32, c.z as f32, r]
        })
        .collect();
    (spheres, (slack * 1.01) as f32)
}

/// One palette per skinned slot, shared by its primitives: its joints'
/// (slot, inverse bind) pairs and the node's own, the joints' bind-pose
/// spheres and the bounds pass's record; and the placements grouped by
/// (mesh, primitive), in drawn order.
struct Palettes {
    src: Vec<[u32; 2]>,
    spheres: Vec<[f32; 4]>,
    bound_src: Vec<[u32; 4]>,
    /// Per skinned slot, its palette's first entry.
    first_entry: HashMap<usize, u32>,
    /// Per skinned slot, its palette's index.
    palette_of: HashMap<usize, u32>,
    groups: Vec<((u32, usize), Vec<usize>)>,
}

fn palettes(
    scene: &Scene,
    drawn: &[DrawnPrimitive],
    skin_base: &[u32],
    morphs: &crate::bind::morph::Morphs,
) -> Palettes {
    let displacement = morphs.displacement(scene);
    let morph_of = |slot: usize| {
        morphs
            .index(slot)
            .map_or(u32::MAX, |i| morphs.slots[i].first)
    };
    let mut palette_src: Vec<[u32; 2]> = Vec::new();
    let mut spheres: Vec<[f32; 4]> = Vec::new();
    let mut bound_src: Vec<[u32; 4]> = Vec::new();
    let mut first_entry: HashMap<usize, u32> = HashMap::new();
    let mut palette_of: HashMap<usize, u32> = HashMap::new();
    let mut sphere_cache: HashMap<(u32, u32), JointSpheres> = HashMap::new();
    // Placements grouped by (mesh, primitive), in drawn order.
    let mut groups: Vec<((u32, usize), Vec<usize>)> = Vec::new();
    let mut group_of: HashMap<(u32, usize), usize> = HashMap::new();
    for (i, d) in drawn.iter().enumerate() {
        let Some((skin, joints)) = &d.skin else {
            continue;
        };
        if let std::collections::hash_map::Entry::Vacant(slot_entry) = first_entry.entry(d.slot) {
            let base = palette_src.len() as u32;
            let b = skin_base[*skin as usize];
            palette_src.extend(
                joints
                    .iter()
                    .enumerate()
                    .map(|(j, &slot)| [slot as u32, b + j as u32]),
            );
            palette_src.push([d.slot as u32, 0]);
            let (sph, slack) = sphere_cache.entry((d.mesh, *skin)).or_insert_with(|| {
                let morph = displacement.get(d.mesh as usize).copied().unwrap_or(0.0);
                joint_spheres(scene, d.mesh, *skin, joints.len(), morph)
            });
            spheres.extend_from_slice(sph);
            palette_of.insert(d.slot, bound_src.len() as u32);
            bound_src.push([
                base,
                joints.len() as u32 + 1,
                slack.to_bits(),
                morph_of(d.slot),
            ]);
            slot_entry.insert(base);
        }
        let key = (d.mesh, d.primitive);
        let g = *group_of.entry(key).or_insert_with(|| {
            groups.push((key, Vec::new()));
            groups.len() - 1
        });
        groups[g].1.push(i);
    }
    Palettes {
        src: palette_src,
        spheres,
        bound_src,
        first_entry,
        palette_of,
        groups,
    }
}

/// Inverse binds: an identity (for the node's own world), then each
/// skin's; and where each skin's start.
fn inverse_binds(scene: &Scene) -> (Vec<Affine32>, Vec<u32>) {
    let mut inverse_bind = vec![Affine32::IDENTITY];
    let mut skin_base = Vec::new();
    for s in &scene.skins {
        skin_base.push(inverse_bind.len() as u32);
        inverse_bind.extend(s.inverse_bind.iter().map(Affine32::from_daffine));
    }
    (inverse_bind, skin_base)
}

/// Refuses a palette, vertex or morph buffer past one storage binding
/// (`limit`); `vertices`: records, and morph delta vectors.
fn check_fits(
    limit: u64,
    entries: u64,
    mode: u32,
    (vertices, deltas): (u64, u64),
) -> Result<(), GpuError> {
    for (buffer, unit, items, per) in [
        ("morph deltas", "delta vectors", deltas, 16),
        (
            "palette rigid parts",
            "palette entries",
            entries,
            80 * mode as u64,
        ),
        ("palette", "palette entries", entries, 48),
        ("skin_records", "vertices", vertices, 64),
    ] {
        if items * per > limit {
            return Err(GpuError::too_large(buffer, unit, items, per, limit));
        }
    }
    Ok(())
}

/// The palette and bounds passes read any joint's world, through one
/// window of the worlds: its first slot, where every joint slot of the
/// palettes fits one (joints span the levels below the placements, not
/// the placements and the levels above them); else the scene is refused.
fn joint_window(w: Window, palette_src: &[[u32; 2]], limit: u64) -> Result<u32, GpuError> {
    let lo = palette_src.iter().map(|p| p[0]).min().unwrap_or(0);
    let hi = palette_src.iter().map(|p| p[0] + 1).max().unwrap_or(1);
    if hi - lo > w.span() {
        return Err(GpuError::too_large(
            "worlds (the joints of a skinned scene)",
            "nodes",
            (hi - lo) as u64,
            w.item_bytes,
            limit,
        ));
    }
    Ok(w.base(lo, hi))
}

/// Appends `p`'s vertex records: the position and its first morph delta's
/// index (a vec4), the eight joint indices two a word, the eight weights;
/// and its morph deltas, per vertex per target a position and a normal
/// delta (two vec4), then, where its normal map is framed by tangents, per
/// target a tangent delta (one vec4; `draw.wgsl` `morph_tangent`).
fn vertex_records(p: &crate::mesh::Primitive, out: &mut Vec<u32>, deltas: &mut Vec<[f32; 4]>) {
    for (v, ((pos, j), w)) in p
        .positions
        .iter()
        .zip(&p.joints)
        .zip(&p.weights)
        .enumerate()
    {
        out.extend(pos.map(f32::to_bits));
        out.push(deltas.len() as u32);
        for t in &p.targets {
            let [x, y, z] = t.positions[v];
            let [a, b, c] = t.normals.get(v).copied().unwrap_or([0.0; 3]);
            deltas.push([x, y, z, 0.0]);
            deltas.push([a, b, c, 0.0]);
        }
        if p.draws_tangents() {
            for t in &p.targets {
                let [x, y, z] = t.tangents.get(v).copied().unwrap_or([0.0; 3]);
                deltas.push([x, y, z, 0.0]);
            }
        }
        for k in 0..4 {
            out.push((j[2 * k] & 0xffff) | (j[2 * k + 1] << 16));
        }
        out.extend(w.map(f32::to_bits));
    }
}

/// A skinned (mesh, primitive) and the drawn primitives placing it.
type Group = ((u32, usize), Vec<usize>);

/// The skinned primitives' vertex records and morph deltas (each stored
/// once), their placements' palettes and first morph weights, and, with
/// readback, the vertex mirror's dispatches and outputs, group by group.
struct Groups {
    records_data: Vec<u32>,
    deltas: Vec<[f32; 4]>,
    placements: Vec<u32>,
    placement_morph: Vec<u32>,
    steps: Vec<Params>,
    outputs: Vec<Option<(u32, u32)>>,
    out_base: u32,
    records: HashMap<(u32, usize), (u32, u32, bool, u32)>,
    vertices_placed: u64,
}

fn vertex_groups(
    scene: &Scene,
    (drawn, morphs): (&[DrawnPrimitive], &crate::bind::morph::Morphs),
    (groups, first_entry): (&[Group], &HashMap<usize, u32>),
    (mode, readback): (u32, bool),
) -> Groups {
    let (mut records_data, mut placements, mut steps) = (Vec::new(), Vec::new(), Vec::new());
    let (mut deltas, mut placement_morph) = (Vec::new(), Vec::new());
    let mut outputs = vec![None; drawn.len()];
    let mut out_base = 0u32;
    let mut records = HashMap::new();
    let mut vertices_placed = 0u64;
    for ((mesh, primitive), members) in groups {
        let p = &scene.meshes[*mesh as usize].primitives[*primitive];
        let first_record = (records_data.len() / RECORD_WORDS) as u32;
        vertex_records(p, &mut records_data, &mut deltas);
        let n = p.positions.len() as u32;
        vertices_placed += n as u64 * members.len() as u64;
        let first_placement = placements.len() as u32;
        for (q, &i) in members.iter().enumerate() {
            placements.push(first_entry[&drawn[i].slot]);
            placement_morph.push(
                morphs
                    .index(drawn[i].slot)
                    .map_or(u32::MAX, |m| morphs.slots[m].first),
            );
            outputs[i] = Some((out_base + q as u32 * n, n));
        }
        let joints = drawn[members[0]].skin.as_ref().map_or(0, |s| s.1.len()) as u32;
        let eight = p.weights.iter().any(|w| w[4..].iter().any(|&x| x > 0.0));
        steps.push(Params {
            a: first_record,
            b: n,
            c: first_placement,
            d: members.len() as u32,
            e: out_base,
            f: joints,
            mode,
            g: eight as u32,
            h: p.targets.len() as u32,
            ..Default::default()
        });
        let targets = p.targets.len() as u32;
        records.insert((*mesh, *primitive), (first_record, joints, eight, targets));
        out_base += n * members.len() as u32;
    }
    if !readback {
        steps.clear();
        outputs.iter_mut().for_each(|o| *o = None);
        out_base = 0;
    }
    Groups {
        records_data,
        deltas,
        placements,
        placement_morph,
        steps,
        outputs,
        out_base,
        records,
        vertices_placed,
    }
}

super::guard::destroy_by_method!(Skinner);

impl Skinner {
    /// Uploads what the skinned primitives of `drawn` need; `worlds` is the
    /// propagation pass's world buffer, `morphs` the morphed slots (whose
    /// weights each frame samples first). With `readback`, also the buffers
    /// and dispatches of the compute mirror that writes every skinned vertex
    /// ([`read`](Self::read)). `None` when nothing is skinned.
    pub fn new(
        ctx: &Context,
        scene: &Scene,
        (drawn, morphs): (&[DrawnPrimitive], &crate::bind::morph::Morphs),
        worlds: Windowed,
        mode: Skinning,
        readback: bool,
    ) -> Result<Option<Skinner>, GpuError> {
        let (worlds, world_window) = (worlds.buffer, worlds.window);
        let mode = mode as u32; // 0 linear, 1 dual quaternions
        let (inverse_bind, skin_base) = inverse_binds(scene);
        let Palettes {
            src: palette_src,
            spheres,
            bound_src,
            first_entry,
            palette_of,
            groups,
        } = palettes(scene, drawn, &skin_base, morphs);
        if groups.is_empty() {
            return Ok(None);
        }
        let worlds_base = joint_window(world_window, &palette_src, ctx.max_storage_range())?;
        let Groups {
            records_data,
            deltas,
            placements,
            placement_morph,
            steps,
            outputs,
            out_base,
            records,
            vertices_placed,
        } = vertex_groups(
            scene,
            (drawn, morphs),
            (&groups, &first_entry),
            (mode, readback),
        );
        // The output is bound through a window: each primitive's
        // placements are split so that a dispatch writes within one.
        let skinned_window = Window::new(out_base, 16, ctx.max_storage_range());
        let steps = split_vertex_steps(&steps, skinned_window)?;
        // Every other buffer is one storage binding: refuse what does not fit one.
        let fits = (
            (records_data.len() / RECORD_WORDS) as u64,
            deltas.len() as u64,
        );
        let entries = palette_src.len() as u64;
        check_fits(ctx.max_storage_range(), entries, mode, fits)?;
        let bytes = |b: &[u8]| (b.len().max(16) as u64, b.to_vec());
        let specs: Vec<(&str, (u64, Vec<u8>))> = vec![
            ("palette_src", bytes(bytemuck::cast_slice(&palette_src))),
            ("inverse_bind", bytes(bytemuck::cast_slice(&inverse_bind))),
            ("palette", bytes(&vec![0u8; palette_src.len() * 48])),
            ("skin_records", bytes(bytemuck::cast_slice(&records_data))),
            ("skin_placements", bytes(bytemuck::cast_slice(&placements))),
            (
                "skinned",
                (skinned_window.buffer_bytes().max(16), Vec::new()),
            ),
            ("joint_spheres", bytes(bytemuck::cast_slice(&spheres))),
            (
                "palette rigid parts",
                bytes(&vec![0u8; palette_src.len() * 80 * mode as usize]),
            ),
            ("skin bound_src", bytes(bytemuck::cast_slice(&bound_src))),
            ("skin_bounds", bytes(&vec![0u8; bound_src.len() * 32])),
            ("morph deltas", bytes(bytemuck::cast_slice(&deltas))),
            ("morph slots", bytes(bytemuck::cast_slice(&morphs.slots))),
            (
                "morph weight channels",
                bytes(bytemuck::cast_slice(&morphs.channels)),
            ),
            (
                "morph weight times",
                bytes(bytemuck::cast_slice(&morphs.times)),
            ),
            (
                "morph weight values",
                bytes(bytemuck::cast_slice(&morphs.values)),
            ),
            (
                "morph weights",
                bytes(bytemuck::cast_slice(&morphs.defaults)),
            ),
            ("morph clocks", bytes(bytemuck::cast_slice(&morphs.clocks))),
            (
                "skin placement morphs",
                bytes(bytemuck::cast_slice(&placement_morph)),
            ),
        ];
        debug_assert_eq!(specs.len(), BUFFERS);
        let upload: Vec<(&str, u64, Option<&[u8]>)> = specs
            .iter()
            .map(|(name, (size, data))| (*name, *size, Some(data.as_slice())))
            .collect();
        let buffers = ctx.create_storage_buffers(&upload)?;
        let s = Skinner {
            layout: ComputeLayout::null(),
            weights_pipeline: vk::Pipeline::null(),
            palette_pipeline: vk::Pipeline::null(),
            bounds_pipeline: vk::Pipeline::null(),
            vertex_pipeline: vk::Pipeline::null(),
            set: StorageSet::null(),
            buffers,
            entries: palette_src.len() as u32,
            palettes: bound_src.len() as u32,
            mode,
            steps,
            skinned_window,
            records,
            morph_slots: morphs.slots.len() as u32,
            worlds_base: (worlds_base, world_window.offset(worlds_base)),
            mixed: morphs.is_mixed().then(|| Box::new(morphs.clone())),
            palette_of,
            outputs,
            skinned_vertices: out_base,
            vertices_placed,
        };
        // Each object is stored in `s` as soon as it exists, so one
        // `destroy` cleans up after a failure (null handles are ignored).
        super::build(ctx, s, |s| {
            s.layout = ctx.create_windowed_layout(
                "skin",
                BUFFERS as u32 + 1,
                &[0, SKINNED as u32 + 1],
                std::mem::size_of::<Params>() as u32,
            )?;
            s.weights_pipeline =
                ctx.create_compute_pipeline(&s.layout, spirv!("skin", "sample_weights"))?;
            s.palette_pipeline =
                ctx.create_compute_pipeline(&s.layout, spirv!("skin", "skin_palette"))?;
            s.bounds_pipeline =
                ctx.create_compute_pipeline(&s.layout, spirv!("skin", "skin_bounds"))?;
            s.vertex_pipeline =
                ctx.create_compute_pipeline(&s.layout, spirv!("skin", "skin_vertices"))?;
            let mut set: Vec<Bound> = vec![Bound::Window(worlds, world_window)];
            set.extend(s.buffers.iter().enumerate().map(|(i, b)| {
                if i == SKINNED {
                    Bound::Window(b, s.skinned_window)
                } else {
                    Bound::Whole(b)
                }
            }));
            s.set = ctx.create_windowed_set(s.layout.set_layout, &set)?;
            Ok(())
        })
        .map(Some)
    }

    /// Records the palette and bounds passes (and, with readback, the
    /// vertex mirror), each after a barrier on the writes before it, and a
    /// final barrier to the cull pass, the vertex shader and host and
    /// transfer reads. Record it after the propagation pass.
    pub fn record(&self, ctx: &Context, cmd: vk::CommandBuffer, time: f32) {
        self.record_with(ctx, cmd, None, time);
    }

    /// Records the write of the whole weights buffer (`weights`, laid out
    /// as it is), after the reads of the frame before and before this
    /// frame's passes and draws read it.
    fn upload_weights(&self, ctx: &Context, cmd: vk::CommandBuffer, weights: &[f32]) {
        let d = &ctx.device;
        let shaders =
            vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::VERTEX_SHADER;
        crate::gpu::pipeline::memory_barrier(
            d,
            cmd,
            (shaders, vk::AccessFlags::empty()),
            (vk::PipelineStageFlags::TRANSFER, vk::AccessFlags::empty()),
        );
        let bytes: &[u8] = bytemuck::cast_slice(weights);
        // vkCmdUpdateBuffer writes at most 65,536 bytes a call.
        for (i, part) in bytes.chunks(65536).enumerate() {
            // SAFETY: a recording command buffer outside a pass; the buffer
            // is alive, TRANSFER_DST, and as long as the weights.
            unsafe { d.cmd_update_buffer(cmd, self.buffers[WEIGHTS].raw, i as u64 * 65536, part) };
        }
        crate::gpu::pipeline::memory_barrier(
            d,
            cmd,
            (
                vk::PipelineStageFlags::TRANSFER,
                vk::AccessFlags::TRANSFER_WRITE,
            ),
            (
                shaders,
                vk::AccessFlags::SHADER_READ | vk::AccessFlags::SHADER_WRITE,
            ),
        );
    }

    /// Palette entries and readback output vertices, for per-item figures.
    pub fn counts(&self) -> (u32, u32) {
        (self.entries, self.skinned_vertices)
    }

    /// Vertices a full-detail frame blends: each skinned primitive's vertex
    /// count times its placements.
    pub fn vertices_placed(&self) -> u64 {
        self.vertices_placed
    }

    /// One frame of `propagator` (and `animator` at `time`) then the
    /// skinning pass, timed (`bench`): GPU milliseconds of the palette and
    /// bounds passes and of the vertex mirror, `None` without timestamps.
    pub fn run_timed(
        &self,
        ctx: &Context,
        propagator: &super::Propagator,
        animator: Option<(&super::animate::Animator, f32)>,
    ) -> Result<Option<[f64; 2]>, GpuError> {
        let time = animator.map_or(0.0, |a| a.1);
        let Some(period) = ctx.info.timestamp_period_ns else {
            return Ok(None);
        };
        let info = vk::QueryPoolCreateInfo::default()
            .query_type(vk::QueryType::TIMESTAMP)
            .query_count(3);
        fault::check("vkCreateQueryPool")?;
        // SAFETY: valid device and create info; destroyed below.
        let pool =
            unsafe { ctx.device.create_query_pool(&info, None) }.call("vkCreateQueryPool")?;
        let result = ctx
            .submit_and_wait("timed skinning", |cmd| {
                // SAFETY: the pool is alive; reset before its writes.
                unsafe { ctx.device.cmd_reset_query_pool(cmd, pool, 0, 3) };
                propagator.record_frame(ctx, cmd, animator);
                self.record_with(ctx, cmd, Some(pool), time);
            })
            .and_then(|_| {
                let mut stamps = [0u64; 3];
                // SAFETY: the submission that wrote all three has completed.
                unsafe {
                    ctx.device.get_query_pool_results(
                        pool,
                        0,
                        &mut stamps,
                        vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
                    )
                }
                .call("vkGetQueryPoolResults")?;
                let ms = |a: u64, b: u64| b.wrapping_sub(a) as f64 * period / 1e6;
                Ok(Some([ms(stamps[0], stamps[1]), ms(stamps[1], stamps[2])]))
            });
        // SAFETY: the submission has completed.
        unsafe { ctx.device.destroy_query_pool(pool, None) };
        result
    }

    fn record_with(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        stamps: Option<vk::QueryPool>,
        time: f32,
    ) {
        let stamp = |i: u32| {
            if let Some(q) = stamps {
                // SAFETY: the pool was reset in this command buffer.
                unsafe {
                    ctx.device.cmd_write_timestamp(
                        cmd,
                        vk::PipelineStageFlags::COMPUTE_SHADER,
                        q,
                        i,
                    )
                };
            }
        };
        let d = &ctx.device;
        let barrier = |dst_stage: vk::PipelineStageFlags, dst: vk::AccessFlags| {
            let b = [vk::MemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::SHADER_WRITE)
                .dst_access_mask(dst)];
            // SAFETY: a plain memory dependency in a recording command buffer.
            unsafe {
                d.cmd_pipeline_barrier(
                    cmd,
                    vk::PipelineStageFlags::COMPUTE_SHADER,
                    dst_stage,
                    vk::DependencyFlags::empty(),
                    &b,
                    &[],
                    &[],
                )
            };
        };
        let dispatch = |pipeline: vk::Pipeline, params: &Params, items: u32| {
            let [x, y, z] = dispatch_grid(ctx, items);
            // SAFETY: handles owned by `self`; push constants match the layout.
            unsafe {
                d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline);
                d.cmd_push_constants(
                    cmd,
                    self.layout.layout,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    bytemuck::bytes_of(params),
                );
                d.cmd_dispatch(cmd, x, y, z);
            }
        };
        barrier(
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_READ,
        );
        let bind = |skinned_base: u32| {
            // SAFETY: the set is alive and matches the layout; two dynamic
            // offsets, the worlds window's and the `skinned` window's.
            unsafe {
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::COMPUTE,
                    self.layout.layout,
                    0,
                    &[self.set.set],
                    &[self.worlds_base.1, self.skinned_window.offset(skinned_base)],
                )
            };
        };
        bind(0);
        if let Some(m) = &self.mixed {
            self.upload_weights(ctx, cmd, &m.mixed_upload(time));
        }
        if self.morph_slots > 0 {
            let weights = Params {
                a: self.morph_slots,
                time,
                ..Default::default()
            };
            dispatch(self.weights_pipeline, &weights, self.morph_slots);
            barrier(
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::AccessFlags::SHADER_READ,
            );
        }
        let palette = Params {
            a: self.entries,
            mode: self.mode,
            worlds_base: self.worlds_base.0,
            ..Default::default()
        };
        stamp(0);
        dispatch(self.palette_pipeline, &palette, self.entries);
        let bounds = Params {
            a: self.palettes,
            mode: self.mode,
            worlds_base: self.worlds_base.0,
            ..Default::default()
        };
        dispatch(self.bounds_pipeline, &bounds, self.palettes);
        barrier(
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_READ,
        );
        stamp(1);
        for (step, base) in &self.steps {
            bind(*base);
            dispatch(self.vertex_pipeline, step, step.b * step.d);
        }
        barrier(
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_READ,
        );
        stamp(2);
        barrier(
            vk::PipelineStageFlags::HOST
                | vk::PipelineStageFlags::TRANSFER
                | vk::PipelineStageFlags::VERTEX_SHADER,
            vk::AccessFlags::HOST_READ
                | vk::AccessFlags::TRANSFER_READ
                | vk::AccessFlags::SHADER_READ,
        );
    }

    /// Where the draw pass finds a skinned (mesh, primitive).
    pub fn draw_info(&self, mesh: u32, primitive: usize) -> Option<SkinDraw> {
        self.records
            .get(&(mesh, primitive))
            .map(|&(first_record, joints, eight, targets)| SkinDraw {
                first_record,
                joints,
                mode: self.mode,
                eight,
                targets,
            })
    }

    /// The index of the palette (and of the bounding sphere) of a skinned
    /// slot.
    pub fn palette_index(&self, slot: usize) -> Option<u32> {
        self.palette_of.get(&slot).copied()
    }

    /// What the draw pass reads: palette, rigid parts, vertex records,
    /// bounds, morph deltas and weights.
    pub fn draw_buffers(&self) -> [&Buffer; 6] {
        let b = &self.buffers;
        [
            &b[PALETTE],
            &b[RIGID],
            &b[RECORDS],
            &b[BOUNDS],
            &b[DELTAS],
            &b[WEIGHTS],
        ]
    }

    /// The skinned world positions of drawn primitive `i` (as indexed in
    /// the list given to [`new`](Self::new)) within a readback of
    /// [`read`](Self::read); `None` for a rigid one or without readback.
    pub fn output<'a>(&self, read: &'a [[f32; 4]], i: usize) -> Option<&'a [[f32; 4]]> {
        self.outputs[i].map(|(first, n)| &read[first as usize..(first + n) as usize])
    }

    /// Reads every skinned vertex back (x, y, z, 1 each); empty without
    /// readback.
    pub fn read(&self, ctx: &Context) -> Result<Vec<[f32; 4]>, GpuError> {
        if self.skinned_vertices == 0 {
            return Ok(Vec::new());
        }
        let bytes = ctx.read_buffer(&self.buffers[SKINNED], self.skinned_vertices as u64 * 16)?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }

    /// The bounding spheres (centre, radius) of every skinned placement, in
    /// [`palette_index`](Self::palette_index) order.
    pub fn read_bounds(&self, ctx: &Context) -> Result<Vec<[f32; 4]>, GpuError> {
        let bytes = ctx.read_buffer(&self.buffers[BOUNDS], self.palettes as u64 * 32)?;
        let v: Vec<[f32; 4]> = bytemuck::pod_collect_to_vec(&bytes);
        Ok(v.into_iter().step_by(2).collect())
    }

    pub fn destroy(self, ctx: &Context) {
        ctx.destroy_storage_set(self.set);
        ctx.destroy_pipeline(self.vertex_pipeline);
        ctx.destroy_pipeline(self.bounds_pipeline);
        ctx.destroy_pipeline(self.palette_pipeline);
        ctx.destroy_pipeline(self.weights_pipeline);
        ctx.destroy_compute_layout(self.layout);
        for b in self.buffers.into_iter().rev() {
            ctx.destroy_buffer(b);
        }
    }
}

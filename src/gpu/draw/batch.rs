//! The scene's meshes as the draw pass reads them, built on the CPU: per
//! mesh, its placements (slot, tint) and cull record; per primitive, one
//! indirect draw in *batches*: the vertex buffer holds `copies` copies of
//! the primitive (up to [`BATCH_VERTICES`] vertices), each vertex tagged
//! with its copy, and copy `c` of instance `i` draws list entry
//! `i·copies + c`.

use ash::vk;

use super::{
    Pass, drawn, for_each_placement, impostor,
    pipelines::{Fragment, MeshKey},
    texture::{DrawMaterial, GpuMaterial},
};
use crate::{
    flat::Flat,
    gpu::{
        skin::SkinDraw,
        storage_window::{ALIGN, Window, chunks},
    },
    mesh::{AlphaMode, Mesh},
    scene::Scene,
};

/// The binding windows the draw pass's lists must fit (see
/// [`crate::gpu::storage_window`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct Limits {
    /// The propagation pass's worlds.
    pub worlds: Window,
    /// The most visible-list entries a group of placements (all its levels)
    /// may span.
    pub entry_span: u32,
    /// The most vertices the skin-drawn pass may write a frame (past them,
    /// skinned groups blend in the vertex shader only).
    pub drawn_vertices: u64,
}

/// By default a placement is drawn at the coarsest level of detail whose
/// simplification error ([`crate::mesh::Lod::error`]) projects to at most
/// this many pixels (`--lod-error`).
pub const LOD_PIXEL_ERROR: f32 = 1.0;

/// A primitive is copied into a batch until the batch has this many
/// vertices (or holds every placement of the mesh).
pub const BATCH_VERTICES: usize = 256;

/// Copies of a `vertices`-vertex primitive drawn per instance when it is
/// placed `placements` times.
pub fn batch_copies(vertices: usize, placements: usize) -> usize {
    (BATCH_VERTICES / vertices.max(1)).clamp(1, placements.max(1))
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct Vertex {
    pub(super) position: [f32; 3],
    pub(super) normal: [f32; 3],
    pub(super) color: [f32; 4],
    /// Which copy of the primitive in its batch.
    pub(super) copy: u32,
    /// The vertex's index in the file's primitive (skinned draws find its
    /// blended matrix by it; flat-shaded primitives split their vertices).
    pub(super) source: u32,
    /// Base-colour texture coordinates (0, 0 when untextured).
    pub(super) uv: [f32; 2],
    /// Skinned draws fed by the skin-drawn pass ([`super::drawn`]): the
    /// vertex's distinct vertex in its level (0 elsewhere).
    pub(super) distinct: u32,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Draw {
    /// `Pass::Mesh` (triangles of a primitive), `Pass::Skinned` (the same,
    /// placed by the skinning pass's matrices) or `Pass::Solid` (one
    /// ray-cast quad per placement).
    pub(super) pipeline: Pass,
    pub(super) first_index: u32,
    pub(super) index_count: u32,
    /// Vertices of one copy (the level's; an impostor quad's 4).
    pub(super) copy_vertices: u32,
    pub(super) vertex_offset: i32,
    /// Mesh draws: where the mesh's entries start, and 0. Impostor draws:
    /// 0, and where the mesh's entries end (the impostor list fills them
    /// from the end).
    pub(super) first: u32,
    pub(super) end: u32,
    /// The cull counter holding its list's length.
    pub(super) counter: u32,
    /// The first entry of the visible list's window the draw binds
    /// (`first` and `end` are absolute).
    pub(super) window: u32,
    pub(super) copies: u32,
    pub(super) cull: vk::CullModeFlags,
    pub(super) color: [f32; 4],
    /// Mesh and skinned draws: the index of its material in
    /// [`Batches::materials`] (its textures and factors, set 1).
    pub(super) material: u32,
    /// Alpha-blended (`alphaMode` BLEND): drawn after every opaque draw,
    /// farthest first by `centre`, the mean rest-pose world of its
    /// placements' bounding-sphere centres.
    pub(super) blended: bool,
    /// Mesh and skinned draws of a normal-mapped primitive with `TANGENT`s:
    /// drawn by the pipelines that read them (vertex binding 1).
    pub(super) tangents: bool,
    pub(super) centre: [f32; 3],
    /// Impostor draws: the solid's size and kind (`Push::solid`). Skinned
    /// draws: the bits of (first vertex record, joints, blend mode) of the
    /// skinning pass.
    pub(super) solid: [f32; 4],
    /// Skinned draws whose vertices the skin-drawn pass skins once a frame
    /// ([`super::drawn`]); `None`: blended in the vertex shader only.
    pub(super) once: Option<super::drawn::Once>,
    /// Its material has no texture but the base colour's
    /// ([`super::pipelines::Fragment::Plain`]).
    pub(super) plain: bool,
}

impl Draw {
    /// The mesh pipeline it draws with, and the one it draws with from the
    /// skin-drawn pass's positions (`None` for an impostor draw, or one the
    /// pass does not skin).
    pub(super) fn mesh_keys(&self) -> [Option<MeshKey>; 2] {
        if !matches!(self.pipeline, Pass::Mesh | Pass::Skinned) {
            return [None, None];
        }
        let fragment = match (self.tangents, self.plain) {
            (true, _) => Fragment::Tangents,
            (false, true) => Fragment::Plain,
            (false, false) => Fragment::Full,
        };
        let key = MeshKey {
            pass: self.pipeline,
            blended: self.blended,
            fragment,
        };
        let drawn = self.once.map(|_| MeshKey {
            pass: Pass::SkinnedDrawn,
            ..key
        });
        [Some(key), drawn]
    }
}

/// One mesh's placements, culled by one dispatch.
#[derive(Debug, Clone, Copy)]
pub(super) struct MeshCull {
    pub(super) first: u32,
    pub(super) count: u32,
    pub(super) sphere: [f32; 4],
    /// The centre of the mesh's solid, if it has one.
    pub(super) solid: Option<[f32; 3]>,
    /// Its first counter: one per level, then the impostor list's.
    pub(super) counter: u32,
    /// Levels of detail (≥ 1); the range holds `count × levels` entries.
    pub(super) levels: u32,
    /// Level `l ≥ 1`'s error as a share of the mesh's radius (0 past the
    /// mesh's levels): it is drawn at or under `lod_error / lods[l - 1]`
    /// pixels of radius.
    pub(super) lods: [f32; 4],
    /// 0 rigid; skinned: 1 linear blending, 2 dual quaternions.
    pub(super) skinned: u32,
    /// The first slot of the worlds window the cull binds (the placement
    /// list holds slots relative to it).
    pub(super) worlds_base: u32,
    /// The first entry of the window of the visible list (and of the
    /// placement list) the group is bound through.
    pub(super) window: u32,
}

impl MeshCull {
    /// Counters of the mesh (its levels and the impostor list).
    pub(super) fn counters(&self) -> u32 {
        self.levels + 1
    }
}

/// The scene's meshes as the draw pass reads them: per mesh its placement
/// list (slot, RGBA8 tint), cull record and batched primitives, and one
/// impostor quad draw per built-in shape. Pure data, built on the CPU.
pub(super) struct Batches {
    pub vertices: Vec<Vertex>,
    /// Per vertex its tangent (zero where its primitive has none): vertex
    /// binding 1, read by the tangent pipelines only.
    pub tangents: Vec<[f32; 4]>,
    pub indices: Vec<u32>,
    /// `[slot, tint]` per placement, grouped by mesh.
    pub instance_slots: Vec<[u32; 2]>,
    /// Per entry of `instance_slots`: the placement's own slot (`u32::MAX`
    /// for padding), so a selection can find its entries.
    pub entry_slots: Vec<u32>,
    pub draws: Vec<Draw>,
    pub culls: Vec<MeshCull>,
    pub triangle_count: u64,
    /// The draws' distinct materials (the first the built-in default).
    pub materials: Vec<DrawMaterial>,
    /// Per distinct vertex of the levels the skin-drawn pass skins, its
    /// index in the file's primitive ([`drawn::Once::sources`] on).
    pub once_sources: Vec<u32>,
    /// The vertices the skin-drawn pass writes at most: every group's
    /// placements times its once-skinned levels' distinct vertices.
    pub drawn_vertices: u32,
}

/// Primitive `p`'s draw material and the coordinates its vertices carry
/// (zeros where it has no textures, or no coordinates for them: then it
/// is drawn untextured).
/// Whether its glTF material is animated is returned too.
fn draw_material(p: &crate::mesh::Primitive, scene: &Scene) -> (DrawMaterial, Vec<[f32; 2]>, bool) {
    let animated = p.material.index.is_some_and(|m| scene.material_animated(m));
    let textured = p.texture.is_some() || p.material.textures().next().is_some();
    let has_uvs = textured && p.uvs.len() == p.positions.len();
    let uvs = if has_uvs {
        p.uvs.clone()
    } else {
        vec![[0.0; 2]; p.positions.len()]
    };
    let material = crate::mesh::Material {
        index: p.material.index.filter(|_| animated),
        ..p.material.without_textures(!has_uvs)
    };
    // An animated material's base colour comes from its uniform record.
    let base = if animated { p.base_color } else { [1.0; 4] };
    let material = DrawMaterial {
        texture: p.texture.filter(|_| has_uvs),
        gpu: GpuMaterial::of(&material, base),
        material,
    };
    (material, uvs, animated)
}

/// The rest-pose worlds, where a blended draw needs its centre.
fn rest_worlds(scene: &Scene, flat: &Flat) -> Option<Vec<glam::DAffine3>> {
    let blended = |p: &crate::mesh::Primitive| p.material.alpha == AlphaMode::Blend;
    (scene.meshes.iter().flat_map(|m| &m.primitives).any(blended))
        .then(|| crate::cpu::propagate_f64(&flat.parent, &flat.local))
}

/// The mean rest-pose world (`rest`) of the mesh-space point `centre`
/// over a group's placements.
fn rest_centre(rest: &[glam::DAffine3], group: &[[u32; 2]], centre: [f32; 3]) -> [f32; 3] {
    let c = glam::Vec3::from(centre).as_dvec3();
    let sum: glam::DVec3 = group
        .iter()
        .map(|&[slot, _]| rest[slot as usize].transform_point3(c))
        .sum();
    (sum / group.len().max(1) as f64).as_vec3().to_array()
}

/// The index of `m` in `materials`, added where new.
fn material_index(materials: &mut Vec<DrawMaterial>, m: DrawMaterial) -> u32 {
    match materials.iter().position(|x| *x == m) {
        Some(i) => i as u32,
        None => {
            materials.push(m);
            materials.len() as u32 - 1
        }
    }
}

/// Per coarser level, its measured error over the bounding radius (the
/// cull compares it with the pixel threshold): exact levels (error 0)
/// count as a tiny error, still ordered after the finer ones.
fn lod_errors(mesh: &Mesh, radius: f32, levels: usize) -> [f32; 4] {
    let mut lods = [0.0f32; 4];
    for (l, t) in lods.iter_mut().enumerate().take(levels - 1) {
        let error = mesh
            .primitives
            .iter()
            .filter_map(|p| p.lod(l + 1))
            .map(|lod| lod.error)
            .fold(0.0f32, f32::max);
        *t = (error / radius.max(f32::MIN_POSITIVE)).max(1e-12);
    }
    lods
}

/// Appends `copies` copies of primitive `p`'s vertices (with their source
/// indices, uvs and tangents) and indices, copy `c` numbered `c` in its
/// vertices.
fn push_copies(
    (vertices, tangents, indices): (&mut Vec<Vertex>, &mut Vec<[f32; 4]>, &mut Vec<u32>),
    p: &crate::mesh::Primitive,
    (sources, distinct): (&[u32], &[u32]),
    uvs: &[[f32; 2]],
    copies: usize,
) {
    for copy in 0..copies as u32 {
        if p.tangents.len() == p.positions.len() {
            tangents.extend_from_slice(&p.tangents);
        } else {
            tangents.resize(tangents.len() + p.positions.len(), [0.0; 4]);
        }
        vertices.extend(
            p.positions
                .iter()
                .zip(&p.normals)
                .zip(&p.colors)
                .zip(sources)
                .zip(uvs)
                .enumerate()
                .map(
                    |(v, ((((&position, &normal), &color), &source), &uv))| Vertex {
                        position,
                        normal,
                        color,
                        copy,
                        source,
                        uv,
                        distinct: distinct.get(v).copied().unwrap_or(0),
                    },
                ),
        );
        let base = copy * p.positions.len() as u32;
        indices.extend(p.indices.iter().map(|&i| i + base));
    }
}

/// Level `level` of primitive `p` as one batched draw of `copies` copies
/// from `first_index` and `vertex_offset`, before its group sets its
/// entries and counters: skinned (`skin`) or rigid, culling `facing` where
/// single-sided, with draw material `material` (its index, and whether it
/// has no texture but the base colour's).
fn template(
    p: &crate::mesh::Primitive,
    skin: Option<SkinDraw>,
    (first_index, vertex_offset, copies, level): (u32, i32, usize, usize),
    facing: vk::CullModeFlags,
    material: (u32, bool),
) -> Draw {
    Draw {
        pipeline: if skin.is_some() {
            Pass::Skinned
        } else {
            Pass::Mesh
        },
        first_index,
        index_count: (p.indices.len() * copies) as u32,
        copy_vertices: p.positions.len() as u32,
        copies: copies as u32,
        vertex_offset,
        first: level as u32,
        end: 0,
        counter: level as u32,
        window: 0,
        cull: match (p.double_sided, skin) {
            (true, _) => vk::CullModeFlags::NONE,
            (false, Some(_)) => vk::CullModeFlags::BACK,
            (false, None) => facing,
        },
        color: p.base_color,
        material: material.0,
        blended: p.material.alpha == AlphaMode::Blend,
        tangents: p.draws_tangents(),
        centre: [0.0; 3],
        solid: match skin {
            Some(d) => [
                f32::from_bits(d.first_record),
                f32::from_bits(d.joints),
                f32::from_bits(d.mode),
                f32::from_bits(d.eight as u32 | d.targets << 1),
            ],
            None => [0.0; 4],
        },
        once: None,
        plain: material.1,
    }
}

/// A mesh's placements of one class: (slot, RGBA8 tint).
type Placements = Vec<[u32; 2]>;

/// Per mesh and class (0 rigid, 1 skinned: the slot has a palette), its
/// placements' (slot, RGBA8 tint), and the sign their world determinants
/// share (0 where they differ). A mesh that a skinned node and a rigid
/// node share is drawn skinned and rigid.
fn placements_by_mesh(
    scene: &Scene,
    flat: &Flat,
    palette: &dyn Fn(usize) -> Option<u32>,
) -> (Vec<[Placements; 2]>, Vec<[Option<i8>; 2]>) {
    let det_sign = crate::flat::world_det_signs(scene, flat);
    let mut per_mesh: Vec<[Placements; 2]> = vec![[Vec::new(), Vec::new()]; scene.meshes.len()];
    let mut sign: Vec<[Option<i8>; 2]> = vec![[None; 2]; scene.meshes.len()];
    for_each_placement(scene, flat, |m, slot| {
        let class = palette(slot).is_some() as usize;
        let tint = flat
            .placement_tint
            .get(flat.source[slot].placement as usize)
            .copied()
            .unwrap_or(u32::MAX);
        per_mesh[m][class].push([slot as u32, tint]);
        let s = &mut sign[m][class];
        *s = Some(match *s {
            None => det_sign[slot],
            Some(prev) if prev == det_sign[slot] => prev,
            Some(_) => 0,
        });
    });
    (per_mesh, sign)
}

/// The geometry and materials the draws are built into, mesh by mesh.
#[derive(Default)]
struct Geometry {
    vertices: Vec<Vertex>,
    tangents: Vec<[f32; 4]>,
    indices: Vec<u32>,
    materials: Vec<DrawMaterial>,
    once_sources: Vec<u32>,
    triangle_count: u64,
}

impl Geometry {
    /// The draws of `mesh`, placed `placements` times, each primitive `k`
    /// skinned as `skin_at(k)` says, its vertices and materials added:
    /// one per primitive and level, before a group sets its entries and
    /// counters.
    fn mesh_templates(
        &mut self,
        scene: &Scene,
        mesh: &Mesh,
        skin_at: &dyn Fn(usize) -> Option<SkinDraw>,
        placements: usize,
        facing: vk::CullModeFlags,
    ) -> Vec<Draw> {
        let mut templates = Vec::new();
        for (k, p) in mesh.primitives.iter().enumerate() {
            let skin = skin_at(k);
            for level in 0..mesh.levels() {
                let (geometry, sources, flat) = level_geometry(p, level);
                let p = &geometry;
                let (m, uvs, animated) = draw_material(p, scene);
                let plain = m.material.textures().next().is_none();
                let material = (material_index(&mut self.materials, m), plain);
                let vertex_offset = self.vertices.len() as i32;
                let first_index = self.indices.len() as u32;
                if level == 0 {
                    self.triangle_count += (p.indices.len() / 3) as u64 * placements as u64;
                }
                // Flat-shaded skinned levels without morph targets: welded,
                // and skinned once per distinct vertex by the skin-drawn pass.
                let welded = match skin {
                    Some(s) if s.targets == 0 && flat && !p.draws_tangents() => {
                        Some(drawn::weld(p, &sources, &uvs))
                    }
                    _ => None,
                };
                let (p, sources, distinct, uvs, once) = match &welded {
                    Some(w) => {
                        let once = drawn::Once::new(&w.table, self.once_sources.len());
                        self.once_sources.extend(&w.table);
                        (
                            &w.primitive,
                            &w.sources,
                            &w.distinct[..],
                            &w.uvs,
                            Some(once),
                        )
                    }
                    None => (&**p, &sources, &[][..], &uvs, None),
                };
                let copies = batch_copies(p.positions.len(), placements);
                let out = (&mut self.vertices, &mut self.tangents, &mut self.indices);
                push_copies(out, p, (sources, distinct), uvs, copies);
                let at = (first_index, vertex_offset, copies, level);
                let t = template(p, skin, at, facing, material);
                // An animated material's base colour is its record's.
                let color = if animated { [1.0; 4] } else { t.color };
                templates.push(Draw { color, once, ..t });
            }
        }
        templates
    }
}

impl Batches {
    /// The sign of each placement's world determinant, where the scene
    /// fixes it ([`crate::flat::world_det_signs`]), picks the face each
    /// mesh culls. `skinned` says where the skinning pass keeps a skinned
    /// (mesh, primitive) and `palette` the palette of a skinned slot
    /// ([`crate::gpu::skin::Skinner`]); a mesh's skinned placements (those
    /// with a palette) draw their blends, are culled by their skinned
    /// bounds and cull no faces, and its rigid placements are drawn rigid.
    pub fn build(
        scene: &Scene,
        flat: &Flat,
        skinned: &dyn Fn(u32, usize) -> Option<SkinDraw>,
        palette: &dyn Fn(usize) -> Option<u32>,
        limits: Limits,
    ) -> Batches {
        let meshes: &[Mesh] = &scene.meshes;
        let (per_mesh, sign) = placements_by_mesh(scene, flat, palette);
        let mut g = Geometry {
            materials: vec![DrawMaterial::default()],
            ..Geometry::default()
        };
        let (mut instance_slots, mut draws, mut culls) = (vec![], vec![], vec![]);
        let mut entry_slots: Vec<u32> = Vec::new();
        let rest = rest_worlds(scene, flat);
        let mut next_counter = 0u32;
        let mut drawn_vertices = drawn::Budget::new(limits.drawn_vertices);
        for (m, mesh) in meshes.iter().enumerate() {
            for class in 0..2 {
                let slots = &per_mesh[m][class];
                let Some((centre, radius)) = mesh.bounding_sphere() else {
                    continue;
                };
                if slots.is_empty() {
                    continue;
                }
                let skin_at = |k: usize| skinned(m as u32, k).filter(|_| class == 1);
                let is_skinned = skin_at(0).is_some();
                let levels = mesh.levels();
                let lods = lod_errors(mesh, radius, levels);
                // A closed mesh culls the faces that point away: back faces,
                // or front faces where every placement is mirrored (det < 0).
                let facing = match sign[m][class] {
                    Some(1) => vk::CullModeFlags::BACK,
                    Some(-1) => vk::CullModeFlags::FRONT,
                    _ => vk::CullModeFlags::NONE,
                };
                // The mesh's draws, once: each group below draws them from its
                // own entries with its own counters (`first`: the level).
                let templates = g.mesh_templates(scene, mesh, &skin_at, slots.len(), facing);
                // Groups of placements that fit the windows: their entries (all
                // levels) one window of the visible list, and their slots one
                // window of the worlds (skinned placements are found by palette).
                let groups = chunks(
                    slots.len() as u32,
                    1,
                    (limits.entry_span / levels as u32).max(1),
                    |k| k,
                    |k| k + 1,
                    limits.worlds.span(),
                    |k| Some(slots[k as usize][0]).filter(|_| !is_skinned),
                );
                for c in groups {
                    let group = &slots[c.start as usize..c.end as usize];
                    let count = group.len() as u32;
                    // A group starts at a window start.
                    instance_slots.resize(
                        instance_slots.len().next_multiple_of(ALIGN as usize),
                        [0; 2],
                    );
                    entry_slots.resize(instance_slots.len(), u32::MAX);
                    entry_slots.extend(group.iter().map(|&[slot, _]| slot));
                    let first = instance_slots.len() as u32;
                    // Skinned groups have no keys: they read no worlds.
                    let worlds_base = c.keys.map_or(0, |(lo, hi)| limits.worlds.base(lo, hi));
                    if is_skinned {
                        // A skinned placement is found by its palette.
                        instance_slots.extend(group.iter().map(|&[slot, tint]| {
                            [palette(slot as usize).unwrap_or_default(), tint]
                        }));
                    } else {
                        instance_slots
                            .extend(group.iter().map(|&[slot, tint]| [slot - worlds_base, tint]));
                    }
                    // Padding for the shared ranges: one block per level.
                    instance_slots
                        .extend(std::iter::repeat_n([0u32; 2], group.len() * (levels - 1)));
                    entry_slots.resize(instance_slots.len(), u32::MAX);
                    let counter = next_counter;
                    let cull = MeshCull {
                        first,
                        count,
                        sphere: [centre[0], centre[1], centre[2], radius],
                        solid: mesh.solid.map(|s| s.centre),
                        counter,
                        levels: levels as u32,
                        lods,
                        skinned: match skin_at(0) {
                            Some(d) => 1 + d.mode,
                            None => 0,
                        },
                        worlds_base,
                        window: 0,
                    };
                    next_counter += cull.counters();
                    culls.push(cull);
                    let centre = rest
                        .as_deref()
                        .map_or([0.0; 3], |w| rest_centre(w, group, centre));
                    draws.extend(templates.iter().map(|t| Draw {
                        first: first + t.first * count,
                        counter: counter + t.counter,
                        centre,
                        once: t.once.and_then(|o| o.place(count, &mut drawn_vertices)),
                        ..*t
                    }));
                    if let Some(solid) = &mesh.solid {
                        draws.push(impostor::quad_draw(
                            solid,
                            group.len(),
                            first,
                            counter + levels as u32,
                            &mut g.indices,
                        ));
                    }
                }
            }
        }
        Batches {
            vertices: g.vertices,
            tangents: g.tangents,
            indices: g.indices,
            instance_slots,
            entry_slots,
            draws,
            culls,
            triangle_count: g.triangle_count,
            materials: g.materials,
            once_sources: g.once_sources,
            drawn_vertices: drawn_vertices.used(),
        }
    }

    /// Sets each group's and draw's visible-list window, once the list's
    /// `window` is known.
    pub fn place_windows(&mut self, window: &Window) {
        let mut by_counter = std::collections::HashMap::new();
        for c in &mut self.culls {
            c.window = window.base(c.first, c.first + c.count * c.levels);
            for k in 0..c.counters() {
                by_counter.insert(c.counter + k, c.window);
            }
        }
        for d in &mut self.draws {
            d.window = by_counter[&d.counter];
        }
    }

    /// The initial `VkDrawIndexedIndirectCommand` of each draw
    /// (`[index_count, 0, first_index, vertex_offset, 0]`; the cull pass
    /// writes the instance count).
    pub fn indirect(&self) -> Vec<[u32; 5]> {
        self.draws
            .iter()
            .map(|d| [d.index_count, 0, d.first_index, d.vertex_offset as u32, 0])
            .collect()
    }

    /// `[cull counter, copies, distinct vertices, skin-drawn slot]` of
    /// each draw, for the instance-count pass (which also sizes the
    /// skin-drawn dispatch of each draw that has one, numbered in draw
    /// order; 0, 0 for the others).
    pub fn draw_counter(&self) -> Vec<[u32; 4]> {
        let mut slot = 0;
        (self.draws.iter())
            .map(|d| match d.once {
                Some(o) => {
                    slot += 1;
                    [d.counter, d.copies, o.distinct, slot - 1]
                }
                None => [d.counter, d.copies, 0, 0],
            })
            .collect()
    }
}

/// Level `level` of `p` (0: `p` itself) as drawn: completed (flat-shaded
/// primitives split, one vertex per index), simplified levels keeping only
/// the vertices they use; with each vertex's index in the file's primitive,
/// and whether its normals are the flat ones completing made.
fn level_geometry(
    p: &crate::mesh::Primitive,
    level: usize,
) -> (std::borrow::Cow<'_, crate::mesh::Primitive>, Vec<u32>, bool) {
    use std::borrow::Cow;
    let Some(lod) = p.lod(level) else {
        let flat = p.normals.len() != p.positions.len();
        // Completing splits a primitive without normals into flat-shaded
        // triangles, one vertex per index in order (`Primitive::complete`).
        let sources: Vec<u32> = if p.normals.len() == p.positions.len() {
            (0..p.positions.len() as u32).collect()
        } else {
            p.indices.clone()
        };
        let p = if p.is_complete() {
            Cow::Borrowed(p)
        } else {
            Cow::Owned(p.clone().complete())
        };
        return (p, sources, flat);
    };
    // The vertices the level uses, in first-use order.
    let mut remap = vec![u32::MAX; p.positions.len()];
    let mut used = Vec::new();
    let indices: Vec<u32> = lod
        .indices
        .iter()
        .map(|&i| {
            if remap[i as usize] == u32::MAX {
                remap[i as usize] = used.len() as u32;
                used.push(i);
            }
            remap[i as usize]
        })
        .collect();
    // Per-vertex attributes of the used vertices (absent ones stay absent).
    fn pick<T: Copy>(v: &[T], used: &[u32], n: usize) -> Vec<T> {
        if v.len() == n {
            used.iter().map(|&i| v[i as usize]).collect()
        } else {
            Vec::new()
        }
    }
    let n = p.positions.len();
    let normals = if lod.flat {
        Vec::new()
    } else if lod.normals.len() == n {
        pick(&lod.normals, &used, n)
    } else {
        pick(&p.normals, &used, n)
    };
    let sub = crate::mesh::Primitive {
        positions: pick(&p.positions, &used, n),
        tangents: if normals.is_empty() {
            Vec::new()
        } else {
            pick(&p.tangents, &used, n)
        },
        normals,
        colors: pick(&p.colors, &used, n),
        indices,
        joints: pick(&p.joints, &used, n),
        weights: pick(&p.weights, &used, n),
        uvs: pick(&p.uvs, &used, n),
        texture: p.texture,
        base_color: p.base_color,
        double_sided: p.double_sided,
        material: p.material.clone(),
        lods: Vec::new(),
        // Morphed by the file's vertex (`sources`), from the shared deltas.
        targets: Vec::new(),
    };
    let flat = sub.normals.len() != sub.positions.len();
    let sources = if flat {
        sub.indices.iter().map(|&i| used[i as usize]).collect()
    } else {
        used
    };
    (Cow::Owned(sub.complete()), sources, flat)
}

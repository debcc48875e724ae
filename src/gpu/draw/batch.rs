//! The scene's meshes as the draw pass reads them, built on the CPU: per
//! mesh, its placements (slot, tint) and cull record; per primitive, one
//! indirect draw in *batches*: the vertex buffer holds `copies` copies of
//! the primitive (up to [`BATCH_VERTICES`] vertices), each vertex tagged
//! with its copy, and copy `c` of instance `i` draws list entry
//! `i·copies + c`.

use ash::vk;

use super::{Pass, for_each_placement, impostor};
use crate::{flat::Flat, mesh::Mesh, scene::Scene};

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
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Draw {
    /// `Pass::Mesh` (triangles of a primitive), `Pass::Skinned` (the same,
    /// placed by the skinning pass's matrices) or `Pass::Solid` (one
    /// ray-cast quad per placement).
    pub(super) pipeline: Pass,
    pub(super) first_index: u32,
    pub(super) index_count: u32,
    pub(super) vertex_offset: i32,
    /// Mesh draws: where the mesh's entries start, and 0. Impostor draws:
    /// 0, and where the mesh's entries end (the impostor list fills them
    /// from the end).
    pub(super) first: u32,
    pub(super) end: u32,
    /// The cull counter holding its list's length.
    pub(super) counter: u32,
    pub(super) copies: u32,
    pub(super) cull: vk::CullModeFlags,
    pub(super) color: [f32; 4],
    /// The base-colour texture (mesh and skinned draws).
    pub(super) texture: Option<u32>,
    /// Impostor draws: the solid's size and kind (`Push::solid`). Skinned
    /// draws: the bits of (first output vertex, vertices per placement) of
    /// the skinning pass.
    pub(super) solid: [f32; 4],
}

/// One mesh's placements, culled by one dispatch.
#[derive(Debug, Clone, Copy)]
pub(super) struct MeshCull {
    pub(super) first: u32,
    pub(super) count: u32,
    pub(super) sphere: [f32; 4],
    /// The centre of the mesh's solid, if it has one.
    pub(super) solid: Option<[f32; 3]>,
    pub(super) counter: u32,
}

/// The scene's meshes as the draw pass reads them: per mesh its placement
/// list (slot, RGBA8 tint), cull record and batched primitives, and one
/// impostor quad draw per built-in shape. Pure data, built on the CPU.
pub(super) struct Batches {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
    /// `[slot, tint]` per placement, grouped by mesh.
    pub instance_slots: Vec<[u32; 2]>,
    pub draws: Vec<Draw>,
    pub culls: Vec<MeshCull>,
    pub triangle_count: u64,
}

impl Batches {
    /// The sign of each placement's world determinant, where the scene
    /// fixes it ([`crate::flat::world_det_signs`]), picks the face each
    /// mesh culls. `skinned` says where the skinning pass put a skinned
    /// (mesh, primitive) ([`crate::gpu::skin::Skinner::group`]); a mesh all
    /// of whose placements are skinned draws from there, is not culled (its
    /// node's world does not bound it) and culls no faces.
    pub fn build(
        scene: &Scene,
        flat: &Flat,
        skinned: &dyn Fn(u32, usize) -> Option<(u32, u32)>,
    ) -> Batches {
        let meshes: &[Mesh] = &scene.meshes;
        let det_sign = crate::flat::world_det_signs(scene, flat);
        // Per placement: (slot, RGBA8 tint), grouped by mesh.
        let mut per_mesh: Vec<Vec<[u32; 2]>> = vec![Vec::new(); meshes.len()];
        let mut sign: Vec<Option<i8>> = vec![None; meshes.len()];
        let mut all_skinned = vec![true; meshes.len()];
        for_each_placement(scene, flat, |m, slot| {
            all_skinned[m] &= scene.nodes[flat.source[slot].node as usize].skin.is_some();
            let tint = flat
                .placement_tint
                .get(flat.source[slot].placement as usize)
                .copied()
                .unwrap_or(u32::MAX);
            per_mesh[m].push([slot as u32, tint]);
            let s = &mut sign[m];
            *s = Some(match *s {
                None => det_sign[slot],
                Some(prev) if prev == det_sign[slot] => prev,
                Some(_) => 0,
            });
        });
        let (mut vertices, mut indices, mut instance_slots, mut draws, mut culls) =
            (vec![], vec![], vec![], vec![], vec![]);
        let mut triangle_count = 0u64;
        for (m, mesh) in meshes.iter().enumerate() {
            let slots = &per_mesh[m];
            let Some((centre, radius)) = mesh.bounding_sphere() else {
                continue;
            };
            if slots.is_empty() {
                continue;
            }
            let first = instance_slots.len() as u32;
            instance_slots.extend_from_slice(slots);
            let counter = 2 * culls.len() as u32;
            let skinned_at = |k: usize| skinned(m as u32, k).filter(|_| all_skinned[m]);
            let radius = if skinned_at(0).is_some() {
                1e18
            } else {
                radius
            };
            culls.push(MeshCull {
                first,
                count: slots.len() as u32,
                sphere: [centre[0], centre[1], centre[2], radius],
                solid: mesh.solid.map(|s| s.centre),
                counter,
            });
            // A closed mesh culls the faces that point away: back faces,
            // or front faces where every placement is mirrored (det < 0).
            let facing = match sign[m] {
                Some(1) => vk::CullModeFlags::BACK,
                Some(-1) => vk::CullModeFlags::FRONT,
                _ => vk::CullModeFlags::NONE,
            };
            for (k, p) in mesh.primitives.iter().enumerate() {
                // Completing splits a primitive without normals into flat-
                // shaded triangles, one vertex per index in order
                // (`Primitive::complete`).
                let sources: Vec<u32> = if p.normals.len() == p.positions.len() {
                    (0..p.positions.len() as u32).collect()
                } else {
                    p.indices.clone()
                };
                let p = if p.is_complete() {
                    std::borrow::Cow::Borrowed(p)
                } else {
                    std::borrow::Cow::Owned(p.clone().complete())
                };
                let skin = skinned_at(k);
                let uvs = if p.texture.is_some() && p.uvs.len() == p.positions.len() {
                    p.uvs.clone()
                } else {
                    vec![[0.0; 2]; p.positions.len()]
                };
                let vertex_offset = vertices.len() as i32;
                let first_index = indices.len() as u32;
                let copies = batch_copies(p.positions.len(), slots.len());
                for copy in 0..copies as u32 {
                    vertices.extend(
                        p.positions
                            .iter()
                            .zip(&p.normals)
                            .zip(&p.colors)
                            .zip(&sources)
                            .zip(&uvs)
                            .map(|((((&position, &normal), &color), &source), &uv)| Vertex {
                                position,
                                normal,
                                color,
                                copy,
                                source,
                                uv,
                            }),
                    );
                    let base = copy * p.positions.len() as u32;
                    indices.extend(p.indices.iter().map(|&i| i + base));
                }
                triangle_count += (p.indices.len() / 3) as u64 * slots.len() as u64;
                draws.push(Draw {
                    pipeline: if skin.is_some() {
                        Pass::Skinned
                    } else {
                        Pass::Mesh
                    },
                    first_index,
                    index_count: (p.indices.len() * copies) as u32,
                    copies: copies as u32,
                    vertex_offset,
                    first,
                    end: 0,
                    counter,
                    cull: if p.double_sided || skin.is_some() {
                        vk::CullModeFlags::NONE
                    } else {
                        facing
                    },
                    color: p.base_color,
                    texture: p.texture.filter(|_| uvs.len() == p.positions.len()),
                    solid: match skin {
                        Some((first, n)) => [f32::from_bits(first), f32::from_bits(n), 0.0, 0.0],
                        None => [0.0; 4],
                    },
                });
            }
            if let Some(solid) = &mesh.solid {
                draws.push(impostor::quad_draw(
                    solid,
                    slots.len(),
                    first,
                    counter + 1,
                    &mut indices,
                ));
            }
        }
        Batches {
            vertices,
            indices,
            instance_slots,
            draws,
            culls,
            triangle_count,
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

    /// `[cull counter, copies]` of each draw, for the instance-count pass.
    pub fn draw_counter(&self) -> Vec<[u32; 2]> {
        self.draws.iter().map(|d| [d.counter, d.copies]).collect()
    }
}

//! Impostors: a built-in shape a few pixels across drawn as one quad whose
//! fragments ray-cast the exact surface (`vs_solid` / `fs_solid` in
//! `shaders/draw.wgsl`). The host side is small: the threshold, and one
//! indexed draw of batched quads per shape, whose kind and size ride in
//! the push constants so the shader's branch on the kind is uniform.

use ash::vk;

use super::{
    Pass,
    batch::{Draw, batch_copies},
};
use crate::mesh::Solid;

/// A placement whose sphere projects to fewer pixels of radius than this is
/// drawn as a ray-cast impostor of its solid, where the mesh has one
/// (built-in shapes). Below it the facets' silhouette the ray-cast replaces
/// is not seen, and the triangles saved are many.
pub const IMPOSTOR_BELOW_PIXELS: f32 = 8.0;

/// The impostor draw of `placements` placements of `solid`, whose list
/// fills the mesh's range from `end` backwards and whose cull counter is
/// `counter`; appends the quads' indices (no vertex buffer: the index is
/// 4 × copy + corner).
pub(super) fn quad_draw(
    solid: &Solid,
    placements: usize,
    first: u32,
    counter: u32,
    indices: &mut Vec<u32>,
) -> Draw {
    let first_index = indices.len() as u32;
    let copies = batch_copies(4, placements) as u32;
    for copy in 0..copies {
        let b = 4 * copy;
        indices.extend([b, b + 1, b + 2, b + 2, b + 1, b + 3]);
    }
    Draw {
        pipeline: Pass::Solid,
        first_index,
        index_count: 6 * copies,
        copy_vertices: 4,
        copies,
        vertex_offset: 0,
        first: 0,
        end: first + placements as u32,
        counter,
        window: 0,
        cull: vk::CullModeFlags::NONE,
        color: solid.color,
        material: 0,
        blended: false,
        tangents: false,
        centre: [0.0; 3],
        solid: [
            solid.size[0],
            solid.size[1],
            solid.size[2],
            solid.kind as u32 as f32,
        ],
        once: None,
        plain: false,
    }
}

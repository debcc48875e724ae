//! The skin-drawn pass (`shaders/skin_drawn.wgsl`): after culling, each
//! skinned placement drawn this frame has the distinct vertices of its
//! level blended once, into a per-frame buffer that its draw reads
//! (`draw.wgsl` `vs_skinned_drawn`), instead of every vertex the draw
//! shades blending its eight palette entries again.
//!
//! Only flat-shaded skinned levels without morph targets take this path:
//! their vertices are split per triangle (the Fox's 576 triangles carry
//! 1,728 vertices for 290 distinct positions and influences), and their
//! normals, the faces', are taken from the derivatives of the skinned
//! position in the fragment shader (`fs_skinned_drawn`). The output holds
//! one slot per placement of a group for every once-skinned level
//! (any placement may be drawn at any level), within [`DRAWN_BYTES`];
//! groups past it, and every frame whose view turns the pass off
//! ([`super::View::skin_drawn`]), blend in the vertex shader as before.

use ash::vk;

use super::{COUNTERS, DRAWN, DRAWN_ARGS, ONCE_SOURCES, Renderer, VISIBLE};
use crate::gpu::{Buffer, Context, GpuError, pipeline::Bound, pipeline::spirv};

/// The most bytes the skin-drawn pass's output may take (three f32 a
/// vertex).
pub const DRAWN_BYTES: u64 = 256 << 20;

/// A skinned level whose vertices the skin-drawn pass skins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(in crate::gpu::draw) struct Once {
    /// Its distinct vertices: the skinned positions one placement needs.
    pub distinct: u32,
    /// Where their sources (indices in the file's primitive) start in
    /// [`super::batch::Batches::once_sources`].
    pub sources: u32,
    /// The first output vertex of its group's placements (placement `k`
    /// of the level's list at `out + k·distinct`); set per group.
    pub out: u32,
}

/// The output vertices handed out so far, against a limit.
pub(in crate::gpu::draw) struct Budget {
    limit: u64,
    used: u64,
}

impl Budget {
    pub fn new(limit: u64) -> Budget {
        Budget {
            limit: limit.min(u32::MAX as u64),
            used: 0,
        }
    }

    pub fn used(&self) -> u32 {
        self.used as u32
    }
}

impl Once {
    /// A level whose distinct vertices' sources are `table`, stored from
    /// `at`.
    pub fn new(table: &[u32], at: usize) -> Once {
        Once {
            distinct: table.len() as u32,
            sources: at as u32,
            out: 0,
        }
    }

    /// This level for a group of `count` placements, its output taken from
    /// `budget`; `None` where the budget has no room left (the group then
    /// blends in the vertex shader).
    pub fn place(self, count: u32, budget: &mut Budget) -> Option<Once> {
        let need = count as u64 * self.distinct as u64;
        (budget.used + need <= budget.limit).then(|| {
            let out = budget.used as u32;
            budget.used += need;
            Once { out, ..self }
        })
    }
}

/// The distinct vertices of a flat-shaded skinned level `p` (its
/// vertices' file indices `sources`): per vertex its distinct vertex, and
/// per distinct vertex the first source with its position, joints and
/// weights (the same bits skin alike).
pub(in crate::gpu::draw) fn distinct_vertices(
    p: &crate::mesh::Primitive,
    sources: &[u32],
) -> (Vec<u32>, Vec<u32>) {
    let mut seen = std::collections::HashMap::new();
    let mut table = Vec::new();
    let per_vertex = (0..p.positions.len())
        .map(|v| {
            let mut key = [0u32; 19];
            for (k, x) in key.iter_mut().zip(p.positions[v]) {
                *k = x.to_bits();
            }
            key[3..11].copy_from_slice(&p.joints[v]);
            for (k, w) in key[11..].iter_mut().zip(p.weights[v]) {
                *k = w.to_bits();
            }
            *seen.entry(key).or_insert_with(|| {
                table.push(sources[v]);
                table.len() as u32 - 1
            })
        })
        .collect();
    (per_vertex, table)
}

/// A skin-drawn level as drawn: its corners welded where they draw alike
/// (the same distinct vertex, colour and texture coordinates), indexed, so
/// the vertex stage shades each once where its cache holds it. Normals are
/// zero: the fragment shader takes the face's from derivatives.
pub(in crate::gpu::draw) struct Welded {
    pub primitive: crate::mesh::Primitive,
    /// Per welded vertex: a file index with its position and influences,
    /// its distinct vertex, its texture coordinates.
    pub sources: Vec<u32>,
    pub distinct: Vec<u32>,
    pub uvs: Vec<[f32; 2]>,
    /// Per distinct vertex, its source ([`distinct_vertices`]).
    pub table: Vec<u32>,
}

/// Level `p` (flat-shaded, skinned, one vertex per corner) welded, with
/// its vertices' file indices `sources` and coordinates `uvs`.
pub(in crate::gpu::draw) fn weld(
    p: &crate::mesh::Primitive,
    sources: &[u32],
    uvs: &[[f32; 2]],
) -> Welded {
    let (per_vertex, table) = distinct_vertices(p, sources);
    let mut seen = std::collections::HashMap::new();
    let mut w = Welded {
        primitive: crate::mesh::Primitive {
            indices: Vec::with_capacity(p.indices.len()),
            texture: p.texture,
            base_color: p.base_color,
            double_sided: p.double_sided,
            material: p.material.clone(),
            ..Default::default()
        },
        sources: Vec::new(),
        distinct: Vec::new(),
        uvs: Vec::new(),
        table,
    };
    let q = &mut w.primitive;
    for &i in &p.indices {
        let v = i as usize;
        let colour = p.colors[v].map(f32::to_bits);
        let uv = uvs[v].map(f32::to_bits);
        let key = (per_vertex[v], colour, uv);
        let k = *seen.entry(key).or_insert_with(|| {
            q.positions.push(p.positions[v]);
            q.normals.push([0.0; 3]);
            q.colors.push(p.colors[v]);
            w.sources.push(sources[v]);
            w.distinct.push(per_vertex[v]);
            w.uvs.push(uvs[v]);
            q.positions.len() as u32 - 1
        });
        q.indices.push(k);
    }
    w
}

/// Push constants of `skin_drawn.wgsl`, in field order.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct DrawnPush {
    /// First entry of the level's list (relative to the window), distinct
    /// vertices, first output vertex, the list's counter.
    list: [u32; 4],
    /// The skinning pass's (first vertex record, joints, blend mode, 1
    /// where it has influences 5-8).
    skin: [u32; 4],
    /// First source, 0, 0, 0.
    sources: [u32; 4],
}

impl Renderer {
    /// The draws (primitive levels of a group) the skin-drawn pass skins.
    pub fn skin_drawn_levels(&self) -> usize {
        self.draws.iter().filter(|d| d.once.is_some()).count()
    }

    /// The skin-drawn pass's layout, pipeline and set, reading the
    /// skinning pass's palette, rigid parts, vertex records, morph deltas
    /// and weights (`skinned`).
    pub(super) fn create_drawn(
        &mut self,
        ctx: &Context,
        [palette, rigid, records, deltas, weights]: [&Buffer; 5],
    ) -> Result<(), GpuError> {
        let b = &self.buffers;
        self.drawn_layout = ctx.create_windowed_layout(
            "skin drawn",
            9,
            &[0],
            std::mem::size_of::<DrawnPush>() as u32,
        )?;
        self.drawn_pipeline =
            ctx.create_compute_pipeline(&self.drawn_layout, spirv!("skin_drawn", "skin_drawn"))?;
        self.drawn_set = ctx.create_windowed_set(
            self.drawn_layout.set_layout,
            &[
                Bound::Window(&b[VISIBLE], self.entries),
                Bound::Whole(&b[COUNTERS]),
                Bound::Whole(palette),
                Bound::Whole(rigid),
                Bound::Whole(records),
                Bound::Whole(deltas),
                Bound::Whole(weights),
                Bound::Whole(&b[ONCE_SOURCES]),
                Bound::Whole(&b[DRAWN]),
            ],
        )?;
        Ok(())
    }

    /// Records the skin-drawn pass, after the cull pass's `finish` (which
    /// wrote its dispatch sizes) and before the draws.
    pub(super) fn record_skin_drawn(&self, ctx: &Context, cmd: vk::CommandBuffer) {
        let d = &ctx.device;
        crate::gpu::pipeline::memory_barrier(
            d,
            cmd,
            (
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::AccessFlags::SHADER_WRITE,
            ),
            (
                vk::PipelineStageFlags::DRAW_INDIRECT | vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::AccessFlags::INDIRECT_COMMAND_READ | vk::AccessFlags::SHADER_READ,
            ),
        );
        let layout = self.drawn_layout.layout;
        // SAFETY: pipeline, layout, set and buffers are owned by `self`; the
        // push constants match the layout's range; the offsets are window
        // starts; every indirect record lies in the args buffer.
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.drawn_pipeline);
            let once = self.draws.iter().filter_map(|d| Some((d, d.once?)));
            for (slot, (draw, o)) in once.enumerate() {
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::COMPUTE,
                    layout,
                    0,
                    &[self.drawn_set.set],
                    &[self.entries.offset(draw.window)],
                );
                let bits = draw.solid.map(f32::to_bits);
                let push = DrawnPush {
                    list: [draw.first - draw.window, o.distinct, o.out, draw.counter],
                    skin: [bits[0], bits[1], bits[2], bits[3] & 1],
                    sources: [o.sources, 0, 0, 0],
                };
                d.cmd_push_constants(
                    cmd,
                    layout,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    bytemuck::bytes_of(&push),
                );
                d.cmd_dispatch_indirect(cmd, self.buffers[DRAWN_ARGS].raw, slot as u64 * 12);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vertices_alike_in_position_and_influences_are_skinned_once() {
        let p = crate::mesh::Primitive {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0; 3], [0.0; 3]],
            joints: vec![[0; 8], [0; 8], [0; 8], [1, 0, 0, 0, 0, 0, 0, 0]],
            weights: vec![[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]; 4],
            ..Default::default()
        };
        let (per_vertex, table) = distinct_vertices(&p, &[7, 8, 9, 10]);
        // Vertex 2 is vertex 0 again; vertex 3 differs only in its joint.
        assert_eq!(per_vertex, [0, 1, 0, 2]);
        assert_eq!(table, [7, 8, 10]);
    }

    #[test]
    fn the_budget_stops_at_u32_offsets() {
        // A budget past u32 is held at u32::MAX vertices: offsets into the
        // output stay u32. 65,536 placements of 65,536 distinct vertices
        // (2^32) do not fit; one fewer vertex each does.
        let mut budget = Budget::new(u64::MAX);
        assert_eq!(
            Once::new(&vec![0; 65536], 0).place(65536, &mut budget),
            None
        );
        let fits = Once::new(&vec![0; 65535], 0).place(65536, &mut budget);
        assert_eq!(fits.map(|o| o.out), Some(0));
        assert_eq!(budget.used(), 65536 * 65535);
        assert_eq!(Once::new(&[0], 0).place(65536, &mut budget), None);
    }

    #[test]
    fn a_group_past_the_budget_blends_in_the_vertex_shader() {
        let once = Once::new(&[0; 290], 5);
        let mut budget = Budget::new(1000);
        assert_eq!(
            once.place(2, &mut budget),
            Some(Once {
                distinct: 290,
                sources: 5,
                out: 0
            })
        );
        // 580 more would pass the 1,000.
        assert_eq!(once.place(2, &mut budget), None);
        assert_eq!(budget.used(), 580);
        assert_eq!(once.place(1, &mut budget).map(|o| o.out), Some(580));
        assert_eq!(budget.used(), 870);
    }
}

//! The graphics pass: a compute pass culls the placements of each mesh from
//! the propagation pass's world buffer and sorts them into a full list and,
//! for built-in shapes a few pixels across, an impostor list
//! (`shaders/cull.wgsl`); one indirect instanced draw per primitive and one
//! per impostor list then pull their entries in the vertex shader
//! (`shaders/draw.wgsl`), with a depth buffer, MSAA where supported, a
//! directional light and a ground grid. Draws into any colour target: an
//! offscreen image ([`Offscreen`]) or a swapchain image.
//!
//! One file per concern: [`batch`] (placement lists and batched geometry,
//! built on the CPU), [`cull`] (the cull + indirect-count compute pass),
//! [`drawn`] (skinning the drawn placements' distinct vertices once),
//! [`impostor`] (ray-cast quads for small built-in shapes), [`pipelines`]
//! (shader modules and graphics pipelines), [`pass`] (recording a draw
//! pass: begin, draws, grid, end) and [`target`] (offscreen targets and the
//! window's backdrop).

mod batch;
mod cull;
mod drawn;
mod impostor;
mod pass;
mod pipelines;
mod target;
mod texture;

use ash::vk;
use gpu_allocator::MemoryLocation;
use rayon::prelude::*;

use super::{
    Buffer, BufferDesc, Context, GpuError,
    pipeline::{ComputeLayout, StorageSet},
    propagate::Windowed,
    skin::Skinner,
    storage_window::Window,
};
use crate::{flat::Flat, flat::NOT_A_CELL, scene::Scene};
pub use batch::{BATCH_VERTICES, LOD_PIXEL_ERROR, batch_copies};
use batch::{Batches, Draw, MeshCull, Vertex};
pub use cull::HIDDEN_BELOW_PIXELS;
pub use impostor::IMPOSTOR_BELOW_PIXELS;
pub use pass::{begin_overlay, begin_rendering, end_rendering_then};
use pipelines::Pass;
pub use target::{Backdrop, BackdropCounts, BackdropUse, Offscreen};

pub const DEPTH_FORMAT: vk::Format = vk::Format::D32_SFLOAT;

/// Offscreen renders are sRGB RGBA8: the PNG stores exactly these bytes.
pub const OFFSCREEN_FORMAT: vk::Format = vk::Format::R8G8B8A8_SRGB;

pub const CLEAR: [f32; 4] = [0.055, 0.063, 0.085, 1.0];

/// Push constants of `draw.wgsl`, in field order.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Push {
    pub view_proj: [f32; 16],
    pub color: [f32; 4],
    /// Impostor draws: the solid's size and kind.
    pub solid: [f32; 4],
    pub eye: [f32; 4],
    /// Mesh draws: first entry of the mesh's list, copies per instance,
    /// counter of the list, 0. Impostor draws: 0, copies per instance,
    /// counter of the list, end of the mesh's range.
    pub batch: [u32; 4],
}

/// What a frame looks at.
#[derive(Debug, Clone, Copy)]
pub struct View {
    pub view_proj: glam::Mat4,
    pub eye: glam::Vec3,
    /// Ground height, grid cell size, grid radius.
    pub ground_y: f32,
    pub grid_cell: f32,
    pub grid_radius: f32,
    /// Placements of built-in shapes under this radius in pixels are drawn
    /// as impostors ([`IMPOSTOR_BELOW_PIXELS`] by default; 0: never).
    pub impostors_below: f32,
    /// A placement draws the coarsest level of detail whose simplification
    /// error projects to at most this many pixels ([`LOD_PIXEL_ERROR`] by
    /// default; 0: always the full mesh).
    pub lod_error: f32,
    /// How materials are lit.
    pub shading: crate::mesh::Shading,
    /// Skinned levels that can take it are skinned once per distinct
    /// vertex by the skin-drawn pass ([`drawn`]; the default); `false`:
    /// every drawn vertex blends in the vertex shader.
    pub skin_drawn: bool,
}

impl Push {
    /// The view's part, the rest zero (colour white).
    fn for_view(view: &View) -> Push {
        Push {
            view_proj: view.view_proj.to_cols_array(),
            color: [1.0; 4],
            solid: [0.0; 4],
            eye: view.eye.extend(1.0).to_array(),
            batch: [0; 4],
        }
    }
}

impl View {
    /// Everything the backdrop (clear colour and ground grid) depends on
    /// besides the target's size, as bits.
    fn backdrop_key(&self) -> [u32; 22] {
        let mut key = [0u32; 22];
        let values = self.view_proj.to_cols_array().into_iter().chain(
            self.eye.to_array().into_iter().chain([
                self.ground_y,
                self.grid_cell,
                self.grid_radius,
            ]),
        );
        for (k, v) in key.iter_mut().zip(values) {
            *k = v.to_bits();
        }
        key
    }
}

/// How many placements the last culled frame drew (see
/// [`Renderer::read_drawn`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Drawn {
    /// Placements drawn with their full mesh, with a simplified level of
    /// detail, and as ray-cast impostors.
    pub full: u64,
    pub simplified: u64,
    pub impostors: u64,
    /// Triangles drawn, and the vertices of their levels: what the vertex
    /// stage shades at least once (more where its cache misses).
    pub triangles: u64,
    pub vertices: u64,
    /// The distinct vertices the skin-drawn pass skins for the skinned
    /// placements drawn (where the view has it on; [`drawn`]).
    pub skin_drawn: u64,
}

/// Device bytes a [`Renderer`] allocates for `scene`: the placement lists
/// (the source list and the full and impostor visible lists) and the meshes
/// (vertices and indices with their batch copies, impostor quads and
/// indirect records, and at most the skin-drawn pass's output: a bound by
/// each level's vertices, as if every mesh with joints were skinned).
pub fn device_bytes(scene: &Scene, flat: &Flat) -> (usize, usize) {
    let mut placements = vec![0usize; scene.meshes.len()];
    for_each_placement(scene, flat, |m, _| placements[m] += 1);
    let total: usize = placements.iter().sum();
    let lists = total * (8 + ENTRY_BYTES);
    let meshes = scene
        .meshes
        .iter()
        .zip(&placements)
        .filter(|&(_, &n)| n > 0)
        .map(|(m, &n)| {
            let triangles: usize = m
                .primitives
                .iter()
                .map(|p| {
                    let copies = batch_copies(p.positions.len(), n);
                    // A tangent a vertex where the primitive's draw reads them.
                    let vertex =
                        std::mem::size_of::<Vertex>() + 16 * usize::from(p.draws_tangents());
                    copies * (p.positions.len() * vertex + p.indices.len() * 4) + 28
                })
                .sum();
            let quads = m.solid.map_or(0, |_| batch_copies(4, n) * 6 * 4 + 28);
            triangles + quads
        })
        .sum::<usize>();
    let drawn: usize = (scene.meshes.iter().zip(&placements))
        .flat_map(|(m, &n)| m.primitives.iter().map(move |p| (p, n)))
        .filter(|(p, _)| !p.joints.is_empty() && p.targets.is_empty())
        .filter(|(p, _)| p.normals.len() != p.positions.len())
        .map(|(p, n)| {
            n * 12 * (p.positions.len() + p.lods.iter().map(|l| l.indices.len()).sum::<usize>())
        })
        .sum();
    (lists, meshes + drawn.min(drawn::DRAWN_BYTES as usize))
}

/// The vertex buffer (the vertices, then their tangents, if any, from the
/// returned offset) and the index buffer of a renderer's batches.
fn geometry_buffers(
    ctx: &Context,
    vertices: &[batch::Vertex],
    tangents: &[[f32; 4]],
    indices: &[u32],
) -> Result<(Vec<Buffer>, Option<u64>), GpuError> {
    let tangents_at = (!tangents.is_empty()).then_some(std::mem::size_of_val(vertices) as u64);
    let bytes: Vec<u8> = [
        bytemuck::cast_slice(vertices),
        bytemuck::cast_slice(tangents),
    ]
    .concat();
    let buffers = ctx.create_buffers(&[
        (
            BufferDesc {
                name: "vertices",
                size: bytes.len().max(16) as u64,
                usage: vk::BufferUsageFlags::VERTEX_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
                location: MemoryLocation::GpuOnly,
            },
            Some(&bytes),
        ),
        (
            BufferDesc {
                name: "indices",
                size: std::mem::size_of_val(indices).max(16) as u64,
                usage: vk::BufferUsageFlags::INDEX_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
                location: MemoryLocation::GpuOnly,
            },
            Some(bytemuck::cast_slice(indices)),
        ),
    ])?;
    Ok((buffers, tangents_at))
}

/// The renderer's list buffers: the placement list (`instance_slots`), the
/// visible list, the cull's `counters`, the draws' counters and indirect
/// records, and the skin-drawn pass's sources, output (`drawn_vertices`)
/// and dispatch records (`once_draws`).
fn list_buffers(
    ctx: &Context,
    (instance_slots, counters): (&[[u32; 2]], usize),
    (draw_counter, indirect): (&[[u32; 4]], &[[u32; 5]]),
    (once_sources, drawn_vertices, once_draws): (&[u32], u32, usize),
) -> Result<Vec<Buffer>, GpuError> {
    let storage = |name, size: usize, extra: vk::BufferUsageFlags| {
        let mut desc = BufferDesc::storage(name, size.max(16) as u64);
        desc.usage |= extra;
        desc
    };
    let none = vk::BufferUsageFlags::empty();
    ctx.create_buffers(&[
        (
            storage("instance_slots", instance_slots.len() * 8, none),
            Some(bytemuck::cast_slice(instance_slots)),
        ),
        (
            storage(
                "visible placements",
                instance_slots.len() * ENTRY_BYTES,
                none,
            ),
            None,
        ),
        (storage("cull counters", counters * 4, none), None),
        (
            storage("draw counters", draw_counter.len() * 16, none),
            Some(bytemuck::cast_slice(draw_counter)),
        ),
        (
            storage(
                "indirect draws",
                indirect.len() * 20,
                vk::BufferUsageFlags::INDIRECT_BUFFER,
            ),
            Some(bytemuck::cast_slice(indirect)),
        ),
        (
            storage("skin-drawn sources", once_sources.len() * 4, none),
            Some(bytemuck::cast_slice(once_sources)),
        ),
        (
            storage("skin-drawn vertices", drawn_vertices as usize * 12, none),
            None,
        ),
        (
            storage(
                "skin-drawn dispatches",
                once_draws * 12,
                vk::BufferUsageFlags::INDIRECT_BUFFER,
            ),
            None,
        ),
    ])
}

/// Calls `f(mesh, slot)` for every slot that places a mesh (generated grid
/// cells carry none), in slot order.
fn for_each_placement(scene: &Scene, flat: &Flat, mut f: impl FnMut(usize, usize)) {
    for (slot, src) in flat.source.iter().enumerate() {
        if src.cell == NOT_A_CELL
            && let Some(m) = scene.nodes[src.node as usize].mesh
        {
            f(m as usize, slot);
        }
    }
}

pub struct Renderer {
    set_layout: vk::DescriptorSetLayout,
    layout: vk::PipelineLayout,
    /// The visible entries and the counters, for the vertex shader.
    set: StorageSet,
    /// The mesh pipelines the draws use ([`Draw::mesh_keys`]).
    mesh_pipelines: Vec<(pipelines::MeshKey, vk::Pipeline)>,
    /// Materials (descriptor set 1 of the mesh pipelines).
    textures: texture::Textures,
    /// The draws' materials, and the uniform records of the animated ones
    /// at the time last set ([`Renderer::set_material_states`]), written
    /// by every frame's [`record_cull`](Renderer::record_cull).
    materials: Vec<texture::DrawMaterial>,
    /// The glTF materials among them that animate, each once.
    animated: Vec<usize>,
    material_updates: std::sync::Mutex<Vec<(u32, texture::GpuMaterial)>>,
    solid_pipeline: vk::Pipeline,
    grid_pipeline: vk::Pipeline,
    cull_layout: ComputeLayout,
    cull_pipeline: vk::Pipeline,
    finish_pipeline: vk::Pipeline,
    cull_set: StorageSet,
    /// The skin-drawn pass ([`drawn`]; null where no draw takes it).
    drawn_layout: ComputeLayout,
    drawn_pipeline: vk::Pipeline,
    drawn_set: StorageSet,
    /// The vertices, then their tangents (from `tangents_at`, where a draw
    /// reads them).
    vertices: Buffer,
    tangents_at: Option<u64>,
    indices: Buffer,
    /// instances, the visible list, counters, draw_counter, indirect, and
    /// the skin-drawn pass's sources, output and dispatch sizes.
    buffers: Vec<Buffer>,
    meshes: Vec<MeshCull>,
    draws: Vec<Draw>,
    /// The windows of the visible list (and placement list) and of the
    /// worlds (see [`crate::gpu::storage_window`]).
    entries: Window,
    worlds_window: Window,
    pub samples: u32,
    pub color_format: vk::Format,
    /// Placements of meshes in the scene and their triangles (before culling).
    pub instance_count: u64,
    pub triangle_count: u64,
    /// The placement list as uploaded, and each entry's own slot
    /// ([`Renderer::highlight`]).
    instance_slots: Vec<[u32; 2]>,
    entry_slots: Vec<u32>,
}

/// The tint of a highlighted placement: amber (RGB8), with an alpha byte of
/// 1, which `draw.wgsl` takes for an override: the colour is drawn most of
/// the way to the tint's rather than multiplied by it.
pub const HIGHLIGHT_TINT: u32 = 0x01_00_b4_ff;

/// The error heat map's colours at error / tolerance 0, ½ and ≥ 1 (RGB8):
/// blue, yellow, red, linear in between.
pub const HEAT: [[u8; 3]; 3] = [[40, 110, 255], [255, 215, 0], [225, 25, 25]];

/// The override tint ([`HIGHLIGHT_TINT`]) of error / tolerance `ratio`
/// (non-finite: red).
pub fn heat_tint(ratio: f64) -> u32 {
    let rgb = heat_rgb(ratio);
    u32::from_le_bytes([rgb[0], rgb[1], rgb[2], 1])
}

/// [`HEAT`] at `ratio`.
pub fn heat_rgb(ratio: f64) -> [u8; 3] {
    let r = if ratio.is_finite() {
        ratio.clamp(0.0, 1.0)
    } else {
        1.0
    };
    let (a, b, f) = if r <= 0.5 {
        (HEAT[0], HEAT[1], r * 2.0)
    } else {
        (HEAT[1], HEAT[2], r * 2.0 - 1.0)
    };
    std::array::from_fn(|i| (a[i] as f64 + (b[i] as f64 - a[i] as f64) * f).round() as u8)
}

const INSTANCES: usize = 0;
const VISIBLE: usize = 1;
const COUNTERS: usize = 2;
const DRAW_COUNTER: usize = 3;
const INDIRECT: usize = 4;
const ONCE_SOURCES: usize = 5;
const DRAWN: usize = 6;
const DRAWN_ARGS: usize = 7;

/// Bytes of one visible-list entry: world rows (three vec4) and a vec4
/// whose first word is the tint.
const ENTRY_BYTES: usize = 64;

crate::gpu::guard::destroy_by_method!(Renderer);

/// The window of `count` entries through which the visible list and the
/// placement list are seen, both starting at the same entry; refused past
/// u32 byte offsets.
fn entry_window(count: u32, range: u64) -> Result<Window, GpuError> {
    let entries = Window::new(count, ENTRY_BYTES as u64, range);
    if entries.buffer_bytes() > u32::MAX as u64 {
        let limit = u32::MAX as u64;
        return Err(GpuError::TooLarge {
            buffer: "visible placements",
            unit: "entries (placements × levels of detail)",
            nodes: entries.count as usize,
            per_node: ENTRY_BYTES as u64,
            bytes: entries.buffer_bytes(),
            limit,
            max_nodes: limit / ENTRY_BYTES as u64,
        });
    }
    Ok(entries)
}

impl Renderer {
    /// Uploads the scene's meshes and the per-mesh placement lists
    /// ([`Batches`]); `worlds` is the propagation pass's world-transform
    /// buffer, `skinner` the skinning pass whose matrices skinned meshes
    /// draw from.
    pub fn new(
        ctx: &Context,
        scene: &Scene,
        flat: &Flat,
        worlds: Windowed,
        skinner: Option<&Skinner>,
        color_format: vk::Format,
        samples: u32,
    ) -> Result<Renderer, GpuError> {
        if !ctx.info.rendering {
            return Err(GpuError::NoRendering);
        }
        let range = ctx.max_storage_range();
        let mut batches = Batches::build(
            scene,
            flat,
            &|m, k| skinner.and_then(|s| s.draw_info(m, k)),
            &|slot| skinner.and_then(|s| s.palette_index(slot)),
            batch::Limits {
                worlds: worlds.window,
                entry_span: Window::split_span(ENTRY_BYTES as u64, range),
                drawn_vertices: range.min(drawn::DRAWN_BYTES) / 12,
            },
        );
        let entries = entry_window(batches.instance_slots.len() as u32, range)?;
        batches.place_windows(&entries);
        let placements: u64 = batches.culls.iter().map(|c| c.count as u64).sum();
        let (indirect, draw_counter) = (batches.indirect(), batches.draw_counter());
        let Batches {
            vertices,
            tangents,
            indices,
            mut instance_slots,
            mut entry_slots,
            draws,
            culls,
            triangle_count,
            materials,
            once_sources,
            drawn_vertices,
        } = batches;
        let once_draws = draws.iter().filter(|d| d.once.is_some()).count();
        instance_slots.resize(entries.padded as usize, [0; 2]);
        entry_slots.resize(entries.padded as usize, u32::MAX);
        // Tangents only where a draw reads them.
        let tangents: &[[f32; 4]] = if draws.iter().any(|d| d.tangents) {
            &tangents
        } else {
            &[]
        };
        let (geometry, tangents_at) = geometry_buffers(ctx, &vertices, tangents, &indices)?;
        let geometry = crate::gpu::Guard::new(ctx, geometry);
        let counters = culls.iter().map(|c| c.counters() as usize).sum::<usize>();
        let buffers = list_buffers(
            ctx,
            (&instance_slots, counters),
            (&draw_counter, &indirect),
            (&once_sources, drawn_vertices, once_draws),
        )?;
        let mut geometry = geometry.release();
        let indices_buf = geometry.pop().expect("two geometry buffers");
        let vertices_buf = geometry.pop().expect("two geometry buffers");
        let renderer = Renderer {
            set_layout: vk::DescriptorSetLayout::null(),
            layout: vk::PipelineLayout::null(),
            set: StorageSet::null(),
            mesh_pipelines: Vec::new(),
            textures: texture::Textures::null(),
            animated: {
                let mut a: Vec<usize> = materials.iter().filter_map(|m| m.material.index).collect();
                a.sort_unstable();
                a.dedup();
                a
            },
            materials: materials.clone(),
            material_updates: std::sync::Mutex::new(Vec::new()),
            solid_pipeline: vk::Pipeline::null(),
            grid_pipeline: vk::Pipeline::null(),
            cull_layout: ComputeLayout::null(),
            cull_pipeline: vk::Pipeline::null(),
            finish_pipeline: vk::Pipeline::null(),
            cull_set: StorageSet::null(),
            drawn_layout: ComputeLayout::null(),
            drawn_pipeline: vk::Pipeline::null(),
            drawn_set: StorageSet::null(),
            vertices: vertices_buf,
            tangents_at,
            indices: indices_buf,
            buffers,
            meshes: culls,
            draws,
            entries,
            worlds_window: worlds.window,
            samples,
            color_format,
            instance_count: placements,
            triangle_count,
            instance_slots,
            entry_slots,
        };
        // Every object made below is recorded in `renderer` as soon as it
        // exists, so one `destroy` cleans up after a failure at any point
        // (destroying a null handle is a no-op).
        crate::gpu::build(ctx, renderer, |r| {
            r.textures.create(ctx, &scene.textures, &materials)?;
            r.create_pipelines(ctx, worlds, skinner.map(Skinner::draw_buffers))
        })
    }

    /// The glTF materials whose animation the draws follow
    /// ([`crate::scene::Scene::material_animated`]), each once.
    pub fn animated_materials(&self) -> &[usize] {
        &self.animated
    }

    /// From the next frame recorded on, draws each animated glTF material
    /// as `state_of` gives it (`None`: as before).
    pub fn set_material_states(
        &self,
        state_of: &dyn Fn(usize) -> Option<crate::mesh::MaterialState>,
    ) {
        let updates = (self.materials.iter().enumerate())
            .filter_map(|(i, m)| {
                let s = state_of(m.material.index?)?;
                Some((i as u32, texture::GpuMaterial::animated(&m.material, &s)))
            })
            .collect();
        *self.material_updates.lock().expect("material updates") = updates;
    }

    /// From the next frame on, draws each placement whose slot `colour`
    /// gives a tint (`HIGHLIGHT_TINT`, [`heat_tint`]: one flagged as an
    /// override) in that tint, and the others in their own. The caller has
    /// waited for the frames in flight.
    pub fn recolor(
        &mut self,
        ctx: &Context,
        colour: &(dyn Fn(usize) -> Option<u32> + Sync),
    ) -> Result<(), GpuError> {
        let list: Vec<[u32; 2]> = self
            .instance_slots
            .par_iter()
            .zip(&self.entry_slots)
            .map(|(&[a, tint], &own)| match own {
                u32::MAX => [a, tint],
                s => [a, colour(s as usize).unwrap_or(tint)],
            })
            .collect();
        ctx.upload(&mut self.buffers[INSTANCES], bytemuck::cast_slice(&list))
    }

    /// The mesh pipeline of `key` (made for every key a draw has).
    fn mesh_pipeline(&self, key: pipelines::MeshKey) -> vk::Pipeline {
        (self.mesh_pipelines.iter())
            .find(|&&(k, _)| k == key)
            .map_or(vk::Pipeline::null(), |&(_, p)| p)
    }

    /// The placement list's window: as many entries as the visible list's,
    /// starting where it does.
    fn placement_window(&self) -> Window {
        Window {
            item_bytes: 8,
            ..self.entries
        }
    }

    pub fn destroy(self, ctx: &Context) {
        ctx.destroy_storage_set(self.drawn_set);
        ctx.destroy_pipeline(self.drawn_pipeline);
        ctx.destroy_compute_layout(self.drawn_layout);
        ctx.destroy_storage_set(self.cull_set);
        ctx.destroy_pipeline(self.finish_pipeline);
        ctx.destroy_pipeline(self.cull_pipeline);
        ctx.destroy_compute_layout(self.cull_layout);
        ctx.destroy_storage_set(self.set);
        // SAFETY: no pending submission uses these objects (null handles are
        // ignored).
        unsafe {
            ctx.device.destroy_pipeline(self.grid_pipeline, None);
            ctx.device.destroy_pipeline(self.solid_pipeline, None);
            for (_, p) in self.mesh_pipelines {
                ctx.device.destroy_pipeline(p, None);
            }
            ctx.device.destroy_pipeline_layout(self.layout, None);
            ctx.device
                .destroy_descriptor_set_layout(self.set_layout, None);
        }
        self.textures.destroy(ctx);
        for b in self.buffers {
            ctx.destroy_buffer(b);
        }
        ctx.destroy_buffer(self.indices);
        ctx.destroy_buffer(self.vertices);
    }
}

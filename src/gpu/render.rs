//! The graphics pass: a compute pass culls the placements of each mesh from
//! the propagation pass's world buffer and sorts them into a full list and,
//! for built-in shapes a few pixels across, an impostor list
//! (`shaders/cull.wgsl`); one indirect instanced draw per primitive and one
//! per impostor list then pull their entries in the vertex shader
//! (`shaders/draw.wgsl`), with a depth buffer, MSAA where supported, a
//! directional light and a ground grid. Draws into any colour target: an
//! offscreen image ([`Offscreen`]) or a swapchain image.

use std::ffi::CString;

use ash::vk;
use gpu_allocator::MemoryLocation;

use super::{
    Buffer, BufferDesc, Context, GpuError, VkCall,
    image::{Image, ImageDesc, aspect_of, color_layers, sample_flags, transition, whole},
    pipeline::{ComputeLayout, StorageSet, dispatch_grid, spirv},
};
use crate::{flat::Flat, flat::NOT_A_CELL, mesh::Mesh, scene::Scene};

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
struct Vertex {
    position: [f32; 3],
    normal: [f32; 3],
    color: [f32; 4],
    /// Which copy of the primitive in its batch.
    copy: u32,
}

#[derive(Debug, Clone, Copy)]
struct Draw {
    /// `Pass::Mesh` (triangles of a primitive) or `Pass::Solid` (one
    /// ray-cast quad per placement).
    pipeline: Pass,
    first_index: u32,
    index_count: u32,
    vertex_offset: i32,
    /// Mesh draws: where the mesh's entries start, and 0. Impostor draws:
    /// 0, and where the mesh's entries end (the impostor list fills them
    /// from the end).
    first: u32,
    end: u32,
    /// The cull counter holding its list's length.
    counter: u32,
    copies: u32,
    cull: vk::CullModeFlags,
    color: [f32; 4],
    /// Impostor draws: the solid's size and kind (`Push::solid`).
    solid: [f32; 4],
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

/// A placement whose sphere projects to fewer pixels of radius than this is
/// drawn as a ray-cast impostor of its solid, where the mesh has one
/// (built-in shapes). Below it the facets' silhouette the ray-cast replaces
/// is not seen, and the triangles saved are many.
pub const IMPOSTOR_BELOW_PIXELS: f32 = 8.0;
/// A placement whose sphere projects to less than this radius in pixels is
/// not drawn: it would cover a sample in about 3 % of cases. (Half a pixel
/// was tried: a 100,000-walker crowd seen whole, every limb ~0.2 px, then
/// drew nothing at all; at a tenth it draws as the speckled field it is.)
pub const HIDDEN_BELOW_PIXELS: f32 = 0.1;

/// Push constants of `cull.wgsl`, in field order.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct CullPush {
    view_proj: [f32; 16],
    sphere: [f32; 4],
    lod: [f32; 4],
    range: [u32; 4],
    solid: [f32; 4],
}

/// One mesh's placements, culled by one dispatch.
#[derive(Debug, Clone, Copy)]
struct MeshCull {
    first: u32,
    count: u32,
    sphere: [f32; 4],
    /// The centre of the mesh's solid, if it has one.
    solid: Option<[f32; 3]>,
    counter: u32,
}

/// How many placements the last culled frame drew (see
/// [`Renderer::read_drawn`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Drawn {
    /// Placements drawn with their full mesh and as ray-cast impostors.
    pub full: u64,
    pub impostors: u64,
    /// Triangles drawn.
    pub triangles: u64,
}

/// Device bytes a [`Renderer`] allocates for `scene`: the placement lists
/// (the source list and the full and impostor visible lists) and the meshes
/// (vertices and indices with their batch copies, impostor quads and
/// indirect records).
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
                    copies
                        * (p.positions.len() * std::mem::size_of::<Vertex>() + p.indices.len() * 4)
                        + 28
                })
                .sum();
            let quads = m.solid.map_or(0, |_| batch_copies(4, n) * 6 * 4 + 28);
            triangles + quads
        })
        .sum();
    (lists, meshes)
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
    mesh_pipeline: vk::Pipeline,
    solid_pipeline: vk::Pipeline,
    grid_pipeline: vk::Pipeline,
    cull_layout: ComputeLayout,
    cull_pipeline: vk::Pipeline,
    finish_pipeline: vk::Pipeline,
    cull_set: StorageSet,
    vertices: Buffer,
    indices: Buffer,
    /// instances, the two visible lists, counters, draw_counter, indirect.
    buffers: Vec<Buffer>,
    meshes: Vec<MeshCull>,
    draws: Vec<Draw>,
    pub samples: u32,
    pub color_format: vk::Format,
    /// Placements of meshes in the scene and their triangles (before culling).
    pub instance_count: u64,
    pub triangle_count: u64,
}

const INSTANCES: usize = 0;
const VISIBLE: usize = 1;
const COUNTERS: usize = 2;
const DRAW_COUNTER: usize = 3;
const INDIRECT: usize = 4;

/// Bytes of one visible-list entry: world rows (three vec4) and a vec4
/// whose first word is the tint.
const ENTRY_BYTES: usize = 64;

impl Renderer {
    /// Uploads the scene's meshes and the per-mesh placement lists; `worlds`
    /// is the propagation pass's world-transform buffer. The sign of each
    /// placement's world determinant, where the scene fixes it
    /// ([`crate::flat::world_det_signs`]), picks the face each mesh culls.
    pub fn new(
        ctx: &Context,
        scene: &Scene,
        flat: &Flat,
        worlds: &Buffer,
        color_format: vk::Format,
        samples: u32,
    ) -> Result<Renderer, GpuError> {
        if !ctx.info.rendering {
            return Err(GpuError::NoRendering);
        }
        let meshes: &[Mesh] = &scene.meshes;
        let det_sign = crate::flat::world_det_signs(scene, flat);
        // Per placement: (slot, RGBA8 tint), grouped by mesh.
        let mut per_mesh: Vec<Vec<[u32; 2]>> = vec![Vec::new(); meshes.len()];
        let mut sign: Vec<Option<i8>> = vec![None; meshes.len()];
        for_each_placement(scene, flat, |m, slot| {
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
        let total: usize = per_mesh.iter().map(Vec::len).sum();
        // Each visible list is one storage binding.
        let limit = ctx.info.max_storage_buffer_range;
        let bytes = (total * ENTRY_BYTES) as u64;
        if bytes > limit {
            return Err(GpuError::TooLarge {
                buffer: "visible placements",
                nodes: total,
                per_node: ENTRY_BYTES as u64,
                bytes,
                limit,
                max_nodes: limit / ENTRY_BYTES as u64,
            });
        }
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
            for p in &mesh.primitives {
                let vertex_offset = vertices.len() as i32;
                let first_index = indices.len() as u32;
                let copies = batch_copies(p.positions.len(), slots.len());
                for copy in 0..copies as u32 {
                    vertices.extend(p.positions.iter().zip(&p.normals).zip(&p.colors).map(
                        |((&position, &normal), &color)| Vertex {
                            position,
                            normal,
                            color,
                            copy,
                        },
                    ));
                    let base = copy * p.positions.len() as u32;
                    indices.extend(p.indices.iter().map(|&i| i + base));
                }
                triangle_count += (p.indices.len() / 3) as u64 * slots.len() as u64;
                draws.push(Draw {
                    pipeline: Pass::Mesh,
                    first_index,
                    index_count: (p.indices.len() * copies) as u32,
                    copies: copies as u32,
                    vertex_offset,
                    first,
                    end: 0,
                    counter,
                    cull: if p.double_sided {
                        vk::CullModeFlags::NONE
                    } else {
                        facing
                    },
                    color: p.base_color,
                    solid: [0.0; 4],
                });
            }
            if let Some(solid) = &mesh.solid {
                // Quads with no vertex buffer: the index is 4 × copy + corner.
                let first_index = indices.len() as u32;
                let copies = batch_copies(4, slots.len()) as u32;
                for copy in 0..copies {
                    let b = 4 * copy;
                    indices.extend([b, b + 1, b + 2, b + 2, b + 1, b + 3]);
                }
                draws.push(Draw {
                    pipeline: Pass::Solid,
                    first_index,
                    index_count: 6 * copies,
                    copies,
                    vertex_offset: 0,
                    first: 0,
                    end: first + slots.len() as u32,
                    counter: counter + 1,
                    cull: vk::CullModeFlags::NONE,
                    color: solid.color,
                    solid: [
                        solid.size[0],
                        solid.size[1],
                        solid.size[2],
                        solid.kind as u32 as f32,
                    ],
                });
            }
        }
        let indirect: Vec<[u32; 5]> = draws
            .iter()
            .map(|d| [d.index_count, 0, d.first_index, d.vertex_offset as u32, 0])
            .collect();
        let draw_counter: Vec<[u32; 2]> = draws.iter().map(|d| [d.counter, d.copies]).collect();
        let storage = |name, size: usize, extra: vk::BufferUsageFlags| {
            let mut desc = BufferDesc::storage(name, size.max(16) as u64);
            desc.usage |= extra;
            desc
        };
        let none = vk::BufferUsageFlags::empty();
        let mut geometry = ctx.create_buffers(&[
            (
                BufferDesc {
                    name: "vertices",
                    size: std::mem::size_of_val(vertices.as_slice()).max(16) as u64,
                    usage: vk::BufferUsageFlags::VERTEX_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
                    location: MemoryLocation::GpuOnly,
                },
                Some(bytemuck::cast_slice(&vertices)),
            ),
            (
                BufferDesc {
                    name: "indices",
                    size: std::mem::size_of_val(indices.as_slice()).max(16) as u64,
                    usage: vk::BufferUsageFlags::INDEX_BUFFER | vk::BufferUsageFlags::TRANSFER_DST,
                    location: MemoryLocation::GpuOnly,
                },
                Some(bytemuck::cast_slice(&indices)),
            ),
        ])?;
        let buffers = ctx.create_buffers(&[
            (
                storage("instance_slots", total * 8, none),
                Some(bytemuck::cast_slice(&instance_slots)),
            ),
            (
                storage("visible placements", total * ENTRY_BYTES, none),
                None,
            ),
            (storage("cull counters", culls.len() * 8, none), None),
            (
                storage("draw counters", draws.len() * 8, none),
                Some(bytemuck::cast_slice(&draw_counter)),
            ),
            (
                storage(
                    "indirect draws",
                    draws.len() * 20,
                    vk::BufferUsageFlags::INDIRECT_BUFFER,
                ),
                Some(bytemuck::cast_slice(&indirect)),
            ),
        ]);
        let buffers = match buffers {
            Ok(b) => b,
            Err(e) => {
                for b in geometry {
                    ctx.destroy_buffer(b);
                }
                return Err(e);
            }
        };
        let indices_buf = geometry.pop().expect("two geometry buffers");
        let vertices_buf = geometry.pop().expect("two geometry buffers");
        let mut renderer = Renderer {
            set_layout: vk::DescriptorSetLayout::null(),
            layout: vk::PipelineLayout::null(),
            set: StorageSet::null(),
            mesh_pipeline: vk::Pipeline::null(),
            solid_pipeline: vk::Pipeline::null(),
            grid_pipeline: vk::Pipeline::null(),
            cull_layout: ComputeLayout::null(),
            cull_pipeline: vk::Pipeline::null(),
            finish_pipeline: vk::Pipeline::null(),
            cull_set: StorageSet::null(),
            vertices: vertices_buf,
            indices: indices_buf,
            buffers,
            meshes: culls,
            draws,
            samples,
            color_format,
            instance_count: total as u64,
            triangle_count,
        };
        // Every object made below is recorded in `renderer` as soon as it
        // exists, so one `destroy` cleans up after a failure at any point
        // (destroying a null handle is a no-op).
        match renderer.create_pipelines(ctx, worlds) {
            Ok(()) => Ok(renderer),
            Err(e) => {
                renderer.destroy(ctx);
                Err(e)
            }
        }
    }

    fn create_pipelines(&mut self, ctx: &Context, worlds: &Buffer) -> Result<(), GpuError> {
        let d = &ctx.device;
        let bindings: Vec<_> = (0..2)
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b)
                    .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::VERTEX)
            })
            .collect();
        let ranges = [vk::PushConstantRange::default()
            .stage_flags(vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT)
            .size(std::mem::size_of::<Push>() as u32)];
        // SAFETY: valid device and create infos; the handles are stored in
        // `self` and destroyed by `destroy`.
        unsafe {
            self.set_layout = d
                .create_descriptor_set_layout(
                    &vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings),
                    None,
                )
                .call("vkCreateDescriptorSetLayout")?;
            let set_layouts = [self.set_layout];
            self.layout = d
                .create_pipeline_layout(
                    &vk::PipelineLayoutCreateInfo::default()
                        .set_layouts(&set_layouts)
                        .push_constant_ranges(&ranges),
                    None,
                )
                .call("vkCreatePipelineLayout")?;
        }
        self.set = ctx.create_storage_set(
            self.set_layout,
            &[&self.buffers[VISIBLE], &self.buffers[COUNTERS]],
        )?;
        let pipeline =
            |kind| create_pipeline(ctx, self.layout, self.color_format, self.samples, kind);
        self.mesh_pipeline = pipeline(Pass::Mesh)?;
        self.solid_pipeline = pipeline(Pass::Solid)?;
        self.grid_pipeline = pipeline(Pass::Grid)?;
        ctx.set_name(self.mesh_pipeline, "draw meshes");
        ctx.set_name(self.solid_pipeline, "draw impostors");
        ctx.set_name(self.grid_pipeline, "draw grid");
        self.cull_layout =
            ctx.create_compute_layout("cull", 6, std::mem::size_of::<CullPush>() as u32)?;
        self.cull_pipeline =
            ctx.create_compute_pipeline(&self.cull_layout, spirv!("cull", "cull"))?;
        self.finish_pipeline =
            ctx.create_compute_pipeline(&self.cull_layout, spirv!("cull", "finish"))?;
        let b = &self.buffers;
        self.cull_set = ctx.create_storage_set(
            self.cull_layout.set_layout,
            &[
                worlds,
                &b[INSTANCES],
                &b[VISIBLE],
                &b[COUNTERS],
                &b[DRAW_COUNTER],
                &b[INDIRECT],
            ],
        )?;
        Ok(())
    }

    /// Records the culling and level-of-detail passes for `view` at
    /// `extent`; outside a rendering pass, after propagation and before
    /// [`record_draws`](Self::record_draws).
    pub fn record_cull(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        view: &View,
        extent: vk::Extent2D,
    ) {
        let d = &ctx.device;
        let mut push = CullPush {
            view_proj: view.view_proj.to_cols_array(),
            sphere: [0.0; 4],
            lod: [extent.height as f32 * 0.5, 0.0, HIDDEN_BELOW_PIXELS, 0.0],
            range: [0; 4],
            solid: [0.0; 4],
        };
        let barrier = |src_stage, src_access, dst_stage, dst_access| {
            let b = [vk::MemoryBarrier::default()
                .src_access_mask(src_access)
                .dst_access_mask(dst_access)];
            // SAFETY: a plain dependency in a recording command buffer.
            unsafe {
                d.cmd_pipeline_barrier(
                    cmd,
                    src_stage,
                    dst_stage,
                    vk::DependencyFlags::empty(),
                    &b,
                    &[],
                    &[],
                )
            };
        };
        // The previous frame's draws have read the lists and records.
        barrier(
            vk::PipelineStageFlags::DRAW_INDIRECT | vk::PipelineStageFlags::VERTEX_SHADER,
            vk::AccessFlags::empty(),
            vk::PipelineStageFlags::TRANSFER | vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::empty(),
        );
        let counters = &self.buffers[COUNTERS];
        // SAFETY: the buffer is alive and TRANSFER_DST.
        unsafe { d.cmd_fill_buffer(cmd, counters.raw, 0, vk::WHOLE_SIZE, 0) };
        barrier(
            vk::PipelineStageFlags::TRANSFER,
            vk::AccessFlags::TRANSFER_WRITE,
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_READ | vk::AccessFlags::SHADER_WRITE,
        );
        let layout = self.cull_layout.layout;
        // SAFETY: pipelines, layout and set are owned by `self`; push
        // constants match the layout's range.
        unsafe {
            d.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                layout,
                0,
                &[self.cull_set.set],
                &[],
            );
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.cull_pipeline);
            for m in &self.meshes {
                push.sphere = m.sphere;
                push.lod[1] = if m.solid.is_some() {
                    view.impostors_below
                } else {
                    0.0
                };
                let centre = m.solid.unwrap_or_default();
                push.solid = [centre[0], centre[1], centre[2], 0.0];
                push.range = [m.first, m.count, 0, m.counter];
                d.cmd_push_constants(
                    cmd,
                    layout,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    bytemuck::bytes_of(&push),
                );
                let g = dispatch_grid(ctx, m.count);
                d.cmd_dispatch(cmd, g[0], g[1], g[2]);
            }
        }
        barrier(
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_WRITE,
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_READ,
        );
        push.range = [self.draws.len() as u32, 0, 0, 0];
        // SAFETY: as above.
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.finish_pipeline);
            d.cmd_push_constants(
                cmd,
                layout,
                vk::ShaderStageFlags::COMPUTE,
                0,
                bytemuck::bytes_of(&push),
            );
            let g = dispatch_grid(ctx, self.draws.len() as u32);
            d.cmd_dispatch(cmd, g[0], g[1], g[2]);
        }
        barrier(
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_WRITE,
            vk::PipelineStageFlags::DRAW_INDIRECT
                | vk::PipelineStageFlags::VERTEX_SHADER
                | vk::PipelineStageFlags::TRANSFER
                | vk::PipelineStageFlags::HOST,
            vk::AccessFlags::INDIRECT_COMMAND_READ
                | vk::AccessFlags::SHADER_READ
                | vk::AccessFlags::TRANSFER_READ
                | vk::AccessFlags::HOST_READ,
        );
    }

    /// What the last culled frame drew; read after it finished.
    pub fn read_drawn(&self, ctx: &Context) -> Result<Drawn, GpuError> {
        // Copied out: the bytes read back need not be aligned for u32.
        let bytes = ctx.read_buffer(&self.buffers[COUNTERS], self.meshes.len() as u64 * 8)?;
        let counts: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes);
        let mut drawn = Drawn::default();
        for pair in counts.chunks_exact(2) {
            drawn.full += pair[0] as u64;
            drawn.impostors += pair[1] as u64;
        }
        // Triangles of the placements drawn (two per impostor), not of the
        // batch copies past a list's end (those are clipped away).
        drawn.triangles = self
            .draws
            .iter()
            .map(|d| (d.index_count / d.copies / 3) as u64 * counts[d.counter as usize] as u64)
            .sum();
        Ok(drawn)
    }

    /// Records the draws inside an active dynamic-rendering pass, after
    /// [`record_cull`](Self::record_cull) for the same view: the ground grid
    /// first when `grid` (not when the pass starts from a [`Backdrop`]),
    /// then the meshes and impostors over it.
    pub fn record_draws(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        view: &View,
        extent: vk::Extent2D,
        grid: bool,
    ) {
        let d = &ctx.device;
        let mut push = Push::for_view(view);
        // SAFETY: handles owned by `self`, a recording command buffer inside
        // a rendering pass with formats matching the pipelines.
        unsafe {
            set_viewport(d, cmd, extent);
            if grid {
                self.record_grid(ctx, cmd, view);
            }
            if !self.draws.is_empty() {
                d.cmd_bind_index_buffer(cmd, self.indices.raw, 0, vk::IndexType::UINT32);
                d.cmd_bind_vertex_buffers(cmd, 0, &[self.vertices.raw], &[0]);
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::GRAPHICS,
                    self.layout,
                    0,
                    &[self.set.set],
                    &[],
                );
            }
            // All triangle draws, then all impostor draws: one pipeline bind each.
            for (pipeline, handle) in [
                (Pass::Mesh, self.mesh_pipeline),
                (Pass::Solid, self.solid_pipeline),
            ] {
                let mut bound = false;
                for (i, draw) in self.draws.iter().enumerate() {
                    if draw.pipeline != pipeline {
                        continue;
                    }
                    if !bound {
                        d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, handle);
                        bound = true;
                    }
                    push.color = draw.color;
                    push.batch = [draw.first, draw.copies, draw.counter, draw.end];
                    push.solid = draw.solid;
                    d.cmd_set_cull_mode(cmd, draw.cull);
                    d.cmd_push_constants(
                        cmd,
                        self.layout,
                        vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
                        0,
                        bytemuck::bytes_of(&push),
                    );
                    d.cmd_draw_indexed_indirect(
                        cmd,
                        self.buffers[INDIRECT].raw,
                        i as u64 * 20,
                        1,
                        20,
                    );
                }
            }
        }
    }

    /// Records the alpha-blended ground grid inside an active pass whose
    /// viewport is set.
    fn record_grid(&self, ctx: &Context, cmd: vk::CommandBuffer, view: &View) {
        let d = &ctx.device;
        let push = Push {
            color: [view.grid_cell, view.ground_y, view.grid_radius, 0.0],
            ..Push::for_view(view)
        };
        // SAFETY: the pipeline and layout are owned by `self`; a recording
        // command buffer inside a pass with the pipelines' formats.
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, self.grid_pipeline);
            d.cmd_set_cull_mode(cmd, vk::CullModeFlags::NONE);
            d.cmd_push_constants(
                cmd,
                self.layout,
                vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
                0,
                bytemuck::bytes_of(&push),
            );
            d.cmd_draw(cmd, 6, 1, 0, 0);
        }
    }

    /// Decides, outside a pass, whether this frame starts from `backdrop`,
    /// and brings it up to date for `view` if so. While the view moves
    /// (another view than the last frame's) the frame draws its grid itself:
    /// a backdrop rendered now would be stale by the next frame, and drawing
    /// it then copying it costs more than the grid alone. Once the view
    /// holds still for a second frame the backdrop is rendered for it (clear
    /// colour and grid, using `depth`, the frame's depth target, cleared
    /// again by the frame's own pass) and copied in from then on.
    pub fn record_backdrop(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        view: &View,
        backdrop: &mut Backdrop,
        depth: &Image,
    ) -> BackdropUse {
        let key = view.backdrop_key();
        let moved = backdrop.last_view.replace(key) != Some(key);
        if backdrop.drawn_for == Some(key) {
            return BackdropUse::Copied;
        }
        if moved {
            return BackdropUse::Bypassed;
        }
        let image = &backdrop.image;
        let extent = vk::Extent2D {
            width: image.width,
            height: image.height,
        };
        begin_rendering(ctx, cmd, None, (image.raw, image.view), depth, extent, None);
        // SAFETY: inside the pass begun above.
        unsafe { set_viewport(&ctx.device, cmd, extent) };
        self.record_grid(ctx, cmd, view);
        end_rendering_then(&ctx.device, cmd, image.raw, COPY_SOURCE);
        backdrop.drawn_for = Some(key);
        BackdropUse::Redrawn
    }

    pub fn destroy(self, ctx: &Context) {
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
            ctx.device.destroy_pipeline(self.mesh_pipeline, None);
            ctx.device.destroy_pipeline_layout(self.layout, None);
            ctx.device
                .destroy_descriptor_set_layout(self.set_layout, None);
        }
        for b in self.buffers {
            ctx.destroy_buffer(b);
        }
        ctx.destroy_buffer(self.indices);
        ctx.destroy_buffer(self.vertices);
    }
}

fn shader(ctx: &Context, spirv: &[u8]) -> Result<vk::ShaderModule, GpuError> {
    let words = ash::util::read_spv(&mut std::io::Cursor::new(spirv)).expect("whole SPIR-V words");
    // SAFETY: SPIR-V produced and validated by naga at build time.
    unsafe {
        ctx.device
            .create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&words), None)
    }
    .call("vkCreateShaderModule")
}

/// The three graphics pipelines of `draw.wgsl`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pass {
    Mesh,
    Solid,
    Grid,
}

fn create_pipeline(
    ctx: &Context,
    layout: vk::PipelineLayout,
    color_format: vk::Format,
    samples: u32,
    pass: Pass,
) -> Result<vk::Pipeline, GpuError> {
    let ((vs_name, vs), (fs_name, fs)) = match pass {
        Pass::Mesh => (spirv!("draw", "vs_mesh"), spirv!("draw", "fs_mesh")),
        // Under MSAA one ray per sample, where the device can shade per sample.
        Pass::Solid if samples > 1 && ctx.info.sample_shading => (
            spirv!("draw", "vs_solid"),
            spirv!("draw", "fs_solid_per_sample"),
        ),
        Pass::Solid => (spirv!("draw", "vs_solid"), spirv!("draw", "fs_solid")),
        Pass::Grid => (spirv!("draw", "vs_grid"), spirv!("draw", "fs_grid")),
    };
    let mesh = pass == Pass::Mesh;
    let opaque = pass != Pass::Grid;
    let vs_module = shader(ctx, vs)?;
    let fs_module = match shader(ctx, fs) {
        Ok(m) => m,
        Err(e) => {
            // SAFETY: unused module.
            unsafe { ctx.device.destroy_shader_module(vs_module, None) };
            return Err(e);
        }
    };
    let (vs_c, fs_c) = (
        CString::new(vs_name).unwrap(),
        CString::new(fs_name).unwrap(),
    );
    let stages = [
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::VERTEX)
            .module(vs_module)
            .name(&vs_c),
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::FRAGMENT)
            .module(fs_module)
            .name(&fs_c),
    ];
    let bindings = [vk::VertexInputBindingDescription::default()
        .binding(0)
        .stride(std::mem::size_of::<Vertex>() as u32)
        .input_rate(vk::VertexInputRate::VERTEX)];
    let attributes = [
        vk::VertexInputAttributeDescription::default()
            .location(0)
            .format(vk::Format::R32G32B32_SFLOAT)
            .offset(0),
        vk::VertexInputAttributeDescription::default()
            .location(1)
            .format(vk::Format::R32G32B32_SFLOAT)
            .offset(12),
        vk::VertexInputAttributeDescription::default()
            .location(2)
            .format(vk::Format::R32G32B32A32_SFLOAT)
            .offset(24),
        vk::VertexInputAttributeDescription::default()
            .location(3)
            .format(vk::Format::R32_UINT)
            .offset(40),
    ];
    let vertex_input = if mesh {
        vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(&bindings)
            .vertex_attribute_descriptions(&attributes)
    } else {
        vk::PipelineVertexInputStateCreateInfo::default()
    };
    let assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
        .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
    let viewport = vk::PipelineViewportStateCreateInfo::default()
        .viewport_count(1)
        .scissor_count(1);
    // The cull mode is set per draw (dynamic state); where nothing is culled
    // the fragment shader flips back-facing normals (see draw.wgsl).
    let raster = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::NONE)
        .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
        .line_width(1.0);
    let multisample = vk::PipelineMultisampleStateCreateInfo::default()
        .rasterization_samples(sample_flags(samples));
    // The grid is drawn first, on a cleared depth target, so testing its
    // depth would only read the buffer for nothing.
    let depth = vk::PipelineDepthStencilStateCreateInfo::default()
        .depth_test_enable(opaque)
        .depth_write_enable(opaque)
        .depth_compare_op(vk::CompareOp::LESS_OR_EQUAL);
    let blend = [if opaque {
        vk::PipelineColorBlendAttachmentState::default()
            .color_write_mask(vk::ColorComponentFlags::RGBA)
    } else {
        vk::PipelineColorBlendAttachmentState::default()
            .blend_enable(true)
            .src_color_blend_factor(vk::BlendFactor::SRC_ALPHA)
            .dst_color_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_ALPHA)
            .color_blend_op(vk::BlendOp::ADD)
            .src_alpha_blend_factor(vk::BlendFactor::ZERO)
            .dst_alpha_blend_factor(vk::BlendFactor::ONE)
            .alpha_blend_op(vk::BlendOp::ADD)
            .color_write_mask(vk::ColorComponentFlags::RGBA)
    }];
    let blend_state = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend);
    let dynamic = [
        vk::DynamicState::VIEWPORT,
        vk::DynamicState::SCISSOR,
        vk::DynamicState::CULL_MODE,
    ];
    let dynamic_state = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic);
    let formats = [color_format];
    let mut rendering = vk::PipelineRenderingCreateInfo::default()
        .color_attachment_formats(&formats)
        .depth_attachment_format(DEPTH_FORMAT);
    let info = [vk::GraphicsPipelineCreateInfo::default()
        .stages(&stages)
        .vertex_input_state(&vertex_input)
        .input_assembly_state(&assembly)
        .viewport_state(&viewport)
        .rasterization_state(&raster)
        .multisample_state(&multisample)
        .depth_stencil_state(&depth)
        .color_blend_state(&blend_state)
        .dynamic_state(&dynamic_state)
        .layout(layout)
        .push_next(&mut rendering)];
    // SAFETY: every pointer in `info` lives for the call.
    let result = unsafe {
        ctx.device
            .create_graphics_pipelines(vk::PipelineCache::null(), &info, None)
    };
    // SAFETY: modules are not needed once the pipeline exists (or failed).
    unsafe {
        ctx.device.destroy_shader_module(vs_module, None);
        ctx.device.destroy_shader_module(fs_module, None);
    }
    Ok(result
        .map_err(|(_, r)| r)
        .call("vkCreateGraphicsPipelines")?[0])
}

/// Ends the active pass, then moves `image`, written in it as a colour
/// attachment, to its next use: `(layout, access, stage)`.
pub fn end_rendering_then(
    d: &ash::Device,
    cmd: vk::CommandBuffer,
    image: vk::Image,
    next: (vk::ImageLayout, vk::AccessFlags, vk::PipelineStageFlags),
) {
    // SAFETY: a recording command buffer inside a pass begun by the caller.
    unsafe { d.cmd_end_rendering(cmd) };
    transition(
        d,
        cmd,
        image,
        vk::ImageAspectFlags::COLOR,
        (
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
            vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT,
        ),
        next,
    );
}

/// The use [`end_rendering_then`] gives an image that is copied next.
const COPY_SOURCE: (vk::ImageLayout, vk::AccessFlags, vk::PipelineStageFlags) = (
    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
    vk::AccessFlags::TRANSFER_READ,
    vk::PipelineStageFlags::TRANSFER,
);

/// Sets the dynamic viewport and scissor to the whole of `extent`.
///
/// # Safety
/// `cmd` must be recording.
unsafe fn set_viewport(d: &ash::Device, cmd: vk::CommandBuffer, extent: vk::Extent2D) {
    // SAFETY: the caller's contract.
    unsafe {
        d.cmd_set_viewport(
            cmd,
            0,
            &[vk::Viewport::default()
                .width(extent.width as f32)
                .height(extent.height as f32)
                .max_depth(1.0)],
        );
        d.cmd_set_scissor(cmd, 0, &[vk::Rect2D::default().extent(extent)]);
    }
}

/// What a frame starts from while the view holds still: the clear colour
/// and the ground grid, rendered when the view comes to rest and copied into
/// each frame's colour target ([`Renderer::record_backdrop`],
/// [`begin_rendering`]). On
/// lavapipe the grid's pixels cost ~5 ms of a 1280×720 frame and the copy
/// ~0.3 ms; a still camera watching the crowd is the common case.
pub struct Backdrop {
    image: Image,
    /// [`View::backdrop_key`] of the view last rendered into `image`.
    drawn_for: Option<[u32; 22]>,
    /// [`View::backdrop_key`] of the last frame's view.
    last_view: Option<[u32; 22]>,
}

/// What [`Renderer::record_backdrop`] did for a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackdropUse {
    /// The view moved since the last frame: the frame draws its own grid.
    Bypassed,
    /// The view held still: the backdrop was rendered for it and is copied in.
    Redrawn,
    /// The backdrop was up to date: copied in.
    Copied,
}

impl BackdropUse {
    /// Whether the frame starts from the backdrop (and draws no grid).
    pub fn starts_frame(self) -> bool {
        self != BackdropUse::Bypassed
    }
}

/// How a window's frames used its backdrop, counted by [`BackdropCounts::count`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BackdropCounts {
    /// Frames that started from the backdrop (`Redrawn` or `Copied`).
    pub started: u64,
    /// Of those, the frames that rendered it first (the view came to rest).
    pub rendered: u64,
    /// Frames that drew their own grid (the view moved).
    pub bypassed: u64,
}

impl BackdropCounts {
    pub fn count(&mut self, used: BackdropUse) {
        match used {
            BackdropUse::Bypassed => self.bypassed += 1,
            BackdropUse::Redrawn => {
                self.started += 1;
                self.rendered += 1;
            }
            BackdropUse::Copied => self.started += 1,
        }
    }

    /// Frames counted.
    pub fn frames(&self) -> u64 {
        self.started + self.bypassed
    }
}

impl Backdrop {
    /// A backdrop for colour targets of this size, format and sample count
    /// (the targets need `TRANSFER_DST` usage).
    pub fn new(
        ctx: &Context,
        width: u32,
        height: u32,
        format: vk::Format,
        samples: u32,
    ) -> Result<Backdrop, GpuError> {
        let image = ctx.create_image(&ImageDesc {
            name: "backdrop",
            width,
            height,
            format,
            usage: vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
            samples,
        })?;
        Ok(Backdrop {
            image,
            drawn_for: None,
            last_view: None,
        })
    }

    pub fn destroy(self, ctx: &Context) {
        ctx.destroy_image(self.image);
    }
}

/// Colour (MSAA + resolve), depth and readback for offscreen frames.
pub struct Offscreen {
    msaa: Option<Image>,
    pub color: Image,
    depth: Image,
    readback: Buffer,
}

impl Offscreen {
    pub fn new(
        ctx: &Context,
        width: u32,
        height: u32,
        samples: u32,
    ) -> Result<Offscreen, GpuError> {
        let color = ctx.create_image(&ImageDesc {
            name: "offscreen color",
            width,
            height,
            format: OFFSCREEN_FORMAT,
            usage: vk::ImageUsageFlags::COLOR_ATTACHMENT
                | vk::ImageUsageFlags::TRANSFER_SRC
                | vk::ImageUsageFlags::TRANSFER_DST,
            samples: 1,
        })?;
        // Each failure below destroys what was made before it.
        let msaa = (samples > 1)
            .then(|| {
                ctx.create_image(&ImageDesc {
                    name: "offscreen msaa",
                    width,
                    height,
                    format: OFFSCREEN_FORMAT,
                    // Not transient: a backdrop may be copied in.
                    usage: vk::ImageUsageFlags::COLOR_ATTACHMENT
                        | vk::ImageUsageFlags::TRANSFER_DST,
                    samples,
                })
            })
            .transpose();
        let msaa = match msaa {
            Ok(m) => m,
            Err(e) => {
                ctx.destroy_image(color);
                return Err(e);
            }
        };
        let undo = |msaa: Option<Image>, color: Image| {
            if let Some(m) = msaa {
                ctx.destroy_image(m);
            }
            ctx.destroy_image(color);
        };
        let depth = match ctx.create_image(&ImageDesc {
            name: "offscreen depth",
            width,
            height,
            format: DEPTH_FORMAT,
            usage: vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT
                | vk::ImageUsageFlags::TRANSIENT_ATTACHMENT,
            samples,
        }) {
            Ok(d) => d,
            Err(e) => {
                undo(msaa, color);
                return Err(e);
            }
        };
        let readback = match ctx.create_buffer(&BufferDesc {
            name: "offscreen readback",
            size: width as u64 * height as u64 * 4,
            usage: vk::BufferUsageFlags::TRANSFER_DST,
            location: MemoryLocation::GpuToCpu,
        }) {
            Ok(b) => b,
            Err(e) => {
                ctx.destroy_image(depth);
                undo(msaa, color);
                return Err(e);
            }
        };
        Ok(Offscreen {
            msaa,
            color,
            depth,
            readback,
        })
    }

    /// Records: cull, clear (or copy `backdrop`, where
    /// [`Renderer::record_backdrop`] says so), draw, resolve, copy to the
    /// readback buffer. Returns what was done with `backdrop`.
    pub fn record(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        renderer: &Renderer,
        view: &View,
        backdrop: Option<&mut Backdrop>,
    ) -> Option<BackdropUse> {
        let d = &ctx.device;
        let extent = vk::Extent2D {
            width: self.color.width,
            height: self.color.height,
        };
        renderer.record_cull(ctx, cmd, view, extent);
        let (backdrop, used) = match backdrop {
            Some(b) => {
                let used = renderer.record_backdrop(ctx, cmd, view, b, &self.depth);
                (used.starts_frame().then_some(&*b), Some(used))
            }
            None => (None, None),
        };
        begin_rendering(
            ctx,
            cmd,
            self.msaa.as_ref().map(|m| (m.raw, m.view)),
            (self.color.raw, self.color.view),
            &self.depth,
            extent,
            backdrop,
        );
        renderer.record_draws(ctx, cmd, view, extent, backdrop.is_none());
        end_rendering_then(d, cmd, self.color.raw, COPY_SOURCE);
        let region = [vk::BufferImageCopy::default()
            .image_subresource(color_layers())
            .image_extent(whole(extent))];
        // SAFETY: as above; the barrier makes the copy visible to the host.
        unsafe {
            d.cmd_copy_image_to_buffer(
                cmd,
                self.color.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                self.readback.raw,
                &region,
            );
            let barrier = [vk::MemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
                .dst_access_mask(vk::AccessFlags::HOST_READ)];
            d.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::HOST,
                vk::DependencyFlags::empty(),
                &barrier,
                &[],
                &[],
            );
        }
        used
    }

    /// The RGBA8 (sRGB) pixels of the last recorded frame, row by row.
    pub fn pixels(&self, ctx: &Context) -> Result<Vec<u8>, GpuError> {
        ctx.read_buffer(
            &self.readback,
            self.color.width as u64 * self.color.height as u64 * 4,
        )
    }

    pub fn destroy(self, ctx: &Context) {
        ctx.destroy_buffer(self.readback);
        ctx.destroy_image(self.depth);
        if let Some(m) = self.msaa {
            ctx.destroy_image(m);
        }
        ctx.destroy_image(self.color);
    }
}

/// Transitions the targets and begins a dynamic-rendering pass that clears
/// depth, and clears colour or, with `backdrop` (an image of the colour
/// target's size, format and samples in `TRANSFER_SRC_OPTIMAL`), starts from
/// a copy of it; with `msaa`, renders there and resolves into `color`.
pub fn begin_rendering(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    msaa: Option<(vk::Image, vk::ImageView)>,
    color: (vk::Image, vk::ImageView),
    depth: &Image,
    extent: vk::Extent2D,
    backdrop: Option<&Backdrop>,
) {
    let d = &ctx.device;
    // The targets may be reused from the previous frame, possibly still in
    // flight (the window's depth and MSAA images): each transition waits
    // for earlier writes at the attachment's own stage, which also chains
    // with the swapchain's acquire semaphore waited at that stage.
    // Earlier uses: attachment writes, and copies from a backdrop
    // re-rendered in place.
    let earlier = (
        vk::ImageLayout::UNDEFINED,
        vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
        vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT | vk::PipelineStageFlags::TRANSFER,
    );
    let attachment_use = (
        vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        vk::AccessFlags::COLOR_ATTACHMENT_READ | vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
        vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT,
    );
    let color_aspect = vk::ImageAspectFlags::COLOR;
    // The image the pass draws into: the MSAA image, or `color` itself.
    let target = msaa.map_or(color.0, |(m, _)| m);
    if msaa.is_some() {
        transition(d, cmd, color.0, color_aspect, earlier, attachment_use);
    }
    match backdrop {
        None => transition(d, cmd, target, color_aspect, earlier, attachment_use),
        Some(b) => {
            let copying = (
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                vk::AccessFlags::TRANSFER_WRITE,
                vk::PipelineStageFlags::TRANSFER,
            );
            transition(d, cmd, target, color_aspect, earlier, copying);
            let region = vk::ImageCopy::default()
                .src_subresource(color_layers())
                .dst_subresource(color_layers())
                .extent(whole(extent));
            // SAFETY: both images alive, in the layouts named, of one size,
            // format and sample count (the caller's contract).
            unsafe {
                d.cmd_copy_image(
                    cmd,
                    b.image.raw,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    target,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &[region],
                )
            };
            transition(d, cmd, target, color_aspect, copying, attachment_use);
        }
    }
    transition(
        d,
        cmd,
        depth.raw,
        aspect_of(depth.format),
        (
            vk::ImageLayout::UNDEFINED,
            vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_WRITE,
            vk::PipelineStageFlags::EARLY_FRAGMENT_TESTS
                | vk::PipelineStageFlags::LATE_FRAGMENT_TESTS,
        ),
        (
            vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
            vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_WRITE
                | vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_READ,
            vk::PipelineStageFlags::EARLY_FRAGMENT_TESTS
                | vk::PipelineStageFlags::LATE_FRAGMENT_TESTS,
        ),
    );
    let clear = vk::ClearValue {
        color: vk::ClearColorValue { float32: CLEAR },
    };
    let mut attachment = vk::RenderingAttachmentInfo::default()
        .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
        .load_op(if backdrop.is_some() {
            vk::AttachmentLoadOp::LOAD
        } else {
            vk::AttachmentLoadOp::CLEAR
        })
        .clear_value(clear);
    attachment = match msaa {
        Some((_, view)) => attachment
            .image_view(view)
            .store_op(vk::AttachmentStoreOp::DONT_CARE)
            .resolve_mode(vk::ResolveModeFlags::AVERAGE)
            .resolve_image_view(color.1)
            .resolve_image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL),
        None => attachment
            .image_view(color.1)
            .store_op(vk::AttachmentStoreOp::STORE),
    };
    let colors = [attachment];
    let depth_attachment = vk::RenderingAttachmentInfo::default()
        .image_view(depth.view)
        .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
        .load_op(vk::AttachmentLoadOp::CLEAR)
        .store_op(vk::AttachmentStoreOp::DONT_CARE)
        .clear_value(vk::ClearValue {
            depth_stencil: vk::ClearDepthStencilValue {
                depth: 1.0,
                stencil: 0,
            },
        });
    let info = vk::RenderingInfo::default()
        .render_area(vk::Rect2D::default().extent(extent))
        .layer_count(1)
        .color_attachments(&colors)
        .depth_attachment(&depth_attachment);
    // SAFETY: attachments are in the layouts stated, formats match the pipelines.
    unsafe { d.cmd_begin_rendering(cmd, &info) };
}

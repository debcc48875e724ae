//! The cull pass (`shaders/cull.wgsl`): per mesh, one invocation per
//! placement reads its world matrix, drops it outside the frustum or under
//! [`HIDDEN_BELOW_PIXELS`], and appends it to the mesh's full or impostor
//! list; then one invocation per draw writes its `instanceCount`.

use ash::vk;

use super::{COUNTERS, Drawn, Renderer, View};
use crate::gpu::{Context, GpuError, buffer::Buffer, pipeline::dispatch_grid};

/// A placement whose sphere projects to less than this radius in pixels is
/// not drawn: it would cover a sample in about 3 % of cases. (Half a pixel
/// was tried: a 100,000-walker crowd seen whole, every limb ~0.2 px, then
/// drew nothing at all; at a tenth it draws as the speckled field it is.)
pub const HIDDEN_BELOW_PIXELS: f32 = 0.1;

/// Push constants of `cull.wgsl`, in field order.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct CullPush {
    view_proj: [f32; 16],
    sphere: [f32; 4],
    lod: [f32; 4],
    range: [u32; 4],
    /// The solid's centre, or the level-of-detail thresholds.
    extra: [f32; 4],
}

impl Renderer {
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
            extra: [0.0; 4],
        };
        let barrier = |src_stage, src_access, dst_stage, dst_access| {
            crate::gpu::pipeline::memory_barrier(
                d,
                cmd,
                (src_stage, src_access),
                (dst_stage, dst_access),
            )
        };
        // The previous frame's draws have read the lists and records.
        barrier(
            vk::PipelineStageFlags::DRAW_INDIRECT | vk::PipelineStageFlags::VERTEX_SHADER,
            vk::AccessFlags::empty(),
            vk::PipelineStageFlags::TRANSFER | vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::empty(),
        );
        self.textures.record_updates(
            ctx,
            cmd,
            &self.material_updates.lock().expect("material updates"),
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
        let bind = |worlds: u32, entries: u32| {
            // SAFETY: the set is owned by `self`; the offsets are window starts.
            unsafe {
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::COMPUTE,
                    layout,
                    0,
                    &[self.cull_set.set],
                    &[
                        self.worlds_window.offset(worlds),
                        self.placement_window().offset(entries),
                        self.entries.offset(entries),
                    ],
                )
            };
        };
        // SAFETY: pipelines, layout and set are owned by `self`; push
        // constants match the layout's range.
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.cull_pipeline);
            for m in &self.meshes {
                bind(m.worlds_base, m.window);
                push.sphere = m.sphere;
                push.lod[1] = if m.solid.is_some() {
                    view.impostors_below
                } else {
                    0.0
                };
                push.extra = match m.solid {
                    Some(c) => [c[0], c[1], c[2], 0.0],
                    None => std::array::from_fn(|l| match m.lods[l] {
                        rel if rel > 0.0 && view.lod_error > 0.0 => view.lod_error / rel,
                        _ => -1.0,
                    }),
                };
                push.lod[3] = m.levels as f32;
                push.range = [m.first - m.window, m.count, m.skinned, m.counter];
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
        bind(0, 0);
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
        if view.skin_drawn && self.skin_drawn_levels() > 0 {
            self.record_skin_drawn(ctx, cmd);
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
        let bytes = ctx.read_buffer(&self.buffers[COUNTERS], self.counter_bytes())?;
        Ok(self.drawn_from(&bytes))
    }

    /// Bytes of the cull's counters (see [`Self::record_counter_copy`]).
    pub fn counter_bytes(&self) -> u64 {
        self.meshes.iter().map(|m| m.counters() as u64).sum::<u64>() * 4
    }

    /// Records a copy of this frame's counters into `dst` (host-visible,
    /// at least [`Self::counter_bytes`]), made visible to the host: read
    /// with [`Self::drawn_from`] once the frame is done, so a window can
    /// show its counts without waiting for the GPU. After
    /// [`Self::record_cull`], whose last barrier covers transfers.
    /// Nothing is recorded for a scene without meshes (no counters).
    pub fn record_counter_copy(&self, ctx: &Context, cmd: vk::CommandBuffer, dst: &Buffer) {
        if self.counter_bytes() == 0 {
            return;
        }
        let region = [vk::BufferCopy::default().size(self.counter_bytes())];
        // SAFETY: both buffers are alive and large enough (the caller's
        // contract); the counters are TRANSFER_SRC; `cmd` is recording.
        unsafe {
            ctx.device
                .cmd_copy_buffer(cmd, self.buffers[COUNTERS].raw, dst.raw, &region);
            crate::gpu::buffer::transfer_to_host_barrier(&ctx.device, cmd);
        }
    }

    /// The counts in `bytes`, the counters of one finished frame.
    pub fn drawn_from(&self, bytes: &[u8]) -> Drawn {
        // Copied out: the bytes read back need not be aligned for u32.
        let counts: Vec<u32> =
            bytemuck::pod_collect_to_vec(&bytes[..self.counter_bytes() as usize]);
        let mut drawn = Drawn::default();
        for m in &self.meshes {
            let c = &counts[m.counter as usize..(m.counter + m.counters()) as usize];
            drawn.full += c[0] as u64;
            drawn.simplified += c[1..m.levels as usize]
                .iter()
                .map(|&x| x as u64)
                .sum::<u64>();
            drawn.impostors += c[m.levels as usize] as u64;
        }
        // Triangles and vertices of the placements drawn (two and four per
        // impostor), not of the batch copies past a list's end (those are
        // clipped away).
        drawn.triangles = self
            .draws
            .iter()
            .map(|d| (d.index_count / d.copies / 3) as u64 * counts[d.counter as usize] as u64)
            .sum();
        drawn.vertices = self
            .draws
            .iter()
            .map(|d| d.copy_vertices as u64 * counts[d.counter as usize] as u64)
            .sum();
        drawn.skin_drawn = (self.draws.iter())
            .filter_map(|d| Some(d.once?.distinct as u64 * counts[d.counter as usize] as u64))
            .sum();
        drawn
    }
}

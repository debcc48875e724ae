//! The GPU world-transform pass: buffers, descriptor set, the three
//! kernels of `shaders/propagate.wgsl`, and the recorded steps of
//! [`super::plan`], all in one command buffer with no CPU round trip.
//!
//! Buffers (device-local; the worlds buffer stays on the device for
//! rendering and is read back only for validation and `dump`):
//! `parents` (u32 per slot), `locals` and `worlds` ([`Affine32`] per slot,
//! 48 bytes), `level_offsets` (u32 per level + 1).

use ash::vk;

use super::{
    Buffer, Context, GpuError, VkCall,
    animate::Animator,
    fault,
    pipeline::{Bound, ComputeLayout, StorageSet, dispatch_grid, spirv},
    plan::{self, Dispatch, Kind, Step},
    storage_window::Window,
};
use crate::{bind::Binding, math::Affine32};

/// GPU times of one frame (timestamps), nanoseconds.
#[derive(Debug, Clone, Copy, Default)]
pub struct FrameTiming {
    pub sample_ns: Option<f64>,
    pub propagate_ns: Option<f64>,
}

const AFFINE_BYTES: u64 = std::mem::size_of::<Affine32>() as u64;

pub struct Propagator {
    layout: ComputeLayout,
    level: vk::Pipeline,
    run: vk::Pipeline,
    columns: vk::Pipeline,
    pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    parents: Buffer,
    locals: Buffer,
    worlds: Buffer,
    offsets: Buffer,
    queries: Option<vk::QueryPool>,
    steps: Vec<Step>,
    dispatches: Vec<Dispatch>,
    window: Window,
    nodes: usize,
}

/// A per-slot buffer of the propagator and the window it is bound through
/// (what the animation, skinning and drawing passes bind it with).
#[derive(Clone, Copy)]
pub struct Windowed<'a> {
    pub buffer: &'a Buffer,
    pub window: Window,
}

/// The window of `nodes` world transforms on this device.
pub fn world_window(ctx: &Context, nodes: usize) -> Window {
    Window::new(nodes as u32, AFFINE_BYTES, ctx.max_storage_range())
}

super::guard::destroy_by_method!(Propagator);

impl Propagator {
    /// Uploads a flattened hierarchy: `parent[i]` (`u32::MAX` for roots),
    /// the level offsets, and the f32 local transforms.
    pub fn new(
        ctx: &Context,
        parent: &[u32],
        level_offsets: &[u32],
        locals: &[Affine32],
    ) -> Result<Propagator, GpuError> {
        assert_eq!(parent.len(), locals.len());
        let nodes = parent.len();
        let window = world_window(ctx, nodes);
        let slots = window.padded as u64;

        let mut buffers = ctx.create_storage_buffers(&[
            ("parents", slots * 4, Some(bytemuck::cast_slice(parent))),
            (
                "locals",
                slots * AFFINE_BYTES,
                Some(bytemuck::cast_slice(locals)),
            ),
            ("worlds", slots * AFFINE_BYTES, None),
            (
                "level_offsets",
                level_offsets.len() as u64 * 4,
                Some(bytemuck::cast_slice(level_offsets)),
            ),
        ])?;
        let offsets = buffers.pop().unwrap();
        let worlds = buffers.pop().unwrap();
        let locals_buf = buffers.pop().unwrap();
        let parents = buffers.pop().unwrap();

        // Every object below is stored in `p` as soon as it exists, so one
        // `destroy` cleans up after a failure at any step (null handles are
        // ignored).
        let mut p = Propagator {
            layout: ComputeLayout::null(),
            level: vk::Pipeline::null(),
            run: vk::Pipeline::null(),
            columns: vk::Pipeline::null(),
            pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
            parents,
            locals: locals_buf,
            worlds,
            offsets,
            queries: None,
            steps: Vec::new(),
            dispatches: Vec::new(),
            window,
            nodes,
        };
        p.steps = plan::plan(level_offsets, parent);
        p.dispatches = plan::fit(&p.steps, level_offsets, parent, &window);
        super::build(ctx, p, |p| p.create_objects(ctx))
    }

    fn create_objects(&mut self, ctx: &Context) -> Result<(), GpuError> {
        self.layout = ctx.create_windowed_layout("propagate", 5, &[0, 1, 2, 4], 24)?;
        let layout = &self.layout;
        self.level = ctx.create_compute_pipeline(layout, spirv!("propagate", "propagate_level"))?;
        self.run = ctx.create_compute_pipeline(layout, spirv!("propagate", "propagate_run"))?;
        self.columns =
            ctx.create_compute_pipeline(layout, spirv!("propagate", "propagate_columns"))?;
        let w = self.window;
        let StorageSet { pool, set } = ctx.create_windowed_set(
            self.layout.set_layout,
            &[
                Bound::Window(&self.parents, self.parents_window()),
                Bound::Window(&self.locals, w),
                Bound::Window(&self.worlds, w),
                Bound::Whole(&self.offsets),
                Bound::Window(&self.worlds, w),
            ],
        )?;
        (self.pool, self.set) = (pool, set);
        if ctx.info.timestamp_period_ns.is_some() {
            let info = vk::QueryPoolCreateInfo::default()
                .query_type(vk::QueryType::TIMESTAMP)
                .query_count(4);
            // SAFETY: valid device and create info; the pool is stored in
            // `self` and destroyed by `destroy`.
            fault::check("vkCreateQueryPool")?;
            self.queries = Some(
                unsafe { ctx.device.create_query_pool(&info, None) }.call("vkCreateQueryPool")?,
            );
        }
        Ok(())
    }

    /// The propagator's own timestamp pool, if the device has timestamps.
    pub fn query_pool(&self) -> Option<vk::QueryPool> {
        self.queries
    }

    pub fn steps(&self) -> &[Step] {
        &self.steps
    }

    /// The dispatches the steps became, split to fit the windows.
    pub fn dispatches(&self) -> &[Dispatch] {
        &self.dispatches
    }

    fn parents_window(&self) -> Window {
        Window {
            item_bytes: 4,
            ..self.window
        }
    }

    /// The world-transform buffer (the graphics pass reads it).
    pub fn worlds_buffer(&self) -> Windowed<'_> {
        Windowed {
            buffer: &self.worlds,
            window: self.window,
        }
    }

    /// The local-transform buffer (the animation pass writes into it).
    pub fn locals_buffer(&self) -> Windowed<'_> {
        Windowed {
            buffer: &self.locals,
            window: self.window,
        }
    }

    /// Records one frame: the animation pass (if any) at `time`, a barrier,
    /// then every propagation step with barriers between them; timestamps
    /// before, between and after.
    pub fn record_frame(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        animator: Option<(&Animator, f32)>,
    ) {
        self.record_frame_with(ctx, cmd, animator, self.queries);
    }

    /// [`record_frame`](Self::record_frame) writing timestamps 0..3 into
    /// `queries` (which the caller resets; the window keeps one pool per
    /// frame in flight). Starts with a barrier against the previous frame's
    /// reads of the locals and worlds (compute and vertex stages).
    pub fn record_frame_with(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        animator: Option<(&Animator, f32)>,
        queries: Option<vk::QueryPool>,
    ) {
        let d = &ctx.device;
        // SAFETY: an execution dependency on earlier submissions' reads.
        unsafe {
            d.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::VERTEX_SHADER,
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[],
            )
        };
        let compute_barrier = || {
            let barrier = [vk::MemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::SHADER_WRITE | vk::AccessFlags::SHADER_READ)
                .dst_access_mask(vk::AccessFlags::SHADER_READ | vk::AccessFlags::SHADER_WRITE)];
            // SAFETY: a plain execution and memory dependency in a recording buffer.
            unsafe {
                d.cmd_pipeline_barrier(
                    cmd,
                    vk::PipelineStageFlags::COMPUTE_SHADER,
                    vk::PipelineStageFlags::COMPUTE_SHADER,
                    vk::DependencyFlags::empty(),
                    &barrier,
                    &[],
                    &[],
                )
            };
        };
        // SAFETY: the query pool is alive and reset before use.
        unsafe {
            if let Some(q) = queries {
                if queries == self.queries {
                    d.cmd_reset_query_pool(cmd, q, 0, 4);
                }
                d.cmd_write_timestamp(cmd, vk::PipelineStageFlags::TOP_OF_PIPE, q, 0);
            }
        }
        if let Some((animator, time)) = animator {
            animator.record(ctx, cmd, time);
        }
        compute_barrier();
        // SAFETY: as above.
        unsafe {
            if let Some(q) = queries {
                d.cmd_write_timestamp(cmd, vk::PipelineStageFlags::COMPUTE_SHADER, q, 1);
            }
        }
        // SAFETY: all handles are alive and owned by `self`; push constants
        // match the layout's 24-byte range; the dynamic offsets are window
        // starts, so each binding's range lies inside its buffer.
        unsafe {
            let (w, pw) = (self.window, self.parents_window());
            for (i, dispatch) in self.dispatches.iter().enumerate() {
                if i > 0 {
                    compute_barrier();
                }
                let [.., out_base, in_base] = dispatch.params;
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::COMPUTE,
                    self.layout.layout,
                    0,
                    &[self.set],
                    &[
                        pw.offset(out_base),
                        w.offset(out_base),
                        w.offset(out_base),
                        w.offset(in_base),
                    ],
                );
                let (pipeline, groups) = match dispatch.kind {
                    Kind::Level => (self.level, dispatch_grid(ctx, dispatch.items())),
                    Kind::Run => (self.run, [1, 1, 1]),
                    Kind::Columns => (self.columns, dispatch_grid(ctx, dispatch.items())),
                };
                d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline);
                d.cmd_push_constants(
                    cmd,
                    self.layout.layout,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    bytemuck::cast_slice(&dispatch.params),
                );
                d.cmd_dispatch(cmd, groups[0], groups[1], groups[2]);
            }
            // World transforms become visible to readback (host or transfer)
            // and, later, to the vertex stage.
            let barrier = [vk::MemoryBarrier::default()
                .src_access_mask(vk::AccessFlags::SHADER_WRITE)
                .dst_access_mask(
                    vk::AccessFlags::HOST_READ
                        | vk::AccessFlags::TRANSFER_READ
                        | vk::AccessFlags::SHADER_READ,
                )];
            d.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::PipelineStageFlags::HOST
                    | vk::PipelineStageFlags::TRANSFER
                    | vk::PipelineStageFlags::VERTEX_SHADER,
                vk::DependencyFlags::empty(),
                &barrier,
                &[],
                &[],
            );
            if let Some(q) = queries {
                d.cmd_write_timestamp(cmd, vk::PipelineStageFlags::BOTTOM_OF_PIPE, q, 2);
            }
        }
    }

    /// Runs one frame and waits; returns GPU times when the device has timestamps.
    pub fn run_frame(
        &self,
        ctx: &Context,
        animator: Option<(&Animator, f32)>,
    ) -> Result<FrameTiming, GpuError> {
        self.submit_frame(ctx, animator, |_| {})
    }

    /// One frame with `then` recorded after it in the same command buffer.
    fn submit_frame(
        &self,
        ctx: &Context,
        animator: Option<(&Animator, f32)>,
        then: impl FnOnce(vk::CommandBuffer),
    ) -> Result<FrameTiming, GpuError> {
        ctx.submit_and_wait("frame", |cmd| {
            self.record_frame(ctx, cmd, animator);
            then(cmd);
        })?;
        let (Some(q), Some(period)) = (self.queries, ctx.info.timestamp_period_ns) else {
            return Ok(FrameTiming::default());
        };
        let mut stamps = [0u64; 3];
        // SAFETY: all three queries were written by the completed submission.
        unsafe {
            ctx.device.get_query_pool_results(
                q,
                0,
                &mut stamps,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .call("vkGetQueryPoolResults")?;
        let ns = |a: u64, b: u64| b.wrapping_sub(a) as f64 * period;
        Ok(FrameTiming {
            sample_ns: Some(ns(stamps[0], stamps[1])),
            propagate_ns: Some(ns(stamps[1], stamps[2])),
        })
    }

    /// Runs one frame whose worlds are checked (`validate`, `dump`, the
    /// tests) and reads them back. The worlds are first filled with NaN, in
    /// a submission of its own so the frame's timings exclude it: a slot the
    /// steps fail to write reads back as NaN, which every comparison fails,
    /// instead of a stale or zero world that a loose tolerance deep in a
    /// tree could let pass.
    pub fn run_checked_frame(
        &self,
        ctx: &Context,
        animator: Option<(&Animator, f32)>,
    ) -> Result<(FrameTiming, Vec<Affine32>), GpuError> {
        self.run_checked_frame_then(ctx, animator, |_| {})
    }

    /// [`run_checked_frame`](Self::run_checked_frame) with `then` (e.g. the
    /// skinning pass) recorded after the propagation in the same command
    /// buffer.
    pub fn run_checked_frame_then(
        &self,
        ctx: &Context,
        animator: Option<(&Animator, f32)>,
        then: impl FnOnce(vk::CommandBuffer),
    ) -> Result<(FrameTiming, Vec<Affine32>), GpuError> {
        ctx.submit_and_wait("poison worlds", |cmd| self.record_poison(ctx, cmd))?;
        let timing = self.submit_frame(ctx, animator, then)?;
        Ok((timing, self.read_worlds(ctx)?))
    }

    /// Fills the worlds with a quiet NaN (`0x7fc00000`), made visible to
    /// the compute stage of the commands submitted after it.
    fn record_poison(&self, ctx: &Context, cmd: vk::CommandBuffer) {
        let d = &ctx.device;
        let barrier = [vk::MemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
            .dst_access_mask(vk::AccessFlags::SHADER_READ | vk::AccessFlags::SHADER_WRITE)];
        // SAFETY: the worlds buffer is alive, has TRANSFER_DST usage, and no
        // earlier submission still uses it (every readback frame is waited for).
        unsafe {
            d.cmd_fill_buffer(cmd, self.worlds.raw, 0, vk::WHOLE_SIZE, 0x7fc0_0000);
            d.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::COMPUTE_SHADER,
                vk::DependencyFlags::empty(),
                &barrier,
                &[],
                &[],
            );
        }
    }

    /// Records timestamp 3 of the propagator's own pool (after the draws of
    /// a headless frame).
    pub fn record_end_timestamp(&self, ctx: &Context, cmd: vk::CommandBuffer) {
        if let Some(q) = self.queries {
            // SAFETY: the pool was reset at the start of this frame.
            unsafe {
                ctx.device
                    .cmd_write_timestamp(cmd, vk::PipelineStageFlags::BOTTOM_OF_PIPE, q, 3)
            };
        }
    }

    /// GPU times (sample, propagate, draw; ms) of the last completed frame
    /// recorded with [`record_frame`](Self::record_frame) and
    /// [`record_end_timestamp`](Self::record_end_timestamp).
    pub fn read_frame_times(&self, ctx: &Context) -> Option<[f64; 3]> {
        let (q, period) = (self.queries?, ctx.info.timestamp_period_ns?);
        let mut stamps = [0u64; 4];
        // SAFETY: the frame's submission has completed (waited for).
        unsafe {
            ctx.device.get_query_pool_results(
                q,
                0,
                &mut stamps,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .ok()?;
        let ms = |a: u64, b: u64| b.wrapping_sub(a) as f64 * period / 1e6;
        Some([
            ms(stamps[0], stamps[1]),
            ms(stamps[1], stamps[2]),
            ms(stamps[2], stamps[3]),
        ])
    }

    /// Propagation only (no animation); the GPU time in nanoseconds.
    pub fn run(&self, ctx: &Context) -> Result<Option<f64>, GpuError> {
        Ok(self.run_frame(ctx, None)?.propagate_ns)
    }

    /// Reads the world transforms back (validation and `dump` only).
    pub fn read_worlds(&self, ctx: &Context) -> Result<Vec<Affine32>, GpuError> {
        let bytes = ctx.read_buffer(&self.worlds, self.nodes as u64 * AFFINE_BYTES)?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }

    /// Reads one slot's world transform back (a scene camera's node).
    pub fn read_world(&self, ctx: &Context, slot: usize) -> Result<Affine32, GpuError> {
        assert!(slot < self.nodes, "slot {slot} out of range");
        let bytes = ctx.read_buffer_at(&self.worlds, slot as u64 * AFFINE_BYTES, AFFINE_BYTES)?;
        Ok(bytemuck::pod_read_unaligned(&bytes))
    }

    /// Destroys everything, in reverse creation order.
    pub fn destroy(self, ctx: &Context) {
        // SAFETY: every submission that used these objects has completed.
        unsafe {
            if let Some(q) = self.queries {
                ctx.device.destroy_query_pool(q, None);
            }
        }
        ctx.destroy_storage_set(StorageSet {
            pool: self.pool,
            set: self.set,
        });
        ctx.destroy_pipeline(self.columns);
        ctx.destroy_pipeline(self.run);
        ctx.destroy_pipeline(self.level);
        ctx.destroy_compute_layout(self.layout);
        ctx.destroy_buffer(self.offsets);
        ctx.destroy_buffer(self.worlds);
        ctx.destroy_buffer(self.locals);
        ctx.destroy_buffer(self.parents);
    }
}

/// One GPU frame of a flattened hierarchy, read back.
pub struct GpuRun {
    pub worlds: Vec<Affine32>,
    /// GPU time of the propagation pass (timestamps), nanoseconds.
    pub gpu_ns: Option<f64>,
    /// GPU time of the animation pass, nanoseconds.
    pub sample_ns: Option<f64>,
    pub steps: Vec<Step>,
}

/// Uploads, runs one frame (animation at `anim.1` seconds when given, then
/// propagation), reads back and frees: for `dump`, `validate` and the tests.
pub fn propagate_once(
    ctx: &Context,
    parent: &[u32],
    level_offsets: &[u32],
    locals: &[Affine32],
    anim: Option<(&Binding, f32)>,
) -> Result<GpuRun, GpuError> {
    let p = super::Guard::new(ctx, Propagator::new(ctx, parent, level_offsets, locals)?);
    let animator = super::Guard::new(
        ctx,
        anim.map(|(b, _)| Animator::new(ctx, b, p.locals_buffer()))
            .transpose()?,
    );
    let frame = animator.as_ref().zip(anim.map(|a| a.1));
    let (timing, worlds) = p.run_checked_frame(ctx, frame)?;
    let steps = p.steps().to_vec();
    Ok(GpuRun {
        worlds,
        gpu_ns: timing.propagate_ns,
        sample_ns: timing.sample_ns.filter(|_| anim.is_some()),
        steps,
    })
}

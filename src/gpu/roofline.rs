//! A compute kernel that only copies the bytes propagation moves (48 bytes
//! in, 48 out per node): the measured ceiling `orrery bench` compares the
//! propagation pass with, on the same device in the same run. Past one
//! storage binding it copies binding-sized pieces, one dispatch each, as the
//! passes it is compared with do, through one binding-sized pair of buffers
//! (so a copy of gigabytes fits lavapipe's 2 GiB heap; each piece, of
//! `maxStorageBufferRange` bytes, is far larger than any cache).

use ash::vk;

use super::{
    Buffer, Context, GpuError, VkCall, fault,
    pipeline::{ComputeLayout, StorageSet, dispatch_grid, spirv},
    storage_window::Window,
};

pub struct CopyKernel {
    layout: ComputeLayout,
    pipeline: vk::Pipeline,
    pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    src: Buffer,
    dst: Buffer,
    queries: vk::QueryPool,
    /// The vec4s copied (`count`), in pieces of `items`.
    window: Window,
}

super::guard::destroy_by_method!(CopyKernel);

impl CopyKernel {
    pub fn new(ctx: &Context, nodes: usize) -> Result<CopyKernel, GpuError> {
        let vec4s = nodes as u64 * 3;
        if vec4s > (u32::MAX / 2) as u64 {
            return Err(GpuError::TooLarge {
                buffer: "copy src",
                unit: "nodes",
                nodes,
                per_node: 48,
                bytes: vec4s * 16,
                limit: (u32::MAX / 2) as u64 * 16,
                max_nodes: (u32::MAX / 2) as u64 / 3,
            });
        }
        let window = Window::new(vec4s as u32, 16, ctx.max_storage_range());
        let mut bufs = ctx.create_storage_buffers(&[
            ("copy src", window.range(), None),
            ("copy dst", window.range(), None),
        ])?;
        let (dst, src) = (bufs.pop().unwrap(), bufs.pop().unwrap());
        // Each object is stored as soon as it exists, so one `destroy`
        // cleans up after a failure (null handles are ignored).
        let k = CopyKernel {
            layout: ComputeLayout::null(),
            pipeline: vk::Pipeline::null(),
            pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
            src,
            dst,
            queries: vk::QueryPool::null(),
            window,
        };
        super::build(ctx, k, |k| {
            k.layout = ctx.create_compute_layout("copy", 2, 8)?;
            k.pipeline = ctx.create_compute_pipeline(&k.layout, spirv!("copy", "copy_vec4"))?;
            let StorageSet { pool, set } =
                ctx.create_storage_set(k.layout.set_layout, &[&k.src, &k.dst])?;
            (k.pool, k.set) = (pool, set);
            fault::check("vkCreateQueryPool")?;
            // SAFETY: valid device and create info; destroyed in `destroy`.
            k.queries = unsafe {
                ctx.device.create_query_pool(
                    &vk::QueryPoolCreateInfo::default()
                        .query_type(vk::QueryType::TIMESTAMP)
                        .query_count(2),
                    None,
                )
            }
            .call("vkCreateQueryPool")?;
            Ok(())
        })
    }

    /// Runs the copy once; GPU milliseconds (None without timestamps).
    pub fn run(&self, ctx: &Context) -> Result<Option<f64>, GpuError> {
        let w = self.window;
        // Binding-sized pieces, each copied through the one pair of buffers.
        let pieces: Vec<u32> = (0..w.count)
            .step_by(w.items as usize)
            .map(|lo| w.items.min(w.count - lo))
            .collect();
        ctx.submit_and_wait("copy roofline", |cmd| {
            // SAFETY: handles owned by `self`; push constants match the layout.
            unsafe {
                let d = &ctx.device;
                d.cmd_reset_query_pool(cmd, self.queries, 0, 2);
                d.cmd_write_timestamp(cmd, vk::PipelineStageFlags::TOP_OF_PIPE, self.queries, 0);
                d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.pipeline);
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::COMPUTE,
                    self.layout.layout,
                    0,
                    &[self.set],
                    &[],
                );
                for &count in &pieces {
                    d.cmd_push_constants(
                        cmd,
                        self.layout.layout,
                        vk::ShaderStageFlags::COMPUTE,
                        0,
                        bytemuck::cast_slice(&[count, 0]),
                    );
                    let [x, y, z] = dispatch_grid(ctx, count);
                    d.cmd_dispatch(cmd, x, y, z);
                }
                d.cmd_write_timestamp(cmd, vk::PipelineStageFlags::BOTTOM_OF_PIPE, self.queries, 1);
            }
        })?;
        let Some(period) = ctx.info.timestamp_period_ns else {
            return Ok(None);
        };
        let mut stamps = [0u64; 2];
        // SAFETY: both queries were written by the completed submission.
        unsafe {
            ctx.device.get_query_pool_results(
                self.queries,
                0,
                &mut stamps,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .call("vkGetQueryPoolResults")?;
        Ok(Some(
            stamps[1].wrapping_sub(stamps[0]) as f64 * period / 1e6,
        ))
    }

    pub fn destroy(self, ctx: &Context) {
        // SAFETY: no pending submission uses these.
        unsafe {
            ctx.device.destroy_query_pool(self.queries, None);
        }
        ctx.destroy_storage_set(StorageSet {
            pool: self.pool,
            set: self.set,
        });
        ctx.destroy_pipeline(self.pipeline);
        ctx.destroy_compute_layout(self.layout);
        ctx.destroy_buffer(self.dst);
        ctx.destroy_buffer(self.src);
    }
}

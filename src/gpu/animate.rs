//! The GPU animation pass: uploads a [`Binding`] once (key data shared by
//! every placement) and, per frame, writes the local transform of every
//! animated slot into the propagation pass's `locals` buffer
//! (`shaders/sample.wgsl`). Only the frame time crosses from the CPU.

use ash::vk;

use super::{
    Buffer, Context, GpuError,
    pipeline::{ComputeLayout, StorageSet, dispatch_grid, spirv},
};
use crate::bind::Binding;

/// Push constants of `sample_locals`, in WGSL field order.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    time: f32,
    count: u32,
    times_base: u32,
    values_base: u32,
    placements_base: u32,
}

pub struct Animator {
    layout: ComputeLayout,
    pipeline: vk::Pipeline,
    pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    slots: Buffer,
    clip: Buffer,
    poses: Buffer,
    params: Params,
}

impl Animator {
    /// Uploads the binding; `locals` is the propagation pass's locals buffer.
    pub fn new(ctx: &Context, binding: &Binding, locals: &Buffer) -> Result<Animator, GpuError> {
        let mut clip: Vec<u32> = Vec::new();
        for c in &binding.channels {
            clip.extend([c.time_start, c.key_count, c.value_start, c.interpolation]);
        }
        let times_base = clip.len() as u32;
        clip.extend(binding.times.iter().map(|t| t.to_bits()));
        // Values are read as whole vec4: start them on a 16-byte boundary.
        clip.resize(clip.len().next_multiple_of(4), 0);
        let values_base = clip.len() as u32;
        clip.extend(binding.values.iter().flatten().map(|v| v.to_bits()));
        let mut poses: Vec<f32> = binding
            .rest
            .iter()
            .flat_map(|r| [r.t, r.q, r.s])
            .flatten()
            .collect();
        let placements_base = poses.len() as u32;
        poses.extend(binding.placements.iter().flatten());

        let slots_bytes: &[u8] = bytemuck::cast_slice(&binding.slots);
        let clip_bytes: &[u8] = bytemuck::cast_slice(&clip);
        let poses_bytes: &[u8] = bytemuck::cast_slice(&poses);
        let mut bufs = ctx.create_storage_buffers(&[
            ("anim_slots", slots_bytes.len() as u64, Some(slots_bytes)),
            ("anim_clip", clip_bytes.len() as u64, Some(clip_bytes)),
            ("anim_poses", poses_bytes.len() as u64, Some(poses_bytes)),
        ])?;
        let poses_buf = bufs.pop().unwrap();
        let clip_buf = bufs.pop().unwrap();
        let slots = bufs.pop().unwrap();

        let mut a = Animator {
            layout: ComputeLayout::null(),
            pipeline: vk::Pipeline::null(),
            pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
            slots,
            clip: clip_buf,
            poses: poses_buf,
            params: Params {
                time: 0.0,
                count: binding.slots.len() as u32,
                times_base,
                values_base,
                placements_base,
            },
        };
        // Each object is stored in `a` as soon as it exists, so one `destroy`
        // cleans up after a failure (null handles are ignored).
        let made = (|| {
            // Bindings 4 and 5 are vec4 views of the clip and pose buffers
            // (the shader reads a key value or a rest pose part in one load).
            a.layout =
                ctx.create_compute_layout("sample", 6, std::mem::size_of::<Params>() as u32)?;
            a.pipeline =
                ctx.create_compute_pipeline(&a.layout, spirv!("sample", "sample_locals"))?;
            let StorageSet { pool, set } = ctx.create_storage_set(
                a.layout.set_layout,
                &[&a.slots, &a.clip, &a.poses, locals, &a.clip, &a.poses],
            )?;
            (a.pool, a.set) = (pool, set);
            Ok(())
        })();
        match made {
            Ok(()) => Ok(a),
            Err(e) => {
                a.destroy(ctx);
                Err(e)
            }
        }
    }

    /// Records the sampling dispatch for global time `time` (seconds).
    pub fn record(&self, ctx: &Context, cmd: vk::CommandBuffer, time: f32) {
        if self.params.count == 0 {
            return;
        }
        let d = &ctx.device;
        let params = Params {
            time,
            ..self.params
        };
        let [x, y, z] = dispatch_grid(ctx, self.params.count);
        // SAFETY: handles owned by `self`; push constants match the layout.
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.pipeline);
            d.cmd_bind_descriptor_sets(
                cmd,
                vk::PipelineBindPoint::COMPUTE,
                self.layout.layout,
                0,
                &[self.set],
                &[],
            );
            d.cmd_push_constants(
                cmd,
                self.layout.layout,
                vk::ShaderStageFlags::COMPUTE,
                0,
                bytemuck::bytes_of(&params),
            );
            d.cmd_dispatch(cmd, x, y, z);
        }
    }

    pub fn destroy(self, ctx: &Context) {
        ctx.destroy_storage_set(StorageSet {
            pool: self.pool,
            set: self.set,
        });
        ctx.destroy_pipeline(self.pipeline);
        ctx.destroy_compute_layout(self.layout);
        ctx.destroy_buffer(self.poses);
        ctx.destroy_buffer(self.clip);
        ctx.destroy_buffer(self.slots);
    }
}

//! The GPU animation pass: uploads a [`Binding`] once (key data shared by
//! every placement) and, per frame, writes the local transform of every
//! animated slot into the propagation pass's `locals` buffer
//! (`shaders/sample.wgsl`). Only the frame time crosses from the CPU.

use ash::vk;

use super::{
    Buffer, Context, GpuError,
    pipeline::{Bound, ComputeLayout, StorageSet, dispatch_grid, spirv},
    propagate::Windowed,
    window::{ALIGN, Window, chunks},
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
    first: u32,
    locals_base: u32,
}

/// One sampling dispatch: records `first .. first + count` of a window of
/// records starting at `records_base`, writing locals through the window
/// starting at slot `locals_base`.
#[derive(Debug, Clone, Copy)]
struct Chunk {
    records_base: u32,
    first: u32,
    count: u32,
    locals_base: u32,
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
    records: Window,
    locals: Window,
    chunks: Vec<Chunk>,
}

const RECORD_BYTES: u64 = std::mem::size_of::<crate::bind::AnimSlot>() as u64;

impl Animator {
    /// Uploads the binding; `locals` is the propagation pass's locals buffer.
    pub fn new(ctx: &Context, binding: &Binding, locals: Windowed) -> Result<Animator, GpuError> {
        let mut clip: Vec<u32> = Vec::new();
        // A channel header is one vec4: key times' start, key count with the
        // interpolation in the top 4 bits, values' start, keys per second.
        for c in &binding.channels {
            debug_assert!(c.key_count < 1 << 28);
            clip.extend([
                c.time_start,
                c.key_count | c.interpolation << 28,
                c.value_start,
                c.inv_dt.to_bits(),
            ]);
        }
        let times_base = clip.len() as u32;
        clip.extend(binding.times.iter().map(|t| t.to_bits()));
        // Values are read as whole vec4: start them on a 16-byte boundary.
        clip.resize(clip.len().next_multiple_of(4), 0);
        let values_base = clip.len() as u32;
        clip.extend(binding.values.iter().flatten().copied());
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
        let range = ctx.max_storage_range();
        for (buffer, bytes) in [("anim_clip", clip_bytes), ("anim_poses", poses_bytes)] {
            if bytes.len() as u64 > range {
                return Err(GpuError::TooLarge {
                    buffer,
                    unit: "words",
                    nodes: bytes.len() / 4,
                    per_node: 4,
                    bytes: bytes.len() as u64,
                    limit: range,
                    max_nodes: range / 4,
                });
            }
        }
        let count = binding.slots.len() as u32;
        let records = Window::new(count, RECORD_BYTES, range);
        let lw = locals.window;
        let slot_of = |k: u32| binding.slots[k as usize].slot;
        let chunks = chunks(
            count,
            ALIGN,
            records.span(),
            |k| k,
            |k| k + 1,
            lw.span(),
            |k| Some(slot_of(k)),
        )
        .into_iter()
        .map(|c| {
            let records_base = records.base(c.start, c.end);
            Chunk {
                records_base,
                first: c.start - records_base,
                count: c.end - c.start,
                locals_base: c.keys.map_or(0, |(lo, hi)| lw.base(lo, hi)),
            }
        })
        .collect();
        let mut bufs = ctx.create_storage_buffers(&[
            ("anim_slots", records.buffer_bytes(), Some(slots_bytes)),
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
                first: 0,
                locals_base: 0,
            },
            records,
            locals: lw,
            chunks,
        };
        // Each object is stored in `a` as soon as it exists, so one `destroy`
        // cleans up after a failure (null handles are ignored).
        let made = (|| {
            // Bindings 4 and 5 are vec4 views of the clip and pose buffers
            // (the shader reads a key value or a rest pose part in one load).
            a.layout = ctx.create_windowed_layout(
                "sample",
                6,
                &[0, 3],
                std::mem::size_of::<Params>() as u32,
            )?;
            a.pipeline =
                ctx.create_compute_pipeline(&a.layout, spirv!("sample", "sample_locals"))?;
            let StorageSet { pool, set } = ctx.create_windowed_set(
                a.layout.set_layout,
                &[
                    Bound::Window(&a.slots, a.records),
                    Bound::Whole(&a.clip),
                    Bound::Whole(&a.poses),
                    Bound::Window(locals.buffer, lw),
                    Bound::Whole(&a.clip),
                    Bound::Whole(&a.poses),
                ],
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
        // SAFETY: handles owned by `self`; push constants match the layout;
        // the dynamic offsets are window starts. Chunks write disjoint slots,
        // so they need no barrier between them.
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.pipeline);
            for c in &self.chunks {
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::COMPUTE,
                    self.layout.layout,
                    0,
                    &[self.set],
                    &[
                        self.records.offset(c.records_base),
                        self.locals.offset(c.locals_base),
                    ],
                );
                let params = Params {
                    time,
                    count: c.count,
                    first: c.first,
                    locals_base: c.locals_base,
                    ..self.params
                };
                d.cmd_push_constants(
                    cmd,
                    self.layout.layout,
                    vk::ShaderStageFlags::COMPUTE,
                    0,
                    bytemuck::bytes_of(&params),
                );
                let [x, y, z] = dispatch_grid(ctx, c.count);
                d.cmd_dispatch(cmd, x, y, z);
            }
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

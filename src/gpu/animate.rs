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
use bytemuck::Zeroable;

use crate::bind::{AnimSlot, Binding};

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
/// records starting at `records_base`, all of the kind of
/// [`ENTRIES`]`[entry]`, writing locals through the window starting at
/// slot `locals_base`.
#[derive(Debug, Clone, Copy)]
struct Chunk {
    records_base: u32,
    first: u32,
    count: u32,
    locals_base: u32,
    entry: usize,
}

/// The sampler's entry points by (record paths, rotation packing code
/// without the compressed flag; 8 where the record has no rotation), each
/// compiled for its own (`shaders/sample.wgsl`).
#[allow(clippy::type_complexity)]
const ENTRIES: [((u32, u32), (&str, &[u8])); 19] = [
    ((1, 8), spirv!("sample", "sample_1")),
    ((4, 8), spirv!("sample", "sample_4")),
    ((5, 8), spirv!("sample", "sample_5")),
    ((2, 0), spirv!("sample", "sample_2_0")),
    ((2, 2), spirv!("sample", "sample_2_2")),
    ((2, 3), spirv!("sample", "sample_2_3")),
    ((2, 4), spirv!("sample", "sample_2_4")),
    ((3, 0), spirv!("sample", "sample_3_0")),
    ((3, 2), spirv!("sample", "sample_3_2")),
    ((3, 3), spirv!("sample", "sample_3_3")),
    ((3, 4), spirv!("sample", "sample_3_4")),
    ((6, 0), spirv!("sample", "sample_6_0")),
    ((6, 2), spirv!("sample", "sample_6_2")),
    ((6, 3), spirv!("sample", "sample_6_3")),
    ((6, 4), spirv!("sample", "sample_6_4")),
    ((7, 0), spirv!("sample", "sample_7_0")),
    ((7, 2), spirv!("sample", "sample_7_2")),
    ((7, 3), spirv!("sample", "sample_7_3")),
    ((7, 4), spirv!("sample", "sample_7_4")),
];

pub struct Animator {
    layout: ComputeLayout,
    /// Per entry of [`ENTRIES`], null where no record is of its kind.
    pipelines: [vk::Pipeline; ENTRIES.len()],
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

const RECORD_BYTES: u64 = std::mem::size_of::<AnimSlot>() as u64;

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

        // Records grouped by kind (their paths, and their rotation's
        // packing code), so each dispatch runs the entry point compiled for
        // its kind alone; each group starts on a window alignment (zero
        // records, never dispatched, pad the gaps).
        let kind = |a: &AnimSlot| {
            let rotation = a
                .channel(1)
                .map_or(8, |c| binding.channels[c as usize].interpolation & 7);
            ENTRIES
                .iter()
                .position(|(k, _)| *k == (a.channels & 7, rotation))
                .expect("an entry point for every record kind")
        };
        let kinds: Vec<usize> = binding.slots.iter().map(kind).collect();
        let mut grouped: Vec<AnimSlot> =
            Vec::with_capacity(binding.slots.len() + ENTRIES.len() * ALIGN as usize);
        let mut groups: Vec<(usize, usize, usize)> = Vec::new();
        for e in 0..ENTRIES.len() {
            let start = grouped.len().next_multiple_of(ALIGN as usize);
            let members = binding.slots.iter().zip(&kinds).filter(|(_, k)| **k == e);
            grouped.resize(start, AnimSlot::zeroed());
            grouped.extend(members.map(|(a, _)| *a));
            if grouped.len() > start {
                groups.push((e, start, grouped.len()));
            }
        }
        let slots_bytes: &[u8] = bytemuck::cast_slice(&grouped);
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
        let records = Window::new(grouped.len() as u32, RECORD_BYTES, range);
        let lw = locals.window;
        let mut split = Vec::new();
        for &(entry, start, end) in &groups {
            let at = |k: u32| start as u32 + k;
            for c in chunks(
                (end - start) as u32,
                ALIGN,
                records.span(),
                |k| k,
                |k| k + 1,
                lw.span(),
                |k| Some(grouped[at(k) as usize].slot),
            ) {
                let records_base = records.base(at(c.start), at(c.end));
                split.push(Chunk {
                    records_base,
                    first: at(c.start) - records_base,
                    count: c.end - c.start,
                    locals_base: c.keys.map_or(0, |(lo, hi)| lw.base(lo, hi)),
                    entry,
                });
            }
        }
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
            pipelines: [vk::Pipeline::null(); ENTRIES.len()],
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
            chunks: split,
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
            for &(e, _, _) in &groups {
                a.pipelines[e] = ctx.create_compute_pipeline(&a.layout, ENTRIES[e].1)?;
            }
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
            let mut bound = vk::Pipeline::null();
            for c in &self.chunks {
                let pipeline = self.pipelines[c.entry];
                if pipeline != bound {
                    d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline);
                    bound = pipeline;
                }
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
        for p in self.pipelines {
            ctx.destroy_pipeline(p);
        }
        ctx.destroy_compute_layout(self.layout);
        ctx.destroy_buffer(self.poses);
        ctx.destroy_buffer(self.clip);
        ctx.destroy_buffer(self.slots);
    }
}

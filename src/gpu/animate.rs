//! The GPU animation pass: uploads a [`Binding`] once (key data shared by
//! every placement) and, per frame, writes the local transform of every
//! animated slot into the propagation pass's `locals` buffer
//! (`shaders/sample.wgsl`). Only the frame time crosses from the CPU, and
//! for a locomotion grid its controls, recorded into the command buffer.

use ash::vk;

use super::{
    Buffer, Context, GpuError,
    pipeline::{Bound, ComputeLayout, StorageSet, dispatch_grid, spirv},
    propagate::Windowed,
    storage_window::{ALIGN, Window, chunks},
};
use bytemuck::Zeroable;

use std::sync::Arc;

use crate::bind::{AnimSlot, Binding, control::Control, mix::Controls};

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
    /// 1: write translation, rotation and scale for the blend pass.
    trs_out: u32,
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

/// One binding's sampler: its key data and dispatches.
struct Sampler {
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

impl Sampler {
    /// Uploads the binding, whose records write `locals` (the propagation
    /// pass's locals, or with `trs_out` a blended layer's poses).
    fn new(
        ctx: &Context,
        binding: &Binding,
        locals: Windowed,
        trs_out: bool,
    ) -> Result<Sampler, GpuError> {
        let (clip, times_base, values_base) = clip_words(binding);
        let mut poses: Vec<f32> = binding
            .rest
            .iter()
            .flat_map(|r| [r.t, r.q, r.s])
            .flatten()
            .collect();
        let placements_base = poses.len() as u32;
        poses.extend(binding.placements.iter().flatten());

        let (grouped, groups) = group_by_kind(binding);
        let slots_bytes: &[u8] = bytemuck::cast_slice(&grouped);
        let clip_bytes: &[u8] = bytemuck::cast_slice(&clip);
        let poses_bytes: &[u8] = bytemuck::cast_slice(&poses);
        let range = ctx.max_storage_range();
        for (buffer, bytes) in [("anim_clip", clip_bytes), ("anim_poses", poses_bytes)] {
            if bytes.len() as u64 > range {
                return Err(GpuError::too_large(
                    buffer,
                    "words",
                    bytes.len() as u64 / 4,
                    4,
                    range,
                ));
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

        let a = Sampler {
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
                trs_out: trs_out as u32,
            },
            records,
            locals: lw,
            chunks: split,
        };
        // Each object is stored in `a` as soon as it exists, so one `destroy`
        // cleans up after a failure (null handles are ignored).
        super::build(ctx, a, |a| {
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
        })
    }

    /// Records the upload of the placements' clocks (controlled ones,
    /// `(τ, 0, duration, wrap)` per placement).
    fn update_clocks(&self, ctx: &Context, cmd: vk::CommandBuffer, clocks: &[[f32; 4]]) {
        let offset = self.params.placements_base as u64 * 4;
        update(ctx, cmd, &self.poses, offset, bytemuck::cast_slice(clocks));
    }

    /// Records the sampling dispatch for global time `time` (seconds).
    fn record(&self, ctx: &Context, cmd: vk::CommandBuffer, time: f32) {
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

    fn destroy(self, ctx: &Context) {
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

/// The GPU animation pass of one [`Binding`]: its sampler, or for blended
/// layers ([`crate::bind::mix`]) each layer's sampler writing its poses,
/// then the blend pass ([`MixPass`]) writing the locals.
pub struct Animator {
    sampler: Option<Sampler>,
    mix: Option<MixPass>,
    root_motion: Option<SlotPass>,
    /// Blended layers' roots, whose records are given frame by frame.
    root_blend: Option<Arc<crate::bind::root_motion::blended::Blended>>,
    travel: Option<SlotPass>,
    /// The controls that turn the travellers, frame by frame.
    travel_control: Option<Arc<Control>>,
    /// Planted feet's corrections, given frame by frame.
    foot_lock: Option<(SlotPass, Arc<crate::bind::foot_lock::FootLock>)>,
}

impl Animator {
    /// Uploads the binding; `locals` is the propagation pass's locals buffer.
    pub fn new(ctx: &Context, binding: &Binding, locals: Windowed) -> Result<Animator, GpuError> {
        let a = match &binding.mix {
            None => Animator {
                sampler: Some(Sampler::new(ctx, binding, locals, false)?),
                mix: None,
                root_motion: None,
                root_blend: None,
                travel: None,
                travel_control: None,
                foot_lock: None,
            },
            Some(m) => Animator {
                sampler: None,
                mix: Some(MixPass::new(ctx, binding, m, locals)?),
                root_motion: None,
                root_blend: None,
                travel: None,
                travel_control: None,
                foot_lock: None,
            },
        };
        super::build(ctx, a, |a| {
            if let Some(r) = &binding.root_motion {
                a.root_motion = Some(SlotPass::new(
                    ctx,
                    "root motion",
                    spirv!("travel", "root_motion"),
                    bytemuck::cast_slice(&r.gpu),
                    r.gpu.len() as u32,
                    locals,
                    true,
                )?);
                a.root_blend = r.blended.clone();
            }
            if let Some(t) = &binding.travel {
                let c = &t.control;
                let first = c.gpu_travellers(&c.frame(0.0));
                a.travel = Some(SlotPass::new(
                    ctx,
                    "travellers",
                    spirv!("travel", "travel"),
                    bytemuck::cast_slice(&first),
                    first.len() as u32,
                    locals,
                    false,
                )?);
                a.travel_control = Some(c.clone());
            }
            if let Some(fl) = &binding.foot_lock {
                let first = fl.identity();
                let pass = SlotPass::new(
                    ctx,
                    "foot lock",
                    spirv!("travel", "foot_lock"),
                    bytemuck::cast_slice(&first.records),
                    first.records.len() as u32,
                    locals,
                    true,
                )?;
                a.foot_lock = Some((pass, fl.clone()));
            }
            Ok(())
        })
    }

    /// Records the animation pass for global time `time` (seconds): with
    /// controls, first their frame's uploads (in the command buffer, so
    /// frames in flight each keep their own), then the passes.
    pub fn record(&self, ctx: &Context, cmd: vk::CommandBuffer, time: f32) {
        let controlled = self.travel_control.is_some()
            || self.foot_lock.is_some()
            || self.root_blend.is_some()
            || self.mix.as_ref().is_some_and(|m| m.controls.is_some());
        if controlled {
            // The last frame's reads of these buffers before the writes.
            barrier(
                ctx,
                cmd,
                (
                    vk::PipelineStageFlags::COMPUTE_SHADER,
                    vk::AccessFlags::empty(),
                ),
                (vk::PipelineStageFlags::TRANSFER, vk::AccessFlags::empty()),
            );
            if let Some(m) = &self.mix {
                m.upload(ctx, cmd, time);
            }
            if let (Some(b), Some(r)) = (&self.root_blend, &self.root_motion) {
                update(
                    ctx,
                    cmd,
                    &r.buffer,
                    0,
                    bytemuck::cast_slice(&b.records(time)),
                );
            }
            if let (Some(c), Some(t)) = (&self.travel_control, &self.travel) {
                let g = c.gpu_travellers(&c.frame(time));
                update(ctx, cmd, &t.buffer, 0, bytemuck::cast_slice(&g));
            }
            if let Some((pass, fl)) = &self.foot_lock {
                let f = fl.frame(time);
                update(ctx, cmd, &pass.buffer, 0, bytemuck::cast_slice(&f.records));
            }
            barrier(
                ctx,
                cmd,
                (
                    vk::PipelineStageFlags::TRANSFER,
                    vk::AccessFlags::TRANSFER_WRITE,
                ),
                (
                    vk::PipelineStageFlags::COMPUTE_SHADER,
                    vk::AccessFlags::SHADER_READ,
                ),
            );
        }
        if let Some(s) = &self.sampler {
            s.record(ctx, cmd, time);
        }
        if let Some(m) = &self.mix {
            m.record(ctx, cmd, time);
        }
        if let Some(r) = &self.root_motion {
            r.record(ctx, cmd, time);
        }
        if let Some(t) = &self.travel {
            // Controlled travellers carry their turn: the pass's phase is
            // time 1 × the record's fraction.
            let t_pass = if self.travel_control.is_some() {
                1.0
            } else {
                time
            };
            t.record(ctx, cmd, t_pass);
        }
        if let Some((pass, _)) = &self.foot_lock {
            pass.record(ctx, cmd, time);
        }
    }

    pub fn destroy(self, ctx: &Context) {
        if let Some(s) = self.sampler {
            s.destroy(ctx);
        }
        if let Some(m) = self.mix {
            m.destroy(ctx);
        }
        if let Some(r) = self.root_motion {
            r.destroy(ctx);
        }
        if let Some(t) = self.travel {
            t.destroy(ctx);
        }
        if let Some((pass, _)) = self.foot_lock {
            pass.destroy(ctx);
        }
    }
}

/// The clip buffer's words: one vec4 header per channel (key times'
/// start, key count with the interpolation in the top 4 bits, values'
/// start, keys per second), the key times, then the values from a 16-byte
/// boundary; and where the times and values start.
fn clip_words(binding: &Binding) -> (Vec<u32>, u32, u32) {
    let mut clip: Vec<u32> = Vec::new();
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
    (clip, times_base, values_base)
}

/// The records grouped by kind (their paths, and their rotation's packing
/// code), so each dispatch runs the entry point compiled for its kind
/// alone; each group starts on a window alignment (zero records, never
/// dispatched, pad the gaps). With `(entry point, start, end)` per group.
fn group_by_kind(binding: &Binding) -> (Vec<AnimSlot>, Vec<(usize, usize, usize)>) {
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
    (grouped, groups)
}

super::guard::destroy_by_method!(Sampler, Animator, SlotPass, MixPass);

/// Push constants of `travel` and `root_motion` (`shaders/travel.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct TravelParams {
    time: f32,
    count: u32,
}

/// A pass over some slots' locals after the sampling and the blend
/// (`shaders/travel.wgsl`): travelling placements (writing their slots'
/// locals: no barrier, those slots are not animated) or root motion
/// (rewriting the roots' sampled locals: a barrier first).
struct SlotPass {
    buffer: Buffer,
    layout: ComputeLayout,
    pipeline: vk::Pipeline,
    set: StorageSet,
    count: u32,
    barrier: bool,
}

impl SlotPass {
    fn new(
        ctx: &Context,
        what: &'static str,
        code: (&str, &[u8]),
        bytes: &[u8],
        count: u32,
        locals: Windowed,
        barrier: bool,
    ) -> Result<SlotPass, GpuError> {
        let range = ctx.max_storage_range();
        locals.window.require_whole(
            "locals (of a travelling or root-motion scene)",
            "nodes",
            range,
        )?;
        if bytes.len() as u64 > range {
            let per = (bytes.len() / count.max(1) as usize) as u64;
            return Err(GpuError::TooLarge {
                buffer: what,
                unit: "placements",
                nodes: count as usize,
                per_node: per,
                bytes: bytes.len() as u64,
                limit: range,
                max_nodes: range / per.max(1),
            });
        }
        let mut buffers =
            ctx.create_storage_buffers(&[(what, bytes.len().max(16) as u64, Some(bytes))])?;
        let p = SlotPass {
            buffer: buffers.remove(0),
            layout: ComputeLayout::null(),
            pipeline: vk::Pipeline::null(),
            set: StorageSet::null(),
            count,
            barrier,
        };
        super::build(ctx, p, |p| {
            p.layout =
                ctx.create_compute_layout("travel", 2, std::mem::size_of::<TravelParams>() as u32)?;
            p.pipeline = ctx.create_compute_pipeline(&p.layout, code)?;
            p.set = ctx.create_windowed_set(
                p.layout.set_layout,
                &[Bound::Whole(&p.buffer), Bound::Whole(locals.buffer)],
            )?;
            Ok(())
        })
    }

    fn record(&self, ctx: &Context, cmd: vk::CommandBuffer, time: f32) {
        let params = TravelParams {
            time,
            count: self.count,
        };
        // A pass that rewrites sampled locals waits for the sampler's
        // writes; the travellers' slots are not animated, so their writes
        // race no other pass's. The propagation pass's barrier orders both
        // before its reads.
        if self.barrier && self.count > 0 {
            compute_barrier(ctx, cmd);
        }
        dispatch(
            ctx,
            cmd,
            (self.pipeline, &self.layout, &self.set),
            bytemuck::bytes_of(&params),
            self.count,
        );
    }

    fn destroy(self, ctx: &Context) {
        ctx.destroy_storage_set(self.set);
        ctx.destroy_pipeline(self.pipeline);
        ctx.destroy_compute_layout(self.layout);
        ctx.destroy_buffer(self.buffer);
    }
}

/// Push constants of `mix_layers` (`shaders/mix.wgsl`), in WGSL order.
#[repr(C)]
#[derive(Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct MixParams {
    count: u32,
    layers: u32,
    mode: u32,
    additive: u32,
    union_count: u32,
    pad: [u32; 3],
    weights: [f32; 8],
}

/// The blend's entry points, by layer count (1-8) and whether a layer is
/// additive: `MIX_ENTRIES[2 * (layers - 1) + additive]`.
#[allow(clippy::type_complexity)]
const MIX_ENTRIES: [(&str, &[u8]); 16] = [
    spirv!("mix", "mix_1"),
    spirv!("mix", "mix_1_add"),
    spirv!("mix", "mix_2"),
    spirv!("mix", "mix_2_add"),
    spirv!("mix", "mix_3"),
    spirv!("mix", "mix_3_add"),
    spirv!("mix", "mix_4"),
    spirv!("mix", "mix_4_add"),
    spirv!("mix", "mix_5"),
    spirv!("mix", "mix_5_add"),
    spirv!("mix", "mix_6"),
    spirv!("mix", "mix_6_add"),
    spirv!("mix", "mix_7"),
    spirv!("mix", "mix_7_add"),
    spirv!("mix", "mix_8"),
    spirv!("mix", "mix_8_add"),
];

/// Blended layers on the GPU: per layer a sampler writing its poses into
/// a buffer of its own, then one invocation per animated slot blending
/// them into the locals (`shaders/mix.wgsl`). Every buffer is one storage
/// binding.
struct MixPass {
    samplers: Vec<Sampler>,
    /// Per layer its poses; then the union records, rest poses, reference
    /// poses, joint-weight groups.
    buffers: Vec<Buffer>,
    layout: ComputeLayout,
    pipeline: vk::Pipeline,
    set: StorageSet,
    params: MixParams,
    /// Per layer: its weight and clock.
    layers: Vec<(crate::anim::blend::Weight, crate::anim::blend::Clock)>,
    /// Per-placement clip times and weights, uploaded each frame.
    controls: Option<Controls>,
}

impl MixPass {
    fn new(
        ctx: &Context,
        top: &Binding,
        mix: &crate::bind::mix::Mix,
        locals: Windowed,
    ) -> Result<MixPass, GpuError> {
        let n = top.slots.len();
        let range = ctx.max_storage_range();
        locals
            .window
            .require_whole("locals (of a blended scene)", "animated slots", range)?;
        let window = Window::new(n as u32, 48, range);
        window.require_whole("blended layer poses", "animated slots", range)?;
        let pose_bytes = window.buffer_bytes();
        let records: Vec<[u32; 4]> = top
            .slots
            .iter()
            .zip(mix.masks.iter().zip(&mix.group_of))
            .map(|(a, (&m, &g))| [a.slot, a.rest, m, g])
            .collect();
        let rest: Vec<f32> = top
            .rest
            .iter()
            .flat_map(|r| [r.t, r.q, r.s])
            .flatten()
            .collect();
        let refs: Vec<f32> = mix
            .refs
            .iter()
            .flat_map(|r| [r.t, r.q, r.s])
            .flatten()
            .collect();
        let groups: Vec<f32> = mix.groups.iter().flatten().copied().collect();
        let bytes = |b: &[u8]| b.len().max(16) as u64;
        let (records, rest, refs, groups) = (
            bytemuck::cast_slice::<[u32; 4], u8>(&records),
            bytemuck::cast_slice::<f32, u8>(&rest),
            bytemuck::cast_slice::<f32, u8>(&refs),
            bytemuck::cast_slice::<f32, u8>(&groups),
        );
        let mut specs: Vec<(&str, u64, Option<&[u8]>)> =
            vec![("mix layer poses", pose_bytes, None); mix.layers.len()];
        specs.extend([
            ("mix_slots", bytes(records), Some(records)),
            ("mix rest", bytes(rest), Some(rest)),
            ("mix refs", bytes(refs), Some(refs)),
            ("mix joint weights", bytes(groups), Some(groups)),
        ]);
        let buffers = ctx.create_storage_buffers(&specs)?;
        let mut additive = 0u32;
        for l in 0..mix.layers.len() {
            if mix.is_additive(l) {
                additive |= 1 << l;
            }
        }
        let m = MixPass {
            samplers: Vec::new(),
            buffers,
            layout: ComputeLayout::null(),
            pipeline: vk::Pipeline::null(),
            set: StorageSet::null(),
            params: MixParams {
                count: n as u32,
                layers: mix.layers.len() as u32,
                mode: mix.mode.code(),
                additive,
                union_count: n as u32,
                ..Default::default()
            },
            layers: mix
                .layers
                .iter()
                .map(|l| (l.spec.weight, l.spec.clock))
                .collect(),
            controls: mix.controls(),
        };
        // Each object is stored in `m` as soon as it exists, so one
        // `destroy` cleans up after a failure (null handles are ignored).
        super::build(ctx, m, |m| {
            for (l, layer) in mix.layers.iter().enumerate() {
                let poses = Windowed {
                    buffer: &m.buffers[l],
                    window,
                };
                let s = Sampler::new(ctx, &layer.binding, poses, true)?;
                m.samplers.push(s);
            }
            m.layout =
                ctx.create_compute_layout("mix", 13, std::mem::size_of::<MixParams>() as u32)?;
            let k = mix.layers.len();
            let entry = MIX_ENTRIES[2 * (k - 1) + (m.params.additive != 0) as usize];
            m.pipeline = ctx.create_compute_pipeline(&m.layout, entry)?;
            let mut bound: Vec<Bound> = vec![
                Bound::Whole(&m.buffers[k]),
                Bound::Whole(&m.buffers[k + 1]),
                Bound::Whole(&m.buffers[k + 2]),
                Bound::Whole(locals.buffer),
            ];
            // Layers past the last are never read: bound to the first's.
            bound.extend((0..8).map(|l| Bound::Whole(&m.buffers[l.min(k - 1)])));
            bound.push(Bound::Whole(&m.buffers[k + 3]));
            m.set = ctx.create_windowed_set(m.layout.set_layout, &bound)?;
            Ok(())
        })
    }

    /// Records the upload of the controls' frame at `time`: every
    /// layer's placement clocks and the weight groups.
    fn upload(&self, ctx: &Context, cmd: vk::CommandBuffer, time: f32) {
        let Some(c) = &self.controls else {
            return;
        };
        for (l, s) in self.samplers.iter().enumerate() {
            s.update_clocks(ctx, cmd, &c.placement_clocks(l, time));
        }
        let groups = &self.buffers[self.samplers.len() + 3];
        update(
            ctx,
            cmd,
            groups,
            0,
            bytemuck::cast_slice(&c.group_values(time)),
        );
    }

    fn record(&self, ctx: &Context, cmd: vk::CommandBuffer, time: f32) {
        for (s, (_, clock)) in self.samplers.iter().zip(&self.layers) {
            s.record(ctx, cmd, clock.at(time as f64) as f32);
        }
        let mut params = self.params;
        for (l, (w, _)) in self.layers.iter().enumerate() {
            params.weights[l] = w.at(time as f64) as f32;
        }
        // The layers' pose writes before the blend's reads.
        compute_barrier(ctx, cmd);
        dispatch(
            ctx,
            cmd,
            (self.pipeline, &self.layout, &self.set),
            bytemuck::bytes_of(&params),
            params.count,
        );
    }

    fn destroy(self, ctx: &Context) {
        ctx.destroy_storage_set(self.set);
        ctx.destroy_pipeline(self.pipeline);
        ctx.destroy_compute_layout(self.layout);
        for s in self.samplers {
            s.destroy(ctx);
        }
        for b in self.buffers.into_iter().rev() {
            ctx.destroy_buffer(b);
        }
    }
}

/// Records `bytes` written into `buffer` at `offset` (both multiples of
/// 4), by `vkCmdUpdateBuffer` in pieces of at most 65,536 bytes.
fn update(ctx: &Context, cmd: vk::CommandBuffer, buffer: &Buffer, offset: u64, bytes: &[u8]) {
    debug_assert!(offset.is_multiple_of(4) && bytes.len().is_multiple_of(4));
    debug_assert!(offset + bytes.len() as u64 <= buffer.size);
    for (i, piece) in bytes.chunks(65536).enumerate() {
        // SAFETY: a live buffer with TRANSFER_DST usage, in range, outside
        // a render pass; sizes and offsets are multiples of 4.
        unsafe {
            ctx.device
                .cmd_update_buffer(cmd, buffer.raw, offset + i as u64 * 65536, piece)
        };
    }
}

/// A pipeline barrier from `(stage, access)` to `(stage, access)`.
fn barrier(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    src: (vk::PipelineStageFlags, vk::AccessFlags),
    dst: (vk::PipelineStageFlags, vk::AccessFlags),
) {
    super::pipeline::memory_barrier(&ctx.device, cmd, src, dst);
}

/// Orders earlier compute writes before later compute reads and writes.
fn compute_barrier(ctx: &Context, cmd: vk::CommandBuffer) {
    let compute = vk::PipelineStageFlags::COMPUTE_SHADER;
    barrier(
        ctx,
        cmd,
        (compute, vk::AccessFlags::SHADER_WRITE),
        (
            compute,
            vk::AccessFlags::SHADER_READ | vk::AccessFlags::SHADER_WRITE,
        ),
    );
}

/// Binds `pipeline` with its one set, pushes `params` and dispatches
/// `count` invocations (none when 0).
fn dispatch(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    (pipeline, layout, set): (vk::Pipeline, &ComputeLayout, &StorageSet),
    params: &[u8],
    count: u32,
) {
    if count == 0 {
        return;
    }
    let d = &ctx.device;
    // SAFETY: the caller's handles are alive and match; `params` is the
    // layout's push-constant block.
    unsafe {
        d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, pipeline);
        d.cmd_bind_descriptor_sets(
            cmd,
            vk::PipelineBindPoint::COMPUTE,
            layout.layout,
            0,
            &[set.set],
            &[],
        );
        d.cmd_push_constants(cmd, layout.layout, vk::ShaderStageFlags::COMPUTE, 0, params);
        let [x, y, z] = dispatch_grid(ctx, count);
        d.cmd_dispatch(cmd, x, y, z);
    }
}

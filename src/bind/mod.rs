//! Binding one clip to a flattened scene: which slots are animated, by which
//! channels, at which placement's time, packed the way the GPU sampler
//! (`shaders/sample.wgsl`) reads it; and the CPU samplers that produce the
//! same local transforms in f64 (the reference) and f32 (the GPU's formula).
//!
//! Key data is stored once per clip, however many placements play it; each
//! animated slot is a 16-byte record (slot, placement, rest pose, its
//! channels), one vec4 load on the GPU. A node's channels in one clip are
//! adjacent in the channel table (translation, rotation, scale), so the
//! record holds the first and a mask. Evenly spaced keys are looked up in
//! `O(1)` ([`sample::uniform_rate`]); a channel whose keys all hold one value is
//! stored as that single key. Static slots keep their rest transform.

use std::{collections::HashMap, sync::Arc};

use bytemuck::{Pod, Zeroable};
use glam::{DAffine3, DQuat, DVec3, DVec4, Quat, Vec3, Vec4};
use rayon::prelude::*;

mod batch;
pub mod control;
pub mod foot_lock;
pub mod locomotion;
pub mod mix;
pub mod morph;
mod pack;
pub mod root_motion;
pub mod stride;
pub mod travel;
pub use batch::Lanes;
pub use pack::{Keys, Packed, code};

use crate::{
    anim::{Clip, Path, TimeMap, Wrap, sample, wrap_time},
    flat::{Flat, NOT_A_CELL},
    math::Affine32,
    scene::{Local, Scene, SceneError},
};

/// One animated slot, as the GPU reads it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct AnimSlot {
    pub slot: u32,
    pub placement: u32,
    /// Index into [`Binding::rest`].
    pub rest: u32,
    /// `first << 3 | mask`: the slot's channels are `first ..` in
    /// [`Binding::channels`], one per bit of `mask` (1 translation, 2
    /// rotation, 4 scale) in that order.
    pub channels: u32,
}

impl AnimSlot {
    /// The channel animating path `p` (0 translation, 1 rotation, 2 scale).
    pub fn channel(&self, p: usize) -> Option<u32> {
        let mask = self.channels & 7;
        (mask & (1 << p) != 0).then(|| (self.channels >> 3) + (mask & ((1 << p) - 1)).count_ones())
    }

    /// `(path, channel)` for each animated path.
    pub fn paths(&self) -> impl Iterator<Item = (usize, u32)> + '_ {
        (0..3).filter_map(|p| self.channel(p).map(|c| (p, c)))
    }
}

/// One channel's place in the packed key arrays.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuChannel {
    pub time_start: u32,
    pub key_count: u32,
    pub value_start: u32,
    /// How the keys are packed: one of [`code`].
    pub interpolation: u32,
    /// Keys per second where they are evenly spaced ([`sample::uniform_rate`]),
    /// else 0 (binary search).
    pub inv_dt: f32,
}

/// A rest pose: translation, rotation quaternion, scale (w unused).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuTrs {
    pub t: [f32; 4],
    pub q: [f32; 4],
    pub s: [f32; 4],
}

/// How a binding stores its key values.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct KeySummary {
    /// `full` or `compressed`.
    pub keys: &'static str,
    pub channels: usize,
    /// Channels stored compressed.
    pub compressed: usize,
    /// Keys over all channels, and the bytes their values take, as stored
    /// and as they would be uncompressed.
    pub key_count: usize,
    pub bytes: usize,
    pub full_bytes: usize,
    /// Largest [`Binding::key_error`] of a rotation channel (radians) and of
    /// a translation channel.
    pub rotation_error: f64,
    pub translation_error: f64,
}

impl KeySummary {
    fn add(&mut self, ch: &crate::anim::Channel, p: &Packed, keys: Keys) {
        self.channels += 1;
        self.key_count += p.key_count;
        self.bytes += p.values.len() * 16;
        self.full_bytes += match keys {
            Keys::Full => p.values.len() * 16,
            Keys::Compressed => pack::pack(ch, Keys::Full).values.len() * 16,
        };
        if p.code & code::COMPRESSED != 0 {
            self.compressed += 1;
            let e = match ch.path {
                Path::Rotation => &mut self.rotation_error,
                _ => &mut self.translation_error,
            };
            *e = e.max(p.key_error);
        }
    }

    /// Bytes a key, as stored and uncompressed.
    pub fn bytes_per_key(&self) -> (f64, f64) {
        let n = self.key_count.max(1) as f64;
        (self.bytes as f64 / n, self.full_bytes as f64 / n)
    }
}

/// Clips bound to a flattened scene: the default clip, and every clip a
/// placement chooses for itself (`Node::clip`, `Grid::clips`).
#[derive(Debug, Clone)]
pub struct Binding {
    /// The default clip (index into `Scene::clips`): placements that choose
    /// none play it.
    pub clip: usize,
    /// The default clip's duration and wrap.
    pub duration: f64,
    pub wrap: Wrap,
    /// Every clip bound (scene indices), the default first.
    pub clips: Vec<usize>,
    /// Animated slots, in slot order.
    pub slots: Vec<AnimSlot>,
    pub channels: Vec<GpuChannel>,
    pub times: Vec<f32>,
    /// Key values as raw words, four to a vec4 ([`pack`]).
    pub values: Vec<[u32; 4]>,
    /// Per entry of `channels`: the largest error compressing its keys adds
    /// anywhere (radians for rotations, else a distance); 0 uncompressed.
    pub key_error: Vec<f64>,
    /// How the key values are stored, and what compression cost.
    pub keys: KeySummary,
    pub rest: Vec<GpuTrs>,
    /// f64 rest pose per entry of `rest`.
    rest64: Vec<(DVec3, DQuat, DVec3)>,
    /// Per entry of `channels`: (scene clip, channel within the clip).
    sources: Vec<(u32, u32)>,
    /// Per placement, f32: clock offset, clock speed, its clip's duration
    /// and wrap code (as a float), as the GPU reads them.
    pub placements: Vec<[f32; 4]>,
    /// Per placement: the clip it plays, its duration and wrap (f64 side).
    placement_clip: Vec<(u32, f64, Wrap)>,
    /// The records in the CPU sampler's batch order.
    batches: batch::Batches,
    /// Blended layers ([`mix`]): then `slots` are the union of the layers'
    /// animated slots, and the layers hold the keys.
    pub mix: Option<Box<mix::Mix>>,
    /// Placements that travel ([`travel`]): their slots' locals, written
    /// after the sampling and the blend.
    pub travel: Option<Box<travel::Travel>>,
    /// Roots that move on loop after loop ([`root_motion`]), one clip a
    /// placement (not with `mix`).
    pub root_motion: Option<Box<root_motion::RootMotion>>,
    /// A locomotion grid's planted feet held in place ([`foot_lock`]):
    /// corrections of its hips' and knees' locals, applied last.
    pub foot_lock: Option<Arc<foot_lock::FootLock>>,
    /// The placements' clip-time maps where they are not the flattened
    /// scene's (a locomotion layer's).
    maps: Option<Vec<TimeMap>>,
}

impl Binding {
    /// Binds `scene.clips[clip]` as the default clip, and the clips that
    /// placements choose, to `flat`. `wrap` overrides every clip's own wrap
    /// mode. A channel that targets a node given as a matrix is an error;
    /// two channels on the same node and path keep the later one, with a
    /// warning. Keys are stored as authored ([`Keys::Full`]).
    pub fn new(
        scene: &Scene,
        flat: &Flat,
        clip: usize,
        wrap: Option<Wrap>,
    ) -> Result<(Binding, Vec<String>), SceneError> {
        Self::with_keys(scene, flat, clip, wrap, Keys::Full)
    }

    /// [`Binding::new`], with the key values stored as `keys` says.
    pub fn with_keys(
        scene: &Scene,
        flat: &Flat,
        clip: usize,
        wrap: Option<Wrap>,
        keys: Keys,
    ) -> Result<(Binding, Vec<String>), SceneError> {
        Self::bind(scene, flat, clip, wrap, keys, false, None)
    }

    /// With `every_placement`, every placement plays `clip`, whatever it
    /// chooses for itself (a blended layer); `maps` replaces the
    /// placements' clip-time maps.
    fn bind(
        scene: &Scene,
        flat: &Flat,
        clip: usize,
        wrap: Option<Wrap>,
        keys: Keys,
        every_placement: bool,
        maps: Option<&[TimeMap]>,
    ) -> Result<(Binding, Vec<String>), SceneError> {
        let mut warnings = Vec::new();
        let mut clips = vec![clip];
        let mut placement_clip = Vec::with_capacity(flat.placement_clip.len());
        for (p, c) in flat.placement_clip.iter().enumerate() {
            let c = c.filter(|_| !every_placement).map_or(clip, |c| c as usize);
            let Some(sc) = scene.clips.get(c) else {
                return Err(SceneError::Scene {
                    file: scene.file.clone(),
                    problem: format!(
                        "placement {p} plays clip {c}, but the scene has {} clips",
                        scene.clips.len()
                    ),
                });
            };
            if !clips.contains(&c) {
                clips.push(c);
            }
            placement_clip.push((c as u32, sc.duration, wrap.unwrap_or(sc.wrap)));
        }
        let (order, by_node) = channels_by_node(scene, &clips, &mut warnings)?;
        // Pack each node's channels adjacently: `packed` is the record's
        // `first << 3 | mask`.
        let mut packed: HashMap<(u32, u32), u32> = HashMap::new();
        let (mut channels, mut times, mut values) = (Vec::new(), Vec::new(), Vec::new());
        let mut key_error = Vec::new();
        let mut summary = KeySummary {
            keys: match keys {
                Keys::Full => "full",
                Keys::Compressed => "compressed",
            },
            ..Default::default()
        };
        let mut sources = Vec::new();
        for key in &order {
            let first = channels.len() as u32;
            let mut mask = 0;
            for (p, ci) in by_node[key].iter().enumerate() {
                let Some(ci) = *ci else { continue };
                let ch = &scene.clips[key.0 as usize].channels[ci as usize];
                mask |= 1 << p;
                sources.push((key.0, ci));
                let time_start = times.len() as u32;
                let value_start = values.len() as u32;
                let p = pack::pack(ch, keys);
                summary.add(ch, &p, keys);
                // One key where the channel holds one value: the lookup and
                // the interpolation vanish.
                times.extend(ch.times[..p.key_count].iter().map(|&t| t as f32));
                values.extend(p.values);
                key_error.push(p.key_error);
                channels.push(GpuChannel {
                    time_start,
                    key_count: p.key_count as u32,
                    value_start,
                    interpolation: p.code,
                    inv_dt: sample::uniform_rate(&times[time_start as usize..]),
                });
            }
            if first >= 1 << 29 {
                return Err(SceneError::Scene {
                    file: scene.file.clone(),
                    problem: format!("more than {} animation channels", 1u32 << 29),
                });
            }
            packed.insert(*key, first << 3 | mask);
        }
        let mut rest_index: HashMap<u32, u32> = HashMap::new();
        let (mut rest, mut rest64) = (Vec::new(), Vec::new());
        let mut slots = Vec::new();
        for (slot, src) in flat.source.iter().enumerate() {
            if src.cell != NOT_A_CELL {
                continue;
            }
            let c = placement_clip[src.placement as usize].0;
            let Some(&channels) = packed.get(&(c, src.node)) else {
                continue;
            };
            let r = *rest_index.entry(src.node).or_insert_with(|| {
                let Local::Trs {
                    translation,
                    rotation,
                    scale,
                } = scene.nodes[src.node as usize].local
                else {
                    unreachable!("matrix nodes were refused above")
                };
                rest.push(GpuTrs {
                    t: translation.as_vec3().extend(0.0).to_array(),
                    q: rotation.as_quat().to_array(),
                    s: scale.as_vec3().extend(0.0).to_array(),
                });
                rest64.push((translation, rotation, scale));
                (rest.len() - 1) as u32
            });
            slots.push(AnimSlot {
                slot: slot as u32,
                placement: src.placement,
                rest: r,
                channels,
            });
        }
        let placements = maps
            .unwrap_or(&flat.placement_time)
            .iter()
            .zip(&placement_clip)
            .map(|(m, &(_, d, w))| [m.offset as f32, m.speed as f32, d as f32, w.code() as f32])
            .collect();
        let c = &scene.clips[clip];
        let batches = batch::Batches::new(&slots, &channels);
        Ok((
            Binding {
                clip,
                duration: c.duration,
                wrap: wrap.unwrap_or(c.wrap),
                clips,
                slots,
                channels,
                times,
                values,
                key_error,
                keys: summary,
                rest,
                rest64,
                sources,
                placements,
                placement_clip,
                batches,
                mix: None,
                travel: None,
                root_motion: None,
                foot_lock: None,
                maps: maps.map(<[TimeMap]>::to_vec),
            },
            warnings,
        ))
    }

    /// Placement `p`'s clip time at global time `t`: in f64, in f32 as the
    /// GPU forms it from [`placements`](Self::placements), and a bound on
    /// the f32 one's error before the wrap.
    pub fn placement_clock(&self, flat: &Flat, p: u32, t: f64) -> (f64, f32, f64) {
        const U: f64 = 1.0 / (1u64 << 24) as f64;
        let m = self.maps.as_deref().unwrap_or(&flat.placement_time)[p as usize];
        let (_, duration, wrap) = self.placement_clip[p as usize];
        let t32 = self.placement_clock_f32(p, t as f32);
        let err = 4.0 * U * (m.offset.abs() + (m.speed * t).abs() + duration)
            + m.speed.abs() * U * t.abs();
        (wrap_time(m.apply(t), duration, wrap), t32, err)
    }

    /// Placement `p`'s f32 clock as the GPU reads it (offset, speed,
    /// duration, _) and its clip's wrap.
    pub fn placement_clock_record(&self, p: u32) -> ([f32; 4], Wrap) {
        (
            self.placements[p as usize],
            self.placement_clip[p as usize].2,
        )
    }

    /// Placement `p`'s clip time at `t` in f32, as the GPU forms it.
    pub fn placement_clock_f32(&self, p: u32, t: f32) -> f32 {
        let [offset, speed, duration, _] = self.placements[p as usize];
        wrap_f32(
            offset + speed * t,
            duration,
            self.placement_clip[p as usize].2,
        )
    }

    /// Whether placements' clocks change per frame (blended layers,
    /// locomotion, travel), so that no single clip clock drives them.
    pub fn clocks_vary(&self) -> bool {
        self.mix.is_some() || self.travel.is_some() || self.maps.is_some()
    }

    /// The clip placement `p` plays (index into `Scene::clips`).
    pub fn clip_of(&self, placement: u32) -> usize {
        self.placement_clip[placement as usize].0 as usize
    }

    /// Reference locals at global time `t`: the rest locals with every
    /// animated slot resampled in f64.
    /// `clips` is the scene's clip list.
    pub fn locals_f64(&self, clips: &[Clip], flat: &Flat, t: f64) -> Vec<DAffine3> {
        let mut local = match &self.mix {
            Some(m) => {
                let mut local = m.locals_f64(self, clips, flat, t);
                if let Some(rm) = &self.root_motion {
                    for (i, g) in rm.gpu.iter().enumerate() {
                        let s = g.head[0] as usize;
                        local[s] = rm.apply_f64(i, self, flat, t, local[s]);
                    }
                }
                local
            }
            None => {
                let mut local = flat.local.clone();
                let sampled: Vec<(usize, DAffine3)> = self
                    .slots
                    .par_iter()
                    .with_min_len(1024)
                    .map(|a| (a.slot as usize, self.local_f64(clips, flat, a, t)))
                    .collect();
                for (slot, l) in sampled {
                    local[slot] = l;
                }
                local
            }
        };
        if let Some(tr) = &self.travel {
            let c = &tr.control;
            let f = c.frame(t as f32);
            for (i, cell) in c.cells.iter().enumerate() {
                local[cell.traveller.slot as usize] = c.local_f64(&f, i);
            }
        }
        if let Some(fl) = &self.foot_lock {
            fl.apply_f64(&mut local, t);
        }
        local
    }

    /// The f64 local of `slot` at global time `t` where this binding moves
    /// it (an animated or travelling slot); `None` elsewhere.
    pub fn slot_local_f64(
        &self,
        clips: &[Clip],
        flat: &Flat,
        slot: usize,
        t: f64,
    ) -> Option<DAffine3> {
        if let Some(tr) = &self.travel
            && let Some(i) = tr.at(slot)
        {
            return Some(tr.local_f64(i, t));
        }
        let local = self.local_f64(clips, flat, self.record(slot)?, t);
        Some(self.locked_f64(slot, t, local))
    }

    /// [`local_errors`](Self::local_errors) of one slot this binding moves.
    pub fn slot_local_error(
        &self,
        clips: &[Clip],
        flat: &Flat,
        slot: usize,
        t: f64,
    ) -> Option<LocalError> {
        if let Some(tr) = &self.travel
            && let Some(i) = tr.at(slot)
        {
            return Some(tr.error(i, t));
        }
        let a = self.record(slot)?;
        let err = self.local_error(clips, flat, a, t);
        Some(self.locked_error(clips, flat, a, t, err))
    }

    fn clip_time(&self, maps: &[TimeMap], a: &AnimSlot, t: f64) -> f64 {
        let maps = self.maps.as_deref().unwrap_or(maps);
        let (_, duration, wrap) = self.placement_clip[a.placement as usize];
        wrap_time(maps[a.placement as usize].apply(t), duration, wrap)
    }

    /// The scene channel behind entry `ci` of [`channels`](Self::channels).
    fn source<'c>(&self, clips: &'c [Clip], ci: u32) -> &'c crate::anim::Channel {
        let (c, k) = self.sources[ci as usize];
        &clips[c as usize].channels[k as usize]
    }

    fn sample_f64(
        &self,
        clips: &[Clip],
        maps: &[TimeMap],
        a: &AnimSlot,
        t: f64,
    ) -> (DVec3, DQuat, DVec3) {
        let tc = self.clip_time(maps, a, t);
        let (mut tr, mut q, mut s) = self.rest64[a.rest as usize];
        for (p, ci) in a.paths() {
            let v = sample::sample_f64(self.source(clips, ci), tc);
            match p {
                0 => tr = v.truncate(),
                1 => q = DQuat::from_vec4(v),
                _ => s = v.truncate(),
            }
        }
        (tr, q, s)
    }

    /// The GPU's locals on the CPU: f32 sampling of the packed data, the
    /// same operations as `shaders/sample.wgsl`, over the f32 rest locals.
    pub fn locals_f32(&self, rest_locals: &[Affine32], t: f32) -> Vec<Affine32> {
        let mut local = rest_locals.to_vec();
        self.sample_into(&mut local, t, true);
        local
    }

    /// Writes the f32 local of every animated slot into `locals` at global
    /// time `t` (the other slots keep what they hold, the rest locals): the
    /// GPU sampler's work on the CPU, several slots at a time in SIMD lanes
    /// ([`batch`], the widest the CPU has), on one thread or, with
    /// `parallel`, on rayon's, each thread writing its own range of slots.
    /// Allocates nothing.
    pub fn sample_into(&self, locals: &mut [Affine32], t: f32, parallel: bool) {
        self.sample_into_with(locals, t, parallel, Lanes::best());
    }

    /// [`Binding::sample_into`] with the lane width chosen; every width
    /// gives the same bits. Panics if this CPU lacks `lanes`
    /// ([`Lanes::available`]).
    pub fn sample_into_with(&self, locals: &mut [Affine32], t: f32, parallel: bool, lanes: Lanes) {
        match &self.mix {
            Some(m) => m.sample_into(self, locals, t, parallel),
            None => self.sample_slots(locals, t, parallel, lanes),
        }
        if let Some(rm) = &self.root_motion {
            for g in rm.records(t).iter() {
                let s = g.head[0] as usize;
                locals[s] = root_motion::RootMotion::apply_f32(g, t, &locals[s]);
            }
        }
        if let Some(tr) = &self.travel {
            let f = tr.control.frame(t);
            for g in tr.control.gpu_travellers(&f) {
                locals[g.head[0] as usize] = travel::Traveller::local_f32(&g, 1.0);
            }
        }
        if let Some(fl) = &self.foot_lock {
            fl.apply_f32(locals, t);
        }
    }

    fn sample_slots(&self, locals: &mut [Affine32], t: f32, parallel: bool, lanes: Lanes) {
        self.sample_batches(locals, &self.placements, t, parallel, lanes);
    }

    /// Samples every record into `out`, indexed by its `slot` (a blended
    /// layer's: its union entry), in SIMD lanes: `Affine32` locals, or the
    /// [`batch::Pose`]s a blend reads. Each placement's clock is read from
    /// `clocks` (this binding's own, or a layer's controlled clip times).
    pub(in crate::bind) fn sample_batches<O: batch::Output + Send>(
        &self,
        out: &mut [O],
        clocks: &[[f32; 4]],
        t: f32,
        parallel: bool,
        lanes: Lanes,
    ) {
        assert!(lanes.available(), "{lanes:?} sampling on a CPU without it");
        let chunk = |c| self.batches.sample(self, c, clocks, t, lanes);
        if parallel {
            out.par_chunks_mut(batch::CHUNK).enumerate().for_each(chunk);
        } else {
            out.chunks_mut(batch::CHUNK).enumerate().for_each(chunk);
        }
    }

    /// Clip time of slot `a` at global time `t`, in f32 as the GPU does it.
    fn clip_time_f32(&self, a: &AnimSlot, t: f32) -> f32 {
        self.placement_clock_f32(a.placement, t)
    }

    /// The f32 local of one animated slot at global time `t`, one channel at
    /// a time with libm's sines ([`pack::sample_packed`]): the reference
    /// the batched sampler of [`Binding::sample_into`] is tested against.
    pub fn sample_slot_f32(&self, a: &AnimSlot, t: f32) -> Affine32 {
        let (tr, q, s) = self.sample_trs_f32(a, t);
        trs_to_affine32(tr.truncate(), Quat::from_vec4(q), s.truncate())
    }

    /// [`sample_slot_f32`](Self::sample_slot_f32)'s translation, rotation
    /// and scale, before they are composed (the rest pose where no channel
    /// animates a path).
    pub fn sample_trs_f32(&self, a: &AnimSlot, t: f32) -> (Vec4, Vec4, Vec4) {
        let tc = self.clip_time_f32(a, t);
        let rest = &self.rest[a.rest as usize];
        let mut tr = Vec4::from_array(rest.t);
        let mut q = Vec4::from_array(rest.q);
        let mut s = Vec4::from_array(rest.s);
        for (p, ci) in a.paths() {
            let ch = &self.channels[ci as usize];
            let times =
                &self.times[ch.time_start as usize..(ch.time_start + ch.key_count) as usize];
            let values = &self.values[ch.value_start as usize..];
            let v = pack::sample_packed(times, ch.inv_dt, values, ch.interpolation, p == 1, tc);
            match p {
                0 => tr = v,
                1 => q = v,
                _ => s = v,
            }
        }
        (tr, q, s)
    }

    /// Per-slot bound on the error of the f32 sampled local, in slot order (see
    /// [`crate::compare`]): the f32 evaluation of the interpolant, and the
    /// f32 rounding of the clip time times the channel's rate of change.
    pub fn local_errors(&self, clips: &[Clip], flat: &Flat, t: f64) -> Vec<(usize, LocalError)> {
        let mut errors = match &self.mix {
            Some(m) => {
                let mut e = m.local_errors(self, clips, flat, t);
                if self.root_motion.is_some() {
                    // In slot order, as the union is.
                    for (e, a) in e.iter_mut().zip(&self.slots) {
                        if let Some(more) = self.root_error(clips, flat, a, t) {
                            e.1 += more;
                        }
                    }
                }
                e
            }
            None => self
                .slots
                .par_iter()
                .with_min_len(1024)
                .map(|a| (a.slot as usize, self.local_error(clips, flat, a, t)))
                .collect(),
        };
        if let Some(tr) = &self.travel {
            errors.extend(
                tr.control
                    .cells
                    .iter()
                    .enumerate()
                    .map(|(i, c)| (c.traveller.slot as usize, tr.error(i, t))),
            );
            // In slot order, as `compare::error_bounds` walks them.
            errors.sort_unstable_by_key(|e| e.0);
        }
        if self.foot_lock.is_some() {
            for (slot, e) in &mut errors {
                if let Some(a) = self.record(*slot) {
                    *e = self.locked_error(clips, flat, a, t, *e);
                }
            }
        }
        errors
    }

    /// The record animating `slot`, if it is animated.
    pub fn record(&self, slot: usize) -> Option<&AnimSlot> {
        let i = self.slots.partition_point(|a| (a.slot as usize) < slot);
        self.slots.get(i).filter(|a| a.slot as usize == slot)
    }

    /// The f64 reference local of animated record `a` at global time `t`.
    pub fn local_f64(&self, clips: &[Clip], flat: &Flat, a: &AnimSlot, t: f64) -> DAffine3 {
        let local = match &self.mix {
            Some(m) => m.local_f64(self, clips, flat, a, t),
            None => {
                let (tr, q, s) = self.sample_f64(clips, &flat.placement_time, a, t);
                DAffine3::from_scale_rotation_translation(s, q, tr)
            }
        };
        match &self.root_motion {
            Some(rm) => match rm.index(a.slot as usize) {
                Some(i) => rm.apply_f64(i, self, flat, t, local),
                None => local,
            },
            None => local,
        }
    }

    /// [`local_errors`](Self::local_errors) of one animated record.
    pub fn local_error(&self, clips: &[Clip], flat: &Flat, a: &AnimSlot, t: f64) -> LocalError {
        let mut err = match &self.mix {
            Some(m) => m.local_error(self, clips, flat, a, t),
            None => {
                let (_, _, s) = self.sample_f64(clips, &flat.placement_time, a, t);
                let e = self.path_errors(clips, flat, a, t, 0.0);
                LocalError {
                    translation: e[0],
                    linear: std::array::from_fn(|j| s[j].abs() * e[1] + e[2]),
                }
            }
        };
        if let Some(more) = self.root_error(clips, flat, a, t) {
            err += more;
        }
        err
    }

    /// What root motion adds to record `a`'s bound, if `a` is a root.
    fn root_error(&self, clips: &[Clip], flat: &Flat, a: &AnimSlot, t: f64) -> Option<LocalError> {
        let rm = self.root_motion.as_ref()?;
        let i = rm.index(a.slot as usize)?;
        let local = match &self.mix {
            Some(m) => m.local_f64(self, clips, flat, a, t),
            None => {
                let (tr, q, s) = self.sample_f64(clips, &flat.placement_time, a, t);
                DAffine3::from_scale_rotation_translation(s, q, tr)
            }
        };
        Some(rm.error(i, self, flat, t, &local))
    }

    /// Per path (translation, rotation angle, scale) the error bound of
    /// [`local_error`](Self::local_error) on the f32 sampled values; a clip
    /// time `t` already rounded by up to `time_err` more seconds (a blended
    /// layer's clock) adds that times the rate of change.
    pub fn path_errors(
        &self,
        clips: &[Clip],
        flat: &Flat,
        a: &AnimSlot,
        t: f64,
        time_err: f64,
    ) -> [f64; 3] {
        const U: f64 = 1.0 / (1u64 << 24) as f64;
        let m = self.maps.as_deref().unwrap_or(&flat.placement_time)[a.placement as usize];
        let (_, duration, wrap) = self.placement_clip[a.placement as usize];
        let tp = m.apply(t);
        let time_err =
            4.0 * U * (m.offset.abs() + (m.speed * t).abs() + duration) + m.speed.abs() * time_err;
        let tc = wrap_time(tp, duration, wrap);
        let mut e = [0.0f64; 3];
        for (p, ci) in a.paths() {
            let ch = self.source(clips, ci);
            let rot = ch.path == Path::Rotation;
            let at = |x: f64| sample::sample_f64(ch, x);
            let d = (1e-4 * duration.max(1e-3)).min(1e-3);
            let (v0, vm, vp) = (at(tc), at(tc - d), at(tc + d));
            let dist = |x: DVec4, y: DVec4| {
                if rot {
                    crate::anim::spline::rotation_angle(x, y)
                } else {
                    (x - y).truncate().length()
                }
            };
            let rate = dist(v0, vm).max(dist(v0, vp)) / d;
            // Magnitudes entering the f32 evaluation of this segment.
            let (k, _) = sample::f64s::find_key(&ch.times, tc);
            let per = ch.interpolation.values_per_key();
            let hi = ((k + 2) * per).min(ch.values.len());
            let mag: f64 = ch.values[k * per..hi]
                .iter()
                .map(|v| v.length())
                .sum::<f64>()
                * (1.0
                    + if k + 1 < ch.times.len() {
                        ch.times[k + 1] - ch.times[k]
                    } else {
                        0.0
                    });
            let eval = if rot {
                64.0 * U * mag.max(1.0)
            } else {
                16.0 * U * mag
            };
            // Within the time error of a discontinuity (a STEP key, or the
            // loop point of a clip whose ends differ) either side is a
            // correct f32 answer: the bound takes the whole jump.
            let mut jump = 0.0f64;
            let near = 2.0 * time_err;
            let k_near = ch.times.partition_point(|&x| x < tc - near);
            if let Some(&tk) = ch.times.get(k_near)
                && (tk - tc).abs() <= near
            {
                jump = jump.max(dist(at(tk - 2.0 * near), at(tk + 2.0 * near)));
            }
            if wrap != Wrap::Clamp && (tc <= near || duration - tc <= near) {
                jump = jump.max(dist(at(0.0), at(duration)));
            }
            e[p] = eval + rate * time_err + jump + self.key_error[ci as usize];
        }
        e
    }
}

/// Per (clip, node), the channel index animating each path.
type PathChannels = HashMap<(u32, u32), [Option<u32>; 3]>;

/// Per bound clip and node, the scene channel animating each path (the
/// later of two on one path, with a warning), and the (clip, node) keys in
/// first-seen order. A channel on a matrix node is an error.
fn channels_by_node(
    scene: &Scene,
    clips: &[usize],
    warnings: &mut Vec<String>,
) -> Result<(Vec<(u32, u32)>, PathChannels), SceneError> {
    let mut order: Vec<(u32, u32)> = Vec::new();
    let mut by_node: PathChannels = HashMap::new();
    for &ci_clip in clips {
        let c = &scene.clips[ci_clip];
        for (ci, ch) in c.channels.iter().enumerate() {
            if let Local::Matrix(_) = scene.nodes[ch.node as usize].local {
                return Err(SceneError::Node {
                    file: scene.file.clone(),
                    node: scene.label(ch.node),
                    problem: format!(
                        "is animated by channel {ci} of clip {ci_clip} but is given as a matrix; only TRS nodes can be animated"
                    ),
                });
            }
            let entry = by_node.entry((ci_clip as u32, ch.node)).or_insert_with(|| {
                order.push((ci_clip as u32, ch.node));
                [None; 3]
            });
            if entry[ch.path.index()].is_some() {
                warnings.push(format!(
                    "{}: {}: two channels of clip {ci_clip} animate its {:?}; using channel {ci}",
                    scene.file.display(),
                    scene.label(ch.node),
                    ch.path
                ));
            }
            entry[ch.path.index()] = Some(ci as u32);
        }
    }
    Ok((order, by_node))
}

/// Extra error of one f32 local beyond rounding: absolute, on the
/// translation entries and on each column of the linear part.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LocalError {
    pub translation: f64,
    pub linear: [f64; 3],
}

impl std::ops::AddAssign for LocalError {
    fn add_assign(&mut self, more: LocalError) {
        self.translation += more.translation;
        for j in 0..3 {
            self.linear[j] += more.linear[j];
        }
    }
}

/// [`crate::anim::wrap_time`] in f32, as the shader writes it.
pub fn wrap_f32(t: f32, duration: f32, wrap: Wrap) -> f32 {
    if duration <= 0.0 {
        return 0.0;
    }
    match wrap {
        Wrap::Loop => t - (t / duration).floor() * duration,
        Wrap::Clamp => t.clamp(0.0, duration),
        Wrap::PingPong => {
            let m = t - (t / (2.0 * duration)).floor() * (2.0 * duration);
            if m > duration { 2.0 * duration - m } else { m }
        }
    }
}

/// `T·R·S` as an [`Affine32`], with the quaternion-to-matrix formula of
/// `crate::math::rotation::quat_to_mat3`, operation for operation as the shader.
pub fn trs_to_affine32(t: Vec3, q: Quat, s: Vec3) -> Affine32 {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    let c0 = Vec3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y + w * z),
        2.0 * (x * z - w * y),
    ) * s.x;
    let c1 = Vec3::new(
        2.0 * (x * y - w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z + w * x),
    ) * s.y;
    let c2 = Vec3::new(
        2.0 * (x * z + w * y),
        2.0 * (y * z - w * x),
        1.0 - 2.0 * (x * x + y * y),
    ) * s.z;
    Affine32 {
        rows: [
            [c0.x, c1.x, c2.x, t.x],
            [c0.y, c1.y, c2.y, t.y],
            [c0.z, c1.z, c2.z, t.z],
        ],
    }
}

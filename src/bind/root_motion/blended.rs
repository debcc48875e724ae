//! Root motion under blended layers: the motion-blending stage (ozz's
//! `MotionBlendingJob`, built here as a job with inputs, `validate` and
//! `run`).
//!
//! The blended root pose `B(t)` already carries each layer's motion within
//! its loop, weighted as the layers are. What a looping layer loses is its
//! *loop*: when layer `k`'s clip time wraps, `B` jumps back. So the root's
//! local is `A(t) · B(t)`, `A` a horizontal rigid motion (yaw about +Y,
//! translation in XZ) that changes only at those wraps, by exactly what the
//! horizontal part `H` of the blended pose jumped:
//!
//! `A ← A · H(B₋) · H(B₊)⁻¹`,
//!
//! `B₋`, `B₊` the blend at the wrap's time with layer `k` before and after
//! it (its clip time `d` and `0`), every other layer where it is. Since
//! `H(A·B) = A·H(B)` for a horizontal `A`, the root's yaw and horizontal
//! translation are continuous across every wrap, whatever the weights, the
//! clocks (crossfades, sync) or the blend mode; with one layer at weight 1
//! `A` is the single clip's `Dⁿ`. With constant weights and no yaw the
//! root's horizontal position is `Σ ŵₖ Mₖ(τₖ)`, each layer's unwrapped
//! motion weighted: the integral of the blended velocity that ozz's
//! per-frame delta blending sums.
//!
//! `A(t)` is a product over the wraps since 0 s in time order, so it is
//! built window by window ([`STEP`] seconds), each window's end kept; a
//! wrap's time is found by bisection over its whole window, so `A(t)` does
//! not depend on which times were asked before. The f64 reference applies
//! `A` to its f64 blend; the GPU and the CPU's f32 mirror are given `A` in
//! f32 each frame, as a root-motion record with one loop (`n = 1`),
//! corrected where the f32 clock has wrapped a layer that the f64 one has
//! not yet (or the reverse).

use std::sync::{Arc, Mutex};

use glam::{DAffine3, DQuat, DVec3};
use rayon::prelude::*;

use super::GpuRoot;
use crate::anim::{
    Channel, TimeMap, Wrap,
    blend::{self, BlendMode, Clock, MAX_LAYERS, Weight},
    sample, wrap_time,
};

/// Width of the windows whose end states are kept, seconds.
pub const STEP: f64 = 4.0;

/// A horizontal rigid motion: the yaw `R_y(yaw)`, then the translation
/// `(x, 0, z)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    pub yaw: f64,
    pub x: f64,
    pub z: f64,
}

/// `R_y(a)` applied to `(x, 0, z)`.
fn turn(a: f64, x: f64, z: f64) -> (f64, f64) {
    let (s, c) = a.sin_cos();
    (x * c + z * s, -x * s + z * c)
}

impl Motion {
    pub const IDENTITY: Motion = Motion {
        yaw: 0.0,
        x: 0.0,
        z: 0.0,
    };

    /// The horizontal part of a pose: `q`'s twist about +Y and `t`'s XZ.
    pub fn of(t: DVec3, q: DQuat) -> Motion {
        Motion {
            yaw: 2.0 * q.y.atan2(q.w),
            x: t.x,
            z: t.z,
        }
    }

    /// `self · m`: `m` first.
    pub fn then(self, m: Motion) -> Motion {
        let (x, z) = turn(self.yaw, m.x, m.z);
        Motion {
            yaw: self.yaw + m.yaw,
            x: self.x + x,
            z: self.z + z,
        }
    }

    pub fn inverse(self) -> Motion {
        let (x, z) = turn(-self.yaw, self.x, self.z);
        Motion {
            yaw: -self.yaw,
            x: -x,
            z: -z,
        }
    }

    /// The yaw in `[−π, π)`.
    pub fn reduced_yaw(self) -> f64 {
        use std::f64::consts::{PI, TAU};
        (self.yaw + PI).rem_euclid(TAU) - PI
    }

    pub fn affine(self) -> DAffine3 {
        DAffine3::from_rotation_translation(
            DQuat::from_rotation_y(self.yaw),
            DVec3::new(self.x, 0.0, self.z),
        )
    }

    /// The GPU record applying `self` to the local at `slot`: a loop count
    /// of 1 (`offset` 1, `speed` 0, `duration` 1), so the pass's `Dⁿ` is
    /// `(R_y(yaw), (x, z))` with no further rounding.
    pub fn record(self, slot: u32) -> GpuRoot {
        GpuRoot {
            head: [slot, 1f32.to_bits(), 0f32.to_bits(), 1f32.to_bits()],
            motion: [self.reduced_yaw() as f32, self.x as f32, self.z as f32, 0.0],
        }
    }
}

/// A mix layer as the root's motion sees it.
#[derive(Debug, Clone)]
pub struct Layer {
    pub weight: Weight,
    pub clock: Clock,
}

/// One layer's part in one placement's root.
#[derive(Debug, Clone)]
pub struct Input {
    pub layer: usize,
    /// The layer's joint and placement factor at the root.
    pub factor: f64,
    /// The placement's clip-time map, its clip's duration and wrap.
    pub map: TimeMap,
    pub duration: f64,
    pub wrap: Wrap,
    pub translation: Option<Arc<Channel>>,
    pub rotation: Option<Arc<Channel>>,
    /// An additive layer's reference translation and rotation.
    pub reference: Option<(DVec3, DQuat)>,
    /// The placement's clock as the layer's GPU sampler has it: offset,
    /// speed and duration in f32.
    pub clock32: [f32; 3],
}

impl Input {
    fn unwrapped(&self, layers: &[Layer], t: f64) -> f64 {
        self.map.apply(layers[self.layer].clock.at(t))
    }

    fn looping(&self) -> bool {
        self.wrap == Wrap::Loop && self.duration > 0.0 && self.map.speed != 0.0
    }

    /// How many times the clip has wrapped at `t`, as the sampler wraps it
    /// (`rem_euclid`).
    fn count(&self, layers: &[Layer], t: f64) -> i64 {
        let u = self.unwrapped(layers, t);
        if !self.looping() || !u.is_finite() {
            return 0;
        }
        ((u - wrap_time(u, self.duration, Wrap::Loop)) / self.duration).round() as i64
    }

    /// How many times the GPU's sampler has wrapped the clip at `t`
    /// (`wrap_f32` of the f32 layer clock): near a wrap it can differ from
    /// [`count`](Self::count) by one.
    fn count_f32(&self, layers: &[Layer], t: f32) -> i64 {
        let [offset, speed, duration] = self.clock32;
        let tau = layers[self.layer].clock.at(t as f64) as f32;
        let u = offset + speed * tau;
        if !self.looping() || !u.is_finite() {
            return 0;
        }
        (u / duration).floor() as i64
    }

    /// The clip time at `t` with `count` wraps behind it.
    fn clip_time(&self, layers: &[Layer], t: f64, count: i64) -> f64 {
        let u = self.unwrapped(layers, t);
        if self.looping() {
            u - count as f64 * self.duration
        } else {
            wrap_time(u, self.duration, self.wrap)
        }
    }
}

/// One placement's root: its slot, the layers that play it, its rest pose.
#[derive(Debug)]
pub struct BlendedRoot {
    pub slot: u32,
    pub inputs: Vec<Input>,
    pub rest: (DVec3, DQuat),
    memo: Mutex<Memo>,
}

/// Where `A` stands at time `t`: its value and each input's wrap count.
#[derive(Debug, Clone, Copy)]
struct State {
    t: f64,
    motion: Motion,
    counts: [i64; MAX_LAYERS],
}

/// The states at `i·STEP` (`ahead`) and `−i·STEP` (`behind`), and the last
/// one asked for.
#[derive(Debug, Default)]
struct Memo {
    ahead: Vec<State>,
    behind: Vec<State>,
    last: Option<State>,
}

impl BlendedRoot {
    pub fn new(slot: u32, inputs: Vec<Input>, rest: (DVec3, DQuat)) -> BlendedRoot {
        BlendedRoot {
            slot,
            inputs,
            rest,
            memo: Mutex::new(Memo::default()),
        }
    }

    /// The horizontal part of the blended root pose at `t`, each input at
    /// its clip time under `counts`: [`crate::bind::mix`]'s blend of the
    /// root's translation and rotation, in f64.
    fn pose(&self, layers: &[Layer], mode: BlendMode, t: f64, counts: &[i64]) -> Motion {
        let mut ts = Vec::with_capacity(self.inputs.len());
        let mut qs = Vec::with_capacity(self.inputs.len());
        let mut adds = Vec::new();
        for (i, inp) in self.inputs.iter().enumerate() {
            let w = layers[inp.layer].weight.at(t) * inp.factor;
            if w == 0.0 {
                continue;
            }
            let tc = inp.clip_time(layers, t, counts[i]);
            let tr = inp
                .translation
                .as_ref()
                .map(|c| sample::sample_f64(c, tc).truncate());
            let q = inp
                .rotation
                .as_ref()
                .map(|c| DQuat::from_vec4(sample::sample_f64(c, tc)));
            match inp.reference {
                None => {
                    ts.extend(tr.map(|v| (w, v)));
                    qs.extend(q.map(|v| (w, v)));
                }
                Some(r) => adds.push((w, r, tr, q)),
            }
        }
        let mut tr = blend::blend_vector_f64(mode, &ts, self.rest.0);
        let mut q = blend::blend_rotation_f64(mode, &qs, self.rest.1);
        for (w, (rt, rq), ta, qa) in adds {
            if let Some(ta) = ta {
                tr = blend::add_translation_f64(tr, w, rt, ta);
            }
            if let Some(qa) = qa {
                q = blend::add_rotation_f64(q, w, rq, qa);
            }
        }
        Motion::of(tr, q)
    }

    fn start(&self, layers: &[Layer]) -> State {
        let mut counts = [0; MAX_LAYERS];
        for (i, inp) in self.inputs.iter().enumerate() {
            counts[i] = inp.count(layers, 0.0);
        }
        State {
            t: 0.0,
            motion: Motion::IDENTITY,
            counts,
        }
    }

    /// `A(t)`.
    pub fn motion(&self, layers: &[Layer], mode: BlendMode, t: f64) -> Motion {
        self.state(layers, mode, t).motion
    }

    /// `A` as the GPU applies it at the frame's time `t`: where its sampler
    /// has wrapped a layer once more or less than the f64 clock has, `A`
    /// takes that wrap's compensation too, so what is drawn never jumps by
    /// a loop.
    fn motion_f32(&self, layers: &[Layer], mode: BlendMode, t: f32) -> Motion {
        let s = self.state(layers, mode, t as f64);
        let mut counts = s.counts;
        for (i, inp) in self.inputs.iter().enumerate() {
            counts[i] = inp.count_f32(layers, t);
        }
        if counts == s.counts {
            return s.motion;
        }
        let t = t as f64;
        let (f64s, f32s) = (
            self.pose(layers, mode, t, &s.counts),
            self.pose(layers, mode, t, &counts),
        );
        s.motion.then(f64s).then(f32s.inverse())
    }

    fn state(&self, layers: &[Layer], mode: BlendMode, t: f64) -> State {
        let mut memo = self.memo.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(s) = memo.last
            && s.t == t
        {
            return s;
        }
        let c = (t / STEP).floor();
        let (kept, i) = if c >= 0.0 {
            (&mut memo.ahead, c as usize)
        } else {
            (&mut memo.behind, (-c - 1.0) as usize)
        };
        let sign = if c >= 0.0 { 1.0 } else { -1.0 };
        if kept.is_empty() {
            kept.push(self.start(layers));
        }
        while kept.len() <= i {
            let k = kept.len() - 1;
            let from = kept[k];
            let to = sign * (k + 1) as f64 * STEP;
            kept.push(self.job(layers, mode, from, to).run());
        }
        let from = kept[i];
        let s = self.job(layers, mode, from, t).run();
        memo.last = Some(s);
        s
    }

    fn job<'a>(
        &'a self,
        layers: &'a [Layer],
        mode: BlendMode,
        from: State,
        to: f64,
    ) -> MotionBlendingJob<'a> {
        MotionBlendingJob {
            root: self,
            layers,
            mode,
            from,
            to,
        }
    }
}

/// Carries one root's `A` from a kept state over part of its window to
/// time `to`: the wraps between, in time order, each found by bisection
/// over the window `[c·STEP, (c+1)·STEP]` that holds `to`.
struct MotionBlendingJob<'a> {
    root: &'a BlendedRoot,
    layers: &'a [Layer],
    mode: BlendMode,
    from: State,
    to: f64,
}

impl MotionBlendingJob<'_> {
    /// The window, which must hold both ends.
    fn window(&self) -> (f64, f64) {
        let (a, b) = (self.from.t.min(self.to), self.from.t.max(self.to));
        let c = if self.to >= self.from.t {
            (a / STEP).floor()
        } else {
            (b / STEP).ceil() - 1.0
        };
        (c * STEP, (c + 1.0) * STEP)
    }

    fn validate(&self) -> Result<(), String> {
        let (w0, w1) = self.window();
        let outside = |t: f64| !(w0..=w1).contains(&t);
        if !self.to.is_finite() || outside(self.from.t) || outside(self.to) {
            return Err(format!(
                "a root-motion step from {} s to {} s leaves its window {w0}..{w1} s",
                self.from.t, self.to
            ));
        }
        if self.root.inputs.len() > MAX_LAYERS {
            return Err(format!("{} layers at one root", self.root.inputs.len()));
        }
        Ok(())
    }

    /// The time in `[w0, w1]` where input `i`'s count crosses between `m`
    /// and `m + 1`.
    fn crossing(&self, i: usize, m: i64, (w0, w1): (f64, f64)) -> f64 {
        let inp = &self.root.inputs[i];
        let rising = inp.map.speed > 0.0;
        let past = |t: f64| {
            let n = inp.count(self.layers, t);
            if rising { n > m } else { n <= m }
        };
        let (mut lo, mut hi) = (w0, w1);
        for _ in 0..64 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if past(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        hi
    }

    /// The state at `to`. A step outside its window is a bug; it is
    /// reported and the state before it returned.
    fn run(&self) -> State {
        if let Err(e) = self.validate() {
            log::error!("root motion: {e}");
            return self.from;
        }
        let window = self.window();
        let forward = self.to >= self.from.t;
        let mut events: Vec<(f64, usize, i64)> = Vec::new();
        for (i, inp) in self.root.inputs.iter().enumerate() {
            let (a, b) = (self.from.counts[i], inp.count(self.layers, self.to));
            for m in a.min(b)..a.max(b) {
                events.push((self.crossing(i, m, window), i, m));
            }
        }
        events.sort_by(|x, y| {
            let o = x.0.total_cmp(&y.0).then(x.1.cmp(&y.1));
            if forward { o } else { o.reverse() }
        });
        let mut s = self.from;
        for (te, i, m) in events {
            let before = self.root.pose(self.layers, self.mode, te, &s.counts);
            // Across boundary m|m+1, whichever way.
            s.counts[i] = if s.counts[i] > m { m } else { m + 1 };
            let after = self.root.pose(self.layers, self.mode, te, &s.counts);
            s.motion = s.motion.then(before).then(after.inverse());
        }
        s.t = self.to;
        s
    }
}

/// Every blended root of a binding, in slot order, and what their layers
/// share.
#[derive(Debug)]
pub struct Blended {
    pub mode: BlendMode,
    pub layers: Vec<Layer>,
    pub roots: Vec<BlendedRoot>,
}

impl Blended {
    /// Root `i`'s `A(t)`.
    pub fn motion(&self, i: usize, t: f64) -> Motion {
        self.roots[i].motion(&self.layers, self.mode, t)
    }

    /// Every root's record at time `t` (the frame's f32 time).
    pub fn records(&self, t: f32) -> Vec<GpuRoot> {
        self.roots
            .par_iter()
            .with_min_len(16)
            .map(|r| r.motion_f32(&self.layers, self.mode, t).record(r.slot))
            .collect()
    }
}

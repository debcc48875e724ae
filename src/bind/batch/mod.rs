//! The f32 CPU sampler, several animated slots at a time: the packed
//! sampler's operations ([`pack::sample_packed`]) over lanes of slots
//! ([`simd::Simd`]: AVX-512 or AVX2 registers where the CPU has them,
//! chosen at run time, else a portable array).
//!
//! Within each range of [`CHUNK`] slots (one parallel task's), records are
//! grouped by *kind*, the packing code of each path, so a batch runs one
//! code's arithmetic. Per batch: each lane's placement clock is loaded and
//! wrapped in lanes; each lane finds its own key and copies its operands
//! ([`gather`]: scalar, the loads differ from lane to lane); then the
//! interpolation, the normalisation and `T·R·S` run on all lanes at once,
//! with polynomial sines and arctangents in place of libm's scalar calls
//! (within 2 ulp of them; `tests::lane_sines_and_arctangents`), and the
//! locals are transposed back and stored. A blended layer's records are
//! sampled the same way into [`Pose`]s, its sampled `(t, q, s)`, for the
//! blend to read.

mod simd;

use simd::Simd;

use super::{AnimSlot, Binding, GpuChannel, code, pack};
use crate::{anim::sample, math::Affine32};

/// Slots per parallel task: each task writes its own range of the locals.
pub(in crate::bind) const CHUNK: usize = 16_384;
/// The code of a path a record leaves at its rest value.
const REST: u32 = u32::MAX;

/// How many slots [`Binding::sample_into`] evaluates at once, and with
/// which instructions. Every width gives the same bits: the same IEEE
/// operations in the same order, no fused multiply-add.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lanes {
    /// 8 lanes in the target's baseline instructions (SSE2 on x86-64).
    Portable,
    /// 16 lanes in two AVX2 registers, whose operations interleave (the
    /// kernel is latency-bound: one register's chain of square roots and
    /// divisions leaves the units idle); chosen where the CPU has AVX2.
    Avx2,
    /// 32 lanes in two AVX-512 registers; chosen where it has AVX-512F.
    Avx512,
}

impl Lanes {
    pub const ALL: [Lanes; 3] = [Lanes::Portable, Lanes::Avx2, Lanes::Avx512];

    /// The widest this CPU runs.
    pub fn best() -> Lanes {
        *Self::ALL
            .iter()
            .rev()
            .find(|l| l.available())
            .unwrap_or(&Lanes::Portable)
    }

    pub fn available(self) -> bool {
        match self {
            Lanes::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Lanes::Avx2 => std::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Lanes::Avx512 => std::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }
}

/// A layer record's sampled translation, rotation and scale, a vec4 each:
/// what a blended layer's GPU sampler writes into its pose buffer (48
/// bytes, as many as a local), indexed by the record's `slot`, its union
/// entry.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(in crate::bind) struct Pose(pub [[f32; 4]; 3]);

/// What the sampler stores per record: a local's rows, or a pose.
pub(super) trait Output: Copy {
    /// Whether the rows stored are `(t, q, s)`, not `T·R·S`.
    const POSE: bool;
    fn set(&mut self, rows: [[f32; 4]; 3]);
}

impl Output for Affine32 {
    const POSE: bool = false;
    fn set(&mut self, rows: [[f32; 4]; 3]) {
        self.rows = rows;
    }
}

impl Output for Pose {
    const POSE: bool = true;
    fn set(&mut self, rows: [[f32; 4]; 3]) {
        self.0 = rows;
    }
}

/// Records `start .. end` of [`Batches::order`], all of one kind and in
/// one chunk of slots.
#[derive(Debug, Clone, Copy)]
struct Run {
    chunk: u32,
    kind: [u32; 3],
    start: u32,
    end: u32,
}

/// The animated records in batch order.
#[derive(Debug, Clone, Default)]
pub(super) struct Batches {
    /// Indices into [`Binding::slots`], by chunk, then kind, then slot.
    order: Vec<u32>,
    /// In chunk order.
    runs: Vec<Run>,
}

impl Batches {
    pub(super) fn new(slots: &[AnimSlot], channels: &[GpuChannel]) -> Batches {
        let kind = |a: &AnimSlot| {
            [0, 1, 2].map(|p| {
                a.channel(p)
                    .map_or(REST, |c| channels[c as usize].interpolation)
            })
        };
        let key = |i: u32| {
            let a = &slots[i as usize];
            (a.slot / CHUNK as u32, kind(a))
        };
        let mut order: Vec<u32> = (0..slots.len() as u32).collect();
        // Stable: slot order within a run.
        order.sort_by_key(|&i| key(i));
        let mut runs: Vec<Run> = Vec::new();
        for (j, &i) in order.iter().enumerate() {
            let (chunk, kind) = key(i);
            match runs.last_mut() {
                Some(r) if r.chunk == chunk && r.kind == kind => r.end += 1,
                _ => runs.push(Run {
                    chunk,
                    kind,
                    start: j as u32,
                    end: j as u32 + 1,
                }),
            }
        }
        Batches { order, runs }
    }

    /// Samples the records whose slots lie in chunk `c`, `out` holding the
    /// locals (or poses) of its slots, each lane's placement clock read
    /// from `clocks` (offset, speed, duration, wrap code per placement).
    pub(super) fn sample<O: Output>(
        &self,
        b: &Binding,
        (c, out): (usize, &mut [O]),
        clocks: &[[f32; 4]],
        t: f32,
        lanes: Lanes,
    ) {
        let lo = self.runs.partition_point(|r| (r.chunk as usize) < c);
        let hi = self.runs.partition_point(|r| (r.chunk as usize) <= c);
        let base = c * CHUNK;
        for r in &self.runs[lo..hi] {
            let recs = &self.order[r.start as usize..r.end as usize];
            match lanes {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `sample_into_with` checked that the CPU has AVX2.
                Lanes::Avx2 => unsafe { x86::avx2(b, (recs, r.kind), clocks, t, base, out) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: as above, for AVX-512F.
                Lanes::Avx512 => unsafe { x86::avx512(b, (recs, r.kind), clocks, t, base, out) },
                // SAFETY: the portable lanes need no instruction set.
                _ => unsafe { run::<simd::Array<8>, O>(b, (recs, r.kind), clocks, t, base, out) },
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;

    #[target_feature(enable = "avx2")]
    pub(super) fn avx2<O: Output>(
        b: &Binding,
        run_of: (&[u32], [u32; 3]),
        clocks: &[[f32; 4]],
        t: f32,
        base: usize,
        out: &mut [O],
    ) {
        // SAFETY: compiled for AVX2 and, by its callers' checks, run where
        // the CPU has it.
        unsafe { run::<simd::Pair<simd::x86::Avx2>, O>(b, run_of, clocks, t, base, out) }
    }

    #[target_feature(enable = "avx512f")]
    pub(super) fn avx512<O: Output>(
        b: &Binding,
        run_of: (&[u32], [u32; 3]),
        clocks: &[[f32; 4]],
        t: f32,
        base: usize,
        out: &mut [O],
    ) {
        // SAFETY: as above, for AVX-512F.
        unsafe { run::<simd::Pair<simd::x86::Avx512>, O>(b, run_of, clocks, t, base, out) }
    }
}

/// The widest batch.
const MAX: usize = 32;

/// One batch's lane-major data: what the scalar loads gather, and what the
/// vector code leaves to store.
struct Scratch {
    /// Each lane's placement clock: offset, speed, duration, wrap code.
    clock: [[f32; 4]; MAX],
    /// Each lane's clip time.
    tc: [f32; MAX],
    /// Per path.
    paths: [Gathered; 3],
    /// The locals' rows.
    rows: [[[f32; 4]; MAX]; 3],
}

/// One path's lanes.
#[derive(Clone, Copy)]
struct Gathered {
    /// Each lane's operands ([`pack::operands`]: four values, the arcs).
    ops: [[[f32; 4]; MAX]; 5],
    /// Each lane's interval fraction `u / du` (divided in the vector code,
    /// off the scalar loop's critical path), and 1 where it holds `ops[0]`
    /// (past the last key, a STEP, or the rest value; also where `u = 0`).
    u: [f32; MAX],
    du: [f32; MAX],
    hold: [f32; MAX],
}

/// Samples records `recs` (of one kind) `S::N` at a time into `out`, the
/// locals (or poses) of slots `base ..`. The last batch repeats its last
/// record in the spare lanes and stores only the real ones.
///
/// # Safety
/// The CPU has `S`'s instruction set: `run` makes the kernel's first lanes,
/// which every later lane operation takes as its proof.
#[inline(always)]
unsafe fn run<S: Simd, O: Output>(
    b: &Binding,
    (recs, kind): (&[u32], [u32; 3]),
    clock_of: &[[f32; 4]],
    t: f32,
    base: usize,
    out: &mut [O],
) {
    let path = Gathered {
        ops: [[[0.0; 4]; MAX]; 5],
        u: [0.0; MAX],
        du: [1.0; MAX],
        hold: [0.0; MAX],
    };
    let mut w = Scratch {
        clock: [[0.0; 4]; MAX],
        tc: [0.0; MAX],
        paths: [path; 3],
        rows: [[[0.0; 4]; MAX]; 3],
    };
    // SAFETY: the caller's contract.
    let proof = unsafe { S::splat(0.0) };
    for batch in recs.chunks(S::N) {
        clocks(b, batch, clock_of, S::N, &mut w.clock);
        clip_times(proof.transpose_in_as(&w.clock), t).store(&mut w.tc);
        gather(b, kind, batch, S::N, &mut w);
        let tr = evaluate(proof, kind[0], 0, &w.paths[0]);
        let q = evaluate(proof, kind[1], 1, &w.paths[1]);
        let s = evaluate(proof, kind[2], 2, &w.paths[2]);
        if O::POSE {
            for (r, v) in w.rows.iter_mut().zip([tr, q, s]) {
                S::transpose_out([v.x, v.y, v.z, v.w], r);
            }
        } else {
            let m = trs(&tr, &q, &s);
            S::transpose_out([m[0], m[1], m[2], m[3]], &mut w.rows[0]);
            S::transpose_out([m[4], m[5], m[6], m[7]], &mut w.rows[1]);
            S::transpose_out([m[8], m[9], m[10], m[11]], &mut w.rows[2]);
        }
        store(b, batch, base, &w.rows, out);
    }
}

/// The record of lane `l` (the batch's last where it has fewer lanes).
#[inline(always)]
fn record<'a>(b: &'a Binding, batch: &[u32], l: usize) -> &'a AnimSlot {
    &b.slots[batch[l.min(batch.len() - 1)] as usize]
}

/// Each of `n` lanes' placement clock, from `clock_of`.
#[inline(never)]
fn clocks(
    b: &Binding,
    batch: &[u32],
    clock_of: &[[f32; 4]],
    n: usize,
    clock: &mut [[f32; 4]; MAX],
) {
    for (l, c) in clock[..n].iter_mut().enumerate() {
        *c = clock_of[record(b, batch, l).placement as usize];
    }
}

/// Each real lane's local (or pose) into its slot.
#[inline(never)]
fn store<O: Output>(
    b: &Binding,
    batch: &[u32],
    base: usize,
    rows: &[[[f32; 4]; MAX]; 3],
    out: &mut [O],
) {
    for (l, &i) in batch.iter().enumerate() {
        if let Some(o) = out.get_mut(b.slots[i as usize].slot as usize - base) {
            o.set([rows[0][l], rows[1][l], rows[2][l]]);
        }
    }
}

/// Each of `n` lanes' key lookup and operands for every path (scalar: the
/// loads differ from lane to lane).
#[inline(never)]
fn gather(b: &Binding, kind: [u32; 3], batch: &[u32], n: usize, w: &mut Scratch) {
    for l in 0..n {
        let a = record(b, batch, l);
        let tc = w.tc[l];
        // The record's channels, in path order.
        let mut ci = a.channels >> 3;
        for (p, (&code, g)) in kind.iter().zip(&mut w.paths).enumerate() {
            g.hold[l] = 1.0;
            if code == REST {
                let r = &b.rest[a.rest as usize];
                g.ops[0][l] = [r.t, r.q, r.s][p];
                continue;
            }
            let ch = &b.channels[ci as usize];
            ci += 1;
            let rotation = p == 1;
            let times = &b.times[ch.time_start as usize..(ch.time_start + ch.key_count) as usize];
            let values = &b.values[ch.value_start as usize..];
            let (k, between) = sample::f32s::bracket(times, tc, ch.inv_dt);
            if !between || code & !code::COMPRESSED == code::STEP {
                let h = pack::held(values, code, rotation, k).to_array();
                for o in &mut g.ops[..4] {
                    o[l] = h;
                }
                g.ops[4][l] = [0.0; 4];
                (g.u[l], g.du[l]) = (0.0, 1.0);
                continue;
            }
            let (ops, arc) = pack::operands(times, values, code, rotation, k);
            for (o, v) in g.ops.iter_mut().zip(ops) {
                o[l] = v.to_array();
            }
            g.ops[4][l] = arc.to_array();
            (g.u[l], g.du[l]) = (tc - times[k], times[k + 1] - times[k]);
            g.hold[l] = 0.0;
        }
    }
}

/// One path (0 translation, 1 rotation, 2 scale) of a batch from what
/// [`gather`] found; the rest value where `code` is [`REST`].
#[inline(always)]
fn evaluate<S: Simd>(proof: S, code: u32, p: usize, g: &Gathered) -> V<S> {
    let v0 = V::load(proof, &g.ops[0]);
    let base = code & !code::COMPRESSED;
    if code == REST || base == code::STEP {
        return if code != REST && p == 1 {
            v0.normalize()
        } else {
            v0
        };
    }
    let u = proof.load_as(&g.u) / proof.load_as(&g.du);
    let hold = S::select(u.eq(c(proof, 0.0)), c(proof, 1.0), proof.load_as(&g.hold));
    let v1 = V::load(proof, &g.ops[1]);
    let out = match base {
        code::LERP => v0 + (v1 - v0) * u,
        code::CUBIC => hermite(
            v0,
            v1,
            V::load(proof, &g.ops[2]),
            V::load(proof, &g.ops[3]),
            u,
        ),
        code::SLERP => {
            let arc = V::load(proof, &g.ops[4]);
            slerp_known(v0, v1, u, arc.x, arc.y)
        }
        _ => {
            let arc = V::load(proof, &g.ops[4]);
            let q = slerp_known(v0, v1, u, arc.x, arc.y);
            let s = slerp_known(
                V::load(proof, &g.ops[2]),
                V::load(proof, &g.ops[3]),
                u,
                arc.z,
                arc.w,
            );
            slerp_arc(q, s, c(proof, 2.0) * u * (c(proof, 1.0) - u))
        }
    };
    let out = V::select(hold.eq(c(proof, 1.0)), v0, out);
    if p == 1 { out.normalize() } else { out }
}

/// A constant in every lane (`proof`: any lanes of the type, which prove
/// the CPU has their features).
#[inline(always)]
fn c<S: Simd>(proof: S, x: f32) -> S {
    proof.splat_as(x)
}

/// [`super::wrap_f32`] over lanes, each with its own duration and wrap
/// mode: `clock` is offset, speed, duration and wrap code.
#[inline(always)]
fn clip_times<S: Simd>([offset, speed, d, wrap]: [S; 4], t: f32) -> S {
    let t = offset + speed * c(offset, t);
    let looped = t - (t / d).floor() * d;
    let clamped = t.max(c(offset, 0.0)).min(d);
    let d2 = c(offset, 2.0) * d;
    let m = t - (t / d2).floor() * d2;
    let ping = S::select(d.lt(m), d2 - m, m);
    let wrapped = S::select(
        wrap.eq(c(offset, 0.0)),
        looped,
        S::select(wrap.eq(c(offset, 1.0)), clamped, ping),
    );
    S::select(c(offset, 0.0).lt(d), wrapped, c(offset, 0.0))
}

/// A vec4 in each lane.
#[derive(Clone, Copy)]
struct V<S> {
    x: S,
    y: S,
    z: S,
    w: S,
}

impl<S: Simd> V<S> {
    #[inline(always)]
    fn load(proof: S, a: &[[f32; 4]]) -> V<S> {
        let [x, y, z, w] = proof.transpose_in_as(a);
        V { x, y, z, w }
    }

    #[inline(always)]
    fn dot(self, b: V<S>) -> S {
        self.x * b.x + self.y * b.y + self.z * b.z + self.w * b.w
    }

    #[inline(always)]
    fn length(self) -> S {
        self.dot(self).sqrt()
    }

    /// glam's `normalize`: times the reciprocal of the length.
    #[inline(always)]
    fn normalize(self) -> V<S> {
        self * (c(self.x, 1.0) / self.length())
    }

    #[inline(always)]
    fn select(m: S::Mask, a: V<S>, b: V<S>) -> V<S> {
        V {
            x: S::select(m, a.x, b.x),
            y: S::select(m, a.y, b.y),
            z: S::select(m, a.z, b.z),
            w: S::select(m, a.w, b.w),
        }
    }
}

impl<S: Simd> std::ops::Add for V<S> {
    type Output = V<S>;
    #[inline(always)]
    fn add(self, b: V<S>) -> V<S> {
        V {
            x: self.x + b.x,
            y: self.y + b.y,
            z: self.z + b.z,
            w: self.w + b.w,
        }
    }
}

impl<S: Simd> std::ops::Sub for V<S> {
    type Output = V<S>;
    #[inline(always)]
    fn sub(self, b: V<S>) -> V<S> {
        V {
            x: self.x - b.x,
            y: self.y - b.y,
            z: self.z - b.z,
            w: self.w - b.w,
        }
    }
}

impl<S: Simd> std::ops::Mul<S> for V<S> {
    type Output = V<S>;
    #[inline(always)]
    fn mul(self, s: S) -> V<S> {
        V {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
            w: self.w * s,
        }
    }
}

/// `pack::slerp_known` over lanes.
#[inline(always)]
fn slerp_known<S: Simd>(a: V<S>, b: V<S>, u: S, theta: S, inv: S) -> V<S> {
    let arc = a * (sin((c(u, 1.0) - u) * theta) * inv) + b * (sin(u * theta) * inv);
    nlerp_where(inv.eq(c(u, 0.0)), a, b, u, arc)
}

/// `v`, with the normalised lerp from `a` to `b` in the lanes of `m`:
/// computed only where a lane needs it (its square root and division are
/// most of a slerp's cost).
#[inline(always)]
fn nlerp_where<S: Simd>(m: S::Mask, a: V<S>, b: V<S>, u: S, v: V<S>) -> V<S> {
    if S::any(m) {
        V::select(m, (a + (b - a) * u).normalize(), v)
    } else {
        v
    }
}

/// `sample::f32s::slerp_arc` over lanes.
#[inline(always)]
fn slerp_arc<S: Simd>(a: V<S>, b: V<S>, u: S) -> V<S> {
    let theta = c(u, 2.0) * atan2_positive((a - b).length(), (a + b).length());
    let s = sin(theta);
    let arc = a * (sin((c(u, 1.0) - u) * theta) / s) + b * (sin(u * theta) / s);
    nlerp_where(theta.lt(c(u, 1e-6)), a, b, u, arc)
}

/// `sample::f32s::hermite` over lanes.
#[inline(always)]
fn hermite<S: Simd>(v0: V<S>, m0: V<S>, v1: V<S>, m1: V<S>, u: S) -> V<S> {
    let u2 = u * u;
    let u3 = u2 * u;
    v0 * (c(u, 2.0) * u3 - c(u, 3.0) * u2 + c(u, 1.0))
        + m0 * (u3 - c(u, 2.0) * u2 + u)
        + v1 * (c(u, -2.0) * u3 + c(u, 3.0) * u2)
        + m1 * (u3 - u2)
}

/// `super::trs_to_affine32` over lanes: the 12 entries, row-major.
#[inline(always)]
fn trs<S: Simd>(t: &V<S>, q: &V<S>, s: &V<S>) -> [S; 12] {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    let (one, two) = (c(t.x, 1.0), c(t.x, 2.0));
    let c0 = [
        (one - two * (y * y + z * z)) * s.x,
        (two * (x * y + w * z)) * s.x,
        (two * (x * z - w * y)) * s.x,
    ];
    let c1 = [
        (two * (x * y - w * z)) * s.y,
        (one - two * (x * x + z * z)) * s.y,
        (two * (y * z + w * x)) * s.y,
    ];
    let c2 = [
        (two * (x * z + w * y)) * s.z,
        (two * (y * z - w * x)) * s.z,
        (one - two * (x * x + y * y)) * s.z,
    ];
    [
        c0[0], c1[0], c2[0], t.x, c0[1], c1[1], c2[1], t.y, c0[2], c1[2], c2[2], t.z,
    ]
}

/// `sin x`: `x` reduced by the nearest multiple of π (Cody–Waite, π in
/// three parts), then an odd minimax polynomial of degree 9 on
/// `[−π/2, π/2]` (relative error 4·10⁻⁹ before rounding).
#[inline(always)]
fn sin<S: Simd>(x: S) -> S {
    const PI_A: f32 = 3.140625;
    const PI_B: f32 = 9.675_026e-4;
    const PI_C: f32 = 1.509_958e-7;
    const P: [f32; 4] = [-0.166_666_58, 8.333_05e-3, -1.980_901_7e-4, 2.605_107_6e-6];
    let k = (x * c(x, std::f32::consts::FRAC_1_PI)).round();
    let r = ((x - k * c(x, PI_A)) - k * c(x, PI_B)) - k * c(x, PI_C);
    let z = r * r;
    let p = r + r * z * (c(x, P[0]) + z * (c(x, P[1]) + z * (c(x, P[2]) + z * c(x, P[3]))));
    // (−1)ᵏ
    let odd = k - c(x, 2.0) * (c(x, 0.5) * k).floor();
    p * (c(x, 1.0) - c(x, 2.0) * odd)
}

/// `atan2(y, x)` for `y, x ≥ 0` (lengths), in `[0, π/2]`: the smaller over
/// the larger, reduced below tan(π/8) by `atan r = π/4 + atan((r−1)/(r+1))`,
/// then an odd minimax polynomial of degree 9 (relative error 2·10⁻⁸).
#[inline(always)]
fn atan2_positive<S: Simd>(y: S, x: S) -> S {
    use std::f32::consts::{FRAC_PI_2, FRAC_PI_4};
    const TAN_PI_8: f32 = 0.414_213_57;
    const P: [f32; 4] = [-0.333_327_86, 0.199_740_82, -0.138_484_9, 0.079_762_92];
    let steep = x.lt(y);
    let (lo, hi) = (S::select(steep, x, y), S::select(steep, y, x));
    let r = S::select(c(y, 0.0).lt(hi), lo / hi, c(y, 0.0));
    let big = c(y, TAN_PI_8).lt(r);
    let r = S::select(big, (r - c(y, 1.0)) / (r + c(y, 1.0)), r);
    let z = r * r;
    let a = r + r * z * (c(y, P[0]) + z * (c(y, P[1]) + z * (c(y, P[2]) + z * c(y, P[3]))));
    let a = S::select(big, a + c(y, FRAC_PI_4), a);
    S::select(steep, c(y, FRAC_PI_2) - a, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    type One = simd::Array<1>;

    fn splat1(x: f32) -> One {
        // SAFETY: the portable lanes need no instruction set.
        unsafe { One::splat(x) }
    }

    fn one(x: One) -> f32 {
        let mut o = [0.0];
        x.store(&mut o);
        o[0]
    }

    fn ulps(a: f32, b: f32) -> f32 {
        (a - b).abs() / f32::EPSILON / b.abs().max(f32::MIN_POSITIVE)
    }

    /// The polynomial sine on `[0, π]` (every argument a slerp gives it)
    /// and a little past it, and the arctangent on every ratio, are within
    /// 2 ulp of libm's (1e-7 absolute near sine's zeros).
    #[test]
    fn lane_sines_and_arctangents() {
        let mut worst = (0.0f32, 0.0f32);
        for i in 0..=200_000 {
            let x = -0.5 + 4.2 * i as f32 / 200_000.0;
            let (got, want) = (one(sin(splat1(x))), x.sin());
            assert!(
                (got - want).abs() <= 1e-7 || ulps(got, want) <= 2.0,
                "sin {x}: {got} against libm's {want}"
            );
            worst.0 = worst.0.max((got - want).abs());
            let (y, w) = (i as f32 / 200_000.0, 1.0 - i as f32 / 200_000.0);
            for (y, x) in [(y, w), (w, y), (y * 1e-5, 1.0), (1.0, y * 1e-5)] {
                let (got, want) = (one(atan2_positive(splat1(y), splat1(x))), y.atan2(x));
                assert!(
                    (got - want).abs() <= 1e-9 || ulps(got, want) <= 2.0,
                    "atan2({y}, {x}): {got} against libm's {want}"
                );
                worst.1 = worst.1.max((got - want).abs());
            }
        }
        assert_eq!(one(atan2_positive(splat1(0.0), splat1(0.0))), 0.0);
        assert!(worst.0 < 2e-7 && worst.1 < 3e-7, "{worst:?}");
    }

    /// Every function with a body in `simd.rs` is `#[inline(always)]`: an
    /// outlined one (as the trait's provided `transpose_in_as` was) is
    /// compiled without the kernel's `#[target_feature]`, so each intrinsic
    /// inside it becomes a call through memory. That made the sampler 3×
    /// slower on the Fox (docs/experiments.md, 2026-12-21).
    #[test]
    fn every_lane_function_is_inlined_into_its_kernel() {
        let src = include_str!("simd.rs");
        let lines: Vec<&str> = src.lines().collect();
        let mut outlined = Vec::new();
        for (i, line) in lines.iter().enumerate() {
            let t = line.trim_start();
            let Some(at) = t.find("fn ") else { continue };
            if t.starts_with("//") || !t[at + 3..].starts_with(|c: char| c.is_ascii_lowercase()) {
                continue;
            }
            // The signature ends in `{` (a body) or `;` (a declaration).
            let body = lines[i..]
                .iter()
                .map(|l| l.trim_end())
                .find(|l| l.ends_with('{') || l.ends_with(';'))
                .is_some_and(|l| l.ends_with('{'));
            if body && lines[i - 1].trim() != "#[inline(always)]" {
                outlined.push(format!("simd.rs:{}: {}", i + 1, t));
            }
        }
        assert!(
            outlined.is_empty(),
            "not #[inline(always)]:\n{}",
            outlined.join("\n")
        );
    }
}

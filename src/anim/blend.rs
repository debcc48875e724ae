//! Blending several clips into one pose: weighted layers, additive layers,
//! crossfades and their clocks. Pure math on translation / rotation / scale
//! values, in f64 (the reference) and in f32 operation for operation as
//! `shaders/mix.wgsl` does it.
//!
//! # Normal layers, per channel
//! A node's path (translation, rotation or scale) blends only the layers
//! that animate it; the node's rest pose fills what weight they leave.
//! - [`BlendMode::Slerp`] (three.js `PropertyMixer`, as Bevy): the first
//!   layer is copied; each next one is slerped (rotations, shortest arc) or
//!   lerped into the result by `w / Σw` so far; if `Σw < 1` the rest pose is
//!   mixed in by `1 − Σw`.
//! - [`BlendMode::Nlerp`] (ozz `BlendingJob`): the normalised weighted sum,
//!   each quaternion flipped into the first layer's hemisphere; below
//!   [`NLERP_THRESHOLD`] of total weight the rest pose adds the difference.
//!
//! # Additive layers (ozz's local-space convention)
//! Applied after the normal layers, in order, each against its reference
//! pose `(t_r, q_r, s_r)`: `q ← q · (q_r⁻¹ · q_a)^w`, `t ← t + w·(t_a − t_r)`,
//! `s ← s ⊙ (s_a ⊘ s_r)^w`.

use glam::{DQuat, DVec3, Vec3, Vec4};

/// How normal layers combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
pub enum BlendMode {
    /// three.js / Bevy: successive slerps by `w / Σw`, the rest pose filling
    /// below a total weight of 1.
    #[default]
    Slerp,
    /// ozz: normalised weighted sum, hemisphere-flipped to the first layer;
    /// the rest pose fills below a total weight of [`NLERP_THRESHOLD`].
    Nlerp,
}

impl BlendMode {
    pub fn code(self) -> u32 {
        match self {
            BlendMode::Slerp => 0,
            BlendMode::Nlerp => 1,
        }
    }
}

/// ozz `BlendingJob::threshold`'s default.
pub const NLERP_THRESHOLD: f64 = 0.1;

/// At most this many layers (normal and additive) a placement plays.
pub const MAX_LAYERS: usize = 8;

/// A weight that ramps linearly from `from` (at global time `start` and
/// before) to `to` (at `end` and after); constant where they are equal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weight {
    pub from: f64,
    pub to: f64,
    pub start: f64,
    pub end: f64,
}

impl Weight {
    pub fn constant(w: f64) -> Weight {
        Weight {
            from: w,
            to: w,
            start: 0.0,
            end: 0.0,
        }
    }

    pub fn at(&self, t: f64) -> f64 {
        if t <= self.start || self.from == self.to {
            self.from
        } else if t >= self.end {
            self.to
        } else {
            self.from + (self.to - self.from) * ((t - self.start) / (self.end - self.start))
        }
    }
}

/// A layer's clock: the time its clip is sampled at (before each
/// placement's own time map and the clip's wrap) at global time `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Clock {
    /// Starts at global time `start`: `t − start`.
    From(f64),
    /// A synchronised crossfade from a clip of duration `from` to one of
    /// duration `to`, over `start .. start + length`: one normalised phase
    /// that advances at `1/from` per second before, at a rate going linearly
    /// to `1/to` during, and at `1/to` after; the layer plays its clip
    /// (`which`: 0 the outgoing, 1 the incoming) at that phase.
    Sync {
        from: f64,
        to: f64,
        start: f64,
        length: f64,
        which: u8,
    },
}

impl Clock {
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            Clock::From(s) => t - s,
            Clock::Sync {
                from,
                to,
                start,
                length,
                which,
            } => {
                let (ra, rb) = (1.0 / from.max(1e-9), 1.0 / to.max(1e-9));
                let phase = if t <= start {
                    t * ra
                } else if t <= start + length && length > 0.0 {
                    let u = (t - start) / length;
                    start * ra + length * (u * ra + 0.5 * u * u * (rb - ra))
                } else {
                    start * ra + length * 0.5 * (ra + rb) + (t - start - length) * rb
                };
                phase * if which == 0 { from } else { to }
            }
        }
    }
}

/// One path's inputs from the normal layers animating it: `(weight, value)`
/// in layer order, zero weights left out.
pub fn blend_rotation_f64(mode: BlendMode, inputs: &[(f64, DQuat)], rest: DQuat) -> DQuat {
    match mode {
        BlendMode::Slerp => {
            let mut cw = 0.0;
            let mut r = rest;
            for &(w, q) in inputs {
                if cw == 0.0 {
                    r = q;
                    cw = w;
                } else {
                    cw += w;
                    r = slerp_short_f64(r, q, w / cw);
                }
            }
            if cw == 0.0 {
                rest
            } else if cw < 1.0 {
                slerp_short_f64(r, rest, 1.0 - cw)
            } else {
                r
            }
        }
        BlendMode::Nlerp => {
            let Some(&(_, first)) = inputs.first() else {
                return rest;
            };
            let mut acc = DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0);
            let mut cw = 0.0;
            for &(w, q) in inputs {
                acc += q * if first.dot(q) < 0.0 { -w } else { w };
                cw += w;
            }
            if cw < NLERP_THRESHOLD {
                let r = if first.dot(rest) < 0.0 { -rest } else { rest };
                acc += r * (NLERP_THRESHOLD - cw);
            }
            acc.normalize()
        }
    }
}

/// [`blend_rotation_f64`] for translations and scales (lerps).
pub fn blend_vector_f64(mode: BlendMode, inputs: &[(f64, DVec3)], rest: DVec3) -> DVec3 {
    match mode {
        BlendMode::Slerp => {
            let mut cw = 0.0;
            let mut r = rest;
            for &(w, v) in inputs {
                if cw == 0.0 {
                    r = v;
                    cw = w;
                } else {
                    cw += w;
                    r = r.lerp(v, w / cw);
                }
            }
            if cw == 0.0 {
                rest
            } else if cw < 1.0 {
                r.lerp(rest, 1.0 - cw)
            } else {
                r
            }
        }
        BlendMode::Nlerp => {
            if inputs.is_empty() {
                return rest;
            }
            let mut acc = DVec3::ZERO;
            let mut cw = 0.0;
            for &(w, v) in inputs {
                acc += v * w;
                cw += w;
            }
            if cw < NLERP_THRESHOLD {
                acc += rest * (NLERP_THRESHOLD - cw);
                cw = NLERP_THRESHOLD;
            }
            acc / cw
        }
    }
}

/// Shortest-arc slerp from `a` to `b` by `u`.
pub fn slerp_short_f64(a: DQuat, b: DQuat, u: f64) -> DQuat {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    let theta = 2.0 * (a - b).length().atan2((a + b).length());
    if theta < 1e-12 {
        return (a + (b - a) * u).normalize();
    }
    let s = theta.sin();
    a * (((1.0 - u) * theta).sin() / s) + b * ((u * theta).sin() / s)
}

/// The additive rotation `q · (q_r⁻¹ · q_a)^w`.
pub fn add_rotation_f64(q: DQuat, w: f64, reference: DQuat, qa: DQuat) -> DQuat {
    let delta = reference.conjugate() * qa;
    (q * slerp_short_f64(DQuat::IDENTITY, delta, w)).normalize()
}

/// The additive translation `t + w·(t_a − t_r)`.
pub fn add_translation_f64(t: DVec3, w: f64, reference: DVec3, ta: DVec3) -> DVec3 {
    t + (ta - reference) * w
}

/// The additive scale `s ⊙ (s_a ⊘ s_r)^w`, the power taken on the ratio's
/// magnitude with its sign kept; a zero reference component leaves that
/// component as it is.
pub fn add_scale_f64(s: DVec3, w: f64, reference: DVec3, sa: DVec3) -> DVec3 {
    let f = |s: f64, r: f64, a: f64| {
        if r == 0.0 {
            return s;
        }
        let ratio = a / r;
        s * ratio.signum() * ratio.abs().powf(w)
    };
    DVec3::new(
        f(s.x, reference.x, sa.x),
        f(s.y, reference.y, sa.y),
        f(s.z, reference.z, sa.z),
    )
}

// ---- f32, as shaders/mix.wgsl ------------------------------------------

/// [`slerp_short_f64`] in f32, as the shader (`2·atan2(|a−b|, |a+b|)`, the
/// normalised lerp below 1e-6).
pub fn slerp_short_f32(a: Vec4, b: Vec4, u: f32) -> Vec4 {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    let theta = 2.0 * (a - b).length().atan2((a + b).length());
    if theta < 1e-6 {
        return (a + (b - a) * u).normalize();
    }
    let s = theta.sin();
    a * (((1.0 - u) * theta).sin() / s) + b * ((u * theta).sin() / s)
}

/// [`blend_rotation_f64`] in f32; `inputs` as there.
pub fn blend_rotation_f32(mode: BlendMode, inputs: &[(f32, Vec4)], rest: Vec4) -> Vec4 {
    match mode {
        BlendMode::Slerp => {
            let mut cw = 0.0f32;
            let mut r = rest;
            for &(w, q) in inputs {
                if cw == 0.0 {
                    r = q;
                    cw = w;
                } else {
                    cw += w;
                    r = slerp_short_f32(r, q, w / cw);
                }
            }
            if cw == 0.0 {
                rest
            } else if cw < 1.0 {
                slerp_short_f32(r, rest, 1.0 - cw)
            } else {
                r
            }
        }
        BlendMode::Nlerp => {
            let Some(&(_, first)) = inputs.first() else {
                return rest;
            };
            let mut acc = Vec4::ZERO;
            let mut cw = 0.0f32;
            for &(w, q) in inputs {
                acc += q * if first.dot(q) < 0.0 { -w } else { w };
                cw += w;
            }
            let t = NLERP_THRESHOLD as f32;
            if cw < t {
                let r = if first.dot(rest) < 0.0 { -rest } else { rest };
                acc += r * (t - cw);
            }
            acc.normalize()
        }
    }
}

/// [`blend_vector_f64`] in f32.
pub fn blend_vector_f32(mode: BlendMode, inputs: &[(f32, Vec3)], rest: Vec3) -> Vec3 {
    match mode {
        BlendMode::Slerp => {
            let mut cw = 0.0f32;
            let mut r = rest;
            for &(w, v) in inputs {
                if cw == 0.0 {
                    r = v;
                    cw = w;
                } else {
                    cw += w;
                    r = r + (v - r) * (w / cw);
                }
            }
            if cw == 0.0 {
                rest
            } else if cw < 1.0 {
                r + (rest - r) * (1.0 - cw)
            } else {
                r
            }
        }
        BlendMode::Nlerp => {
            if inputs.is_empty() {
                return rest;
            }
            let mut acc = Vec3::ZERO;
            let mut cw = 0.0f32;
            for &(w, v) in inputs {
                acc += v * w;
                cw += w;
            }
            let t = NLERP_THRESHOLD as f32;
            if cw < t {
                acc += rest * (t - cw);
                cw = t;
            }
            acc / cw
        }
    }
}

/// Quaternion product `a·b` as the shader writes it (`[x, y, z, w]`).
pub fn quat_mul_f32(a: Vec4, b: Vec4) -> Vec4 {
    let (av, bv) = (a.truncate(), b.truncate());
    (bv * a.w + av * b.w + av.cross(bv)).extend(a.w * b.w - av.dot(bv))
}

/// [`add_rotation_f64`] in f32.
pub fn add_rotation_f32(q: Vec4, w: f32, reference: Vec4, qa: Vec4) -> Vec4 {
    let conj = Vec4::new(-reference.x, -reference.y, -reference.z, reference.w);
    let delta = quat_mul_f32(conj, qa);
    quat_mul_f32(q, slerp_short_f32(Vec4::W, delta, w)).normalize()
}

/// [`add_translation_f64`] in f32.
pub fn add_translation_f32(t: Vec3, w: f32, reference: Vec3, ta: Vec3) -> Vec3 {
    t + (ta - reference) * w
}

/// [`add_scale_f64`] in f32 (the power as `exp2(w·log2|r|)`, as WGSL's `pow`).
pub fn add_scale_f32(s: Vec3, w: f32, reference: Vec3, sa: Vec3) -> Vec3 {
    let f = |s: f32, r: f32, a: f32| {
        if r == 0.0 {
            return s;
        }
        let ratio = a / r;
        let sign = if ratio < 0.0 { -1.0 } else { 1.0 };
        s * sign * (w * ratio.abs().log2()).exp2()
    };
    Vec3::new(
        f(s.x, reference.x, sa.x),
        f(s.y, reference.y, sa.y),
        f(s.z, reference.z, sa.z),
    )
}

/// One clip a blended property (a material's or a lens's number, not a
/// node's path) plays: its clip time and weight, and for an additive layer
/// the reference (clip, clip time) its delta is taken against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PropertyLayer {
    pub clip: usize,
    pub time: f64,
    pub weight: f64,
    pub reference: Option<(usize, f64)>,
}

impl PropertyLayer {
    /// One clip at `time`, whole: what a placement without layers plays.
    pub fn single(clip: usize, time: f64) -> PropertyLayer {
        PropertyLayer {
            clip,
            time,
            weight: 1.0,
            reference: None,
        }
    }
}

/// A property's value under `layers`, as translations blend: the normal
/// layers whose clips animate it (`value(clip, time)`, `None` where a clip
/// does not) by [`blend_vector_f64`], its static value `rest` filling what
/// weight they leave; then each additive layer adds `w·(v − v_ref)`, `v_ref`
/// its reference clip's value at the reference time (the static value
/// where that clip does not animate it). Values are as long as `rest`.
pub fn blend_property_f64(
    mode: BlendMode,
    layers: &[PropertyLayer],
    rest: &[f64],
    value: impl Fn(usize, f64) -> Option<Vec<f64>>,
) -> Vec<f64> {
    let normal: Vec<(f64, Vec<f64>)> = (layers.iter())
        .filter(|l| l.reference.is_none() && l.weight != 0.0)
        .filter_map(|l| Some((l.weight, value(l.clip, l.time)?)))
        .collect();
    let mut out = Vec::with_capacity(rest.len());
    for j in (0..rest.len()).step_by(3) {
        let at = |v: &[f64]| {
            DVec3::from_array(std::array::from_fn(|c| {
                v.get(j + c).copied().unwrap_or(0.0)
            }))
        };
        let inputs: Vec<(f64, DVec3)> = normal.iter().map(|(w, v)| (*w, at(v))).collect();
        out.extend_from_slice(&blend_vector_f64(mode, &inputs, at(rest)).to_array());
    }
    out.truncate(rest.len());
    for l in layers.iter().filter(|l| l.weight != 0.0) {
        let Some((clip, time)) = l.reference else {
            continue;
        };
        let Some(v) = value(l.clip, l.time) else {
            continue;
        };
        let r = value(clip, time).unwrap_or_else(|| rest.to_vec());
        for (o, (a, b)) in out.iter_mut().zip(v.iter().zip(&r)) {
            *o += l.weight * (a - b);
        }
    }
    out
}

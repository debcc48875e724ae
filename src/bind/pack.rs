//! How a channel's keys are packed for the GPU sampler
//! (`shaders/sample.wgsl`), and the f32 sampler of that packing, the
//! shader's operations in its order.
//!
//! Values are stored as raw 32-bit words, four to a vec4 (one load on the
//! GPU). With `--compress-keys` ([`Keys::Compressed`]) unit quaternions are
//! stored as *smallest three* (the largest component dropped and made
//! positive, the other three as 16-bit fractions of `1/√2`, and its index:
//! 64 bits) and translations as four half floats (64 bits), two values to a
//! vec4; [`Packed::key_error`] measures what that costs.

use glam::{DVec4, Vec4};
use half::f16;

use crate::anim::{Channel, Interpolation, Path, sample};

/// The packing codes ([`super::GpuChannel::interpolation`]; the same numbers
/// in `shaders/sample.wgsl`), values per key in brackets, each value a vec4
/// of f32 (or, with [`COMPRESSED`], a half vec4 of two words: `½`):
/// - `STEP` [v], `LERP` [v] (translation and scale), `CUBIC` [in, v, out]
///   (CUBICSPLINE and FITTED);
/// - `SLERP` [q, arc]: LINEAR rotation, each key flipped into its
///   predecessor's hemisphere, so every interval is the shortest arc;
/// - `SQUAD` [a, q, b, arcs].
///
/// Compressed: `STEP`, `LERP`, `CUBIC` translations [½ v] (or three);
/// `STEP` rotation [½ q]; `SLERP` [½ q, ½ arc]; `SQUAD` [½ q, ½ b],
/// [arcs], [½ a, ½ unused].
///
/// An arc is what `slerp_arc` would compute from the interval's two ends,
/// done once at bind time in f64: `(θ, 1/sin θ)`, for SQUAD both of the
/// interval's fixed slerps `(θ_q, 1/sin θ_q, θ_ab, 1/sin θ_ab)`; so those
/// slerps cost two sines each per sample instead of two square roots, an
/// atan2 and three sines.
pub mod code {
    pub const STEP: u32 = 0;
    pub const LERP: u32 = 1;
    pub const CUBIC: u32 = 2;
    pub const SQUAD: u32 = 3;
    pub const SLERP: u32 = 4;
    /// Added to a code: the channel's values are compressed.
    pub const COMPRESSED: u32 = 8;
}

/// Whether key values are stored as authored (in f32) or compressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Keys {
    #[default]
    Full,
    /// Smallest-three rotations and half-float translations (off by
    /// default; `--compress-keys`).
    Compressed,
}

/// One channel packed.
#[derive(Debug, Clone, PartialEq)]
pub struct Packed {
    pub code: u32,
    pub key_count: usize,
    pub values: Vec<[u32; 4]>,
    /// Largest error compression adds to the sampled value anywhere in the
    /// clip, from the measured error of every stored value: an angle
    /// (radians) for rotations, a distance for translations. 0 uncompressed.
    pub key_error: f64,
}

/// The value a channel holds at every time, if its keys all hold the same
/// (and a cubic's tangents are zero).
fn constant_value(ch: &Channel) -> Option<DVec4> {
    let per = ch.interpolation.values_per_key();
    let v = ch.values.get(if per == 3 { 1 } else { 0 })?;
    let same = (0..ch.times.len()).all(|k| {
        if per == 3 {
            ch.values[3 * k + 1] == *v
                && ch.values[3 * k] == DVec4::ZERO
                && ch.values[3 * k + 2] == DVec4::ZERO
        } else {
            ch.values[k] == *v
        }
    });
    same.then_some(*v)
}

/// `(θ, 1/sin θ)` of the great arc from `a` to `b`, as
/// [`sample::f64s::slerp_arc`] measures it; `1/sin θ = 0` below its
/// normalised-lerp threshold.
fn arc(a: DVec4, b: DVec4) -> [f32; 2] {
    let theta = 2.0 * (a - b).length().atan2((a + b).length());
    [
        theta as f32,
        if theta < 1e-6 {
            0.0
        } else {
            (1.0 / theta.sin()) as f32
        },
    ]
}

fn words(v: [f32; 4]) -> [u32; 4] {
    v.map(f32::to_bits)
}

fn full(v: DVec4) -> [u32; 4] {
    words(v.as_vec4().to_array())
}

/// Smallest three: the three smaller components of `q` (made to have a
/// positive largest one) as 16-bit fractions of `1/√2`, the largest's index
/// (bits 16–17 of the second word) and whether `q` was negated for it (bit
/// 18), so the decoded value keeps the authored sign: the packed arcs and
/// SQUAD's nested slerps depend on it.
fn encode_quat(q: DVec4) -> [u32; 2] {
    let q = q.normalize();
    let a = q.to_array();
    let m = (0..4)
        .max_by(|&i, &j| a[i].abs().total_cmp(&a[j].abs()))
        .unwrap_or(3);
    let negate = a[m] < 0.0;
    let q = if negate { -q } else { q }.to_array();
    let mut c = [0u32; 3];
    let mut n = 0;
    for (i, &x) in q.iter().enumerate() {
        if i != m {
            let s = (x * std::f64::consts::SQRT_2 * 32767.0)
                .round()
                .clamp(-32767.0, 32767.0);
            c[n] = (s as i16) as u16 as u32;
            n += 1;
        }
    }
    [
        c[0] | c[1] << 16,
        c[2] | (m as u32) << 16 | (negate as u32) << 18,
    ]
}

/// The inverse of [`encode_quat`], as the shader does it.
fn decode_quat(w: [u32; 2]) -> Vec4 {
    const K: f32 = 1.0 / (32767.0 * std::f32::consts::SQRT_2);
    let c = [
        (w[0] as u16 as i16) as f32 * K,
        ((w[0] >> 16) as u16 as i16) as f32 * K,
        (w[1] as u16 as i16) as f32 * K,
    ];
    let l = (1.0 - c[0] * c[0] - c[1] * c[1] - c[2] * c[2])
        .max(0.0)
        .sqrt();
    let q = match (w[1] >> 16) & 3 {
        0 => Vec4::new(l, c[0], c[1], c[2]),
        1 => Vec4::new(c[0], l, c[1], c[2]),
        2 => Vec4::new(c[0], c[1], l, c[2]),
        _ => Vec4::new(c[0], c[1], c[2], l),
    };
    if w[1] & 1 << 18 != 0 { -q } else { q }
}

fn encode_half(v: DVec4) -> [u32; 2] {
    let h = v.to_array().map(|x| f16::from_f64(x).to_bits() as u32);
    [h[0] | h[1] << 16, h[2] | h[3] << 16]
}

/// Four half floats, as the shader's `unpack2x16float` reads them.
fn decode_half(w: [u32; 2]) -> Vec4 {
    let h = |x: u32| f16::from_bits(x as u16).to_f32();
    Vec4::new(h(w[0]), h(w[0] >> 16), h(w[1]), h(w[1] >> 16))
}

/// Two compressed values in one vec4.
fn pair(a: [u32; 2], b: [u32; 2]) -> [u32; 4] {
    [a[0], a[1], b[0], b[1]]
}

/// Half-vec4 units, two to a vec4.
fn pairs(units: impl IntoIterator<Item = [u32; 2]>) -> Vec<[u32; 4]> {
    let units: Vec<[u32; 2]> = units.into_iter().collect();
    units
        .chunks(2)
        .map(|c| pair(c[0], *c.get(1).unwrap_or(&[0; 2])))
        .collect()
}

/// Each key flipped into its predecessor's hemisphere.
fn continuous(v: &[DVec4]) -> Vec<DVec4> {
    let mut q: Vec<DVec4> = Vec::with_capacity(v.len());
    for &x in v {
        let x = match q.last() {
            Some(&p) if p.dot(x) < 0.0 => -x,
            _ => x,
        };
        q.push(x);
    }
    q
}

/// Packs one channel (see [`code`]); a channel that holds one value is one
/// STEP key. Compression applies to translations (unless a value is past
/// half range) and to rotations other than CUBICSPLINE and FITTED, whose
/// tangents are not unit quaternions.
pub fn pack(ch: &Channel, keys: Keys) -> Packed {
    let rotation = ch.path == Path::Rotation;
    if let Some(v) = constant_value(ch) {
        let c = keys == Keys::Compressed && compressible(ch.path, &[v]);
        return if c {
            let (w, e) = squeeze(rotation, v);
            Packed {
                code: code::STEP | code::COMPRESSED,
                key_count: 1,
                values: vec![pair(w, [0; 2])],
                key_error: e,
            }
        } else {
            Packed {
                code: code::STEP,
                key_count: 1,
                values: vec![full(v)],
                key_error: 0.0,
            }
        };
    }
    let n = ch.times.len();
    let v: Vec<DVec4> = match ch.interpolation {
        Interpolation::Linear if rotation => continuous(&ch.values),
        _ => ch.values.clone(),
    };
    let base = match ch.interpolation {
        Interpolation::Step => code::STEP,
        Interpolation::Linear if rotation => code::SLERP,
        Interpolation::Linear => code::LERP,
        Interpolation::CubicSpline | Interpolation::Fitted => code::CUBIC,
        Interpolation::Squad => code::SQUAD,
    };
    let compress =
        keys == Keys::Compressed && compressible(ch.path, &v) && !(rotation && base == code::CUBIC);
    if !compress {
        let values = match base {
            code::SLERP => (0..n)
                .flat_map(|k| {
                    let [t, r] = if k + 1 < n {
                        arc(v[k], v[k + 1])
                    } else {
                        [0.0; 2]
                    };
                    [full(v[k]), words([t, r, 0.0, 0.0])]
                })
                .collect(),
            code::SQUAD => (0..n)
                .flat_map(|k| {
                    let arcs = squad_arcs(&v, k);
                    [
                        full(v[3 * k]),
                        full(v[3 * k + 1]),
                        full(v[3 * k + 2]),
                        words(arcs),
                    ]
                })
                .collect(),
            _ => v.iter().map(|&x| full(x)).collect(),
        };
        return Packed {
            code: base,
            key_count: n,
            values,
            key_error: 0.0,
        };
    }
    // Compressed: each value quantised, the arcs measured between the
    // decoded values, and the error measured against the authored ones.
    let (w, errs): (Vec<[u32; 2]>, Vec<f64>) = v.iter().map(|&x| squeeze(rotation, x)).unzip();
    let d: Vec<DVec4> = w
        .iter()
        .map(|&w| {
            if rotation {
                decode_quat(w)
            } else {
                decode_half(w)
            }
            .as_dvec4()
        })
        .collect();
    let delta = errs.iter().fold(0.0f64, |a, &b| a.max(b));
    let (values, key_error) = match base {
        code::SLERP => {
            let values = (0..n)
                .map(|k| {
                    let [t, r] = if k + 1 < n {
                        arc(d[k], d[k + 1])
                    } else {
                        [0.0; 2]
                    };
                    pair(w[k], [t.to_bits(), r.to_bits()])
                })
                .collect();
            (values, delta * spread(&d, 1))
        }
        code::SQUAD => {
            let values = (0..n)
                .flat_map(|k| {
                    [
                        pair(w[3 * k + 1], w[3 * k + 2]),
                        words(squad_arcs(&d, k)),
                        pair(w[3 * k], [0; 2]),
                    ]
                })
                .collect();
            // Three nested slerps, each stretching an error by at most its
            // spread; the outer one's ends are within the inner arcs.
            let s = spread(&d, 3);
            (values, delta * s * s * s)
        }
        code::CUBIC => {
            // Hermite: the basis on the values sums to 1, the two on the
            // tangents (scaled by the interval h) to at most 8/27 in size.
            let h = ch.times.windows(2).map(|t| t[1] - t[0]).fold(0.0, f64::max);
            let (mut dv, mut dm) = (0.0f64, 0.0f64);
            for (i, &e) in errs.iter().enumerate() {
                if i % 3 == 1 {
                    dv = dv.max(e);
                } else {
                    dm = dm.max(e);
                }
            }
            (pairs(w), dv + 8.0 / 27.0 * h * dm)
        }
        _ => (pairs(w), delta),
    };
    Packed {
        code: base | code::COMPRESSED,
        key_count: n,
        values,
        key_error,
    }
}

/// Whether a path's values can be compressed: rotations always,
/// translations within half-float range, scales never.
fn compressible(path: Path, v: &[DVec4]) -> bool {
    match path {
        Path::Rotation => true,
        Path::Translation => v
            .iter()
            .all(|x| x.truncate().abs().max_element() <= f16::MAX.to_f64()),
        Path::Scale => false,
    }
}

/// A value compressed, and its measured error (angle or distance).
fn squeeze(rotation: bool, v: DVec4) -> ([u32; 2], f64) {
    if rotation {
        let w = encode_quat(v);
        let e = crate::anim::spline::rotation_angle(decode_quat(w).as_dvec4(), v);
        (w, e)
    } else {
        let w = encode_half(v);
        (w, (decode_half(w).as_dvec4() - v).truncate().length())
    }
}

/// SQUAD's two arcs of interval `k` (`[a, q, b]` per key), zero at the last key.
fn squad_arcs(v: &[DVec4], k: usize) -> [f32; 4] {
    if 3 * k + 4 >= v.len() {
        return [0.0; 4];
    }
    let [tq, rq] = arc(v[3 * k + 1], v[3 * k + 4]);
    let [ts, rs] = arc(v[3 * k + 2], v[3 * k + 3]);
    [tq, rq, ts, rs]
}

/// How much a slerp between two of these unit values (`per` values a key,
/// consecutive ones paired) can stretch an error of its ends: the sum of
/// its weights, at most `1/cos(θ/2)` for an arc θ, over the widest arc
/// between any two values of adjacent keys.
fn spread(d: &[DVec4], per: usize) -> f64 {
    let widest = d
        .windows(2 * per)
        .flat_map(|w| (0..per).flat_map(move |i| (0..per).map(move |j| (w[i], w[per + j]))))
        .chain(d.windows(2).map(|w| (w[0], w[1])))
        .map(|(a, b)| 2.0 * (a - b).length().atan2((a + b).length()))
        .fold(0.0f64, f64::max);
    1.0 / (0.5 * widest).cos().max(0.05)
}

/// Slerp along an arc measured at bind time ([`arc`]).
fn slerp_known(a: Vec4, b: Vec4, u: f32, theta: f32, inv_sin: f32) -> Vec4 {
    if inv_sin == 0.0 {
        return (a + (b - a) * u).normalize();
    }
    a * (((1.0 - u) * theta).sin() * inv_sin) + b * ((u * theta).sin() * inv_sin)
}

fn f32s(w: [u32; 4]) -> Vec4 {
    Vec4::from_array(w.map(f32::from_bits))
}

/// The `i`-th value of a packed channel: its `i`-th vec4 or, compressed,
/// its `i`-th half-vec4 unit decoded.
#[inline]
fn operand(values: &[[u32; 4]], compressed: bool, rotation: bool, i: usize) -> Vec4 {
    if !compressed {
        return f32s(values[i]);
    }
    let w = values[i / 2];
    let w = if i.is_multiple_of(2) {
        [w[0], w[1]]
    } else {
        [w[2], w[3]]
    };
    if rotation {
        decode_quat(w)
    } else {
        decode_half(w)
    }
}

/// The value a channel holds at key `k`: what it samples at `tₖ`, and
/// where it holds (its last key, or a STEP).
#[inline]
pub(super) fn held(values: &[[u32; 4]], code: u32, rotation: bool, k: usize) -> Vec4 {
    let c = code & code::COMPRESSED != 0;
    let i = match (code & !code::COMPRESSED, c) {
        (code::CUBIC, _) => 3 * k + 1,
        (code::SLERP, _) => 2 * k,
        (code::SQUAD, false) => 4 * k + 1,
        (code::SQUAD, true) => 6 * k,
        _ => k,
    };
    operand(values, c, rotation, i)
}

/// What interval `k` (between keys `k` and `k + 1`) of a LERP, CUBIC, SLERP
/// or SQUAD channel interpolates: `[from, to]` for LERP; the values and
/// their tangents scaled by the interval, `[vₖ, hmₖ, vₖ₊₁, hmₖ₊₁]`, for
/// CUBIC; the ends and their arc `(θ, 1/sin θ)` for SLERP; the ends of
/// SQUAD's two inner slerps, `[qₖ, qₖ₊₁, bₖ, aₖ₊₁]`, and their arcs
/// `(θ_q, 1/sin θ_q, θ_ab, 1/sin θ_ab)`. The first is [`held`]`(k)`.
#[inline]
pub(super) fn operands(
    times: &[f32],
    values: &[[u32; 4]],
    code: u32,
    rotation: bool,
    k: usize,
) -> ([Vec4; 4], Vec4) {
    let c = code & code::COMPRESSED != 0;
    let v = |i: usize| operand(values, c, rotation, i);
    let z = Vec4::ZERO;
    match (code & !code::COMPRESSED, c) {
        (code::LERP, _) => ([v(k), v(k + 1), z, z], z),
        (code::CUBIC, _) => {
            let h = times[k + 1] - times[k];
            (
                [
                    v(3 * k + 1),
                    v(3 * k + 2) * h,
                    v(3 * k + 4),
                    v(3 * k + 3) * h,
                ],
                z,
            )
        }
        (code::SLERP, false) => ([v(2 * k), v(2 * k + 2), z, z], f32s(values[2 * k + 1])),
        (code::SLERP, true) => {
            let a = f32s(values[k]);
            (
                [v(2 * k), v(2 * k + 2), z, z],
                Vec4::new(a.z, a.w, 0.0, 0.0),
            )
        }
        (code::SQUAD, false) => (
            [v(4 * k + 1), v(4 * k + 5), v(4 * k + 2), v(4 * k + 4)],
            f32s(values[4 * k + 3]),
        ),
        (code::SQUAD, true) => (
            [v(6 * k), v(6 * k + 6), v(6 * k + 1), v(6 * k + 10)],
            f32s(values[3 * k + 1]),
        ),
        _ => ([held(values, code, rotation, k), z, z, z], z),
    }
}

/// One packed channel sampled in f32 at clip time `t`: the operations of
/// `shaders/sample.wgsl`'s `sample`, in its order, one value at a time
/// (the reference for the batched sampler, [`super::batch`]). `values`
/// are the channel's vec4s of words.
pub fn sample_packed(
    times: &[f32],
    inv_dt: f32,
    values: &[[u32; 4]],
    code: u32,
    rotation: bool,
    t: f32,
) -> Vec4 {
    let (k, u) = sample::f32s::find_key_uniform(times, t, inv_dt);
    let base = code & !code::COMPRESSED;
    let out = if k + 1 >= times.len() || u == 0.0 || base == code::STEP {
        held(values, code, rotation, k)
    } else {
        let ([a, b, c, d], arc) = operands(times, values, code, rotation, k);
        match base {
            code::LERP => a + (b - a) * u,
            code::CUBIC => sample::f32s::hermite(a, b, c, d, u),
            code::SLERP => slerp_known(a, b, u, arc.x, arc.y),
            code::SQUAD => {
                let q = slerp_known(a, b, u, arc.x, arc.y);
                let s = slerp_known(c, d, u, arc.z, arc.w);
                sample::f32s::slerp_arc(q, s, 2.0 * u * (1.0 - u))
            }
            _ => unreachable!("packing code {code}"),
        }
    };
    if rotation { out.normalize() } else { out }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::anim::{sample::sample_f64, spline};
    use glam::{DQuat, DVec3};

    fn axis_angle(x: f64, y: f64, z: f64, deg: f64) -> DVec4 {
        let q = DQuat::from_axis_angle(DVec3::new(x, y, z).normalize(), deg.to_radians());
        DVec4::from(q.to_array())
    }

    /// Keys whose neighbours lie in the opposite hemisphere, a zero-angle
    /// interval and a 179° one.
    fn channels() -> Vec<Channel> {
        let keys = vec![
            axis_angle(1.0, 0.0, 0.0, 20.0),
            -axis_angle(1.0, 0.2, 0.0, 70.0),
            -axis_angle(1.0, 0.2, 0.0, 70.0),
            axis_angle(0.0, 1.0, 0.3, 179.0),
            -axis_angle(0.3, 1.0, 0.0, -40.0),
        ];
        let times = vec![0.0, 0.5, 1.0, 1.5, 2.0];
        let linear = Channel {
            node: 0,
            path: Path::Rotation,
            interpolation: Interpolation::Linear,
            times: times.clone(),
            values: keys.clone(),
            fit: None,
        };
        let squad = Channel {
            interpolation: Interpolation::Squad,
            values: spline::squad_values(&times, &keys),
            ..linear.clone()
        };
        let step = Channel {
            interpolation: Interpolation::Step,
            ..linear.clone()
        };
        let moves: Vec<DVec4> = (0..5)
            .map(|k| DVec4::new(k as f64 * 1.37 - 2.0, (k * k) as f64 * 0.11, 30.0, 0.0))
            .collect();
        let translation = Channel {
            path: Path::Translation,
            values: moves.clone(),
            ..linear.clone()
        };
        let cubic = Channel {
            path: Path::Translation,
            interpolation: Interpolation::CubicSpline,
            values: moves.iter().flat_map(|&m| [m * 0.3, m, -m * 0.2]).collect(),
            ..linear.clone()
        };
        // A whole turn in 45° keys: the authored signs change hemisphere
        // across it, which the compressed keys must keep.
        let turn: Vec<DVec4> = (0..9)
            .map(|k| axis_angle(0.0, 1.0, 0.0, 45.0 * k as f64))
            .collect();
        let turn_times: Vec<f64> = (0..9).map(|k| k as f64 * 0.25).collect();
        let orbit = Channel {
            times: turn_times.clone(),
            values: turn.clone(),
            ..linear.clone()
        };
        let orbit_squad = Channel {
            interpolation: Interpolation::Squad,
            times: turn_times.clone(),
            values: spline::squad_values(&turn_times, &turn),
            ..linear.clone()
        };
        vec![linear, squad, step, translation, cubic, orbit, orbit_squad]
    }

    fn error(ch: &Channel, got: Vec4, t: f64) -> f64 {
        let want = sample_f64(ch, t);
        if ch.path == Path::Rotation {
            spline::rotation_angle(got.as_dvec4(), want)
        } else {
            (got.as_dvec4() - want).truncate().length()
        }
    }

    fn sampled(ch: &Channel, p: &Packed, t: f64) -> Vec4 {
        let times: Vec<f32> = ch.times.iter().map(|&t| t as f32).collect();
        sample_packed(
            &times,
            sample::uniform_rate(&times),
            &p.values,
            p.code,
            ch.path == Path::Rotation,
            t as f32,
        )
    }

    /// The packed f32 sampler (arcs measured at bind time, LINEAR keys
    /// flipped into one hemisphere) gives the f64 sampler's value on the
    /// authored keys, at and between every key.
    #[test]
    fn packed_values_are_the_f64_samplers() {
        for ch in channels() {
            let p = pack(&ch, Keys::Full);
            assert_eq!(p.key_error, 0.0);
            for i in 0..=80 {
                let t = i as f64 * 0.025;
                let e = error(&ch, sampled(&ch, &p, t), t);
                let bound = if ch.path == Path::Rotation {
                    2e-6
                } else {
                    2e-5
                };
                assert!(
                    e < bound,
                    "{:?} {:?} (code {}) at t = {t}: {e:e} from the f64 sampler",
                    ch.path,
                    ch.interpolation,
                    p.code
                );
            }
        }
    }

    /// Compressed keys stay within their own bound of the authored clip's
    /// f64 value, and take less room.
    #[test]
    fn compressed_values_stay_within_their_key_error() {
        for ch in channels() {
            let full = pack(&ch, Keys::Full);
            let p = pack(&ch, Keys::Compressed);
            assert_eq!(
                p.code,
                full.code | code::COMPRESSED,
                "{:?}",
                ch.interpolation
            );
            assert!(
                p.values.len() < full.values.len(),
                "{:?}: {} vec4 compressed, {} not",
                ch.interpolation,
                p.values.len(),
                full.values.len()
            );
            let limit = if ch.path == Path::Rotation {
                1e-3
            } else {
                0.05
            };
            assert!(
                p.key_error > 0.0 && p.key_error < limit,
                "{:?}: {}",
                ch.interpolation,
                p.key_error
            );
            let mut worst = 0.0f64;
            for i in 0..=80 {
                let t = i as f64 * 0.025;
                let e = error(&ch, sampled(&ch, &p, t), t);
                worst = worst.max(e);
                // The f32 evaluation's own error on top of the bound.
                let eval = if ch.path == Path::Rotation {
                    2e-6
                } else {
                    2e-5
                };
                assert!(
                    e <= p.key_error + eval,
                    "{:?} {:?} at t = {t}: {e:e} from the f64 value, bound {:e}",
                    ch.path,
                    ch.interpolation,
                    p.key_error
                );
            }
            assert!(worst > 0.0);
        }
    }

    /// A translation is compressed up to the largest half float (65504)
    /// and kept whole at 65520, which a half float rounds to infinity; either
    /// way it samples its keys.
    #[test]
    fn translations_past_half_float_range_stay_uncompressed() {
        let edge = f16::MAX.to_f64();
        let past = 65520.0;
        assert!(f16::from_f64(past).is_infinite() && !f16::from_f64(edge).is_infinite());
        for (last, compressed) in [(edge, true), (-edge, true), (past, false), (-past, false)] {
            let ch = Channel {
                node: 0,
                path: Path::Translation,
                interpolation: Interpolation::Linear,
                times: vec![0.0, 1.0],
                values: vec![
                    DVec4::new(1.0, 2.0, 3.0, 0.0),
                    DVec4::new(0.0, last, 0.0, 0.0),
                ],
                fit: None,
            };
            let p = pack(&ch, Keys::Compressed);
            assert_eq!(
                p.code & code::COMPRESSED != 0,
                compressed,
                "last key y = {last}: code {}",
                p.code
            );
            let got = sampled(&ch, &p, 1.0);
            assert_eq!(
                got.y as f64, last as f32 as f64,
                "key value at t = 1, y = {last}"
            );
            assert!(got.is_finite(), "{got}");
        }
    }

    /// Smallest three round-trips every largest-component position and
    /// sign within 16-bit precision.
    #[test]
    fn smallest_three_round_trips() {
        for m in 0..4 {
            for sign in [1.0, -1.0] {
                let mut a = [0.1, -0.2, 0.3, 0.05];
                a[m] = sign * 0.9;
                let q = DVec4::from_array(a).normalize();
                let d = decode_quat(encode_quat(q)).as_dvec4();
                let angle = spline::rotation_angle(d, q);
                assert!(
                    angle < 1e-4,
                    "largest at {m}, sign {sign}: {q} → {d}, {angle:e} rad"
                );
            }
        }
    }
}

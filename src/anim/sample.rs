//! The keyframe sampler, written once and instantiated for f64 (the
//! reference) and f32 (the same operations as `shaders/sample.wgsl`).
//!
//! Key lookup is `O(1)` for evenly spaced keys (a guess from the spacing,
//! moved to the exact bracket) and a binary search otherwise, never a
//! linear scan. Slerp uses the angle `θ = 2·atan2(|a−b|, |a+b|)` between the
//! two unit 4-vectors, accurate at every angle, and falls back to normalised
//! lerp only below `θ = 1e-6` where the two agree to ~1e-19.

macro_rules! sampler {
    ($name:ident, $f:ty, $v4:ty) => {
        pub mod $name {
            use crate::anim::{Interpolation, Path};

            type F = $f;
            type V4 = $v4;

            /// Index of the key at or before `t` and the fraction `u` into
            /// the interval after it; `u = 0` outside the key range.
            pub fn find_key(times: &[F], t: F) -> (usize, F) {
                find_key_uniform(times, t, 0.0)
            }

            /// [`find_key`] in `O(1)` for keys about `1 / inv_dt` apart
            /// (`inv_dt > 0`, see [`super::uniform_rate`]); `inv_dt = 0`:
            /// binary search. The key is [`bracket`]'s.
            #[inline(always)]
            pub fn find_key_uniform(times: &[F], t: F, inv_dt: F) -> (usize, F) {
                match bracket(times, t, inv_dt) {
                    (k, true) => (k, (t - times[k]) / (times[k + 1] - times[k])),
                    (k, false) => (k, 0.0),
                }
            }

            /// The interval `k` with `times[k] ≤ t < times[k + 1]` and
            /// `true`, or the key the channel holds outside its keys (0
            /// before the first, the last from it on) and `false`; the
            /// binary search's answer whatever the keys. For keys about
            /// `1 / inv_dt` apart, the key a uniform grid puts `t` after,
            /// moved to the bracket: [`super::uniform_rate`] puts that guess
            /// at most one key off, so one branch-free step (taken or not)
            /// finds it, and loops finish the rare rest. (A loop's branch is
            /// as good as random from one channel or time to the next.)
            #[inline(always)]
            pub fn bracket(times: &[F], t: F, inv_dt: F) -> (usize, bool) {
                let n = times.len();
                if n == 1 || t <= times[0] {
                    return (0, false);
                }
                if inv_dt > 0.0 {
                    // `t > times[0]`, so truncation is the shader's floor
                    // (and needs no libm call where the CPU has no round).
                    let g = ((t - times[0]) * inv_dt).clamp(0.0, (n - 2) as F) as usize;
                    let mut k = g - (g > 0 && times[g] > t) as usize
                        + (g + 2 < n && t >= times[g + 1]) as usize;
                    if times[k] <= t && t < times[k + 1] {
                        return (k, true);
                    }
                    while k > 0 && times[k] > t {
                        k -= 1;
                    }
                    while k + 2 < n && t >= times[k + 1] {
                        k += 1;
                    }
                    return if t >= times[k + 1] {
                        (n - 1, false)
                    } else {
                        (k, true)
                    };
                }
                if t >= times[n - 1] {
                    return (n - 1, false);
                }
                // First index whose time is > t, minus one.
                (times.partition_point(|&x| x <= t) - 1, true)
            }

            /// Spherical linear interpolation along the great arc from `a` to
            /// `b` (no hemisphere flip: callers flip for the shortest arc).
            pub fn slerp_arc(a: V4, b: V4, u: F) -> V4 {
                let theta = 2.0 * (a - b).length().atan2((a + b).length());
                if theta < 1e-6 {
                    return (a + (b - a) * u).normalize();
                }
                let s = theta.sin();
                (a * (((1.0 - u) * theta).sin() / s) + b * ((u * theta).sin() / s))
            }

            /// Slerp by the shortest arc (glTF LINEAR rotation).
            pub fn slerp(a: V4, b: V4, u: F) -> V4 {
                let b = if a.dot(b) < 0.0 { -b } else { b };
                slerp_arc(a, b, u)
            }

            /// glTF cubic Hermite: values `v0`, `v1`, scaled tangents `m0`, `m1`.
            pub fn hermite(v0: V4, m0: V4, v1: V4, m1: V4, u: F) -> V4 {
                let u2 = u * u;
                let u3 = u2 * u;
                v0 * (2.0 * u3 - 3.0 * u2 + 1.0)
                    + m0 * (u3 - 2.0 * u2 + u)
                    + v1 * (-2.0 * u3 + 3.0 * u2)
                    + m1 * (u3 - u2)
            }

            /// Samples one channel at clip time `t` (already wrapped).
            /// `values` holds `values_per_key` entries per key.
            pub fn sample(
                times: &[F],
                values: &[V4],
                interpolation: Interpolation,
                path: Path,
                t: F,
            ) -> V4 {
                sample_with(times, 0.0, |i| values[i], interpolation, path, t)
            }

            /// [`sample`] with the key lookup of [`find_key_uniform`] and
            /// the values read through `value` (the packed GPU layout).
            pub fn sample_with(
                times: &[F],
                inv_dt: F,
                values: impl Fn(usize) -> V4,
                interpolation: Interpolation,
                path: Path,
                t: F,
            ) -> V4 {
                let (k, u) = find_key_uniform(times, t, inv_dt);
                let last = k + 1 >= times.len();
                let rotation = path == Path::Rotation;
                let out = match interpolation {
                    Interpolation::Step => values(k),
                    Interpolation::Linear => {
                        if last || u == 0.0 {
                            values(k)
                        } else if rotation {
                            slerp(values(k), values(k + 1), u)
                        } else {
                            values(k) + (values(k + 1) - values(k)) * u
                        }
                    }
                    Interpolation::CubicSpline | Interpolation::Fitted => {
                        if last || u == 0.0 {
                            values(3 * k + 1)
                        } else {
                            let h = times[k + 1] - times[k];
                            hermite(
                                values(3 * k + 1),
                                values(3 * k + 2) * h,
                                values(3 * (k + 1) + 1),
                                values(3 * (k + 1)) * h,
                                u,
                            )
                        }
                    }
                    Interpolation::Squad => {
                        if last || u == 0.0 {
                            values(3 * k + 1)
                        } else {
                            let q = slerp_arc(values(3 * k + 1), values(3 * (k + 1) + 1), u);
                            let s = slerp_arc(values(3 * k + 2), values(3 * (k + 1)), u);
                            slerp_arc(q, s, 2.0 * u * (1.0 - u))
                        }
                    }
                };
                if rotation { out.normalize() } else { out }
            }
        }
    };
}

/// `1 / dt` when the key times are within half a spacing of a uniform grid
/// (the lookup's first guess is then at most one key off), else 0.
pub fn uniform_rate(times: &[f32]) -> f32 {
    let n = times.len();
    if n < 2 {
        return 0.0;
    }
    let (t0, dt) = (
        times[0] as f64,
        (times[n - 1] - times[0]) as f64 / (n - 1) as f64,
    );
    let even = dt > 0.0
        && times
            .iter()
            .enumerate()
            .all(|(k, &t)| (t as f64 - (t0 + k as f64 * dt)).abs() <= 0.5 * dt);
    if even { (1.0 / dt) as f32 } else { 0.0 }
}

sampler!(f64s, f64, glam::DVec4);
sampler!(f32s, f32, glam::Vec4);

/// Samples a channel in f64 at clip time `t`.
pub fn sample_f64(c: &super::Channel, t: f64) -> glam::DVec4 {
    f64s::sample(&c.times, &c.values, c.interpolation, c.path, t)
}

#[cfg(test)]
mod tests {
    use super::f32s::{find_key, find_key_uniform};

    /// The `O(1)` lookup finds the binary search's key and fraction for
    /// even, jittered and uneven keys, at and between every key and
    /// outside the range.
    #[test]
    fn uniform_lookup_is_the_binary_search() {
        let mut rng = 7u64;
        let mut next = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (rng >> 40) as f32 / (1u64 << 24) as f32
        };
        for case in 0..60 {
            let n = 2 + case % 40;
            let jitter = [0.0, 0.3, 0.49][case % 3];
            let times: Vec<f32> = (0..n)
                .map(|k| 0.25 + k as f32 / 30.0 + (next() - 0.5) * jitter / 30.0)
                .collect();
            let rate = super::uniform_rate(&times);
            assert!(rate > 0.0, "case {case}: {times:?} count as even");
            let mut ts: Vec<f32> = times.clone();
            ts.extend(times.windows(2).map(|w| 0.5 * (w[0] + w[1])));
            ts.extend([-1.0, 0.0, 100.0, times[n - 1] + 1e-7, f32::MIN_POSITIVE]);
            ts.extend((0..50).map(|_| next() * 2.0));
            for &t in &ts {
                assert_eq!(
                    find_key_uniform(&times, t, rate),
                    find_key(&times, t),
                    "case {case}, t = {t}"
                );
            }
        }
        // Uneven keys get no rate; a wrong rate still finds the key.
        let uneven = [0.0f32, 0.01, 0.02, 5.0, 5.01];
        assert_eq!(super::uniform_rate(&uneven), 0.0);
        for t in [0.005f32, 0.015, 3.0, 5.005, 6.0] {
            assert_eq!(
                find_key_uniform(&uneven, t, 100.0),
                find_key(&uneven, t),
                "t = {t}"
            );
        }
    }
}

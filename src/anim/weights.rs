//! Morph-target weights: a glTF `weights` channel holds, per key, one
//! weight per target of the node's mesh (STEP and LINEAR: `K` values a key;
//! CUBICSPLINE: `a₁…a_K, v₁…v_K, b₁…b_K`, the in-tangents, values and
//! out-tangents). Sampled in f64 (the truth) and in f32 as the GPU samples
//! them (`shaders/morph.wgsl`), with a bound on the f32 result's error.

use super::{Interpolation, NodeId};

/// The weights of a node's morph targets over time.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightChannel {
    pub node: NodeId,
    /// STEP, LINEAR or CUBICSPLINE.
    pub interpolation: Interpolation,
    /// Strictly increasing key times, seconds.
    pub times: Vec<f64>,
    /// Targets (weights a key).
    pub targets: usize,
    /// `times.len() × values_per_key × targets`, key by key (for
    /// CUBICSPLINE each key's in-tangents, values, out-tangents).
    pub values: Vec<f64>,
}

/// The key interval holding `t` and the position in it: `(k, s)` with
/// `t` in `[times[k], times[k+1])` and `s ∈ [0, 1)`, or `(k, 0)` on a key
/// (before the first, after the last: that end's key).
fn locate(times: &[f64], t: f64) -> (usize, f64, f64) {
    let n = times.len();
    if n == 1 || t <= times[0] {
        return (0, 0.0, 0.0);
    }
    if t >= times[n - 1] {
        return (n - 1, 0.0, 0.0);
    }
    // The last key at or before t.
    let k = times.partition_point(|&x| x <= t) - 1;
    let dt = times[k + 1] - times[k];
    (k, (t - times[k]) / dt, dt)
}

impl WeightChannel {
    /// Values stored per key and target.
    fn per_key(&self) -> usize {
        self.interpolation.values_per_key()
    }

    /// Key `k`'s value of target `i` (not a tangent).
    pub fn key_value(&self, k: usize, i: usize) -> f64 {
        let v = self.per_key();
        self.values[(k * v + v / 2) * self.targets + i]
    }

    /// Checks the keys: STEP, LINEAR or CUBICSPLINE, at least one key,
    /// strictly increasing finite times, the right number of finite values.
    pub fn check(&self) -> Result<(), String> {
        if !matches!(
            self.interpolation,
            Interpolation::Step | Interpolation::Linear | Interpolation::CubicSpline
        ) {
            return Err(format!(
                "{} does not apply to morph weights",
                self.interpolation.name()
            ));
        }
        super::check_times(&self.times)?;
        let want = self.times.len() * self.per_key() * self.targets;
        if self.values.len() != want {
            return Err(format!(
                "{} weights of {} targets with {} keys need {want} values, found {}",
                self.interpolation.name(),
                self.targets,
                self.times.len(),
                self.values.len()
            ));
        }
        if let Some(i) = self.values.iter().position(|v| !v.is_finite()) {
            return Err(format!("value {i} is not finite"));
        }
        Ok(())
    }

    /// The weights at clip time `t` (held before the first key and after
    /// the last), in f64.
    pub fn sample_f64(&self, t: f64, out: &mut [f64]) {
        let (k, s, dt) = locate(&self.times, t);
        let kk = self.targets;
        let v = |key: usize, part: usize, i: usize| self.values[(key * 3 + part) * kk + i];
        for (i, o) in out.iter_mut().enumerate().take(kk) {
            *o = if s == 0.0 {
                self.key_value(k, i)
            } else {
                match self.interpolation {
                    Interpolation::Step => self.key_value(k, i),
                    Interpolation::Linear => {
                        let (a, b) = (self.key_value(k, i), self.key_value(k + 1, i));
                        a + (b - a) * s
                    }
                    _ => {
                        let [h00, h10, h01, h11] = hermite(s);
                        h00 * v(k, 1, i)
                            + h10 * dt * v(k, 2, i)
                            + h01 * v(k + 1, 1, i)
                            + h11 * dt * v(k + 1, 0, i)
                    }
                }
            };
        }
    }

    /// As [`sample_f64`](Self::sample_f64) in f32 ([`sample_packed`]).
    pub fn sample_f32(&self, t: f32, out: &mut [f32]) {
        let times: Vec<f32> = self.times.iter().map(|&x| x as f32).collect();
        let values: Vec<f32> = self.values.iter().map(|&x| x as f32).collect();
        sample_packed(
            &times,
            &values,
            code(self.interpolation),
            self.targets,
            t,
            out,
        );
    }

    /// The interpolation as [`sample_packed`] and the shader number it.
    pub fn code(&self) -> u32 {
        code(self.interpolation)
    }

    /// Per target, a bound on `|w(t)|` over all `t`: the largest key value,
    /// and for CUBICSPLINE the tangents' reach (`|h₁₀|, |h₁₁| ≤ 4/27`).
    pub fn reach(&self) -> Vec<f64> {
        let n = self.times.len();
        (0..self.targets)
            .map(|i| {
                let mut m = (0..n)
                    .map(|k| self.key_value(k, i).abs())
                    .fold(0.0, f64::max);
                if self.interpolation == Interpolation::CubicSpline {
                    let tangent = (0..n.saturating_sub(1))
                        .map(|k| {
                            let dt = self.times[k + 1] - self.times[k];
                            let b = self.values[(k * 3 + 2) * self.targets + i].abs();
                            let a = self.values[((k + 1) * 3) * self.targets + i].abs();
                            4.0 / 27.0 * dt * (a + b)
                        })
                        .fold(0.0, f64::max);
                    m += tangent;
                }
                m
            })
            .collect()
    }

    /// Per target, a first-order bound on the f32 sample's error at clip
    /// time `t` whose f32 clock is off by up to `dt_clock`: the key values'
    /// and times' rounding, the interpolation's few roundings (`8u` of the
    /// magnitudes involved), and the clock error times the weight's rate.
    pub fn error_f32(&self, t: f64, dt_clock: f64, out: &mut [f64]) {
        const U: f64 = 1.0 / (1u64 << 24) as f64;
        let (k, s, dt) = locate(&self.times, t);
        let kk = self.targets;
        let n = self.times.len();
        let v = |key: usize, part: usize, i: usize| self.values[(key * 3 + part) * kk + i];
        for (i, o) in out.iter_mut().enumerate().take(kk) {
            let near = |k: usize| self.key_value(k.min(n - 1), i).abs();
            let mut magnitude = near(k).max(near(k + 1));
            // The rate of change on the interval (and a jump for STEP,
            // where an f32 time may land on the other side of a key).
            let rate = if s == 0.0 && (k == 0 || k == n - 1) && n > 1 {
                // Held outside the keys; near an end the clock may move in.
                let j = if k == 0 { 0 } else { n - 2 };
                (self.key_value(j + 1, i) - self.key_value(j, i)).abs()
                    / (self.times[j + 1] - self.times[j])
            } else if n > 1 {
                let j = k.min(n - 2);
                let h = self.times[j + 1] - self.times[j];
                let slope = (self.key_value(j + 1, i) - self.key_value(j, i)).abs() / h;
                if self.interpolation == Interpolation::CubicSpline {
                    // |p'| ≤ 1.5·|Δv|/h + |b| + |a| on the interval.
                    magnitude += 4.0 / 27.0 * h * (v(j, 2, i).abs() + v(j + 1, 0, i).abs());
                    1.5 * slope + v(j, 2, i).abs() + v(j + 1, 0, i).abs()
                } else {
                    slope
                }
            } else {
                0.0
            };
            let step = if self.interpolation == Interpolation::Step && n > 1 {
                // The time's rounding can pick the neighbouring key.
                let j = k.min(n - 2);
                let gap = (self.key_value(j + 1, i) - self.key_value(j, i)).abs();
                let t_key = self.times[j + 1];
                let slack = dt_clock + U * t_key.abs() * 2.0;
                if (t - t_key).abs() <= slack || (t - self.times[j]).abs() <= slack {
                    gap
                } else {
                    0.0
                }
            } else {
                0.0
            };
            let time_error = dt_clock + 4.0 * U * (t.abs() + dt);
            *o = 8.0 * U * magnitude
                + if self.interpolation == Interpolation::Step {
                    step
                } else {
                    rate * time_error
                };
        }
    }
}

/// 0 STEP, 1 LINEAR, 2 CUBICSPLINE.
fn code(i: Interpolation) -> u32 {
    match i {
        Interpolation::Step => 0,
        Interpolation::Linear => 1,
        _ => 2,
    }
}

/// Weights at clip time `t` from f32 keys, as `shaders/morph.wgsl`
/// computes them: the last key at or before `t` by binary search (held
/// outside the keys), `s = (t − t_k)·(1/(t_{k+1} − t_k))`, then per target
/// the key (STEP), `a + (b − a)·s` (LINEAR) or the Hermite sum with the
/// tangents times the interval (CUBICSPLINE, `code` 2).
pub fn sample_packed(
    times: &[f32],
    values: &[f32],
    code: u32,
    targets: usize,
    t: f32,
    out: &mut [f32],
) {
    let n = times.len();
    let (k, s, dt) = if n == 1 || t <= times[0] {
        (0, 0.0f32, 0.0f32)
    } else if t >= times[n - 1] {
        (n - 1, 0.0, 0.0)
    } else {
        let (mut lo, mut hi) = (0usize, n - 1);
        // times[lo] <= t < times[hi]
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if times[mid] <= t {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let dt = times[lo + 1] - times[lo];
        (lo, (t - times[lo]) * (1.0 / dt), dt)
    };
    let per = if code == 2 { 3 } else { 1 };
    let v = |key: usize, part: usize, i: usize| values[(key * per + part) * targets + i];
    let mid = per / 2;
    for (i, o) in out.iter_mut().enumerate().take(targets) {
        *o = if s == 0.0 || code == 0 {
            v(k, mid, i)
        } else if code == 1 {
            let (a, b) = (v(k, 0, i), v(k + 1, 0, i));
            a + (b - a) * s
        } else {
            let s2 = s * s;
            let s3 = s2 * s;
            let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
            let h10 = s3 - 2.0 * s2 + s;
            let h01 = -2.0 * s3 + 3.0 * s2;
            let h11 = s3 - s2;
            h00 * v(k, 1, i)
                + h10 * dt * v(k, 2, i)
                + h01 * v(k + 1, 1, i)
                + h11 * dt * v(k + 1, 0, i)
        };
    }
}

/// The cubic Hermite basis at `s`: `h₀₀, h₁₀, h₀₁, h₁₁`.
fn hermite(s: f64) -> [f64; 4] {
    let (s2, s3) = (s * s, s * s * s);
    [
        2.0 * s3 - 3.0 * s2 + 1.0,
        s3 - 2.0 * s2 + s,
        -2.0 * s3 + 3.0 * s2,
        s3 - s2,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(interpolation: Interpolation, values: Vec<f64>) -> WeightChannel {
        WeightChannel {
            node: 0,
            interpolation,
            times: vec![0.0, 1.0, 3.0],
            targets: 2,
            values,
        }
    }

    #[test]
    fn linear_step_and_cubic_weights_match_hand_computation() {
        let lin = channel(Interpolation::Linear, vec![0.0, 1.0, 1.0, 0.0, 0.5, 0.5]);
        let mut w = [0.0; 2];
        lin.sample_f64(0.25, &mut w);
        assert_eq!(w, [0.25, 0.75]);
        lin.sample_f64(2.0, &mut w); // halfway from key 1 to key 2
        assert_eq!(w, [0.75, 0.25]);
        lin.sample_f64(-1.0, &mut w);
        assert_eq!(w, [0.0, 1.0]);
        lin.sample_f64(9.0, &mut w);
        assert_eq!(w, [0.5, 0.5]);
        let step = channel(Interpolation::Step, lin.values.clone());
        step.sample_f64(0.99, &mut w);
        assert_eq!(w, [0.0, 1.0]);
        step.sample_f64(1.0, &mut w);
        assert_eq!(w, [1.0, 0.0]);
        // Cubic: per key a (in), v, b (out), two targets each. Target 0
        // keys 0 → 1 with out-tangent 2 at key 0 and in-tangent 0 at key 1.
        let cubic = WeightChannel {
            values: vec![
                0.0, 0.0, 0.0, 0.0, 2.0, 0.0, // key 0: a, v, b
                0.0, 0.0, 1.0, 1.0, 0.0, 0.0, // key 1
                0.0, 0.0, 1.0, 1.0, 0.0, 0.0, // key 2
            ],
            ..channel(Interpolation::CubicSpline, vec![])
        };
        cubic.check().unwrap();
        cubic.sample_f64(0.5, &mut w);
        // h00·0 + h10·1·2 + h01·1 + h11·1·0 at s = ½: h10 = 1/8, h01 = 1/2.
        assert!((w[0] - (2.0 / 8.0 + 0.5)).abs() < 1e-15, "{w:?}");
        assert!((w[1] - 0.5).abs() < 1e-15, "{w:?}");
        let mut f = [0.0f32; 2];
        let mut e = [0.0; 2];
        for t in [0.1, 0.5, 0.9, 1.7, 2.9] {
            cubic.sample_f64(t, &mut w);
            cubic.sample_f32(t as f32, &mut f);
            cubic.error_f32(t, 0.0, &mut e);
            for i in 0..2 {
                let d = (w[i] - f[i] as f64).abs();
                assert!(
                    d <= e[i],
                    "t {t} target {i}: f32 off by {d:e}, bound {:e}",
                    e[i]
                );
            }
        }
        assert_eq!(cubic.reach()[0], 1.0 + 4.0 / 27.0 * 2.0);
    }
}

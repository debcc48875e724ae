//! The bound on the f32 blend's error against the f64 blend ([`Mix::error`]).

use glam::{DQuat, DVec3};

use super::{Input, Mix, U, gamma};
use crate::{
    anim::{
        Clip,
        blend::{self, BlendMode, Clock},
    },
    bind::{Binding, LocalError},
    flat::Flat,
};

impl Mix {
    /// First-order bound on the error of [`trs_f32`](Self::trs_f32)'s
    /// result against [`trs_f64`](Self::trs_f64)'s, per path, from each
    /// layer's sampling error ([`Binding::path_errors`], at its clock with
    /// the clock's own rounding), through the blend:
    /// - successive slerps / lerps: each step moves its result by at most
    ///   its operands' errors (a shortest-arc slerp's endpoint factors are
    ///   at most 1), so the errors add, plus per step the interpolant's own
    ///   rounding and that of its factor `w/Σw` (`γ₉`, times the arc);
    /// - normalised sums: `(Σ wₖ eₖ + γ₂ₙ Σ wₖ) / |Σ ±wₖ qₖ|` in angle,
    ///   `(Σ wₖ eₖ + γₙ₊₁ Σ wₖ |vₖ|) / Σw` for vectors;
    /// - additive layers: the delta's error (its sample's, scaled by
    ///   `max(|w|, 1)`) adds to the base's, plus the product's rounding.
    pub(super) fn error(
        &self,
        top: &Binding,
        clips: &[Clip],
        flat: &Flat,
        u: usize,
        t: f64,
    ) -> LocalError {
        let (rt, rq, rs) = top.rest64[top.slots[u].rest as usize];
        let inputs = self.inputs(u, |l| self.weight_f64(top, l, u, t));
        // Each layer's clock at t, rounded to f32 from an f32 t: the
        // clock's rate (at most the sync ratio) times u·|t|, and u·|τ|.
        // Controlled clip times are evaluated at t's f32 rounding for the
        // GPU and the reference alike: only τ's rounding remains.
        let per: Vec<PathErrors> = inputs
            .iter()
            .map(|i| {
                let layer = &self.layers[i.layer];
                let a = &layer.binding.slots[layer.record_of[u] as usize];
                let clock = layer.spec.clock;
                let tau = self.layer_time(top, i.layer, u, t);
                let rate = match (clock, &self.control) {
                    (_, Some(_)) => 0.0,
                    (Clock::From(_), None) => 1.0,
                    (Clock::Sync { from, to, .. }, None) => (from / to).max(to / from),
                };
                let time_err = 2.0 * U * (rate * t.abs() + tau.abs());
                (
                    layer.binding.path_errors(clips, flat, a, tau, time_err),
                    layer
                        .binding
                        .sample_f64(clips, &flat.placement_time, a, tau),
                )
            })
            .collect();
        let rest_mag = [rt.length(), 1.0, rs.length()];
        let mut e = [0.0f64; 3];
        for (p, e_p) in e.iter_mut().enumerate() {
            *e_p = self.normal_error(p, &inputs, &per, rest_mag[p], rq);
        }
        // Additive layers on top, in order.
        let (mut bt, _, mut bs) = self.trs_f64_base(&inputs, &per, (rt, rq, rs));
        for (i, (err, v)) in inputs.iter().zip(&per) {
            let Some(k) = self.additive_index(i.layer) else {
                continue;
            };
            let (ft, fq, fs) = self.refs64[k * top.slots.len() + u];
            let w = i.weight;
            let wa = w.abs();
            if i.paths[0] {
                let d = v.0 - ft;
                e[0] += wa * (err[0] + U * ft.length())
                    + U * wa * d.length()
                    + gamma(3.0) * (bt.length() + wa * d.length());
                bt += d * w;
            }
            if i.paths[1] {
                let delta = (fq.conjugate() * v.1).normalize();
                let angle = 2.0 * delta.xyz().length().atan2(delta.w.abs());
                e[1] += wa.max(1.0) * (err[1] + 8.0 * U) + U * wa * angle + 96.0 * U;
            }
            if i.paths[2] {
                let ratio = DVec3::new(
                    safe_ratio(v.2.x, fs.x),
                    safe_ratio(v.2.y, fs.y),
                    safe_ratio(v.2.z, fs.z),
                );
                let factor = DVec3::new(
                    ratio.x.abs().powf(w),
                    ratio.y.abs().powf(w),
                    ratio.z.abs().powf(w),
                );
                let next = bs * factor;
                // The ratio's relative error (its sample's, the reference's
                // and the division's rounding) times |w|, and the power's
                // own rounding (log2 and exp2 within a few ulps).
                let log = ratio.abs().max_element().log2().abs();
                let rel = wa * (err[2] / v.2.abs().min_element().max(1e-300) + 2.0 * U)
                    + 8.0 * U * (1.0 + wa * log);
                e[2] = e[2] * factor.max_element() + next.length() * rel;
                bs = next;
            }
        }
        let (_, _, s) = self.trs_f64(top, clips, flat, u, t);
        LocalError {
            translation: e[0],
            linear: std::array::from_fn(|j| s[j].abs() * e[1] + e[2]),
        }
    }

    /// The bound of path `p` (0 translation, 1 rotation, 2 scale) after
    /// the normal layers: their sampling errors through the successive
    /// slerps/lerps, or the normalised sum (see [`Mix::error`]); 0 where no
    /// normal layer animates it. `rest_mag` is the rest pose's magnitude.
    fn normal_error(
        &self,
        p: usize,
        inputs: &[Input<f64>],
        per: &[PathErrors],
        rest_mag: f64,
        rq: DQuat,
    ) -> f64 {
        let normal: Vec<(f64, f64, f64)> = inputs
            .iter()
            .zip(per)
            .filter(|(i, _)| i.paths[p] && self.layers[i.layer].spec.additive.is_none())
            .map(|(i, (err, v))| {
                let m = match p {
                    0 => v.0.length(),
                    1 => 1.0,
                    _ => v.2.length(),
                };
                (i.weight, err[p], m)
            })
            .collect();
        if normal.is_empty() {
            return 0.0;
        }
        let n = normal.len() as f64;
        let vmax = normal.iter().map(|x| x.2).fold(rest_mag, f64::max);
        match (self.mode, p) {
            (BlendMode::Slerp, 1) => {
                normal.iter().map(|x| x.1).sum::<f64>()
                    + (n + 1.0) * (64.0 * U + gamma(11.0) * std::f64::consts::PI)
            }
            (BlendMode::Slerp, _) => {
                normal.iter().map(|x| x.1).sum::<f64>()
                    + (n + 1.0) * (gamma(4.0) + gamma(11.0) * 2.0) * vmax
            }
            (BlendMode::Nlerp, 1) => {
                // |Σ ±wₖqₖ| in f64, from the f64 samples.
                let first = per
                    .iter()
                    .zip(inputs)
                    .find(|(_, i)| i.paths[1] && self.layers[i.layer].spec.additive.is_none())
                    .map(|(v, _)| v.1.1);
                let mut acc = DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0);
                let mut cw = 0.0;
                for (i, (_, v)) in inputs.iter().zip(per) {
                    if i.paths[1] && self.layers[i.layer].spec.additive.is_none() {
                        let f = first.unwrap_or(v.1);
                        acc += v.1
                            * if f.dot(v.1) < 0.0 {
                                -i.weight
                            } else {
                                i.weight
                            };
                        cw += i.weight;
                    }
                }
                if cw < blend::NLERP_THRESHOLD {
                    acc += rq * (blend::NLERP_THRESHOLD - cw);
                    cw = blend::NLERP_THRESHOLD;
                }
                let sum_we: f64 = normal.iter().map(|x| x.0 * x.1).sum();
                // Angle ≈ 2 × the unit quaternion's displacement.
                2.0 * (sum_we + gamma(2.0 * n + 4.0) * cw) / acc.length().max(1e-300) + 16.0 * U
            }
            (BlendMode::Nlerp, _) => {
                let cw = normal
                    .iter()
                    .map(|x| x.0)
                    .sum::<f64>()
                    .max(blend::NLERP_THRESHOLD);
                let sum_we: f64 = normal.iter().map(|x| x.0 * x.1).sum();
                let sum_wm: f64 = normal.iter().map(|x| x.0 * x.2).sum::<f64>()
                    + blend::NLERP_THRESHOLD * rest_mag;
                (sum_we + gamma(n + 5.0) * sum_wm) / cw
            }
        }
    }

    /// The f64 normal-layer blend of translation and scale (before the
    /// additive layers), from the layers' f64 samples.
    fn trs_f64_base(
        &self,
        inputs: &[Input<f64>],
        per: &[PathErrors],
        rest: (DVec3, DQuat, DVec3),
    ) -> (DVec3, DQuat, DVec3) {
        let normal = |p: usize| {
            inputs
                .iter()
                .zip(per)
                .filter(move |(i, _)| i.paths[p] && self.layers[i.layer].spec.additive.is_none())
        };
        (
            blend::blend_vector_f64(
                self.mode,
                &normal(0)
                    .map(|(i, v)| (i.weight, v.1.0))
                    .collect::<Vec<_>>(),
                rest.0,
            ),
            blend::blend_rotation_f64(
                self.mode,
                &normal(1)
                    .map(|(i, v)| (i.weight, v.1.1))
                    .collect::<Vec<_>>(),
                rest.1,
            ),
            blend::blend_vector_f64(
                self.mode,
                &normal(2)
                    .map(|(i, v)| (i.weight, v.1.2))
                    .collect::<Vec<_>>(),
                rest.2,
            ),
        )
    }
}

/// One layer's per-path sampling error bounds and its f64 sample.
type PathErrors = ([f64; 3], (DVec3, DQuat, DVec3));

fn safe_ratio(a: f64, r: f64) -> f64 {
    if r == 0.0 { 1.0 } else { a / r }
}

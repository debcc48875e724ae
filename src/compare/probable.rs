//! The probabilistic companion of the rigorous bound (Higham & Mary).

use glam::DAffine3;

use super::{Rows, SlotLocal, U, abs_rows, add_rows, mul_rows, rows, slot_local, spectral_norm};
use crate::{bind::LocalError, flat::ROOT};

/// Hoeffding's multiplier of the probabilistic bound ([`probable_bounds`]):
/// under its model an entry's error exceeds the bound with probability at
/// most `2·exp(−λ²/2) ≈ 2.5·10⁻¹⁴`, so a run of 10⁹ entry checks (10,000
/// frames of the crowd) fails falsely with probability under `2.5·10⁻⁵`.
pub const LAMBDA: f64 = 8.0;

/// The probabilistic companion of [`error_bounds`], after Higham and Mary
/// ("A New Approach to Probabilistic Rounding Error Analysis", SISC 2019):
/// the roundings are independent and mean-zero, each within the bound the
/// rigorous analysis gives it, so by Hoeffding's inequality their first-order
/// sum exceeds `λ·s` with probability at most `2·exp(−λ²/2)`, where `s²`
/// sums the squares of their bounds and grows like `√n·u`, not `n·u`. The f32
/// sampler's error is not a sum of independent roundings (one clip-time
/// error moves all of a placement's slots), so it is carried coherently as
/// the rigorous bound carries it (`c`). Per entry, the bound is
/// `min(rigorous, c + λ·s)`, with
///
/// ```text
/// s_i[r][j]² = p[r][j]² + (Σₖ |W_p[r][k]|·ρ_i[k][j])² + 4u²·(|W_p|·|L_i|)[r][j]²
/// p[r][j]    = min(Σₖ s_p[r][k]·|L_i[k][j]|, σ_p[r]·‖L_i[·][j]‖)  (+ s_p[r][3] for j = 3)
/// ```
///
/// `ρ_i` the local's roundings, `σ_p[r]` the parent's row (the linear part
/// of row r) in the same measure, which keeps `s` from growing geometrically
/// down a chain of rotations (Minkowski's inequality for each form).
pub fn probable_bounds(
    parent: &[u32],
    local: &[DAffine3],
    world: &[DAffine3],
    sampled: &[(usize, LocalError)],
    rigorous: &[Rows],
) -> Vec<Rows> {
    // Per slot: s, the row measure σ and the coherent part c.
    let mut state: Vec<(Rows, [f64; 3], Rows)> = Vec::with_capacity(local.len());
    let mut out = Vec::with_capacity(local.len());
    let mut next = sampled.iter().peekable();
    for (i, &p) in parent.iter().enumerate() {
        let SlotLocal {
            la,
            col_norm,
            rounding,
            sampler,
            ..
        } = slot_local(&local[i], i, &mut next);
        let (s, sigma, c) = if p == ROOT {
            let sigma = std::array::from_fn(|r| norm(&rounding[r][..3]));
            (rounding, sigma, sampler)
        } else {
            let (sp, sigma_p, cp) = &state[p as usize];
            let wp = abs_rows(&rows(&world[p as usize]));
            let products = mul_rows(&wp, &la, true);
            let t_norm = local[i].translation.length();
            let mut s = [[0.0; 4]; 3];
            let mut sigma = [0.0; 3];
            for r in 0..3 {
                let mut fresh_row = 0.0;
                for j in 0..4 {
                    let minkowski: f64 = (0..3).map(|k| sp[r][k] * la[k][j]).sum();
                    let carried = if j < 3 {
                        minkowski.min(sigma_p[r] * col_norm[j])
                    } else {
                        minkowski.min(sigma_p[r] * t_norm) + sp[r][3]
                    };
                    // A local's entries share roundings (its quaternion's),
                    // so they add within a column; the product's own five
                    // or six roundings are each within `u·(|W_p|·|L_i|)`.
                    let local: f64 = (0..3).map(|k| wp[r][k] * rounding[k][j]).sum();
                    let fresh = local * local + (2.0 * U * products[r][j]).powi(2);
                    s[r][j] = (carried * carried + fresh).sqrt();
                    if j < 3 {
                        fresh_row += fresh;
                    }
                }
                let l2 = spectral_norm(&local[i].matrix3);
                sigma[r] = ((sigma_p[r] * l2).powi(2) + fresh_row)
                    .sqrt()
                    .min(norm(&s[r][..3]));
            }
            let c = add_rows(
                &mul_rows(cp, &la, true),
                &mul_rows(&wp, &sampler, false),
                1.0,
            );
            (s, sigma, c)
        };
        // The coherent part is at most the whole error's bound.
        let c: Rows =
            std::array::from_fn(|r| std::array::from_fn(|j| c[r][j].min(rigorous[i][r][j])));
        out.push(std::array::from_fn(|r| {
            std::array::from_fn(|j| rigorous[i][r][j].min(c[r][j] + LAMBDA * s[r][j]))
        }));
        state.push((s, sigma, c));
    }
    out
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

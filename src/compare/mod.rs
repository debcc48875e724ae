//! Comparison of f32 world transforms (CPU or GPU) against the f64 reference,
//! per slot and per level, in distance, angle and scale, with tolerances
//! derived from f32 precision rather than tuned.
//!
//! # Tolerance model
//! For every slot a first-order bound on the absolute error of each entry of
//! the f32 world matrix is carried down the tree alongside the reference
//! (Higham's analysis of a matrix product, `u = 2⁻²⁴`, `γ₄ = 4u / (1 − 4u)`):
//!
//! ```text
//! E_root = δL
//! E_i    = |E_p|·|L_i| + |W_p|·δL_i + γ₄·|W_p|·|L_i|
//! ```
//!
//! where `W_p` is the parent's world matrix, `L_i` the local matrix, and
//! `δL_i` the error of the f32 local: for a static slot `u·|x|` on each
//! entry (the f64 local rounded to f32); for an animated one `8u·‖column
//! j‖` on each linear entry of column j (an f32 TRS → matrix conversion,
//! with headroom) and `u·|t|` on the translation, plus the error of the
//! f32 sampler (`bind::Binding::local_errors`: the f32
//! evaluation of the interpolant and the f32 clip time times the channel's
//! rate of change). The bound grows with depth and
//! with the magnitudes along the path, as f32 error does. From it:
//!
//! - position: `|Δt| ≤ ‖E_t‖`;
//! - scale (length of each world basis column): `|Δ‖c_j‖| ≤ ‖E_{c_j}‖`;
//! - rotation (the polar factor of the linear part, so shear and non-uniform
//!   scale are handled): the smaller of `‖E_lin‖_F · ‖M⁻¹‖_F / √2` and
//!   R.-C. Li's bound from the two smallest singular values,
//!   `θ ≤ 2 asin(‖E_lin‖_F / (√2 (σ₂ + σ₃ − ‖E_lin‖_F)))`.
//!
//! A slot passes when each error is at most `tolerance_scale ×` its bound.
//!
//! Beside it, [`probable_bounds`] gives Higham and Mary's probabilistic
//! bound: the roundings, independent and mean-zero, add in quadrature, so it
//! grows like `√n·u` where this one grows like `n·u`, and holds each entry
//! with probability `1 − 2·exp(−λ²/2)` ([`LAMBDA`]). `validate --strict`
//! fails on it.

use glam::{DAffine3, DMat3, DVec3};
use rayon::prelude::*;
use serde::Serialize;

use crate::{
    bind::LocalError,
    flat::ROOT,
    math::{
        Affine32,
        rotation::{angle_between, polar_rotation},
    },
};

mod probable;
pub use probable::{LAMBDA, probable_bounds};

const U: f64 = 1.0 / (1u64 << 24) as f64;
const GAMMA4: f64 = 4.0 * U / (1.0 - 4.0 * U);
/// Error of one linear entry of an f32 local formed from a sampled pose,
/// in units of `u × column norm`.
pub const LOCAL_LINEAR_ULPS: f64 = 8.0;
/// The spacing of f32 subnormals, the absolute error of rounding a tiny
/// entry.
const TINY: f64 = 1.401298464324817e-45;

type Rows = [[f64; 4]; 3];

fn rows(a: &DAffine3) -> Rows {
    let m = a.matrix3;
    let t = a.translation;
    std::array::from_fn(|r| [m.col(0)[r], m.col(1)[r], m.col(2)[r], t[r]])
}

fn abs_rows(a: &Rows) -> Rows {
    a.map(|r| r.map(f64::abs))
}

/// `A·B` of affine matrices; `with_a_t` adds A's translation column (the
/// product with B's implied `1`), which error terms of B's own entries omit.
fn mul_rows(a: &Rows, b: &Rows, with_a_t: bool) -> Rows {
    std::array::from_fn(|r| {
        std::array::from_fn(|c| {
            let s = a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c];
            if c == 3 && with_a_t { s + a[r][3] } else { s }
        })
    })
}

fn add_rows(a: &Rows, b: &Rows, k: f64) -> Rows {
    std::array::from_fn(|r| std::array::from_fn(|c| a[r][c] + k * b[r][c]))
}

/// Per-slot entry-wise error bounds of the f32 world matrices (module docs).
/// `sampled` adds, for animated slots (sorted by slot), the error of the f32
/// sampled local beyond rounding.
pub fn error_bounds(
    parent: &[u32],
    local: &[DAffine3],
    world: &[DAffine3],
    sampled: &[(usize, LocalError)],
) -> Vec<Rows> {
    let mut bounds: Vec<Rows> = Vec::with_capacity(local.len());
    // The normwise companion per slot: (spectral-norm bound of the linear
    // part's error, length bound of the translation's error).
    let mut norms: Vec<(f64, f64)> = Vec::with_capacity(local.len());
    let mut next = sampled.iter().peekable();
    for (i, &p) in parent.iter().enumerate() {
        let SlotLocal {
            l,
            la,
            rounding,
            sampler,
            ..
        } = slot_local(&local[i], i, &mut next);
        let dl = add_rows(&rounding, &sampler, 1.0);
        let d_lin = frobenius(&dl, 0..3);
        let d_t = frobenius(&dl, 3..4);
        let (e, norm) = if p == ROOT {
            (dl, (d_lin, d_t))
        } else {
            let wp_rows = rows(&world[p as usize]);
            let wp = abs_rows(&wp_rows);
            let ep = &bounds[p as usize];
            let term1 = mul_rows(ep, &la, true);
            let term2 = mul_rows(&wp, &dl, false);
            let term3 = mul_rows(&wp, &la, true);
            let e = add_rows(&add_rows(&term1, &term2, 1.0), &term3, GAMMA4);
            let (a_p, b_p) = norms[p as usize];
            let w_lin = world[p as usize].matrix3;
            let (w2, wf) = (spectral_norm(&w_lin), w_lin.to_cols_array().map(|v| v * v));
            let wf = wf.iter().sum::<f64>().sqrt();
            let l_lin = local[i].matrix3;
            let l2 = spectral_norm(&l_lin);
            let lf = frobenius(&l, 0..3);
            let tl = local[i].translation.length();
            let tp = world[p as usize].translation.length();
            let a = a_p * (l2 + d_lin) + w2 * d_lin + GAMMA4 * wf * lf;
            let b = b_p + a_p * (tl + d_t) + w2 * d_t + GAMMA4 * (wf * tl + tp);
            (e, (a, b))
        };
        // Both bound every entry (an entry is at most the spectral norm of
        // its part); the entrywise one is tight for axis-aligned frames, the
        // normwise one does not grow geometrically down a chain of general
        // rotations, whose |L| has row sums up to √3.
        let e: Rows = std::array::from_fn(|r| {
            std::array::from_fn(|c| e[r][c].min(if c < 3 { norm.0 } else { norm.1 }))
        });
        norms.push(norm);
        bounds.push(e);
    }
    bounds
}

/// One slot's local as the bounds read it: its rows, their magnitudes, its
/// columns' norms and its f32 error split by [`local_error`].
struct SlotLocal {
    l: Rows,
    la: Rows,
    col_norm: [f64; 3],
    rounding: Rows,
    sampler: Rows,
}

/// Slot `i`'s [`SlotLocal`]; `sampled` (sorted by slot) gives up its entry
/// for `i`, if it has one.
fn slot_local(
    local: &DAffine3,
    i: usize,
    sampled: &mut std::iter::Peekable<std::slice::Iter<'_, (usize, LocalError)>>,
) -> SlotLocal {
    let l = rows(local);
    let la = abs_rows(&l);
    let col_norm: [f64; 3] =
        std::array::from_fn(|c| (0..3).map(|r| l[r][c] * l[r][c]).sum::<f64>().sqrt());
    let here = match sampled.peek() {
        Some((slot, _)) if *slot == i => sampled.next().map(|(_, e)| *e),
        _ => None,
    };
    let (rounding, sampler) = local_error(&la, &col_norm, here);
    SlotLocal {
        l,
        la,
        col_norm,
        rounding,
        sampler,
    }
}

/// The error of an f32 local split in two: its roundings, and the f32
/// sampler's error beyond them (zero for a static local). Formed in f32
/// from a sampled pose, the conversion rounds each linear entry within
/// [`LOCAL_LINEAR_ULPS`]`·u·‖column‖` and the translation within `u·|t|`;
/// a static local is the f64 one rounded to f32 entry by entry
/// (`Affine32::from_daffine`): `u·|x|`, and the subnormal spacing.
fn local_error(la: &Rows, col_norm: &[f64; 3], sampled: Option<LocalError>) -> (Rows, Rows) {
    match sampled {
        Some(extra) => (
            std::array::from_fn(|r| {
                std::array::from_fn(|c| {
                    if c < 3 {
                        LOCAL_LINEAR_ULPS * U * col_norm[c]
                    } else {
                        U * la[r][3]
                    }
                })
            }),
            [std::array::from_fn(|c| {
                if c < 3 {
                    extra.linear[c]
                } else {
                    extra.translation
                }
            }); 3],
        ),
        None => (la.map(|r| r.map(|x| U * x + TINY)), [[0.0; 4]; 3]),
    }
}

/// Frobenius norm of the columns `cols` of `a`.
fn frobenius(a: &Rows, cols: std::ops::Range<usize>) -> f64 {
    a.iter()
        .flat_map(|r| r[cols.clone()].iter())
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt()
}

/// The largest singular value of `m`: the square root of the largest
/// eigenvalue of `mᵀm` (closed form for symmetric 3×3), with a relative
/// margin of 1e-12 for its own rounding.
fn spectral_norm(m: &DMat3) -> f64 {
    let a = m.transpose() * *m;
    let (a00, a11, a22) = (a.x_axis.x, a.y_axis.y, a.z_axis.z);
    let (a01, a02, a12) = (a.y_axis.x, a.z_axis.x, a.z_axis.y);
    let p1 = a01 * a01 + a02 * a02 + a12 * a12;
    let q = (a00 + a11 + a22) / 3.0;
    let p2 = (a00 - q).powi(2) + (a11 - q).powi(2) + (a22 - q).powi(2) + 2.0 * p1;
    let largest = if p2 <= 1e-300 {
        q
    } else {
        let p = (p2 / 6.0).sqrt();
        let b = (a - DMat3::from_diagonal(DVec3::splat(q))) * (1.0 / p);
        let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
        q + 2.0 * p * (r.acos() / 3.0).cos()
    };
    // The Frobenius norm is an upper bound too; keep the smaller.
    let frob = a00 + a11 + a22;
    largest.max(0.0).min(frob).sqrt() * (1.0 + 1e-12)
}

/// The singular values of `m`, largest first: `σ₁ = ‖m‖₂`, `σ₁σ₂ =
/// ‖adj m‖₂` (the cofactor matrix's singular values are the pairwise
/// products), `σ₁σ₂σ₃ = |det m|`; no small eigenvalue of `mᵀm` is taken
/// from a difference of large ones.
fn singular_values(m: &DMat3) -> [f64; 3] {
    let s1 = spectral_norm(m);
    let (c0, c1, c2) = (m.col(0), m.col(1), m.col(2));
    let cof = DMat3::from_cols(c1.cross(c2), c2.cross(c0), c0.cross(c1));
    let s12 = spectral_norm(&cof);
    let det = m.determinant().abs();
    if s1 == 0.0 || s12 == 0.0 {
        return [s1, 0.0, 0.0];
    }
    [s1, s12 / s1, det / s12]
}

/// Bound on the angle between the polar factors of `m` and of `m + E`,
/// `‖E‖_F ≤ e`, from the singular values: for real matrices
/// `‖Q̃ − Q‖_F ≤ 4‖E‖_F / (σ₂ + σ₃ + σ̃₂ + σ̃₃)` (R.-C. Li, "New perturbation
/// bounds for the unitary polar factor", SIMAX 1995), `σ̃ᵢ ≥ σᵢ − e`
/// (Weyl), and `‖Q̃ − Q‖_F = 2√2 sin(θ/2)` for two rotations. Anisotropic
/// scale loosens it by `1/(σ₂ + σ₃)`, not by `‖m⁻¹‖_F ≥ 1/σ₃`.
fn rotation_bound(m: &DMat3, e: f64) -> f64 {
    let [_, s2, s3] = singular_values(m);
    // A relative margin for the singular values' own rounding.
    let gap = (s2 + s3) * (1.0 - 1e-9) - e;
    if gap.is_nan() || gap <= 0.0 {
        return f64::INFINITY;
    }
    let dq = 2.0 * e / gap;
    let x = dq / (2.0 * std::f64::consts::SQRT_2);
    if x >= 1.0 {
        std::f64::consts::PI
    } else {
        2.0 * x.asin() * (1.0 + 1e-12)
    }
}

/// Errors of one slot and their tolerances (before `tolerance_scale`).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct SlotErrors {
    pub position: f64,
    pub position_tol: f64,
    pub rotation: f64,
    pub rotation_tol: f64,
    pub scale: f64,
    pub scale_tol: f64,
}

impl SlotErrors {
    /// Largest error/tolerance ratio of the three metrics (∞ for a non-finite
    /// result, or an error where the bound is zero or not finite).
    pub fn ratio(&self) -> f64 {
        let r = |e: f64, t: f64| {
            if !e.is_finite() {
                f64::INFINITY
            } else if e == 0.0 {
                0.0
            } else if !t.is_finite() || t == 0.0 {
                // No bound to hold the error to (a bound that overflowed, or
                // an exact zero): never a pass.
                f64::INFINITY
            } else {
                e / t
            }
        };
        r(self.position, self.position_tol)
            .max(r(self.rotation, self.rotation_tol))
            .max(r(self.scale, self.scale_tol))
    }
}

fn col_norms(m: &DMat3) -> [f64; 3] {
    [m.col(0).length(), m.col(1).length(), m.col(2).length()]
}

/// Per slot, the worst of `result`'s position, angle and scale errors over
/// its tolerance ([`SlotErrors::ratio`]), against `reference` and the
/// entrywise bounds `bounds` of [`error_bounds`]: the error heat map.
pub fn error_ratios(reference: &[DAffine3], bounds: &[Rows], result: &[Affine32]) -> Vec<f64> {
    reference
        .par_iter()
        .zip(bounds)
        .zip(result)
        .map(|((r, b), x)| slot_errors(r, b, x).ratio())
        .collect()
}

pub fn slot_errors(reference: &DAffine3, bound: &Rows, result: &Affine32) -> SlotErrors {
    slot_errors_f64(reference, bound, &result.to_daffine())
}

/// [`slot_errors`] of a result in f64 (another engine's, read back).
pub fn slot_errors_f64(reference: &DAffine3, bound: &Rows, got: &DAffine3) -> SlotErrors {
    let finite = got.matrix3.is_finite() && got.translation.is_finite();
    if !finite {
        return SlotErrors {
            position: f64::INFINITY,
            rotation: f64::INFINITY,
            scale: f64::INFINITY,
            ..Default::default()
        };
    }
    let position = (got.translation - reference.translation).length();
    let position_tol = DVec3::new(bound[0][3], bound[1][3], bound[2][3]).length();

    let (nr, ng) = (col_norms(&reference.matrix3), col_norms(&got.matrix3));
    let mut scale = 0.0f64;
    let mut scale_tol = 0.0f64;
    let mut scale_ratio = 0.0f64;
    for j in 0..3 {
        let e = (ng[j] - nr[j]).abs();
        let t = (0..3)
            .map(|r| bound[r][j] * bound[r][j])
            .sum::<f64>()
            .sqrt();
        let ratio = if e == 0.0 { 0.0 } else { e / t };
        // Report the column whose error is nearest its own bound.
        if ratio >= scale_ratio {
            scale_ratio = ratio;
            scale = e;
            scale_tol = t;
        }
    }

    let det_ref = reference.matrix3.determinant();
    let (rotation, rotation_tol) = if det_ref.abs() < 1e-300 {
        // No rotation is defined for a singular (zero-scale) matrix.
        (0.0, f64::INFINITY)
    } else {
        let det_got = got.matrix3.determinant();
        let e_lin: f64 = (0..3)
            .flat_map(|r| (0..3).map(move |c| (r, c)))
            .map(|(r, c)| bound[r][c] * bound[r][c])
            .sum::<f64>()
            .sqrt();
        let inv = reference.matrix3.inverse();
        let inv_f = inv
            .to_cols_array()
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt();
        let tol =
            rotation_bound(&reference.matrix3, e_lin).min(e_lin * inv_f / std::f64::consts::SQRT_2);
        if det_got.signum() != det_ref.signum() {
            (std::f64::consts::PI, tol)
        } else {
            let a = polar_rotation(reference.matrix3);
            let b = polar_rotation(got.matrix3);
            (angle_between(a, b), tol)
        }
    };
    SlotErrors {
        position,
        position_tol,
        rotation,
        rotation_tol,
        scale,
        scale_tol,
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct LevelReport {
    pub level: usize,
    pub nodes: usize,
    pub max_position_error: f64,
    /// `max_position_error` / the scene's extent.
    pub max_position_error_relative: f64,
    pub max_rotation_error_rad: f64,
    pub max_scale_error: f64,
    /// Largest error/tolerance ratio on this level (≤ tolerance_scale passes).
    pub worst_ratio: f64,
    pub worst_slot: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub backend: String,
    pub nodes: usize,
    /// Diagonal of the bounding box of the reference world positions.
    pub extent: f64,
    pub tolerance_scale: f64,
    pub levels: Vec<LevelReport>,
    pub worst_ratio: f64,
    pub worst_slot: Option<usize>,
    /// Frame time (seconds) of the worst slot, when several frames were merged.
    pub worst_time: Option<f64>,
    pub frames: usize,
    pub pass: bool,
}

impl Report {
    /// A report of no frames, to [`merge`](Report::merge) frames into.
    pub fn empty(backend: &str) -> Report {
        Report {
            backend: backend.to_string(),
            nodes: 0,
            extent: 0.0,
            tolerance_scale: 1.0,
            levels: Vec::new(),
            worst_ratio: 0.0,
            worst_slot: None,
            worst_time: None,
            frames: 0,
            pass: true,
        }
    }

    /// Folds another frame's report of the same scene into this one: per
    /// level maxima, and the worst slot with its frame time.
    pub fn merge(&mut self, other: Report, time: f64) {
        if self.frames == 0 {
            *self = other;
            self.worst_time = Some(time);
            self.frames = 1;
            return;
        }
        for (a, b) in self.levels.iter_mut().zip(other.levels) {
            a.max_position_error = a.max_position_error.max(b.max_position_error);
            a.max_position_error_relative = a
                .max_position_error_relative
                .max(b.max_position_error_relative);
            a.max_rotation_error_rad = a.max_rotation_error_rad.max(b.max_rotation_error_rad);
            a.max_scale_error = a.max_scale_error.max(b.max_scale_error);
            if b.worst_ratio > a.worst_ratio || b.worst_ratio.is_nan() {
                a.worst_ratio = b.worst_ratio;
                a.worst_slot = b.worst_slot;
            }
        }
        if other.worst_ratio > self.worst_ratio || other.worst_ratio.is_nan() {
            self.worst_ratio = other.worst_ratio;
            self.worst_slot = other.worst_slot;
            self.worst_time = Some(time);
        }
        self.extent = self.extent.max(other.extent);
        self.pass &= other.pass;
        self.frames += 1;
    }
}

/// Scene extent: bounding-box diagonal of the reference positions (≥ 1e-30).
pub fn extent(world: &[DAffine3]) -> f64 {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for w in world {
        lo = lo.min(w.translation);
        hi = hi.max(w.translation);
    }
    if world.is_empty() {
        return 1.0;
    }
    (hi - lo).length().max(1e-30)
}

/// Compares `result` with the reference, slot by slot, grouped by level.
pub fn compare(
    backend: &str,
    level_offsets: &[u32],
    reference: &[DAffine3],
    bounds: &[Rows],
    result: &[Affine32],
    tolerance_scale: f64,
) -> Report {
    assert_eq!(reference.len(), result.len());
    let errors: Vec<SlotErrors> = (0..reference.len())
        .into_par_iter()
        .with_min_len(4096)
        .map(|i| slot_errors(&reference[i], &bounds[i], &result[i]))
        .collect();
    report(backend, level_offsets, reference, &errors, tolerance_scale)
}

/// The report of per-slot `errors` (against their tolerances ×
/// `tolerance_scale`), grouped by level.
pub fn report(
    backend: &str,
    level_offsets: &[u32],
    reference: &[DAffine3],
    errors: &[SlotErrors],
    tolerance_scale: f64,
) -> Report {
    let extent = extent(reference);
    let mut levels = Vec::new();
    let mut worst = (0.0f64, None);
    for l in 0..level_offsets.len().saturating_sub(1) {
        let range = level_offsets[l] as usize..level_offsets[l + 1] as usize;
        let mut lr = LevelReport {
            level: l,
            nodes: range.len(),
            max_position_error: 0.0,
            max_position_error_relative: 0.0,
            max_rotation_error_rad: 0.0,
            max_scale_error: 0.0,
            worst_ratio: 0.0,
            worst_slot: range.start,
        };
        for i in range {
            let e = &errors[i];
            lr.max_position_error = lr.max_position_error.max(e.position);
            lr.max_rotation_error_rad = lr.max_rotation_error_rad.max(e.rotation);
            lr.max_scale_error = lr.max_scale_error.max(e.scale);
            let ratio = e.ratio() / tolerance_scale;
            if ratio > lr.worst_ratio || ratio.is_nan() {
                lr.worst_ratio = ratio;
                lr.worst_slot = i;
            }
        }
        lr.max_position_error_relative = lr.max_position_error / extent;
        if worst.1.is_none() || lr.worst_ratio > worst.0 || lr.worst_ratio.is_nan() {
            worst = (lr.worst_ratio, Some(lr.worst_slot));
        }
        levels.push(lr);
    }
    Report {
        backend: backend.to_string(),
        nodes: reference.len(),
        extent,
        tolerance_scale,
        levels,
        worst_ratio: worst.0,
        worst_slot: worst.1,
        worst_time: None,
        frames: 1,
        pass: worst.0 <= 1.0,
    }
}

const GAMMA8: f64 = 8.0 * U / (1.0 - 8.0 * U);
const GAMMA9: f64 = 9.0 * U / (1.0 - 9.0 * U);

/// First-order bounds on the position error of every vertex of a skinned
/// primitive, from the entrywise bounds `bounds` of the f32 worlds (see
/// [`error_bounds`]) carried through the palette product `P = W·IBM` (as a
/// child's world is), then through the blend `mode`:
///
/// - linear: the weighted sum of the eight palettes (`γ₈`) and the product
///   with the vertex (`γ₄`);
/// - dual quaternions: see [`dq_vertex_bound`].
///
/// Rigid primitives (and vertices whose weights are all zero) get the bound
/// of their node's world applied to each vertex.
///
/// A morphed primitive (`morph`: its weights in f64 and their f32 errors)
/// is bounded at its morphed vertices `v' = v + Σ wₖΔvₖ`, whose own f32
/// error `ε = Σ δwₖ·|Δvₖ| + 2u·n·(|v| + Σ |wₖ|·|Δvₖ|)` (n nonzero weights,
/// a product and a sum each) the blended transform carries: times
/// `‖M‖_F`, or `Σ wₖ‖Sₖ‖_F` for dual quaternions.
pub fn skinned_vertex_bounds(
    scene: &crate::scene::Scene,
    d: &crate::skin::DrawnPrimitive,
    (worlds, bounds): (&[DAffine3], &[Rows]),
    mode: crate::skin::Skinning,
    morph: Option<(&[f64], &[f64])>,
) -> Vec<f64> {
    let p = &scene.meshes[d.mesh as usize].primitives[d.primitive];
    let morphed = crate::skin::morph_f64(p, morph.map(|m| m.0));
    let morph_error = morph_errors(p, morph);
    let apply = |m: &Rows, e: &Rows, v: &DVec3| {
        let v = [v.x.abs(), v.y.abs(), v.z.abs()];
        let row = |r: usize| {
            let lin: f64 = (0..3).map(|c| e[r][c] * v[c]).sum::<f64>() + e[r][3];
            let mag: f64 = (0..3).map(|c| m[r][c].abs() * v[c]).sum::<f64>() + m[r][3].abs();
            lin + GAMMA4 * mag
        };
        DVec3::new(row(0), row(1), row(2)).length()
    };
    let own = (rows(&worlds[d.slot]), bounds[d.slot]);
    let own_norm = frobenius(&own.0, 0..3);
    let Some((skin, joints)) = &d.skin else {
        return morphed
            .iter()
            .zip(&morph_error)
            .map(|(v, e)| apply(&own.0, &own.1, v) + own_norm * e)
            .collect();
    };
    let ibm = &scene.skins[*skin as usize].inverse_bind;
    // Each palette entry and its entrywise error bound.
    let palette: Vec<(Rows, Rows)> = joints
        .iter()
        .zip(ibm)
        .map(|(&s, b)| {
            let (w, e) = (rows(&worlds[s]), &bounds[s]);
            let b = rows(b);
            let (wa, ba) = (abs_rows(&w), abs_rows(&b));
            let db: Rows = ba.map(|r| r.map(|x| U * x));
            let e = add_rows(
                &add_rows(&mul_rows(e, &ba, true), &mul_rows(&wa, &db, false), 1.0),
                &mul_rows(&wa, &ba, true),
                GAMMA4,
            );
            (rows(&(worlds[s] * ibm_affine(b))), e)
        })
        .collect();
    let rigid: Vec<DqEntry> = match mode {
        crate::skin::Skinning::Linear => Vec::new(),
        crate::skin::Skinning::DualQuaternion => {
            palette.iter().map(|(m, e)| dq_entry(m, e)).collect()
        }
    };
    morphed
        .iter()
        .zip(&morph_error)
        .zip(&p.joints)
        .zip(&p.weights)
        .map(|(((v, &ev), j), w)| {
            if w.iter().all(|&x| x == 0.0) {
                return apply(&own.0, &own.1, v) + own_norm * ev;
            }
            // The blends apply wₖ/Σw (`skin::blend_weights_f32`): each
            // weight within γ₉ of its exact share.
            let b = crate::skin::blend_weights_f64(w);
            if mode == crate::skin::Skinning::DualQuaternion {
                let pivot =
                    crate::skin::heaviest(w).map_or(0, |h| (0..h).filter(|&k| w[k] > 0.0).count());
                let used: Vec<(f64, &DqEntry)> = (0..8)
                    .filter(|&k| w[k] > 0.0)
                    .map(|k| (b[k], &rigid[j[k] as usize]))
                    .collect();
                let stretch: f64 = used.iter().map(|(w, e)| w * e.stretch_norm).sum();
                return dq_vertex_bound(&used, pivot, *v) + stretch * ev;
            }
            let (mut m, mut e, mut mag) = ([[0.0; 4]; 3], [[0.0; 4]; 3], [[0.0; 4]; 3]);
            for k in (0..8).filter(|&k| w[k] > 0.0) {
                let (pk, ek) = &palette[j[k] as usize];
                m = add_rows(&m, pk, b[k]);
                e = add_rows(&e, ek, b[k]);
                mag = add_rows(&mag, &abs_rows(pk), b[k]);
            }
            apply(&m, &add_rows(&e, &mag, GAMMA8 + GAMMA9), v) + frobenius(&mag, 0..3) * ev
        })
        .collect()
}

/// Per vertex of `p`, the f32 morph's error bound (see
/// [`skinned_vertex_bounds`]); zeros without `morph`.
fn morph_errors(p: &crate::mesh::Primitive, morph: Option<(&[f64], &[f64])>) -> Vec<f64> {
    let Some((w, dw)) = morph else {
        return vec![0.0; p.positions.len()];
    };
    let len = |d: &[f32; 3]| {
        ((d[0] as f64).powi(2) + (d[1] as f64).powi(2) + (d[2] as f64).powi(2)).sqrt()
    };
    let used = w
        .iter()
        .zip(dw)
        .filter(|(x, e)| **x != 0.0 || **e != 0.0)
        .count() as f64;
    (0..p.positions.len())
        .map(|v| {
            let (mut weight_err, mut magnitude) = (0.0, len(&p.positions[v]));
            for ((t, &wk), &ek) in p.targets.iter().zip(w).zip(dw) {
                let d = len(&t.positions[v]);
                weight_err += ek * d;
                magnitude += wk.abs() * d;
            }
            weight_err + 2.0 * U * used * magnitude * (1.0 + 1e-6)
        })
        .collect()
}

/// The f32 polar factor (eight Newton steps `X ← (X + X⁻ᵀ)/2`) is assumed
/// within this many units of rounding times `κ_F(A) = ‖A‖_F·‖A⁻¹‖_F` of
/// the exact one (Newton's iteration for the polar decomposition is
/// backward stable to about `κ·u`), as the propagation bound assumes the
/// device's `sin`/`atan2` within ~32 ulp.
pub const POLAR_ULPS: f64 = 16.0;

/// One palette entry split for dual-quaternion blending, in f64, with the
/// first-order bounds of its parts' errors in f32.
struct DqEntry {
    /// Its rotation and translation (the unit dual quaternion's parts).
    q: glam::DQuat,
    t: DVec3,
    /// The polar stretch `S = Qᵀ·A` and its Frobenius norm.
    stretch: DMat3,
    stretch_norm: f64,
    /// Bounds on `|δq|`, `‖δS‖_F` and `|δd|` (`d = ½·t·q`).
    dq: f64,
    ds: f64,
    dd: f64,
}

/// Splits palette entry `m` (error bound `e`) as `skin.rs` does, and bounds
/// each part's error: the entry's own (`ε = ‖E_lin‖_F`, `τ = ‖E_t‖`) moves
/// the polar factor by at most `ε·‖A⁻¹‖_F` in Frobenius norm (Li's bound, as
/// in [`compare`]'s rotation test), so the quaternion by half that angle;
/// `S = Qᵀ·A` moves by `‖δQ‖·‖A‖ + ε`; plus the f32 rounding of the split
/// ([`POLAR_ULPS`]`·κ·u` for the polar factor, `8u` for Shepperd's
/// quaternion and its normalisation, `γ₃·√3·‖A‖_F` for the product).
fn dq_entry(m: &Rows, e: &Rows) -> DqEntry {
    use crate::math::rotation::frob;
    let a = ibm_affine(*m);
    let (eps, tau) = (frobenius(e, 0..3), frobenius(e, 3..4));
    let (a_f, inv_f) = (frobenius(m, 0..3), frob(a.matrix3.inverse()));
    let kappa = a_f * inv_f;
    let (stretch, q, t) = crate::skin::split_f64(&a);
    let gamma3 = 3.0 * U / (1.0 - 3.0 * U);
    let d_rot = eps * inv_f + POLAR_ULPS * kappa * U;
    let dq = d_rot / (2.0 * std::f64::consts::SQRT_2) + 8.0 * U;
    DqEntry {
        q,
        t,
        stretch,
        stretch_norm: frob(stretch),
        dq,
        ds: d_rot * a_f + eps + gamma3 * 3f64.sqrt() * a_f,
        dd: 0.5 * (tau + t.length() * dq) + GAMMA4 * t.length(),
    }
}

/// First-order bound on the position error of one dual-quaternion-skinned
/// vertex `v` from its influences `(weight, entry)`: the blended real part
/// `b = Σ±wₖqₖ`, dual part `D = Σ±wₖdₖ` and stretch `S = Σwₖ·Sₖ` carry their
/// entries' errors (`|δb| ≤ Σwₖ|δqₖ|`, likewise for `D` and `S`, plus `γ₈`
/// of the sums' magnitudes); normalising divides by `|b|`; the translation
/// `t = 2·vec(D·b*)/|b|²` moves by `2|δD|/|b| + 6|D||δb|/|b|²`; and the
/// vertex `R(q̂)·S·v + t` by `2|δq̂|·|S·v| + ‖δS‖·|v| + |δt|`, plus `γ₈` of
/// its magnitude for building and applying the matrix in f32.
fn dq_vertex_bound(used: &[(f64, &DqEntry)], pivot: usize, v: DVec3) -> f64 {
    use glam::DQuat;
    let zero = DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    let (mut b, mut dual, mut s) = (zero, zero, DMat3::ZERO);
    let (mut db, mut dd, mut ds) = (0.0, 0.0, 0.0);
    let (mut sum_w, mut mag_d, mut mag_s) = (0.0, 0.0, 0.0);
    let pivot = used[pivot].1.q;
    for &(w, k) in used {
        let sign = if pivot.dot(k.q) < 0.0 { -w } else { w };
        b += k.q * sign;
        dual += DQuat::from_xyzw(k.t.x, k.t.y, k.t.z, 0.0) * k.q * (0.5 * sign);
        s += k.stretch * w;
        db += w * k.dq;
        dd += w * k.dd;
        ds += w * k.ds;
        sum_w += w;
        mag_d += w * 0.5 * k.t.length();
        mag_s += w * k.stretch_norm;
    }
    // The sums' rounding, and the weights' (each within γ₉ of wₖ/Σw).
    db += (GAMMA8 + GAMMA9) * sum_w;
    dd += (GAMMA8 + GAMMA9) * mag_d;
    ds += (GAMMA8 + GAMMA9) * mag_s;
    let nb = b.length();
    let nd = dual.length();
    let dqh = db / nb + 4.0 * U;
    let dt = 2.0 * dd / nb + 6.0 * nd * db / (nb * nb) + GAMMA8 * 2.0 * nd / nb;
    let sv = (s * v).length();
    let t = 2.0 * nd / nb;
    2.0 * dqh * sv + ds * v.length() + dt + GAMMA8 * (sv + t)
}

fn ibm_affine(r: Rows) -> DAffine3 {
    let col = |c: usize| DVec3::new(r[0][c], r[1][c], r[2][c]);
    DAffine3 {
        matrix3: DMat3::from_cols(col(0), col(1), col(2)),
        translation: col(3),
    }
}

/// Skinned (and rigid) vertex positions of one backend against the f64
/// truth: per drawn primitive the largest distance, the extent of its f64
/// positions and the worst error/tolerance, merged over frames.
#[derive(Debug, Clone, Default, Serialize)]
pub struct VertexReport {
    pub backend: String,
    /// The blend checked: `linear` or `dual-quaternion`.
    pub skinning: String,
    pub primitives: usize,
    pub skinned_primitives: usize,
    pub vertices: usize,
    pub max_error: f64,
    /// `max_error` relative to the extent of the primitive it is on.
    pub max_error_relative: f64,
    pub worst_ratio: f64,
    /// Drawn primitive (node, placement, primitive) of the worst ratio.
    pub worst: Option<(u32, Option<u32>, usize)>,
    pub worst_time: Option<f64>,
    pub pass: bool,
}

impl VertexReport {
    pub fn new(backend: &str, skinning: crate::skin::Skinning) -> VertexReport {
        VertexReport {
            backend: backend.into(),
            skinning: skinning.name().into(),
            pass: true,
            ..Default::default()
        }
    }

    /// Folds one primitive of one frame in.
    pub fn add(
        &mut self,
        d: &crate::skin::DrawnPrimitive,
        truth: &[DVec3],
        got: &[glam::Vec3],
        tolerance: &[f64],
        tolerance_scale: f64,
        time: f64,
    ) {
        let (lo, hi) = truth
            .iter()
            .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(*v), hi.max(*v))
            });
        let extent = (hi - lo).length().max(1e-30);
        for ((t, g), tol) in truth.iter().zip(got).zip(tolerance) {
            let e = t.distance(g.as_dvec3());
            let ratio = if !e.is_finite() {
                f64::INFINITY
            } else if e == 0.0 {
                0.0
            } else if !(tol.is_finite() && *tol > 0.0) {
                f64::INFINITY
            } else {
                e / (tol * tolerance_scale)
            };
            self.max_error = self.max_error.max(e);
            self.max_error_relative = self.max_error_relative.max(e / extent);
            if ratio > self.worst_ratio || self.worst.is_none() {
                self.worst_ratio = ratio.max(self.worst_ratio);
                self.worst = Some((d.node, d.placement, d.primitive));
                self.worst_time = Some(time);
            }
        }
        if got.len() != truth.len() {
            self.worst_ratio = f64::INFINITY;
        }
        self.pass = self.worst_ratio <= 1.0;
    }
}

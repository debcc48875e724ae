//! Rotation representations and the conversions between them: unit
//! quaternions, 3×3 rotation matrices, axis–angle (with Rodrigues' formula),
//! rotation vectors (axis × angle) and Euler angles in all twelve axis
//! sequences, intrinsic or extrinsic.
//!
//! Everything here is f64: it is the reference the f32 paths are checked
//! against. Conventions are in [`crate::math`].

use glam::{DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// Axis sequence of an Euler-angle triple `(a1, a2, a3)`: the rotation is made
/// of `a1` about the first axis, `a2` about the second and `a3` about the third.
/// The six Tait–Bryan sequences use three different axes; the six proper Euler
/// sequences repeat the first axis last.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum EulerOrder {
    XYZ,
    XZY,
    YXZ,
    YZX,
    ZXY,
    ZYX,
    XYX,
    XZX,
    YXY,
    YZY,
    ZXZ,
    ZYZ,
}

/// Whether the Euler axes move with the body.
///
/// - `Intrinsic`: each rotation is about the axis of the frame already rotated
///   by the previous ones. `XYZ` intrinsic is the matrix `Rx(a1)·Ry(a2)·Rz(a3)`.
/// - `Extrinsic`: each rotation is about the fixed world axis. `XYZ` extrinsic
///   is `Rz(a3)·Ry(a2)·Rx(a1)` — the same rotation as intrinsic `ZYX` with the
///   angles reversed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum EulerFrame {
    Intrinsic,
    Extrinsic,
}

impl EulerOrder {
    pub const ALL: [EulerOrder; 12] = [
        EulerOrder::XYZ,
        EulerOrder::XZY,
        EulerOrder::YXZ,
        EulerOrder::YZX,
        EulerOrder::ZXY,
        EulerOrder::ZYX,
        EulerOrder::XYX,
        EulerOrder::XZX,
        EulerOrder::YXY,
        EulerOrder::YZY,
        EulerOrder::ZXZ,
        EulerOrder::ZYZ,
    ];

    /// The three axis indices (0 = X, 1 = Y, 2 = Z) in application order.
    pub fn axes(self) -> [usize; 3] {
        use EulerOrder::*;
        match self {
            XYZ => [0, 1, 2],
            XZY => [0, 2, 1],
            YXZ => [1, 0, 2],
            YZX => [1, 2, 0],
            ZXY => [2, 0, 1],
            ZYX => [2, 1, 0],
            XYX => [0, 1, 0],
            XZX => [0, 2, 0],
            YXY => [1, 0, 1],
            YZY => [1, 2, 1],
            ZXZ => [2, 0, 2],
            ZYZ => [2, 1, 2],
        }
    }

    fn from_axes(axes: [usize; 3]) -> EulerOrder {
        *EulerOrder::ALL
            .iter()
            .find(|o| o.axes() == axes)
            .expect("every axis triple used here is one of the twelve orders")
    }

    /// The same axes in reverse order (extrinsic ↔ intrinsic).
    pub fn reversed(self) -> EulerOrder {
        let [a, b, c] = self.axes();
        EulerOrder::from_axes([c, b, a])
    }

    pub fn is_proper(self) -> bool {
        let [a, _, c] = self.axes();
        a == c
    }
}

fn unit_axis(i: usize) -> DVec3 {
    [DVec3::X, DVec3::Y, DVec3::Z][i]
}

/// Quaternion of Euler angles (radians) in the given order and frame.
pub fn euler_to_quat(order: EulerOrder, frame: EulerFrame, angles: DVec3) -> DQuat {
    let [i, j, k] = order.axes();
    let q1 = DQuat::from_axis_angle(unit_axis(i), angles.x);
    let q2 = DQuat::from_axis_angle(unit_axis(j), angles.y);
    let q3 = DQuat::from_axis_angle(unit_axis(k), angles.z);
    match frame {
        // Intrinsic: M = R1 R2 R3 (a vector is rotated by R3 first, in the body frame).
        EulerFrame::Intrinsic => q1 * q2 * q3,
        // Extrinsic: first R1 about the world axis, then R2, then R3.
        EulerFrame::Extrinsic => q3 * q2 * q1,
    }
}

/// Euler angles (radians) of a rotation, in the given order and frame.
///
/// The middle angle is in `[-π/2, π/2]` (Tait–Bryan) or `[0, π]` (proper
/// Euler); the others in `(-π, π]`. At gimbal lock (middle angle at a limit)
/// only the sum or difference of the outer angles is defined: the third angle
/// is then set to 0 and the first carries the whole rotation.
pub fn quat_to_euler(q: DQuat, order: EulerOrder, frame: EulerFrame) -> DVec3 {
    match frame {
        EulerFrame::Intrinsic => intrinsic_from_matrix(DMat3::from_quat(q), order),
        EulerFrame::Extrinsic => {
            let a = intrinsic_from_matrix(DMat3::from_quat(q), order.reversed());
            DVec3::new(a.z, a.y, a.x)
        }
    }
}

/// Below this `cos` of the middle angle (Tait–Bryan) or `sin` (proper), the
/// outer axes are treated as aligned. The outer angles are then read from
/// entries of size ~`cos b`, whose rounding (~1e-16) would make them wrong by
/// ~1e-16 / cos b; at 1e-7 both branches recover the rotation to ~1e-7 rad.
const GIMBAL_EPS: f64 = 1e-7;

fn intrinsic_from_matrix(m: DMat3, order: EulerOrder) -> DVec3 {
    // r(row, col) for column-major glam storage.
    let r = |row: usize, col: usize| m.col(col)[row];
    let [i, j, k_or_i] = order.axes();
    if order.is_proper() {
        let k = 3 - i - j;
        let sign = parity(i, j, k);
        // atan2 of (sin b, cos b) stays accurate near 0 and π, where acos does not.
        let sb = r(i, j).hypot(r(i, k));
        let b = sb.atan2(r(i, i));
        if sb < GIMBAL_EPS {
            let a = (sign * r(k, j)).atan2(r(j, j));
            DVec3::new(a, b, 0.0)
        } else {
            let a = r(j, i).atan2(-sign * r(k, i));
            let c = r(i, j).atan2(sign * r(i, k));
            DVec3::new(a, b, c)
        }
    } else {
        let k = k_or_i;
        let sign = parity(i, j, k);
        // atan2 of (sin b, cos b) stays accurate near ±π/2, where asin does not.
        let cb = r(i, i).hypot(r(i, j));
        let b = (sign * r(i, k)).atan2(cb);
        if cb < GIMBAL_EPS {
            let a = (sign * r(k, j)).atan2(r(j, j));
            DVec3::new(a, b, 0.0)
        } else {
            let a = (-sign * r(j, k)).atan2(r(k, k));
            let c = (-sign * r(i, j)).atan2(r(i, i));
            DVec3::new(a, b, c)
        }
    }
}

/// +1 when (i, j, k) is an even permutation of (0, 1, 2), else −1.
fn parity(i: usize, j: usize, k: usize) -> f64 {
    if (i, j, k) == (0, 1, 2) || (i, j, k) == (1, 2, 0) || (i, j, k) == (2, 0, 1) {
        1.0
    } else {
        -1.0
    }
}

/// Unit quaternion of a rotation by `angle` radians about `axis` (any
/// non-zero length). `None` when the axis has zero length or is not finite.
pub fn axis_angle_to_quat(axis: DVec3, angle: f64) -> Option<DQuat> {
    let axis = axis.try_normalize()?;
    Some(DQuat::from_axis_angle(axis, angle))
}

/// Unit axis and angle in `[0, π]` of a unit quaternion. The axis of the
/// identity is +X by convention.
pub fn quat_to_axis_angle(q: DQuat) -> (DVec3, f64) {
    // Take the hemisphere with w ≥ 0 so the angle is the shorter one.
    let q = if q.w < 0.0 { -q } else { q };
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-300 {
        return (DVec3::X, 0.0);
    }
    // atan2 keeps full precision for small and near-π angles alike.
    (v / s, 2.0 * s.atan2(q.w))
}

/// Quaternion of a rotation vector `axis × angle` (radians): the exponential map.
pub fn rotation_vector_to_quat(v: DVec3) -> DQuat {
    let angle = v.length();
    if angle < 1e-300 {
        return DQuat::IDENTITY;
    }
    DQuat::from_axis_angle(v / angle, angle)
}

/// Rotation vector (axis × angle, angle in `[0, π]`) of a unit quaternion.
pub fn quat_to_rotation_vector(q: DQuat) -> DVec3 {
    let (axis, angle) = quat_to_axis_angle(q);
    axis * angle
}

/// Rodrigues' rotation formula: `v` rotated by `angle` about the unit `axis`,
/// `v cosθ + (k × v) sinθ + k (k·v)(1 − cosθ)`.
pub fn rodrigues(axis: DVec3, angle: f64, v: DVec3) -> DVec3 {
    let k = axis.normalize();
    let (s, c) = angle.sin_cos();
    v * c + k.cross(v) * s + k * k.dot(v) * (1.0 - c)
}

/// Rotation matrix of a unit quaternion, written out from `x' = q x q*`.
pub fn quat_to_mat3(q: DQuat) -> DMat3 {
    let (x, y, z, w) = (q.x, q.y, q.z, q.w);
    DMat3::from_cols(
        DVec3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + w * z),
            2.0 * (x * z - w * y),
        ),
        DVec3::new(
            2.0 * (x * y - w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z + w * x),
        ),
        DVec3::new(
            2.0 * (x * z + w * y),
            2.0 * (y * z - w * x),
            1.0 - 2.0 * (x * x + y * y),
        ),
    )
}

/// Largest deviation from orthonormality accepted for a rotation matrix in a
/// scene file: every entry of `MᵀM − I` and `det M − 1` within this.
pub const ROTATION_MATRIX_TOLERANCE: f64 = 1e-4;

/// Checks that `m` is a rotation (orthonormal, determinant +1, within
/// [`ROTATION_MATRIX_TOLERANCE`]) and returns its unit quaternion, or a
/// sentence saying what is wrong.
pub fn rotation_matrix_to_quat(m: DMat3) -> Result<DQuat, String> {
    if !m.is_finite() {
        return Err("rotation matrix has a non-finite entry".into());
    }
    let gram = m.transpose() * m - DMat3::IDENTITY;
    let off = gram
        .to_cols_array()
        .iter()
        .fold(0.0f64, |a, &b| a.max(b.abs()));
    if off > ROTATION_MATRIX_TOLERANCE {
        return Err(format!(
            "rotation matrix is not orthonormal: max |MᵀM − I| = {off:.3e} > {ROTATION_MATRIX_TOLERANCE:e}"
        ));
    }
    let det = m.determinant();
    if (det - 1.0).abs() > ROTATION_MATRIX_TOLERANCE {
        return Err(format!(
            "rotation matrix has determinant {det:.6} (a rotation has +1; -1 is a reflection)"
        ));
    }
    Ok(DQuat::from_mat3(&m).normalize())
}

/// Rotation factor `R` of the polar decomposition `M = R·P` (P symmetric
/// positive semi-definite), by Higham's scaled Newton iteration. For a matrix
/// with negative determinant the result has determinant −1. This is the
/// rotation (or rotation–reflection) "closest" to `M`, which is how rotation
/// errors of sheared or non-uniformly scaled world matrices are measured.
pub fn polar_rotation(m: DMat3) -> DMat3 {
    let mut x = m;
    for _ in 0..64 {
        let det = x.determinant();
        if det.abs() < 1e-300 || !det.is_finite() {
            return x;
        }
        let inv_t = x.inverse().transpose();
        // Frobenius-norm scaling speeds up convergence from far-off scales.
        let g = (frob(inv_t) / frob(x)).sqrt();
        let next = (x * g + inv_t * (1.0 / g)) * 0.5;
        let delta = frob(next - x);
        x = next;
        if delta < 1e-15 * frob(x) {
            break;
        }
    }
    x
}

/// The Frobenius norm of `m`.
pub fn frob(m: DMat3) -> f64 {
    m.to_cols_array().iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Angle (radians, in `[0, π]`) of the rotation taking orthogonal `a` to
/// orthogonal `b`, accurate for tiny angles (atan2 of the skew and symmetric
/// parts of `aᵀb` rather than acos of the trace).
pub fn angle_between(a: DMat3, b: DMat3) -> f64 {
    let r = a.transpose() * b;
    let skew = DVec3::new(
        r.col(1).z - r.col(2).y,
        r.col(2).x - r.col(0).z,
        r.col(0).y - r.col(1).x,
    ) * 0.5;
    let cos = (r.col(0).x + r.col(1).y + r.col(2).z - 1.0) * 0.5;
    skew.length().atan2(cos)
}

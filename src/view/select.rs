//! Selecting in the window: a click picks the placement under the cursor
//! from the world transforms the GPU computed at the shown time; the
//! selection is highlighted and printed with its transforms and its error
//! against the f64 reference, and `F` frames it.

use std::fmt::Write as _;

use glam::{DAffine3, DQuat};

use crate::{
    bind::Binding,
    flat::Flat,
    math::{
        Affine32,
        rotation::{
            EulerFrame, EulerOrder, quat_to_axis_angle, quat_to_euler, quat_to_rotation_vector,
        },
    },
    scene::Scene,
};

fn v3(v: glam::DVec3) -> String {
    format!("({:.6}, {:.6}, {:.6})", v.x, v.y, v.z)
}

/// The selection's report: its local transform in every rotation
/// representation, its world matrix from the GPU and from the f64
/// reference, and its position, angle and scale errors against their
/// tolerance (the same bounds as `validate`, along its chain of ancestors:
/// [`crate::headless::slot_check`]).
pub(super) fn report(
    scene: &Scene,
    flat: &Flat,
    binding: Option<&Binding>,
    time: f64,
    worlds: &[Affine32],
    slot: usize,
) -> String {
    let (local, reference, e) =
        crate::headless::slot_check(scene, flat, binding, time, slot, &worlds[slot]);
    let (s, q, t) = local.to_scale_rotation_translation();
    let q: DQuat = q.normalize();
    let (axis, angle) = quat_to_axis_angle(q);
    let euler = quat_to_euler(q, EulerOrder::XYZ, EulerFrame::Intrinsic);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "  local at t = {time:.4} s: translation {}, scale {}",
        v3(t),
        v3(s)
    );
    let _ = writeln!(
        out,
        "    rotation: quaternion [{:.6}, {:.6}, {:.6}, {:.6}] (x, y, z, w); axis {} angle {:.4}°; \
         rotation vector {}; Euler XYZ intrinsic {}°",
        q.x,
        q.y,
        q.z,
        q.w,
        v3(axis),
        angle.to_degrees(),
        v3(quat_to_rotation_vector(q)),
        v3(euler * (180.0 / std::f64::consts::PI)),
    );
    let rows = |m: &DAffine3| {
        let c = m.matrix3;
        (0..3)
            .map(|r| {
                format!(
                    "[{:.6} {:.6} {:.6} | {:.6}]",
                    c.col(0)[r],
                    c.col(1)[r],
                    c.col(2)[r],
                    m.translation[r]
                )
            })
            .collect::<Vec<_>>()
            .join(" ")
    };
    let _ = writeln!(out, "  world, GPU: {}", rows(&worlds[slot].to_daffine()));
    let _ = writeln!(out, "  world, f64: {}", rows(&reference));
    let _ = write!(
        out,
        "  GPU error: position {:.3e} (tolerance {:.3e}), angle {:.3e} rad ({:.3e}), scale {:.3e} ({:.3e}): {:.3} of its tolerance",
        e.position,
        e.position_tol,
        e.rotation,
        e.rotation_tol,
        e.scale,
        e.scale_tol,
        e.ratio()
    );
    out
}

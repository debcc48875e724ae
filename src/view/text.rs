//! The panels' monospaced text: labels that keep their lines (shrunk to
//! fit where asked), and the vectors, rotations and matrices they show.

use egui::RichText;
use glam::{DAffine3, DMat3, DQuat, DVec3};

use super::panels::Repr;
use crate::math::rotation::{
    quat_to_axis_angle, quat_to_euler, quat_to_mat3, quat_to_rotation_vector,
};

/// Monospaced text that keeps its lines (a matrix row is not wrapped).
pub(super) fn mono(ui: &mut egui::Ui, text: impl Into<String>) {
    ui.add(
        egui::Label::new(RichText::new(text.into()).monospace())
            .wrap_mode(egui::TextWrapMode::Extend),
    );
}

/// [`mono`], its font shrunk (to 7 points at least) until the widest line
/// fits the panel's width (the selection's matrices).
pub(super) fn mono_fit(ui: &mut egui::Ui, text: impl Into<String>) {
    let text = text.into();
    let size = egui::TextStyle::Monospace.resolve(ui.style()).size;
    let widest = text.lines().map(|l| l.chars().count()).max().unwrap_or(0) as f32;
    let glyph = ui.fonts_mut(|f| f.glyph_width(&egui::FontId::monospace(size), '0'));
    let needed = widest * glyph;
    let fit = if needed > ui.available_width() && needed > 0.0 {
        (size * ui.available_width() / needed).max(7.0)
    } else {
        size
    };
    ui.add(
        egui::Label::new(RichText::new(text).monospace().size(fit))
            .wrap_mode(egui::TextWrapMode::Extend),
    );
}

pub(super) fn v3(v: glam::DVec3) -> String {
    format!("({:.4}, {:.4}, {:.4})", v.x, v.y, v.z)
}

pub(super) fn rotation_text(q: DQuat, repr: Repr) -> String {
    match repr {
        Repr::Quaternion => format!("[{:.6}, {:.6}, {:.6}, {:.6}]", q.x, q.y, q.z, q.w),
        Repr::Euler(order, frame) => {
            let a = quat_to_euler(q, order, frame) * (180.0 / std::f64::consts::PI);
            format!("({:.4}°, {:.4}°, {:.4}°)", a.x, a.y, a.z)
        }
        Repr::AxisAngle => {
            let (axis, angle) = quat_to_axis_angle(q);
            format!("axis {}\nangle {:.4}°", v3(axis), angle.to_degrees())
        }
        Repr::RotationVector => v3(quat_to_rotation_vector(q)),
        Repr::Matrix => matrix_rows(quat_to_mat3(q), None, 6).join("\n"),
    }
}

pub(super) fn matrix_text(m: &DAffine3) -> String {
    matrix_rows(m.matrix3, Some(m.translation), 4).join("\n")
}

/// The rows of `l` (with `t` after a bar), each number to `places`
/// decimals: the panel's and the printed report's matrices.
pub(super) fn matrix_rows(l: DMat3, t: Option<DVec3>, places: usize) -> Vec<String> {
    let w = places + 4;
    (0..3)
        .map(|r| {
            let (a, b, c) = (l.col(0)[r], l.col(1)[r], l.col(2)[r]);
            match t {
                Some(t) => format!(
                    "[{a:w$.places$} {b:w$.places$} {c:w$.places$} | {:w$.places$}]",
                    t[r]
                ),
                None => format!("[{a:w$.places$} {b:w$.places$} {c:w$.places$}]"),
            }
        })
        .collect()
}

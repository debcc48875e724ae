//! Animated properties of a scene camera's lens (glTF
//! `KHR_animation_pointer`, `/cameras/N/perspective/yfov` and the like):
//! one scalar a key, in STEP, LINEAR or CUBICSPLINE, sampled in f64 by the
//! morph weights' sampler ([`super::weights`], one target).

use super::weights::WeightChannel;

/// Which number of the lens a channel moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LensProperty {
    /// Perspective: vertical field of view, radians.
    Yfov,
    /// Perspective: width / height.
    AspectRatio,
    /// Either kind: the near plane.
    Znear,
    /// Either kind: the far plane.
    Zfar,
    /// Orthographic: half the view's width.
    Xmag,
    /// Orthographic: half the view's height.
    Ymag,
}

impl LensProperty {
    /// The property a glTF pointer's tail names (`perspective/yfov`, …),
    /// and whether it belongs to a perspective lens (else orthographic).
    pub fn parse(tail: &str) -> Option<(LensProperty, bool)> {
        Some(match tail {
            "perspective/yfov" => (LensProperty::Yfov, true),
            "perspective/aspectRatio" => (LensProperty::AspectRatio, true),
            "perspective/znear" => (LensProperty::Znear, true),
            "perspective/zfar" => (LensProperty::Zfar, true),
            "orthographic/xmag" => (LensProperty::Xmag, false),
            "orthographic/ymag" => (LensProperty::Ymag, false),
            "orthographic/znear" => (LensProperty::Znear, false),
            "orthographic/zfar" => (LensProperty::Zfar, false),
            _ => return None,
        })
    }
}

/// One animated lens property of camera `camera`.
#[derive(Debug, Clone, PartialEq)]
pub struct LensChannel {
    pub camera: u32,
    pub property: LensProperty,
    /// The keys: one target; `node` unused (0).
    pub keys: WeightChannel,
}

impl LensChannel {
    /// The property's value at clip time `t` (held before the first key
    /// and after the last).
    pub fn sample(&self, t: f64) -> f64 {
        let mut out = [0.0];
        self.keys.sample_f64(t, &mut out);
        out[0]
    }
}

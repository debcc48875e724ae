//! Animated material properties (glTF `KHR_animation_pointer`,
//! `/materials/M/pbrMetallicRoughness/baseColorFactor` and the like): each
//! channel a vector of one to four numbers a key, in STEP, LINEAR or
//! CUBICSPLINE, sampled per component in f64 by the morph weights' sampler
//! ([`super::weights`], one "target" a component).

use super::weights::WeightChannel;

/// Which property of a material a channel moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MaterialProperty {
    /// `pbrMetallicRoughness/baseColorFactor`: linear RGBA.
    BaseColor,
    /// `emissiveFactor`: linear RGB.
    Emissive,
    /// `alphaCutoff`.
    AlphaCutoff,
    /// `KHR_texture_transform` of the texture whose coordinates the
    /// material's textures share: `offset` (u, v), `rotation` (radians),
    /// `scale` (u, v).
    UvOffset,
    UvRotation,
    UvScale,
}

/// The texture slots a `KHR_texture_transform` pointer may name, as glTF
/// spells their path under the material.
pub const TEXTURE_SLOTS: [&str; 5] = [
    "pbrMetallicRoughness/baseColorTexture",
    "pbrMetallicRoughness/metallicRoughnessTexture",
    "normalTexture",
    "occlusionTexture",
    "emissiveTexture",
];

impl MaterialProperty {
    /// The property a pointer's tail under `/materials/M/` names, and for a
    /// texture transform the texture slot's index in [`TEXTURE_SLOTS`].
    pub fn parse(tail: &str) -> Option<(MaterialProperty, Option<usize>)> {
        Some(match tail {
            "pbrMetallicRoughness/baseColorFactor" => (MaterialProperty::BaseColor, None),
            "emissiveFactor" => (MaterialProperty::Emissive, None),
            "alphaCutoff" => (MaterialProperty::AlphaCutoff, None),
            _ => {
                let (slot, property) = tail.split_once("/extensions/KHR_texture_transform/")?;
                let slot = TEXTURE_SLOTS.iter().position(|s| *s == slot)?;
                let property = match property {
                    "offset" => MaterialProperty::UvOffset,
                    "rotation" => MaterialProperty::UvRotation,
                    "scale" => MaterialProperty::UvScale,
                    _ => return None,
                };
                (property, Some(slot))
            }
        })
    }

    /// Numbers a key.
    pub fn components(self) -> usize {
        match self {
            MaterialProperty::BaseColor => 4,
            MaterialProperty::Emissive => 3,
            MaterialProperty::UvOffset | MaterialProperty::UvScale => 2,
            MaterialProperty::AlphaCutoff | MaterialProperty::UvRotation => 1,
        }
    }
}

/// One animated property of glTF material `material`.
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialChannel {
    pub material: u32,
    pub property: MaterialProperty,
    /// The keys: [`MaterialProperty::components`] targets; `node` unused.
    pub keys: WeightChannel,
}

impl MaterialChannel {
    /// The property's value at clip time `t` (held before the first key
    /// and after the last), one number a component.
    pub fn sample(&self, t: f64) -> Vec<f64> {
        let mut out = vec![0.0; self.keys.targets];
        self.keys.sample_f64(t, &mut out);
        out
    }
}

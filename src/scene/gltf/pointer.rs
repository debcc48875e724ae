//! `KHR_animation_pointer`: channels whose target is a JSON pointer into
//! the document instead of a node and path.
//!
//! - `/nodes/N/translation`, `rotation`, `scale` and `weights` become the
//!   plain channels they mean (so they play exactly as those do);
//! - `/cameras/N/perspective/{yfov, aspectRatio, znear, zfar}` and
//!   `/cameras/N/orthographic/{xmag, ymag, znear, zfar}` become lens
//!   channels of their animation's clip ([`crate::anim::lens`]);
//! - `/materials/M/pbrMetallicRoughness/baseColorFactor`, `emissiveFactor`,
//!   `alphaCutoff` and the `KHR_texture_transform` `offset`, `rotation` and
//!   `scale` of the texture whose coordinates the material's textures share
//!   become material channels ([`crate::anim::material`]);
//! - any other pointer is skipped with one warning naming it, and the rest
//!   of the clip plays.
//!
//! The rewrite runs on the JSON before the `gltf` crate parses it, which
//! knows no `pointer` path.

use std::path::Path;

use super::no_panic;
use crate::{
    anim::{
        lens::{LensChannel, LensProperty},
        material::{MaterialChannel, MaterialProperty},
        weights::WeightChannel,
    },
    camera::{Lens, SceneCamera},
    scene::SceneError,
};

const EXTENSION: &str = "KHR_animation_pointer";

/// A camera or material pointer channel taken out of animation
/// `animation`.
pub(super) struct TakenPointer {
    animation: usize,
    sampler: usize,
    target: Taken,
    pointer: String,
}

#[derive(Clone, Copy)]
enum Taken {
    Camera {
        camera: u32,
        property: LensProperty,
        perspective: bool,
    },
    /// A material's property; a texture transform's texture slot.
    Material(u32, MaterialProperty, Option<usize>),
}

/// Rewrites node pointers into plain channels and takes camera pointers
/// out (returned, to be read once the buffers are); other pointers are
/// dropped, one warning each. The extension leaves `extensionsRequired`,
/// since it is handled here.
pub(super) fn take_pointers(
    file: &Path,
    value: &mut serde_json::Value,
    warnings: &mut Vec<String>,
) -> Vec<TakenPointer> {
    if let Some(req) = value
        .get_mut("extensionsRequired")
        .and_then(|r| r.as_array_mut())
    {
        req.retain(|e| e.as_str() != Some(EXTENSION));
    }
    let mut cameras = Vec::new();
    let mut skipped: Vec<String> = Vec::new();
    let Some(animations) = value.get_mut("animations").and_then(|a| a.as_array_mut()) else {
        return cameras;
    };
    for (a, anim) in animations.iter_mut().enumerate() {
        let Some(channels) = anim.get_mut("channels").and_then(|c| c.as_array_mut()) else {
            continue;
        };
        channels.retain_mut(|c| {
            let target = c.get("target");
            if target.and_then(|t| t.get("path")).and_then(|p| p.as_str()) != Some("pointer") {
                return true;
            }
            let pointer = target
                .and_then(|t| t.get("extensions"))
                .and_then(|e| e.get(EXTENSION))
                .and_then(|e| e.get("pointer"))
                .and_then(|p| p.as_str())
                .unwrap_or("")
                .to_string();
            let sampler = c.get("sampler").and_then(|s| s.as_u64());
            match (parse(&pointer), sampler) {
                (Some(Target::Node(n, path)), _) => {
                    c["target"] = serde_json::json!({ "node": n, "path": path });
                    true
                }
                (Some(Target::Taken(target)), Some(s)) => {
                    cameras.push(TakenPointer {
                        animation: a,
                        sampler: s as usize,
                        target,
                        pointer,
                    });
                    false
                }
                (target, _) => {
                    let why = match target {
                        Some(_) => "the channel has no sampler",
                        None => "not a pointer orrery animates",
                    };
                    let shown = format!("animation {a}: pointer {pointer:?} skipped ({why})");
                    if !skipped.contains(&shown) {
                        skipped.push(shown);
                    }
                    false
                }
            }
        });
    }
    for s in skipped {
        warnings.push(format!("{}: {s}", file.display()));
    }
    cameras
}

enum Target {
    Node(u64, &'static str),
    Taken(Taken),
}

fn parse(pointer: &str) -> Option<Target> {
    let rest = pointer.strip_prefix('/')?;
    let (collection, rest) = rest.split_once('/')?;
    let (index, tail) = rest.split_once('/')?;
    let index: u64 = index.parse().ok()?;
    match collection {
        "nodes" => {
            let path = ["translation", "rotation", "scale", "weights"]
                .into_iter()
                .find(|p| *p == tail)?;
            Some(Target::Node(index, path))
        }
        "cameras" => {
            let (property, perspective) = LensProperty::parse(tail)?;
            Some(Target::Taken(Taken::Camera {
                camera: u32::try_from(index).ok()?,
                property,
                perspective,
            }))
        }
        "materials" => {
            let (property, slot) = MaterialProperty::parse(tail)?;
            Some(Target::Taken(Taken::Material(
                u32::try_from(index).ok()?,
                property,
                slot,
            )))
        }
        _ => None,
    }
}

/// Animated lens and material channels, each with its animation.
pub(super) type PointerChannels = (Vec<(usize, LensChannel)>, Vec<(usize, MaterialChannel)>);

/// Reads each camera and material pointer's keys: per animation, its lens
/// and material channels. A pointer to a camera or material that is not
/// there, to the other kind of lens, keys of the wrong size or keys that
/// make the lens invalid is an error naming the animation and the pointer;
/// a texture transform of a texture whose coordinates the others do not
/// share is skipped with a warning.
pub(super) fn read_pointer_channels(
    file: &Path,
    document: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    pointers: Vec<TakenPointer>,
    cameras: &[SceneCamera],
    warnings: &mut Vec<String>,
) -> Result<PointerChannels, SceneError> {
    let json = document.as_json();
    let (mut lenses, mut materials) = (Vec::new(), Vec::new());
    for p in pointers {
        let err = |problem: String| SceneError::Parse {
            file: file.to_path_buf(),
            message: format!(
                "animation {}, pointer {:?}: {problem}",
                p.animation, p.pointer
            ),
        };
        let components = match p.target {
            Taken::Camera {
                camera,
                perspective,
                ..
            } => {
                let Some(c) = cameras.get(camera as usize) else {
                    return Err(err(format!("the file has {} cameras", cameras.len())));
                };
                if matches!(c.lens, Lens::Perspective { .. }) != perspective {
                    return Err(err(format!("camera {camera} is {}", c.lens.describe())));
                }
                1
            }
            Taken::Material(m, property, slot) => {
                let Some(material) = document.materials().nth(m as usize) else {
                    return Err(err(format!(
                        "the file has {} materials",
                        json.materials.len()
                    )));
                };
                if let Some(slot) = slot {
                    let refs = super::materials::references(&material);
                    let shared = super::materials::coordinates_of(&refs);
                    if refs[slot].is_none() || refs[slot] != shared {
                        warnings.push(format!(
                            "{}: animation {}: pointer {:?} skipped (not the texture whose coordinates the material's textures read)",
                            file.display(),
                            p.animation,
                            p.pointer
                        ));
                        continue;
                    }
                }
                property.components()
            }
        };
        let sampler = json
            .animations
            .get(p.animation)
            .and_then(|a| a.samplers.get(p.sampler))
            .ok_or_else(|| err(format!("sampler {} is out of range", p.sampler)))?;
        let interpolation = match super::interpolation_of(sampler) {
            Some(i) => i,
            None => return Err(err("unknown interpolation".into())),
        };
        let floats = |index: usize, n: usize| -> Result<Vec<f64>, SceneError> {
            let accessor = document
                .accessors()
                .nth(index)
                .ok_or_else(|| err(format!("accessor {index} is out of range")))?;
            if accessor.dimensions().multiplicity() != n
                || accessor.data_type() != gltf::accessor::DataType::F32
            {
                return Err(err(format!(
                    "accessor {index} is not FLOAT with {n} component(s)"
                )));
            }
            let read = no_panic(file, "reading a pointer channel", || {
                components_of(&accessor, buffers, n)
            })?;
            read.ok_or_else(|| err(format!("accessor {index} cannot be read")))
        };
        let keys = WeightChannel {
            node: 0,
            interpolation,
            times: floats(sampler.input.value(), 1)?,
            targets: components,
            values: floats(sampler.output.value(), components)?,
        };
        keys.check().map_err(err)?;
        match p.target {
            Taken::Camera {
                camera,
                property,
                perspective,
            } => {
                for k in 0..keys.times.len() {
                    let v = keys.key_value(k, 0);
                    if let Some(problem) = key_problem(property, perspective, v) {
                        return Err(err(format!("key {k}: {problem}")));
                    }
                }
                let channel = LensChannel {
                    camera,
                    property,
                    keys,
                };
                lenses.push((p.animation, channel));
            }
            Taken::Material(material, property, _) => {
                if let Some(v) = keys.values.iter().find(|v| !v.is_finite()) {
                    return Err(err(format!("a key value is {v}")));
                }
                let channel = MaterialChannel {
                    material,
                    property,
                    keys,
                };
                materials.push((p.animation, channel));
            }
        }
    }
    Ok((lenses, materials))
}

/// A SCALAR or VEC2/3/4 (`n` components) FLOAT accessor's components in
/// order; `None` where it cannot be read.
fn components_of(
    accessor: &gltf::Accessor,
    buffers: &[gltf::buffer::Data],
    n: usize,
) -> Option<Vec<f64>> {
    use gltf::accessor::Iter;
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| &d.0[..]);
    let wide = |v: Vec<Vec<f32>>| v.into_iter().flatten().map(f64::from).collect();
    Some(match n {
        1 => Iter::<f32>::new(accessor.clone(), get)?
            .map(f64::from)
            .collect(),
        2 => wide(
            Iter::<[f32; 2]>::new(accessor.clone(), get)?
                .map(|a| a.to_vec())
                .collect(),
        ),
        3 => wide(
            Iter::<[f32; 3]>::new(accessor.clone(), get)?
                .map(|a| a.to_vec())
                .collect(),
        ),
        4 => wide(
            Iter::<[f32; 4]>::new(accessor.clone(), get)?
                .map(|a| a.to_vec())
                .collect(),
        ),
        _ => return None,
    })
}

/// What is wrong with `v` as a key of `property` (of a perspective lens, or
/// an orthographic one), whatever the lens's other numbers; a combination
/// that is invalid at some time (a near plane past the far one) is caught
/// where the lens is sampled ([`crate::scene::Scene::lens_at`]).
fn key_problem(property: LensProperty, perspective: bool, v: f64) -> Option<String> {
    let ok = v.is_finite()
        && match property {
            LensProperty::Yfov => v > 0.0 && v < std::f64::consts::PI,
            LensProperty::AspectRatio | LensProperty::Zfar => v > 0.0,
            LensProperty::Znear if perspective => v > 0.0,
            LensProperty::Znear => v >= 0.0,
            LensProperty::Xmag | LensProperty::Ymag => v != 0.0,
        };
    (!ok).then(|| format!("{v} is not a valid {property:?}"))
}

/// `lens` with `property` set to `v` (a property of the other kind of lens
/// leaves it as it is).
/// `lens`'s value of `property`, where it has one (an unset aspect ratio,
/// an infinite far plane, another kind's number: `None`).
pub(crate) fn get(lens: Lens, property: LensProperty) -> Option<f64> {
    use LensProperty as P;
    match (lens, property) {
        (Lens::Perspective { yfov, .. }, P::Yfov) => Some(yfov),
        (Lens::Perspective { aspect, .. }, P::AspectRatio) => aspect,
        (Lens::Perspective { znear, .. } | Lens::Orthographic { znear, .. }, P::Znear) => {
            Some(znear)
        }
        (Lens::Perspective { zfar, .. }, P::Zfar) => zfar,
        (Lens::Orthographic { zfar, .. }, P::Zfar) => Some(zfar),
        (Lens::Orthographic { xmag, .. }, P::Xmag) => Some(xmag),
        (Lens::Orthographic { ymag, .. }, P::Ymag) => Some(ymag),
        _ => None,
    }
}

pub(crate) fn with(mut lens: Lens, property: LensProperty, v: f64) -> Lens {
    use LensProperty as P;
    match (&mut lens, property) {
        (Lens::Perspective { yfov, .. }, P::Yfov) => *yfov = v,
        (Lens::Perspective { aspect, .. }, P::AspectRatio) => *aspect = Some(v),
        (Lens::Perspective { znear, .. } | Lens::Orthographic { znear, .. }, P::Znear) => {
            *znear = v
        }
        (Lens::Perspective { zfar, .. }, P::Zfar) => *zfar = Some(v),
        (Lens::Orthographic { zfar, .. }, P::Zfar) => *zfar = v,
        (Lens::Orthographic { xmag, .. }, P::Xmag) => *xmag = v,
        (Lens::Orthographic { ymag, .. }, P::Ymag) => *ymag = v,
        _ => {}
    }
    lens
}

//! glTF materials as the draw pass shades them: metallic-roughness factors
//! and textures, normal, occlusion and emissive maps, alpha modes,
//! `doubleSided`, `KHR_materials_unlit` and
//! `KHR_materials_emissive_strength`. A primitive's textures share one set
//! of coordinates: the first textured slot's (base colour first), with its
//! `KHR_texture_transform`; a texture that reads other coordinates is not
//! drawn (one warning).

use std::path::Path;

use crate::mesh::{AlphaMode, Material, Model};

pub(super) use crate::mesh::UvTransform as Transform;

/// One texture reference of a material: the glTF texture, its
/// `TEXCOORD_n` set (the transform's override applied) and transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct TexRef {
    texture: usize,
    set: u32,
    transform: Option<Transform>,
}

impl TexRef {
    fn of_info(info: &gltf::texture::Info) -> TexRef {
        let t = info.texture_transform();
        TexRef {
            texture: info.texture().index(),
            set: t
                .as_ref()
                .and_then(|t| t.tex_coord())
                .unwrap_or(info.tex_coord()),
            transform: t.map(|t| (t.offset(), t.rotation(), t.scale())),
        }
    }

    /// The coordinates it reads: set and transform.
    pub(super) fn coordinates(&self) -> (u32, Option<Transform>) {
        (self.set, self.transform)
    }
}

const SLOTS: [&str; 5] = [
    "base-colour",
    "metallic-roughness",
    "normal",
    "occlusion",
    "emissive",
];

/// The material's texture references, in [`SLOTS`] order.
pub(super) fn references(m: &gltf::Material) -> [Option<TexRef>; 5] {
    let pbr = m.pbr_metallic_roughness();
    [
        pbr.base_color_texture().map(|i| TexRef::of_info(&i)),
        pbr.metallic_roughness_texture()
            .map(|i| TexRef::of_info(&i)),
        m.normal_texture().map(|n| TexRef {
            texture: n.texture().index(),
            set: n.tex_coord(),
            transform: None,
        }),
        m.occlusion_texture().map(|o| TexRef {
            texture: o.texture().index(),
            set: o.tex_coord(),
            transform: None,
        }),
        m.emissive_texture().map(|i| TexRef::of_info(&i)),
    ]
}

/// The reference whose coordinates the primitive's textures read.
pub(super) fn coordinates_of(refs: &[Option<TexRef>; 5]) -> Option<TexRef> {
    refs.iter().flatten().next().copied()
}

/// The base-colour texture and the rest of primitive `shown`'s material
/// `m`: `textures` maps glTF textures to the scene's decoded ones, and
/// `uvs` says whether every vertex has the shared coordinates. A texture
/// that cannot be drawn (not decoded, no coordinates, other coordinates)
/// is left out with one warning; its factor still applies.
pub(super) fn material(
    file: &Path,
    shown: &str,
    m: &gltf::Material,
    textures: &[Option<u32>],
    uvs: bool,
    warnings: &mut Vec<String>,
) -> (Option<u32>, Material) {
    let refs = references(m);
    let shared = coordinates_of(&refs).map(|r| r.coordinates());
    let mut warn = |w: String| {
        if !warnings.contains(&w) {
            warnings.push(w);
        }
    };
    let named = match m.index() {
        Some(i) => format!("material {i}"),
        None => "the default material".to_string(),
    };
    let slots: Vec<Option<u32>> = refs
        .iter()
        .zip(SLOTS)
        .map(|(r, slot)| {
            let r = (*r)?;
            let why = if !uvs {
                format!("no TEXCOORD_{} for every vertex", r.set)
            } else if Some(r.coordinates()) != shared {
                format!(
                    "it reads TEXCOORD_{} or a transform unlike the material's first texture's",
                    r.set
                )
            } else {
                match textures.get(r.texture).copied().flatten() {
                    Some(t) => return Some(t),
                    // read_textures warned about the image already.
                    None => return None,
                }
            };
            warn(format!(
                "{}: {shown}: {named}'s {slot} texture is not drawn ({why}); its factor is",
                file.display()
            ));
            None
        })
        .collect();
    let pbr = m.pbr_metallic_roughness();
    let strength = m.emissive_strength().unwrap_or(1.0);
    let unsupported: Vec<&str> = m
        .extensions()
        .into_iter()
        .flat_map(|e| e.keys())
        .map(String::as_str)
        .filter(|k| {
            !matches!(
                *k,
                "KHR_materials_unlit" | "KHR_materials_emissive_strength"
            )
        })
        .collect();
    if !unsupported.is_empty() {
        warn(format!(
            "{}: {named}: {} not drawn; the metallic-roughness material is",
            file.display(),
            unsupported.join(", ")
        ));
    }
    let material = Material {
        model: if m.unlit() { Model::Unlit } else { Model::Pbr },
        metallic: pbr.metallic_factor(),
        roughness: pbr.roughness_factor(),
        metallic_roughness: slots[1],
        normal: slots[2].map(|t| (t, m.normal_texture().map_or(1.0, |n| n.scale()))),
        occlusion: slots[3].map(|t| (t, m.occlusion_texture().map_or(1.0, |o| o.strength()))),
        emissive: m.emissive_factor().map(|c| c * strength),
        emissive_texture: slots[4],
        uv_transform: shared.and_then(|s| s.1),
        alpha: match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Mask => AlphaMode::Mask(m.alpha_cutoff().unwrap_or(0.5)),
            gltf::material::AlphaMode::Blend => AlphaMode::Blend,
        },
        index: m.index(),
    };
    (slots[0], material)
}

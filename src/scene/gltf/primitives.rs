//! A glTF file's triangle primitives as drawn: their attributes (positions,
//! normals, tangents, colours, influences, the material's shared
//! coordinates, morph targets), checked, with their materials and levels of
//! detail.

use std::path::Path;

use super::{
    materials, morph, no_panic,
    skins::{InfluenceSet, skin_attributes},
    textures::texture_transform,
};
use crate::{mesh::MorphTarget, scene::SceneError};

/// What a primitive's accessors hold: positions, normals, colours,
/// indices, the influence sets, whether it names skin attributes, the
/// coordinates its material's textures share, and its morph targets.
type Attributes = (
    Option<Vec<[f32; 3]>>,
    (Vec<[f32; 3]>, Vec<[f32; 4]>),
    Vec<[f32; 4]>,
    Option<Vec<u32>>,
    Vec<InfluenceSet>,
    bool,
    Vec<[f32; 2]>,
    Vec<MorphTarget>,
);

/// Reads a primitive's attributes (run under [`no_panic`]).
fn read_attributes(prim: &gltf::Primitive, buffers: &[gltf::buffer::Data]) -> Attributes {
    let r = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
    let positions: Option<Vec<[f32; 3]>> = r.read_positions().map(|p| p.collect());
    let normals: Vec<[f32; 3]> = r.read_normals().map(|n| n.collect()).unwrap_or_default();
    let tangents: Vec<[f32; 4]> = r.read_tangents().map(|t| t.collect()).unwrap_or_default();
    let colors: Vec<[f32; 4]> = r
        .read_colors(0)
        .map(|c| c.into_rgba_f32().collect())
        .unwrap_or_default();
    let indices: Option<Vec<u32>> = r.read_indices().map(|i| i.into_u32().collect());
    // Two sets of four influences at most (JOINTS_0/1, WEIGHTS_0/1);
    // the readers take u8/u16 joints and float/unorm8/unorm16 weights.
    let sets: Vec<InfluenceSet> = (0..2)
        .map_while(|set| {
            let j = r.read_joints(set)?.into_u16().collect();
            let w = r.read_weights(set)?.into_f32().collect();
            Some((j, w))
        })
        .collect();
    let has_skin_attributes = prim
        .attributes()
        .any(|(s, _)| matches!(s, gltf::Semantic::Joints(_) | gltf::Semantic::Weights(_)));
    // The coordinates the material's textures share.
    let shared = materials::coordinates_of(&materials::references(&prim.material()));
    let uvs: Vec<[f32; 2]> = shared
        .and_then(|c| r.read_tex_coords(c.coordinates().0))
        .map(|t| t.into_f32().collect())
        .unwrap_or_default();
    // Morph targets' position, normal and tangent deltas (sparse
    // accessors included).
    let targets: Vec<MorphTarget> = r
        .read_morph_targets()
        .map(|(p, n, t)| MorphTarget {
            positions: p.map(|i| i.collect()).unwrap_or_default(),
            normals: n.map(|i| i.collect()).unwrap_or_default(),
            tangents: t.map(|i| i.collect()).unwrap_or_default(),
        })
        .collect();
    (
        positions,
        (normals, tangents),
        colors,
        indices,
        sets,
        has_skin_attributes,
        uvs,
        targets,
    )
}

/// A primitive's `TANGENT`s, checked: one a vertex, finite, with a unit-ish
/// w is taken as its sign (±1). Dropped where the primitive has no normals
/// (glTF ignores them then).
fn check_tangents(
    file: &Path,
    shown: &str,
    vertices: usize,
    normals: &[[f32; 3]],
    mut tangents: Vec<[f32; 4]>,
) -> Result<Vec<[f32; 4]>, SceneError> {
    if normals.is_empty() || tangents.is_empty() {
        return Ok(Vec::new());
    }
    let err = |message: String| SceneError::Parse {
        file: file.to_path_buf(),
        message: format!("{shown}: {message}"),
    };
    if tangents.len() != vertices {
        return Err(err(format!(
            "has {} TANGENTs for {vertices} vertices",
            tangents.len()
        )));
    }
    if let Some(v) = tangents
        .iter()
        .position(|t| t.iter().any(|x| !x.is_finite()))
    {
        return Err(err(format!("the TANGENT of vertex {v} is not finite")));
    }
    for t in &mut tangents {
        t[3] = if t[3] < 0.0 { -1.0 } else { 1.0 };
    }
    Ok(tangents)
}

/// Reads every mesh's triangle primitives (positions; normals, flat when
/// missing; indices or none; COLOR_0; the material's base-colour factor).
/// Primitives that cannot be drawn are skipped with a note; textures and
/// other material features are noted once and drawn with the factor alone.
pub(super) fn read_meshes(
    file: &Path,
    document: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    textures: &[Option<u32>],
    warnings: &mut Vec<String>,
) -> Result<Vec<crate::mesh::Mesh>, SceneError> {
    use crate::mesh::{Mesh, Primitive};
    let mut meshes = Vec::new();
    for mesh in document.meshes() {
        let mut out = Mesh {
            name: mesh.name().map(str::to_string),
            ..Default::default()
        };
        for (pi, prim) in mesh.primitives().enumerate() {
            let shown = format!("mesh {} primitive {pi}", mesh.index());
            if prim.mode() != gltf::mesh::Mode::Triangles {
                warnings.push(format!(
                    "{}: {shown}: {:?} primitives are not drawn (triangles only)",
                    file.display(),
                    prim.mode()
                ));
                continue;
            }
            let read = no_panic(file, "reading mesh data", || {
                read_attributes(&prim, buffers)
            })?;
            let (
                Some(positions),
                (normals, tangents),
                colors,
                indices,
                sets,
                has_skin_attributes,
                uvs,
                targets,
            ) = read
            else {
                warnings.push(format!(
                    "{}: {shown}: no readable POSITION data; not drawn",
                    file.display()
                ));
                continue;
            };
            let indices = indices.unwrap_or_else(|| (0..positions.len() as u32).collect());
            if let Some(bad) = indices.iter().find(|&&i| i as usize >= positions.len()) {
                return Err(SceneError::Parse {
                    file: file.to_path_buf(),
                    message: format!(
                        "{shown}: index {bad} is out of range ({} vertices)",
                        positions.len()
                    ),
                });
            }
            if positions.iter().flatten().any(|v| !v.is_finite()) {
                return Err(SceneError::Parse {
                    file: file.to_path_buf(),
                    message: format!("{shown}: a vertex position is not finite"),
                });
            }
            let material = prim.material();
            let textured = uvs.len() == positions.len();
            let (texture, rest) =
                materials::material(file, &shown, &material, textures, textured, warnings);
            // The shared coordinates, KHR_texture_transform applied, where
            // a texture reads them.
            let uvs = match materials::coordinates_of(&materials::references(&material)) {
                Some(c) if textured && (texture.is_some() || rest.textures().next().is_some()) => {
                    texture_transform(c.coordinates().1, uvs)
                }
                _ => vec![],
            };
            let normals = if normals.len() == positions.len() {
                normals
            } else {
                vec![]
            };
            let tangents = check_tangents(file, &shown, positions.len(), &normals, tangents)?;
            let colors = if colors.len() == positions.len() {
                colors
            } else {
                vec![]
            };
            let indices: Vec<u32> = indices[..indices.len() / 3 * 3].to_vec();
            let (joints, weights) =
                skin_attributes(file, &shown, positions.len(), sets, has_skin_attributes)?;
            let has = (!normals.is_empty(), !tangents.is_empty());
            let targets = morph::check_targets(file, &shown, positions.len(), has, targets)?;
            let mut primitive = Primitive {
                positions,
                normals,
                tangents,
                colors,
                indices,
                joints,
                weights,
                uvs,
                texture,
                base_color: material.pbr_metallic_roughness().base_color_factor(),
                double_sided: material.double_sided(),
                material: rest,
                lods: vec![],
                targets,
            };
            primitive.build_lods();
            out.primitives.push(primitive);
        }
        out.weights = morph::mesh_weights(file, &mesh, &out)?;
        meshes.push(out);
    }
    Ok(meshes)
}

//! glTF skins: the joints and inverse bind matrices of `skins[]`, every
//! primitive's `JOINTS_n`/`WEIGHTS_n`, and the checks a skinned node of
//! the scene needs (glTF 2.0 §3.7.3).

use std::path::Path;

use super::no_panic;
use crate::scene::{Scene, SceneError};

/// One `JOINTS_n`/`WEIGHTS_n` pair as read.
pub(super) type InfluenceSet = (Vec<[u16; 4]>, Vec<[f32; 4]>);
/// Eight joints and weights per vertex.
pub(super) type Influences = (Vec<[u32; 8]>, Vec<[f32; 8]>);

/// A primitive's influences as eight joints and weights per vertex, from
/// its `JOINTS_n`/`WEIGHTS_n` sets (`n` = 0, 1); empty for a primitive
/// without them. Negative or non-finite weights are an error.
pub(super) fn skin_attributes(
    file: &Path,
    shown: &str,
    vertices: usize,
    sets: Vec<InfluenceSet>,
    has_skin_attributes: bool,
) -> Result<Influences, SceneError> {
    let err = |message: String| SceneError::Parse {
        file: file.to_path_buf(),
        message: format!("{shown}: {message}"),
    };
    if sets.is_empty() {
        if has_skin_attributes {
            return Err(err(
                "JOINTS_n and WEIGHTS_n must come in pairs, starting at JOINTS_0/WEIGHTS_0".into(),
            ));
        }
        return Ok((vec![], vec![]));
    }
    let mut joints = vec![[0u32; 8]; vertices];
    let mut weights = vec![[0f32; 8]; vertices];
    for (set, (j, w)) in sets.iter().enumerate() {
        if j.len() != vertices || w.len() != vertices {
            return Err(err(format!(
                "JOINTS_{set}/WEIGHTS_{set} have {}/{} elements for {vertices} vertices",
                j.len(),
                w.len()
            )));
        }
        for v in 0..vertices {
            for k in 0..4 {
                let weight = w[v][k];
                if !(weight.is_finite() && weight >= 0.0) {
                    return Err(err(format!(
                        "vertex {v}: WEIGHTS_{set} component {k} is {weight}; weights must be finite and not negative"
                    )));
                }
                joints[v][4 * set + k] = j[v][k] as u32;
                weights[v][4 * set + k] = weight;
            }
        }
    }
    Ok((joints, weights))
}

/// Every skin's joints and inverse bind matrices (identity when absent):
/// at least one per joint, each finite and affine (last row `0 0 0 1`).
pub(super) fn read_skins(
    file: &Path,
    document: &gltf::Document,
    buffers: &[gltf::buffer::Data],
) -> Result<Vec<crate::scene::Skin>, SceneError> {
    let mut skins = Vec::new();
    for skin in document.skins() {
        let shown = format!("skin {}", skin.index());
        let err = |message: String| SceneError::Parse {
            file: file.to_path_buf(),
            message: format!("{shown}: {message}"),
        };
        let joints: Vec<u32> = skin.joints().map(|j| j.index() as u32).collect();
        let inverse_bind = match skin.inverse_bind_matrices() {
            None => vec![glam::DAffine3::IDENTITY; joints.len()],
            Some(accessor) => {
                let count = accessor.count();
                if count < joints.len() {
                    return Err(err(format!(
                        "inverseBindMatrices has {count} matrices for {} joints",
                        joints.len()
                    )));
                }
                let matrices: Option<Vec<[[f32; 4]; 4]>> =
                    no_panic(file, "reading a skin", || {
                        skin.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]))
                            .read_inverse_bind_matrices()
                            .map(|m| m.collect())
                    })?;
                let matrices = matrices
                    .filter(|m| m.len() == count)
                    .ok_or_else(|| err("inverseBindMatrices cannot be read".into()))?;
                let mut out = Vec::with_capacity(joints.len());
                for (j, m) in matrices.iter().take(joints.len()).enumerate() {
                    let cols: Vec<f64> = m.iter().flatten().map(|&v| v as f64).collect();
                    if cols.iter().any(|v| !v.is_finite()) {
                        return Err(err(format!("inverse bind matrix {j} is not finite")));
                    }
                    let last_row = [cols[3], cols[7], cols[11], cols[15]];
                    if last_row != [0.0, 0.0, 0.0, 1.0] {
                        return Err(err(format!(
                            "inverse bind matrix {j} is not affine: its last row is {last_row:?}, not [0, 0, 0, 1]"
                        )));
                    }
                    let mut c16 = [0.0; 16];
                    c16.copy_from_slice(&cols);
                    out.push(glam::DAffine3::from_mat4(glam::DMat4::from_cols_array(
                        &c16,
                    )));
                }
                out
            }
        };
        skins.push(crate::scene::Skin {
            name: skin.name().map(str::to_string),
            joints,
            inverse_bind,
            skeleton: skin.skeleton().map(|n| n.index() as u32),
        });
    }
    Ok(skins)
}

/// What a skinned node of the scene needs: its mesh's primitives carry
/// joints and weights whose indices are within the skin, and every joint
/// is a node of the scene. Weights are kept as stored: the blends divide
/// them by their sum ([`crate::skin::blend_weights_f32`]), so a sum off 1
/// by more than 2⁻¹⁰ only earns one warning per file; all-zero weights keep
/// the vertex on the skinned node's own world transform (one warning).
pub(super) fn check_skins(scene: &mut Scene) -> Result<(), SceneError> {
    let file = scene.file.clone();
    let mut in_scene = vec![false; scene.nodes.len()];
    let mut stack: Vec<u32> = scene.roots.clone();
    while let Some(n) = stack.pop() {
        if !std::mem::replace(&mut in_scene[n as usize], true) {
            stack.extend(&scene.nodes[n as usize].children);
        }
    }
    let (mut unnormalised, mut zero) = (0usize, 0usize);
    let mut checked = vec![false; scene.meshes.len()];
    for (id, node) in scene.nodes.iter().enumerate() {
        let (Some(skin), Some(mesh), true) = (node.skin, node.mesh, in_scene[id]) else {
            continue;
        };
        let label = || scene.label(id as u32);
        let node_err = |problem: String| SceneError::Node {
            file: file.clone(),
            node: label(),
            problem,
        };
        let s = &scene.skins[skin as usize];
        if let Some(&j) = s.joints.iter().find(|&&j| !in_scene[j as usize]) {
            return Err(node_err(format!(
                "skin {skin}: joint {} is not a node of the scene",
                scene.label(j)
            )));
        }
        for (pi, p) in scene.meshes[mesh as usize].primitives.iter().enumerate() {
            if p.joints.is_empty() {
                return Err(node_err(format!(
                    "is skinned (skin {skin}) but mesh {mesh} primitive {pi} has no JOINTS_0/WEIGHTS_0"
                )));
            }
            for (v, (j, w)) in p.joints.iter().zip(&p.weights).enumerate() {
                if let Some(k) = (0..8).find(|&k| w[k] > 0.0 && j[k] as usize >= s.joints.len()) {
                    return Err(node_err(format!(
                        "mesh {mesh} primitive {pi} vertex {v}: joint index {} is out of range: skin {skin} has {} joints",
                        j[k],
                        s.joints.len()
                    )));
                }
            }
        }
        checked[mesh as usize] = true;
    }
    for (m, mesh) in scene.meshes.iter().enumerate() {
        if !checked[m] {
            continue;
        }
        for p in &mesh.primitives {
            for w in &p.weights {
                let sum: f32 = w.iter().sum();
                if sum == 0.0 {
                    zero += 1;
                } else if (sum - 1.0).abs() > 1.0 / 1024.0 {
                    unnormalised += 1;
                }
            }
        }
    }
    if unnormalised > 0 {
        scene.warnings.push(format!(
            "{}: {unnormalised} skinned vertices have weights not summing to 1; they are blended \
             divided by their sum",
            file.display()
        ));
    }
    if zero > 0 {
        scene.warnings.push(format!(
            "{}: {zero} skinned vertices have all-zero weights; they follow their node's own transform",
            file.display()
        ));
    }
    Ok(())
}

/// Morphed meshes are drawn by the skinning pass, which applies morph
/// targets before it blends (glTF's order). A node that draws a morphed mesh
/// without a skin gets one of its own: one joint, itself, with an identity
/// inverse bind, every vertex weighing it fully, so it is placed by its
/// own world, as a rigid node is. A morphed mesh that skinned nodes use too
/// is copied for the rigid ones.
pub(super) fn skin_morphed_rigid(scene: &mut Scene) {
    let skinned_mesh: Vec<bool> = (0..scene.meshes.len() as u32)
        .map(|m| {
            scene
                .nodes
                .iter()
                .any(|n| n.mesh == Some(m) && n.skin.is_some())
        })
        .collect();
    let mut own_copy: std::collections::HashMap<u32, u32> = Default::default();
    for i in 0..scene.nodes.len() {
        let Some(m) = scene.nodes[i].mesh else {
            continue;
        };
        if scene.nodes[i].skin.is_some() || scene.meshes[m as usize].weights.is_empty() {
            continue;
        }
        let mesh = if skinned_mesh[m as usize] {
            *own_copy.entry(m).or_insert_with(|| {
                let mut copy = scene.meshes[m as usize].clone();
                for p in &mut copy.primitives {
                    p.joints.clear();
                    p.weights.clear();
                }
                scene.meshes.push(copy);
                (scene.meshes.len() - 1) as u32
            })
        } else {
            m
        };
        // No skinned node uses `mesh`: influences it may carry are unused.
        for p in &mut scene.meshes[mesh as usize].primitives {
            let mut one = [0.0; 8];
            one[0] = 1.0;
            p.joints = vec![[0; 8]; p.positions.len()];
            p.weights = vec![one; p.positions.len()];
        }
        scene.skins.push(crate::scene::Skin {
            name: Some(format!("morph targets of node {i} (its own world)")),
            joints: vec![i as u32],
            inverse_bind: vec![glam::DAffine3::IDENTITY],
            skeleton: None,
        });
        scene.nodes[i].mesh = Some(mesh);
        scene.nodes[i].skin = Some((scene.skins.len() - 1) as u32);
    }
}

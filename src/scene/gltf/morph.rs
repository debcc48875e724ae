//! glTF morph targets: each primitive's deltas, the meshes' default
//! weights and the animations' `weights` channels, checked.

use std::path::Path;

use super::no_panic;
use crate::{
    anim,
    mesh::MorphTarget,
    scene::{Node, SceneError},
};

/// One `weights` channel a node in a clip: the later of two wins, with a
/// warning (`shown` names the file and animation), as for TRS channels.
pub(super) fn one_a_node(
    weights: Vec<anim::weights::WeightChannel>,
    shown: &str,
    warnings: &mut Vec<String>,
) -> Vec<anim::weights::WeightChannel> {
    let mut kept: Vec<anim::weights::WeightChannel> = Vec::new();
    for w in weights {
        if let Some(i) = kept.iter().position(|k| k.node == w.node) {
            warnings.push(format!(
                "{shown}: two morph-weight channels on node {}; the later is used",
                w.node
            ));
            kept.remove(i);
        }
        kept.push(w);
    }
    kept
}

/// A primitive's morph targets, checked: at most [`MAX_MORPH_TARGETS`],
/// each delta finite and one a vertex (a missing attribute is zero); normal
/// deltas are dropped where the primitive has no normals (they are made
/// flat for drawing), tangent deltas where it has no tangents.
pub(super) fn check_targets(
    file: &Path,
    shown: &str,
    vertices: usize,
    (has_normals, has_tangents): (bool, bool),
    mut targets: Vec<MorphTarget>,
) -> Result<Vec<MorphTarget>, SceneError> {
    let err = |message: String| SceneError::Parse {
        file: file.to_path_buf(),
        message: format!("{shown}: {message}"),
    };
    if targets.len() > MAX_MORPH_TARGETS {
        return Err(err(format!(
            "has {} morph targets; orrery supports up to {MAX_MORPH_TARGETS}",
            targets.len()
        )));
    }
    for (k, t) in targets.iter_mut().enumerate() {
        for (what, d) in [
            ("POSITION", &mut t.positions),
            ("NORMAL", &mut t.normals),
            ("TANGENT", &mut t.tangents),
        ] {
            if d.is_empty() {
                continue;
            }
            if d.len() != vertices {
                return Err(err(format!(
                    "morph target {k} has {} {what} deltas for {vertices} vertices",
                    d.len()
                )));
            }
            if d.iter().flatten().any(|x| !x.is_finite()) {
                return Err(err(format!(
                    "morph target {k}: a {what} delta is not finite"
                )));
            }
        }
        if t.positions.is_empty() {
            t.positions = vec![[0.0; 3]; vertices];
        }
        if !has_normals {
            t.normals.clear();
        }
        if !has_tangents {
            t.tangents.clear();
        }
    }
    Ok(targets)
}

/// A mesh's default morph weights: the file's `weights` (one a target,
/// finite), else zeros; every primitive must have the same number of
/// targets.
pub(super) fn mesh_weights(
    file: &Path,
    mesh: &gltf::Mesh,
    out: &crate::mesh::Mesh,
) -> Result<Vec<f32>, SceneError> {
    let err = |message: String| SceneError::Parse {
        file: file.to_path_buf(),
        message: format!("mesh {}: {message}", mesh.index()),
    };
    if out.primitives.is_empty() {
        // Nothing drawn, nothing morphed.
        return Ok(Vec::new());
    }
    let counts: Vec<usize> = out.primitives.iter().map(|p| p.targets.len()).collect();
    let k = counts.iter().copied().max().unwrap_or(0);
    if counts.iter().any(|&c| c != k) {
        return Err(err(format!(
            "its primitives have different numbers of morph targets ({counts:?})"
        )));
    }
    match mesh.weights() {
        None => Ok(vec![0.0; k]),
        Some(w) if w.len() != k => Err(err(format!(
            "has {} default weights for {k} morph targets",
            w.len()
        ))),
        Some(w) if w.iter().any(|x| !x.is_finite()) => {
            Err(err("a default morph weight is not finite".into()))
        }
        Some(w) => Ok(w.to_vec()),
    }
}

/// The most morph targets a primitive may have (Bevy's limit too).
pub const MAX_MORPH_TARGETS: usize = 256;

/// How many morph targets mesh `m`'s primitives have (the most of any).
fn morph_targets(json: &gltf::json::Root, m: usize) -> usize {
    json.meshes.get(m).map_or(0, |mesh| {
        mesh.primitives
            .iter()
            .map(|p| p.targets.as_ref().map_or(0, Vec::len))
            .max()
            .unwrap_or(0)
    })
}

/// A `weights` channel on `node`: `None` where the node's mesh has no
/// morph targets (skipped, with a note), else its keys, checked.
#[allow(clippy::too_many_arguments)]
pub(super) fn read_weight_channel(
    file: &Path,
    json: &gltf::json::Root,
    channel: &gltf::animation::Channel,
    node: usize,
    nodes: &[Node],
    buffers: &[gltf::buffer::Data],
    interpolation: anim::Interpolation,
) -> Result<Option<anim::weights::WeightChannel>, String> {
    let targets = nodes[node]
        .mesh
        .map_or(0, |m| morph_targets(json, m as usize));
    if targets == 0 {
        return Ok(None);
    }
    let input = channel.sampler().input();
    let output = channel.sampler().output();
    let scalar = |a: &gltf::Accessor| a.dimensions() == gltf::accessor::Dimensions::Scalar;
    if !scalar(&input) || !scalar(&output) {
        return Err(format!(
            "morph weights of node {node} need SCALAR input and output accessors"
        ));
    }
    let reader = channel.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
    let times: Vec<f64> = no_panic(file, "reading animation input", || {
        reader
            .read_inputs()
            .map(|i| i.map(f64::from).collect::<Vec<_>>())
    })
    .map_err(|e| e.to_string())?
    .ok_or_else(|| format!("input accessor {} cannot be read", input.index()))?;
    let values: Vec<f64> = no_panic(file, "reading animation output", || {
        reader.read_outputs().and_then(|o| match o {
            gltf::animation::util::ReadOutputs::MorphTargetWeights(w) => {
                Some(w.into_f32().map(f64::from).collect::<Vec<_>>())
            }
            _ => None,
        })
    })
    .map_err(|e| e.to_string())?
    .ok_or_else(|| {
        format!(
            "output accessor {} cannot be read as weights",
            output.index()
        )
    })?;
    let w = anim::weights::WeightChannel {
        node: node as u32,
        interpolation,
        times,
        targets,
        values,
    };
    w.check()
        .map_err(|p| format!("morph weights of node {node}: {p}"))?;
    Ok(Some(w))
}

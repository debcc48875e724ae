//! Skinning on the CPU: where every drawn vertex lands in the world, in f64
//! (the truth) and in f32, by linear blending or dual quaternions.
//!
//! A glTF skinned vertex is `Σ wᵢ · world(jointᵢ) · IBMᵢ · v` (glTF 2.0
//! §3.7.3): the skinned node's own world transform does not move it. Each
//! joint's *palette* matrix is `world(joint) · IBM`.
//!
//! - **Linear** blending sums the palette matrices with the weights and
//!   applies the sum (normals would take its cofactor).
//! - **Dual quaternions** (Kavan, Collins, Žára & O'Sullivan 2008) blend the
//!   palettes' rigid parts as unit dual quaternions, each flipped to the
//!   hemisphere of the vertex's heaviest influence (the first of equal
//!   weights), so a twist keeps its volume and the choice does not depend on
//!   the order the influences are listed in. A palette with scale or shear (`M = [A | t]`, `A = Q·P` by the
//!   polar decomposition) is *two-phase*: the stretches `P` are blended
//!   linearly and applied first, then the rigid parts `(Q, t)` by dual
//!   quaternions. Where every palette is rigid this is plain dual-quaternion
//!   skinning; where every influence of a vertex has the same palette both
//!   modes give `M·v`.
//!
//! Both blends use the weights divided by their sum, `wₖ/Σw` (one rule,
//! whatever the sum: the loader only warns past 2⁻¹⁰), so neither scales the
//! vertex. A vertex whose weights are all zero follows its node's own world
//! transform (the loader warns about such vertices).

use std::collections::HashMap;

use glam::{DAffine3, DMat3, DQuat, DVec3, Mat3, Quat, Vec3};

use crate::{
    anim::NodeId,
    flat::{Flat, NOT_A_CELL},
    math::{Affine32, rotation::polar_rotation},
    scene::{Scene, SceneError},
};

/// How skinned vertices blend their joints' transforms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Skinning {
    /// Linear blend skinning, as glTF viewers do.
    #[default]
    Linear,
    /// Dual-quaternion skinning (two-phase where joints scale or shear).
    DualQuaternion,
}

impl Skinning {
    /// As the command line spells it.
    pub fn name(self) -> &'static str {
        match self {
            Skinning::Linear => "linear",
            Skinning::DualQuaternion => "dual-quaternion",
        }
    }
}

/// One primitive of one placed mesh, as it is drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct DrawnPrimitive {
    /// The slot of the node that holds the mesh.
    pub slot: usize,
    pub node: NodeId,
    /// The innermost placement (instance or grid cell) of the slot; `None`
    /// in a scene without instancing.
    pub placement: Option<u32>,
    pub mesh: u32,
    pub primitive: usize,
    /// For a skinned primitive: the skin and, per joint, its slot in the
    /// same placement.
    pub skin: Option<(u32, Vec<usize>)>,
}

/// Every primitive the scene draws, in slot order, with the slots of the
/// joints that skin it. A joint is looked up in the skinned node's own
/// placement, else, where the joint has one slot in all, there.
pub fn drawn_primitives(scene: &Scene, flat: &Flat) -> Result<Vec<DrawnPrimitive>, SceneError> {
    let instanced = flat.placements > 0;
    let mut by_placement: HashMap<(NodeId, u32), usize> = HashMap::new();
    let mut slots_of: HashMap<NodeId, Vec<usize>> = HashMap::new();
    let skinned_joint: Vec<bool> = {
        let mut j = vec![false; scene.nodes.len()];
        for s in &scene.skins {
            for &n in &s.joints {
                j[n as usize] = true;
            }
        }
        j
    };
    for (slot, src) in flat.source.iter().enumerate() {
        if skinned_joint[src.node as usize] {
            by_placement.insert((src.node, src.placement), slot);
            slots_of.entry(src.node).or_default().push(slot);
        }
    }
    let mut out = Vec::new();
    for (slot, src) in flat.source.iter().enumerate() {
        let node = &scene.nodes[src.node as usize];
        let (Some(mesh), true) = (node.mesh, src.cell == NOT_A_CELL) else {
            continue;
        };
        let skin = match node.skin {
            None => None,
            Some(s) => {
                let joints = scene.skins[s as usize]
                    .joints
                    .iter()
                    .map(|&j| {
                        by_placement
                            .get(&(j, src.placement))
                            .copied()
                            .or_else(|| match slots_of.get(&j).map(Vec::as_slice) {
                                Some([only]) => Some(*only),
                                _ => None,
                            })
                            .ok_or_else(|| SceneError::Node {
                                file: scene.file.clone(),
                                node: scene.label(src.node),
                                problem: format!(
                                    "skin {s}: joint {} has no slot in this placement",
                                    scene.label(j)
                                ),
                            })
                    })
                    .collect::<Result<Vec<usize>, SceneError>>()?;
                Some((s, joints))
            }
        };
        for primitive in 0..scene.meshes[mesh as usize].primitives.len() {
            out.push(DrawnPrimitive {
                slot,
                node: src.node,
                placement: instanced.then_some(src.placement),
                mesh,
                primitive,
                skin: skin.clone(),
            });
        }
    }
    Ok(out)
}

/// Where each joint's influence lies in its bind frame: per joint of
/// `skin`, `IBMⱼ · v` for every vertex of `mesh` that joint `j` weighs, then
/// (last) the vertices with no weight, in the node's own frame. A skinned
/// vertex is a convex combination of its joints' `world(j) · IBMⱼ · v`, so
/// the joints' worlds applied to these points bound the skinned mesh
/// (exactly for linear blending).
pub fn joint_bind_points(scene: &Scene, mesh: u32, skin: u32) -> Vec<Vec<DVec3>> {
    let s = &scene.skins[skin as usize];
    let joints = s.joints.len();
    let ibm = |j: usize| s.inverse_bind.get(j).copied().unwrap_or(DAffine3::IDENTITY);
    let mut points: Vec<Vec<DVec3>> = vec![Vec::new(); joints + 1];
    for p in &scene.meshes[mesh as usize].primitives {
        for ((v, j), w) in p.positions.iter().zip(&p.joints).zip(&p.weights) {
            let v = DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
            if w.iter().all(|&x| x == 0.0) {
                points[joints].push(v);
                continue;
            }
            for k in 0..8 {
                if w[k] > 0.0 && (j[k] as usize) < joints {
                    points[j[k] as usize].push(ibm(j[k] as usize).transform_point3(v));
                }
            }
        }
    }
    points
}

/// The weights a blend applies: each divided by their sum, in f32 as the
/// GPU computes them (`Σw` left to right, one reciprocal, one product per
/// weight); all zero where they sum to zero.
pub fn blend_weights_f32(w: &[f32; 8]) -> [f32; 8] {
    let sum = w.iter().fold(0.0f32, |s, &x| s + x);
    let inv = if sum > 0.0 { 1.0 / sum } else { 0.0 };
    w.map(|x| x * inv)
}

/// [`blend_weights_f32`] exactly (in f64).
pub fn blend_weights_f64(w: &[f32; 8]) -> [f64; 8] {
    let sum: f64 = w.iter().map(|&x| x as f64).sum();
    w.map(|x| if sum > 0.0 { x as f64 / sum } else { 0.0 })
}

/// The influence whose hemisphere dual-quaternion blending flips the others
/// to: the heaviest, the first of equal weights; `None` without weight.
pub fn heaviest(w: &[f32; 8]) -> Option<usize> {
    (0..8)
        .filter(|&k| w[k] > 0.0)
        .fold(None, |best: Option<usize>, k| match best {
            Some(b) if w[b] >= w[k] => Some(b),
            _ => Some(k),
        })
}

/// World positions of `d`'s vertices, in the primitive's own vertex order,
/// from f64 worlds (the truth), unmorphed.
pub fn positions_f64(
    scene: &Scene,
    d: &DrawnPrimitive,
    worlds: &[DAffine3],
    mode: Skinning,
) -> Vec<DVec3> {
    morphed_positions_f64(scene, d, worlds, mode, None)
}

/// A primitive's vertices with its morph targets applied in f64:
/// `v + Σ wₖ·Δvₖ` (`weights` one a target; `None`: the vertices).
pub fn morph_f64(p: &crate::mesh::Primitive, weights: Option<&[f64]>) -> Vec<DVec3> {
    let v64 = |v: &[f32; 3]| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
    let mut out: Vec<DVec3> = p.positions.iter().map(v64).collect();
    if let Some(w) = weights {
        for (t, &wk) in p.targets.iter().zip(w) {
            if wk != 0.0 {
                for (o, d) in out.iter_mut().zip(&t.positions) {
                    *o += v64(d) * wk;
                }
            }
        }
    }
    out
}

/// [`morph_f64`] in f32 as the GPU sums it: target by target, `v ← v + wₖ·Δvₖ`,
/// skipping zero weights.
pub fn morph_f32(p: &crate::mesh::Primitive, weights: Option<&[f32]>) -> Vec<Vec3> {
    let mut out: Vec<Vec3> = p.positions.iter().map(|v| Vec3::from_array(*v)).collect();
    if let Some(w) = weights {
        for (t, &wk) in p.targets.iter().zip(w) {
            if wk != 0.0 {
                for (o, d) in out.iter_mut().zip(&t.positions) {
                    *o += Vec3::from_array(*d) * wk;
                }
            }
        }
    }
    out
}

/// [`positions_f64`] of the vertices morphed by `weights` (glTF applies
/// morph targets before skinning).
pub fn morphed_positions_f64(
    scene: &Scene,
    d: &DrawnPrimitive,
    worlds: &[DAffine3],
    mode: Skinning,
    weights: Option<&[f64]>,
) -> Vec<DVec3> {
    let p = &scene.meshes[d.mesh as usize].primitives[d.primitive];
    let own = worlds[d.slot];
    let vertices = morph_f64(p, weights);
    let Some((skin, joints)) = &d.skin else {
        return vertices.iter().map(|&v| own.transform_point3(v)).collect();
    };
    let ibm = &scene.skins[*skin as usize].inverse_bind;
    let palette: Vec<DAffine3> = joints
        .iter()
        .zip(ibm)
        .map(|(&s, b)| worlds[s] * *b)
        .collect();
    let rigid: Vec<(DMat3, DQuat, DVec3)> = match mode {
        Skinning::Linear => Vec::new(),
        Skinning::DualQuaternion => palette.iter().map(split_f64).collect(),
    };
    vertices
        .iter()
        .zip(&p.joints)
        .zip(&p.weights)
        .map(|((&v, j), w)| {
            let Some(h) = heaviest(w) else {
                return own.transform_point3(v);
            };
            let b = blend_weights_f64(w);
            let used = (0..8).filter(|&k| w[k] > 0.0);
            match mode {
                Skinning::Linear => {
                    let mut m = DAffine3::ZERO;
                    for k in used {
                        let pk = &palette[j[k] as usize];
                        m.matrix3 += pk.matrix3 * b[k];
                        m.translation += pk.translation * b[k];
                    }
                    m.transform_point3(v)
                }
                Skinning::DualQuaternion => {
                    let (mut stretch, mut real, mut dual) = (
                        DMat3::ZERO,
                        DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0),
                        DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0),
                    );
                    let pivot = rigid[j[h] as usize].1;
                    for k in used {
                        let (p_k, q_k, t_k) = rigid[j[k] as usize];
                        let wk = b[k];
                        stretch += p_k * wk;
                        let sign = if pivot.dot(q_k) < 0.0 { -wk } else { wk };
                        // Dual part of the unit dual quaternion of (q, t): ½·t·q.
                        let d_k = DQuat::from_xyzw(t_k.x, t_k.y, t_k.z, 0.0) * q_k * 0.5;
                        real += q_k * sign;
                        dual += d_k * sign;
                    }
                    let n = real.length();
                    let (real, dual) = (real * (1.0 / n), dual * (1.0 / n));
                    // Translation of the normalised blend: 2·(d·r*) − its
                    // component along r (zero for a unit blend), i.e. 2·vec(d r*).
                    let t = dual * real.conjugate() * 2.0;
                    real * (stretch * v) + DVec3::new(t.x, t.y, t.z)
                }
            }
        })
        .collect()
}

/// A palette matrix as (stretch `P`, rotation `Q`, translation): `A = Q·P`.
/// A mirrored palette (`det A < 0`) keeps a proper rotation, `A = (−Q)(−P)`,
/// the reflection going into the stretch.
pub fn split_f64(m: &DAffine3) -> (DMat3, DQuat, DVec3) {
    let mut q = polar_rotation(m.matrix3);
    if q.determinant() < 0.0 {
        q = -q;
    }
    let stretch = q.transpose() * m.matrix3;
    (stretch, DQuat::from_mat3(&q), m.translation)
}

/// As [`positions_f64`] in f32 from f32 worlds: palettes composed as the
/// propagation composes (`Affine32::compose`), influences summed in order.
pub fn positions_f32(
    scene: &Scene,
    d: &DrawnPrimitive,
    worlds: &[Affine32],
    mode: Skinning,
) -> Vec<Vec3> {
    morphed_positions_f32(scene, d, worlds, mode, None)
}

/// [`positions_f32`] of the vertices morphed by `weights` ([`morph_f32`]).
pub fn morphed_positions_f32(
    scene: &Scene,
    d: &DrawnPrimitive,
    worlds: &[Affine32],
    mode: Skinning,
    weights: Option<&[f32]>,
) -> Vec<Vec3> {
    let p = &scene.meshes[d.mesh as usize].primitives[d.primitive];
    let vertices = morph_f32(p, weights);
    let apply = |a: &Affine32, v: Vec3| {
        let r = &a.rows;
        Vec3::new(
            r[0][0] * v.x + r[0][1] * v.y + r[0][2] * v.z + r[0][3],
            r[1][0] * v.x + r[1][1] * v.y + r[1][2] * v.z + r[1][3],
            r[2][0] * v.x + r[2][1] * v.y + r[2][2] * v.z + r[2][3],
        )
    };
    let own = &worlds[d.slot];
    let Some((skin, joints)) = &d.skin else {
        return vertices.iter().map(|&v| apply(own, v)).collect();
    };
    let ibm = &scene.skins[*skin as usize].inverse_bind;
    let palette: Vec<Affine32> = joints
        .iter()
        .zip(ibm)
        .map(|(&s, b)| worlds[s].compose(&Affine32::from_daffine(b)))
        .collect();
    let rigid: Vec<(Mat3, Quat, Vec3)> = match mode {
        Skinning::Linear => Vec::new(),
        Skinning::DualQuaternion => palette.iter().map(split_f32).collect(),
    };
    vertices
        .iter()
        .zip(&p.joints)
        .zip(&p.weights)
        .map(|((&v, j), w)| {
            let Some(h) = heaviest(w) else {
                return apply(own, v);
            };
            let b = blend_weights_f32(w);
            let used = (0..8).filter(|&k| w[k] > 0.0);
            match mode {
                Skinning::Linear => {
                    let mut m = Affine32 {
                        rows: [[0.0; 4]; 3],
                    };
                    for k in used {
                        let pk = &palette[j[k] as usize];
                        for r in 0..3 {
                            for c in 0..4 {
                                m.rows[r][c] += pk.rows[r][c] * b[k];
                            }
                        }
                    }
                    apply(&m, v)
                }
                Skinning::DualQuaternion => {
                    let (mut stretch, mut real, mut dual) = (
                        Mat3::ZERO,
                        Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
                        Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
                    );
                    let pivot = rigid[j[h] as usize].1;
                    for k in used {
                        let (p_k, q_k, t_k) = rigid[j[k] as usize];
                        stretch += p_k * b[k];
                        let sign = if pivot.dot(q_k) < 0.0 { -b[k] } else { b[k] };
                        let d_k = Quat::from_xyzw(t_k.x, t_k.y, t_k.z, 0.0) * q_k * 0.5;
                        real += q_k * sign;
                        dual += d_k * sign;
                    }
                    let n = real.length();
                    let (real, dual) = (real * (1.0 / n), dual * (1.0 / n));
                    let t = dual * real.conjugate() * 2.0;
                    real * (stretch * v) + Vec3::new(t.x, t.y, t.z)
                }
            }
        })
        .collect()
}

/// [`split_f64`] in f32: the polar factor by Newton's iteration
/// `X ← (X + X⁻ᵀ)/2`, eight steps (quadratic convergence from a near-
/// rotation).
fn split_f32(m: &Affine32) -> (Mat3, Quat, Vec3) {
    let r = &m.rows;
    let a = Mat3::from_cols(
        Vec3::new(r[0][0], r[1][0], r[2][0]),
        Vec3::new(r[0][1], r[1][1], r[2][1]),
        Vec3::new(r[0][2], r[1][2], r[2][2]),
    );
    let mut x = a;
    for _ in 0..8 {
        if x.determinant().abs() < 1e-30 {
            break;
        }
        x = (x + x.inverse().transpose()) * 0.5;
    }
    if x.determinant() < 0.0 {
        x = -x;
    }
    let stretch = x.transpose() * a;
    (
        stretch,
        Quat::from_mat3(&x).normalize(),
        Vec3::new(r[0][3], r[1][3], r[2][3]),
    )
}

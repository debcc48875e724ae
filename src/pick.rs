//! Picking: the drawn placement a ray from the eye meets first, tested
//! against world transforms the caller supplies (the window passes the ones
//! the GPU computed this frame, read back). Rigid primitives are tested in
//! their own frame (the ray moved by the inverse world), skinned ones after
//! CPU skinning with the same worlds, naming the joint that weighs most at
//! the hit; both faces count. Exact for the
//! triangles at full detail; a placement drawn at a coarser level of detail
//! or as an impostor differs from them by at most that level's measured
//! error or the solid's tessellation.

use glam::{DAffine3, DVec3};
use rayon::prelude::*;

use crate::{
    bind::morph::Morphs,
    flat::Flat,
    math::Affine32,
    scene::{NodeId, Scene, SceneError},
    skin::{self, DrawnPrimitive, Skinning},
};

/// A ray: origin and unit direction, in world space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: DVec3,
    pub dir: DVec3,
}

/// What a ray met first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// The slot of the node holding the mesh (the placement's node).
    pub slot: usize,
    pub node: NodeId,
    pub mesh: u32,
    pub primitive: usize,
    /// Distance along the ray, and the world point.
    pub distance: f64,
    pub point: DVec3,
    /// A skinned primitive's hit: the slot of the joint that weighs most
    /// at the hit point (its vertices' weights, by barycentric share).
    pub joint: Option<usize>,
}

/// The scene's drawn primitives with their mesh-space bounding spheres,
/// made once per scene.
pub struct Picker {
    drawn: Vec<DrawnPrimitive>,
    /// Per drawn primitive: mesh-space centre and radius.
    spheres: Vec<(DVec3, f64)>,
}

/// The smallest `t > 0` at which `o + t·d` crosses triangle `a b c`
/// (Möller–Trumbore, either face), and the barycentric `(u, v)` of `b`
/// and `c` there.
fn triangle(o: DVec3, d: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Option<(f64, f64, f64)> {
    let (e1, e2) = (b - a, c - a);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-300 {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > 0.0).then_some((t, u, v))
}

/// Whether the ray passes within `radius` of `centre` ahead of its origin.
fn near_sphere(ray: &Ray, centre: DVec3, radius: f64) -> bool {
    let to = centre - ray.origin;
    let along = to.dot(ray.dir);
    let miss2 = to.length_squared() - along * along;
    miss2 <= radius * radius && (along >= 0.0 || to.length_squared() <= radius * radius)
}

/// The nearest crossing of the ray with triangles `indices` over
/// `positions`: distance, and each corner's vertex with its barycentric
/// weight.
fn nearest(
    o: DVec3,
    d: DVec3,
    positions: &[DVec3],
    indices: &[u32],
) -> Option<(f64, [(u32, f64); 3])> {
    indices
        .chunks_exact(3)
        .filter_map(|t| {
            let [a, b, c] = [0, 1, 2].map(|k| positions[t[k] as usize]);
            let (at, u, v) = triangle(o, d, a, b, c)?;
            Some((at, [(t[0], 1.0 - u - v), (t[1], u), (t[2], v)]))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

/// The joint (index into the skin's joints) that weighs most at a point of
/// the triangle `corners` (vertex, barycentric weight) of `p`.
fn heaviest_joint(p: &crate::mesh::Primitive, corners: &[(u32, f64); 3]) -> Option<usize> {
    let mut total: Vec<(u32, f64)> = Vec::with_capacity(24);
    for &(v, b) in corners {
        let (joints, weights) = (p.joints.get(v as usize)?, p.weights.get(v as usize)?);
        for (&j, &w) in joints.iter().zip(weights) {
            match total.iter_mut().find(|(k, _)| *k == j) {
                Some(e) => e.1 += b * w as f64,
                None => total.push((j, b * w as f64)),
            }
        }
    }
    total
        .into_iter()
        .filter(|e| e.1 > 0.0)
        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
        .map(|e| e.0 as usize)
}

impl Picker {
    pub fn new(scene: &Scene, flat: &Flat) -> Result<Picker, SceneError> {
        let drawn = skin::drawn_primitives(scene, flat)?;
        let spheres = drawn
            .iter()
            .map(|d| {
                let p = &scene.meshes[d.mesh as usize].primitives[d.primitive];
                let pts = p.positions.iter().map(|&v| glam::Vec3::from(v).as_dvec3());
                let (lo, hi) = pts.clone().fold(
                    (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                    |(lo, hi), v| (lo.min(v), hi.max(v)),
                );
                let centre = (lo + hi) * 0.5;
                let radius = pts.map(|v| (v - centre).length()).fold(0.0, f64::max);
                (centre, radius)
            })
            .collect();
        Ok(Picker { drawn, spheres })
    }

    /// The drawn primitive the ray meets first under `worlds` (one per
    /// slot), skinned primitives blended as `skinning` says, morphed ones
    /// by the weights `morph` gives (the morphed slots and the weights
    /// buffer, [`Morphs::weights_f32`]; `None`: unmorphed).
    pub fn pick(
        &self,
        scene: &Scene,
        worlds: &[Affine32],
        ray: &Ray,
        skinning: Skinning,
        morph: Option<(&Morphs, &[f32])>,
    ) -> Option<Hit> {
        self.drawn
            .par_iter()
            .zip(&self.spheres)
            .filter_map(|(d, &(centre, radius))| {
                let p = &scene.meshes[d.mesh as usize].primitives[d.primitive];
                let weights = morph.and_then(|(m, all)| m.of(all, d.slot));
                let (t, joint) = if let Some((_, joints)) = &d.skin {
                    let world: Vec<DVec3> =
                        skin::morphed_positions_f32(scene, d, worlds, skinning, weights)
                            .iter()
                            .map(|v| v.as_dvec3())
                            .collect();
                    let (t, corners) = nearest(ray.origin, ray.dir, &world, &p.indices)?;
                    let joint = heaviest_joint(p, &corners).and_then(|j| joints.get(j).copied());
                    (t, joint)
                } else {
                    let w = worlds.get(d.slot)?.to_daffine();
                    // A morphed primitive's sphere would need its targets'
                    // reach: its triangles are tested whole.
                    if weights.is_none()
                        && !near_sphere(ray, w.transform_point3(centre), radius * frobenius(&w))
                    {
                        return None;
                    }
                    // The ray in the primitive's frame: the same parameter t.
                    if w.matrix3.determinant().abs() < 1e-300 {
                        return None;
                    }
                    let inv = w.inverse();
                    let local: Vec<DVec3> = skin::morph_f32(p, weights)
                        .iter()
                        .map(|v| v.as_dvec3())
                        .collect();
                    let (t, _) = nearest(
                        inv.transform_point3(ray.origin),
                        inv.transform_vector3(ray.dir),
                        &local,
                        &p.indices,
                    )?;
                    (t, None)
                };
                Some(Hit {
                    slot: d.slot,
                    node: d.node,
                    mesh: d.mesh,
                    primitive: d.primitive,
                    distance: t,
                    point: ray.origin + ray.dir * t,
                    joint,
                })
            })
            .min_by(|a, b| a.distance.total_cmp(&b.distance).then(a.slot.cmp(&b.slot)))
    }

    /// The world-space box around what slot `slot` draws (for framing a
    /// selection): its rigid primitives' spheres, its skinned ones' vertices.
    pub fn bounds(
        &self,
        scene: &Scene,
        worlds: &[Affine32],
        slot: usize,
        skinning: Skinning,
    ) -> Option<(DVec3, DVec3)> {
        let mut out: Option<(DVec3, DVec3)> = None;
        let mut add = |lo: DVec3, hi: DVec3| {
            out = Some(out.map_or((lo, hi), |(a, b)| (a.min(lo), b.max(hi))));
        };
        for (d, &(centre, radius)) in self.drawn.iter().zip(&self.spheres) {
            if d.slot != slot {
                continue;
            }
            if d.skin.is_some() {
                for v in skin::positions_f32(scene, d, worlds, skinning) {
                    add(v.as_dvec3(), v.as_dvec3());
                }
                continue;
            }
            let w = worlds.get(slot)?.to_daffine();
            let (c, r) = (w.transform_point3(centre), radius * frobenius(&w));
            add(c - DVec3::splat(r), c + DVec3::splat(r));
        }
        out
    }
}

/// `‖L‖_F`, an upper bound of the largest stretch (as the cull pass uses).
fn frobenius(w: &DAffine3) -> f64 {
    w.matrix3
        .to_cols_array()
        .iter()
        .map(|x| x * x)
        .sum::<f64>()
        .sqrt()
}

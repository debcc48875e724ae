//! Triangle meshes: glTF primitives and orrery's built-in shapes, in one
//! plain form the renderer uploads. Y is up; shapes are centred on the origin.

use std::f32::consts::{PI, TAU};

/// One triangle list, as loaded: normals and colours may be missing (empty)
/// until [`complete`](Primitive::complete) fills them for drawing, so the
/// vertices keep the file's order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Primitive {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    /// glTF `TANGENT`: per vertex a unit tangent (xyz, along +u of the
    /// normal texture's coordinates) and the bitangent's sign (w = ±1,
    /// `B = w·N×T`); empty where the file gives none (or no normals), and
    /// a normal map then takes its frame from derivatives.
    pub tangents: Vec<[f32; 4]>,
    /// Per-vertex colour (linear RGBA), multiplied by `base_color`.
    pub colors: Vec<[f32; 4]>,
    pub indices: Vec<u32>,
    /// Skinned primitives (glTF `JOINTS_0/1`, `WEIGHTS_0/1`): per vertex up
    /// to eight joint indices into the node's skin and their weights (zero
    /// weights for unused influences); empty for rigid primitives.
    pub joints: Vec<[u32; 8]>,
    pub weights: Vec<[f32; 8]>,
    /// Texture coordinates of the base-colour texture (`TEXCOORD_n`), with
    /// its `KHR_texture_transform` already applied; empty when untextured.
    pub uvs: Vec<[f32; 2]>,
    /// The base-colour texture (index into the scene's textures), multiplied
    /// with `base_color` and the vertex colour.
    pub texture: Option<u32>,
    pub base_color: [f32; 4],
    /// glTF `doubleSided`: both faces drawn. Otherwise back faces are culled
    /// (glTF's rule, and what closed built-in shapes need).
    pub double_sided: bool,
    /// Simplified levels of detail, coarser and coarser ([`Primitive::build_lods`]).
    pub lods: Vec<Lod>,
    /// Morph targets (glTF `targets`): a vertex is `v + Σ wₖ·Δvₖ`, its
    /// normal `n + Σ wₖ·Δnₖ`, before skinning.
    pub targets: Vec<MorphTarget>,
    /// The rest of its material (glTF metallic-roughness); the default is
    /// the built-in shapes' flat look.
    pub material: Material,
}

/// How the draw pass lights materials (`--shading`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Shading {
    /// Each material as it is authored: glTF materials by the
    /// metallic-roughness BRDF (or unlit), the built-in shapes flat.
    #[default]
    Pbr,
    /// Every material in orrery's flat look (base colour, Lambert and a
    /// highlight), as before materials were drawn.
    Flat,
}

impl Shading {
    /// As the draw shader is given it (`Push::eye`'s w).
    pub fn code(self) -> f32 {
        match self {
            Shading::Pbr => 1.0,
            Shading::Flat => 0.0,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Shading::Pbr => "pbr",
            Shading::Flat => "flat",
        }
    }
}

/// How a material is lit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Model {
    /// orrery's own look (the built-in shapes'; `--shading flat` for all):
    /// Lambert and a Blinn highlight under the light, plus a sky ambient.
    #[default]
    Flat,
    /// glTF metallic-roughness (the specification's Appendix B BRDF).
    Pbr,
    /// `KHR_materials_unlit`: the base colour as it is.
    Unlit,
}

/// glTF `alphaMode`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum AlphaMode {
    /// Alpha is ignored.
    #[default]
    Opaque,
    /// Fragments under the cutoff are discarded, the rest opaque.
    Mask(f32),
    /// Blended over what is behind, drawn after every opaque draw.
    Blend,
}

/// A primitive's material beyond its base colour, texture and sidedness
/// ([`Primitive::base_color`], [`Primitive::texture`],
/// [`Primitive::double_sided`]). Textures index the scene's textures and
/// read the primitive's [`uvs`](Primitive::uvs).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Material {
    pub model: Model,
    pub metallic: f32,
    pub roughness: f32,
    /// Roughness in G, metalness in B (linear).
    pub metallic_roughness: Option<u32>,
    /// A tangent-space normal map and its `scale`.
    pub normal: Option<(u32, f32)>,
    /// Ambient occlusion in R and its `strength`.
    pub occlusion: Option<(u32, f32)>,
    /// Emitted radiance (linear RGB; `KHR_materials_emissive_strength`
    /// folded in), times the sRGB emissive texture.
    pub emissive: [f32; 3],
    pub emissive_texture: Option<u32>,
    pub alpha: AlphaMode,
    /// The `KHR_texture_transform` already applied to the primitive's
    /// [`uvs`](Primitive::uvs) (offset, rotation, scale).
    pub uv_transform: Option<UvTransform>,
    /// The glTF material's index, where it came from one.
    pub index: Option<usize>,
}

/// `KHR_texture_transform`: offset, rotation (radians), scale.
pub type UvTransform = ([f32; 2], f32, [f32; 2]);

/// The affine map of a texture transform: `uv' = T(offset) · R(rotation) ·
/// S(scale) · uv`, with the extension's rotation (counter-clockwise in uv
/// space, whose v runs down).
pub fn uv_affine((offset, rotation, scale): UvTransform) -> glam::DAffine2 {
    let (s, c) = (rotation as f64).sin_cos();
    let (sx, sy) = (scale[0] as f64, scale[1] as f64);
    glam::DAffine2::from_mat2_translation(
        glam::DMat2::from_cols(
            glam::DVec2::new(c * sx, -s * sx),
            glam::DVec2::new(s * sy, c * sy),
        ),
        glam::DVec2::new(offset[0] as f64, offset[1] as f64),
    )
}

/// What a material's animation changes at one time (`KHR_animation_pointer`):
/// its factors, and the map from the coordinates as loaded (their static
/// transform applied) to the animated transform's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaterialState {
    pub base_color: [f32; 4],
    pub emissive: [f32; 3],
    /// `AlphaMode::Mask`'s cutoff (0 for other modes).
    pub cutoff: f32,
    /// Rows of the 2×3 map.
    pub uv: [[f32; 3]; 2],
}

impl Material {
    /// The material, with its textures dropped where `drop` (a primitive
    /// without coordinates for them).
    pub fn without_textures(&self, drop: bool) -> Material {
        if !drop {
            return self.clone();
        }
        Material {
            metallic_roughness: None,
            normal: None,
            occlusion: None,
            emissive_texture: None,
            ..self.clone()
        }
    }

    /// Every texture the material reads besides the base colour's, with
    /// whether it holds colour (sRGB) rather than data.
    pub fn textures(&self) -> impl Iterator<Item = (u32, bool)> + '_ {
        [
            self.metallic_roughness.map(|t| (t, false)),
            self.normal.map(|(t, _)| (t, false)),
            self.occlusion.map(|(t, _)| (t, false)),
            self.emissive_texture.map(|t| (t, true)),
        ]
        .into_iter()
        .flatten()
    }
}

/// One morph target: per vertex, the displacement of its position and
/// (empty where the file gives none) of its normal and its tangent.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MorphTarget {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub tangents: Vec<[f32; 3]>,
}

/// One simplified level of a primitive: a subset of its vertices in fewer
/// triangles.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Lod {
    pub indices: Vec<u32>,
    /// The simplifier's geometric error (the largest distance the surface
    /// moved, as meshoptimizer measures it), in mesh units.
    pub error: f32,
    /// Per file vertex, the normal this level draws it with (averaged over
    /// the file's vertices at its position); empty: the file's normals.
    pub normals: Vec<[f32; 3]>,
    /// Drawn flat-shaded (normals of its own triangles), as the file is.
    pub flat: bool,
}

/// The largest distance from any of `points` to the surface of the
/// triangles `indices` (into `points`): the one-sided Hausdorff distance
/// from the original surface's vertices to a simplified one.
pub fn surface_distance(points: &[[f32; 3]], indices: &[u32]) -> f32 {
    use glam::Vec3A;
    use rayon::prelude::*;
    let tris: Vec<[Vec3A; 3]> = indices
        .chunks_exact(3)
        .map(|t| [t[0], t[1], t[2]].map(|i| Vec3A::from_array(points[i as usize])))
        .collect();
    points
        .par_iter()
        .map(|p| {
            let p = Vec3A::from_array(*p);
            tris.iter()
                .map(|t| point_triangle_distance(p, t))
                .fold(f32::INFINITY, f32::min)
        })
        .reduce(|| 0.0, f32::max)
}

/// Distance from `p` to triangle `t` (Ericson, Real-Time Collision
/// Detection, §5.1.5: the closest point by Voronoi regions).
fn point_triangle_distance(p: glam::Vec3A, t: &[glam::Vec3A; 3]) -> f32 {
    let [a, b, c] = *t;
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return p.distance(a);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return p.distance(b);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return p.distance(a + ab * v);
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return p.distance(c);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return p.distance(a + ac * w);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return p.distance(b + (c - b) * w);
    }
    let denom = 1.0 / (va + vb + vc);
    if !denom.is_finite() {
        // A degenerate triangle: its edges.
        return p.distance(a).min(p.distance(b)).min(p.distance(c));
    }
    let (v, w) = (vb * denom, vc * denom);
    p.distance(a + ab * v + ac * w)
}

/// Primitives with fewer triangles get no levels of detail.
pub const LOD_MIN_TRIANGLES: usize = 128;
/// Each level aims at this share of the triangles of the one before.
pub const LOD_RATIO: f32 = 0.4;
/// Primitives with more vertices get no levels of detail (measuring a
/// level's error costs vertices × triangles at load).
pub const LOD_MAX_VERTICES: usize = 65_536;
/// No level has fewer triangles than this.
pub const LOD_FLOOR_TRIANGLES: usize = 8;
/// At most this many simplified levels.
pub const LOD_LEVELS: usize = 4;

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    pub name: Option<String>,
    pub primitives: Vec<Primitive>,
    /// The exact surface a built-in shape tessellates, which placements
    /// covering only a few pixels ray-cast on one quad instead of drawing
    /// the triangles (`shaders/draw.wgsl`); `None` for glTF meshes.
    pub solid: Option<Solid>,
    /// The default weights of its primitives' morph targets (glTF
    /// `mesh.weights`, else zeros; a node's `weights` override them).
    pub weights: Vec<f32>,
}

/// Which analytic surface a [`Solid`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolidKind {
    Box = 0,
    Sphere = 1,
    Cylinder = 2,
    Capsule = 3,
    Cone = 4,
}

/// A built-in shape as an analytic surface in mesh space: axis +Y through
/// `centre`, as the tessellating functions below build it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solid {
    pub kind: SolidKind,
    pub centre: [f32; 3],
    /// Box: half extents. Sphere: radius. Cylinder, capsule, cone: radius
    /// and half the height of the straight part (a capsule's caps add its
    /// radius at each end; a cone's base is at `-y`, its apex at `+y`).
    pub size: [f32; 3],
    pub color: [f32; 4],
}

impl Solid {
    /// Half extents of the solid's box around `centre`.
    pub fn half_extents(&self) -> [f32; 3] {
        let [a, b, c] = self.size;
        match self.kind {
            SolidKind::Box => [a, b, c],
            SolidKind::Sphere => [a; 3],
            SolidKind::Cylinder | SolidKind::Cone => [a, b, a],
            SolidKind::Capsule => [a, b + a, a],
        }
    }
}

impl Mesh {
    /// Levels of detail the draw pass uses (≥ 1): its primitives' coarsest
    /// (a primitive with fewer levels repeats its last), or 1 for a built-in
    /// shape, drawn in full or as an impostor.
    pub fn levels(&self) -> usize {
        if self.solid.is_some() {
            return 1;
        }
        1 + self
            .primitives
            .iter()
            .map(|p| p.lods.len())
            .max()
            .unwrap_or(0)
    }

    /// Bounding sphere `(centre, radius)` of every primitive, in mesh space.
    pub fn bounding_sphere(&self) -> Option<([f32; 3], f32)> {
        let (mut lo, mut hi) = self.primitives.iter().find_map(|p| p.bounds())?;
        for (a, b) in self.primitives.iter().filter_map(|p| p.bounds()) {
            for k in 0..3 {
                lo[k] = lo[k].min(a[k]);
                hi[k] = hi[k].max(b[k]);
            }
        }
        let c = glam::Vec3::from_array(lo).lerp(glam::Vec3::from_array(hi), 0.5);
        let r = self
            .primitives
            .iter()
            .flat_map(|p| &p.positions)
            .map(|v| glam::Vec3::from_array(*v).distance(c))
            .fold(0.0f32, f32::max);
        Some((c.to_array(), r))
    }
}

impl Primitive {
    /// Builds up to [`LOD_LEVELS`] simplified levels with meshoptimizer's
    /// simplifier (edge collapses minimising a quadric error), each aiming
    /// at [`LOD_RATIO`] of the triangles of the level before; stops when a
    /// level would drop less than a quarter of them or fall under
    /// [`LOD_FLOOR_TRIANGLES`]. Vertices are first welded by position
    /// (flat-shaded and seamed files split them, which would leave every
    /// edge a border): a level's vertex is one of the file's vertices at
    /// that position, with its own attributes; its normal is averaged over
    /// the file's vertices there, or, for a flat-shaded file (no vertex
    /// shared by two triangles), each level is flat-shaded too. A level's
    /// [`Lod::error`] is measured, not the simplifier's estimate (a quadric
    /// error hides thin parts such as legs collapsing): the largest distance
    /// from a vertex of the file to the level's surface. Primitives over
    /// [`LOD_MAX_VERTICES`] get no levels. Skinned primitives are simplified
    /// in their bind pose.
    pub fn build_lods(&mut self) {
        self.lods.clear();
        if self.indices.len() / 3 < LOD_MIN_TRIANGLES
            || self.positions.is_empty()
            || self.positions.len() > LOD_MAX_VERTICES
        {
            return;
        }
        // Weld: one representative file vertex per distinct position.
        let mut weld: std::collections::HashMap<[u32; 3], u32> = Default::default();
        let mut first_of = Vec::new();
        let welded_of: Vec<u32> = self
            .positions
            .iter()
            .enumerate()
            .map(|(i, p)| {
                *weld.entry(p.map(f32::to_bits)).or_insert_with(|| {
                    first_of.push(i as u32);
                    (first_of.len() - 1) as u32
                })
            })
            .collect();
        let welded_positions: Vec<[f32; 3]> = first_of
            .iter()
            .map(|&i| self.positions[i as usize])
            .collect();
        let mut uses = vec![0u8; self.positions.len()];
        for &i in &self.indices {
            uses[i as usize] = uses[i as usize].saturating_add(1);
        }
        let flat = uses.iter().all(|&u| u <= 1);
        let normals = (!flat && self.normals.len() == self.positions.len()).then(|| {
            let mut sum = vec![glam::Vec3::ZERO; first_of.len()];
            for (i, n) in self.normals.iter().enumerate() {
                sum[welded_of[i] as usize] += glam::Vec3::from_array(*n);
            }
            (0..self.positions.len())
                .map(|i| {
                    let n = sum[welded_of[i] as usize].normalize_or_zero();
                    if n == glam::Vec3::ZERO {
                        self.normals[i]
                    } else {
                        n.to_array()
                    }
                })
                .collect::<Vec<_>>()
        });
        let bytes: &[u8] = bytemuck::cast_slice(&welded_positions);
        let Ok(adapter) = meshopt::VertexDataAdapter::new(bytes, 12, 0) else {
            return;
        };
        let mut source: Vec<u32> = self
            .indices
            .iter()
            .map(|&i| welded_of[i as usize])
            .collect();
        for _ in 0..LOD_LEVELS {
            let target = ((source.len() / 3) as f32 * LOD_RATIO) as usize * 3;
            let simplified = meshopt::simplify(
                &source,
                &adapter,
                target.max(3),
                f32::MAX,
                meshopt::SimplifyOptions::ErrorAbsolute,
                None,
            );
            if simplified.len() < 3 * LOD_FLOOR_TRIANGLES || simplified.len() * 4 > source.len() * 3
            {
                break;
            }
            // Errors are kept non-decreasing, so coarser levels are chosen
            // at smaller sizes.
            let error = surface_distance(&welded_positions, &simplified);
            let error = self.lods.last().map_or(error, |l| l.error.max(error));
            // Triangles reordered for the post-transform vertex cache.
            let ordered = meshopt::optimize_vertex_cache(&simplified, first_of.len());
            self.lods.push(Lod {
                indices: ordered.iter().map(|&w| first_of[w as usize]).collect(),
                error,
                normals: normals.clone().unwrap_or_default(),
                flat,
            });
            source = simplified;
        }
    }

    /// Simplified level `level` (≥ 1) as drawn: a primitive with fewer
    /// levels repeats its coarsest; `None` for level 0 or without levels.
    pub fn lod(&self, level: usize) -> Option<&Lod> {
        let l = level.checked_sub(1)?;
        self.lods.get(l.min(self.lods.len().saturating_sub(1)))
    }

    /// Whether every vertex has a normal and a colour.
    /// Whether its normal map is framed by its `TANGENT`s (the draw's
    /// tangent pipelines, and the tangent deltas of its morph targets).
    pub fn draws_tangents(&self) -> bool {
        self.material.normal.is_some() && self.tangents.len() == self.positions.len()
    }

    pub fn is_complete(&self) -> bool {
        let n = self.positions.len();
        self.normals.len() == n
            && self.colors.len() == n
            && (self.tangents.is_empty() || self.tangents.len() == n)
    }

    /// Fills missing normals with flat ones (one normal per triangle, the
    /// vertices split, as glTF asks) and missing colours with white.
    pub fn complete(mut self) -> Primitive {
        if self.normals.len() != self.positions.len() {
            let mut p = Vec::with_capacity(self.indices.len());
            let mut n = Vec::with_capacity(self.indices.len());
            let mut c = Vec::with_capacity(self.indices.len());
            let skinned = !self.joints.is_empty();
            let textured = self.uvs.len() == self.positions.len();
            let (mut j, mut w, mut uv) = (Vec::new(), Vec::new(), Vec::new());
            for tri in self.indices.chunks_exact(3) {
                let v = |i: u32| glam::Vec3::from_array(self.positions[i as usize]);
                let normal = (v(tri[1]) - v(tri[0]))
                    .cross(v(tri[2]) - v(tri[0]))
                    .normalize_or_zero();
                for &i in tri {
                    p.push(self.positions[i as usize]);
                    n.push(normal.to_array());
                    c.push(self.colors.get(i as usize).copied().unwrap_or([1.0; 4]));
                    if skinned {
                        j.push(self.joints[i as usize]);
                        w.push(self.weights[i as usize]);
                    }
                    if textured {
                        uv.push(self.uvs[i as usize]);
                    }
                }
            }
            self.indices = (0..p.len() as u32).collect();
            // Without normals glTF ignores tangents (§3.7.2.1).
            self.tangents.clear();
            self.positions = p;
            self.normals = n;
            self.colors = c;
            if skinned {
                (self.joints, self.weights) = (j, w);
            }
            if textured {
                self.uvs = uv;
            }
        }
        if self.colors.len() != self.positions.len() {
            self.colors = vec![[1.0; 4]; self.positions.len()];
        }
        if self.tangents.len() != self.positions.len() {
            self.tangents.clear();
        }
        self
    }

    /// Bounding box of the positions.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let mut it = self.positions.iter();
        let first = *it.next()?;
        let (mut lo, mut hi) = (first, first);
        for p in it {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        Some((lo, hi))
    }
}

fn solid(
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    indices: Vec<u32>,
    color: [f32; 4],
) -> Primitive {
    Primitive {
        colors: vec![[1.0; 4]; positions.len()],
        positions,
        normals,
        tangents: vec![],
        indices,
        base_color: color,
        double_sided: false,
        joints: vec![],
        weights: vec![],
        uvs: vec![],
        texture: None,
        lods: vec![],
        targets: vec![],
        material: Material::default(),
    }
}

/// An axis-aligned box of the given size, flat-shaded.
pub fn cuboid(size: [f32; 3], color: [f32; 4]) -> Primitive {
    let h = [size[0] * 0.5, size[1] * 0.5, size[2] * 0.5];
    let (mut p, mut n, mut idx) = (vec![], vec![], vec![]);
    for axis in 0..3 {
        for sign in [1.0f32, -1.0] {
            let mut normal = [0.0; 3];
            normal[axis] = sign;
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = p.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let mut q = [0.0; 3];
                q[axis] = sign * h[axis];
                q[u] = a * h[u];
                q[v] = b * h[v];
                p.push(q);
                n.push(normal);
            }
            // Counter-clockwise seen from outside.
            if sign > 0.0 {
                idx.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
            } else {
                idx.extend([base, base + 2, base + 1, base, base + 3, base + 2]);
            }
        }
    }
    solid(p, n, idx, color)
}

/// A surface of revolution about +Y through the profile `(radius, y,
/// normal_r, normal_y)`. Vertices are shared wherever position and normal
/// agree: the seam column is column 0 again (there are no texture
/// coordinates to split it), a point on the axis is one vertex, and a pole
/// gets a fan rather than a band of degenerate triangles; a repeated profile
/// point (a crease, two normals) gets no triangles between its copies.
fn lathe(profile: &[(f32, f32, f32, f32)], segments: u32, color: [f32; 4]) -> Primitive {
    // A radius that is zero but for rounding (sin π in f32) is on the axis.
    let widest = profile.iter().map(|q| q.0.abs()).fold(0.0, f32::max);
    let profile: Vec<_> = profile
        .iter()
        .map(|&(r, y, nr, ny)| {
            if r.abs() <= widest * 1e-5 {
                (0.0, y, 0.0, ny.signum())
            } else {
                (r, y, nr, ny)
            }
        })
        .collect();
    let (mut p, mut n, mut idx) = (vec![], vec![], vec![]);
    // Vertex of profile point j in column i (i taken modulo `segments`).
    let mut first = Vec::with_capacity(profile.len());
    for &(r, y, nr, ny) in &profile {
        first.push(p.len() as u32);
        let columns = if r == 0.0 { 1 } else { segments };
        for i in 0..columns {
            let a = TAU * i as f32 / segments as f32;
            let (s, c) = a.sin_cos();
            p.push([r * c, y, r * s]);
            n.push([nr * c, ny, nr * s]);
        }
    }
    let vertex = |j: usize, i: u32| {
        if profile[j].0 == 0.0 {
            first[j]
        } else {
            first[j] + i % segments
        }
    };
    for j in 0..profile.len().saturating_sub(1) {
        let (r0, y0, ..) = profile[j];
        let (r1, y1, ..) = profile[j + 1];
        if (r0, y0) == (r1, y1) {
            continue;
        }
        for i in 0..segments {
            let (a, a1) = (vertex(j, i), vertex(j + 1, i));
            let (b, b1) = (vertex(j, i + 1), vertex(j + 1, i + 1));
            if r0 != 0.0 {
                idx.extend([a, a1, b]);
            }
            if r1 != 0.0 {
                idx.extend([b, a1, b1]);
            }
        }
    }
    solid(p, n, idx, color)
}

pub fn sphere(radius: f32, segments: u32, color: [f32; 4]) -> Primitive {
    let segments = segments.max(4);
    let rings = segments / 2;
    let profile: Vec<_> = (0..=rings)
        .map(|k| {
            let t = PI * k as f32 / rings as f32;
            let (s, c) = t.sin_cos();
            (radius * s, -radius * c, s, -c)
        })
        .collect();
    lathe(&profile, segments, color)
}

pub fn cylinder(radius: f32, height: f32, segments: u32, color: [f32; 4]) -> Primitive {
    let h = height * 0.5;
    let profile = [
        (0.0, -h, 0.0, -1.0),
        (radius, -h, 0.0, -1.0),
        (radius, -h, 1.0, 0.0),
        (radius, h, 1.0, 0.0),
        (radius, h, 0.0, 1.0),
        (0.0, h, 0.0, 1.0),
    ];
    lathe(&profile, segments.max(3), color)
}

/// A capsule `height` tall overall (hemispherical ends of `radius`).
pub fn capsule(radius: f32, height: f32, segments: u32, color: [f32; 4]) -> Primitive {
    let half = (height * 0.5 - radius).max(0.0);
    let quarter = (segments / 4).max(1);
    let mut profile = Vec::new();
    for k in 0..=quarter {
        let t = PI * 0.5 * k as f32 / quarter as f32;
        let (s, c) = t.sin_cos();
        profile.push((radius * s, -half - radius * c, s, -c));
    }
    for k in 0..=quarter {
        let t = PI * 0.5 + PI * 0.5 * k as f32 / quarter as f32;
        let (s, c) = t.sin_cos();
        profile.push((radius * s, half - radius * c, s, -c));
    }
    lathe(&profile, segments.max(3), color)
}

pub fn cone(radius: f32, height: f32, segments: u32, color: [f32; 4]) -> Primitive {
    let h = height * 0.5;
    let slope = (radius / height).atan();
    let (s, c) = slope.sin_cos();
    let profile = [
        (0.0, -h, 0.0, -1.0),
        (radius, -h, 0.0, -1.0),
        (radius, -h, c, s),
        (0.0, h, c, s),
    ];
    lathe(&profile, segments.max(3), color)
}

/// A pleasant, distinct colour for the `k`-th mesh (linear RGB).
pub fn palette(k: usize) -> [f32; 4] {
    const P: [[f32; 3]; 8] = [
        [0.85, 0.45, 0.20],
        [0.25, 0.55, 0.85],
        [0.40, 0.75, 0.35],
        [0.85, 0.75, 0.25],
        [0.70, 0.35, 0.70],
        [0.30, 0.75, 0.75],
        [0.85, 0.30, 0.35],
        [0.65, 0.65, 0.65],
    ];
    let c = P[k % P.len()];
    [c[0], c[1], c[2], 1.0]
}

/// A base-colour texture: sRGB-encoded RGBA8 pixels, row by row from the
/// top, and how it is sampled.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    pub name: Option<String>,
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
    pub sampler: Sampler,
}

/// glTF sampler state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sampler {
    /// Along u, then v.
    pub wrap: [TexWrap; 2],
    pub mag_linear: bool,
    pub min_linear: bool,
    /// Whether minification reads mipmaps, and blends between them.
    pub mipmaps: bool,
    pub mip_linear: bool,
}

impl Default for Sampler {
    /// Trilinear and repeating, as glTF viewers default to.
    fn default() -> Sampler {
        Sampler {
            wrap: [TexWrap::Repeat; 2],
            mag_linear: true,
            min_linear: true,
            mipmaps: true,
            mip_linear: true,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TexWrap {
    Repeat,
    MirroredRepeat,
    ClampToEdge,
}

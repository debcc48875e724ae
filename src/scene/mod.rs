//! The format-independent scene model, its loaders and its graph validation.
//!
//! A [`Scene`] is a list of nodes with local transforms and three kinds of
//! edges: `children` (the tree: each node has at most one parent), `instance`
//! (a DAG edge: the node is a placement of another node's subtree, which may
//! be placed many times) and `grid` (a generator of `nx × nz` placements of a
//! prototype). Loading validates the whole graph (see [`graph`]); a scene
//! that loads expands to a finite tree.

pub mod builtin;
pub mod gltf;
pub mod graph;
pub mod path;
pub mod ron;

use std::{
    fmt,
    path::{Path, PathBuf},
};

use glam::{DAffine3, DMat4, DQuat, DVec3};

pub use crate::anim::NodeId;
use crate::anim::blend::{self, BlendMode, PropertyLayer};

/// A node's transform relative to its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Local {
    /// `T · R · S`; the rotation is a unit quaternion.
    Trs {
        translation: DVec3,
        rotation: DQuat,
        scale: DVec3,
    },
    /// An affine matrix kept as given (glTF `matrix`), even when it has shear
    /// and so does not decompose into TRS.
    Matrix(DAffine3),
}

impl Local {
    pub const IDENTITY: Local = Local::Trs {
        translation: DVec3::ZERO,
        rotation: DQuat::IDENTITY,
        scale: DVec3::ONE,
    };

    pub fn to_affine(&self) -> DAffine3 {
        match *self {
            Local::Trs {
                translation,
                rotation,
                scale,
            } => DAffine3::from_scale_rotation_translation(scale, rotation, translation),
            Local::Matrix(m) => m,
        }
    }
}

/// A generator placing `count[0] × count[1]` copies of a prototype on a grid
/// in the node's XZ plane, centred on the node.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub prototype: NodeId,
    pub count: [u32; 2],
    pub spacing: [f64; 2],
    /// Rotate each placement about +Y by a pseudo-random angle.
    pub random_yaw: bool,
    pub seed: u64,
    /// Each cell's clip-time offset (seconds) and speed are drawn uniformly
    /// from these ranges by a hash of `(seed, cell)`.
    pub time_offset: [f64; 2],
    pub speed: [f64; 2],
    /// Tint each placement's meshes with a pseudo-random colour.
    pub random_tint: bool,
    /// Place only the first `limit` cells (row by row, or ring by ring).
    pub limit: Option<u64>,
    /// Where the cells go: rows and columns, or concentric rings.
    pub layout: Layout,
    /// Clips (indices into [`Scene::clips`]) the cells play, one per cell
    /// picked by a hash of `(seed, cell)`; empty: the clip of the placement
    /// around the grid, or the default one.
    pub clips: Vec<u32>,
    /// The cells walk along their rings (or their path's lanes), blending
    /// clips by speed.
    pub locomotion: Option<Locomotion>,
    /// The closed polyline of [`Layout::Path`].
    pub path: Option<path::Polyline>,
}

/// A ring grid's cells travelling along their rings, each at its own speed,
/// blending a 1-D blend space of clips by it (`bind::locomotion`).
#[derive(Debug, Clone, PartialEq)]
pub struct Locomotion {
    /// The clips (indices into [`Scene::clips`]), at least one; each one's
    /// natural ground speed is measured from its stride.
    pub clips: Vec<u32>,
    /// Each ring's path speed (scene units a second) is drawn uniformly
    /// from this range by a hash of `(seed, ring)`.
    pub speed: [f64; 2],
    /// Factors of the path speed around the rings, at equal angles from
    /// +X towards −Z (the way `R_y` turns), interpolated linearly and
    /// periodically; empty: 1 everywhere.
    pub along: Vec<f64>,
    /// The rings' schedule, in time order.
    pub events: Vec<Event>,
    /// The schedule repeats with this period (seconds); `None`: once.
    pub repeat: Option<f64>,
}

/// One entry of a locomotion schedule: at `at` seconds the rings listed
/// (all when empty) fade over `fade` seconds to `action`.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub at: f64,
    pub rings: Vec<u64>,
    pub action: Action,
    pub fade: f64,
}

/// What a scheduled ring does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Slow to a stop while fading to this clip (index into
    /// [`Scene::clips`]), whose clock starts at the event.
    Play(u32),
    /// Fade back to walking by speed.
    Resume,
}

/// How a [`Grid`] lays out its cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
pub enum Layout {
    /// `count.0 × count.1` cells `spacing` apart, centred on the node.
    #[default]
    Rectangle,
    /// Concentric rings about the node, ring `r` at radius
    /// `(r + 1)·spacing.1` holding `m·(r + 1)` cells, where `m` is the
    /// number `spacing.0` apart that fit on the first ring. Each cell faces
    /// along its ring (counter-clockwise on even rings, clockwise on odd).
    Rings,
    /// Along the grid's closed `path`: `count.0` cells evenly spaced on
    /// each of `count.1` lanes `spacing.1` apart beside it, each facing
    /// along it.
    Path,
}

impl Grid {
    pub fn cells(&self) -> u64 {
        let all = self.count[0] as u64 * self.count[1] as u64;
        self.limit.map_or(all, |l| l.min(all))
    }

    /// Tint of cell `k` as RGBA8 (`u32::MAX`: none), a hue from a hash.
    pub fn cell_tint(&self, k: u64) -> u32 {
        if !self.random_tint {
            return u32::MAX;
        }
        let h = unit_hash(self.seed ^ 0x71E7, k) * 6.0;
        let x = 1.0 - (h % 2.0 - 1.0).abs();
        let (r, g, b) = match h as u32 {
            0 => (1.0, x, 0.0),
            1 => (x, 1.0, 0.0),
            2 => (0.0, 1.0, x),
            3 => (0.0, x, 1.0),
            4 => (x, 0.0, 1.0),
            _ => (1.0, 0.0, x),
        };
        // Pastel: mix with white so the base colours stay readable.
        let c = |v: f64| ((0.45 + 0.55 * v) * 255.0).round() as u32;
        c(r) | (c(g) << 8) | (c(b) << 16) | (255 << 24)
    }

    /// Local transform of cell `k` (row-major over `count`, or ring by ring).
    pub fn cell_local(&self, k: u64) -> DAffine3 {
        let (x, z, facing) = match self.layout {
            Layout::Rectangle => {
                let (nx, nz) = (self.count[0] as u64, self.count[1] as u64);
                let (i, j) = (k % nx, k / nx);
                let x = (i as f64 - (nx as f64 - 1.0) * 0.5) * self.spacing[0];
                let z = (j as f64 - (nz.max(1) as f64 - 1.0) * 0.5) * self.spacing[1];
                (x, z, 0.0)
            }
            Layout::Path => {
                let (s0, offset) = self.path_start(k);
                match &self.path {
                    Some(p) => {
                        let q = p.beside(s0, offset);
                        let h = p.heading(s0);
                        (q.x, q.y, h.x.atan2(h.y))
                    }
                    None => (0.0, 0.0, 0.0),
                }
            }
            Layout::Rings => {
                let (ring, i, n) = self.ring_of(k);
                let half = if ring % 2 == 1 { 0.5 } else { 0.0 };
                let angle = (i as f64 + half) / n as f64 * std::f64::consts::TAU;
                let radius = (ring + 1) as f64 * self.spacing[1];
                // +Z (a glTF model's forward) turned onto the ring's tangent.
                let along = if ring % 2 == 0 {
                    0.0
                } else {
                    std::f64::consts::PI
                };
                (radius * angle.cos(), radius * angle.sin(), along - angle)
            }
        };
        let yaw = if self.random_yaw {
            unit_hash(self.seed, k) * std::f64::consts::TAU
        } else {
            0.0
        };
        DAffine3::from_rotation_translation(
            DQuat::from_rotation_y(facing + yaw),
            DVec3::new(x, 0.0, z),
        )
    }

    /// Cells on the first ring of [`Layout::Rings`].
    pub fn ring_cells(&self) -> u64 {
        let m = std::f64::consts::TAU * self.spacing[1].abs() / self.spacing[0].abs().max(1e-9);
        (m.round() as u64).clamp(1, 1 << 20)
    }

    /// (ring, index on the ring, cells on the ring) of cell `k`: ring `r`
    /// holds `m·(r+1)` cells, so the rings before it hold `m·r(r+1)/2`.
    fn ring_of(&self, k: u64) -> (u64, u64, u64) {
        let m = self.ring_cells();
        let before = |r: u64| m * r * (r + 1) / 2;
        let mut r = (((1.0 + 8.0 * k as f64 / m as f64).sqrt() - 1.0) / 2.0) as u64;
        while r > 0 && before(r) > k {
            r -= 1;
        }
        while before(r + 1) <= k {
            r += 1;
        }
        (r, k - before(r), m * (r + 1))
    }

    /// The clip cell `k` plays, when the grid chooses one.
    pub fn cell_clip(&self, k: u64) -> Option<u32> {
        let n = self.clips.len() as u64;
        (n > 0).then(|| {
            let pick = (unit_hash(self.seed ^ 0xC11F, k) * n as f64) as u64;
            self.clips[pick.min(n - 1) as usize]
        })
    }

    /// Path speed of cell `k` of a locomotion grid: one per ring (drawn
    /// by a hash of the ring), so the cells of a ring keep their spacing.
    pub fn cell_travel_speed(&self, k: u64) -> f64 {
        let range = self.locomotion.as_ref().map_or([0.0, 0.0], |l| l.speed);
        range[0] + (range[1] - range[0]) * unit_hash(self.seed ^ 0x7EA7_E1ED, self.cell_ring(k))
    }

    /// The ring of cell `k` (its lane on a path; its index, for a
    /// rectangle).
    pub fn cell_ring(&self, k: u64) -> u64 {
        match self.layout {
            Layout::Rings => self.ring_of(k).0,
            Layout::Path => k / self.count[0].max(1) as u64,
            Layout::Rectangle => k,
        }
    }

    /// Where cell `k` of a path starts: its arc length along the path and
    /// its lane's offset beside it.
    pub fn path_start(&self, k: u64) -> (f64, f64) {
        let n = self.count[0].max(1) as u64;
        let lanes = self.count[1].max(1) as f64;
        let length = self.path.as_ref().map_or(0.0, |p| p.length());
        let (i, lane) = (k % n, k / n);
        (
            i as f64 * length / n as f64,
            (lane as f64 - (lanes - 1.0) * 0.5) * self.spacing[1],
        )
    }

    /// Clip-time map of cell `k`.
    pub fn cell_time(&self, k: u64) -> crate::anim::TimeMap {
        let pick = |range: [f64; 2], salt: u64| {
            range[0] + (range[1] - range[0]) * unit_hash(self.seed ^ salt, k)
        };
        crate::anim::TimeMap {
            offset: pick(self.time_offset, 0x7431_5A11),
            speed: pick(self.speed, 0x5BEE_D0D5),
        }
    }
}

/// A deterministic value in `[0, 1)` for (seed, k): splitmix64's finaliser.
fn unit_hash(seed: u64, k: u64) -> f64 {
    let mut z = seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    pub name: Option<String>,
    pub local: Local,
    pub children: Vec<NodeId>,
    pub mesh: Option<u32>,
    /// The skin (index into [`Scene::skins`]) that deforms this node's mesh.
    /// A skinned mesh is placed by its joints alone: the node's own world
    /// transform does not move it (glTF 2.0 §3.7.3).
    pub skin: Option<u32>,
    /// This node is a placement of the subtree rooted at that node.
    pub instance: Option<NodeId>,
    /// The placement's clip-time map (used when `instance` is set).
    pub time: crate::anim::TimeMap,
    /// The clip this placement plays (with `instance`; an index into
    /// [`Scene::clips`]); `None`: the clip of the placement around it.
    pub clip: Option<u32>,
    pub grid: Option<Grid>,
    /// Its mesh's morph-target weights (glTF `node.weights`), overriding
    /// the mesh's own.
    pub weights: Option<Vec<f32>>,
    /// The camera this node places (an index into [`Scene::cameras`]).
    pub camera: Option<u32>,
}

impl Node {
    /// The nodes this one expands into: its children, then its instance's
    /// prototype, then its grid's (the edges of the expansion graph).
    pub fn targets(&self) -> impl Iterator<Item = NodeId> + '_ {
        self.children
            .iter()
            .copied()
            .chain(self.instance)
            .chain(self.grid.as_ref().map(|g| g.prototype))
    }

    pub fn new(name: Option<String>, local: Local) -> Node {
        Node {
            name,
            local,
            children: Vec::new(),
            mesh: None,
            skin: None,
            instance: None,
            time: crate::anim::TimeMap::IDENTITY,
            clip: None,
            grid: None,
            weights: None,
            camera: None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Gltf,
    Ron,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The file as the user named it, for messages.
    pub file: PathBuf,
    pub format: Format,
    pub nodes: Vec<Node>,
    pub roots: Vec<NodeId>,
    /// Meshes, indexed by `Node::mesh`.
    pub meshes: Vec<crate::mesh::Mesh>,
    /// Animation clips; channels target nodes of this scene.
    pub clips: Vec<crate::anim::Clip>,
    /// Skins, indexed by `Node::skin`.
    pub skins: Vec<Skin>,
    /// Base-colour textures, indexed by `mesh::Primitive::texture`.
    pub textures: Vec<crate::mesh::Texture>,
    /// Which of the file's scenes this is, and how many it has (glTF).
    pub scene_index: Option<(usize, usize)>,
    /// The file's cameras (glTF), placed by `Node::camera`.
    pub cameras: Vec<crate::camera::SceneCamera>,
    /// Problems that were repaired (e.g. non-unit quaternions normalised).
    pub warnings: Vec<String>,
}

impl Scene {
    /// Camera `camera`'s lens with clip `clip`'s animated properties
    /// (`KHR_animation_pointer`) at clip time `clip_time`, and whether they
    /// had to be dropped: a combination that makes the lens invalid (a
    /// near plane past the far one, a cubic overshoot) keeps the file's
    /// static lens.
    pub fn lens_at(
        &self,
        camera: u32,
        clip: Option<usize>,
        clip_time: f64,
    ) -> (crate::camera::Lens, bool) {
        let layers: Vec<PropertyLayer> = clip
            .map(|c| PropertyLayer::single(c, clip_time))
            .into_iter()
            .collect();
        self.lens_blended(camera, &layers, BlendMode::Slerp)
    }

    /// Camera `camera`'s lens under blended `layers`: each animated number
    /// blended as translations are ([`crate::anim::blend::blend_property_f64`]),
    /// the file's value filling; a number the file leaves unset (an aspect
    /// ratio, an infinite far plane) is the normal layers' weighted mean.
    /// Whether the result had to be dropped, as [`Scene::lens_at`].
    pub fn lens_blended(
        &self,
        camera: u32,
        layers: &[PropertyLayer],
        mode: BlendMode,
    ) -> (crate::camera::Lens, bool) {
        use crate::anim::lens::LensProperty as P;
        let lens = self.cameras[camera as usize].lens;
        let mut animated = lens;
        for property in [P::Yfov, P::AspectRatio, P::Znear, P::Zfar, P::Xmag, P::Ymag] {
            let value = |clip: usize, time: f64| {
                let c = self.clips.get(clip)?;
                (c.lenses.iter())
                    .rfind(|l| l.camera == camera && l.property == property)
                    .map(|l| vec![l.sample(time)])
            };
            if !layers.iter().any(|l| value(l.clip, l.time).is_some()) {
                continue;
            }
            let v = match gltf::pointer::get(lens, property) {
                Some(rest) => blend::blend_property_f64(mode, layers, &[rest], value)[0],
                None => {
                    let normal: Vec<(f64, f64)> = (layers.iter())
                        .filter(|l| l.reference.is_none())
                        .filter_map(|l| Some((l.weight, value(l.clip, l.time)?[0])))
                        .collect();
                    let sum: f64 = normal.iter().map(|x| x.0).sum();
                    if sum <= 0.0 {
                        continue;
                    }
                    normal.iter().map(|(w, v)| w * v).sum::<f64>() / sum
                }
            };
            animated = gltf::pointer::with(animated, property, v);
        }
        match animated.problem() {
            None => (animated, false),
            Some(_) => (lens, true),
        }
    }

    /// Whether any clip animates glTF material `material`.
    pub fn material_animated(&self, material: usize) -> bool {
        self.clips
            .iter()
            .any(|c| c.materials.iter().any(|m| m.material as usize == material))
    }

    /// glTF material `material` with clip `clip`'s animated properties
    /// (`KHR_animation_pointer`) at clip time `clip_time`; `None` where no
    /// drawn primitive uses the material. Its static values are those of
    /// the first primitive that does.
    pub fn material_at(
        &self,
        material: usize,
        clip: Option<usize>,
        clip_time: f64,
    ) -> Option<crate::mesh::MaterialState> {
        let layers: Vec<PropertyLayer> = clip
            .map(|c| PropertyLayer::single(c, clip_time))
            .into_iter()
            .collect();
        self.material_blended(material, &layers, BlendMode::Slerp)
    }

    /// glTF material `material` under blended `layers`: each animated
    /// property blended as translations are
    /// ([`crate::anim::blend::blend_property_f64`]), the file's value
    /// filling; `None` as for [`Scene::material_at`].
    pub fn material_blended(
        &self,
        material: usize,
        layers: &[PropertyLayer],
        mode: BlendMode,
    ) -> Option<crate::mesh::MaterialState> {
        use crate::{anim::material::MaterialProperty as P, mesh};
        let p = (self.meshes.iter().flat_map(|m| &m.primitives))
            .find(|p| p.material.index == Some(material))?;
        let cutoff = match p.material.alpha {
            mesh::AlphaMode::Mask(c) => c,
            _ => 0.0,
        };
        let mut state = mesh::MaterialState {
            base_color: p.base_color,
            emissive: p.material.emissive,
            cutoff,
            uv: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        };
        let fixed = p.material.uv_transform.unwrap_or(([0.0; 2], 0.0, [1.0; 2]));
        let mut uv = fixed;
        for property in [
            P::BaseColor,
            P::Emissive,
            P::AlphaCutoff,
            P::UvOffset,
            P::UvRotation,
            P::UvScale,
        ] {
            let value = |clip: usize, time: f64| {
                let c = self.clips.get(clip)?;
                (c.materials.iter())
                    .rfind(|m| m.material as usize == material && m.property == property)
                    .map(|m| m.sample(time))
            };
            if !layers.iter().any(|l| value(l.clip, l.time).is_some()) {
                continue;
            }
            let rest: Vec<f64> = match property {
                P::BaseColor => state.base_color.to_vec(),
                P::Emissive => state.emissive.to_vec(),
                P::AlphaCutoff => vec![state.cutoff],
                P::UvOffset => fixed.0.to_vec(),
                P::UvRotation => vec![fixed.1],
                P::UvScale => fixed.2.to_vec(),
            }
            .into_iter()
            .map(f64::from)
            .collect();
            let v: Vec<f32> = blend::blend_property_f64(mode, layers, &rest, value)
                .into_iter()
                .map(|x| x as f32)
                .collect();
            match property {
                P::BaseColor => state.base_color.copy_from_slice(&v[..4]),
                P::Emissive => state.emissive.copy_from_slice(&v[..3]),
                P::AlphaCutoff => state.cutoff = v[0],
                P::UvOffset => uv.0 = [v[0], v[1]],
                P::UvRotation => uv.1 = v[0],
                P::UvScale => uv.2 = [v[0], v[1]],
            }
        }
        let before = mesh::uv_affine(fixed);
        if uv != fixed && before.matrix2.determinant().abs() > 1e-12 {
            let m = mesh::uv_affine(uv) * before.inverse();
            let (a, t) = (m.matrix2, m.translation);
            state.uv = [
                [a.x_axis.x, a.y_axis.x, t.x].map(|x| x as f32),
                [a.x_axis.y, a.y_axis.y, t.y].map(|x| x as f32),
            ];
        }
        Some(state)
    }

    pub fn label(&self, id: NodeId) -> NodeLabel {
        NodeLabel {
            index: id,
            name: self.nodes.get(id as usize).and_then(|n| n.name.clone()),
        }
    }
}

/// Which scene of a multi-scene file is chosen, and how much its textures
/// may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoadOptions {
    /// glTF `scenes[N]`; `None` is the file's default scene (or scene 0).
    pub scene: Option<usize>,
    /// The most bytes a glTF file's textures may take decoded to RGBA8,
    /// each texture counted: an image past it is drawn with its factor and
    /// a warning, and none is decoded before its header's size is checked.
    pub texture_budget: u64,
}

/// [`LoadOptions::texture_budget`]'s default: 1 GiB.
pub const TEXTURE_BUDGET: u64 = 1 << 30;

impl Default for LoadOptions {
    fn default() -> LoadOptions {
        LoadOptions {
            scene: None,
            texture_budget: TEXTURE_BUDGET,
        }
    }
}

/// Loads a scene held in memory (the fuzz targets' entry): `file` names it
/// in messages and anchors a glTF file's relative URIs.
pub fn load_bytes(
    file: &Path,
    bytes: &[u8],
    format: Format,
    options: &LoadOptions,
) -> Result<Scene, SceneError> {
    match format {
        Format::Gltf => gltf::load_gltf(file, bytes, options),
        Format::Ron => {
            let text = std::str::from_utf8(bytes).map_err(|e| SceneError::Parse {
                file: file.to_path_buf(),
                message: format!("not UTF-8 text: {e}"),
            })?;
            ron::load_ron(file, text)
        }
    }
}

/// Loads a scene, choosing the format by extension (`.gltf`, `.glb`, `.ron`).
pub fn load(path: &Path, options: &LoadOptions) -> Result<Scene, SceneError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    let bytes = std::fs::read(path).map_err(|error| SceneError::Io {
        file: path.to_path_buf(),
        error,
    })?;
    match ext.as_deref() {
        Some("gltf") | Some("glb") => gltf::load_gltf(path, &bytes, options),
        Some("ron") => {
            if options.scene.is_some() {
                return Err(SceneError::Scene {
                    file: path.to_path_buf(),
                    problem: "--scene selects a scene of a glTF file; a RON file holds one scene"
                        .into(),
                });
            }
            let text = String::from_utf8(bytes).map_err(|e| SceneError::Parse {
                file: path.to_path_buf(),
                message: format!("not UTF-8 text: {e}"),
            })?;
            ron::load_ron(path, &text)
        }
        _ => Err(SceneError::Scene {
            file: path.to_path_buf(),
            problem: "unknown scene format: expected a .gltf, .glb or .ron file".into(),
        }),
    }
}

/// A node named for a message: `node 3 "arm"` or `node 3 (unnamed)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeLabel {
    pub index: NodeId,
    pub name: Option<String>,
}

impl fmt::Display for NodeLabel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.name {
            Some(n) => write!(f, "node {} {:?}", self.index, n),
            None => write!(f, "node {} (unnamed)", self.index),
        }
    }
}

/// A glTF skin: the joints whose worlds deform a mesh, each with its
/// inverse bind matrix. A vertex of a mesh it skins is
/// `Σ wᵢ · world(joints[jᵢ]) · inverse_bind[jᵢ] · v`.
#[derive(Debug, Clone, PartialEq)]
pub struct Skin {
    pub name: Option<String>,
    pub joints: Vec<NodeId>,
    /// One per joint (identity when the file gives none).
    pub inverse_bind: Vec<DAffine3>,
    /// The file's `skeleton` root; informative only.
    pub skeleton: Option<NodeId>,
}

/// Bad input. Every variant names the file; node problems name the node.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    // Not a `source`: the message holds it, so a printed chain does not
    // repeat it.
    #[error("{}: cannot read: {error}", file.display())]
    Io {
        file: PathBuf,
        error: std::io::Error,
    },
    #[error("{}: {message}", file.display())]
    Parse { file: PathBuf, message: String },
    #[error("{}: {node}: {problem}", file.display())]
    Node {
        file: PathBuf,
        node: NodeLabel,
        problem: String,
    },
    #[error("{}: {problem}", file.display())]
    Scene { file: PathBuf, problem: String },
}

/// Checks a node's numbers: finite, a non-zero rotation quaternion (normalised,
/// with a warning, when not unit length). Shared by both loaders.
pub(crate) fn check_local(
    file: &Path,
    label: impl Fn() -> NodeLabel,
    local: Local,
    warnings: &mut Vec<String>,
) -> Result<Local, SceneError> {
    let err = |problem: String| SceneError::Node {
        file: file.to_path_buf(),
        node: label(),
        problem,
    };
    match local {
        Local::Trs {
            translation,
            rotation,
            scale,
        } => {
            if !translation.is_finite() {
                return Err(err(format!("translation {translation} is not finite")));
            }
            if !scale.is_finite() {
                return Err(err(format!("scale {scale} is not finite")));
            }
            if !rotation.is_finite() {
                return Err(err(format!(
                    "rotation quaternion {:?} is not finite",
                    rotation.to_array()
                )));
            }
            let len = rotation.length();
            if len < 1e-12 {
                return Err(err(format!(
                    "rotation quaternion {:?} has zero length",
                    rotation.to_array()
                )));
            }
            let rotation = if (len - 1.0).abs() > 1e-6 {
                warnings.push(format!(
                    "{}: {}: rotation quaternion {:?} has length {len:.6}; normalised",
                    file.display(),
                    label(),
                    rotation.to_array()
                ));
                rotation / len
            } else {
                rotation
            };
            Ok(Local::Trs {
                translation,
                rotation,
                scale,
            })
        }
        Local::Matrix(m) => {
            if !(m.matrix3.is_finite() && m.translation.is_finite()) {
                return Err(err("matrix has a non-finite entry".into()));
            }
            Ok(local)
        }
    }
}

/// A 4×4 column-major glTF matrix as an affine transform; projective
/// matrices (last row not `0 0 0 1`) are refused.
pub(crate) fn affine_from_cols16(m: [f64; 16]) -> Result<DAffine3, String> {
    let mat = DMat4::from_cols_array(&m);
    let row3 = mat.row(3);
    if row3 != glam::DVec4::new(0.0, 0.0, 0.0, 1.0) {
        return Err(format!(
            "matrix has last row {:?}; only affine matrices (last row 0 0 0 1) are supported",
            row3.to_array()
        ));
    }
    Ok(DAffine3::from_mat4(mat))
}

impl Scene {
    /// Sets the number of cells of the grid on the node named `crowd` (the
    /// default crowd scene) to `n`, on a near-square grid.
    pub fn with_crowd(mut self, n: u64) -> Result<Scene, SceneError> {
        let node = self
            .nodes
            .iter_mut()
            .find(|node| node.name.as_deref() == Some("crowd") && node.grid.is_some())
            .ok_or_else(|| SceneError::Scene {
                file: self.file.clone(),
                problem: "--crowd needs a scene with a grid node named \"crowd\" (builtin:crowd); \
                          use --instances to place any scene many times"
                    .into(),
            })?;
        let g = node.grid.as_mut().expect("found with a grid");
        let (nx, nz) = near_square(n);
        g.count = [nx, nz];
        g.limit = Some(n);
        graph::validate(&self)?;
        Ok(self)
    }

    /// Places the whole scene `n` times on a near-square grid `spacing` apart,
    /// each copy on its own clock: a pseudo-random clip-time offset in
    /// `[0, phase_range)` and speed in `[0.8, 1.25)` (a DAG: the scene
    /// becomes one prototype). Slots are then numbered like a RON scene's.
    pub fn instanced(
        mut self,
        n: u64,
        spacing: f64,
        phase_range: f64,
    ) -> Result<Scene, SceneError> {
        let proto = self.nodes.len() as NodeId;
        let mut holder = Node::new(Some("scene".into()), Local::IDENTITY);
        holder.children = std::mem::take(&mut self.roots);
        self.nodes.push(holder);
        let mut root = Node::new(Some("instances".into()), Local::IDENTITY);
        let (nx, nz) = near_square(n);
        root.grid = Some(Grid {
            prototype: proto,
            count: [nx, nz],
            spacing: [spacing, spacing],
            random_yaw: false,
            seed: 0x1257,
            time_offset: [0.0, phase_range],
            speed: [0.8, 1.25],
            random_tint: false,
            limit: Some(n),
            layout: Layout::Rectangle,
            clips: Vec::new(),
            locomotion: None,
            path: None,
        });
        self.nodes.push(root);
        self.roots = vec![proto + 1];
        self.format = Format::Ron;
        graph::validate(&self)?;
        Ok(self)
    }
}

/// `(nx, nz)` with `nx·nz ≥ n`, as square as possible.
fn near_square(n: u64) -> (u32, u32) {
    let n = n.max(1);
    let nx = (n as f64).sqrt().ceil().max(1.0) as u64;
    let nz = n.div_ceil(nx);
    (
        nx.min(u32::MAX as u64) as u32,
        nz.min(u32::MAX as u64) as u32,
    )
}

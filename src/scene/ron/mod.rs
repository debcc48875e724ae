//! orrery's native scene format: RON, documented in `scenes/README.md`.
//!
//! A file is a flat list of nodes (so a million-deep chain parses without
//! recursion) whose `children`, `instance` and `grid` fields refer to other
//! nodes by index or by unique name. Rotations may be written in any of the
//! representations of [`Rotation`].

use std::{collections::HashMap, path::Path};

use glam::{DMat3, DQuat, DVec3};
use serde::Deserialize;

mod grid;
mod locomotion;
mod prototypes;

use prototypes::{load_prototype, merge, resolve_clip};

use super::{
    Format, Local, Node, NodeLabel, Scene, SceneError, affine_from_cols16, check_local, graph,
};
use crate::math::rotation::{self, EulerFrame, EulerOrder};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    meshes: Vec<Mesh>,
    #[serde(default)]
    clips: Vec<ClipSpec>,
    #[serde(default)]
    roots: Option<Vec<Ref>>,
    /// glTF files used as prototypes: each is a node named `name` whose
    /// children are the file's scene roots.
    #[serde(default)]
    prototypes: Vec<PrototypeSpec>,
    nodes: Vec<RonNode>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PrototypeSpec {
    pub(super) name: String,
    /// Path of a `.gltf` or `.glb` file, relative to this scene's file.
    pub(super) gltf: String,
    /// Which of the file's scenes (default: its default scene).
    #[serde(default)]
    pub(super) scene: Option<usize>,
}

/// A reference to a node or mesh: its index in the list, or its name.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub(super) enum Ref {
    Index(u32),
    Name(String),
}

/// Built-in primitives, each with an optional linear RGB `color`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
enum Mesh {
    Box {
        name: Option<String>,
        size: [f64; 3],
        #[serde(default)]
        color: Option<[f64; 3]>,
        #[serde(default)]
        offset: Option<[f64; 3]>,
    },
    Sphere {
        name: Option<String>,
        radius: f64,
        #[serde(default)]
        color: Option<[f64; 3]>,
        #[serde(default)]
        offset: Option<[f64; 3]>,
        /// Segments around the axis (default 32).
        #[serde(default)]
        segments: Option<u32>,
    },
    Cylinder {
        name: Option<String>,
        radius: f64,
        height: f64,
        #[serde(default)]
        color: Option<[f64; 3]>,
        #[serde(default)]
        offset: Option<[f64; 3]>,
        /// Segments around the axis (default 32).
        #[serde(default)]
        segments: Option<u32>,
    },
    Capsule {
        name: Option<String>,
        radius: f64,
        height: f64,
        #[serde(default)]
        color: Option<[f64; 3]>,
        #[serde(default)]
        offset: Option<[f64; 3]>,
        /// Segments around the axis (default 32).
        #[serde(default)]
        segments: Option<u32>,
    },
    Cone {
        name: Option<String>,
        radius: f64,
        height: f64,
        #[serde(default)]
        color: Option<[f64; 3]>,
        #[serde(default)]
        offset: Option<[f64; 3]>,
        /// Segments around the axis (default 32).
        #[serde(default)]
        segments: Option<u32>,
    },
}

impl Mesh {
    fn name(&self) -> Option<&String> {
        match self {
            Mesh::Box { name, .. }
            | Mesh::Sphere { name, .. }
            | Mesh::Cylinder { name, .. }
            | Mesh::Capsule { name, .. }
            | Mesh::Cone { name, .. } => name.as_ref(),
        }
    }

    fn build(&self, index: usize) -> crate::mesh::Mesh {
        let seg = |n: &Option<u32>| n.unwrap_or(32).clamp(3, 256);
        let segments = match self {
            Mesh::Box { .. } => None,
            Mesh::Sphere { segments, .. }
            | Mesh::Cylinder { segments, .. }
            | Mesh::Capsule { segments, .. }
            | Mesh::Cone { segments, .. } => Some(seg(segments)),
        };
        let primitive = self.primitive(index, segments.unwrap_or(0));
        let solid = self.solid(primitive.base_color);
        crate::mesh::Mesh {
            name: self.name().cloned(),
            primitives: vec![primitive],
            solid: Some(solid),
            weights: vec![],
        }
    }

    fn offset(&self) -> [f32; 3] {
        match self {
            Mesh::Box { offset, .. }
            | Mesh::Sphere { offset, .. }
            | Mesh::Cylinder { offset, .. }
            | Mesh::Capsule { offset, .. }
            | Mesh::Cone { offset, .. } => offset.unwrap_or([0.0; 3]).map(|v| v as f32),
        }
    }

    /// The analytic surface [`primitive`](Self::primitive) tessellates.
    fn solid(&self, color: [f32; 4]) -> crate::mesh::Solid {
        use crate::mesh::SolidKind;
        let (kind, size) = match *self {
            Mesh::Box { size, .. } => (SolidKind::Box, size.map(|v| v * 0.5)),
            Mesh::Sphere { radius, .. } => (SolidKind::Sphere, [radius, 0.0, 0.0]),
            Mesh::Cylinder { radius, height, .. } => {
                (SolidKind::Cylinder, [radius, height * 0.5, 0.0])
            }
            Mesh::Capsule { radius, height, .. } => (
                SolidKind::Capsule,
                [radius, (height * 0.5 - radius).max(0.0), 0.0],
            ),
            Mesh::Cone { radius, height, .. } => (SolidKind::Cone, [radius, height * 0.5, 0.0]),
        };
        crate::mesh::Solid {
            kind,
            centre: self.offset(),
            size: size.map(|v| v as f32),
            color,
        }
    }

    fn primitive(&self, index: usize, segments: u32) -> crate::mesh::Primitive {
        use crate::mesh;
        let color = |c: &Option<[f64; 3]>| match c {
            Some(c) => [c[0] as f32, c[1] as f32, c[2] as f32, 1.0],
            None => mesh::palette(index),
        };
        let mut p = match self {
            Mesh::Box { size, color: c, .. } => mesh::cuboid(size.map(|v| v as f32), color(c)),
            Mesh::Sphere {
                radius, color: c, ..
            } => mesh::sphere(*radius as f32, segments, color(c)),
            Mesh::Cylinder {
                radius,
                height,
                color: c,
                ..
            } => mesh::cylinder(*radius as f32, *height as f32, segments, color(c)),
            Mesh::Capsule {
                radius,
                height,
                color: c,
                ..
            } => mesh::capsule(*radius as f32, *height as f32, segments, color(c)),
            Mesh::Cone {
                radius,
                height,
                color: c,
                ..
            } => mesh::cone(*radius as f32, *height as f32, segments, color(c)),
        };
        let offset = self.offset();
        for v in &mut p.positions {
            for k in 0..3 {
                v[k] += offset[k];
            }
        }
        p
    }

    fn dimensions(&self) -> Vec<(&'static str, f64)> {
        match self {
            Mesh::Box { size, .. } => vec![
                ("size.x", size[0]),
                ("size.y", size[1]),
                ("size.z", size[2]),
            ],
            Mesh::Sphere { radius, .. } => vec![("radius", *radius)],
            Mesh::Cylinder { radius, height, .. }
            | Mesh::Capsule { radius, height, .. }
            | Mesh::Cone { radius, height, .. } => vec![("radius", *radius), ("height", *height)],
        }
    }
}

/// A rotation in any representation orrery accepts.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Rotation {
    /// Unit quaternion `(x, y, z, w)`; normalised with a warning when not unit.
    Quat([f64; 4]),
    /// Euler angles in degrees; `order` is one of the twelve axis sequences and
    /// `frame` says whether the axes are the body's (Intrinsic) or the world's.
    Euler {
        order: EulerOrder,
        frame: EulerFrame,
        degrees: [f64; 3],
    },
    /// A rotation of `degrees` about `axis` (any non-zero length).
    AxisAngle { axis: [f64; 3], degrees: f64 },
    /// Rotation vector: unit axis × angle in radians.
    RotationVector([f64; 3]),
    /// 3×3 rotation matrix written as three rows; must be orthonormal with
    /// determinant +1 within [`rotation::ROTATION_MATRIX_TOLERANCE`].
    Matrix([[f64; 3]; 3]),
}

impl Rotation {
    /// The rotation as a quaternion (not yet normalised or checked), or why not.
    pub fn to_quat(&self) -> Result<DQuat, String> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match self {
            Rotation::Quat(q) => Ok(DQuat::from_array(*q)),
            Rotation::Euler {
                order,
                frame,
                degrees,
            } => {
                if !finite(degrees) {
                    return Err(format!("Euler angles {degrees:?} are not finite"));
                }
                let a = DVec3::from_array(*degrees) * (std::f64::consts::PI / 180.0);
                Ok(rotation::euler_to_quat(*order, *frame, a))
            }
            Rotation::AxisAngle { axis, degrees } => {
                if !finite(axis) || !degrees.is_finite() {
                    return Err(format!("axis {axis:?} / angle {degrees} is not finite"));
                }
                rotation::axis_angle_to_quat(DVec3::from_array(*axis), degrees.to_radians())
                    .ok_or_else(|| format!("rotation axis {axis:?} has zero length"))
            }
            Rotation::RotationVector(v) => {
                if !finite(v) {
                    return Err(format!("rotation vector {v:?} is not finite"));
                }
                Ok(rotation::rotation_vector_to_quat(DVec3::from_array(*v)))
            }
            Rotation::Matrix(rows) => {
                let m = DMat3::from_cols_array_2d(rows).transpose();
                rotation::rotation_matrix_to_quat(m)
            }
        }
    }
}

/// An animation clip: per animated node, keys for any of its paths.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ClipSpec {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    wrap: Option<crate::anim::Wrap>,
    channels: Vec<ChannelSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ChannelSpec {
    node: Ref,
    #[serde(default)]
    translation: Option<VectorKeys>,
    #[serde(default)]
    rotation: Option<RotationKeys>,
    #[serde(default)]
    scale: Option<VectorKeys>,
}

/// `(time, value)` keys of a translation or scale.
#[derive(Debug, Deserialize)]
enum VectorKeys {
    Step(Vec<(f64, [f64; 3])>),
    Linear(Vec<(f64, [f64; 3])>),
    CubicSpline(Vec<(f64, CubicVector)>),
}

/// A glTF-style cubic key: in-tangent, value, out-tangent (units per second).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CubicVector {
    #[serde(rename = "in")]
    in_tangent: [f64; 3],
    value: [f64; 3],
    out: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CubicRotation {
    #[serde(rename = "in")]
    in_tangent: [f64; 4],
    value: Rotation,
    out: [f64; 4],
}

/// `(time, rotation)` keys of a rotation, in any representation.
#[derive(Debug, Deserialize)]
enum RotationKeys {
    Step(Vec<(f64, Rotation)>),
    Linear(Vec<(f64, Rotation)>),
    CubicSpline(Vec<(f64, CubicRotation)>),
    Squad(Vec<(f64, Rotation)>),
    Fitted(Vec<(f64, Rotation)>),
}

/// Builds the animation channels of one RON channel entry.
fn channels_of(spec: &ChannelSpec, node: u32) -> Result<Vec<crate::anim::Channel>, String> {
    use crate::anim::{Channel, Interpolation as I, Path, spline};
    use glam::DVec4;
    let v3 = |v: [f64; 3]| DVec4::new(v[0], v[1], v[2], 0.0);
    let mut out = Vec::new();
    let mut push = |path: Path, interpolation: I, times: Vec<f64>, values: Vec<DVec4>, fit| {
        out.push(Channel {
            node,
            path,
            interpolation,
            times,
            values,
            fit,
        })
    };
    for (path, keys) in [
        (Path::Translation, &spec.translation),
        (Path::Scale, &spec.scale),
    ] {
        match keys {
            None => {}
            Some(VectorKeys::Step(k)) => push(
                path,
                I::Step,
                k.iter().map(|k| k.0).collect(),
                k.iter().map(|k| v3(k.1)).collect(),
                None,
            ),
            Some(VectorKeys::Linear(k)) => push(
                path,
                I::Linear,
                k.iter().map(|k| k.0).collect(),
                k.iter().map(|k| v3(k.1)).collect(),
                None,
            ),
            Some(VectorKeys::CubicSpline(k)) => push(
                path,
                I::CubicSpline,
                k.iter().map(|k| k.0).collect(),
                k.iter()
                    .flat_map(|k| [v3(k.1.in_tangent), v3(k.1.value), v3(k.1.out)])
                    .collect(),
                None,
            ),
        }
    }
    let rot = |k: &[(f64, Rotation)]| -> Result<(Vec<f64>, Vec<DVec4>), String> {
        let mut values = Vec::with_capacity(k.len());
        for (i, (_, r)) in k.iter().enumerate() {
            let q = r.to_quat().map_err(|e| format!("rotation key {i}: {e}"))?;
            if !q.is_finite() || q.length() < 1e-12 {
                return Err(format!(
                    "rotation key {i} is a zero or non-finite quaternion"
                ));
            }
            values.push(DVec4::from_array(q.normalize().to_array()));
        }
        Ok((k.iter().map(|k| k.0).collect(), values))
    };
    match &spec.rotation {
        None => {}
        Some(RotationKeys::Step(k)) => {
            let (t, v) = rot(k)?;
            push(Path::Rotation, I::Step, t, v, None)
        }
        Some(RotationKeys::Linear(k)) => {
            let (t, v) = rot(k)?;
            push(Path::Rotation, I::Linear, t, v, None)
        }
        Some(RotationKeys::CubicSpline(k)) => {
            let mut values = Vec::new();
            for (i, (_, c)) in k.iter().enumerate() {
                let q = c
                    .value
                    .to_quat()
                    .map_err(|e| format!("rotation key {i}: {e}"))?;
                values.extend([
                    DVec4::from_array(c.in_tangent),
                    DVec4::from_array(q.normalize().to_array()),
                    DVec4::from_array(c.out),
                ]);
            }
            push(
                Path::Rotation,
                I::CubicSpline,
                k.iter().map(|k| k.0).collect(),
                values,
                None,
            )
        }
        Some(RotationKeys::Squad(k)) => {
            let (t, v) = rot(k)?;
            let values = spline::squad_values(&t, &v);
            push(Path::Rotation, I::Squad, t, values, None)
        }
        Some(RotationKeys::Fitted(k)) => {
            let (t, v) = rot(k)?;
            // Check the keys before fitting (the fit assumes increasing times).
            let probe = Channel {
                node,
                path: Path::Rotation,
                interpolation: I::Linear,
                times: t.clone(),
                values: v.clone(),
                fit: None,
            };
            crate::anim::check_channel(&probe)?;
            let f = spline::fit(&t, &v);
            let summary = crate::anim::FitSummary {
                seconds: f.seconds,
                sweeps: f.sweeps,
                initial_energy: f.initial_energy,
                energy: f.energy,
            };
            push(Path::Rotation, I::Fitted, t, f.values, Some(summary))
        }
    }
    Ok(out)
}

/// Uniform `2.0` or per-axis `(1, 2, 3)`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum Scale {
    Uniform(f64),
    PerAxis([f64; 3]),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RonNode {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    translation: Option<[f64; 3]>,
    #[serde(default)]
    rotation: Option<Rotation>,
    #[serde(default)]
    scale: Option<Scale>,
    /// A full 4×4 matrix, column-major like glTF, instead of TRS.
    #[serde(default)]
    matrix: Option<[f64; 16]>,
    #[serde(default)]
    children: Vec<Ref>,
    #[serde(default)]
    mesh: Option<Ref>,
    #[serde(default)]
    instance: Option<Ref>,
    /// Clip-time offset (seconds) of this placement.
    #[serde(default)]
    time_offset: Option<f64>,
    /// Playback speed of this placement.
    #[serde(default)]
    speed: Option<f64>,
    /// The clip this placement plays (name or index).
    #[serde(default)]
    clip: Option<Ref>,
    #[serde(default)]
    grid: Option<grid::GridSpec>,
}

pub(crate) fn load_ron(file: &Path, text: &str) -> Result<Scene, SceneError> {
    let parsed: File = ::ron::Options::default()
        .with_recursion_limit(64)
        .with_default_extension(::ron::extensions::Extensions::IMPLICIT_SOME)
        .from_str(text)
        .map_err(|e| SceneError::Parse {
            file: file.to_path_buf(),
            message: format!("invalid orrery scene (RON) at {e}"),
        })?;
    let _ = &parsed.name;
    let mut warnings = Vec::new();

    let (node_names, mesh_names) = name_tables(file, &parsed)?;
    // Prototype holders follow the file's nodes; the glTF nodes follow them.
    let holders = parsed.nodes.len() as u32;

    let mut nodes = Vec::with_capacity(parsed.nodes.len());
    for (index, rn) in parsed.nodes.iter().enumerate() {
        nodes.push(build_node(
            file,
            (index, rn),
            (&node_names, &mesh_names),
            &mut warnings,
        )?);
    }
    let mut meshes: Vec<crate::mesh::Mesh> = parsed
        .meshes
        .iter()
        .enumerate()
        .map(|(i, m)| m.build(i))
        .collect();
    let (mut skins, mut textures, mut merged_clips) = (Vec::new(), Vec::new(), Vec::new());
    for p in &parsed.prototypes {
        nodes.push(Node::new(Some(p.name.clone()), Local::IDENTITY));
    }
    for (i, p) in parsed.prototypes.iter().enumerate() {
        let g = load_prototype(file, p)?;
        let merged = merge(
            g,
            &p.name,
            &mut nodes,
            &mut meshes,
            &mut skins,
            &mut textures,
            &mut merged_clips,
            &mut warnings,
        );
        nodes[(holders as usize) + i].children = merged;
    }

    let roots = match &parsed.roots {
        Some(list) => list
            .iter()
            .map(|r| {
                resolve(r, &node_names, "node").map_err(|problem| SceneError::Scene {
                    file: file.to_path_buf(),
                    problem: format!("roots: {problem}"),
                })
            })
            .collect::<Result<Vec<_>, _>>()?,
        None => default_roots(&nodes),
    };

    let mut clips = build_clips(file, &parsed.clips, &node_names, &nodes)?;
    clips.extend(merged_clips);

    // Clip choices, now that every clip (the prototypes' too) is known.
    for (index, rn) in parsed.nodes.iter().enumerate() {
        let err = |problem: String| SceneError::Node {
            file: file.to_path_buf(),
            node: NodeLabel {
                index: index as u32,
                name: rn.name.clone(),
            },
            problem,
        };
        if let Some(c) = &rn.clip {
            nodes[index].clip = Some(resolve_clip(c, &clips).map_err(err)?);
        }
        if let (Some(g), Some(grid)) = (&rn.grid, nodes[index].grid.as_mut()) {
            for c in &g.clips {
                grid.clips.push(resolve_clip(c, &clips).map_err(err)?);
            }
            if let Some(l) = &g.locomotion {
                grid.locomotion = Some(l.resolve(&clips).map_err(err)?);
            }
        }
    }

    let scene = Scene {
        file: file.to_path_buf(),
        format: Format::Ron,
        nodes,
        roots,
        meshes,
        clips,
        scene_index: None,
        cameras: Vec::new(),
        skins,
        textures,
        warnings,
    };
    graph::validate(&scene)?;
    Ok(scene)
}

/// Names to indices; `None` where a name is ambiguous.
type Names<'p> = HashMap<&'p str, Option<u32>>;

/// Names to indices (`None` where several share a name): the nodes (the
/// prototypes' holders after the file's nodes) and the meshes, whose
/// dimensions are checked here.
fn name_tables<'p>(file: &Path, parsed: &'p File) -> Result<(Names<'p>, Names<'p>), SceneError> {
    let mut node_names: HashMap<&str, Option<u32>> = HashMap::new();
    for (i, n) in parsed.nodes.iter().enumerate() {
        if let Some(name) = &n.name {
            node_names
                .entry(name.as_str())
                .and_modify(|slot| *slot = None)
                .or_insert(Some(i as u32));
        }
    }
    // Prototype holders follow the file's nodes; the glTF nodes follow them.
    let holders = parsed.nodes.len() as u32;
    for (i, p) in parsed.prototypes.iter().enumerate() {
        node_names
            .entry(p.name.as_str())
            .and_modify(|slot| *slot = None)
            .or_insert(Some(holders + i as u32));
    }
    let mut mesh_names: HashMap<&str, Option<u32>> = HashMap::new();
    for (i, m) in parsed.meshes.iter().enumerate() {
        if let Some(name) = m.name() {
            mesh_names
                .entry(name.as_str())
                .and_modify(|slot| *slot = None)
                .or_insert(Some(i as u32));
        }
        for (what, v) in m.dimensions() {
            if !(v.is_finite() && v > 0.0) {
                return Err(SceneError::Scene {
                    file: file.to_path_buf(),
                    problem: format!("mesh {i}: {what} is {v}; it must be finite and positive"),
                });
            }
        }
    }
    Ok((node_names, mesh_names))
}

/// A reference by index, or by a name of `names` (of `kind`s).
fn resolve(r: &Ref, names: &Names, kind: &str) -> Result<u32, String> {
    match r {
        Ref::Index(i) => Ok(*i),
        Ref::Name(n) => match names.get(n.as_str()) {
            Some(Some(i)) => Ok(*i),
            Some(None) => Err(format!(
                "{kind} name {n:?} is ambiguous: several {kind}s have it"
            )),
            None => Err(format!("no {kind} is named {n:?}")),
        },
    }
}

/// Node `index` of the file: its local (matrix or TRS, checked), children,
/// mesh, instance target and clock, and grid.
fn build_node(
    file: &Path,
    (index, rn): (usize, &RonNode),
    (node_names, mesh_names): (&Names, &Names),
    warnings: &mut Vec<String>,
) -> Result<Node, SceneError> {
    let label = || NodeLabel {
        index: index as u32,
        name: rn.name.clone(),
    };
    let err = |problem: String| SceneError::Node {
        file: file.to_path_buf(),
        node: label(),
        problem,
    };
    let local = match rn.matrix {
        Some(m) => {
            if rn.translation.is_some() || rn.rotation.is_some() || rn.scale.is_some() {
                return Err(err(
                    "has both `matrix` and translation/rotation/scale; give one or the other"
                        .into(),
                ));
            }
            if !m.iter().all(|v| v.is_finite()) {
                return Err(err("matrix has a non-finite entry".into()));
            }
            Local::Matrix(affine_from_cols16(m).map_err(err)?)
        }
        None => {
            let rotation = match &rn.rotation {
                Some(r) => r.to_quat().map_err(err)?,
                None => DQuat::IDENTITY,
            };
            let scale = match rn.scale {
                None => DVec3::ONE,
                Some(Scale::Uniform(s)) => DVec3::splat(s),
                Some(Scale::PerAxis(s)) => DVec3::from_array(s),
            };
            Local::Trs {
                translation: DVec3::from_array(rn.translation.unwrap_or([0.0; 3])),
                rotation,
                scale,
            }
        }
    };
    let local = check_local(file, label, local, warnings)?;
    let mut node = Node::new(rn.name.clone(), local);
    for c in &rn.children {
        node.children
            .push(resolve(c, node_names, "node").map_err(err)?);
    }
    node.mesh = rn
        .mesh
        .as_ref()
        .map(|m| resolve(m, mesh_names, "mesh"))
        .transpose()
        .map_err(err)?;
    node.instance = rn
        .instance
        .as_ref()
        .map(|p| resolve(p, node_names, "node"))
        .transpose()
        .map_err(err)?;
    if (rn.time_offset.is_some() || rn.speed.is_some() || rn.clip.is_some())
        && rn.instance.is_none()
    {
        return Err(err(
            "time_offset, speed and clip apply to placements: give `instance` too".into(),
        ));
    }
    node.time = crate::anim::TimeMap {
        offset: rn.time_offset.unwrap_or(0.0),
        speed: rn.speed.unwrap_or(1.0),
    };
    if !(node.time.offset.is_finite() && node.time.speed.is_finite()) {
        return Err(err(format!(
            "time_offset {} / speed {} is not finite",
            node.time.offset, node.time.speed
        )));
    }
    if let Some(g) = &rn.grid {
        let prototype = resolve(&g.prototype, node_names, "node").map_err(err)?;
        node.grid = Some(g.build(prototype).map_err(err)?);
    }
    Ok(node)
}

/// The file's own clips, each channel's node resolved and checked.
fn build_clips(
    file: &Path,
    specs: &[ClipSpec],
    node_names: &Names,
    nodes: &[Node],
) -> Result<Vec<crate::anim::Clip>, SceneError> {
    let mut clips = Vec::new();
    for (ci, c) in specs.iter().enumerate() {
        let shown = match &c.name {
            Some(n) => format!("clip {ci} {n:?}"),
            None => format!("clip {ci}"),
        };
        let mut channels = Vec::new();
        for (k, spec) in c.channels.iter().enumerate() {
            let node =
                resolve(&spec.node, node_names, "node").map_err(|problem| SceneError::Scene {
                    file: file.to_path_buf(),
                    problem: format!("{shown}, channel {k}: {problem}"),
                })?;
            if node as usize >= nodes.len() {
                return Err(SceneError::Scene {
                    file: file.to_path_buf(),
                    problem: format!(
                        "{shown}, channel {k}: node index {node} is out of range ({} nodes)",
                        nodes.len()
                    ),
                });
            }
            let node_err = |problem: String| SceneError::Node {
                file: file.to_path_buf(),
                node: NodeLabel {
                    index: node,
                    name: nodes[node as usize].name.clone(),
                },
                problem: format!("{shown}, channel {k}: {problem}"),
            };
            if matches!(nodes[node as usize].local, Local::Matrix(_)) {
                return Err(node_err(
                    "is given as a matrix; only TRS nodes can be animated".into(),
                ));
            }
            for ch in channels_of(spec, node).map_err(node_err)? {
                crate::anim::check_channel(&ch)
                    .map_err(|p| node_err(format!("{:?}: {p}", ch.path)))?;
                channels.push(ch);
            }
        }
        clips.push(crate::anim::Clip::new(
            c.name.clone(),
            channels,
            c.wrap.unwrap_or_default(),
        ));
    }
    Ok(clips)
}

/// Without `roots:`, every node that nothing refers to (no parent, not a
/// prototype of an instance or grid) is a root.
fn default_roots(nodes: &[Node]) -> Vec<u32> {
    let mut referenced = vec![false; nodes.len()];
    for n in nodes {
        for t in n.targets() {
            if let Some(r) = referenced.get_mut(t as usize) {
                *r = true;
            }
        }
    }
    (0..nodes.len() as u32)
        .filter(|&i| !referenced[i as usize])
        .collect()
}

/// Loads a RON scene held in memory (the embedded default scene);
/// `name` stands in for the file name in messages.
pub fn load_ron_str(name: &str, text: &str) -> Result<Scene, SceneError> {
    load_ron(Path::new(name), text)
}

//! glTF 2.0 loader (`.gltf` with embedded or external buffers, and `.glb`).
//!
//! Only the node graph is read here (names, TRS or `matrix`, children, mesh
//! references, the chosen scene); vertex and animation data are read by the
//! stages that use them. The `gltf` crate accepts cycles and two-parent
//! nodes and panics on some malformed inputs, so the graph is validated by
//! [`super::graph`] and every call into the crate runs under [`no_panic`].

use std::{
    cell::Cell,
    panic::{self, AssertUnwindSafe},
    path::Path,
    sync::Once,
};

use glam::{DQuat, DVec3};

use super::{
    Format, LoadOptions, Local, Node, NodeLabel, Scene, SceneError, affine_from_cols16,
    check_local, graph,
};
use crate::anim::{self, Channel, Clip, Interpolation, Wrap};

thread_local! {
    static QUIET_PANICS: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f`, turning a panic inside the `gltf` crate into an error naming
/// the file. The panic message is kept; the default hook's backtrace print
/// is silenced for panics caught here only.
mod cameras;
mod materials;
mod morph;
pub(super) mod pointer;
mod primitives;
mod skins;
mod textures;
mod uri;

use primitives::read_meshes;
use skins::{check_skins, read_skins};
use textures::read_textures;

pub(crate) fn no_panic<T>(file: &Path, what: &str, f: impl FnOnce() -> T) -> Result<T, SceneError> {
    static HOOK: Once = Once::new();
    HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !QUIET_PANICS.with(Cell::get) {
                previous(info);
            }
        }));
    });
    QUIET_PANICS.with(|q| q.set(true));
    let result = panic::catch_unwind(AssertUnwindSafe(f));
    QUIET_PANICS.with(|q| q.set(false));
    result.map_err(|payload| {
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("unknown error");
        SceneError::Parse {
            file: file.to_path_buf(),
            message: format!("malformed glTF ({what} failed: {msg})"),
        }
    })
}

pub(crate) fn load_gltf(
    file: &Path,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<Scene, SceneError> {
    let parse_err = |message: String| SceneError::Parse {
        file: file.to_path_buf(),
        message,
    };
    let mut warnings = Vec::new();
    let (document, blob, pointers) = parse_document(file, bytes, &mut warnings)?;
    let json = document.as_json();

    let nodes = read_nodes(file, json, &mut warnings)?;
    let cameras = cameras::read_cameras(file, json)?;

    let (roots, scene_index) = scene_roots(file, json, &nodes, options, &mut warnings)?;

    let base = file.parent().filter(|p| !p.as_os_str().is_empty());
    let buffers = if json.meshes.is_empty() && json.animations.is_empty() && json.skins.is_empty() {
        Ok(Vec::new())
    } else {
        no_panic(file, "reading buffers", || {
            uri::read_buffers(&document, base.unwrap_or(Path::new(".")), blob)
        })?
    };
    let clips = if json.animations.is_empty() {
        Vec::new()
    } else {
        let buffers = buffers
            .as_ref()
            .map_err(|e| parse_err(format!("cannot read the buffers the animations need: {e}")))?;
        let mut clips = read_clips(file, &document, buffers, &nodes, &mut warnings)?;
        let (lenses, materials) = pointer::read_pointer_channels(
            file,
            &document,
            buffers,
            pointers,
            &cameras,
            &mut warnings,
        )?;
        for (a, lens) in lenses {
            let c = std::mem::replace(&mut clips[a], Clip::new(None, Vec::new(), Wrap::Loop));
            let mut all = c.lenses.clone();
            all.push(lens);
            clips[a] = c.with_lenses(all);
        }
        for (a, m) in materials {
            let c = std::mem::replace(&mut clips[a], Clip::new(None, Vec::new(), Wrap::Loop));
            let mut all = c.materials.clone();
            all.push(m);
            clips[a] = c.with_materials(all);
        }
        clips
    };
    let (textures, texture_of) = match &buffers {
        Ok(buffers) => read_textures(
            file,
            &document,
            buffers,
            options.texture_budget,
            &mut warnings,
        )?,
        Err(_) => (Vec::new(), Vec::new()),
    };
    let meshes = match &buffers {
        Ok(buffers) => read_meshes(file, &document, buffers, &texture_of, &mut warnings)?,
        Err(e) => {
            warnings.push(format!(
                "{}: meshes will not be drawn: cannot read buffers: {e}",
                file.display()
            ));
            json.meshes
                .iter()
                .map(|m| crate::mesh::Mesh {
                    name: m.name.clone(),
                    ..Default::default()
                })
                .collect()
        }
    };

    let skins = if json.skins.is_empty() {
        Vec::new()
    } else {
        let buffers = buffers
            .as_ref()
            .map_err(|e| parse_err(format!("cannot read the buffers the skins need: {e}")))?;
        read_skins(file, &document, buffers)?
    };

    let mut scene = Scene {
        file: file.to_path_buf(),
        format: Format::Gltf,
        nodes,
        roots,
        meshes,
        clips,
        skins,
        textures,
        scene_index,
        cameras,
        warnings,
    };
    graph::validate(&scene)?;
    check_skins(&mut scene)?;
    skins::skin_morphed_rigid(&mut scene);
    Ok(scene)
}

/// A parsed document, a GLB's binary chunk and the camera pointers taken
/// out of its animations.
type Parsed = (gltf::Document, Option<Vec<u8>>, Vec<pointer::TakenPointer>);

/// The roots shown, and the chosen scene with the file's scene count.
type SceneRoots = (Vec<u32>, Option<(usize, usize)>);

/// The file's document, checked by the `gltf` crate's validation (but
/// for a check stricter than the specification), a GLB's binary chunk,
/// and the camera pointers taken out of its animations
/// ([`pointer::take_pointers`]); channels that target no node are dropped
/// (a warning).
fn parse_document(
    file: &Path,
    bytes: &[u8],
    warnings: &mut Vec<String>,
) -> Result<Parsed, SceneError> {
    let parse_err = |message: String| SceneError::Parse {
        file: file.to_path_buf(),
        message,
    };
    let (json_bytes, blob) = if bytes.starts_with(b"glTF") {
        check_glb_container(bytes).map_err(|m| parse_err(format!("invalid GLB container: {m}")))?;
        let glb = no_panic(file, "reading the GLB container", || {
            gltf::Glb::from_slice(bytes)
        })?
        .map_err(|e| parse_err(format!("invalid glTF: {e}")))?;
        (glb.json.into_owned(), glb.bin.map(|b| b.into_owned()))
    } else {
        (bytes.to_vec(), None)
    };
    let mut value: serde_json::Value =
        serde_json::from_slice(&json_bytes).map_err(|e| parse_err(format!("invalid glTF: {e}")))?;
    let pointers = pointer::take_pointers(file, &mut value, warnings);
    drop_untargeted_channels(file, &mut value, warnings);
    let root: gltf::json::Root = no_panic(file, "parsing", || serde_json::from_value(value))?
        .map_err(|e| parse_err(format!("invalid glTF: {e}")))?;
    let problems = no_panic(file, "validation", || validation_problems(&root))?;
    if !problems.is_empty() {
        let more = if problems.len() > 8 {
            format!("; … {} more", problems.len() - 8)
        } else {
            String::new()
        };
        return Err(parse_err(format!(
            "invalid glTF: {}{more}",
            problems[..problems.len().min(8)].join("; ")
        )));
    }
    let document = gltf::Document::from_json_without_validation(root);
    Ok((document, blob, pointers))
}

/// The file's nodes: each one's local (its matrix, else its TRS, checked),
/// children, mesh and skin.
fn read_nodes(
    file: &Path,
    json: &gltf::json::Root,
    warnings: &mut Vec<String>,
) -> Result<Vec<Node>, SceneError> {
    let mut nodes = Vec::with_capacity(json.nodes.len());
    for (index, jn) in json.nodes.iter().enumerate() {
        let label = || NodeLabel {
            index: index as u32,
            name: jn.name.clone(),
        };
        let local = if let Some(m) = jn.matrix {
            if jn.translation.is_some() || jn.rotation.is_some() || jn.scale.is_some() {
                warnings.push(format!(
                    "{}: {}: has both `matrix` and TRS properties; using `matrix`",
                    file.display(),
                    label()
                ));
            }
            let m = affine_from_cols16(m.map(f64::from)).map_err(|problem| SceneError::Node {
                file: file.to_path_buf(),
                node: label(),
                problem,
            })?;
            Local::Matrix(m)
        } else {
            let t = jn.translation.unwrap_or([0.0; 3]).map(f64::from);
            let r = jn.rotation.map(|q| q.0).unwrap_or([0.0, 0.0, 0.0, 1.0]);
            let s = jn.scale.unwrap_or([1.0; 3]).map(f64::from);
            Local::Trs {
                translation: DVec3::from_array(t),
                rotation: DQuat::from_array(r.map(f64::from)),
                scale: DVec3::from_array(s),
            }
        };
        let local = check_local(file, label, local, warnings)?;
        let mut node = Node::new(jn.name.clone(), local);
        node.children = jn
            .children
            .iter()
            .flatten()
            .map(|c| c.value() as u32)
            .collect();
        node.mesh = jn.mesh.map(|m| m.value() as u32);
        node.skin = jn.skin.map(|s| s.value() as u32);
        node.camera = jn.camera.map(|c| c.value() as u32);
        if let Some(w) = &jn.weights {
            if let Some(i) = w.iter().position(|x| !x.is_finite()) {
                return Err(SceneError::Node {
                    file: file.to_path_buf(),
                    node: label(),
                    problem: format!("morph weight {i} is not finite"),
                });
            }
            node.weights = Some(w.clone());
        }
        nodes.push(node);
    }
    Ok(nodes)
}

/// The roots shown and the scene chosen, with the file's scene count:
/// `--scene N`, else the file's default, else scene 0; with no scenes,
/// every node without a parent (a warning).
fn scene_roots(
    file: &Path,
    json: &gltf::json::Root,
    nodes: &[Node],
    options: &LoadOptions,
    warnings: &mut Vec<String>,
) -> Result<SceneRoots, SceneError> {
    let scene_count = json.scenes.len();
    if scene_count == 0 {
        if options.scene.is_some() {
            return Err(SceneError::Scene {
                file: file.to_path_buf(),
                problem: "--scene was given but the file defines no scenes".into(),
            });
        }
        warnings.push(format!(
            "{}: the file defines no scenes; showing every node without a parent",
            file.display()
        ));
        let mut has_parent = vec![false; nodes.len()];
        for n in nodes {
            for &c in &n.children {
                if let Some(h) = has_parent.get_mut(c as usize) {
                    *h = true;
                }
            }
        }
        let roots = (0..nodes.len() as u32)
            .filter(|&i| !has_parent[i as usize])
            .collect();
        Ok((roots, None))
    } else {
        let chosen = match options.scene {
            Some(s) if s >= scene_count => {
                return Err(SceneError::Scene {
                    file: file.to_path_buf(),
                    problem: format!(
                        "--scene {s} is out of range: the file has {scene_count} scenes (0..{})",
                        scene_count - 1
                    ),
                });
            }
            Some(s) => s,
            None => json.scene.map(|s| s.value()).unwrap_or(0),
        };
        let roots = json.scenes[chosen]
            .nodes
            .iter()
            .map(|n| n.value() as u32)
            .collect();
        Ok((roots, Some((chosen, scene_count))))
    }
}

/// The `gltf` crate's own validation, less one check that is stricter than
/// the specification: an accessor with neither `bufferView` nor `sparse` is
/// valid glTF (its elements are zeros).
fn validation_problems(root: &gltf::json::Root) -> Vec<String> {
    use gltf::json::validation::{Error, Validate};
    let mut problems = Vec::new();
    root.validate(root, gltf::json::Path::new, &mut |path, error| {
        let path = path().to_string();
        let zero_filled_accessor = matches!(error, Error::Missing)
            && path.starts_with("accessors[")
            && path.ends_with("].bufferView");
        if !zero_filled_accessor {
            problems.push(format!("{path}: {error}"));
        }
    });
    problems
}

/// Checks a GLB container's header and chunk table against the file size
/// before the `gltf` crate reads it: the crate computes lengths with
/// unchecked arithmetic on these fields.
fn check_glb_container(bytes: &[u8]) -> Result<(), String> {
    let word = |at: usize| -> Option<u32> {
        bytes
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let version = word(4).ok_or("the 12-byte header is truncated")?;
    let length = word(8).ok_or("the 12-byte header is truncated")? as usize;
    if version != 2 {
        return Err(format!(
            "version {version}; only GLB version 2 is supported"
        ));
    }
    if length < 12 || length > bytes.len() {
        return Err(format!(
            "the header says the file is {length} bytes but it is {} bytes",
            bytes.len()
        ));
    }
    let mut at = 12usize;
    let mut chunk = 0;
    while at < length {
        let (Some(len), Some(_kind)) = (word(at), word(at + 4)) else {
            return Err(format!("chunk {chunk}: its 8-byte header is truncated"));
        };
        let end = (at + 8).checked_add(len as usize).filter(|&e| e <= length);
        match end {
            Some(e) => at = e,
            None => {
                return Err(format!(
                    "chunk {chunk}: {len} bytes of data do not fit in the {length}-byte file"
                ));
            }
        }
        chunk += 1;
    }
    if chunk == 0 {
        return Err("no JSON chunk".into());
    }
    Ok(())
}

/// glTF allows an animation channel without `target.node` (an extension may
/// target something else); the `gltf` crate does not, so such channels are
/// removed, with a note, before the document is parsed.
fn drop_untargeted_channels(
    file: &Path,
    value: &mut serde_json::Value,
    warnings: &mut Vec<String>,
) {
    let Some(animations) = value.get_mut("animations").and_then(|a| a.as_array_mut()) else {
        return;
    };
    for (a, anim) in animations.iter_mut().enumerate() {
        let Some(channels) = anim.get_mut("channels").and_then(|c| c.as_array_mut()) else {
            continue;
        };
        let before = channels.len();
        channels.retain(|c| c.get("target").and_then(|t| t.get("node")).is_some());
        if channels.len() < before {
            warnings.push(format!(
                "{}: animation {a}: skipped {} channel(s) without a target node",
                file.display(),
                before - channels.len()
            ));
        }
    }
}

/// A sampler's interpolation; `None` for an unknown one.
fn interpolation_of(js: &gltf::json::animation::Sampler) -> Option<Interpolation> {
    match js.interpolation {
        gltf::json::validation::Checked::Valid(gltf::json::animation::Interpolation::Step) => {
            Some(Interpolation::Step)
        }
        gltf::json::validation::Checked::Valid(gltf::json::animation::Interpolation::Linear) => {
            Some(Interpolation::Linear)
        }
        gltf::json::validation::Checked::Valid(
            gltf::json::animation::Interpolation::CubicSpline,
        ) => Some(Interpolation::CubicSpline),
        gltf::json::validation::Checked::Invalid => None,
    }
}

/// What the `gltf` crate would assert on: key times must be SCALAR FLOAT,
/// values VEC3 FLOAT (VEC4, float or normalised integers, for rotations).
fn check_accessors(
    input: &gltf::Accessor,
    output: &gltf::Accessor,
    path: anim::Path,
) -> Result<(), String> {
    use gltf::accessor::{DataType, Dimensions};
    if input.dimensions() != Dimensions::Scalar || input.data_type() != DataType::F32 {
        return Err(format!(
            "input accessor {} is {:?} {:?}; key times must be SCALAR FLOAT",
            input.index(),
            input.dimensions(),
            input.data_type()
        ));
    }
    let want = if path == anim::Path::Rotation {
        Dimensions::Vec4
    } else {
        Dimensions::Vec3
    };
    let type_ok = match path {
        anim::Path::Rotation => matches!(
            output.data_type(),
            DataType::F32 | DataType::I8 | DataType::U8 | DataType::I16 | DataType::U16
        ),
        _ => output.data_type() == DataType::F32,
    };
    if output.dimensions() != want || !type_ok {
        return Err(format!(
            "output accessor {} is {:?} {:?}, which cannot be read as {path:?} values ({want:?} expected)",
            output.index(),
            output.dimensions(),
            output.data_type()
        ));
    }
    Ok(())
}

/// Makes a rotation channel's key values unit quaternions (CUBICSPLINE
/// tangents are left as given).
fn normalize_keys(c: &mut Channel) {
    let vpk = c.interpolation.values_per_key();
    for k in 0..c.times.len() {
        let i = if vpk == 1 { k } else { 3 * k + 1 };
        c.values[i] = c.values[i].normalize();
    }
}

/// A channel's key values as `DVec4`s (normalised integer rotations
/// converted to floats); `None` where they cannot be read as `path`.
fn read_values<'a, 's, F>(
    file: &Path,
    reader: &gltf::animation::Reader<'a, 's, F>,
    path: anim::Path,
) -> Result<Option<Vec<glam::DVec4>>, SceneError>
where
    F: Clone + Fn(gltf::Buffer<'a>) -> Option<&'s [u8]>,
{
    use gltf::animation::util::ReadOutputs;
    no_panic(file, "reading animation output", || {
        reader.read_outputs().and_then(|o| match (o, path) {
            (ReadOutputs::Translations(v), anim::Path::Translation)
            | (ReadOutputs::Scales(v), anim::Path::Scale) => Some(
                v.map(|[x, y, z]| glam::DVec4::new(x as f64, y as f64, z as f64, 0.0))
                    .collect(),
            ),
            (ReadOutputs::Rotations(r), anim::Path::Rotation) => {
                // Normalised byte/short rotations are converted to floats here.
                Some(
                    r.into_f32()
                        .map(|q| glam::DVec4::from_array(q.map(f64::from)))
                        .collect(),
                )
            }
            _ => None,
        })
    })
}

/// Reads every animation into a [`Clip`]. Channels on morph weights are
/// skipped with a note; targets out of range, unknown paths, unreadable
/// accessors and bad keys are errors naming the animation and channel.
fn read_clips(
    file: &Path,
    document: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    nodes: &[Node],
    warnings: &mut Vec<String>,
) -> Result<Vec<Clip>, SceneError> {
    let json = document.as_json();
    let mut clips = Vec::new();
    for (ai, (janim, anim)) in json
        .animations
        .iter()
        .zip(document.animations())
        .enumerate()
    {
        let shown = match &janim.name {
            Some(n) => format!("animation {ai} {n:?}"),
            None => format!("animation {ai}"),
        };
        let err = |ci: usize, problem: String| SceneError::Parse {
            file: file.to_path_buf(),
            message: format!("{shown}, channel {ci}: {problem}"),
        };
        let mut channels = Vec::new();
        let mut weights = Vec::new();
        let mut skipped_weights = 0;
        for (ci, (jc, channel)) in janim.channels.iter().zip(anim.channels()).enumerate() {
            // Check what the crate's accessors would panic on before using them.
            let node = jc.target.node.value();
            if node >= nodes.len() {
                return Err(err(
                    ci,
                    format!(
                        "target node {node} is out of range (the file has {} nodes)",
                        nodes.len()
                    ),
                ));
            }
            let path = match jc.target.path {
                gltf::json::validation::Checked::Valid(p) => p,
                gltf::json::validation::Checked::Invalid => {
                    return Err(err(
                        ci,
                        "unknown target path (expected translation, rotation, scale or weights)"
                            .into(),
                    ));
                }
            };
            let sampler = jc.sampler.value();
            let Some(js) = janim.samplers.get(sampler) else {
                return Err(err(
                    ci,
                    format!(
                        "sampler {sampler} is out of range ({} samplers)",
                        janim.samplers.len()
                    ),
                ));
            };
            let interpolation =
                interpolation_of(js).ok_or_else(|| err(ci, "unknown interpolation".into()))?;
            let path = match path {
                gltf::json::animation::Property::Translation => anim::Path::Translation,
                gltf::json::animation::Property::Rotation => anim::Path::Rotation,
                gltf::json::animation::Property::Scale => anim::Path::Scale,
                gltf::json::animation::Property::MorphTargetWeights => {
                    match morph::read_weight_channel(
                        file,
                        json,
                        &channel,
                        node,
                        nodes,
                        buffers,
                        interpolation,
                    ) {
                        Ok(Some(w)) => weights.push(w),
                        Ok(None) => skipped_weights += 1,
                        Err(p) => return Err(err(ci, p)),
                    }
                    continue;
                }
            };
            if matches!(nodes[node].local, Local::Matrix(_)) {
                return Err(err(
                    ci,
                    format!(
                        "targets node {node}, which has a `matrix` (glTF allows animating TRS nodes only)"
                    ),
                ));
            }
            let input = channel.sampler().input();
            let output = channel.sampler().output();
            check_accessors(&input, &output, path).map_err(|p| err(ci, p))?;
            let reader = channel.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let times: Vec<f64> = no_panic(file, "reading animation input", || {
                reader.read_inputs().map(|i| i.map(f64::from).collect::<Vec<_>>())
            })?
            .ok_or_else(|| err(ci, format!("input accessor {} cannot be read (missing or truncated buffer data, or not FLOAT)", input.index())))?;
            if times.len() != input.count() {
                return Err(err(
                    ci,
                    format!(
                        "input accessor {} holds {} of its {} keys",
                        input.index(),
                        times.len(),
                        input.count()
                    ),
                ));
            }
            let values = read_values(file, &reader, path)?;
            let values = values.ok_or_else(|| {
                err(ci, format!("output accessor {} cannot be read as {path:?} values (missing or truncated data, or a wrong type)", output.index()))
            })?;
            if values.len() != output.count() {
                return Err(err(
                    ci,
                    format!(
                        "output accessor {} holds {} of its {} values",
                        output.index(),
                        values.len(),
                        output.count()
                    ),
                ));
            }
            let mut c = Channel {
                node: node as u32,
                path,
                interpolation,
                times,
                values,
                fit: None,
            };
            anim::check_channel(&c)
                .map_err(|p| err(ci, format!("{path:?} of node {node}: {p}")))?;
            if path == anim::Path::Rotation {
                normalize_keys(&mut c);
            }
            channels.push(c);
        }
        if skipped_weights > 0 {
            warnings.push(format!(
                "{}: {shown}: skipped {skipped_weights} morph-weight channel(s) on nodes without morph targets",
                file.display()
            ));
        }
        let kept = morph::one_a_node(weights, &format!("{}: {shown}", file.display()), warnings);
        clips.push(Clip::new(janim.name.clone(), channels, Wrap::Loop).with_weights(kept));
    }
    Ok(clips)
}

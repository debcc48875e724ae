//! glTF prototypes of a RON scene: loading the file, merging its nodes,
//! meshes, skins, textures and clips into the scene's lists, and resolving
//! the clips placements choose by name or index.

use std::path::Path;

use super::{PrototypeSpec, Ref};
use crate::scene::{Node, Scene, SceneError};

/// A clip by index, by its name, or by the part of its name after a
/// prototype's `name/` (unique among the scene's clips).
pub(super) fn resolve_clip(r: &Ref, clips: &[crate::anim::Clip]) -> Result<u32, String> {
    let names = || {
        let list: Vec<String> = clips
            .iter()
            .enumerate()
            .map(|(i, c)| format!("{i}: {}", c.name.as_deref().unwrap_or("(unnamed)")))
            .collect();
        if list.is_empty() {
            "the scene has no clips".to_string()
        } else {
            format!("clips: {}", list.join(", "))
        }
    };
    match r {
        Ref::Index(i) if (*i as usize) < clips.len() => Ok(*i),
        Ref::Index(i) => Err(format!("clip index {i} is out of range ({})", names())),
        Ref::Name(n) => {
            let exact: Vec<usize> = (0..clips.len())
                .filter(|&i| clips[i].name.as_deref() == Some(n.as_str()))
                .collect();
            let hits = if exact.is_empty() {
                let tail = format!("/{n}");
                (0..clips.len())
                    .filter(|&i| clips[i].name.as_deref().is_some_and(|c| c.ends_with(&tail)))
                    .collect()
            } else {
                exact
            };
            match hits.as_slice() {
                [one] => Ok(*one as u32),
                [] => Err(format!("no clip is named {n:?} ({})", names())),
                _ => Err(format!(
                    "clip name {n:?} is ambiguous ({}); write PROTOTYPE/{n}",
                    names()
                )),
            }
        }
    }
}

/// Loads the glTF file of a prototype, relative to the scene's file.
pub(super) fn load_prototype(file: &Path, p: &PrototypeSpec) -> Result<Scene, SceneError> {
    let path = file.parent().unwrap_or(Path::new("")).join(&p.gltf);
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if !matches!(ext.as_deref(), Some("gltf" | "glb")) {
        return Err(SceneError::Scene {
            file: file.to_path_buf(),
            problem: format!(
                "prototype {:?}: {} is not a .gltf or .glb file",
                p.name, p.gltf
            ),
        });
    }
    crate::scene::load(
        &path,
        &crate::scene::LoadOptions {
            scene: p.scene,
            ..Default::default()
        },
    )
    .map_err(|e| SceneError::Scene {
        file: file.to_path_buf(),
        problem: format!("prototype {:?}: {e}", p.name),
    })
}

/// Appends a loaded glTF scene's nodes, meshes, skins, textures and clips
/// (named `prototype/clip`) to the RON scene's lists, renumbering every
/// reference; returns its roots' new indices.
#[allow(clippy::too_many_arguments)]
pub(super) fn merge(
    g: Scene,
    prototype: &str,
    nodes: &mut Vec<Node>,
    meshes: &mut Vec<crate::mesh::Mesh>,
    skins: &mut Vec<crate::scene::Skin>,
    textures: &mut Vec<crate::mesh::Texture>,
    clips: &mut Vec<crate::anim::Clip>,
    warnings: &mut Vec<String>,
) -> Vec<u32> {
    let (nb, mb, sb, tb) = (
        nodes.len() as u32,
        meshes.len() as u32,
        skins.len() as u32,
        textures.len() as u32,
    );
    for mut n in g.nodes {
        for c in &mut n.children {
            *c += nb;
        }
        n.instance = n.instance.map(|i| i + nb);
        n.mesh = n.mesh.map(|m| m + mb);
        n.skin = n.skin.map(|s| s + sb);
        // A prototype's cameras are not the scene's: placed many times,
        // none of them is one view (`--camera gltf:` reads a glTF scene's).
        n.camera = None;
        nodes.push(n);
    }
    for mut m in g.meshes {
        for p in &mut m.primitives {
            p.texture = p.texture.map(|t| t + tb);
            let m = &mut p.material;
            m.metallic_roughness = m.metallic_roughness.map(|t| t + tb);
            m.normal = m.normal.map(|(t, s)| (t + tb, s));
            m.occlusion = m.occlusion.map(|(t, s)| (t + tb, s));
            m.emissive_texture = m.emissive_texture.map(|t| t + tb);
            // Indices of the file's materials name nothing in the scene.
            m.index = None;
        }
        meshes.push(m);
    }
    for mut s in g.skins {
        for j in &mut s.joints {
            *j += nb;
        }
        s.skeleton = s.skeleton.map(|k| k + nb);
        skins.push(s);
    }
    textures.extend(g.textures);
    for (i, mut c) in g.clips.into_iter().enumerate() {
        for ch in &mut c.channels {
            ch.node += nb;
        }
        for w in &mut c.weights {
            w.node += nb;
        }
        // The prototype's cameras are not brought (see the nodes above),
        // nor its material animation (materials are shared by placements
        // on their own clocks, and their indices are the file's).
        c.lenses.clear();
        c.materials.clear();
        let own = c.name.take().unwrap_or_else(|| format!("#{i}"));
        c.name = Some(format!("{prototype}/{own}"));
        clips.push(c);
    }
    warnings.extend(g.warnings);
    g.roots.iter().map(|r| r + nb).collect()
}

//! glTF loading: the Khronos sample models and asset-generator oracles, and
//! bad input from the glTF-Validator suite plus our own cases — every bad
//! file gives an error naming it, and nothing panics.

mod common;

use common::{assert_close, repo};
use glam::{DAffine3, DMat4};
use orrery::{
    cpu, flat,
    scene::{self, LoadOptions, Scene, SceneError},
};

fn load(path: &str) -> Result<Scene, SceneError> {
    scene::load(&repo(path), &LoadOptions::default())
}

/// f64 world matrix (column-major) of every glTF node in the scene, by index.
fn worlds_by_node(s: &Scene) -> Vec<Option<[f64; 16]>> {
    let f = flat::flatten(s);
    let w = cpu::propagate_f64(&f.parent, &f.local);
    let mut out = vec![None; s.nodes.len()];
    for (slot, src) in f.source.iter().enumerate() {
        assert!(
            out[src.node as usize].is_none(),
            "glTF node {} appears twice",
            src.node
        );
        out[src.node as usize] = Some(DMat4::from(w[slot]).to_cols_array());
    }
    out
}

#[test]
fn box_in_all_three_containers_gives_the_same_transforms() {
    let a = load("scenes/gltf/khronos/Box/glTF/Box.gltf").unwrap();
    let b = load("scenes/gltf/khronos/Box/glTF-Binary/Box.glb").unwrap();
    let c = load("scenes/gltf/khronos/Box/glTF-Embedded/Box.gltf").unwrap();
    assert_eq!(a.nodes.len(), 2);
    let (wa, wb, wc) = (worlds_by_node(&a), worlds_by_node(&b), worlds_by_node(&c));
    assert_eq!(wa, wb);
    assert_eq!(wa, wc);
    // Node 0 is the Z-up → Y-up matrix: rotation of -90° about X.
    let expected = [
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    ];
    assert_close(&expected, &wa[0].unwrap(), 1e-7, "Box node 0 world");
    assert_eq!(a.meshes.len(), 1);
}

#[test]
fn node_attribute_07_trs_equals_08_matrix() {
    let trs = load("scenes/gltf/asset-generator/Node_Attribute/Node_Attribute_07.gltf").unwrap();
    let mat = load("scenes/gltf/asset-generator/Node_Attribute/Node_Attribute_08.gltf").unwrap();
    let (a, b) = (worlds_by_node(&trs), worlds_by_node(&mat));
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        // 08 writes 1.049e-7 where the exact 180° rotation of 07 has 0.
        assert_close(
            &x.unwrap(),
            &y.unwrap(),
            2e-7,
            &format!("Node_Attribute 07 vs 08, node {i}"),
        );
    }
    // README table: T (-2, 2, -2), R (0, 1, 0, 0), S 1.2 on node 1.
    let expected = DMat4::from(DAffine3::from_scale_rotation_translation(
        glam::DVec3::splat(1.2),
        glam::DQuat::from_xyzw(0.0, 1.0, 0.0, 0.0),
        glam::DVec3::new(-2.0, 2.0, -2.0),
    ))
    .to_cols_array();
    assert_close(
        &expected,
        &a[1].unwrap(),
        1e-7,
        "Node_Attribute_07 node 1 world",
    );
}

#[test]
fn node_attribute_models_match_their_readme_table() {
    // (model, translation, rotation xyzw, scale) of node 1, from README.md.
    type Row = (usize, [f64; 3], [f64; 4], [f64; 3]);
    let table: &[Row] = &[
        (0, [0.0; 3], [0.0, 0.0, 0.0, 1.0], [1.0; 3]),
        (1, [-2.0, 2.0, -2.0], [0.0, 0.0, 0.0, 1.0], [1.0; 3]),
        (2, [-2.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [1.0; 3]),
        (3, [0.0, 2.0, 0.0], [0.0, 0.0, 0.0, 1.0], [1.0; 3]),
        (4, [0.0, 0.0, -2.0], [0.0, 0.0, 0.0, 1.0], [1.0; 3]),
        (5, [0.0; 3], [0.0, 1.0, 0.0, 0.0], [1.0; 3]),
        (6, [0.0; 3], [0.0, 0.0, 0.0, 1.0], [1.2; 3]),
    ];
    for &(m, t, r, s) in table {
        let path = format!("scenes/gltf/asset-generator/Node_Attribute/Node_Attribute_{m:02}.gltf");
        let w = worlds_by_node(&load(&path).unwrap());
        let local = DAffine3::from_scale_rotation_translation(
            s.into(),
            glam::DQuat::from_array(r),
            t.into(),
        );
        // Node 0 is at the origin, node 2 inherits node 1.
        assert_close(
            &DMat4::from(local).to_cols_array(),
            &w[1].unwrap(),
            1e-7,
            &format!("{path} node 1"),
        );
    }
}

#[test]
fn negative_scale_models_keep_the_sign_of_the_determinant() {
    // Node 1's determinant sign per model 00–12, from the README table.
    let negative = [
        false, true, false, true, true, false, true, true, false, true, true, false, true,
    ];
    for (m, &neg) in negative.iter().enumerate() {
        let path = format!(
            "scenes/gltf/asset-generator/Node_NegativeScale/Node_NegativeScale_{m:02}.gltf"
        );
        let s = load(&path).unwrap();
        let f = flat::flatten(&s);
        let w = cpu::propagate_f64(&f.parent, &f.local);
        let slot = f.source.iter().position(|src| src.node == 1).unwrap();
        let det = w[slot].matrix3.determinant();
        assert_eq!(det < 0.0, neg, "{path}: node 1 world determinant {det}");
        assert!(
            (det.abs() - 1.0).abs() < 1e-6,
            "{path}: |det| = {}",
            det.abs()
        );
    }
    let s = load("scenes/gltf/khronos/NegativeScaleTest/glTF/NegativeScaleTest.gltf").unwrap();
    let f = flat::flatten(&s);
    let w = cpu::propagate_f64(&f.parent, &f.local);
    let negatives = w.iter().filter(|m| m.matrix3.determinant() < 0.0).count();
    assert!(negatives > 0, "NegativeScaleTest has mirrored nodes");
    let glb =
        load("scenes/gltf/khronos/NegativeScaleTest/glTF-Binary/NegativeScaleTest.glb").unwrap();
    assert_eq!(worlds_by_node(&s), worlds_by_node(&glb));
}

#[test]
fn multiple_scenes_selects_the_default_or_the_asked_one() {
    let path = repo("scenes/gltf/khronos/MultipleScenes/glTF/MultipleScenes.gltf");
    let default = scene::load(&path, &LoadOptions::default()).unwrap();
    assert_eq!(
        default.scene_index,
        Some((1, 2)),
        "the file's default scene is 1"
    );
    assert_eq!(default.roots, vec![1]);
    let zero = scene::load(
        &path,
        &LoadOptions {
            scene: Some(0),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(zero.roots, vec![0]);
    let e = scene::load(
        &path,
        &LoadOptions {
            scene: Some(2),
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("MultipleScenes.gltf")
            && e.contains("--scene 2 is out of range")
            && e.contains("2 scenes"),
        "{e}"
    );
}

#[test]
fn rigged_figure_and_box_animated_rest_pose() {
    let s = load("scenes/gltf/khronos/RiggedFigure/glTF/RiggedFigure.gltf").unwrap();
    let f = flat::flatten(&s);
    assert_eq!(f.len(), s.nodes.len(), "every node is in the scene");
    assert!(f.levels() >= 8, "RiggedFigure depth {}", f.levels());
    let b = load("scenes/gltf/khronos/BoxAnimated/glTF/BoxAnimated.gltf").unwrap();
    assert_eq!(b.clips.len(), 1);
    assert_eq!(
        flat::flatten(&b).levels(),
        3,
        "BoxAnimated is three levels deep"
    );
    let glb = load("scenes/gltf/khronos/BoxAnimated/glTF-Binary/BoxAnimated.glb").unwrap();
    assert_eq!(worlds_by_node(&b), worlds_by_node(&glb));
}

/// Every file of the glTF-Validator subset loads or fails cleanly; the ones
/// listed here must fail, with the problem named.
#[test]
fn validator_suite_never_panics_and_names_each_problem() {
    let must_fail: &[(&str, &str)] = &[
        ("node/node_loop.gltf", "cycle"),
        ("node/node_loop_scene.gltf", "own child"),
        ("node/node_parent_override.gltf", "two parents"),
        (
            "node/unresolved_child_node.gltf",
            "nodes[0].children[0]: Index out of bounds",
        ),
        (
            "node/unresolved_mesh.gltf",
            "nodes[0].mesh: Index out of bounds",
        ),
        ("node/infinite_transform.gltf", "number out of range"),
        ("node/matrix_indecomposable.gltf", "last row"),
        ("scene/non_root_node.gltf", "scene root but also a child"),
        ("scene/unresolved_node.gltf", "scenes[0].nodes[0]"),
        (
            "scene/unresolved_default_scene.gltf",
            "scene: Index out of bounds",
        ),
        ("glb/empty_file.glb", "EOF"),
        ("glb/invalid_version.glb", "version 0"),
        ("glb/zero_length.glb", "header says the file is 0 bytes"),
        ("glb/length_mismatch.glb", "header says"),
        ("glb/truncated_chunk_header.glb", "truncated"),
        ("glb/chunk_too_big.glb", "do not fit"),
        ("json/invalid_syntax.gltf", "invalid glTF"),
        ("mesh/unresolved_positions.gltf", "malformed glTF"),
    ];
    let must_load = [
        "node/valid.gltf",
        "mesh/valid.gltf",
        "glb/valid.glb",
        "scene/valid.gltf",
        "node/rotation_non_unit.gltf",
    ];
    let dir = repo("tests/data/validator");
    let mut seen = 0;
    for sub in ["node", "scene", "glb", "json", "buffer", "mesh"] {
        for entry in std::fs::read_dir(dir.join(sub)).unwrap() {
            let path = entry.unwrap().path();
            let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
            if ext != "gltf" && ext != "glb" {
                continue;
            }
            seen += 1;
            let name = format!("{sub}/{}", path.file_name().unwrap().to_string_lossy());
            let result = std::panic::catch_unwind(|| {
                scene::load(&path, &LoadOptions::default()).map(|s| flat::flatten(&s).len())
            });
            let result = result.unwrap_or_else(|_| panic!("{name}: panicked"));
            if let Some((_, needle)) = must_fail.iter().find(|(f, _)| *f == name) {
                let msg = result
                    .as_ref()
                    .err()
                    .unwrap_or_else(|| panic!("{name} must fail"))
                    .to_string();
                assert!(
                    msg.contains(&name) && msg.contains(needle),
                    "{name}: message lacks the file or {needle:?}: {msg}"
                );
            }
            if must_load.contains(&name.as_str()) {
                result.unwrap_or_else(|e| panic!("{name} must load: {e}"));
            }
        }
    }
    assert!(seen > 100, "only {seen} validator files found");
    let s = scene::load(
        &dir.join("node/rotation_non_unit.gltf"),
        &LoadOptions::default(),
    )
    .unwrap();
    assert!(
        s.warnings.iter().any(|w| w.contains("normalised")),
        "{:?}",
        s.warnings
    );
}

/// A buffer URI naming a device is read for its `byteLength` and no
/// further (`gltf::import_buffers` read `/dev/zero` until memory ran out).
#[cfg(target_os = "linux")]
#[test]
fn a_buffer_uri_naming_a_device_is_read_for_its_byte_length() {
    let text = r#"{"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}], "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
            "min": [0, 0, 0], "max": [0, 0, 0]}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "buffers": [{"uri": "/dev/zero", "byteLength": 36}]}"#;
    let path = write_temp("dev_zero.gltf", text.as_bytes());
    let s = scene::load(&path, &LoadOptions::default()).unwrap();
    let p = &s.meshes[0].primitives[0];
    assert_eq!(p.positions, vec![[0.0f32; 3]; 3], "{:?}", s.warnings);
}

fn write_temp(name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("orrery-gltf-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn our_own_bad_inputs() {
    let gltf = |nodes: &str, scenes: &str| {
        format!(
            r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{scenes}], "nodes": [{nodes}]}}"#
        )
    };
    let cases: &[(&str, String, &[&str])] = &[
        (
            "cycle.gltf",
            gltf(
                r#"{"name": "a", "children": [1]}, {"name": "b", "children": [0]}"#,
                r#"{"nodes": []}"#,
            ),
            &["cycle", "\"a\"", "\"b\""],
        ),
        (
            "two_parents.gltf",
            gltf(
                r#"{"children": [2]}, {"children": [2]}, {"name": "kid"}"#,
                r#"{"nodes": [0, 1]}"#,
            ),
            &["node 2 \"kid\"", "two parents"],
        ),
        (
            "out_of_range.gltf",
            gltf(r#"{"children": [5]}"#, r#"{"nodes": [0]}"#),
            &["nodes[0].children[0]"],
        ),
        (
            "zero_quat.gltf",
            gltf(
                r#"{"name": "z", "rotation": [0, 0, 0, 0]}"#,
                r#"{"nodes": [0]}"#,
            ),
            &["node 0 \"z\"", "zero length"],
        ),
        (
            "huge.gltf",
            gltf(
                r#"{"name": "h", "translation": [1e39, 0, 0]}"#,
                r#"{"nodes": [0]}"#,
            ),
            &["node 0 \"h\"", "not finite"],
        ),
        (
            "nan_matrix.gltf",
            gltf(
                r#"{"name": "m", "matrix": [1e39,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}"#,
                r#"{"nodes": [0]}"#,
            ),
            &["node 0 \"m\"", "non-finite"],
        ),
        (
            "not_json.gltf",
            "this is not json".into(),
            &["invalid glTF"],
        ),
    ];
    for (name, text, needles) in cases {
        let p = write_temp(name, text.as_bytes());
        let msg = scene::load(&p, &LoadOptions::default())
            .err()
            .unwrap_or_else(|| panic!("{name} must fail"))
            .to_string();
        assert!(msg.contains(name), "{name}: {msg}");
        for n in *needles {
            assert!(msg.contains(n), "{name}: message lacks {n:?}: {msg}");
        }
    }
    let missing = scene::load(&repo("no/such/file.glb"), &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        missing.contains("no/such/file.glb") && missing.contains("cannot read"),
        "{missing}"
    );
    let unknown = write_temp("scene.obj", b"v 0 0 0");
    let msg = scene::load(&unknown, &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("unknown scene format"), "{msg}");
}

#[test]
fn every_truncation_of_a_glb_fails_cleanly() {
    let bytes = std::fs::read(repo(
        "scenes/gltf/khronos/BoxAnimated/glTF-Binary/BoxAnimated.glb",
    ))
    .unwrap();
    let step = (bytes.len() / 97).max(1);
    for len in (0..bytes.len())
        .step_by(step)
        .chain([1, 11, 12, 13, 19, 20, 21, bytes.len() - 1])
    {
        let p = write_temp("truncated.glb", &bytes[..len]);
        let r = std::panic::catch_unwind(|| scene::load(&p, &LoadOptions::default()).map(|_| ()));
        let r = r.unwrap_or_else(|_| panic!("truncated to {len} bytes: panicked"));
        let msg = r
            .err()
            .unwrap_or_else(|| panic!("truncated to {len} of {} bytes: loaded", bytes.len()))
            .to_string();
        assert!(msg.contains("truncated.glb"), "{msg}");
    }
}

//! Skinning on the CPU (`orrery::skin`): glTF skins loaded and checked,
//! linear and dual-quaternion blending in f64 and f32, the candy-wrapper
//! twist, the skinned node's own transform ignored, `dump --vertices`, and
//! every bad skin named with exit status 2.

mod common;

use std::{f64::consts::PI, process::Command};

use glam::{DAffine3, DQuat, DVec3};
use orrery::{
    anim::Wrap,
    cpu, flat,
    mesh::{Mesh, Primitive},
    scene::{self, LoadOptions, Local, Node, Scene, Skin},
    skin::{self, Skinning},
};

fn load(path: &str) -> Scene {
    scene::load(&common::repo(path), &LoadOptions::default()).expect("load")
}

const SIMPLE_SKIN: &str = "scenes/gltf/khronos/SimpleSkin/glTF/SimpleSkin.gltf";
const FOX: &str = "scenes/gltf/khronos/Fox/glTF-Binary/Fox.glb";

/// Positions of every drawn primitive in f64 at rest (no clip) or at `t`
/// of clip 0.
fn positions(s: &Scene, t: Option<f64>, mode: Skinning) -> Vec<Vec<DVec3>> {
    let f = flat::flatten(s);
    let locals = match t {
        Some(t) => {
            let (b, _) = orrery::bind::Binding::new(s, &f, 0, Some(Wrap::Loop)).expect("bind");
            b.locals_f64(&s.clips, &f, t)
        }
        None => f.local.clone(),
    };
    let worlds = cpu::propagate_f64(&f.parent, &locals);
    skin::drawn_primitives(s, &f)
        .expect("joint slots")
        .iter()
        .map(|d| skin::positions_f64(s, d, &worlds, mode))
        .collect()
}

#[test]
fn a_skin_at_its_bind_pose_leaves_the_vertices_where_they_are() {
    let s = load(SIMPLE_SKIN);
    assert_eq!(s.skins.len(), 1);
    assert_eq!(s.skins[0].joints, [1, 2]);
    let bind = &s.meshes[0].primitives[0].positions;
    for mode in [Skinning::Linear, Skinning::DualQuaternion] {
        let got = &positions(&s, None, mode)[0];
        assert_eq!(got.len(), bind.len());
        for (v, (g, b)) in got.iter().zip(bind).enumerate() {
            let b = DVec3::new(b[0] as f64, b[1] as f64, b[2] as f64);
            assert!(
                g.distance(b) < 1e-6,
                "{mode:?} vertex {v}: expected {b}, actual {g}"
            );
        }
    }
}

#[test]
fn the_skinned_nodes_own_transform_does_not_move_its_mesh() {
    let mut s = load(SIMPLE_SKIN);
    let t = Some(1.0);
    let before = positions(&s, t, Skinning::Linear);
    // Node 0 holds the skinned mesh; give it a parent with a transform.
    let parent = s.nodes.len() as u32;
    let mut p = Node::new(Some("parent".into()), Local::IDENTITY);
    p.local = Local::Trs {
        translation: DVec3::new(3.0, -2.0, 1.0),
        rotation: DQuat::from_rotation_z(0.7),
        scale: DVec3::splat(2.0),
    };
    p.children = vec![0];
    s.nodes.push(p);
    s.roots = vec![parent, 1];
    s.nodes[0].local = Local::Trs {
        translation: DVec3::new(0.0, 5.0, 0.0),
        rotation: DQuat::IDENTITY,
        scale: DVec3::ONE,
    };
    let after = positions(&s, t, Skinning::Linear);
    for (v, (a, b)) in after[0].iter().zip(&before[0]).enumerate() {
        assert!(
            a.distance(*b) < 1e-12,
            "vertex {v}: expected {b}, actual {a}"
        );
    }
}

/// A cylinder of radius 1 along +Y from 0 to 2, two joints at y = 0 and
/// y = 1; the lower half follows joint 0, the upper half joint 1, the ring
/// at y = 1 both at one half each. Joint 1 is turned by `twist` about +Y.
fn twisted_cylinder(twist: f64) -> Scene {
    let (rings, around) = (9, 16);
    let (mut positions, mut joints, mut weights) = (vec![], vec![], vec![]);
    for r in 0..rings {
        let y = 2.0 * r as f32 / (rings - 1) as f32;
        let w1 = ((y - 0.5) / 1.0).clamp(0.0, 1.0);
        for a in 0..around {
            let phi = 2.0 * std::f32::consts::PI * a as f32 / around as f32;
            positions.push([phi.cos(), y, phi.sin()]);
            joints.push([0, 1, 0, 0, 0, 0, 0, 0]);
            weights.push([1.0 - w1, w1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        }
    }
    let mesh = Mesh {
        name: Some("cylinder".into()),
        primitives: vec![Primitive {
            indices: (0..positions.len() as u32).collect(),
            positions,
            joints,
            weights,
            ..Default::default()
        }],
        solid: None,
    };
    let mut skinned = Node::new(Some("skinned".into()), Local::IDENTITY);
    skinned.mesh = Some(0);
    skinned.skin = Some(0);
    let mut root = Node::new(Some("joint0".into()), Local::IDENTITY);
    root.children = vec![2];
    let mut upper = Node::new(Some("joint1".into()), Local::IDENTITY);
    upper.local = Local::Trs {
        translation: DVec3::Y,
        rotation: DQuat::from_rotation_y(twist),
        scale: DVec3::ONE,
    };
    let mut s = common::scene(vec![skinned, root, upper], vec![0, 1]);
    s.meshes = vec![mesh];
    s.skins = vec![Skin {
        name: None,
        joints: vec![1, 2],
        // Joint 1 binds at y = 1.
        inverse_bind: vec![DAffine3::IDENTITY, DAffine3::from_translation(-DVec3::Y)],
        skeleton: None,
    }];
    s
}

fn radius_at_the_twist(s: &Scene, mode: Skinning) -> f64 {
    let p = &positions(s, None, mode)[0];
    // Ring 4 is y = 1, weights one half each.
    let ring = &p[4 * 16..5 * 16];
    ring.iter()
        .map(|v| v.x.hypot(v.z))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn dual_quaternions_keep_a_twisted_cylinders_radius_where_linear_blending_collapses_it() {
    let s = twisted_cylinder(PI * 0.9);
    let linear = radius_at_the_twist(&s, Skinning::Linear);
    let dq = radius_at_the_twist(&s, Skinning::DualQuaternion);
    // Linear: the average of two unit vectors 162° apart, cos 81° = 0.156
    // (the ring itself is f32).
    assert!(
        (linear - (0.45 * PI).cos()).abs() < 1e-6,
        "linear radius at the twist: expected {}, actual {linear}",
        (0.45 * PI).cos()
    );
    assert!(
        (dq - 1.0).abs() < 1e-6,
        "dual-quaternion radius at the twist: expected 1, actual {dq}"
    );
}

#[test]
fn both_blends_agree_where_every_influence_has_the_same_transform() {
    // No twist and joint 1 translated with joint 0's frame: both palettes
    // are the identity.
    let s = twisted_cylinder(0.0);
    let (l, d) = (
        positions(&s, None, Skinning::Linear),
        positions(&s, None, Skinning::DualQuaternion),
    );
    for (v, (a, b)) in l[0].iter().zip(&d[0]).enumerate() {
        assert!(
            a.distance(*b) < 1e-12,
            "vertex {v}: linear {a}, dual quaternion {b}"
        );
    }
    // A whole skeleton moved rigidly and scaled: every vertex is M·v in both.
    let mut s = twisted_cylinder(0.4);
    s.nodes[1].local = Local::Trs {
        translation: DVec3::new(1.0, 2.0, 3.0),
        rotation: DQuat::from_rotation_x(1.1),
        scale: DVec3::splat(1.5),
    };
    s.meshes[0].primitives[0]
        .weights
        .iter_mut()
        .for_each(|w| *w = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let (l, d) = (
        positions(&s, None, Skinning::Linear),
        positions(&s, None, Skinning::DualQuaternion),
    );
    for (v, (a, b)) in l[0].iter().zip(&d[0]).enumerate() {
        assert!(
            a.distance(*b) < 1e-9,
            "vertex {v}: linear {a}, dual quaternion {b}"
        );
    }
}

#[test]
fn f32_skinning_follows_f64_on_every_fox_clip() {
    let s = load(FOX);
    let f = flat::flatten(&s);
    let drawn = skin::drawn_primitives(&s, &f).unwrap();
    assert!(drawn.iter().all(|d| d.skin.is_some()));
    let rest = cpu::locals_f32(&f.local);
    for clip in 0..s.clips.len() {
        let (b, _) = orrery::bind::Binding::new(&s, &f, clip, Some(Wrap::Loop)).unwrap();
        for t in [0.0, 0.37, 1.1, 2.9] {
            let w64 = cpu::propagate_f64(&f.parent, &b.locals_f64(&s.clips, &f, t));
            let w32 = cpu::propagate_f32(&f.parent, &b.locals_f32(&rest, t as f32));
            for mode in [Skinning::Linear, Skinning::DualQuaternion] {
                for d in &drawn {
                    let p64 = skin::positions_f64(&s, d, &w64, mode);
                    let p32 = skin::positions_f32(&s, d, &w32, mode);
                    let (lo, hi) = p64
                        .iter()
                        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), v| {
                            (lo.min(*v), hi.max(*v))
                        });
                    let extent = (hi - lo).length();
                    let worst = p64
                        .iter()
                        .zip(&p32)
                        .map(|(a, b)| a.distance(b.as_dvec3()))
                        .fold(0.0, f64::max);
                    // A sanity bound (f32 carries ~7 digits), not the
                    // derived tolerance `validate` will use.
                    assert!(
                        worst <= 1e-4 * extent,
                        "clip {clip} t {t} {mode:?}: f32 is {worst} from f64 (extent {extent})"
                    );
                }
            }
        }
    }
}

fn orrery(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_orrery"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run orrery")
}

#[test]
fn dump_vertices_writes_every_primitive_in_its_vertex_order() {
    let o = orrery(&["dump", SIMPLE_SKIN, "--vertices", "--backend", "f64"]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(doc["backend"], "f64");
    let meshes = doc["meshes"].as_array().unwrap();
    assert_eq!(meshes.len(), 1);
    let m = &meshes[0];
    // The fields in the documented order.
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.lines().nth(1).is_some_and(|l| l.starts_with(
            r#"{"node":0,"placement":null,"primitive":0,"skinned":true,"positions":["#
        )),
        "first mesh row: {}",
        text.lines().nth(1).unwrap_or("")
    );
    let s = load(SIMPLE_SKIN);
    let expected = &positions(&s, Some(0.0), Skinning::Linear)[0];
    let got: Vec<f64> = m["positions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(got.len(), 3 * expected.len());
    for (v, e) in expected.iter().enumerate() {
        let g = DVec3::new(got[3 * v], got[3 * v + 1], got[3 * v + 2]);
        assert!(
            g.distance(*e) < 1e-12,
            "vertex {v}: expected {e}, actual {g}"
        );
    }
    // Instanced: each placement's vertices, numbered.
    let o = orrery(&[
        "--instances",
        "3",
        "dump",
        SIMPLE_SKIN,
        "--vertices",
        "--backend",
        "cpu",
        "--format",
        "csv",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = String::from_utf8_lossy(&o.stdout);
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("node,placement,primitive,skinned,vertex,x,y,z")
    );
    assert_eq!(lines.count(), 3 * 10, "3 placements × 10 vertices");
}

#[test]
fn bad_skins_exit_2_naming_the_file_and_the_problem() {
    let cases = [
        (
            "joint_out_of_range.gltf",
            "joint index 1 is out of range: skin 0 has 1 joints",
        ),
        (
            "joint_not_in_scene.gltf",
            "joint node 3 \"stray\" is not a node of the scene",
        ),
        (
            "inverse_bind_count.gltf",
            "inverseBindMatrices has 2 matrices for 3 joints",
        ),
        ("negative_weight.gltf", "WEIGHTS_0 component 0 is -0.5"),
        (
            "no_joints_or_weights.gltf",
            "is skinned (skin 0) but mesh 0 primitive 0 has no JOINTS_0/WEIGHTS_0",
        ),
    ];
    for (file, needle) in cases {
        let path = format!("tests/data/skins/{file}");
        for cmd in ["info", "dump"] {
            let o = orrery(&[cmd, &path]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{cmd} {file}: {err}");
            assert!(!err.contains("panicked"), "{cmd} {file} panicked: {err}");
            assert!(
                err.contains(file) && err.contains(needle),
                "{cmd} {file}: stderr lacks {needle:?}:\n{err}"
            );
            assert!(o.stdout.is_empty(), "{cmd} {file}: nothing on stdout");
        }
    }
}

/// `orrery --validation [--instances N] validate FILE --json …` passes,
/// with its skinned vertices checked on the GPU and the CPU.
fn validate_skinned(file: &str, extra: &[&str], instances: Option<&str>) -> serde_json::Value {
    let mut args = vec!["--validation"];
    if let Some(n) = instances {
        args.extend(["--instances", n]);
    }
    args.extend(["validate", file, "--json"]);
    args.extend(extra);
    let o = orrery(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{args:?}: {err}\n{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(err.contains("validation: 0 errors"), "{args:?}: {err}");
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let v = doc["vertices"]
        .as_array()
        .expect("a vertex report for a skinned scene");
    assert_eq!(
        (&v[0]["backend"], &v[1]["backend"]),
        (&"cpu-f32".into(), &"gpu".into())
    );
    for r in v {
        assert_eq!(r["pass"], true, "{args:?}: {r}");
        let ratio = r["worst_ratio"].as_f64().expect("finite");
        assert!(
            ratio <= 1.0,
            "{args:?}: {} vertices at {ratio} of tolerance",
            r["backend"]
        );
        assert!(r["skinned_primitives"].as_u64().unwrap() >= 1);
    }
    doc
}

#[test]
fn gpu_skinning_matches_f64_on_the_skinned_samples() {
    if common::gpu_skipped("gpu skinning") {
        return;
    }
    for file in [
        SIMPLE_SKIN,
        "scenes/gltf/khronos/RiggedSimple/glTF/RiggedSimple.gltf",
        "scenes/gltf/khronos/RiggedFigure/glTF/RiggedFigure.gltf",
    ] {
        validate_skinned(file, &["--frames", "0..20", "--fps", "7"], None);
    }
    for clip in ["Survey", "Walk", "Run"] {
        validate_skinned(
            FOX,
            &["--animation", clip, "--frames", "0..6", "--fps", "5"],
            None,
        );
    }
    // 100 foxes, each at its own clock: 100 palettes, one vertex record.
    let doc = validate_skinned(FOX, &["--time", "1.7"], Some("100"));
    assert_eq!(doc["vertices"][1]["vertices"], 100 * 1728);
    assert_eq!(doc["vertices"][1]["skinning"], "linear");
}

#[test]
fn gpu_dual_quaternion_skinning_matches_f64_within_its_derived_tolerance() {
    if common::gpu_skipped("gpu dual-quaternion skinning") {
        return;
    }
    let dq = ["--skinning", "dual-quaternion"];
    for file in [
        SIMPLE_SKIN,
        "scenes/gltf/khronos/RiggedSimple/glTF/RiggedSimple.gltf",
        "scenes/gltf/khronos/RiggedFigure/glTF/RiggedFigure.gltf",
    ] {
        let doc = validate_skinned(
            file,
            &[&dq[..], &["--frames", "0..20", "--fps", "7"]].concat(),
            None,
        );
        assert_eq!(doc["vertices"][1]["skinning"], "dual-quaternion");
    }
    for clip in ["Survey", "Walk", "Run"] {
        validate_skinned(
            FOX,
            &[
                &dq[..],
                &["--animation", clip, "--frames", "0..6", "--fps", "5"],
            ]
            .concat(),
            None,
        );
    }
    // The bound is finite and not vacuous: a ten-thousandth of it fails.
    let o = orrery(&[
        "--skinning",
        "dual-quaternion",
        "validate",
        FOX,
        "--time",
        "0.4",
        "--tolerance-scale",
        "1e-4",
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(out.contains("gpu vertices: FAIL"), "{out}");
}

#[test]
fn dump_vertices_from_the_gpu_follows_the_cpu() {
    if common::gpu_skipped("gpu dump --vertices") {
        return;
    }
    let read = |backend: &str, mode: &str| -> Vec<f64> {
        let o = orrery(&[
            "--instances",
            "2",
            "--skinning",
            mode,
            "dump",
            FOX,
            "--vertices",
            "--backend",
            backend,
            "--time",
            "1.3",
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(doc["backend"], backend);
        doc["meshes"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|m| {
                m["positions"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
            })
            .collect()
    };
    for mode in ["linear", "dual-quaternion"] {
        let (gpu, cpu) = (read("gpu", mode), read("cpu", mode));
        assert_eq!(gpu.len(), 2 * 3 * 1728);
        let worst = gpu
            .iter()
            .zip(&cpu)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        // The Fox is ~170 units tall: a few f32 ulps of that.
        assert!(
            worst < 1e-3,
            "{mode}: GPU and CPU f32 vertices differ by {worst}"
        );
    }
}

#[test]
fn gpu_dual_quaternions_keep_the_twisted_cylinders_radius() {
    common::with_gpu("gpu dual quaternions", |ctx| {
        for (twist, same) in [(PI * 0.9, false), (0.0, true)] {
            let s = twisted_cylinder(twist);
            let f = flat::flatten(&s);
            let drawn = skin::drawn_primitives(&s, &f).unwrap();
            let rest = cpu::locals_f32(&f.local);
            let worlds = cpu::propagate_f64(&f.parent, &f.local);
            for mode in [Skinning::Linear, Skinning::DualQuaternion] {
                let gpu = orrery::gpu::skin::vertices_once(ctx, &s, &f, &rest, None, &drawn, mode)
                    .unwrap();
                let truth = skin::positions_f64(&s, &drawn[0], &worlds, mode);
                for (v, (g, t)) in gpu[0].iter().zip(&truth).enumerate() {
                    assert!(
                        g.as_dvec3().distance(*t) < 1e-5,
                        "twist {twist} {mode:?} vertex {v}: expected {t}, GPU {g}"
                    );
                }
                let ring = &gpu[0][4 * 16..5 * 16];
                let r = ring
                    .iter()
                    .map(|v| v.x.hypot(v.z))
                    .fold(f32::INFINITY, f32::min);
                let want = match (mode, same) {
                    (Skinning::DualQuaternion, _) | (_, true) => 1.0,
                    (Skinning::Linear, false) => (0.45 * PI).cos() as f32,
                };
                assert!(
                    (r - want).abs() < 1e-5,
                    "twist {twist} {mode:?}: radius {r}, expected {want}"
                );
            }
        }
    });
}

#[test]
fn bench_measures_the_skinning_stages() {
    common::with_gpu("bench skinned", |ctx| {
        let m = orrery::bench::measure(
            ctx,
            None,
            orrery::bench::Shape::Skinned,
            300,
            2,
            (64, 64),
            false,
        )
        .expect("bench the skinned shape")
        .0;
        for stage in orrery::bench::SKIN_STAGES {
            let s = m
                .iter()
                .find(|x| x.stage == stage)
                .unwrap_or_else(|| panic!("{stage} measured"));
            let (item, ns) = s.per_item.expect("a per-item figure");
            assert!(ns > 0.0 && ns.is_finite(), "{stage}: {ns} ns/{item}");
            assert_eq!(
                item,
                if stage == "gpu_skin_palette" {
                    "joint"
                } else {
                    "vertex"
                }
            );
        }
        // ~300 nodes: eleven foxes, each 26 nodes under a holder and a grid
        // cell, and the grid's root.
        assert_eq!(m[0].nodes, 11 * 28 + 1, "nodes of eleven placed foxes");
    });
}

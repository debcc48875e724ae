//! Skinning on the CPU (`orrery::skin`): glTF skins loaded and checked,
//! linear and dual-quaternion blending in f64 and f32, the candy-wrapper
//! twist, the skinned node's own transform ignored, `dump --vertices`, and
//! every bad skin named with exit status 2.

mod common;

use std::f64::consts::PI;

use glam::{DAffine3, DQuat, DVec3};
use orrery::{
    anim::Wrap,
    cpu, flat,
    mesh::{Mesh, Primitive},
    scene::{Local, Node, Scene, Skin},
    skin::{self, Skinning},
};

use common::load;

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
        weights: vec![],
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
    common::orrery_output(args, false)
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
    assert!(common::validated(&err), "{args:?}: {err}");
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
                let gpu = orrery::gpu::skin::vertices_once(
                    ctx,
                    &s,
                    &f,
                    &rest,
                    None,
                    (&drawn, &Default::default()),
                    mode,
                )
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
            &orrery::bench::Options {
                frames: 2,
                draw_size: (64, 64),
                ..Default::default()
            },
        )
        .expect("bench the skinned shape")
        .0;
        for stage in orrery::bench::SKIN_STAGES {
            if stage.starts_with("gpu_morph") {
                // The morph shape's own (tests/morph.rs).
                assert!(m.iter().all(|x| x.stage != stage), "{stage} on foxes");
                continue;
            }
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

/// A skinned node whose mesh has one vertex per `(joints, weights)` list,
/// each at `v`; joint `k` is a root at the origin turned by `rotations[k]`
/// (inverse binds the identity, so each palette is that rotation).
fn influence_scene(rotations: &[DQuat], v: [f32; 3], lists: &[([u32; 8], [f32; 8])]) -> Scene {
    let n = rotations.len() as u32;
    let mut skinned = Node::new(Some("skinned".into()), Local::IDENTITY);
    skinned.mesh = Some(0);
    skinned.skin = Some(0);
    let mut nodes = vec![skinned];
    for (k, r) in rotations.iter().enumerate() {
        nodes.push(Node::new(
            Some(format!("joint{k}")),
            common::trs(DVec3::ZERO, *r, DVec3::ONE),
        ));
    }
    let mut s = common::scene(nodes, (0..=n).collect());
    s.meshes = vec![Mesh {
        name: Some("points".into()),
        primitives: vec![Primitive {
            indices: (0..lists.len() as u32).collect(),
            positions: vec![v; lists.len()],
            joints: lists.iter().map(|l| l.0).collect(),
            weights: lists.iter().map(|l| l.1).collect(),
            ..Default::default()
        }],
        solid: None,
        weights: vec![],
    }];
    s.skins = vec![Skin {
        name: None,
        joints: (1..=n).collect(),
        inverse_bind: vec![DAffine3::IDENTITY; n as usize],
        skeleton: None,
    }];
    s
}

/// Every vertex of `s` in f64, f32 and (unless GPU tests are skipped) from
/// the GPU's compute mirror of the drawn blend, in `mode`.
fn three_backends(s: &Scene, mode: Skinning) -> Vec<(&'static str, Vec<DVec3>)> {
    let f = flat::flatten(s);
    let drawn = skin::drawn_primitives(s, &f).unwrap();
    let w64 = cpu::propagate_f64(&f.parent, &f.local);
    let rest = cpu::locals_f32(&f.local);
    let w32 = cpu::propagate_f32(&f.parent, &rest);
    let mut out = vec![
        ("f64", skin::positions_f64(s, &drawn[0], &w64, mode)),
        (
            "cpu-f32",
            skin::positions_f32(s, &drawn[0], &w32, mode)
                .iter()
                .map(|v| v.as_dvec3())
                .collect(),
        ),
    ];
    if let Some(g) = common::with_gpu("skinning rules", |ctx| {
        orrery::gpu::skin::vertices_once(
            ctx,
            s,
            &f,
            &rest,
            None,
            (&drawn, &Default::default()),
            mode,
        )
        .unwrap()
    }) {
        out.push(("gpu", g[0].iter().map(|v| v.as_dvec3()).collect()));
    }
    out
}

/// Dual quaternions flip every influence into the hemisphere of the
/// heaviest one, so the blend does not depend on the order the influences
/// are listed in, and f64, f32 and the GPU agree: here the first-listed
/// influence (−89° about z) is in the other hemisphere from the third
/// (170°), while the heaviest (the identity) shares one with both, so a
/// pivot on the first influence would flip the third for one order and not
/// for another. A near-antipodal pair (179° and −179° about z, quaternions
/// nearly opposite) blends to the rotation between them.
#[test]
fn dual_quaternions_pivot_on_the_heaviest_influence_in_every_backend() {
    let rot = |deg: f64| DQuat::from_rotation_z(deg.to_radians());
    let (q0, q1, q2) = (rot(-89.0), rot(0.0), rot(170.0));
    assert!(q0.dot(q2) < 0.0 && q0.dot(q1) > 0.0 && q1.dot(q2) > 0.0);
    let list = |j: [u32; 3], w: [f32; 3]| {
        (
            [j[0], j[1], j[2], 0, 0, 0, 0, 0],
            [w[0], w[1], w[2], 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    };
    let v = [1.0f32, 0.5, 0.25];
    let s = influence_scene(
        &[q0, q1, q2],
        v,
        &[
            list([0, 1, 2], [0.2, 0.5, 0.3]),
            list([1, 2, 0], [0.5, 0.3, 0.2]),
            list([2, 0, 1], [0.3, 0.2, 0.5]),
        ],
    );
    // By hand: no influence is flipped against the identity (weights as
    // the file stores them, in f32).
    let w = |x: f32| x as f64;
    let b = (q0 * w(0.2) + q1 * w(0.5) + q2 * w(0.3)).normalize();
    let want = b * DVec3::new(1.0, 0.5, 0.25);
    for (backend, got) in three_backends(&s, Skinning::DualQuaternion) {
        let tol = if backend == "f64" { 1e-12 } else { 2e-6 };
        for (i, g) in got.iter().enumerate() {
            assert!(
                g.distance(want) < tol,
                "{backend}, influence order {i}: expected {want}, actual {g} (off by {:.3e})",
                g.distance(want)
            );
        }
    }
    // The near-antipodal pair: 0.4 of 179°, 0.6 of −179° (the pivot).
    let (a, c) = (rot(179.0), rot(-179.0));
    assert!(a.dot(c) < -0.999);
    let s = influence_scene(
        &[a, c],
        [1.0, 0.0, 0.0],
        &[
            list([0, 1, 0], [0.4, 0.6, 0.0]),
            list([1, 0, 0], [0.6, 0.4, 0.0]),
        ],
    );
    let want = (c * w(0.6) - a * w(0.4)).normalize() * DVec3::X;
    assert!((want.x + 1.0).abs() < 1e-4, "{want}");
    for (backend, got) in three_backends(&s, Skinning::DualQuaternion) {
        let tol = if backend == "f64" { 1e-12 } else { 2e-6 };
        for (i, g) in got.iter().enumerate() {
            assert!(
                g.distance(want) < tol,
                "{backend}, antipodal pair order {i}: expected {want}, actual {g}"
            );
        }
    }
}

/// Both blends divide the weights by their sum, whatever it is: weights
/// summing to 0.9995 (within the loader's 2⁻¹⁰ warning threshold) or to 1.5
/// on two influences of the same transform give `M·v` in linear and
/// dual-quaternion blending alike, in f64, f32 and on the GPU; linear
/// blending no longer scales the vertex by the sum.
#[test]
fn both_blends_divide_the_weights_by_their_sum() {
    let r = DQuat::from_rotation_y(0.3) * DQuat::from_rotation_x(-0.7);
    let v = [0.5f32, 1.5, -0.25];
    let w = |a: f32, b: f32| {
        (
            [0, 1, 0, 0, 0, 0, 0, 0],
            [a, b, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    };
    let s = influence_scene(&[r, r], v, &[w(0.4995, 0.5), w(0.75, 0.75), w(0.5, 0.5)]);
    let want = r * DVec3::new(0.5, 1.5, -0.25);
    for mode in [Skinning::Linear, Skinning::DualQuaternion] {
        for (backend, got) in three_backends(&s, mode) {
            let tol = if backend == "f64" { 1e-12 } else { 2e-6 };
            for (i, g) in got.iter().enumerate() {
                assert!(
                    g.distance(want) < tol,
                    "{mode:?} {backend}, weights {:?}: expected {want}, actual {g} (off by {:.3e})",
                    s.meshes[0].primitives[0].weights[i],
                    g.distance(want)
                );
            }
        }
    }
}

/// The fitted camera frames where the joints put a skinned mesh, not its
/// node's own world: every skinned vertex (f64, linear blending) lies in
/// `headless::scene_bounds` and inside the view `fit_view` makes of it, on
/// a skeleton carried 20 units away from its skinned node (as in
/// RecursiveSkeletons, whose stalks stand far from the nodes that hold
/// their meshes), and on the skinned samples at several times.
#[test]
fn the_fitted_camera_holds_every_skinned_vertex() {
    let mut far = twisted_cylinder(PI * 0.6);
    far.nodes[1].local = common::trs(
        DVec3::new(20.0, 3.0, -4.0),
        DQuat::from_rotation_z(0.7),
        DVec3::ONE,
    );
    let mut cases: Vec<(String, Scene, Option<f64>)> = vec![("far skeleton".into(), far, None)];
    for (file, times) in [
        (FOX, &[0.3, 1.1, 2.0][..]),
        (SIMPLE_SKIN, &[1.0, 3.0][..]),
        (
            "scenes/gltf/khronos/RiggedFigure/glTF/RiggedFigure.gltf",
            &[0.5][..],
        ),
    ] {
        for &t in times {
            cases.push((format!("{file} at {t}"), load(file), Some(t)));
        }
    }
    for (what, s, t) in cases {
        let f = flat::flatten(&s);
        let locals = match t {
            Some(t) => {
                let (b, _) = orrery::bind::Binding::new(&s, &f, 0, Some(Wrap::Loop)).expect("bind");
                b.locals_f64(&s.clips, &f, t)
            }
            None => f.local.clone(),
        };
        let worlds = cpu::propagate_f64(&f.parent, &locals);
        let (lo, hi) = orrery::headless::scene_bounds(&s, &f, &worlds).expect("bounds");
        let mut camera = orrery::camera::Camera::new();
        let aspect = 16.0 / 9.0;
        camera.fit_view(lo, hi, aspect);
        let clip = camera.projection(aspect) * camera.view();
        let slack = 1e-9 * (hi - lo).length();
        for d in skin::drawn_primitives(&s, &f).unwrap() {
            for (i, v) in skin::positions_f64(&s, &d, &worlds, Skinning::Linear)
                .iter()
                .enumerate()
            {
                assert!(
                    v.cmpge(lo - slack).all() && v.cmple(hi + slack).all(),
                    "{what}: node {} vertex {i} at {v} is outside the scene bounds {lo}..{hi}",
                    d.node
                );
                let p = clip * v.extend(1.0);
                let ndc = p.truncate() / p.w;
                assert!(
                    p.w > 0.0 && ndc.x.abs() <= 1.0 && ndc.y.abs() <= 1.0,
                    "{what}: node {} vertex {i} at {v} is outside the fitted view (NDC {ndc})",
                    d.node
                );
            }
        }
    }
}

/// `validate --vertex-placements N` checks the vertices of at most N
/// placements, evenly spaced, and says so (the 100,000-fox crowd samples
/// itself so when reading every vertex back would pass 1 GiB); the worlds
/// of every slot are still checked.
#[test]
fn validate_samples_the_placements_whose_vertices_it_checks() {
    if common::gpu_skipped("vertex sampling") {
        return;
    }
    let (code, out, err) =
        common::orrery(&["validate", "scenes/foxes.ron", "--vertex-placements", "40"]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(
        err.contains(
            "vertices: checking one placement in 26 (38 of 1000 with meshes; --vertex-placements)"
        ),
        "{err}"
    );
    let drawn: usize = out
        .lines()
        .find_map(|l| l.strip_prefix("vertices (linear skinning): "))
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("a vertex report:\n{out}"));
    assert_eq!(drawn, 38, "drawn primitives checked:\n{out}");
    assert!(out.contains("gpu vertices: PASS"), "{out}");
    assert!(
        out.contains("gpu: PASS"),
        "every slot's world still checked:\n{out}"
    );
}

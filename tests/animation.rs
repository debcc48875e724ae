//! Animation sampling against glTF oracles (InterpolationTest, the
//! asset-generator Animation_Node models, BoxAnimated, Fox), RON clips, time
//! mapping, bad animation input, and GPU vs CPU over 100 frames of a 10,000-
//! placement animated DAG crowd.
#![allow(
    clippy::needless_range_loop,
    reason = "index loops over matrix rows and columns read best"
)]

mod common;

use common::{Animated, check_animated, repo, with_gpu};
use glam::{DAffine3, DQuat, DVec3, DVec4};
use orrery::{
    anim::{Interpolation, Path, TimeMap, Wrap, wrap_time},
    cpu, flat,
    gpu::propagate,
    scene::{self, LoadOptions, Scene},
};

use common::load;

/// The glTF specification's sampler, written independently of orrery's:
/// glam's slerp for LINEAR rotations, the Hermite basis for CUBICSPLINE.
fn spec_sample(times: &[f64], out: &[DVec4], interp: &str, rotation: bool, t: f64) -> DVec4 {
    let n = times.len();
    let value = |k: usize| {
        if interp == "CUBICSPLINE" {
            out[3 * k + 1]
        } else {
            out[k]
        }
    };
    if t <= times[0] {
        return value(0);
    }
    if t >= times[n - 1] {
        return value(n - 1);
    }
    let k = (0..n - 1)
        .find(|&k| t >= times[k] && t < times[k + 1])
        .unwrap();
    let h = times[k + 1] - times[k];
    let u = (t - times[k]) / h;
    match interp {
        "STEP" => value(k),
        "LINEAR" if rotation => {
            let q = |v: DVec4| DQuat::from_xyzw(v.x, v.y, v.z, v.w);
            let r = q(value(k)).slerp(q(value(k + 1)), u);
            DVec4::new(r.x, r.y, r.z, r.w)
        }
        "LINEAR" => value(k).lerp(value(k + 1), u),
        _ => {
            let (u2, u3) = (u * u, u * u * u);
            let p = value(k) * (2.0 * u3 - 3.0 * u2 + 1.0)
                + out[3 * k + 2] * h * (u3 - 2.0 * u2 + u)
                + value(k + 1) * (-2.0 * u3 + 3.0 * u2)
                + out[3 * (k + 1)] * h * (u3 - u2);
            if rotation { p.normalize() } else { p }
        }
    }
}

/// Raw keys of every channel of a glTF file, read with the `gltf` crate.
/// (target node, path, interpolation, key times, values) of one channel.
type RawChannel = (usize, String, String, Vec<f64>, Vec<DVec4>);

fn raw_channels(path: &str) -> Vec<Vec<RawChannel>> {
    let g = gltf::Gltf::open(repo(path)).unwrap();
    let base = repo(path).parent().unwrap().to_path_buf();
    let buffers = gltf::import_buffers(&g.document, Some(&base), g.blob.clone()).unwrap();
    let doc = g.document;
    doc.animations()
        .map(|a| {
            a.channels()
                .filter_map(|c| {
                    let r = c.reader(|b| Some(&buffers[b.index()]));
                    let times: Vec<f64> = r.read_inputs()?.map(f64::from).collect();
                    let (path, vals): (&str, Vec<DVec4>) = match r.read_outputs()? {
                        gltf::animation::util::ReadOutputs::Translations(v) => (
                            "translation",
                            v.map(|x| DVec4::new(x[0] as f64, x[1] as f64, x[2] as f64, 0.0))
                                .collect(),
                        ),
                        gltf::animation::util::ReadOutputs::Scales(v) => (
                            "scale",
                            v.map(|x| DVec4::new(x[0] as f64, x[1] as f64, x[2] as f64, 0.0))
                                .collect(),
                        ),
                        gltf::animation::util::ReadOutputs::Rotations(v) => (
                            "rotation",
                            v.into_f32()
                                .map(|x| DVec4::from_array(x.map(f64::from)))
                                .collect(),
                        ),
                        _ => return None,
                    };
                    let interp = format!("{:?}", c.sampler().interpolation()).to_uppercase();
                    // Rotation keys are unit quaternions (the spec requires it;
                    // f32 files are off by an ulp): normalise the key values.
                    let mut vals = vals;
                    if path == "rotation" {
                        let per = if interp == "CUBICSPLINE" { 3 } else { 1 };
                        for k in 0..times.len() {
                            let i = if per == 3 { 3 * k + 1 } else { k };
                            vals[i] = vals[i].normalize();
                        }
                    }
                    Some((
                        c.target().node().index(),
                        path.to_string(),
                        interp,
                        times,
                        vals,
                    ))
                })
                .collect()
        })
        .collect()
}

/// Times worth checking: each key, midpoints, quarter points, before the
/// first key and after the last.
fn probe_times(times: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0, times[0], times[times.len() - 1] + 0.25];
    for w in times.windows(2) {
        out.extend([
            w[0],
            0.25 * w[0] + 0.75 * w[1],
            0.5 * (w[0] + w[1]),
            0.75 * w[0] + 0.25 * w[1],
        ]);
    }
    out.push(*times.last().unwrap());
    out
}

fn local_of(scene: &Scene, node: usize, path: &str, v: DVec4) -> DAffine3 {
    let orrery::scene::Local::Trs {
        translation,
        rotation,
        scale,
    } = scene.nodes[node].local
    else {
        panic!("node {node} is a matrix node")
    };
    let (mut t, mut r, mut s) = (translation, rotation, scale);
    match path {
        "translation" => t = v.truncate(),
        "rotation" => r = DQuat::from_vec4(v),
        _ => s = v.truncate(),
    }
    DAffine3::from_scale_rotation_translation(s, r, t)
}

#[track_caller]
fn assert_affine_close(expected: &DAffine3, actual: &DAffine3, tol: f64, what: &str) {
    let (e, a) = (
        glam::DMat4::from(*expected).to_cols_array(),
        glam::DMat4::from(*actual).to_cols_array(),
    );
    common::assert_close(&e, &a, tol, what);
}

/// Every animation of a glTF file, at every probe time: orrery's f64
/// sampler, its f32 CPU path and the GPU give the specification's value.
fn check_against_spec(ctx: &orrery::gpu::Context, path: &str, gpu_tol: f64) {
    let scene = load(path);
    let raw = raw_channels(path);
    assert_eq!(raw.len(), scene.clips.len(), "{path}: animation count");
    for (ai, channels) in raw.iter().enumerate() {
        let a = Animated::new(&scene, ai, Wrap::Clamp);
        let rest = cpu::locals_f32(&a.flat.local);
        for (node, cpath, interp, times, vals) in channels {
            let slot = a
                .flat
                .source
                .iter()
                .position(|s| s.node as usize == *node)
                .expect("the target is in the scene");
            let is_root = a.flat.parent[slot] == orrery::flat::ROOT;
            for t in probe_times(times) {
                let want = spec_sample(times, vals, interp, cpath == "rotation", t);
                let expected = local_of(&scene, *node, cpath, want);
                let what =
                    format!("{path} animation {ai} ({interp} {cpath}) node {node} at t = {t}");
                let locals = a.binding.locals_f64(&a.scene.clips, &a.flat, t);
                assert_affine_close(
                    &expected,
                    &locals[slot],
                    1e-9,
                    &format!("{what}: f64 sampler"),
                );
                let l32 = a.binding.locals_f32(&rest, t as f32)[slot].to_daffine();
                assert_affine_close(&expected, &l32, gpu_tol, &format!("{what}: f32 sampler"));
                if is_root {
                    let run = propagate::propagate_once(
                        ctx,
                        &a.flat.parent,
                        &a.flat.level_offsets,
                        &rest,
                        Some((&a.binding, t as f32)),
                    )
                    .unwrap();
                    assert_affine_close(
                        &expected,
                        &run.worlds[slot].to_daffine(),
                        gpu_tol,
                        &format!("{what}: GPU"),
                    );
                }
            }
        }
    }
}

#[test]
fn interpolation_test_all_nine_animations_match_the_specification() {
    with_gpu("InterpolationTest", |ctx| {
        let s = load("scenes/gltf/khronos/InterpolationTest/glTF/InterpolationTest.gltf");
        let kinds: Vec<String> = s
            .clips
            .iter()
            .map(|c| {
                format!(
                    "{} {:?}",
                    c.channels[0].interpolation.name(),
                    c.channels[0].path
                )
            })
            .collect();
        assert_eq!(s.clips.len(), 9, "{kinds:?}");
        for want in ["STEP", "LINEAR", "CUBICSPLINE"] {
            for p in ["Translation", "Rotation", "Scale"] {
                assert!(
                    kinds.contains(&format!("{want} {p}")),
                    "InterpolationTest has {want} {p}: {kinds:?}"
                );
            }
        }
        check_against_spec(
            ctx,
            "scenes/gltf/khronos/InterpolationTest/glTF/InterpolationTest.gltf",
            2e-5,
        );
    });
}

#[test]
fn animation_node_models_match_their_readme_and_the_specification() {
    // README table: model → (target, interpolation).
    let table = [
        (Path::Translation, Interpolation::Linear),
        (Path::Rotation, Interpolation::Linear),
        (Path::Scale, Interpolation::Linear),
        (Path::Translation, Interpolation::Step),
        (Path::Translation, Interpolation::CubicSpline),
        (Path::Rotation, Interpolation::CubicSpline),
    ];
    with_gpu("Animation_Node", |ctx| {
        for (m, (path, interp)) in table.iter().enumerate() {
            let file =
                format!("scenes/gltf/asset-generator/Animation_Node/Animation_Node_{m:02}.gltf");
            let s = load(&file);
            assert_eq!(s.clips.len(), 1, "{file}");
            let c = &s.clips[0].channels[0];
            assert_eq!(
                (c.path, c.interpolation),
                (*path, *interp),
                "{file}: README says {path:?} {interp:?}"
            );
            check_against_spec(ctx, &file, 2e-5);
        }
    });
}

#[test]
fn box_animated_and_fox_clips_on_the_gpu_within_tolerance() {
    with_gpu("BoxAnimated+Fox", |ctx| {
        let b = load("scenes/gltf/khronos/BoxAnimated/glTF/BoxAnimated.gltf");
        check_against_spec(
            ctx,
            "scenes/gltf/khronos/BoxAnimated/glTF/BoxAnimated.gltf",
            2e-5,
        );
        let times: Vec<f64> = (0..48).map(|f| f as f64 / 12.0).collect();
        check_animated(ctx, &Animated::new(&b, 0, Wrap::Loop), &times);
        let fox = load("scenes/gltf/khronos/Fox/glTF-Binary/Fox.glb");
        let names: Vec<&str> = fox
            .clips
            .iter()
            .map(|c| c.name.as_deref().unwrap())
            .collect();
        assert_eq!(names, ["Survey", "Walk", "Run"]);
        for clip in 0..3 {
            let a = Animated::new(&fox, clip, Wrap::Loop);
            let mut nodes: Vec<u32> = fox.clips[clip].channels.iter().map(|c| c.node).collect();
            nodes.sort();
            nodes.dedup();
            assert_eq!(
                a.binding.slots.len(),
                nodes.len(),
                "Fox {}: one animated slot per animated joint",
                names[clip]
            );
            let times: Vec<f64> = (0..40).map(|f| f as f64 / 30.0 * 1.7).collect();
            let worst = check_animated(ctx, &a, &times);
            eprintln!("Fox {}: worst error {:.3} of tolerance", names[clip], worst);
        }
        // Key values are reproduced exactly (up to f32) at key times, for one Fox joint.
        let c = &fox.clips[1].channels[0];
        let a = Animated::new(&fox, 1, Wrap::Clamp);
        let slot = a.flat.source.iter().position(|s| s.node == c.node).unwrap();
        for k in [0, c.times.len() / 2, c.times.len() - 1] {
            let l = a.binding.locals_f64(&a.scene.clips, &a.flat, c.times[k])[slot];
            let q = DQuat::from_mat3(&glam::DMat3::from_cols(
                l.matrix3.col(0).normalize(),
                l.matrix3.col(1).normalize(),
                l.matrix3.col(2).normalize(),
            ));
            let want = c.values[k];
            assert!(
                orrery::anim::spline::rotation_angle(DVec4::from_array(q.to_array()), want) < 1e-6,
                "Fox Walk key {k}"
            );
        }
    });
}

#[test]
fn animated_example_scenes_over_many_frames() {
    with_gpu("examples animated", |ctx| {
        for name in ["solar_system", "robot_arm", "dag_demo"] {
            let s = scene::builtin::load(name).unwrap();
            assert_eq!(s.clips.len(), 1, "builtin:{name} has a clip");
            let a = Animated::new(&s, 0, s.clips[0].wrap);
            let times: Vec<f64> = (0..60).map(|f| f as f64 * 0.37).collect();
            check_animated(ctx, &a, &times);
        }
    });
}

#[test]
fn animated_dag_crowd_of_10000_placements_over_100_frames() {
    with_gpu("crowd 10k", |ctx| {
        let s = common::animated_crowd(100, 100, 3);
        let a = Animated::new(&s, 0, Wrap::Loop);
        assert_eq!(a.flat.placements, 10_000);
        let rest = cpu::locals_f32(&a.flat.local);
        let p = orrery::gpu::Propagator::new(ctx, &a.flat.parent, &a.flat.level_offsets, &rest)
            .unwrap();
        let anim = orrery::gpu::animate::Animator::new(ctx, &a.binding, p.locals_buffer()).unwrap();
        let mut worst = (0.0f64, 0usize, 0.0f64);
        for frame in 0..100 {
            let t = frame as f64 / 30.0;
            let (_, gpu) = p.run_checked_frame(ctx, Some((&anim, t as f32))).unwrap();
            let (locals, reference) = a.reference(t);
            let bounds = a.bounds(t, &locals, &reference);
            // Entry-wise against the derived bound (cheap enough for every frame).
            for (i, (g, b)) in gpu.iter().zip(&bounds).enumerate() {
                let r = &reference[i];
                let m = r.matrix3;
                for row in 0..3 {
                    for col in 0..4 {
                        let want = if col < 3 {
                            m.col(col)[row]
                        } else {
                            r.translation[row]
                        };
                        let ratio = (g.rows[row][col] as f64 - want).abs() / b[row][col];
                        if ratio > worst.0 {
                            worst = (ratio, i, t);
                        }
                    }
                }
            }
            if frame % 25 == 0 {
                let cpu32 = a.cpu_f32(t);
                let rep = orrery::compare::compare(
                    "cpu",
                    &a.flat.level_offsets,
                    &reference,
                    &bounds,
                    &cpu32,
                    1.0,
                );
                assert!(
                    rep.pass,
                    "CPU f32 at frame {frame}: worst {:.3} at slot {:?}",
                    rep.worst_ratio, rep.worst_slot
                );
            }
        }
        anim.destroy(ctx);
        p.destroy(ctx);
        eprintln!(
            "crowd: {} slots, worst GPU entry error {:.3} of its bound (slot {}, t = {:.3} s)",
            a.flat.len(),
            worst.0,
            worst.1,
            worst.2
        );
        assert!(
            worst.0 <= 1.0,
            "GPU entry error {:.3} of its bound at slot {} ({}), t = {} s",
            worst.0,
            worst.1,
            a.flat.path(&s, worst.1),
            worst.2
        );
    });
}

#[test]
fn wrap_modes_and_time_maps() {
    assert_eq!(wrap_time(2.5, 2.0, Wrap::Loop), 0.5);
    assert_eq!(wrap_time(-0.5, 2.0, Wrap::Loop), 1.5);
    assert_eq!(wrap_time(2.5, 2.0, Wrap::Clamp), 2.0);
    assert_eq!(wrap_time(-1.0, 2.0, Wrap::Clamp), 0.0);
    assert_eq!(wrap_time(2.5, 2.0, Wrap::PingPong), 1.5);
    assert_eq!(wrap_time(4.5, 2.0, Wrap::PingPong), 0.5);
    assert_eq!(wrap_time(-0.5, 2.0, Wrap::PingPong), 0.5);
    assert_eq!(
        wrap_time(7.0, 0.0, Wrap::Loop),
        0.0,
        "a zero-length clip stays at 0"
    );
    for (t, d, w) in [
        (2.5f64, 2.0f64, Wrap::Loop),
        (2.5, 2.0, Wrap::PingPong),
        (-0.5, 2.0, Wrap::Loop),
        (9.0, 2.0, Wrap::Clamp),
    ] {
        let f = orrery::bind::wrap_f32(t as f32, d as f32, w) as f64;
        assert!(
            (f - wrap_time(t, d, w)).abs() < 1e-6,
            "{w:?} f32 {f} vs f64 {}",
            wrap_time(t, d, w)
        );
    }
    // An inner placement's map applies after its outer one's.
    let outer = TimeMap {
        offset: 1.0,
        speed: 2.0,
    };
    let inner = TimeMap {
        offset: 0.5,
        speed: 3.0,
    };
    let both = inner.after(&outer);
    for t in [0.0, 1.0, 2.5] {
        assert_eq!(both.apply(t), inner.apply(outer.apply(t)));
    }
}

#[test]
fn placements_play_a_shared_clip_at_their_own_times() {
    let s = scene::ron::load_ron_str(
        "t.ron",
        r#"(
            clips: [(name: "slide", wrap: Clamp, channels: [
                (node: "p", translation: Linear([(0, (0, 0, 0)), (10, (10, 0, 0))])),
            ])],
            nodes: [
                (name: "root", children: ["a", "b"]),
                (name: "a", instance: "p"),
                (name: "b", instance: "p", time_offset: 2, speed: 0.5),
                (name: "p"),
            ],
        )"#,
    )
    .unwrap();
    let f = flat::flatten(&s);
    let (b, _) = orrery::bind::Binding::new(&s, &f, 0, Some(Wrap::Clamp)).unwrap();
    assert_eq!(b.slots.len(), 2, "two placements of one animated node");
    assert_eq!(b.times.len(), 2, "the clip's keys are stored once");
    let locals = b.locals_f64(&s.clips, &f, 4.0);
    let x = |path: &str| {
        let slot = (0..f.len()).find(|&i| f.path(&s, i) == path).unwrap();
        locals[slot].translation.x
    };
    assert_eq!(x("root/a/p"), 4.0);
    assert_eq!(x("root/b/p"), 2.0 + 0.5 * 4.0);
}

#[test]
fn ron_clip_errors_name_the_clip_node_and_problem() {
    let cases: &[(&str, &[&str])] = &[
        (
            r#"(clips: [(name: "c", channels: [(node: "a", translation: Linear([(1, (0,0,0)), (1, (1,0,0))]))])], nodes: [(name: "a")])"#,
            &["node 0 \"a\"", "clip 0 \"c\"", "increase strictly"],
        ),
        (
            r#"(clips: [(channels: [(node: "zz", translation: Linear([(0, (0,0,0))]))])], nodes: [(name: "a")])"#,
            &["clip 0", "no node is named \"zz\""],
        ),
        (
            r#"(clips: [(channels: [(node: "a", rotation: Fitted([(0, Quat((0,0,0,0))), (1, Quat((0,0,0,1)))]))])], nodes: [(name: "a")])"#,
            &["node 0 \"a\"", "zero"],
        ),
        (
            r#"(clips: [(channels: [(node: "m", scale: Step([(0, (1,1,1))]))])], nodes: [(name: "m", matrix: (1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1))])"#,
            &["node 0 \"m\"", "matrix"],
        ),
        (
            r#"(clips: [(channels: [(node: "a", translation: Linear([(0, (0, NaN, 0))]))])], nodes: [(name: "a")])"#,
            &["node 0 \"a\"", "not finite"],
        ),
        (
            r#"(clips: [(channels: [(node: "a", translation: Linear([]))])], nodes: [(name: "a")])"#,
            &["no keys"],
        ),
    ];
    for (text, needles) in cases {
        let msg = scene::ron::load_ron_str("t.ron", text)
            .err()
            .unwrap_or_else(|| panic!("must fail: {text}"))
            .to_string();
        for n in *needles {
            assert!(msg.contains(n), "message lacks {n:?}: {msg}");
        }
    }
}

/// glTF animation input that is wrong in each way the issue lists.
#[test]
fn bad_gltf_animations_fail_cleanly() {
    let dir = std::env::temp_dir().join(format!("orrery-anim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Two keys (times 0, 1), LINEAR translation values (6 floats), a second
    // input with decreasing times (1, 0).
    let floats: [f32; 10] = [0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 1.0, 0.0];
    let bytes: Vec<u8> = floats.iter().flat_map(|f| f.to_le_bytes()).collect();
    std::fs::write(dir.join("a.bin"), &bytes).unwrap();
    let doc = |channel: &str, sampler: &str| {
        format!(
            r#"{{"asset": {{"version": "2.0"}}, "scenes": [{{"nodes": [0]}}], "nodes": [{{"name": "n"}}],
            "buffers": [{{"uri": "a.bin", "byteLength": 40}}],
            "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": 8}}, {{"buffer": 0, "byteOffset": 8, "byteLength": 24}}, {{"buffer": 0, "byteOffset": 32, "byteLength": 8}}],
            "accessors": [
                {{"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]}},
                {{"bufferView": 1, "componentType": 5126, "count": 2, "type": "VEC3"}},
                {{"bufferView": 2, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]}}],
            "animations": [{{"name": "bad", "channels": [{channel}], "samplers": [{sampler}]}}]}}"#
        )
    };
    let ok_sampler = r#"{"input": 0, "output": 1, "interpolation": "LINEAR"}"#;
    let cases: &[(&str, String, &[&str])] = &[
        (
            "good.gltf",
            doc(
                r#"{"sampler": 0, "target": {"node": 0, "path": "translation"}}"#,
                ok_sampler,
            ),
            &[],
        ),
        (
            "decreasing.gltf",
            doc(
                r#"{"sampler": 0, "target": {"node": 0, "path": "translation"}}"#,
                r#"{"input": 2, "output": 1}"#,
            ),
            &["animation 0 \"bad\", channel 0", "increase strictly"],
        ),
        (
            "cubic_count.gltf",
            doc(
                r#"{"sampler": 0, "target": {"node": 0, "path": "translation"}}"#,
                r#"{"input": 0, "output": 1, "interpolation": "CUBICSPLINE"}"#,
            ),
            &["CUBICSPLINE", "needs 6 values, found 2"],
        ),
        (
            "target_range.gltf",
            doc(
                r#"{"sampler": 0, "target": {"node": 7, "path": "translation"}}"#,
                ok_sampler,
            ),
            &["target node 7 is out of range"],
        ),
        (
            "unknown_path.gltf",
            doc(
                r#"{"sampler": 0, "target": {"node": 0, "path": "colour"}}"#,
                ok_sampler,
            ),
            &["unknown target path"],
        ),
        (
            "wrong_type.gltf",
            doc(
                r#"{"sampler": 0, "target": {"node": 0, "path": "rotation"}}"#,
                ok_sampler,
            ),
            &["cannot be read as Rotation"],
        ),
        (
            "no_target.gltf",
            doc(
                r#"{"sampler": 0, "target": {"path": "translation"}}"#,
                ok_sampler,
            ),
            &[],
        ),
    ];
    for (name, text, needles) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let r = std::panic::catch_unwind(|| scene::load(&p, &LoadOptions::default()));
        let r = r.unwrap_or_else(|_| panic!("{name}: panicked"));
        if needles.is_empty() {
            let s = r.unwrap_or_else(|e| panic!("{name} must load: {e}"));
            if *name == "no_target.gltf" {
                assert!(
                    s.clips[0].channels.is_empty()
                        && s.warnings
                            .iter()
                            .any(|w| w.contains("without a target node")),
                    "{:?}",
                    s.warnings
                );
            } else {
                assert_eq!(s.clips[0].channels.len(), 1);
            }
            continue;
        }
        let msg = r
            .err()
            .unwrap_or_else(|| panic!("{name} must fail"))
            .to_string();
        assert!(msg.contains(name), "{msg}");
        for n in *needles {
            assert!(msg.contains(n), "{name}: message lacks {n:?}: {msg}");
        }
    }
    // A missing .bin is named.
    std::fs::remove_file(dir.join("a.bin")).unwrap();
    let msg = scene::load(&dir.join("good.gltf"), &LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("good.gltf") && msg.contains("buffers"),
        "{msg}"
    );
}

#[test]
fn morph_weight_channels_are_read_as_weights() {
    let s = load("scenes/gltf/khronos/AnimatedMorphCube/glTF/AnimatedMorphCube.gltf");
    assert_eq!(s.clips.len(), 1);
    let c = &s.clips[0];
    assert!(c.channels.is_empty());
    assert_eq!(c.weights.len(), 1, "one weights channel");
    let w = &c.weights[0];
    assert_eq!((w.node, w.targets, w.times.len()), (0, 2, 127));
    assert!((c.duration - w.times[126]).abs() < 1e-12);
    assert!(
        !s.warnings.iter().any(|w| w.contains("morph")),
        "{:?}",
        s.warnings
    );
    // The rigid morphed node is skinned by its own world.
    assert_eq!(s.nodes[0].skin, Some(s.skins.len() as u32 - 1));
    assert_eq!(s.skins.last().unwrap().joints, vec![0]);
}

#[test]
fn animated_locals_differ_from_the_rest_pose() {
    let s = load("scenes/gltf/khronos/BoxAnimated/glTF/BoxAnimated.gltf");
    let a = Animated::new(&s, 0, Wrap::Loop);
    let (_, w0) = a.reference(0.0);
    let (_, w1) = a.reference(1.5);
    assert!(w0.iter().zip(&w1).any(|(x, y)| (x.translation - y.translation).length() > 1e-3 || x.matrix3 != y.matrix3), "BoxAnimated moves");
    let _ = DVec3::ZERO;
}

#[test]
fn normalised_short_rotation_outputs_are_converted() {
    let dir = std::env::temp_dir().join(format!("orrery-anim-i16-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut bytes: Vec<u8> = [0.0f32, 1.0].iter().flat_map(|f| f.to_le_bytes()).collect();
    // (0, 0, 0, 1) and (0, 0, 0.70710677, 0.70710677) as normalised SHORTs.
    for v in [0i16, 0, 0, 32767, 0, 0, 23170, 23170] {
        bytes.extend(v.to_le_bytes());
    }
    std::fs::write(dir.join("r.bin"), &bytes).unwrap();
    let text = r#"{"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"name": "n"}],
        "buffers": [{"uri": "r.bin", "byteLength": 24}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 8}, {"buffer": 0, "byteOffset": 8, "byteLength": 16}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]},
            {"bufferView": 1, "componentType": 5122, "normalized": true, "count": 2, "type": "VEC4"}],
        "animations": [{"channels": [{"sampler": 0, "target": {"node": 0, "path": "rotation"}}],
                        "samplers": [{"input": 0, "output": 1}]}]}"#;
    let p = dir.join("short.gltf");
    std::fs::write(&p, text).unwrap();
    let s = scene::load(&p, &LoadOptions::default()).unwrap();
    let c = &s.clips[0].channels[0];
    let want = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
    let got = c.key_value(1);
    assert!(
        orrery::anim::spline::rotation_angle(DVec4::from_array(want.to_array()), got) < 1e-4,
        "key 1: {got:?}"
    );
    assert!(
        (got.length() - 1.0).abs() < 1e-12,
        "key values are normalised"
    );
    // Halfway, slerp gives 45° about Z.
    let a = Animated::new(&s, 0, Wrap::Clamp);
    let l = a.binding.locals_f64(&a.scene.clips, &a.flat, 0.5)[0];
    let angle = l.matrix3.col(0).y.atan2(l.matrix3.col(0).x);
    assert!(
        (angle - std::f64::consts::FRAC_PI_4).abs() < 1e-4,
        "45° at t = 0.5, got {angle}"
    );
}

/// The batched CPU sampler (`Binding::sample_into`, several slots a time in
/// SIMD lanes, polynomial sines) gives every lane width this CPU has the
/// same bits, on one thread and on all, and each slot the one-slot f32
/// sampler's local (libm's sines) within a few ulp: every interpolation,
/// full and compressed keys, each wrap mode, at key times, between them,
/// before the clip and past its end; in scenes of one chunk of slots and
/// of several.
#[test]
fn batched_sampler_matches_the_one_slot_sampler() {
    use orrery::bench::{Shape, shape_scene};
    use orrery::bind::{Binding, Keys, Lanes};
    let scenes = [
        shape_scene(Shape::Crowd, 3000).unwrap(),
        // Past 2¹⁶ slots: five of the sampler's 16,384-slot chunks, each
        // a parallel task with its own runs of kinds.
        shape_scene(Shape::Crowd, 70_000).unwrap(),
        load("scenes/gltf/khronos/InterpolationTest/glTF/InterpolationTest.gltf"),
        load("scenes/gltf/khronos/Fox/glTF/Fox.gltf"),
        load("scenes/gltf/khronos/BoxAnimated/glTF/BoxAnimated.gltf"),
        load("scenes/robot_arm.ron"),
    ];
    let mut worst = 0.0f32;
    for s in &scenes {
        let f = flat::flatten(s);
        let rest = cpu::locals_f32(&f.local);
        for keys in [Keys::Full, Keys::Compressed] {
            for wrap in [None, Some(Wrap::Clamp), Some(Wrap::PingPong)] {
                let (b, _) = Binding::with_keys(s, &f, 0, wrap, keys).unwrap();
                let d = b.duration as f32;
                for t in [
                    0.0,
                    0.5,
                    1.0,
                    0.37,
                    d * 0.61,
                    d,
                    d * 1.3 + 0.1,
                    -0.7,
                    -d * 2.2,
                ] {
                    let mut first: Option<Vec<orrery::math::Affine32>> = None;
                    for lanes in Lanes::ALL.into_iter().filter(|l| l.available()) {
                        for parallel in [false, true] {
                            let mut l = rest.clone();
                            b.sample_into_with(&mut l, t, parallel, lanes);
                            match &first {
                                None => first = Some(l),
                                Some(f0) => assert!(
                                    *f0 == l,
                                    "{}: {lanes:?} (parallel {parallel}) differs from the first width at t = {t}",
                                    s.file.display()
                                ),
                            }
                        }
                    }
                    let got = first.unwrap();
                    for a in &b.slots {
                        let want = b.sample_slot_f32(a, t);
                        let g = &got[a.slot as usize];
                        for (r, (gr, wr)) in g.rows.iter().zip(&want.rows).enumerate() {
                            for c in 0..4 {
                                let e = (gr[c] - wr[c]).abs() / wr[c].abs().max(1.0);
                                worst = worst.max(e);
                                assert!(
                                    e <= 2e-6,
                                    "{} {keys:?} {wrap:?} t = {t}: slot {} row {r} col {c}: batched {} vs one-slot {}",
                                    s.file.display(),
                                    a.slot,
                                    gr[c],
                                    wr[c]
                                );
                            }
                        }
                    }
                }
            }
        }
    }
    eprintln!("batched against one-slot sampler: worst relative difference {worst:e}");
}

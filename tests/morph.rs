//! Morph targets through the commands: `dump --vertices` on the GPU, the
//! f32 CPU and f64 against a reference computed here from the `gltf`
//! crate's raw accessors (weights interpolated by this file's own code),
//! for the Khronos morph samples at several times of every clip; a
//! hand-written file for STEP and CUBICSPLINE weights, a sparse target,
//! node weights overriding the mesh's and one mesh morphed differently by
//! three nodes, checked against hand computation; `validate` with the
//! validation layer; and bad files exiting 2.

mod common;

use std::path::{Path, PathBuf};

use glam::{DMat4, DVec3};

/// Per drawn primitive (node, primitive), its world positions from
/// `orrery dump FILE --vertices --backend BACKEND ARGS`.
fn dump_vertices(file: &str, backend: &str, args: &[&str]) -> Vec<((u64, u64), Vec<DVec3>)> {
    let mut all = vec!["dump", file, "--vertices", "--backend", backend];
    all.extend_from_slice(args);
    let (code, out, err) = common::orrery(&all);
    assert_eq!(code, Some(0), "dump {file} {args:?}: {err}");
    let doc: serde_json::Value = serde_json::from_str(&out).expect("dump's JSON");
    doc["meshes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            let p: Vec<f64> = m["positions"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            (
                (
                    m["node"].as_u64().unwrap(),
                    m["primitive"].as_u64().unwrap(),
                ),
                p.chunks(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect(),
            )
        })
        .collect()
}

/// glTF's weights at `t` from raw keys, written out here: `values` holds
/// `per` × `targets` numbers a key (CUBICSPLINE: in-tangents, values,
/// out-tangents).
fn weights_at(
    times: &[f32],
    values: &[f32],
    interpolation: &str,
    targets: usize,
    t: f64,
) -> Vec<f64> {
    let per = if interpolation == "CUBICSPLINE" { 3 } else { 1 };
    let value = |k: usize, part: usize, i: usize| values[(k * per + part) * targets + i] as f64;
    let mid = per / 2;
    let n = times.len();
    let times: Vec<f64> = times.iter().map(|&x| x as f64).collect();
    (0..targets)
        .map(|i| {
            if t <= times[0] {
                return value(0, mid, i);
            }
            if t >= times[n - 1] {
                return value(n - 1, mid, i);
            }
            let k = (0..n - 1)
                .find(|&k| times[k] <= t && t < times[k + 1])
                .unwrap();
            let dt = times[k + 1] - times[k];
            let s = (t - times[k]) / dt;
            match interpolation {
                "STEP" => value(k, 0, i),
                "LINEAR" => value(k, 0, i) * (1.0 - s) + value(k + 1, 0, i) * s,
                _ => {
                    let (s2, s3) = (s * s, s * s * s);
                    (2.0 * s3 - 3.0 * s2 + 1.0) * value(k, 1, i)
                        + (s3 - 2.0 * s2 + s) * dt * value(k, 2, i)
                        + (-2.0 * s3 + 3.0 * s2) * value(k + 1, 1, i)
                        + (s3 - s2) * dt * value(k + 1, 0, i)
                }
            }
        })
        .collect()
}

/// Per node with a mesh (node order) and primitive, its morphed world
/// positions at `t` (looped by the clip's duration) of clip `clip`, from the
/// `dump --vertices` of `file` with `args` on the GPU, the f32 CPU and f64
/// gives `want` (sorted by primitive), each vertex within 2e-6 relative.
fn dumps_match(file: &str, args: &[&str], want: &[((u64, u64), Vec<DVec3>)], what: &str) {
    for backend in ["gpu", "cpu", "f64"] {
        let mut got = dump_vertices(file, backend, args);
        got.sort_by_key(|g| g.0);
        assert_eq!(got.len(), want.len(), "{what} {backend}: drawn primitives");
        for ((key, g), (wkey, w)) in got.iter().zip(want) {
            assert_eq!(key, wkey);
            for (i, (a, b)) in g.iter().zip(w).enumerate() {
                let d = a.distance(*b);
                assert!(
                    d <= 2e-6 * (1.0 + b.length()),
                    "{what} {backend} {key:?} vertex {i}: got {a}, expected {b} (off by {d:e})"
                );
            }
        }
    }
}

/// `gltf` crate's accessors alone.
fn reference(file: &Path, clip: Option<&str>, t: f64) -> Vec<((u64, u64), Vec<DVec3>)> {
    let (doc, buffers, _) = gltf::import(file).expect("the sample imports");
    let data = |b: gltf::Buffer| Some(&buffers[b.index()].0[..]);
    let mut parent = vec![None; doc.nodes().len()];
    for n in doc.nodes() {
        for c in n.children() {
            parent[c.index()] = Some(n.index());
        }
    }
    let world = |mut i: usize| {
        let mut m = DMat4::IDENTITY;
        loop {
            let n = doc.nodes().nth(i).unwrap();
            let local =
                DMat4::from_cols_array_2d(&n.transform().matrix().map(|c| c.map(f64::from)));
            m = local * m;
            match parent[i] {
                Some(p) => i = p,
                None => return m,
            }
        }
    };
    let anim = clip.map(|name| {
        doc.animations()
            .find(|a| a.name() == Some(name))
            .expect("the clip")
    });
    let duration = anim.as_ref().map_or(0.0, |a| {
        a.channels()
            .map(|c| {
                c.reader(data)
                    .read_inputs()
                    .unwrap()
                    .fold(0.0f64, |m, x| m.max(x as f64))
            })
            .fold(0.0, f64::max)
    });
    let t = if duration > 0.0 {
        t.rem_euclid(duration)
    } else {
        t
    };
    let mut out = Vec::new();
    for n in doc.nodes() {
        let Some(mesh) = n.mesh() else { continue };
        let k = mesh
            .primitives()
            .next()
            .map_or(0, |p| p.morph_targets().len());
        let mut w: Vec<f64> = n
            .weights()
            .or(mesh.weights())
            .map(|w| w.iter().map(|&x| x as f64).collect())
            .unwrap_or(vec![0.0; k]);
        if let Some(a) = &anim {
            for c in a
                .channels()
                .filter(|c| c.target().node().index() == n.index())
            {
                if c.target().property() != gltf::animation::Property::MorphTargetWeights {
                    continue;
                }
                let r = c.reader(data);
                let times: Vec<f32> = r.read_inputs().unwrap().collect();
                let values: Vec<f32> = match r.read_outputs().unwrap() {
                    gltf::animation::util::ReadOutputs::MorphTargetWeights(v) => {
                        v.into_f32().collect()
                    }
                    _ => unreachable!(),
                };
                let how = match c.sampler().interpolation() {
                    gltf::animation::Interpolation::Step => "STEP",
                    gltf::animation::Interpolation::Linear => "LINEAR",
                    gltf::animation::Interpolation::CubicSpline => "CUBICSPLINE",
                };
                w = weights_at(&times, &values, how, k, t);
            }
        }
        let m = world(n.index());
        for (pi, p) in mesh.primitives().enumerate() {
            let r = p.reader(data);
            let mut v: Vec<DVec3> = r
                .read_positions()
                .unwrap()
                .map(|x| DVec3::from_array(x.map(f64::from)))
                .collect();
            for (target, wk) in r.read_morph_targets().zip(&w) {
                if let Some(d) = target.0 {
                    for (v, d) in v.iter_mut().zip(d) {
                        *v += DVec3::from_array(d.map(f64::from)) * *wk;
                    }
                }
            }
            out.push((
                (n.index() as u64, pi as u64),
                v.iter().map(|&x| m.transform_point3(x)).collect(),
            ));
        }
    }
    out
}

/// Every backend's dump of `file` matches the reference within f32's
/// reach; returns the largest difference.
fn check(file: &Path, clip: Option<&str>, t: f64) -> f64 {
    let want = reference(file, clip, t);
    let time = t.to_string();
    let mut args = vec!["--time", time.as_str()];
    if let Some(c) = clip {
        args.extend(["--animation", c]);
    }
    let mut worst = 0.0f64;
    for backend in ["gpu", "cpu", "f64"] {
        let mut got = dump_vertices(file.to_str().unwrap(), backend, &args);
        got.sort_by_key(|g| g.0);
        assert_eq!(
            got.len(),
            want.len(),
            "{file:?} {backend}: drawn primitives"
        );
        for ((key, g), (wkey, w)) in got.iter().zip(&want) {
            assert_eq!(key, wkey, "{file:?} {backend}: (node, primitive)");
            assert_eq!(g.len(), w.len(), "{file:?} {backend} {key:?}: vertices");
            for (i, (a, b)) in g.iter().zip(w).enumerate() {
                let d = a.distance(*b);
                assert!(
                    d <= 2e-6 * (1.0 + b.length()),
                    "{file:?} clip {clip:?} t {t} {backend} (node, primitive) {key:?} vertex {i}: got {a}, expected {b} (off by {d:e})"
                );
                worst = worst.max(d);
            }
        }
    }
    worst
}

#[test]
fn the_khronos_morph_samples_move_as_authored_on_every_backend() {
    if common::gpu_skipped("morph samples") {
        return;
    }
    let samples: [(&str, &[&str], &[f64]); 4] = [
        (
            "AnimatedMorphCube/glTF/AnimatedMorphCube.gltf",
            &["Square"],
            &[0.0, 0.7, 1.9, 3.3, 5.0],
        ),
        (
            "MorphStressTest/glTF-Binary/MorphStressTest.glb",
            &["Individuals", "TheWave", "Pulse"],
            &[0.4, 1.1, 2.5, 6.3],
        ),
        (
            "AnimatedMorphSphere/glTF-Binary/AnimatedMorphSphere.glb",
            &["Globe"],
            &[0.3, 2.2, 5.9],
        ),
        (
            "MorphPrimitivesTest/glTF-Binary/MorphPrimitivesTest.glb",
            &[],
            &[0.0],
        ),
    ];
    for (file, clips, times) in samples {
        let path = common::repo(&format!("scenes/gltf/khronos/{file}"));
        let clips: Vec<Option<&str>> = if clips.is_empty() {
            vec![None]
        } else {
            clips.iter().map(|c| Some(*c)).collect()
        };
        for clip in clips {
            let mut worst = 0.0f64;
            for &t in times {
                worst = worst.max(check(&path, clip, t));
            }
            println!(
                "morph: {file} clip {clip:?}: GPU, CPU f32 and f64 within {worst:.2e} of the reference at {times:?} s"
            );
        }
    }
}

/// A triangle with two targets (target 0 dense: every vertex +X; target 1
/// sparse: one vertex moves +Z), mesh weights (0.25, 0), drawn by three
/// nodes: A with its own weights (0.5, 0.5), B by a CUBICSPLINE clip, C by a
/// STEP one. `extra` is spliced into the JSON's mesh (bad cases).
fn hand_written(dir: &Path, name: &str, mesh_extra: &str) -> PathBuf {
    let mut bin: Vec<u8> = Vec::new();
    let f = |bin: &mut Vec<u8>, v: &[f32]| bin.extend(v.iter().flat_map(|x| x.to_le_bytes()));
    f(&mut bin, &[0., 0., 0., 1., 0., 0., 0., 1., 0.]); // 0: positions
    f(&mut bin, &[1., 0., 0., 1., 0., 0., 1., 0., 0.]); // 36: target 0
    bin.extend(2u32.to_le_bytes()); // 72: sparse index
    f(&mut bin, &[0., 0., 1.]); // 76: sparse value
    f(&mut bin, &[0., 1., 2.]); // 88: times
    f(&mut bin, &[0., 0., 1., 0.5, 0., 1.]); // 100: STEP weights
    #[rustfmt::skip]
    f(&mut bin, &[
        0., 0., 0., 0., 1., 0., // key 0: a, v, b
        0., 2., 1., 1., 0., 0., // key 1
        0., 0., 0.5, 0., 0., 0., // key 2
    ]); // 124: CUBICSPLINE weights
    std::fs::write(dir.join(format!("{name}.bin")), &bin).unwrap();
    let json = format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 0,
  "scenes": [{{"nodes": [0, 1, 2]}}],
  "nodes": [
    {{"name": "A", "mesh": 0, "weights": [0.5, 0.5]}},
    {{"name": "B", "mesh": 0, "translation": [5, 0, 0]}},
    {{"name": "C", "mesh": 0, "translation": [10, 0, 0]}}
  ],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}},
      "targets": [{{"POSITION": 1}}, {{"POSITION": 2}}]}}], "weights": [0.25, 0.0]{mesh_extra}}}],
  "buffers": [{{"uri": "{name}.bin", "byteLength": {len}}}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 36}},
    {{"buffer": 0, "byteOffset": 36, "byteLength": 36}},
    {{"buffer": 0, "byteOffset": 72, "byteLength": 4}},
    {{"buffer": 0, "byteOffset": 76, "byteLength": 12}},
    {{"buffer": 0, "byteOffset": 88, "byteLength": 12}},
    {{"buffer": 0, "byteOffset": 100, "byteLength": 24}},
    {{"buffer": 0, "byteOffset": 124, "byteLength": 72}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}},
    {{"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3", "min": [1, 0, 0], "max": [1, 0, 0]}},
    {{"componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [0, 0, 1],
      "sparse": {{"count": 1, "indices": {{"bufferView": 2, "componentType": 5125}}, "values": {{"bufferView": 3}}}}}},
    {{"bufferView": 4, "componentType": 5126, "count": 3, "type": "SCALAR", "min": [0], "max": [2]}},
    {{"bufferView": 5, "componentType": 5126, "count": 6, "type": "SCALAR"}},
    {{"bufferView": 6, "componentType": 5126, "count": 18, "type": "SCALAR"}}
  ],
  "animations": [{{"name": "both",
    "channels": [{{"sampler": 0, "target": {{"node": 1, "path": "weights"}}}},
                 {{"sampler": 1, "target": {{"node": 2, "path": "weights"}}}}],
    "samplers": [{{"input": 3, "interpolation": "CUBICSPLINE", "output": 5}},
                 {{"input": 3, "interpolation": "STEP", "output": 4}}]}}]
}}"#,
        len = bin.len()
    );
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, json).unwrap();
    path
}

fn temp_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("orrery-morph-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn step_cubic_sparse_and_node_weights_match_hand_computation() {
    if common::gpu_skipped("hand-written morphs") {
        return;
    }
    let dir = temp_dir();
    let file = hand_written(&dir, "morphs", "");
    // (time, [A's weights, B's (cubic), C's (step)]), by hand: at s = ½ the
    // Hermite basis is (½, ⅛, ½, −⅛), at s = ¾ (5/32, 3/64, 27/32, −9/64);
    // the 2 s clip loops, so 2.5 s plays 0.5 s.
    let cases = [
        (0.5, [[0.5, 0.5], [0.625, 0.25], [0.0, 0.0]]),
        (1.5, [[0.5, 0.5], [0.75, 0.5], [1.0, 0.5]]),
        (1.75, [[0.5, 0.5], [0.578125, 0.15625], [1.0, 0.5]]),
        (2.5, [[0.5, 0.5], [0.625, 0.25], [0.0, 0.0]]),
    ];
    for (t, weights) in cases {
        let time = t.to_string();
        for backend in ["gpu", "cpu", "f64"] {
            let mut got = dump_vertices(
                file.to_str().unwrap(),
                backend,
                &["--time", &time, "--animation", "both"],
            );
            got.sort_by_key(|g| g.0);
            assert_eq!(got.len(), 3);
            for (node, (_, v)) in got.iter().enumerate() {
                let [w0, w1] = weights[node];
                let x = 5.0 * node as f64;
                let want = [
                    DVec3::new(x + w0, 0.0, 0.0),
                    DVec3::new(x + 1.0 + w0, 0.0, 0.0),
                    DVec3::new(x + w0, 1.0, w1),
                ];
                for (i, (a, b)) in v.iter().zip(want).enumerate() {
                    assert!(
                        a.distance(b) < 1e-6,
                        "t {t} {backend} node {node} vertex {i}: got {a}, by hand {b}"
                    );
                }
            }
        }
    }
    // Without the clip, B and C keep the mesh's weights (0.25, 0).
    let got = dump_vertices(file.to_str().unwrap(), "gpu", &["--animation", "none"]);
    assert!(
        got[1].1[2].distance(DVec3::new(5.25, 1.0, 0.0)) < 1e-6,
        "{:?}",
        got[1].1
    );
    // The validator checks every morphed vertex, with the layer on.
    let o = common::orrery_output(
        &[
            "validate",
            file.to_str().unwrap(),
            "--animation",
            "both",
            "--frames",
            "0..40",
            "--fps",
            "13",
        ],
        true,
    );
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(common::validated(&err), "{err}");
    assert!(out.contains("gpu vertices: PASS"), "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_morph_files_exit_2_naming_the_problem() {
    let dir = temp_dir().join("bad");
    std::fs::create_dir_all(&dir).unwrap();
    // 257 targets, every one the same accessor.
    let many = {
        let file = hand_written(&dir, "many", "");
        let text = std::fs::read_to_string(&file).unwrap();
        let targets = vec![r#"{"POSITION": 1}"#; 257].join(", ");
        let text = text.replace(
            r#""targets": [{"POSITION": 1}, {"POSITION": 2}]"#,
            &format!(r#""targets": [{targets}]"#),
        );
        let text = text
            .replace(r#", "weights": [0.25, 0.0]"#, "")
            .replace(r#""weights": [0.5, 0.5]"#, r#""extras": {}"#);
        // No clips: the mesh is what is refused.
        let text = format!("{}\n}}", &text[..text.find(",\n  \"animations\"").unwrap()]);
        std::fs::write(&file, text).unwrap();
        file
    };
    let (code, _, err) = common::orrery(&["info", many.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("mesh 0 primitive 0")
            && err.contains("257 morph targets")
            && err.contains("256"),
        "{err}"
    );
    let short = hand_written(&dir, "short", "");
    let text = std::fs::read_to_string(&short)
        .unwrap()
        .replace(r#""weights": [0.25, 0.0]"#, r#""weights": [0.25]"#);
    std::fs::write(&short, text).unwrap();
    let (code, _, err) = common::orrery(&["info", short.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("mesh 0") && err.contains("1 default weights for 2 morph targets"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The cull's spheres hold every morph: MorphStressTest placed 16 times on
/// its own clocks, through the Pulse clip, every morphed vertex (f64) of
/// every placement inside its placement's sphere, read back.
#[test]
fn the_culling_spheres_hold_every_morphed_vertex() {
    use orrery::{
        bind::{Binding, morph::Morphs},
        cpu, flat,
        gpu::{Propagator, animate::Animator, skin::Skinner},
        skin::{self, Skinning},
    };
    common::with_gpu("morph bounds", |ctx| {
        let s = common::load("scenes/gltf/khronos/MorphStressTest/glTF-Binary/MorphStressTest.glb");
        let s = s.instanced(16, 8.0, 6.0).unwrap();
        let f = flat::flatten(&s);
        let pulse = s
            .clips
            .iter()
            .position(|c| c.name.as_deref() == Some("Pulse"))
            .unwrap();
        let (b, _) = Binding::new(&s, &f, pulse, None).unwrap();
        let morphs = Morphs::new(&s, &f, Some(&b)).unwrap();
        let drawn = skin::drawn_primitives(&s, &f).unwrap();
        let rest = cpu::locals_f32(&f.local);
        let p = Propagator::new(ctx, &f.parent, &f.level_offsets, &rest).unwrap();
        let a = Animator::new(ctx, &b, p.locals_buffer()).unwrap();
        let sk = Skinner::new(
            ctx,
            &s,
            (&drawn, &morphs),
            p.worlds_buffer(),
            Skinning::Linear,
            false,
        )
        .unwrap()
        .expect("morphed meshes go through the skinning pass");
        let mut worst = 0.0f64;
        for t in [0.0, 0.8, 1.6, 2.4, 3.2, 4.7] {
            p.run_checked_frame_then(ctx, Some((&a, t as f32)), |cmd| {
                sk.record(ctx, cmd, t as f32)
            })
            .unwrap();
            let spheres = sk.read_bounds(ctx).unwrap();
            let worlds = cpu::propagate_f64(&f.parent, &b.locals_f64(&s.clips, &f, t));
            for d in &drawn {
                let i = morphs.index(d.slot).expect("morphed");
                let (w, _) = morphs.weights_f64(&s, &f, Some(&b), i, t);
                let sphere = spheres[sk.palette_index(d.slot).unwrap() as usize];
                let c = DVec3::new(sphere[0] as f64, sphere[1] as f64, sphere[2] as f64);
                for v in skin::morphed_positions_f64(&s, d, &worlds, Skinning::Linear, Some(&w)) {
                    let ratio = v.distance(c) / sphere[3] as f64;
                    worst = worst.max(ratio);
                    assert!(
                        ratio <= 1.0,
                        "t {t}: slot {}: a vertex at {v} is {ratio} radii from {c}",
                        d.slot
                    );
                }
            }
        }
        println!("morph bounds: the farthest morphed vertex at {worst:.3} of its sphere's radius");
        assert!(
            worst > 0.3,
            "the spheres are loose: worst vertex at {worst} radii"
        );
        sk.destroy(ctx);
        a.destroy(ctx);
        p.destroy(ctx);
    });
}

#[test]
fn bench_measures_the_morph_stage() {
    common::with_gpu("bench morph", |ctx| {
        let m = orrery::bench::measure(
            ctx,
            None,
            orrery::bench::Shape::Morph,
            30,
            &orrery::bench::Options {
                frames: 2,
                draw_size: (64, 64),
                ..Default::default()
            },
        )
        .expect("bench the morph shape")
        .0;
        for stage in ["gpu_morph", "gpu_morph_copy"] {
            let s = m
                .iter()
                .find(|x| x.stage == stage)
                .unwrap_or_else(|| panic!("{stage} measured"));
            let (item, ns) = s.per_item.expect("a per-item figure");
            assert_eq!(item, "vertex·target");
            assert!(ns > 0.0 && ns.is_finite(), "{stage}: {ns} ns/{item}");
        }
        // Ten placements of one node, each under a holder and a grid cell,
        // and the grid's root.
        assert_eq!(m[0].nodes, 10 * 3 + 1, "nodes of ten placed cubes");
    });
}

/// A glTF prototype's morph-weight channels follow its nodes into a RON
/// scene (they were left pointing at the scene's first nodes): placed once,
/// with another node before it, the cube morphs as the file alone does.
#[test]
fn a_gltf_prototype_in_a_ron_scene_keeps_its_morph_weight_channels() {
    let dir = temp_dir().join("prototype");
    std::fs::create_dir_all(&dir).unwrap();
    let gltf = common::repo("scenes/gltf/khronos/AnimatedMorphCube/glTF/AnimatedMorphCube.gltf");
    let ron = dir.join("cubes.ron");
    std::fs::write(
        &ron,
        format!(
            r#"(
    prototypes: [(name: "cube", gltf: {:?})],
    nodes: [(name: "pad"), (name: "one", instance: "cube")],
    roots: ["pad", "one"],
)"#,
            gltf.to_str().unwrap()
        ),
    )
    .unwrap();
    for t in ["0.4", "1.5", "3.1"] {
        let alone = dump_vertices(gltf.to_str().unwrap(), "f64", &["--time", t]);
        let placed = dump_vertices(ron.to_str().unwrap(), "f64", &["--time", t]);
        assert_eq!(alone.len(), 1);
        assert_eq!(placed.len(), 1);
        let worst = (alone[0].1.iter())
            .zip(&placed[0].1)
            .map(|(a, b)| a.distance(*b))
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-12,
            "t = {t}: the placed cube's vertices are {worst:.3e} from the file's own"
        );
    }
    let moved = dump_vertices(ron.to_str().unwrap(), "f64", &["--time", "0.4"])[0].1
        != dump_vertices(ron.to_str().unwrap(), "f64", &["--time", "1.5"])[0].1;
    assert!(moved, "the placed cube morphs over time");
    std::fs::remove_dir_all(&dir).ok();
}

/// The box the fitted camera frames holds every morphed vertex: the
/// mesh's bind box grown by how far its targets can move it, at any time
/// of its clip.
#[test]
fn the_fitted_box_holds_every_morphed_vertex() {
    for file in [
        "scenes/gltf/khronos/AnimatedMorphCube/glTF/AnimatedMorphCube.gltf",
        "scenes/gltf/khronos/MorphStressTest/glTF-Binary/MorphStressTest.glb",
    ] {
        let scene = common::load(file);
        let flat = orrery::flat::flatten(&scene);
        let binding = orrery::bind::Binding::new(&scene, &flat, 0, None)
            .expect("bind clip 0")
            .0;
        let duration = scene.clips[0].duration;
        for k in 0..7 {
            let t = duration * k as f64 / 6.0;
            let locals = binding.locals_f64(&scene.clips, &flat, t);
            let worlds = orrery::cpu::propagate_f64(&flat.parent, &locals);
            let (lo, hi) = orrery::headless::scene_bounds(&scene, &flat, &worlds).expect("a box");
            let ts = format!("{t}");
            for (_, positions) in dump_vertices(file, "f64", &["--time", &ts, "--animation", "0"]) {
                for p in positions {
                    let slack = 1e-9 * (1.0 + p.abs().max_element());
                    assert!(
                        p.cmpge(lo - slack).all() && p.cmple(hi + slack).all(),
                        "{file} at t = {t}: vertex {p} outside the fitted box {lo} .. {hi}"
                    );
                }
            }
        }
    }
}

/// Animated weights blend under layers as a lerp (issue 26): a crossfade
/// from MorphStressTest's TheWave to Pulse over 1 .. 1.5 s, on the GPU, the
/// CPU and in f64 (`dump --vertices`), is TheWave before it, Pulse on the
/// clock started at 1 s after it, and the even mix of the two midway (the
/// morph is linear in the weights); `validate` checks every frame of it.
#[test]
fn animated_weights_blend_under_a_crossfade() {
    if common::gpu_skipped("morph crossfade") {
        return;
    }
    let file = "scenes/gltf/khronos/MorphStressTest/glTF-Binary/MorphStressTest.glb";
    let path = common::repo(file);
    let fade = ["--crossfade", "TheWave:Pulse:1:0.5"];
    type Vertices = Vec<((u64, u64), Vec<DVec3>)>;
    let cases: [(f64, Vertices); 3] = [
        (0.9, reference(&path, Some("TheWave"), 0.9)),
        (1.9, reference(&path, Some("Pulse"), 0.9)),
        (1.25, {
            let (a, b) = (
                reference(&path, Some("TheWave"), 1.25),
                reference(&path, Some("Pulse"), 0.25),
            );
            a.into_iter()
                .zip(b)
                .map(|((k, va), (_, vb))| {
                    (
                        k,
                        va.iter().zip(&vb).map(|(x, y)| (*x + *y) * 0.5).collect(),
                    )
                })
                .collect()
        }),
    ];
    for (t, want) in cases {
        let time = t.to_string();
        let mut args = vec!["--time", time.as_str()];
        args.extend_from_slice(&fade);
        dumps_match(file, &args, &want, &format!("crossfade t {t}"));
    }
    let (code, out, err) = common::orrery(&[
        "validate",
        file,
        "--crossfade",
        "TheWave:Pulse:1:0.5",
        "--frames",
        "0..30",
        "--fps",
        "15",
    ]);
    assert_eq!(code, Some(0), "validate under the crossfade:\n{out}{err}");
}

/// Blended weights past one `vkCmdUpdateBuffer` (65,536 bytes): 2,100
/// MorphStressTest placements × 8 weights × 4 bytes, mid-crossfade. The
/// sampled placements reach past the first 64 KiB of weights (one in 36,
/// up to placement 2,088), and their GPU vertices match f64 under the
/// validation layer.
#[test]
fn blended_weights_past_one_update_reach_the_gpu() {
    if common::gpu_skipped("morph weights past 64 KiB") {
        return;
    }
    let o = common::orrery_output(
        &[
            "--instances",
            "2100",
            "validate",
            "scenes/gltf/khronos/MorphStressTest/glTF-Binary/MorphStressTest.glb",
            "--crossfade",
            "TheWave:Pulse:1:0.5",
            "--time",
            "1.25",
            "--vertex-placements",
            "60",
        ],
        true,
    );
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(common::validated(&err), "{err}");
    assert!(
        err.contains("checking one placement in 36 (58 of 2100"),
        "{err}"
    );
    assert!(out.contains("gpu vertices: PASS"), "{out}");
}

/// A locomotion grid's gaits animate morph weights too
/// (`tests/data/morph_walker`): each walker's face weight is the lerp of
/// Walk's (LINEAR 0 → 1 → 0 over 1 s) and Run's (1 → 0.25 → 1 over
/// 0.5 s) at the clip times and weights its controls give, the mesh's 0.5
/// filling what they leave, in f64 and f32; `validate` checks the morphed
/// vertices on the GPU and the CPU against f64.
#[test]
fn morph_weights_follow_a_locomotion_blend() {
    use orrery::bind::{Binding, Keys, mix::MixSpec, morph::Morphs};
    let file = "tests/data/morph_walker/walkers.ron";
    let scene = orrery::scene::load(&common::repo(file), &Default::default()).expect(file);
    let flat = orrery::flat::flatten(&scene);
    let spec = MixSpec {
        layers: Vec::new(),
        mode: orrery::anim::blend::BlendMode::Slerp,
        locomotion: true,
    };
    let (b, _) = Binding::mixed(&scene, &flat, &spec, None, Keys::Full).expect("bind");
    let morphs = Morphs::new(&scene, &flat, Some(&b)).expect("morphs");
    assert_eq!(morphs.slots.len(), 12, "one face a walker");
    let control = &b.travel.as_ref().expect("travellers").control;
    let n = flat.placement_time.len();
    let tri = |u: f64| if u < 0.5 { 2.0 * u } else { 2.0 * (1.0 - u) };
    let walk = |tc: f64| tri(tc.rem_euclid(1.0));
    let run = |tc: f64| 1.0 - 0.75 * tri(tc.rem_euclid(0.5) / 0.5);
    for t in [0.3, 1.7, 4.1] {
        let frame = control.frame(t as f32);
        let w32 = morphs.weights_f32(Some(&b), t as f32);
        let mut seen = Vec::new();
        for (i, slot) in morphs.slots.iter().enumerate() {
            let p = slot.placement as usize;
            // Layer 0 is Walk, the slower gait; layer 1 Run.
            let (ww, wr) = (frame.weight[p], frame.weight[n + p]);
            let sum = ww + wr;
            let mut want = (ww * walk(frame.tau[p]) + wr * run(frame.tau[n + p])) / sum;
            if sum < 1.0 {
                want += (0.5 - want) * (1.0 - sum);
            }
            let (got, bound) = morphs.weights_f64(&scene, &flat, Some(&b), i, t);
            assert!(
                (got[0] - want).abs() < 1e-9,
                "t {t}, placement {p} (Walk {ww} at {}, Run {wr} at {}): f64 weight {}, expected {want}",
                frame.tau[p],
                frame.tau[n + p],
                got[0]
            );
            let f32_weight = w32[slot.first as usize] as f64;
            assert!(
                (f32_weight - got[0]).abs() <= bound[0],
                "t {t}, placement {p}: f32 weight {f32_weight} is {:e} from f64 {}, past its bound {:e}",
                (f32_weight - got[0]).abs(),
                got[0],
                bound[0]
            );
            seen.push(want);
        }
        seen.sort_by(f64::total_cmp);
        assert!(
            seen[11] - seen[0] > 0.05,
            "t {t}: the walkers' weights vary: {seen:?}"
        );
    }
    let (code, out, err) = common::orrery(&["validate", file, "--frames", "0..30", "--fps", "10"]);
    assert_eq!(code, Some(0), "{out}{err}");
    for want in ["gpu vertices: PASS", "cpu-f32 vertices: PASS"] {
        assert!(out.contains(want), "{want:?} missing:\n{out}");
    }
}

/// An additive layer adds its weights' delta from its reference pose (the
/// clip at time 0 by default), as ozz adds translations: MorphStressTest's
/// vertices under `--animation TheWave --additive Pulse:0.5` at 0.9 s are
/// TheWave's plus half of (Pulse's at 0.9 s less Pulse's at 0), since a
/// morphed vertex is linear in the weights; on the GPU, the CPU and f64,
/// and `validate` passes.
#[test]
fn an_additive_layer_adds_its_weights_delta() {
    if common::gpu_skipped("additive morph weights") {
        return;
    }
    let file = "scenes/gltf/khronos/MorphStressTest/glTF-Binary/MorphStressTest.glb";
    let path = common::repo(file);
    let t = 0.9;
    let (base, added, reference0) = (
        reference(&path, Some("TheWave"), t),
        reference(&path, Some("Pulse"), t),
        reference(&path, Some("Pulse"), 0.0),
    );
    let mut want: Vec<((u64, u64), Vec<DVec3>)> = base
        .into_iter()
        .zip(added.into_iter().zip(reference0))
        .map(|((k, a), ((_, b), (_, r)))| {
            (
                k,
                a.iter()
                    .zip(b.iter().zip(&r))
                    .map(|(a, (b, r))| *a + (*b - *r) * 0.5)
                    .collect(),
            )
        })
        .collect();
    want.sort_by_key(|g| g.0);
    let args = [
        "--time",
        "0.9",
        "--animation",
        "TheWave",
        "--additive",
        "Pulse:0.5",
    ];
    dumps_match(file, &args, &want, "additive");
    let (code, out, err) = common::orrery(&[
        "validate",
        file,
        "--animation",
        "TheWave",
        "--additive",
        "Pulse:0.5",
        "--frames",
        "0..20",
        "--fps",
        "10",
    ]);
    assert_eq!(
        code,
        Some(0),
        "validate with the additive layer:\n{out}{err}"
    );
}

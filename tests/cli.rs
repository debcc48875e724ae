//! The `orrery` binary as a user runs it: exit statuses (0 ok, 1 over
//! tolerance, 2 bad input), messages naming the file and node, the dump
//! formats, and no panic on any bad input.

mod common;

use std::process::{Command, Output};

use common::repo;

fn orrery(args: &[&str]) -> std::process::Output {
    common::orrery_output(args, true)
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[track_caller]
fn expect_status(o: &Output, code: i32, what: &str) -> (String, String) {
    let (out, err) = text(o);
    assert_eq!(
        o.status.code(),
        Some(code),
        "{what}: status {:?}\nstdout:\n{out}\nstderr:\n{err}",
        o.status
    );
    assert!(!err.contains("panicked"), "{what} panicked:\n{err}");
    (out, err)
}

#[test]
fn bad_input_exits_2_with_the_file_node_and_problem() {
    let cases: &[(&str, &[&str])] = &[
        (
            "tests/data/validator/node/node_loop.gltf",
            &["node_loop.gltf", "cycle"],
        ),
        (
            "tests/data/validator/node/node_parent_override.gltf",
            &["node_parent_override.gltf", "node 2", "two parents"],
        ),
        (
            "tests/data/validator/glb/truncated_chunk_data.glb",
            &["truncated_chunk_data.glb"],
        ),
        (
            "tests/data/validator/mesh/unresolved_positions.gltf",
            &["unresolved_positions.gltf", "malformed glTF"],
        ),
        (
            "tests/data/no_such_file.gltf",
            &["no_such_file.gltf", "cannot read"],
        ),
        ("builtin:nope", &["builtin:nope", "no such built-in scene"]),
    ];
    for (file, needles) in cases {
        for cmd in ["info", "dump", "validate"] {
            let o = orrery(&[cmd, file]);
            let (out, err) = expect_status(&o, 2, &format!("{cmd} {file}"));
            assert!(
                out.is_empty(),
                "{cmd} {file}: nothing on stdout on bad input, got {out}"
            );
            for n in *needles {
                assert!(err.contains(n), "{cmd} {file}: stderr lacks {n:?}:\n{err}");
            }
        }
    }
    let o = orrery(&[
        "dump",
        "scenes/gltf/khronos/MultipleScenes/glTF/MultipleScenes.gltf",
        "--scene",
        "5",
        "--backend",
        "f64",
    ]);
    let (_, err) = expect_status(&o, 2, "--scene out of range");
    assert!(err.contains("--scene 5 is out of range"), "{err}");
    let o = orrery(&["validate", "builtin:robot_arm", "--tolerance-scale", "-1"]);
    expect_status(&o, 2, "negative tolerance scale");
}

#[test]
fn dump_json_lists_gltf_nodes_by_index_with_column_major_worlds() {
    for backend in ["f64", "cpu", "gpu"] {
        if backend == "gpu" && common::gpu_skipped("dump --backend gpu") {
            continue;
        }
        let o = orrery(&[
            "dump",
            "scenes/gltf/khronos/BoxAnimated/glTF/BoxAnimated.gltf",
            "--backend",
            backend,
        ]);
        let (out, err) = expect_status(&o, 0, &format!("dump --backend {backend}"));
        if backend == "gpu" {
            assert!(common::validated(&err), "{err}");
        }
        let doc: serde_json::Value =
            serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}:\n{out}"));
        assert_eq!(doc["backend"], backend);
        let nodes = doc["nodes"].as_array().unwrap();
        let indices: Vec<u64> = nodes.iter().map(|n| n["index"].as_u64().unwrap()).collect();
        assert_eq!(indices, vec![0, 1, 2, 3], "ordered by glTF node index");
        for n in nodes {
            let w = n["world"].as_array().unwrap();
            assert_eq!(w.len(), 16);
            // Column-major: the last column is the translation, the last row 0 0 0 1.
            assert_eq!(
                (w[3].as_f64(), w[7].as_f64(), w[11].as_f64(), w[15].as_f64()),
                (Some(0.0), Some(0.0), Some(0.0), Some(1.0))
            );
            assert!(n["path"].as_str().is_some());
        }
        // Node 3 ("inner_box" child of node 2 in BoxAnimated) has a path through its parent.
        assert!(
            nodes[1]["path"].as_str().unwrap().contains('/')
                || nodes[2]["path"].as_str().unwrap().contains('/')
        );
    }
}

#[test]
fn dump_csv_and_ron_slot_indices() {
    let o = orrery(&[
        "dump",
        "builtin:dag_demo",
        "--backend",
        "f64",
        "--format",
        "csv",
    ]);
    let (out, _) = expect_status(&o, 0, "dump csv");
    let mut lines = out.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("index,path,name,m0,m1,"), "{header}");
    let rows: Vec<&str> = lines.collect();
    assert_eq!(
        rows.len(),
        282,
        "one row per flattened slot of the DAG demo"
    );
    assert!(rows[0].starts_with("0,world,world,"), "{}", rows[0]);
    assert!(
        rows.iter()
            .any(|r| r.contains("world/grove/cell[5,3]/tree/branch_2/branch/leaves"))
    );
}

#[test]
fn validate_passes_and_a_tiny_tolerance_fails_with_status_1() {
    if common::gpu_skipped("validate") {
        return;
    }
    let o = orrery(&["validate", "builtin:robot_arm"]);
    let (out, err) = expect_status(&o, 0, "validate robot_arm");
    assert!(
        out.contains("gpu: PASS") && out.contains("cpu-f32: PASS"),
        "{out}"
    );
    assert!(err.contains("device: ") && common::validated(&err), "{err}");
    let o = orrery(&["validate", "builtin:robot_arm", "--tolerance-scale", "1e-9"]);
    let (out, _) = expect_status(&o, 1, "validate with a tiny tolerance");
    assert!(out.contains("gpu: FAIL"), "{out}");
    let o = orrery(&["validate", "builtin:dag_demo", "--json"]);
    let (out, _) = expect_status(&o, 0, "validate --json");
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(doc["pass"], true);
    let levels = doc["reports"][1]["levels"].as_array().unwrap();
    assert_eq!(levels.len(), 7);
    for l in levels {
        for k in [
            "nodes",
            "max_position_error",
            "max_position_error_relative",
            "max_rotation_error_rad",
            "max_scale_error",
            "worst_ratio",
        ] {
            assert!(l[k].is_number(), "level report lacks {k}: {l}");
        }
    }
    // The probabilistic bound: never looser, so never a larger ratio, and
    // reported beside the rigorous one.
    assert_eq!(doc["strict"], false);
    assert_eq!(doc["probabilistic_lambda"], 8.0);
    for b in 0..2 {
        let (r, p) = (
            doc["reports"][b]["worst_ratio"].as_f64().unwrap(),
            doc["probabilistic_reports"][b]["worst_ratio"]
                .as_f64()
                .unwrap(),
        );
        assert!(
            p >= r,
            "backend {b}: probabilistic ratio {p} under the rigorous {r}"
        );
    }
    let o = orrery(&["validate", "builtin:robot_arm", "--strict"]);
    let (out, _) = expect_status(&o, 0, "validate --strict");
    assert!(
        out.contains("gpu against the probabilistic bound (λ = 8, --strict fails on it): PASS"),
        "{out}"
    );
}

#[test]
fn info_reports_shape_and_no_arguments_runs_the_default_scene() {
    let o = orrery(&["info", "builtin:dag_demo"]);
    let (out, _) = expect_status(&o, 0, "info");
    for needle in [
        "flattened nodes: 282",
        "placements (instances + grid cells): 98",
        "depth (levels): 7",
        "nodes per level: 1, 3, 26, 28, 80, 72, 72",
        "meshes: 3",
    ] {
        assert!(out.contains(needle), "info lacks {needle:?}:\n{out}");
    }
    let o = orrery(&[
        "info",
        &repo("scenes/gltf/khronos/BoxAnimated/glTF-Binary/BoxAnimated.glb").to_string_lossy(),
    ]);
    let (out, _) = expect_status(&o, 0, "info glb");
    assert!(out.contains("animations: 1"), "{out}");
    if common::gpu_skipped("validate default") {
        return;
    }
    let o = orrery(&["validate", "builtin:solar_system"]);
    let (out, _) = expect_status(&o, 0, "validate the default scene");
    assert!(
        out.contains("solar_system") && out.contains("gpu: PASS"),
        "{out}"
    );
}

#[test]
fn unknown_device_names_the_devices_there_are() {
    if common::gpu_skipped("--device") {
        return;
    }
    let o = orrery(&[
        "--device",
        "no-such-gpu-xyz",
        "validate",
        "builtin:robot_arm",
    ]);
    let (_, err) = expect_status(&o, 3, "--device with no match");
    assert!(
        err.contains("no-such-gpu-xyz") && err.contains("devices:"),
        "{err}"
    );
}

#[test]
fn animation_options_choose_clip_time_and_frames() {
    let fox = "scenes/gltf/khronos/Fox/glTF-Binary/Fox.glb";
    let o = orrery(&[
        "dump",
        fox,
        "--backend",
        "f64",
        "--animation",
        "Walk",
        "--time",
        "0.3",
    ]);
    let (walk, _) = expect_status(&o, 0, "--animation Walk");
    let o = orrery(&["dump", fox, "--backend", "f64", "--animation", "none"]);
    let (rest, _) = expect_status(&o, 0, "--animation none");
    assert_ne!(walk, rest, "the Walk clip moves the Fox");
    let o = orrery(&[
        "dump",
        fox,
        "--backend",
        "f64",
        "--animation",
        "1",
        "--time",
        "0.3",
    ]);
    let (by_index, _) = expect_status(&o, 0, "--animation 1");
    assert_eq!(by_index, walk, "animation 1 is Walk");
    let o = orrery(&["dump", fox, "--backend", "f64", "--animation", "Dance"]);
    let (_, err) = expect_status(&o, 2, "--animation with an unknown name");
    assert!(
        err.contains("Dance") && err.contains("0: Survey") && err.contains("2: Run"),
        "{err}"
    );
    let o = orrery(&["dump", fox, "--backend", "f64", "--animation", "3"]);
    let (_, err) = expect_status(&o, 2, "--animation out of range");
    assert!(
        err.contains("out of range") && err.contains("3 animations"),
        "{err}"
    );
    let o = orrery(&["validate", fox, "--frames", "10..5"]);
    expect_status(&o, 2, "an empty frame range");
    let o = orrery(&["validate", fox, "--frames", "x"]);
    expect_status(&o, 2, "a malformed frame range");
    let o = orrery(&[
        "info",
        "scenes/gltf/khronos/InterpolationTest/glTF/InterpolationTest.gltf",
    ]);
    let (out, _) = expect_status(&o, 0, "info InterpolationTest");
    assert!(
        out.contains("animations: 9")
            && out.contains("CubicSpline Rotation")
            && out.contains("CUBICSPLINE"),
        "{out}"
    );
    let o = orrery(&["info", "builtin:robot_arm"]);
    let (out, _) = expect_status(&o, 0, "info robot_arm");
    for needle in [
        "FITTED",
        "slerp  energy",
        "squad  energy",
        "fitted energy",
        "fit: ",
    ] {
        assert!(out.contains(needle), "info lacks {needle:?}:\n{out}");
    }
    if common::gpu_skipped("validate --frames") {
        return;
    }
    let o = orrery(&[
        "validate",
        fox,
        "--animation",
        "Run",
        "--frames",
        "0..=90",
        "--fps",
        "30",
    ]);
    let (out, err) = expect_status(&o, 0, "validate --frames");
    assert!(
        out.contains("frames: 91") && out.contains("gpu: PASS") && out.contains("frame at"),
        "{out}"
    );
    assert!(
        out.contains("sample") && out.contains("propagate"),
        "GPU times of both passes: {out}"
    );
    assert!(common::validated(&err), "{err}");
    let o = orrery(&["dump", "builtin:robot_arm", "--time", "1.25"]);
    let (gpu, _) = expect_status(&o, 0, "dump --backend gpu --time");
    let o = orrery(&[
        "dump",
        "builtin:robot_arm",
        "--time",
        "1.25",
        "--backend",
        "cpu",
    ]);
    let (cpu, _) = expect_status(&o, 0, "dump --backend cpu --time");
    let worlds = |s: &str| -> Vec<f64> {
        let v: serde_json::Value = serde_json::from_str(s).unwrap();
        v["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|n| {
                n["world"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let (g, c) = (worlds(&gpu), worlds(&cpu));
    let worst = g
        .iter()
        .zip(&c)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "GPU and CPU f32 dumps differ by {worst}");
}

#[test]
fn render_writes_a_png_and_bad_arguments_exit_2() {
    let o = orrery(&[
        "render",
        "builtin:robot_arm",
        "-o",
        "/tmp/x.png",
        "--size",
        "0x10",
    ]);
    expect_status(&o, 2, "a zero size");
    let o = orrery(&[
        "render",
        "builtin:robot_arm",
        "-o",
        "/tmp/x.png",
        "--camera",
        "eye=1,2",
    ]);
    let (_, err) = expect_status(&o, 2, "a bad camera");
    assert!(err.contains("3 numbers"), "{err}");
    if common::gpu_skipped("render") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("orrery-cli-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("arm.png");
    let o = orrery(&[
        "render",
        "builtin:robot_arm",
        "-o",
        out.to_str().unwrap(),
        "--size",
        "200x150",
        "--time",
        "1.5",
        "--camera",
        "eye=4,3,5;target=0,1,0",
    ]);
    let (stdout, err) = expect_status(&o, 0, "render");
    assert!(
        stdout.contains("wrote") && stdout.contains("200×150"),
        "{stdout}"
    );
    assert!(common::validated(&err), "{err}");
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let o = orrery(&[
        "render",
        "builtin:robot_arm",
        "-o",
        dir.join("no/such/dir/a.png").to_str().unwrap(),
        "--size",
        "64x64",
    ]);
    let (_, err) = expect_status(&o, 3, "an unwritable output");
    assert!(err.contains("a.png"), "{err}");
    assert!(
        std::fs::read_dir(&dir).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .ends_with(".tmp")),
        "no temporary file left"
    );
}

#[test]
fn no_arguments_without_a_display_renders_the_default_scene_headless() {
    if common::gpu_skipped("orrery with no arguments") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("orrery-cli-default-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_orrery"))
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env("ORRERY_VALIDATION", "1")
        .current_dir(&dir)
        .output()
        .unwrap();
    let (out, err) = expect_status(&o, 0, "orrery with no arguments");
    assert!(
        out.contains("no display")
            && out.contains("wrote orrery-default.png")
            && out.contains("mesh instances"),
        "{out}"
    );
    assert!(err.contains("device: ") && common::validated(&err), "{err}");
    assert!(dir.join("orrery-default.png").exists());
}

#[test]
fn bench_prints_the_table_and_writes_json_and_a_plot() {
    if common::gpu_skipped("bench") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("orrery-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (json, plot) = (dir.join("b.json"), dir.join("b.png"));
    let o = orrery(&[
        "bench",
        "--shapes",
        "crowd,chain",
        "--sizes",
        "1k,3k",
        "--frames",
        "2",
        "--json",
        json.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
        "--compress-keys",
    ]);
    let (out, _) = expect_status(&o, 0, "bench");
    assert!(
        out.contains("compressed keys (10 of 11 channels): 39.3 bytes a key against 54.8"),
        "{out}"
    );
    for row in ["crowd", "chain", "gpu/copy", "cpu/copy", "gpu/cpu"] {
        assert!(out.contains(row), "bench table lacks {row:?}:\n{out}");
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(report["device"].is_string() && report["threads"].as_u64() >= Some(1));
    let results = report["results"].as_array().unwrap();
    for stage in [
        "gpu_sample",
        "gpu_propagate",
        "gpu_copy",
        "gpu_draw",
        "cpu_propagate_1t",
        "cpu_propagate_mt",
        "cpu_copy_1t",
    ] {
        let found = results
            .iter()
            .filter(|r| r["stage"] == stage && r["shape"] == "crowd")
            .count();
        assert_eq!(found, 2, "crowd results for {stage} (two sizes)");
    }
    // The animated shape's four blended layers, on the GPU and the CPU.
    for stage in orrery::bench::BLEND_STAGES {
        let on = |shape: &str| {
            results
                .iter()
                .filter(|r| r["stage"] == stage && r["shape"] == shape)
                .count()
        };
        assert_eq!((on("crowd"), on("chain")), (2, 0), "{stage}");
    }
    assert!(out.contains("4 blended layers: gpu_blend"), "{out}");
    // --compress-keys: the animated shape's compressed samplers, and how
    // its keys were stored; the unanimated chain has neither.
    for stage in ["gpu_sample_compressed", "cpu_sample_compressed_1t"] {
        let on = |shape: &str| {
            results
                .iter()
                .filter(|r| r["stage"] == stage && r["shape"] == shape)
                .count()
        };
        assert_eq!((on("crowd"), on("chain")), (2, 0), "{stage}");
    }
    let keys = report["keys"].as_array().unwrap();
    assert_eq!(keys.len(), 2, "{keys:?}");
    assert_eq!(keys[0][2]["compressed"], 10);
    assert!(
        results
            .iter()
            .all(|r| r["ns_per_node"].as_f64().unwrap() > 0.0)
    );
    // One 420-pixel panel per shape under a 40-pixel title.
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&plot).unwrap()));
    let info = decoder.read_info().unwrap();
    assert_eq!((info.info().width, info.info().height), (900, 40 + 2 * 420));
    let leftovers = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .to_string_lossy()
                .ends_with(".tmp")
        })
        .count();
    assert_eq!(leftovers, 0, "no temporary file left in {}", dir.display());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_small_file_that_expands_past_host_memory_is_refused_before_allocating() {
    // 87 bytes that expand to 33,546,241 nodes (just under the 2²⁵ limit):
    // ~40 GB for validate. With 1 GB "available" every command that
    // flattens refuses at once, naming both numbers, and writes nothing.
    let dir = std::env::temp_dir().join(format!("orrery-budget-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("big.ron");
    std::fs::write(
        &scene,
        r#"(nodes: [(name: "a"), (grid: (prototype: "a", count: (4096, 4095), spacing: (1, 1)))])"#,
    )
    .unwrap();
    let png = dir.join("big.png");
    let (s, p) = (scene.to_str().unwrap(), png.to_str().unwrap());
    for args in [
        vec!["validate", s],
        vec!["render", s, "-o", p],
        vec!["dump", s],
        vec!["info", s],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_orrery"))
            .args(&args)
            .env("ORRERY_HOST_MEMORY", "1000000000")
            .output()
            .expect("run orrery");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("33546241 nodes"), "{args:?}: {err}");
        assert!(err.contains("1.0 GB available"), "{args:?}: {err}");
        assert!(err.contains("big.ron"), "{args:?}: {err}");
    }
    assert!(!png.exists(), "no image written");
}

/// `ORRERY_MAX_STORAGE_RANGE` (a test hook) makes one storage binding see
/// 65,536 bytes: 1,344 worlds, 1,024 visible entries. The crowd (21,505
/// slots, 16,384 placements) is then split across windows, and must
/// validate and draw exactly as it does in one binding.
#[test]
fn commands_split_scenes_past_one_storage_binding() {
    if common::gpu_skipped("windows_cli") {
        return;
    }
    let run = |cap: Option<&str>, args: &[&str]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_orrery"));
        c.args(args).env("ORRERY_VALIDATION", "1");
        if let Some(cap) = cap {
            c.env("ORRERY_MAX_STORAGE_RANGE", cap);
        }
        c.current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .expect("run orrery")
    };
    let small = Some("65536");
    let (out, _) = expect_status(
        &run(small, &["validate", "builtin:crowd", "--time", "2.5"]),
        0,
        "validate across windows",
    );
    assert!(out.contains("gpu: PASS"), "{out}");
    assert!(out.contains("to fit one storage binding each"), "{out}");
    let dir = std::env::temp_dir().join(format!("orrery-cli-windows-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (what, extra) in [
        ("meshes", &["--impostors-below", "0"][..]),
        ("impostors", &[][..]),
    ] {
        let mut pixels = Vec::new();
        for (name, cap) in [("one", None), ("split", small)] {
            let png = dir.join(format!("{what}-{name}.png"));
            let mut args = vec!["render", "builtin:crowd", "--time", "3", "-o"];
            args.push(png.to_str().unwrap());
            args.extend_from_slice(extra);
            let (_, err) = expect_status(&run(cap, &args), 0, what);
            assert!(common::validated(&err), "{what}: {err}");
            pixels.push(std::fs::read(&png).unwrap());
        }
        assert!(
            pixels[0] == pixels[1],
            "{what}: the split crowd draws other pixels"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
    // Skinning reads any joint's world: a skinned scene must fit a binding.
    let rigged = "scenes/gltf/khronos/RiggedSimple/glTF/RiggedSimple.gltf";
    let o = run(Some("4096"), &["validate", rigged, "--instances", "100"]);
    let (_, err) = text(&o);
    assert_ne!(o.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains("skinned scene") && err.contains("4096 bytes"),
        "{err}"
    );
}

/// A scene whose buffers need more device memory than the device offers is
/// refused before anything is allocated, with both figures and its size
/// (`ORRERY_DEVICE_MEMORY` stands in for a small device).
#[test]
fn scenes_past_the_device_memory_are_refused_with_both_numbers() {
    if common::gpu_skipped("device_memory") {
        return;
    }
    let png = std::env::temp_dir().join(format!("orrery-devmem-{}.png", std::process::id()));
    for args in [
        vec!["validate", "builtin:crowd"],
        vec!["render", "builtin:crowd", "-o", png.to_str().unwrap()],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_orrery"))
            .args(&args)
            .env("ORRERY_DEVICE_MEMORY", "1000000")
            .output()
            .expect("run orrery");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("21505 nodes") && err.contains("offers 1.0 MB (ORRERY_DEVICE_MEMORY)"),
            "{args:?}: {err}"
        );
    }
    assert!(!png.exists(), "no image written");
}

/// `render --frames A..B -o DIR/frame_%04d.png`: one PNG per frame, each
/// written atomically; a bad pattern or an unusable directory is refused
/// before any work.
#[test]
fn render_frames_writes_one_png_per_frame() {
    let dir = std::env::temp_dir().join(format!("orrery-frames-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let pattern = dir.join("frame_%04d.png");
    let box_animated = "scenes/gltf/khronos/BoxAnimated/glTF/BoxAnimated.gltf";
    for (out, problem) in [
        (dir.join("frame.png"), "one frame number field"),
        (dir.join("frame_%4d.png"), "one frame number field"),
        (dir.join("no-such-dir/frame_%d.png"), "does not exist"),
        (
            std::path::PathBuf::from("/proc/frame_%d.png"),
            "cannot write in /proc",
        ),
    ] {
        let o = orrery(&[
            "render",
            box_animated,
            "--frames",
            "0..10",
            "-o",
            out.to_str().unwrap(),
        ]);
        let (_, err) = expect_status(&o, 2, problem);
        assert!(err.contains(problem), "{out:?}: {err}");
        assert!(
            !err.contains("device:"),
            "{out:?}: refused only after opening the GPU: {err}"
        );
    }
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        0,
        "nothing written"
    );
    if common::gpu_skipped("render_frames") {
        return;
    }
    let o = orrery(&[
        "render",
        box_animated,
        "--frames",
        "0..10",
        "--fps",
        "10",
        "--size",
        "160x120",
        "-o",
        pattern.to_str().unwrap(),
    ]);
    let (out, _) = expect_status(&o, 0, "render --frames");
    assert!(out.contains("wrote 10 frames"), "{out}");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let expected: Vec<String> = (0..10).map(|f| format!("frame_{f:04}.png")).collect();
    assert_eq!(
        names, expected,
        "one PNG per frame and no temporary file left"
    );
    let (a, b) = (
        decode_png(&dir.join(&expected[0])),
        decode_png(&dir.join(&expected[5])),
    );
    let differing = a.chunks(4).zip(b.chunks(4)).filter(|(x, y)| x != y).count();
    assert!(
        differing > 100,
        "frames 0 and 5 differ in only {differing} pixels"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `--compress-keys`: the crowd validates against the authored clip within
/// a tolerance widened by each channel's measured key error; the report
/// says how the keys are stored and what it cost, and the errors it finds
/// are larger than with the keys as authored (so the keys really were
/// compressed, and the check really is against the authored clip).
#[test]
fn compressed_keys_validate_against_the_authored_clip() {
    if common::gpu_skipped("validate --compress-keys") {
        return;
    }
    let args = [
        "validate",
        "builtin:crowd",
        "--crowd",
        "16",
        "--frames",
        "0..40",
        "--fps",
        "10",
        "--json",
    ];
    let run = |extra: &[&str]| {
        let o = orrery(&[&args[..], extra].concat());
        let (out, _) = expect_status(&o, 0, &format!("validate builtin:crowd {extra:?}"));
        let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(doc["pass"], true, "{extra:?}: {out}");
        doc
    };
    let full = run(&[]);
    let packed = run(&["--compress-keys"]);
    assert_eq!(full["keys"]["keys"], "full");
    let k = &packed["keys"];
    assert_eq!(k["keys"], "compressed");
    assert_eq!(k["channels"], 11, "{k}");
    // Every channel but the spine's FITTED rotation (its tangents are not
    // unit quaternions).
    assert_eq!(k["compressed"], 10, "{k}");
    let (bytes, full_bytes) = (
        k["bytes"].as_f64().unwrap(),
        k["full_bytes"].as_f64().unwrap(),
    );
    assert!(
        bytes < 0.8 * full_bytes,
        "{bytes} bytes compressed, {full_bytes} not"
    );
    let rot = k["rotation_error"].as_f64().unwrap();
    let tr = k["translation_error"].as_f64().unwrap();
    assert!(rot > 1e-6 && rot < 1e-4, "rotation key error {rot}");
    assert!(tr > 1e-5 && tr < 1e-3, "translation key error {tr}");
    let worst = |d: &serde_json::Value| {
        d["reports"][1]["levels"]
            .as_array()
            .unwrap()
            .iter()
            .map(|l| l["max_rotation_error_rad"].as_f64().unwrap())
            .fold(0.0, f64::max)
    };
    assert!(
        worst(&packed) > 3.0 * worst(&full),
        "GPU rotation error {} compressed against {} authored",
        worst(&packed),
        worst(&full)
    );
    let o = orrery(&[
        "validate",
        "builtin:crowd",
        "--crowd",
        "16",
        "--compress-keys",
    ]);
    let (out, _) = expect_status(&o, 0, "validate --compress-keys");
    assert!(
        out.contains("keys: compressed, 10 of 11 channels;"),
        "{out}"
    );
}

/// `render --color-by error`: every placement of the robot arm is coloured
/// by its GPU error over its tolerance (all well within: the blue end),
/// the legend's ramp runs from the heat map's blue to its red in the
/// bottom-left corner, and the summary gives the worst ratio.
#[test]
fn render_color_by_error_draws_the_heat_map_and_its_legend() {
    if common::gpu_skipped("render --color-by error") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("orrery-heat-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (plain, heat) = (dir.join("plain.png"), dir.join("heat.png"));
    let args = [
        "render",
        "builtin:robot_arm",
        "--size",
        "320x240",
        "--time",
        "1.2",
    ];
    let o = orrery(&[&args[..], &["-o", plain.to_str().unwrap()]].concat());
    expect_status(&o, 0, "render");
    let o = orrery(
        &[
            &args[..],
            &["-o", heat.to_str().unwrap(), "--color-by", "error"],
        ]
        .concat(),
    );
    let (out, _) = expect_status(&o, 0, "render --color-by error");
    let line = out
        .lines()
        .find(|l| l.starts_with("coloured by GPU error / tolerance"))
        .unwrap_or_else(|| panic!("{out}"));
    let worst: f64 = line
        .split("worst ")
        .nth(1)
        .and_then(|w| w.split(',').next())
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!(worst > 0.0 && worst < 1.0, "{line}");
    assert!(line.contains(" 0 of "), "none over its tolerance: {line}");
    let (a, b) = (decode_png(&plain), decode_png(&heat));
    let px = |img: &[u8], x: usize, y: usize| {
        let i = (y * 320 + x) * 4;
        [img[i], img[i + 1], img[i + 2]]
    };
    // The ramp: 10 px into the legend box at (8, 240 − 46 − 8), 6 px down.
    let (left, right) = (px(&b, 8 + 10 + 1, 186 + 12), px(&b, 8 + 10 + 198, 186 + 12));
    let near = |c: [u8; 3], want: [u8; 3]| c.iter().zip(want).all(|(&x, y)| x.abs_diff(y) <= 12);
    assert!(near(left, [40, 110, 255]), "ramp's low end {left:?}");
    assert!(near(right, [225, 25, 25]), "ramp's high end {right:?}");
    // Outside the legend the arm is recoloured: many pixels change.
    let changed = (0..240)
        .flat_map(|y| (0..320).map(move |x| (x, y)))
        .filter(|&(x, y)| !(x < 240 && y >= 180) && px(&a, x, y) != px(&b, x, y))
        .count();
    assert!(changed > 1000, "only {changed} pixels recoloured");
    std::fs::remove_dir_all(&dir).ok();
}

/// A PNG's pixels, as decoded (RGBA8 for orrery's).
fn decode_png(path: &std::path::Path) -> Vec<u8> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    reader.next_frame(&mut buf).unwrap();
    buf
}

/// `--validation` never runs silently without the layer: with the layer
/// hidden from the loader (`VK_LAYER_PATH` pointing nowhere) it exits 3
/// with the install hint, and only the printed opt-out
/// `ORRERY_SKIP_VALIDATION_LAYER=1` runs on, saying so.
#[test]
fn validation_without_the_layer_exits_3_unless_opted_out() {
    if common::gpu_skipped("validation layer missing") {
        return;
    }
    let run = |skip: bool| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_orrery"));
        c.args(["--validation", "validate", "builtin:robot_arm"])
            .env("VK_LAYER_PATH", "/nonexistent-orrery-layers")
            .env_remove("VK_ADD_LAYER_PATH")
            .env_remove("VK_INSTANCE_LAYERS")
            .env_remove(orrery::gpu::SKIP_VALIDATION_LAYER_ENV)
            .current_dir(env!("CARGO_MANIFEST_DIR"));
        if skip {
            c.env(orrery::gpu::SKIP_VALIDATION_LAYER_ENV, "1");
        }
        c.output().expect("run orrery")
    };
    let (_, err) = expect_status(&run(false), 3, "--validation without the layer");
    assert!(
        err.contains("VK_LAYER_KHRONOS_validation")
            && err.contains("apt-get install vulkan-validationlayers")
            && err.contains("ORRERY_SKIP_VALIDATION_LAYER=1"),
        "the error should name the layer, the package and the opt-out:\n{err}"
    );
    let (out, err) = expect_status(&run(true), 0, "--validation opted out");
    assert!(
        err.contains("WITHOUT the validation layer")
            && err.contains("validation: layer not loaded"),
        "an opted-out run should say it ran without the layer:\n{err}"
    );
    assert!(out.contains("PASS"), "{out}");
}

/// `bench --shapes skinned` runs through windows where its copy kernels and
/// the skinned output pass one storage binding (here a binding capped at
/// 1 MiB by `ORRERY_MAX_STORAGE_RANGE`, as 100k and 1M nodes pass
/// lavapipe's 128 MiB), with the validation layer on; it draws and skins
/// with the global options (recorded in its JSON), and refuses
/// `--frames 0`.
#[test]
fn bench_skinned_runs_through_windows_with_the_global_drawing_options() {
    if common::gpu_skipped("bench skinned windows") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("orrery-bench-skin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("b.json");
    let o = Command::new(env!("CARGO_BIN_EXE_orrery"))
        .args([
            "--msaa",
            "1",
            "--skinning",
            "dual-quaternion",
            "--lod-error",
            "0",
            "--impostors-below",
            "0",
            "bench",
            "--shapes",
            "skinned",
            "--sizes",
            "2k",
            "--frames",
            "1",
            "--json",
            json.to_str().unwrap(),
        ])
        .env("ORRERY_VALIDATION", "1")
        .env("ORRERY_MAX_STORAGE_RANGE", (1u64 << 20).to_string())
        .output()
        .expect("run orrery");
    let (out, err) = expect_status(&o, 0, "bench --shapes skinned under a 1 MiB binding");
    assert!(common::validated(&err), "{err}");
    assert!(
        out.contains("1× MSAA, impostors below 0 px, LOD error 0 px, dual-quaternion skinning"),
        "{out}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(report["draw_samples"], 1);
    assert_eq!(report["skinning"], "dual-quaternion");
    let results = report["results"].as_array().unwrap();
    for stage in [
        "gpu_copy",
        "gpu_skin_vertices",
        "gpu_skin_copy",
        "cpu_skin_1t",
        "gpu_draw",
        // The draw with the blend in the vertex shader instead, frames
        // interleaved (the skin-drawn pass's output within the 1 MiB
        // binding).
        "gpu_draw_skin_in_draw",
    ] {
        assert!(
            results.iter().any(|r| r["stage"] == stage),
            "{stage} measured:\n{out}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
    let o = orrery(&[
        "bench", "--shapes", "crowd", "--sizes", "1k", "--frames", "0",
    ]);
    let (_, err) = expect_status(&o, 2, "bench --frames 0");
    assert!(err.contains("--frames must be at least 1"), "{err}");
}

/// The skinned vertices `validate` reads back through windows of their
/// output (a 4 MiB binding holds a sixth of the 1,000 foxes' vertices)
/// match f64 in both blends, with the validation layer on.
#[test]
fn validate_checks_skinned_vertices_written_through_windows() {
    if common::gpu_skipped("validate skinned windows") {
        return;
    }
    for mode in ["linear", "dual-quaternion"] {
        let o = Command::new(env!("CARGO_BIN_EXE_orrery"))
            .args([
                "--skinning",
                mode,
                "validate",
                "scenes/foxes.ron",
                "--time",
                "0.7",
                "--json",
            ])
            .env("ORRERY_VALIDATION", "1")
            .env("ORRERY_MAX_STORAGE_RANGE", (4u64 << 20).to_string())
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .expect("run orrery");
        let (out, err) = expect_status(&o, 0, "validate foxes.ron under a 4 MiB binding");
        assert!(common::validated(&err), "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let verts = v["vertices"].as_array().unwrap();
        assert!(
            verts
                .iter()
                .all(|r| r["pass"] == true && r["vertices"].as_u64() > Some(1_000_000)),
            "{mode}: {verts:?}"
        );
        assert_eq!(v["pass"], true, "{mode}");
    }
}

//! `orrery compare SCENE THEIRS`: another engine's matrices in `dump`'s
//! schema against orrery's f64 truth. orrery's own GPU dump passes; one
//! matrix perturbed past the tolerance fails (exit 1) naming its slot; rows
//! missing, repeated, for another scene or malformed exit 2 naming the row;
//! frames are matched by `time`. The sensitivity of the check: at a root, a
//! mid-tree slot, a leaf and under scale (100, 1, 0.01), a perturbation of 2×
//! the bound fails and one of ½ passes, and the smallest perturbation that
//! fails is reported in ulps of the entry.

mod common;

use std::path::PathBuf;

use glam::{DAffine3, DQuat, DVec3};
use orrery::{compare, cpu, flat};

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("orrery-compare-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(name: &str, text: &str) -> String {
    let p = dir().join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

fn dump(args: &[&str]) -> String {
    let mut all = vec!["dump"];
    all.extend(args);
    let (code, out, err) = common::orrery(&all);
    assert_eq!(code, Some(0), "dump {args:?}: {err}");
    out
}

fn rows(json: &str) -> Vec<serde_json::Value> {
    let v: serde_json::Value = serde_json::from_str(json).unwrap();
    v["nodes"].as_array().unwrap().clone()
}

fn nodes_json(rows: &[serde_json::Value]) -> String {
    serde_json::json!({ "backend": "theirs", "nodes": rows }).to_string()
}

#[test]
fn the_gpus_own_dump_passes_and_a_perturbed_matrix_fails() {
    if common::gpu_skipped("compare a GPU dump") {
        return;
    }
    let scene = "builtin:robot_arm";
    let (code, gpu, err) = common::orrery(&[
        "--validation",
        "dump",
        scene,
        "--backend",
        "gpu",
        "--time",
        "1.2",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(common::validated(&err), "{err}");
    let file = write("arm_gpu.json", &gpu);
    let (code, out, err) = common::orrery(&["compare", scene, &file, "--time", "1.2"]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("theirs: PASS"), "{out}");
    // The CSV dump passes too.
    let csv = dump(&[
        scene,
        "--backend",
        "gpu",
        "--time",
        "1.2",
        "--format",
        "csv",
    ]);
    let file = write("arm_gpu.csv", &csv);
    let (code, out, _) = common::orrery(&["compare", scene, &file, "--time", "1.2"]);
    assert_eq!(code, Some(0), "{out}");
    // One translation moved by 1e-3: a failure at that slot.
    let mut r = rows(&gpu);
    let k = 7;
    let x = r[k]["world"][12].as_f64().unwrap();
    r[k]["world"][12] = serde_json::json!(x + 1e-3);
    let file = write("arm_moved.json", &nodes_json(&r));
    let (code, out, _) = common::orrery(&["compare", scene, &file, "--time", "1.2"]);
    assert_eq!(code, Some(1), "{out}");
    let slot = r[k]["index"].as_u64().unwrap();
    assert!(
        out.contains("theirs: FAIL") && out.contains(&format!("at slot {slot} (")),
        "{out}"
    );
    // An absolute tolerance above the move passes it.
    let (code, out, _) = common::orrery(&[
        "compare",
        scene,
        &file,
        "--time",
        "1.2",
        "--tolerance",
        "2e-3",
    ]);
    assert_eq!(code, Some(0), "{out}");
}

#[test]
fn rows_missing_repeated_foreign_or_malformed_exit_2_naming_the_row() {
    let scene = "builtin:robot_arm";
    let f64s = dump(&[scene, "--backend", "f64"]);
    let all = rows(&f64s);
    let (code, out, err) = common::orrery(&["compare", scene, &write("ok.json", &f64s)]);
    assert_eq!(code, Some(0), "{out}{err}");
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "dropped.json",
            nodes_json(&all[..all.len() - 1]),
            "no row for",
        ),
        (
            "repeated.json",
            nodes_json(&[all.clone(), vec![all[3].clone()]].concat()),
            "repeats row 4",
        ),
        (
            "other_scene.json",
            dump(&["builtin:solar_system", "--backend", "f64"]),
            "names no node of",
        ),
        (
            "no_key.json",
            r#"{"nodes": [{"world": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}]}"#.into(),
            "row 1: neither an `index` nor a `path`",
        ),
        (
            "short.json",
            r#"{"nodes": [{"index": 0, "world": [1,0,0]}]}"#.into(),
            "row 1: `world` has 3 numbers",
        ),
        (
            "projective.json",
            r#"{"nodes": [{"index": 0, "world": [1,0,0,1, 0,1,0,0, 0,0,1,0, 0,0,0,1]}]}"#.into(),
            "row 1: `world` is not affine",
        ),
        ("garbage.json", "{ not json".into(), "not a dump's JSON"),
        (
            "bad.csv",
            "index,path\n0,x\n".into(),
            "m0 … m15 are missing",
        ),
    ];
    for (name, text, says) in cases {
        let file = write(name, &text);
        let (code, out, err) = common::orrery(&["compare", scene, &file]);
        assert_eq!(code, Some(2), "{name}: {out}{err}");
        assert!(
            err.contains(name) && err.contains(says),
            "{name}: expected {says:?}, got {err}"
        );
    }
}

#[test]
fn frames_are_matched_by_time() {
    let scene = "builtin:robot_arm";
    let mut all = Vec::new();
    for (k, t) in [(0, "0"), (1, "0.03333333333333333")] {
        for mut r in rows(&dump(&[scene, "--backend", "f64", "--time", t])) {
            r["time"] = serde_json::json!(k as f64 / 30.0);
            all.push(r);
        }
    }
    let file = write("frames.json", &nodes_json(&all));
    let (code, out, err) =
        common::orrery(&["compare", scene, &file, "--frames", "0..2", "--fps", "30"]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.contains("frames: 2"), "{out}");
    // A frame not asked for, and rows without a time, are refused.
    let (code, _, err) =
        common::orrery(&["compare", scene, &file, "--frames", "0..1", "--fps", "30"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("is not one of the frames compared"), "{err}");
    let plain = write("plain.json", &dump(&[scene, "--backend", "f64"]));
    let (code, _, err) = common::orrery(&["compare", scene, &plain, "--frames", "0..2"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("no `time`; with --frames every row needs one"),
        "{err}"
    );
}

/// The reference worlds and orrery's bounds of a static scene.
fn truth(scene: &str) -> (Vec<DAffine3>, Vec<[[f64; 4]; 3]>) {
    let s = if let Some(name) = scene.strip_prefix("builtin:") {
        orrery::scene::builtin::load(name).unwrap()
    } else {
        orrery::scene::load(std::path::Path::new(scene), &Default::default()).unwrap()
    };
    let f = flat::flatten(&s);
    let w = cpu::propagate_f64(&f.parent, &f.local);
    let b = compare::error_bounds(&f.parent, &f.local, &w, &[]);
    (w, b)
}

/// `compare`'s exit status with slot `slot` of the f64 dump moved by `d`
/// along x (`rotate`: turned by angle `d` about +Z instead).
fn verdict(scene: &str, base: &[serde_json::Value], slot: usize, d: f64, rotate: bool) -> i32 {
    let mut r = base.to_vec();
    let k = r
        .iter()
        .position(|x| x["index"].as_u64() == Some(slot as u64))
        .unwrap();
    let m: Vec<f64> = r[k]["world"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let mut a = DAffine3::from_mat4(glam::DMat4::from_cols_slice(&m));
    if rotate {
        a.matrix3 = glam::DMat3::from_quat(DQuat::from_rotation_z(d)) * a.matrix3;
    } else {
        a.translation += DVec3::X * d;
    }
    r[k]["world"] = serde_json::json!(glam::DMat4::from(a).to_cols_array());
    let file = write(&format!("sens_{slot}.json"), &nodes_json(&r));
    let (code, out, err) = common::orrery(&["compare", scene, &file, "--animation", "none"]);
    assert!(matches!(code, Some(0 | 1)), "{out}{err}");
    code.unwrap()
}

#[test]
fn the_check_fails_at_twice_its_bound_and_passes_at_half() {
    let aniso = write("aniso.ron", common::ANISOTROPIC);
    for (scene, slots) in [
        (
            "builtin:robot_arm",
            vec![(0usize, "root"), (5, "mid-tree"), (usize::MAX, "leaf")],
        ),
        (aniso.as_str(), vec![(2, "under scale (100, 1, 0.01)")]),
    ] {
        let base = rows(&dump(&[scene, "--backend", "f64", "--animation", "none"]));
        let (worlds, bounds) = truth(scene);
        for (slot, what) in slots {
            let slot = slot.min(worlds.len() - 1);
            let r = compare::slot_errors_f64(&worlds[slot], &bounds[slot], &worlds[slot]);
            for (tol, rotate, metric) in [
                (r.position_tol, false, "position"),
                (r.rotation_tol, true, "angle"),
            ] {
                if tol == 0.0 {
                    // An exact entry (0 at the root): any move fails.
                    assert_eq!(verdict(scene, &base, slot, 1e-12, rotate), 1);
                    println!(
                        "sensitivity: {scene} {what} (slot {slot}) {metric}: exact, fails from any move"
                    );
                    continue;
                }
                if !tol.is_finite() || tol > 0.1 {
                    continue;
                }
                assert_eq!(
                    verdict(scene, &base, slot, 2.0 * tol, rotate),
                    1,
                    "{scene} {what} slot {slot}: {metric} moved by 2× its bound {tol:.3e} passed"
                );
                assert_eq!(
                    verdict(scene, &base, slot, 0.5 * tol, rotate),
                    0,
                    "{scene} {what} slot {slot}: {metric} moved by ½ its bound {tol:.3e} failed"
                );
                // The smallest move that fails, in ulps (f32) of the entry.
                let (mut lo, mut hi) = (0.5 * tol, 2.0 * tol);
                for _ in 0..8 {
                    let mid = 0.5 * (lo + hi);
                    if verdict(scene, &base, slot, mid, rotate) == 1 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                let entry = if rotate {
                    1.0
                } else {
                    worlds[slot].translation.x.abs().max(1e-30)
                };
                let ulp = (entry as f32).next_up() as f64 - entry as f32 as f64;
                println!(
                    "sensitivity: {scene} {what} (slot {slot}) {metric}: fails from {hi:.3e} ({:.1} ulps of the entry {entry:.3})",
                    hi / ulp
                );
            }
        }
    }
}

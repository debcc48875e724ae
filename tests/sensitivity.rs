//! How sensitive `validate` is, through the command and on the GPU's own
//! worlds: the test hook `ORRERY_TEST_PERTURB_GPU` moves one entry of one
//! slot's GPU world by a number of ulps before the check. At a root, a
//! mid-tree slot and a leaf of the robot arm, and under scale (100, 1,
//! 0.01), a move of 2× the rigorous bound fails (exit 1, the slot named),
//! one of ½ passes, and the smallest move that fails is reported in ulps of
//! the entry. The same holds for `--strict` and the probabilistic bound,
//! tighter than the rigorous one at the leaf of a 400-deep chain, where a
//! move between the two fails `--strict` and passes the default check. A
//! bad hook exits 2.

mod common;

use std::process::Command;

use orrery::{compare, cpu, flat};

/// `validate SCENE --animation none` (and `--strict`) with the hook set:
/// exit status, stdout and stderr.
fn validate(scene: &str, hook: &str, layer: bool, strict: bool) -> (Option<i32>, String, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_orrery"));
    if layer {
        c.arg("--validation");
    }
    c.args(["validate", scene, "--animation", "none"]);
    if strict {
        c.arg("--strict");
    }
    let o = c
        .env("ORRERY_TEST_PERTURB_GPU", hook)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run orrery");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// The f32 ulp of `x`.
fn ulp(x: f64) -> f64 {
    let x = (x as f32).abs();
    (x.next_up() - x) as f64
}

#[test]
fn the_gpu_check_fails_at_twice_its_bound_and_passes_at_half() {
    if common::gpu_skipped("validate's sensitivity") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("orrery-sensitivity-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let aniso = dir.join("aniso.ron");
    std::fs::write(&aniso, common::ANISOTROPIC).unwrap();
    let aniso = aniso.to_str().unwrap();
    let chain = dir.join("chain.ron");
    std::fs::write(&chain, common::chain_ron(400, 7)).unwrap();
    let chain = chain.to_str().unwrap();
    // The perturbed run, once under the validation layer.
    let (code, out, err) = validate("builtin:robot_arm", "5:0:3:100000", true, false);
    assert_eq!(code, Some(1), "{out}\n{err}");
    assert!(common::validated(&err), "{err}");
    assert!(err.contains("test hook ORRERY_TEST_PERTURB_GPU"), "{err}");
    assert!(
        out.contains("gpu: FAIL") && out.contains("at slot 5"),
        "{out}"
    );
    assert!(out.contains("cpu-f32: PASS"), "{out}");
    for (scene, slots) in [
        (
            "builtin:robot_arm",
            vec![(0usize, "root"), (5, "mid-tree"), (usize::MAX, "leaf")],
        ),
        (aniso, vec![(2, "under scale (100, 1, 0.01)")]),
        (chain, vec![(399, "leaf of a 400-deep chain")]),
    ] {
        let s = if let Some(name) = scene.strip_prefix("builtin:") {
            orrery::scene::builtin::load(name).unwrap()
        } else {
            orrery::scene::load(std::path::Path::new(scene), &Default::default()).unwrap()
        };
        let f = flat::flatten(&s);
        let worlds = cpu::propagate_f64(&f.parent, &f.local);
        let rigorous = compare::error_bounds(&f.parent, &f.local, &worlds, &[]);
        let probable = compare::probable_bounds(&f.parent, &f.local, &worlds, &[], &rigorous);
        for (slot, what) in slots {
            for (strict, bounds) in [(false, &rigorous), (true, &probable)] {
                sensitivity(scene, slot, what, &worlds, bounds, strict, &rigorous);
            }
        }
    }
    // A bad hook, or one past the scene, exits 2.
    for bad in ["5:3:0:1", "x", "999:0:0:1"] {
        let (code, _, err) = validate("builtin:robot_arm", bad, false, false);
        assert_eq!(code, Some(2), "hook {bad:?}: {err}");
        assert!(err.contains("ORRERY_TEST_PERTURB_GPU"), "{err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

type Rows = [[f64; 4]; 3];

/// At `slot` of `scene`, the translation's x and the first column's largest
/// entry moved by 2× and ½ `bounds` (the rigorous, or the probabilistic
/// under `strict`), and the smallest failing move bisected. Where the
/// probabilistic bound is under half the rigorous one, a move of twice it
/// fails `--strict` and passes the default check.
fn sensitivity(
    scene: &str,
    slot: usize,
    what: &str,
    worlds: &[glam::DAffine3],
    bounds: &[Rows],
    strict: bool,
    rigorous: &[Rows],
) {
    let check = if strict { "--strict" } else { "default" };
    {
        {
            let slot = slot.min(worlds.len() - 1);
            let r = compare::slot_errors_f64(&worlds[slot], &bounds[slot], &worlds[slot]);
            let m = worlds[slot].matrix3;
            // The translation's x, and the largest entry of the first
            // column: moving it by δ changes that column's length by
            // δ·|m_r0|/‖c₀‖, so 2× the column's scale bound in that measure
            // must fail.
            let row = (0..3)
                .max_by(|&a, &b| m.x_axis[a].abs().total_cmp(&m.x_axis[b].abs()))
                .unwrap();
            let c0 = m.x_axis.length();
            // The first column's scale bound (`slot_errors` reports the
            // column nearest its own bound, of no use at zero error).
            let c0_tol = (0..3)
                .map(|r| bounds[slot][r][0].powi(2))
                .sum::<f64>()
                .sqrt();
            for (entry_row, col, bound, value, metric) in [
                (0, 3, r.position_tol, worlds[slot].translation.x, "position"),
                (
                    row,
                    0,
                    c0_tol * c0 / m.x_axis[row].abs(),
                    m.x_axis[row],
                    "linear entry",
                ),
            ] {
                let ulps_of = |d: f64| (d / ulp(value)).ceil() as i64;
                let run = |k: i64| {
                    let (code, out, err) = validate(
                        scene,
                        &format!("{slot}:{entry_row}:{col}:{k}"),
                        false,
                        strict,
                    );
                    assert!(matches!(code, Some(0 | 1)), "{out}\n{err}");
                    (code == Some(1), out)
                };
                if bound == 0.0 {
                    // An exact entry: one ulp fails.
                    assert!(
                        run(1).0,
                        "{scene} {what} (slot {slot}) {metric}: exact, yet 1 ulp passed"
                    );
                    println!(
                        "sensitivity (GPU): {scene} {what} (slot {slot}) {metric}: exact, fails from 1 ulp"
                    );
                    continue;
                }
                let (twice, half) = (ulps_of(2.0 * bound), ulps_of(0.5 * bound) - 1);
                let (failed, out) = run(twice);
                assert!(
                    failed && out.contains(&format!("at slot {slot}")),
                    "{scene} {what} (slot {slot}) {metric}: moved by {twice} ulps, 2× its bound {bound:.3e}, and passed:\n{out}"
                );
                if half >= 1 {
                    let (failed, out) = run(half);
                    assert!(
                        !failed,
                        "{scene} {what} (slot {slot}) {metric}: moved by {half} ulps, ½ its bound {bound:.3e}, and failed:\n{out}"
                    );
                }
                // The smallest move that fails, by bisection in ulps.
                let (mut lo, mut hi) = (half.max(0), twice);
                while hi - lo > 1.max(hi / 64) {
                    let mid = (lo + hi) / 2;
                    if run(mid).0 {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                println!(
                    "sensitivity (GPU, {check}): {scene} {what} (slot {slot}) {metric} ({entry_row}, {col}) = {value:.4}: fails from {hi} ulps (bound {:.1} ulps)",
                    bound / ulp(value)
                );
                // Between the bounds: `--strict` catches what the default
                // check lets pass.
                let loose = rigorous[slot][entry_row][col];
                if strict && 2.0 * bound < 0.5 * loose {
                    let k = ulps_of(2.0 * bound);
                    let (code, out, err) = validate(
                        scene,
                        &format!("{slot}:{entry_row}:{col}:{k}"),
                        false,
                        false,
                    );
                    assert_eq!(
                        code,
                        Some(0),
                        "{scene} {what} (slot {slot}) {metric}: moved by {k} ulps, under the rigorous bound, and the default check failed:\n{out}\n{err}"
                    );
                    println!(
                        "sensitivity (GPU): {scene} {what} (slot {slot}) {metric}: {k} ulps fails --strict and passes the default check (rigorous bound {:.1} ulps)",
                        loose / ulp(value)
                    );
                }
            }
        }
    }
}

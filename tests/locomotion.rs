//! Locomotion by speed (`orrery::bind::locomotion`, `bind::travel`): the
//! blend space's weights and phase rate against hand computations; a
//! travelling cell's local in f64 and in the GPU's f32 formula with its
//! bound; `scenes/fox_locomotion.ron`'s cells walking forward at their path
//! speeds with the blend of that speed; `validate` on it through the command
//! line; and bad locomotion grids refused, naming the problem.

mod common;

use glam::{DAffine3, DQuat, DVec3};
use orrery::{
    bind::{
        Binding, Keys,
        locomotion::{self, Gait},
        mix::MixSpec,
        travel::Traveller,
    },
    cpu, flat,
    scene::{LoadOptions, ron::load_ron_str},
};

fn gait(clip: usize, speed: f64, duration: f64) -> Gait {
    Gait {
        clip,
        speed,
        heading: DVec3::Z,
        duration,
    }
}

#[track_caller]
fn near(what: &str, expected: f64, actual: f64) {
    assert!(
        (expected - actual).abs() < 1e-12,
        "{what}: expected {expected}, actual {actual}"
    );
}

#[test]
fn the_blend_space_brackets_the_speed_and_matches_the_stride() {
    let gaits = [gait(0, 0.0, 3.4), gait(1, 100.0, 0.7), gait(2, 260.0, 1.2)];
    // Between idle and walk: weights by speed; the phase is the walk's, at
    // its natural rate (S = w·s = v).
    let b = locomotion::blend_at(&gaits, 25.0);
    near("idle weight at 25", 0.75, b.weights[0]);
    near("walk weight at 25", 0.25, b.weights[1]);
    near("run weight at 25", 0.0, b.weights[2]);
    near("rate at 25", 1.0, b.rate);
    near("cycle at 25", 0.7, b.cycle);
    // Walk to run: w = (180 − 100) / 160 = 0.5; D = 0.95, S = 180.
    let b = locomotion::blend_at(&gaits, 180.0);
    near("walk weight at 180", 0.5, b.weights[1]);
    near("run weight at 180", 0.5, b.weights[2]);
    near("cycle at 180", 0.95, b.cycle);
    near("rate at 180", 1.0, b.rate);
    // Past the fastest: the run alone, played faster.
    let b = locomotion::blend_at(&gaits, 390.0);
    near("run weight at 390", 1.0, b.weights[2]);
    near("rate at 390", 1.5, b.rate);
    // Standing: the idle alone.
    let b = locomotion::blend_at(&gaits, 0.0);
    near("idle weight at 0", 1.0, b.weights[0]);
}

#[test]
fn a_traveller_turns_about_the_centre_in_f64_and_f32_within_its_bound() {
    let x = Traveller {
        slot: 0,
        translation: DVec3::new(120.0, 0.0, 0.0),
        rotation: DQuat::IDENTITY,
        scale: DVec3::ONE,
    };
    // A quarter turn: R_y(π/2) maps +X to −Z.
    let l = x.local_at(0.25);
    let want = DAffine3::from_rotation_translation(
        DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2),
        DVec3::new(0.0, 0.0, -120.0),
    );
    let d = (l.translation - want.translation).length();
    assert!(d < 1e-12, "a quarter turn: expected {want:?}, actual {l:?}");
    for turn in [0.0, 0.125, 0.25, 0.5, 0.731, 0.999_999] {
        let g = x.gpu(turn);
        // The GPU pass is given time 1: its phase is the record's turn.
        let got = Traveller::local_f32(&g, 1.0).to_daffine();
        let want = x.local_at(turn);
        let e = x.error(turn);
        let dt = (got.translation - want.translation).abs().max_element();
        assert!(
            dt <= e.translation,
            "turn {turn}: translation off by {dt:.3e}, bound {:.3e}",
            e.translation
        );
        for j in 0..3 {
            let dc = (got.matrix3.col(j) - want.matrix3.col(j))
                .abs()
                .max_element();
            assert!(
                dc <= e.linear[j],
                "turn {turn}: column {j} off by {dc:.3e}, bound {:.3e}",
                e.linear[j]
            );
        }
    }
}

fn fox_locomotion() -> orrery::scene::Scene {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/fox_locomotion.ron");
    orrery::scene::load(&path, &LoadOptions::default()).expect("load fox_locomotion.ron")
}

/// Every cell walks forward (the way it faces) at its ring's path speed,
/// and its layers' weights are the blend of that speed.
#[test]
fn fox_locomotion_cells_walk_forward_at_their_speed_with_its_blend() {
    let scene = fox_locomotion();
    let f = flat::flatten(&scene);
    let gaits = locomotion::gaits(&scene, &f).expect("gaits");
    let names: Vec<&str> = gaits
        .iter()
        .map(|g| scene.clips[g.clip].name.as_deref().unwrap())
        .collect();
    assert_eq!(names, ["fox/Survey", "fox/Walk", "fox/Run"]);
    assert_eq!(gaits[0].speed, 0.0, "Survey stands");
    assert!(
        gaits[1].speed > 50.0 && gaits[2].speed > 1.5 * gaits[1].speed,
        "{gaits:?}"
    );
    let spec = MixSpec {
        layers: Vec::new(),
        mode: orrery::anim::blend::BlendMode::Slerp,
        locomotion: true,
    };
    let (b, _) = Binding::mixed(&scene, &f, &spec, None, Keys::Full).expect("bind");
    let travel = b.travel.as_ref().expect("travellers");
    let control = &travel.control;
    assert_eq!(travel.len(), 1000);
    // At 2 s no ring's schedule has started: every cell walks by speed.
    let (t0, t1) = (2.0f32, 2.001f32);
    let dt = (t1 - t0) as f64;
    let frame = control.frame(t0);
    let placements = f.placement_time.len();
    for (i, cell) in control.cells.iter().enumerate() {
        let (a, c) = (
            travel.local_f64(i, t0 as f64),
            travel.local_f64(i, t1 as f64),
        );
        let step = (c.translation - a.translation) / dt;
        let facing = a.matrix3 * DVec3::Z;
        let v = control.cell_speed(i, t0);
        assert!(
            step.dot(facing) >= 0.99 * v && step.length() <= 1.01 * v + 1e-9,
            "slot {}: moves {step:?} at {v} units/s, facing {facing:?}",
            cell.traveller.slot
        );
        // Its layers carry its speed's blend, the moving gaits one phase.
        if i % 97 == 0 {
            let p = cell.placement as usize;
            let want = locomotion::blend_at(&gaits, v);
            for (l, w) in want.weights.iter().enumerate() {
                let got = frame.weight[l * placements + p];
                assert!(
                    (got - w).abs() < 1e-9,
                    "placement {p} at {v}: layer {l} weight {got}, expected {w}"
                );
            }
            let phase = |l: usize| frame.tau[l * placements + p] / gaits[l].duration;
            assert!(
                (phase(1) - phase(2)).abs() < 1e-12,
                "placement {p}: Walk at phase {}, Run at {}",
                phase(1),
                phase(2)
            );
        }
    }
    // The f32 CPU locals of the cells are the travellers' f32 formula.
    let rest = cpu::locals_f32(&f.local);
    let l32 = b.locals_f32(&rest, 2.0);
    let g = control.gpu_travellers(&control.frame(2.0));
    let want = Traveller::local_f32(&g[5], 1.0);
    let slot = control.cells[5].traveller.slot as usize;
    assert_eq!(l32[slot], want, "slot {slot}");
}

/// `validate` checks the travelling, blended foxes (slots and skinned
/// vertices) on the GPU and the CPU against f64, in both blend modes and
/// with dual quaternions.
#[test]
fn validate_checks_fox_locomotion_through_the_command_line() {
    if common::gpu_skipped("validate fox_locomotion") {
        return;
    }
    // Near 9.6 s: the travel's f32 error grows with time (this frame
    // failed while the travellers' bounds went unread); at 4.1 s four rings
    // fade to Survey.
    for (extra, frames) in [
        (&["--blend-mode", "nlerp"][..], "286..289"),
        (&["--skinning", "dual-quaternion"][..], "122..125"),
    ] {
        let mut args = vec![
            "--validation",
            "validate",
            "scenes/fox_locomotion.ron",
            "--frames",
            frames,
            "--fps",
            "30",
        ];
        args.extend(extra);
        let (code, out, err) = common::orrery(&args);
        assert_eq!(code, Some(0), "{extra:?}:\n{out}\n{err}");
        assert!(common::validated(&err), "{extra:?}: {err}");
        for line in ["gpu: PASS", "gpu vertices: PASS"] {
            assert!(out.contains(line), "{extra:?}: no {line:?}:\n{out}");
        }
        assert!(out.contains("4 blended layers"), "{out}");
        assert!(out.contains("feet locked: 4000 feet"), "{out}");
    }
}

/// `info` reports the gaits and the foot skate of what is drawn.
#[test]
fn info_reports_the_gaits_and_the_drawn_foot_skate() {
    let (code, out, err) = common::orrery(&["info", "scenes/fox_locomotion.ron"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        out.contains("locomotion: 3 gaits by ground speed: fox/Survey 0.0 units/s"),
        "{out}"
    );
    let skates: Vec<f64> = out
        .lines()
        .filter_map(|l| l.split("foot skate ").nth(1))
        .filter_map(|r| r.split(' ').next()?.parse().ok())
        .collect();
    assert!(skates.len() >= 3, "{out}");
    assert!(
        skates.iter().all(|s| s.is_finite() && *s >= 0.0),
        "{skates:?}"
    );
    // The drawn crowd, feet locked, at each gait's speed and between: where
    // the body walks or runs (over 40 units/s), planted feet stay put; the
    // same rings unlocked slide by a third or more of the body's speed.
    let number = |l: &str, before: &str| -> f64 {
        let r = l.split(before).nth(1).expect(before);
        r.trim_start_matches('(')
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let rings: Vec<(f64, f64, f64)> = out
        .lines()
        .filter(|l| l.contains("with feet locked"))
        .map(|l| {
            (
                number(l, "body "),
                number(l, "foot skate "),
                number(l, "locked ("),
            )
        })
        .collect();
    assert_eq!(rings.len(), 5, "{out}");
    let moving: Vec<_> = rings.iter().filter(|r| r.0 > 40.0).collect();
    assert_eq!(moving.len(), 4, "{out}");
    for (body, locked, unlocked) in moving {
        assert!(
            *locked <= 0.05 && *unlocked >= 0.3,
            "at {body} units/s: skate expected ≤ 0.05 locked (≥ 0.3 unlocked), actual {locked} ({unlocked}):\n{out}"
        );
    }
}

/// `--no-foot-lock` asks for a locomotion grid, and says so.
#[test]
fn no_foot_lock_without_locomotion_exits_2() {
    let (code, _, err) = common::orrery(&["dump", "scenes/foxes.ron", "--no-foot-lock"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--no-foot-lock: the scene has no locomotion grid"),
        "{err}"
    );
}

fn grid(extra: &str) -> String {
    format!(
        r#"(
    nodes: [
        (name: "body"),
        (name: "crowd", grid: (prototype: "body", count: (10, 1), spacing: (2, 2), {extra})),
    ],
    roots: ["crowd"],
)"#
    )
}

/// A locomotion grid that cannot walk its rings is refused, naming the
/// file, the node and the problem.
#[test]
fn bad_locomotion_grids_are_refused() {
    for (extra, says) in [
        (
            "locomotion: (clips: [0], speed: (1, 2))",
            "locomotion needs `layout: Rings`",
        ),
        (
            "layout: Rings, random_yaw: true, locomotion: (clips: [0], speed: (1, 2))",
            "leave random_yaw out",
        ),
        (
            "layout: Rings, speed: (1, 2), locomotion: (clips: [0], speed: (1, 2))",
            "leave `speed` out",
        ),
        (
            "layout: Rings, locomotion: (clips: [0], speed: (3, 2))",
            "is not a range",
        ),
        (
            "layout: Rings, locomotion: (clips: [], speed: (1, 2))",
            "locomotion blends 1 to 8 clips; 0 given",
        ),
    ] {
        let text = grid(extra);
        let e = load_ron_str("test.ron", &text)
            .err()
            .unwrap_or_else(|| panic!("{extra}: loaded"))
            .to_string();
        assert!(
            e.starts_with("test.ron: ") && e.contains("crowd") && e.contains(says),
            "{extra}: expected {says:?}, got {e:?}"
        );
    }
}

/// The foot lock's corrections are a function of the time and the
/// controls' inputs: the same on a warm cache as on a cold one, and
/// recomputed from the time the window changes the crowd's speed (less the
/// lock's look-ahead, `SPAN` grid steps).
#[test]
fn foot_lock_frames_follow_the_controls_not_the_cache() {
    use orrery::bind::foot_lock::{GRID, LockFrame};
    let scene = fox_locomotion();
    let f = flat::flatten(&scene);
    let spec = MixSpec {
        layers: Vec::new(),
        mode: orrery::anim::blend::BlendMode::Slerp,
        locomotion: true,
    };
    let bind = || {
        let (mut b, _) = Binding::mixed(&scene, &f, &spec, None, Keys::Full).expect("bind");
        assert_eq!(
            b.lock_feet(&scene, &f),
            Ok(true),
            "the foxes have feet to lock"
        );
        b
    };
    let (warm, cold) = (bind(), bind());
    let lock = |b: &Binding, t: f32| b.foot_lock.as_ref().unwrap().frame(t);
    let same = |a: &LockFrame, b: &LockFrame| a == b;
    let change = 3.0;
    let early_t = (change - 2.0 * orrery::bind::foot_lock::SPAN as f64 * GRID).max(0.0) as f32;
    let early = lock(&warm, early_t);
    let before = lock(&warm, 3.5);
    assert!(before.locked() > 0, "no foot locked at 3.5 s");
    assert!(
        before.records.iter().any(|r| !r.is_identity()),
        "locked feet correct their joints"
    );
    for b in [&warm, &cold] {
        b.travel.as_ref().unwrap().control.set_factor(change, 0.5);
    }
    let after = lock(&warm, 3.5);
    assert!(
        !same(&after, &before),
        "a slower crowd's feet land elsewhere"
    );
    assert!(
        same(&after, &lock(&cold, 3.5)),
        "warm and cold caches disagree at 3.5 s"
    );
    assert!(
        same(&lock(&warm, early_t), &early),
        "at {early_t} s, before the change and its look-ahead, the lock changed"
    );
}

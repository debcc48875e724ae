//! Root motion (`orrery::bind::root_motion`): a looping clip whose root
//! walks forward and turns moves on across 100 loops, continuous at every
//! loop point, in f64 against the loop motion composed by hand, and in the
//! CPU's f32 and on the GPU within 1e-4 of the distance travelled. Under
//! blended layers: one layer equals the single clip's; two phase-shifted
//! layers travel at the weighted sum of their motions; a crossfade from a
//! walk to a stride twice as long changes the speed without a jump; the
//! GPU's blended roots drift under 1e-4 too. Through the command line,
//! `validate --root-motion` passes, alone and blended, and bad uses exit 2.

mod common;

use glam::{DAffine3, DQuat, DVec3, DVec4};
use orrery::{
    anim::{
        Channel, Clip, Interpolation, Path, Wrap,
        blend::{BlendMode, Clock, Weight},
    },
    bind::{
        Binding, Keys,
        mix::{LayerSpec, MixSpec},
        root_motion::RootMotion,
    },
    cpu, flat,
    gpu::{Propagator, animate::Animator},
    scene::{Node, Scene},
};

/// A body that walks 2 along +Z and turns 0.3 rad about +Y over a 1 s loop,
/// with a swinging leg.
fn walker() -> Scene {
    walker_with(0.3, 1.0)
}

/// The walker turning `turn` rad a loop, with a second clip, "long", whose
/// stride (and turn) is `long` times as long.
fn walker_with(turn: f64, long: f64) -> Scene {
    let mut body = Node::new(
        Some("body".into()),
        common::trs(DVec3::ZERO, DQuat::IDENTITY, DVec3::ONE),
    );
    body.children = vec![1];
    let leg = Node::new(
        Some("leg".into()),
        common::trs(DVec3::new(0.0, -1.0, 0.0), DQuat::IDENTITY, DVec3::ONE),
    );
    let mut s = common::scene(vec![body, leg], vec![0]);
    let q = |a: f64| {
        let q = DQuat::from_rotation_y(a);
        DVec4::new(q.x, q.y, q.z, q.w)
    };
    let qx = |a: f64| {
        let q = DQuat::from_rotation_x(a);
        DVec4::new(q.x, q.y, q.z, q.w)
    };
    let ch = |node, path, keys: Vec<(f64, DVec4)>| Channel {
        node,
        path,
        interpolation: Interpolation::Linear,
        times: keys.iter().map(|k| k.0).collect(),
        values: keys.iter().map(|k| k.1).collect(),
        fit: None,
    };
    let clip = |name: &str, k: f64| {
        let mut channels = vec![ch(
            0,
            Path::Translation,
            vec![
                (0.0, DVec4::new(0.0, 0.0, 0.0, 0.0)),
                (0.5, DVec4::new(0.1, 0.05, k, 0.0)),
                (1.0, DVec4::new(0.0, 0.0, 2.0 * k, 0.0)),
            ],
        )];
        if turn != 0.0 {
            channels.push(ch(
                0,
                Path::Rotation,
                vec![(0.0, q(0.0)), (1.0, q(k * turn))],
            ));
        }
        channels.push(ch(
            1,
            Path::Rotation,
            vec![(0.0, qx(-0.4)), (0.5, qx(0.4)), (1.0, qx(-0.4))],
        ));
        Clip::new(Some(name.into()), channels, Wrap::Loop)
    };
    s.clips = vec![clip("stride", 1.0), clip("long", long)];
    s
}

/// The walker bound with blended `layers` and root motion.
fn blended(s: &Scene, layers: Vec<LayerSpec>, mode: BlendMode) -> (flat::Flat, Binding) {
    let f = flat::flatten(s);
    let spec = MixSpec {
        layers,
        mode,
        locomotion: false,
    };
    let mut b = Binding::mixed(s, &f, &spec, None, Keys::Full)
        .expect("bind")
        .0;
    let rm = RootMotion::new(s, &f, &b)
        .expect("root motion")
        .expect("the body travels");
    b.root_motion = Some(Box::new(rm));
    (f, b)
}

/// `clip` at `weight`, its clock starting at `start`.
fn layer(clip: usize, weight: f64, start: f64) -> LayerSpec {
    LayerSpec {
        weight: Weight::constant(weight),
        clock: Clock::From(start),
        ..LayerSpec::clip(clip)
    }
}

/// The largest entry of `a − b` (translation and linear part).
fn off(a: DAffine3, b: DAffine3) -> f64 {
    (a.translation - b.translation).abs().max_element().max(
        (a.matrix3 - b.matrix3)
            .abs()
            .to_cols_array()
            .iter()
            .fold(0.0f64, |m, &x| m.max(x)),
    )
}

fn bound(s: &Scene) -> (flat::Flat, Binding) {
    bound_clip(s, 0)
}

fn bound_clip(s: &Scene, clip: usize) -> (flat::Flat, Binding) {
    let f = flat::flatten(s);
    let mut b = Binding::new(s, &f, clip, None).expect("bind").0;
    let rm = RootMotion::new(s, &f, &b)
        .expect("root motion")
        .expect("the body travels");
    b.root_motion = Some(Box::new(rm));
    (f, b)
}

#[test]
fn a_looping_walk_moves_on_for_100_loops_in_f64() {
    let s = walker();
    let (f, b) = bound(&s);
    let rm = b.root_motion.as_ref().unwrap();
    assert_eq!(rm.roots.len(), 1);
    let r = rm.roots[0];
    // One loop: yaw 0.3, and Δ = t(1) − R_y(0.3)·t(0) = (0, 0, 2).
    assert!((r.yaw - 0.3).abs() < 1e-12, "yaw {}", r.yaw);
    assert!(
        (r.delta - DVec3::new(0.0, 0.0, 2.0)).length() < 1e-12,
        "Δ {:?}",
        r.delta
    );
    // Dⁿ composed by hand, loop after loop.
    let d =
        DAffine3::from_rotation_translation(DQuat::from_rotation_y(0.3), DVec3::new(0.0, 0.0, 2.0));
    let mut m = DAffine3::IDENTITY;
    let plain = Binding::new(&s, &f, 0, None).unwrap().0;
    for n in 1..=100 {
        m = d * m;
        let t = n as f64 + 0.25;
        let want = m * plain.locals_f64(&s.clips, &f, 0.25)[0];
        let got = b.locals_f64(&s.clips, &f, t)[0];
        let e = (got.translation - want.translation).length()
            + (got.matrix3 - want.matrix3)
                .abs()
                .to_cols_array()
                .iter()
                .fold(0.0f64, |a, &x| a.max(x));
        assert!(
            e < 1e-9,
            "loop {n}: off by {e:.3e}: expected {want:?}, actual {got:?}"
        );
        // Continuous across the loop point.
        let (before, after) = (
            b.locals_f64(&s.clips, &f, n as f64 - 1e-9)[0],
            b.locals_f64(&s.clips, &f, n as f64 + 1e-9)[0],
        );
        let jump = (after.translation - before.translation).length();
        assert!(jump < 1e-6, "loop point {n}: the root jumps by {jump:.3e}");
    }
}

#[test]
fn the_f32_and_gpu_roots_drift_under_1e4_of_the_distance_after_100_loops() {
    let s = walker();
    let (f, b) = bound(&s);
    drift_after_100_loops("one clip", &s, &f, &b);
}

/// At 100.25 s (100 loops and a quarter), every slot of the CPU's f32
/// and the GPU's worlds lies within 1e-4 of the distance travelled (2 a
/// loop, along a circle as it turns) of the f64 reference.
fn drift_after_100_loops(what: &str, s: &Scene, f: &flat::Flat, b: &Binding) {
    let t = 100.25f32;
    let truth = cpu::propagate_f64(&f.parent, &b.locals_f64(&s.clips, f, t as f64));
    let travelled = 2.0 * t as f64;
    let rest = cpu::locals_f32(&f.local);
    let l32 = b.locals_f32(&rest, t);
    let drift = (l32[0].to_daffine().translation - truth[0].translation).length();
    assert!(
        drift < 1e-4 * travelled,
        "{what}, f32: drift {drift:.3e} over {travelled:.3} travelled"
    );
    println!("{what}: f32 root after 100 loops: drift {drift:.3e} over {travelled} travelled");
    common::with_gpu("root motion after 100 loops", |ctx| {
        let p = Propagator::new(ctx, &f.parent, &f.level_offsets, &rest).unwrap();
        let a = Animator::new(ctx, b, p.locals_buffer()).unwrap();
        let worlds = p.run_checked_frame(ctx, Some((&a, t))).map(|r| r.1);
        a.destroy(ctx);
        p.destroy(ctx);
        for (i, (g, w)) in worlds.unwrap().iter().zip(&truth).enumerate() {
            let drift = (g.to_daffine().translation - w.translation).length();
            println!(
                "{what}: GPU slot {i} after 100 loops: drift {drift:.3e} over {travelled} travelled"
            );
            assert!(
                drift < 1e-4 * travelled,
                "{what}, GPU slot {i}: drift {drift:.3e} over {travelled:.3} travelled"
            );
        }
    });
}

const WALKER: &str = r#"(
    nodes: [
        (name: "body", children: ["leg"]),
        (name: "leg", translation: (0, -1, 0)),
    ],
    roots: ["body"],
    clips: [(
        name: "stride",
        wrap: Loop,
        channels: [
            (node: "body", translation: Linear([(0, (0, 0, 0)), (0.5, (0.1, 0.05, 1)), (1, (0, 0, 2))])),
            (node: "body", rotation: Linear([
                (0, AxisAngle(axis: (0, 1, 0), degrees: 0)),
                (1, AxisAngle(axis: (0, 1, 0), degrees: 17)),
            ])),
            (node: "leg", rotation: Linear([
                (0, AxisAngle(axis: (1, 0, 0), degrees: -20)),
                (0.5, AxisAngle(axis: (1, 0, 0), degrees: 20)),
                (1, AxisAngle(axis: (1, 0, 0), degrees: -20)),
            ])),
        ],
    )],
)"#;

/// `validate --root-motion` checks 100 loops' worth of frames, and 100 of
/// two phase-shifted layers; times past an hour, and a locomotion grid,
/// exit 2; where no clip moves its root it warns.
#[test]
fn validate_root_motion_through_the_command_line() {
    let dir = std::env::temp_dir().join(format!("orrery-root-motion-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("walker.ron");
    std::fs::write(&file, WALKER).unwrap();
    let file = file.to_str().unwrap();
    if !common::gpu_skipped("validate --root-motion") {
        let (code, out, err) = common::orrery(&[
            "--validation",
            "validate",
            file,
            "--root-motion",
            "--frames",
            "0..5",
            "--fps",
            "0.049",
        ]);
        assert_eq!(code, Some(0), "{out}\n{err}");
        assert!(common::validated(&err), "{err}");
        assert!(out.contains("gpu: PASS"), "{out}");
    }
    if !common::gpu_skipped("validate --root-motion --blend") {
        let (code, out, err) = common::orrery(&[
            "--validation",
            "validate",
            file,
            "--root-motion",
            "--blend",
            "stride:0.5,stride:0.5@0.3",
            "--frames",
            "0..7",
            "--fps",
            "0.0687",
        ]);
        assert_eq!(code, Some(0), "{out}\n{err}");
        assert!(common::validated(&err), "{err}");
        assert!(out.contains("gpu: PASS"), "{out}");
    }
    let (code, _, err) = common::orrery(&[
        "dump",
        file,
        "--root-motion",
        "--blend",
        "stride:0.5,stride:0.5",
        "--time",
        "3601",
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("blended root motion is integrated from 0 s"),
        "{err}"
    );
    let (code, _, err) = common::orrery(&["dump", "scenes/fox_locomotion.ron", "--root-motion"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("a locomotion grid travels by its rings"),
        "{err}"
    );
    let (code, _, err) = common::orrery(&[
        "dump",
        "--backend",
        "f64",
        "scenes/gltf/khronos/Fox/glTF-Binary/Fox.glb",
        "--root-motion",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("nothing accumulates"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn one_blended_layer_moves_as_the_single_clip() {
    let s = walker();
    let (f, single) = bound(&s);
    let (_, mixed) = blended(&s, vec![layer(0, 1.0, 0.0)], BlendMode::Slerp);
    for i in 0..=400 {
        let t = i as f64 * 0.25 + 0.01;
        let (a, b) = (
            single.locals_f64(&s.clips, &f, t)[0],
            mixed.locals_f64(&s.clips, &f, t)[0],
        );
        assert!(
            off(a, b) < 1e-9,
            "t = {t}: blended {b:?}, single clip {a:?}, off by {:.3e}",
            off(a, b)
        );
    }
}

/// Two layers of one straight stride, half a weight each, a third of a
/// loop apart: the root is where the two unwrapped strides' mean puts it,
/// `½(M(t) + M(t − 0.3) − M₀)` with `M(τ) = 2⌊τ⌋ + z(τ mod 1)` and `M₀`
/// the loops of 0 s, in both modes,
/// continuous at every wrap of either layer over 100 loops.
#[test]
fn two_phase_shifted_layers_travel_at_their_weighted_motion() {
    let s = walker_with(0.0, 1.0);
    for mode in [BlendMode::Slerp, BlendMode::Nlerp] {
        let (f, b) = blended(&s, vec![layer(0, 0.5, 0.0), layer(0, 0.5, 0.3)], mode);
        let plain = Binding::new(&s, &f, 0, None).unwrap().0;
        let m = |tau: f64| {
            let local = plain.locals_f64(&s.clips, &f, tau.rem_euclid(1.0))[0];
            local.translation.z + 2.0 * tau.div_euclid(1.0)
        };
        for i in 0..=1000 {
            let t = i as f64 * 0.1 + 0.005;
            let got = b.locals_f64(&s.clips, &f, t)[0].translation.z;
            // At 0 s the root is the plain blend: the second layer's loop
            // count there, ⌊−0.3⌋, is the start.
            let want = 0.5 * (m(t) + m(t - 0.3) - 2.0 * (-0.3f64).div_euclid(1.0));
            assert!(
                (got - want).abs() < 1e-9,
                "{mode:?}, t = {t}: root z {got}, expected {want}"
            );
        }
        for n in 1..=100 {
            for wrap in [n as f64, n as f64 + 0.3] {
                let (before, after) = (
                    b.locals_f64(&s.clips, &f, wrap - 1e-9)[0],
                    b.locals_f64(&s.clips, &f, wrap + 1e-9)[0],
                );
                let jump = (after.translation - before.translation).length();
                assert!(
                    jump < 1e-6,
                    "{mode:?}: at {wrap} s the root jumps by {jump:.3e}"
                );
            }
        }
    }
}

/// A crossfade from the stride to one twice as long (and turning twice as
/// far) over 10.5–13.5 s: no jump at any wrap; before it the root moves as
/// the stride alone does, after it a loop moves it as far, and turns it as
/// much, as a loop of the long clip alone.
#[test]
fn a_crossfade_changes_the_root_speed_without_a_jump() {
    let s = walker_with(0.3, 2.0);
    let layers = LayerSpec::crossfade((0, 1.0), (1, 1.0), 10.5, 3.0, false).to_vec();
    let (f, b) = blended(&s, layers, BlendMode::Slerp);
    let at = |t: f64| b.locals_f64(&s.clips, &f, t)[0];
    for i in 0..=2000 {
        let t = i as f64 * 0.01;
        let jump = (at(t + 1e-9).translation - at(t).translation).length();
        assert!(jump < 1e-6, "at {t} s the root jumps by {jump:.3e}");
    }
    let (_, stride) = bound_clip(&s, 0);
    let (_, long) = bound_clip(&s, 1);
    for t in [0.4, 5.2, 10.4] {
        let want = stride.locals_f64(&s.clips, &f, t)[0];
        assert!(
            off(at(t), want) < 1e-9,
            "before the fade, {t} s: {:?}, the stride alone {want:?}",
            at(t)
        );
    }
    let yaw = |m: DAffine3| m.matrix3.z_axis.x.atan2(m.matrix3.z_axis.z);
    let long_at = |t: f64| long.locals_f64(&s.clips, &f, t)[0];
    for t in [14.2, 30.7, 60.1] {
        let (a, b) = (at(t), at(t + 1.0));
        let (la, lb) = (long_at(t - 10.5), long_at(t - 9.5));
        let step = (b.translation - a.translation).length();
        let want = (lb.translation - la.translation).length();
        assert!(
            (step - want).abs() < 1e-9,
            "after the fade, {t} s: a loop moves {step}, the long clip {want}"
        );
        let turn = (yaw(b) - yaw(a)).rem_euclid(std::f64::consts::TAU);
        assert!(
            (turn - 0.6).abs() < 1e-9,
            "after the fade, {t} s: a loop turns {turn} rad"
        );
    }
}

#[test]
fn blended_roots_on_the_gpu_drift_under_1e4_of_the_distance_after_100_loops() {
    let s = walker();
    let (f, b) = blended(
        &s,
        vec![layer(0, 0.5, 0.0), layer(0, 0.5, 0.3)],
        BlendMode::Slerp,
    );
    drift_after_100_loops("two blended layers", &s, &f, &b);
}

/// 1,000 walkers on their own clocks (offsets 0–1 s, speeds 0.8–1.2), two
/// phase-shifted layers, 300 frames: somewhere a frame falls so near a
/// wrap that the f32 clock has wrapped a layer and the f64 one not (before
/// the correction in `blended::motion_f32` that put a root 1.0 off, half a
/// loop's stride, within a tolerance the wrap's jump had widened). Every
/// level's worst position error stays under 1e-4.
#[test]
fn blended_roots_never_lag_a_wrap_in_f32() {
    if common::gpu_skipped("validate --root-motion on a herd") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("orrery-herd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("herd.ron");
    let herd = WALKER
        .replace(r#"roots: ["body"],"#, r#"roots: ["herd"],"#)
        .replacen(
            "nodes: [",
            r#"nodes: [
        (name: "herd", grid: (prototype: "body", count: (40, 25), spacing: (3, 3),
            time_offset: (0, 1), speed: (0.8, 1.2))),"#,
            1,
        );
    std::fs::write(&file, herd).unwrap();
    let (code, out, err) = common::orrery(&[
        "--validation",
        "validate",
        file.to_str().unwrap(),
        "--root-motion",
        "--blend",
        "stride:0.5,stride:0.5@0.3",
        "--frames",
        "0..300",
        "--fps",
        "30",
    ]);
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(common::validated(&err), "{err}");
    let rows: Vec<(&str, f64)> = out
        .lines()
        .filter_map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            (w.len() == 9 && (w[2] == "gpu" || w[2] == "cpu-f32"))
                .then(|| (l, w[3].parse().expect("a position error")))
        })
        .collect();
    assert_eq!(rows.len(), 8, "four levels, two backends:\n{out}");
    for (row, e) in rows {
        assert!(
            e < 1e-4,
            "worst position error {e:.3e} (expected < 1e-4): {row}"
        );
    }
}

//! Blended animation layers (`orrery::anim::blend`, `orrery::bind::mix`):
//! both blend modes against a hand computation on a 3-node chain, in f64,
//! in the CPU's f32 and on the GPU; the rest pose filling; hemisphere flips;
//! additive layers; masks and joint weights; crossfades (endpoints,
//! midpoint, sync); and bad layer specifications through the command line.

mod common;

use std::process::Command;

use glam::{DAffine3, DQuat, DVec3, DVec4};
use orrery::{
    anim::{
        Channel, Clip, Interpolation, Path, Wrap,
        blend::{BlendMode, Clock, Weight},
    },
    bind::{
        Binding, Keys,
        mix::{LayerSpec, MixSpec},
    },
    cpu, flat,
    gpu::{Propagator, animate::Animator},
    scene::{Node, Scene},
};

fn channel(node: u32, path: Path, keys: &[(f64, DVec4)]) -> Channel {
    Channel {
        node,
        path,
        interpolation: Interpolation::Linear,
        times: keys.iter().map(|k| k.0).collect(),
        values: keys.iter().map(|k| k.1).collect(),
        fit: None,
    }
}

fn q4(q: DQuat) -> DVec4 {
    DVec4::new(q.x, q.y, q.z, q.w)
}

fn v4(x: f64, y: f64, z: f64) -> DVec4 {
    DVec4::new(x, y, z, 0.0)
}

/// Rest poses of the chain root → child → grandchild.
fn rest() -> [(DVec3, DQuat, DVec3); 3] {
    [
        (
            DVec3::new(0.0, 0.0, 2.0),
            DQuat::from_rotation_x(0.2),
            DVec3::ONE,
        ),
        (
            DVec3::new(0.0, 1.0, 0.0),
            DQuat::from_rotation_y(-0.3),
            DVec3::ONE,
        ),
        (
            DVec3::new(1.0, 0.0, 0.0),
            DQuat::IDENTITY,
            DVec3::splat(0.5),
        ),
    ]
}

/// A 3-node chain and four clips: A animates the root's rotation and
/// translation, the child's rotation and the grandchild's scale; B the
/// root's rotation and the child's translation; C and D hold the root at
/// one rotation given as `q` and as `−q`.
fn chain() -> Scene {
    let nodes: Vec<Node> = rest()
        .iter()
        .enumerate()
        .map(|(i, &(t, r, s))| {
            let mut n = Node::new(Some(format!("n{i}")), common::trs(t, r, s));
            if i < 2 {
                n.children = vec![i as u32 + 1];
            }
            n
        })
        .collect();
    let mut s = common::scene(nodes, vec![0]);
    let z = |a: f64| q4(DQuat::from_rotation_z(a));
    s.clips = vec![
        Clip::new(
            Some("A".into()),
            vec![
                channel(0, Path::Rotation, &[(0.0, z(0.0)), (1.0, z(1.0))]),
                channel(
                    0,
                    Path::Translation,
                    &[(0.0, v4(0.0, 0.0, 0.0)), (1.0, v4(1.0, 0.0, 0.0))],
                ),
                channel(1, Path::Rotation, &[(0.0, q4(DQuat::from_rotation_x(0.4)))]),
                channel(
                    2,
                    Path::Scale,
                    &[(0.0, v4(1.0, 1.0, 1.0)), (1.0, v4(2.0, 2.0, 2.0))],
                ),
            ],
            Wrap::Clamp,
        ),
        Clip::new(
            Some("B".into()),
            vec![
                channel(0, Path::Rotation, &[(0.0, q4(DQuat::from_rotation_y(0.6)))]),
                channel(
                    1,
                    Path::Translation,
                    &[(0.0, v4(0.0, 1.0, 0.0)), (1.0, v4(0.0, 3.0, 0.0))],
                ),
            ],
            Wrap::Clamp,
        ),
        Clip::new(
            Some("C".into()),
            vec![channel(0, Path::Rotation, &[(0.0, z(0.8))])],
            Wrap::Clamp,
        ),
        Clip::new(
            Some("D".into()),
            vec![channel(0, Path::Rotation, &[(0.0, -z(0.8))])],
            Wrap::Clamp,
        ),
    ];
    s
}

fn layer(clip: usize, w: f64) -> LayerSpec {
    LayerSpec {
        weight: Weight::constant(w),
        ..LayerSpec::clip(clip)
    }
}

fn mixed(s: &Scene, layers: Vec<LayerSpec>, mode: BlendMode) -> Binding {
    let f = flat::flatten(s);
    Binding::mixed(
        s,
        &f,
        &MixSpec {
            layers,
            mode,
            locomotion: false,
        },
        None,
        Keys::Full,
    )
    .expect("bind the layers")
    .0
}

fn trs(t: DVec3, q: DQuat, s: DVec3) -> DAffine3 {
    DAffine3::from_scale_rotation_translation(s, q, t)
}

/// The f64 locals of `b` at `t` against `want`, then its f32 locals, and
/// the GPU's worlds against the worlds of `want` (the chain composes them).
#[track_caller]
fn check(s: &Scene, b: &Binding, t: f64, want: &[DAffine3; 3], what: &str) {
    let f = flat::flatten(s);
    let got = b.locals_f64(&s.clips, &f, t);
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let d = (g.to_cols_array().iter())
            .zip(w.to_cols_array().iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            d < 1e-12,
            "{what}: f64 local of node {i}: expected {w:?}, actual {g:?}"
        );
    }
    let rest = cpu::locals_f32(&f.local);
    let l32 = b.locals_f32(&rest, t as f32);
    for (i, (g, w)) in l32.iter().zip(want).enumerate() {
        let d = g
            .to_daffine()
            .to_cols_array()
            .iter()
            .zip(w.to_cols_array().iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            d < 2e-6,
            "{what}: f32 local of node {i} off by {d:.3e}: expected {w:?}"
        );
    }
    let truth = cpu::propagate_f64(&f.parent, want);
    common::with_gpu(what, |ctx| {
        let p = Propagator::new(ctx, &f.parent, &f.level_offsets, &rest).unwrap();
        let a = Animator::new(ctx, b, p.locals_buffer()).unwrap();
        let worlds = p.run_checked_frame(ctx, Some((&a, t as f32))).map(|r| r.1);
        a.destroy(ctx);
        p.destroy(ctx);
        for (i, (g, w)) in worlds.unwrap().iter().zip(&truth).enumerate() {
            let d = g
                .to_daffine()
                .to_cols_array()
                .iter()
                .zip(w.to_cols_array().iter())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                d < 1e-5,
                "{what}: GPU world of node {i} off by {d:.3e}: expected {w:?}"
            );
        }
    });
}

#[test]
fn slerp_mode_blends_by_running_weight_and_fills_with_the_rest_pose() {
    let s = chain();
    let b = mixed(&s, vec![layer(0, 0.7), layer(1, 0.3)], BlendMode::Slerp);
    let [r0, r1, r2] = rest();
    // At t = 0.5, A's values and B's.
    let (a_q0, a_t0, a_q1, a_s2) = (
        DQuat::from_rotation_z(0.5),
        DVec3::new(0.5, 0.0, 0.0),
        DQuat::from_rotation_x(0.4),
        DVec3::splat(1.5),
    );
    let (b_q0, b_t1) = (DQuat::from_rotation_y(0.6), DVec3::new(0.0, 2.0, 0.0));
    // Root rotation: both layers (Σw = 1): A, then slerped to B by 0.3.
    // Root translation: A alone at 0.7, the rest filling 0.3; likewise
    // the child's rotation (A) and translation (B at 0.3, rest 0.7) and
    // the grandchild's scale (A).
    let want = [
        trs(a_t0.lerp(r0.0, 0.3), a_q0.slerp(b_q0, 0.3), r0.2),
        trs(b_t1.lerp(r1.0, 0.7), a_q1.slerp(r1.1, 0.3), r1.2),
        trs(r2.0, r2.1, a_s2.lerp(r2.2, 0.3)),
    ];
    check(&s, &b, 0.5, &want, "slerp blend (0.7, 0.3)");
}

#[test]
fn nlerp_mode_normalises_the_weighted_sum() {
    let s = chain();
    let b = mixed(&s, vec![layer(0, 0.7), layer(1, 0.3)], BlendMode::Nlerp);
    let [r0, r1, r2] = rest();
    let (a_q0, b_q0) = (DQuat::from_rotation_z(0.5), DQuat::from_rotation_y(0.6));
    // A path one layer animates is that layer's value (its weight is over
    // the 0.1 threshold); two are summed and normalised.
    let want = [
        trs(
            DVec3::new(0.5, 0.0, 0.0),
            (a_q0 * 0.7 + b_q0 * 0.3).normalize(),
            r0.2,
        ),
        trs(DVec3::new(0.0, 2.0, 0.0), DQuat::from_rotation_x(0.4), r1.2),
        trs(r2.0, r2.1, DVec3::splat(1.5)),
    ];
    check(&s, &b, 0.5, &want, "nlerp blend (0.7, 0.3)");
    // Under the threshold the rest pose adds what is missing: 0.04 of A.
    let b = mixed(&s, vec![layer(0, 0.04)], BlendMode::Nlerp);
    let q = (a_q0 * 0.04 + r0.1 * 0.06).normalize();
    let t = (DVec3::new(0.5, 0.0, 0.0) * 0.04 + r0.0 * 0.06) / 0.1;
    let q1 = (DQuat::from_rotation_x(0.4) * 0.04 + r1.1 * 0.06).normalize();
    let s2 = (DVec3::splat(1.5) * 0.04 + r2.2 * 0.06) / 0.1;
    check(
        &s,
        &b,
        0.5,
        &[trs(t, q, r0.2), trs(r1.0, q1, r1.2), trs(r2.0, r2.1, s2)],
        "nlerp under the threshold",
    );
}

#[test]
fn opposite_quaternions_of_one_rotation_blend_to_that_rotation() {
    let s = chain();
    let [r0, r1, r2] = rest();
    let want = [
        trs(r0.0, DQuat::from_rotation_z(0.8), r0.2),
        trs(r1.0, r1.1, r1.2),
        trs(r2.0, r2.1, r2.2),
    ];
    for mode in [BlendMode::Slerp, BlendMode::Nlerp] {
        let b = mixed(&s, vec![layer(2, 0.5), layer(3, 0.5)], mode);
        let f = flat::flatten(&s);
        let got = b.locals_f64(&s.clips, &f, 0.0);
        // q and −q: the same rotation either sign.
        let q = DQuat::from_mat3(&got[0].matrix3);
        assert!(
            q.dot(DQuat::from_rotation_z(0.8)).abs() > 1.0 - 1e-12,
            "{mode:?}: q and −q blended to {q:?}"
        );
        let mut w = want;
        w[0] = got[0];
        check(&s, &b, 0.0, &w, &format!("{mode:?} q with −q"));
    }
}

/// With the base at the additive layer's reference pose and w = 1, the
/// result is the additive clip's own pose.
#[test]
fn an_additive_layer_on_its_reference_pose_gives_its_own_pose() {
    let s = chain();
    let t = 0.6;
    // The base plays A from time t on: at t, A's first key (the reference).
    let base = LayerSpec {
        clock: Clock::From(t),
        ..layer(0, 1.0)
    };
    let add = LayerSpec {
        additive: Some((0, 0.0)),
        ..layer(0, 1.0)
    };
    let b = mixed(&s, vec![base, add], BlendMode::Slerp);
    let pure = mixed(&s, vec![layer(0, 1.0)], BlendMode::Slerp);
    let f = flat::flatten(&s);
    let want: Vec<DAffine3> = pure.locals_f64(&s.clips, &f, t);
    check(
        &s,
        &b,
        t,
        &[want[0], want[1], want[2]],
        "additive on its reference",
    );
    // At half weight the root turns half of A's turn since its first key.
    let half = mixed(
        &s,
        vec![
            LayerSpec {
                clock: Clock::From(t),
                ..layer(0, 1.0)
            },
            LayerSpec {
                weight: Weight::constant(0.5),
                additive: Some((0, 0.0)),
                ..layer(0, 1.0)
            },
        ],
        BlendMode::Slerp,
    );
    let got = half.locals_f64(&s.clips, &f, t);
    let q = DQuat::from_mat3(&got[0].matrix3);
    assert!(
        1.0 - q.dot(DQuat::from_rotation_z(0.3)).abs() < 1e-14,
        "half an additive turn of 0.6 should be 0.3 about z: {q:?}"
    );
}

/// A crossfade is the pure clips at its ends and the (½, ½) blend (the
/// incoming clip started at the fade's start) at its middle; with sync both
/// layers keep one normalised phase.
#[test]
fn crossfades_end_on_the_pure_clips_and_pass_the_even_blend() {
    let s = chain();
    let f = flat::flatten(&s);
    let (start, length) = (0.2, 0.6);
    let fade = |from: f64, to: f64| Weight {
        from,
        to,
        start,
        end: start + length,
    };
    let xfade = mixed(
        &s,
        vec![
            LayerSpec {
                weight: fade(1.0, 0.0),
                ..layer(0, 1.0)
            },
            LayerSpec {
                weight: fade(0.0, 1.0),
                clock: Clock::From(start),
                ..layer(1, 1.0)
            },
        ],
        BlendMode::Slerp,
    );
    let close = |a: &[DAffine3], b: &[DAffine3], what: &str| {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                x.abs_diff_eq(*y, 1e-12),
                "{what}, node {i}: {x:?} against {y:?}"
            );
        }
    };
    let only = |clip: usize, clock: Clock| {
        mixed(
            &s,
            vec![LayerSpec {
                clock,
                ..layer(clip, 1.0)
            }],
            BlendMode::Slerp,
        )
    };
    let a = only(0, Clock::From(0.0));
    let bb = only(1, Clock::From(start));
    close(
        &xfade.locals_f64(&s.clips, &f, 0.1),
        &a.locals_f64(&s.clips, &f, 0.1),
        "before the fade: clip A",
    );
    close(
        &xfade.locals_f64(&s.clips, &f, 0.9),
        &bb.locals_f64(&s.clips, &f, 0.9),
        "after the fade: clip B from the fade's start",
    );
    let even = mixed(
        &s,
        vec![
            layer(0, 0.5),
            LayerSpec {
                clock: Clock::From(start),
                ..layer(1, 0.5)
            },
        ],
        BlendMode::Slerp,
    );
    let mid = start + length / 2.0;
    close(
        &xfade.locals_f64(&s.clips, &f, mid),
        &even.locals_f64(&s.clips, &f, mid),
        "the fade's middle: the (½, ½) blend",
    );
    let want = xfade.locals_f64(&s.clips, &f, mid);
    check(
        &s,
        &xfade,
        mid,
        &[want[0], want[1], want[2]],
        "crossfade middle",
    );
    // Sync: one phase for both clips (durations 1.0 and 1.7 here), before,
    // during and after the fade.
    let sync = |which| Clock::Sync {
        from: 1.0,
        to: 1.7,
        start,
        length,
        which,
    };
    for t in [0.0, 0.1, start, 0.35, 0.5, 0.79, start + length, 1.3, 4.0] {
        let (pa, pb) = (sync(0).at(t) / 1.0, sync(1).at(t) / 1.7);
        assert!((pa - pb).abs() < 1e-12, "sync at {t}: phases {pa} and {pb}");
    }
    // Before the fade the outgoing clip plays at its natural rate, after
    // it the incoming one.
    assert!((sync(0).at(0.15) - 0.15).abs() < 1e-12);
    let d = sync(1).at(2.0) - sync(1).at(1.5);
    assert!(
        (d - 0.5).abs() < 1e-12,
        "incoming clip's rate after the fade: {}",
        d / 0.5
    );
}

/// A layer masked to the child's subtree leaves the root as the unmasked
/// layer alone plays it, and blends only inside the subtree.
#[test]
fn a_masked_layer_leaves_the_joints_outside_its_subtree_untouched() {
    let s = chain();
    let masked = LayerSpec {
        mask: Some(1),
        ..layer(1, 1.0)
    };
    let b = mixed(&s, vec![layer(0, 1.0), masked], BlendMode::Slerp);
    let pure = mixed(&s, vec![layer(0, 1.0)], BlendMode::Slerp);
    let f = flat::flatten(&s);
    let t = 0.5;
    let a = pure.locals_f64(&s.clips, &f, t);
    // Root and grandchild: clip A alone (B's root rotation is masked out).
    // Child: A's rotation, and B's translation, which only B animates.
    let want = [
        a[0],
        trs(
            DVec3::new(0.0, 2.0, 0.0),
            DQuat::from_rotation_x(0.4),
            DVec3::ONE,
        ),
        a[2],
    ];
    check(&s, &b, t, &want, "mask on the child's subtree");
    // Unmasked, the root's rotation is the even slerp of A's and B's.
    let open = mixed(&s, vec![layer(0, 1.0), layer(1, 1.0)], BlendMode::Slerp);
    let q = DQuat::from_rotation_z(0.5).slerp(DQuat::from_rotation_y(0.6), 0.5);
    let root = open.locals_f64(&s.clips, &f, t)[0];
    let (_, got, _) = root.to_scale_rotation_translation();
    assert!(
        got.angle_between(q) < 1e-9,
        "unmasked root rotation: expected {q:?}, actual {got:?}"
    );
}

/// Per-joint weights scale a layer's weight in a subtree, later entries
/// overriding earlier ones, in every backend.
#[test]
fn joint_weights_scale_a_layer_per_subtree() {
    let s = chain();
    let weighted = LayerSpec {
        joint_weights: vec![(0, 0.5), (1, 0.25)],
        ..layer(1, 1.0)
    };
    let b = mixed(&s, vec![layer(0, 1.0), weighted], BlendMode::Slerp);
    let [r0, r1, r2] = rest();
    // Root: A (weight 1), then B at 0.5: slerped by 0.5 / 1.5. Child: B's
    // translation alone at 0.25, the rest filling 0.75; A's rotation.
    let want = [
        trs(
            DVec3::new(0.5, 0.0, 0.0),
            DQuat::from_rotation_z(0.5).slerp(DQuat::from_rotation_y(0.6), 1.0 / 3.0),
            r0.2,
        ),
        trs(
            DVec3::new(0.0, 2.0, 0.0).lerp(r1.0, 0.75),
            DQuat::from_rotation_x(0.4),
            r1.2,
        ),
        trs(r2.0, r2.1, DVec3::splat(1.5)),
    ];
    check(&s, &b, 0.5, &want, "joint weights (root 0.5, child 0.25)");
}

fn fox_validate(args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_orrery"))
        .args(["validate", "scenes/gltf/khronos/Fox/glTF-Binary/Fox.glb"])
        .args(args)
        .env("ORRERY_VALIDATION", "1")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run orrery");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// `validate` checks blended, additive and crossfading frames of the Fox
/// on the GPU and the CPU against f64, slots and skinned vertices, in both
/// blend modes and both skinning blends.
#[test]
fn validate_checks_blended_frames_through_the_command_line() {
    if common::gpu_skipped("validate blended frames") {
        return;
    }
    for args in [
        &["--blend", "Walk:0.5,Run:0.5", "--blend-mode", "nlerp"][..],
        &["--blend", "Walk:0.3,Run:0.2@0.4"][..],
        &["--animation", "Walk", "--additive", "Survey:0.7"][..],
        &[
            "--crossfade",
            "Walk:Run:0.2:0.5:sync",
            "--skinning",
            "dual-quaternion",
        ][..],
        &[
            "--blend",
            "Walk:0.6,Survey:0.4",
            "--additive",
            "Run:0.5:Walk@0.2",
        ][..],
        &["--blend", "Walk:1,Survey:1", "--mask", "1:b_Spine01_02"][..],
        &[
            "--blend",
            "Walk:1,Run:1",
            "--blend-mode",
            "nlerp",
            "--joint-weights",
            "1:b_Spine01_02=0.3,1:b_Head_05=0.9",
        ][..],
    ] {
        let mut a = args.to_vec();
        a.extend(["--frames", "0..12", "--fps", "10"]);
        let (code, out, err) = fox_validate(&a);
        assert_eq!(code, Some(0), "{args:?}:\n{out}\n{err}");
        assert!(common::validated(&err), "{args:?}: {err}");
        assert!(out.contains("gpu vertices: PASS"), "{args:?}:\n{out}");
    }
}

/// Bad layer specifications exit 2 naming the problem.
#[test]
fn bad_layer_specs_exit_2() {
    let nine = ["Walk:0.1"; 9].join(",");
    for (args, says) in [
        (vec!["--blend", "Walk:-0.5"], "weight -0.5 is negative"),
        (vec!["--blend", "Walk:NaN"], "is not a finite number"),
        (vec!["--blend", "Trot:1"], "no animation of that name"),
        (vec!["--blend", "Walk"], "expected CLIP:WEIGHT"),
        (vec!["--blend", nine.as_str()], "at most 8 can be blended"),
        (vec!["--additive", "Survey:inf"], "is not a finite number"),
        (
            vec!["--crossfade", "Walk:Run:1"],
            "expected FROM:TO:START:DURATION",
        ),
        (
            vec!["--crossfade", "Walk:Run:1:-2"],
            "duration -2 is negative",
        ),
        (
            vec!["--crossfade", "Walk:Run:1:2:fast"],
            "expected FROM:TO:START:DURATION",
        ),
        (vec!["--mask", "0:b_Spine01_02"], "none is given"),
        (
            vec!["--blend", "Walk:1", "--joint-weights", "0:b_Head_05=-1"],
            "weight -1 is negative",
        ),
        (
            vec!["--blend", "Walk:1", "--joint-weights", "0:b_Head_05"],
            "expected LAYER:NODE=W",
        ),
        (
            vec!["--blend", "Walk:1", "--mask", "0:b_Tail"],
            "has no node named",
        ),
        (
            vec!["--blend", "Walk:1", "--mask", "3:b_Spine01_02"],
            "no layer 3; the layers are 0 to 0",
        ),
        (
            vec!["--animation", "Walk", "--blend", "Run:1"],
            "--animation and --blend/--crossfade",
        ),
    ] {
        let (code, _, err) = fox_validate(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?} should say {says:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// Every layer count has its own GPU entry point (`shaders/mix.wgsl`,
/// `mix_N` and `mix_N_add`): for 1 to 8 layers, with and without an
/// additive one last, the GPU and the CPU's f32 blend give the f64 blend.
#[test]
fn every_layer_count_blends_on_the_gpu_as_in_f64() {
    let s = chain();
    let f = flat::flatten(&s);
    for n in 1..=8usize {
        for additive in [false, true] {
            let layers: Vec<LayerSpec> = (0..n)
                .map(|l| LayerSpec {
                    clock: Clock::From(-0.1 * l as f64),
                    additive: (additive && l == n - 1 && n > 1).then_some((0, 0.0)),
                    ..layer(l % 2, 0.3 + 0.1 * l as f64)
                })
                .collect();
            if additive && n == 1 {
                continue;
            }
            // The mode is a push constant, not an entry point: nlerp once.
            let modes: &[BlendMode] = if n == 8 {
                &[BlendMode::Slerp, BlendMode::Nlerp]
            } else {
                &[BlendMode::Slerp]
            };
            for &mode in modes {
                let b = mixed(&s, layers.clone(), mode);
                let t = 0.55;
                let want = b.locals_f64(&s.clips, &f, t);
                let what = format!("{n} layers, additive {additive}, {mode:?}");
                check(&s, &b, t, &[want[0], want[1], want[2]], &what);
            }
        }
    }
}

/// The window's crossfade of one placement (`bind::mix::placement_fades`,
/// the Clips panel's `sel` buttons): before its start every placement
/// plays its own clip; once over, the faded placement plays the new clip
/// on the clock started at the fade, exactly, and every other placement
/// its own clip throughout; mid-fade the faded placement is the even
/// crossfade of the two. In f64, the CPU's f32 and on the GPU.
#[test]
fn a_crossfade_given_to_one_placement_leaves_the_others_playing() {
    use orrery::bind::mix::{PlacementFade, placement_fades};
    let mut s = common::animated_crowd(3, 2, 17);
    // A second clip: the first at half speed.
    let mut slow = s.clips[0].clone();
    for c in &mut slow.channels {
        for t in &mut c.times {
            *t *= 2.0;
        }
    }
    s.clips
        .push(Clip::new(Some("slow".into()), slow.channels, Wrap::Loop));
    let f = flat::flatten(&s);
    let placements = f.placement_time.len();
    assert!(placements >= 6, "{placements} placements");
    let base = vec![0usize; placements];
    let (p, start, length) = (4u32, 0.7, 0.5);
    let fade = PlacementFade {
        placement: p,
        from: 0,
        from_start: 0.0,
        to: 1,
        start,
    };
    let layers = placement_fades(&base, &[fade], length, 0.0);
    assert_eq!(layers.len(), 3, "the base, then the fade's two clips");
    let faded = mixed(&s, layers, BlendMode::Slerp);
    let plain = mixed(&s, vec![layer(0, 1.0)], BlendMode::Slerp);
    let after = mixed(
        &s,
        vec![LayerSpec {
            clock: Clock::From(start),
            ..layer(1, 1.0)
        }],
        BlendMode::Slerp,
    );
    let even = mixed(
        &s,
        LayerSpec::crossfade(
            (0, s.clips[0].duration),
            (1, s.clips[1].duration),
            start,
            length,
            false,
        )
        .to_vec(),
        BlendMode::Slerp,
    );
    let mine = |slot: usize| f.source[slot].placement == p;
    let differs = |a: &DAffine3, b: &DAffine3| {
        (a.to_cols_array().iter())
            .zip(b.to_cols_array().iter())
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    for (t, want_mine) in [
        (0.3, &plain),
        (start + 0.5 * length, &even),
        (start + length + 0.4, &after),
    ] {
        let got = faded.locals_f64(&s.clips, &f, t);
        let others = plain.locals_f64(&s.clips, &f, t);
        let own = want_mine.locals_f64(&s.clips, &f, t);
        let mut moved = 0;
        for slot in 0..f.len() {
            let want = if mine(slot) {
                &own[slot]
            } else {
                &others[slot]
            };
            let d = differs(&got[slot], want);
            assert!(
                d < 1e-9,
                "t = {t}: slot {slot} (placement {}) off by {d:.3e}",
                f.source[slot].placement
            );
            moved += usize::from(mine(slot) && differs(&got[slot], &others[slot]) > 1e-6);
        }
        if t > start {
            assert!(moved > 0, "t = {t}: the faded placement plays another pose");
        }
        let rest = cpu::locals_f32(&f.local);
        let l32 = faded.locals_f32(&rest, t as f32);
        for slot in 0..f.len() {
            let d = differs(&l32[slot].to_daffine(), &got[slot]);
            assert!(d < 1e-5, "t = {t}: f32 local of slot {slot} off by {d:.3e}");
        }
        common::with_gpu("a placement's crossfade", |ctx| {
            let pr = Propagator::new(ctx, &f.parent, &f.level_offsets, &rest).unwrap();
            let a = Animator::new(ctx, &faded, pr.locals_buffer()).unwrap();
            let worlds = pr.run_checked_frame(ctx, Some((&a, t as f32))).map(|r| r.1);
            a.destroy(ctx);
            pr.destroy(ctx);
            let truth = cpu::propagate_f64(&f.parent, &got);
            for (slot, (g, w)) in worlds.unwrap().iter().zip(&truth).enumerate() {
                let d = differs(&g.to_daffine(), w);
                assert!(d < 1e-4, "t = {t}: GPU world of slot {slot} off by {d:.3e}");
            }
        });
    }
}

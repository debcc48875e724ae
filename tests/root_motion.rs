//! Root motion (`orrery::bind::root_motion`): a looping clip whose root
//! walks forward and turns moves on across 100 loops, continuous at every
//! loop point, in f64 against the loop motion composed by hand, and in the
//! CPU's f32 and on the GPU within 1e-4 of the distance travelled; through
//! the command line, `validate --root-motion` passes and bad uses exit 2.

mod common;

use glam::{DAffine3, DQuat, DVec3, DVec4};
use orrery::{
    anim::{Channel, Clip, Interpolation, Path, Wrap},
    bind::{Binding, root_motion::RootMotion},
    cpu, flat,
    gpu::{Propagator, animate::Animator},
    scene::{Node, Scene},
};

/// A body that walks 2 along +Z and turns 0.3 rad about +Y over a 1 s loop,
/// with a swinging leg.
fn walker() -> Scene {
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
    s.clips = vec![Clip::new(
        Some("stride".into()),
        vec![
            ch(
                0,
                Path::Translation,
                vec![
                    (0.0, DVec4::new(0.0, 0.0, 0.0, 0.0)),
                    (0.5, DVec4::new(0.1, 0.05, 1.0, 0.0)),
                    (1.0, DVec4::new(0.0, 0.0, 2.0, 0.0)),
                ],
            ),
            ch(0, Path::Rotation, vec![(0.0, q(0.0)), (1.0, q(0.3))]),
            ch(
                1,
                Path::Rotation,
                vec![(0.0, qx(-0.4)), (0.5, qx(0.4)), (1.0, qx(-0.4))],
            ),
        ],
        Wrap::Loop,
    )];
    s
}

fn bound(s: &Scene) -> (flat::Flat, Binding) {
    let f = flat::flatten(s);
    let mut b = Binding::new(s, &f, 0, None).expect("bind").0;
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
    let t = 100.25f32;
    let truth = cpu::propagate_f64(&f.parent, &b.locals_f64(&s.clips, &f, t as f64));
    // Along its path (a circle: it turns 0.3 rad a loop), 2 a loop.
    let travelled = 2.0 * t as f64;
    let rest = cpu::locals_f32(&f.local);
    let l32 = b.locals_f32(&rest, t);
    let drift = (l32[0].to_daffine().translation - truth[0].translation).length();
    assert!(
        drift < 1e-4 * travelled,
        "f32: drift {drift:.3e} over {travelled:.3} travelled"
    );
    println!("f32 root after 100 loops: drift {drift:.3e} over {travelled} travelled");
    common::with_gpu("root motion after 100 loops", |ctx| {
        let p = Propagator::new(ctx, &f.parent, &f.level_offsets, &rest).unwrap();
        let a = Animator::new(ctx, &b, p.locals_buffer()).unwrap();
        let worlds = p.run_checked_frame(ctx, Some((&a, t))).map(|r| r.1);
        a.destroy(ctx);
        p.destroy(ctx);
        let worlds = worlds.unwrap();
        for (i, (g, w)) in worlds.iter().zip(&truth).enumerate() {
            let drift = (g.to_daffine().translation - w.translation).length();
            println!("GPU slot {i} after 100 loops: drift {drift:.3e} over {travelled} travelled");
            assert!(
                drift < 1e-4 * travelled,
                "GPU slot {i}: drift {drift:.3e} over {travelled:.3} travelled"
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

/// `validate --root-motion` checks 100 loops' worth of frames; with blended
/// layers it exits 2; where no clip moves its root it warns.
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
    let (code, _, err) =
        common::orrery(&["validate", file, "--root-motion", "--blend", "stride:1"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("blended layers do not carry it"), "{err}");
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

//! The stride measurement (`orrery::bind::stride`): the ground speed and foot
//! skate of hand-built in-place walks whose answers are known, and of the
//! Fox's clips through `info`.

mod common;

use std::process::Command;

use glam::{DQuat, DVec3, DVec4};
use orrery::{
    anim::{Channel, Clip, Interpolation, Path, Wrap},
    bind::stride,
    flat,
    scene::{Node, Scene},
};

/// A hip 1 above the ground with one leaf foot per entry of `stance`: over
/// a 1 s loop the foot is planted (on the ground) for 0.5 s while it moves
/// backwards along −x at that speed relative to the hip, then lifts
/// straight up, swings forward 0.2 above the ground and comes straight down.
fn walker(stance: &[f64]) -> Scene {
    let mut nodes = vec![Node::new(
        Some("hip".into()),
        common::trs(DVec3::new(0.0, 1.0, 0.0), DQuat::IDENTITY, DVec3::ONE),
    )];
    let mut channels = Vec::new();
    for (k, &v) in stance.iter().enumerate() {
        let foot = nodes.len() as u32;
        nodes[0].children.push(foot);
        nodes.push(Node::new(
            Some(format!("foot{k}")),
            common::trs(DVec3::new(0.0, -1.0, 0.0), DQuat::IDENTITY, DVec3::ONE),
        ));
        let half = 0.25 * v;
        let z = 0.3 * k as f64;
        let key = |t: f64, x: f64, y: f64| (t, DVec4::new(x, y, z, 0.0));
        let keys = [
            key(0.0, half, -1.0),
            key(0.5, -half, -1.0),
            key(0.55, -half, -0.8),
            key(0.95, half, -0.8),
            key(1.0, half, -1.0),
        ];
        channels.push(Channel {
            node: foot,
            path: Path::Translation,
            interpolation: Interpolation::Linear,
            times: keys.iter().map(|k| k.0).collect(),
            values: keys.iter().map(|k| k.1).collect(),
            fit: None,
        });
    }
    let mut s = common::scene(nodes, vec![0]);
    s.clips = vec![Clip::new(Some("walk".into()), channels, Wrap::Loop)];
    s
}

#[test]
fn an_in_place_walk_travels_at_its_planted_feet_speed_without_skating() {
    let s = walker(&[1.0, 1.0]);
    let st = stride::measure(&s, &flat::flatten(&s), 0).expect("a stride");
    assert_eq!(st.feet.len(), 2, "{st:?}");
    // The planted frames include the few at the lift and the touch-down,
    // where the foot stands still: about 2 of some 122.
    assert!(
        (st.speed - 1.0).abs() < 0.03,
        "ground speed: expected 1 (within 3 %), actual {}",
        st.speed
    );
    assert!(
        (st.heading - DVec3::X).length() < 1e-9,
        "heading: expected +x, actual {:?}",
        st.heading
    );
    for f in &st.feet {
        assert!(f.skate < 0.05, "{}: skate {} ≥ 0.05", f.name, f.skate);
        assert!(
            (115..=130).contains(&f.planted),
            "{}: planted in {} of {} frames, expected about half",
            f.name,
            f.planted,
            st.frames
        );
    }
}

/// Two feet planted at different speeds: the body travels at their mean,
/// and each slides at its difference from it (a third of it).
#[test]
fn feet_that_disagree_skate_by_their_difference() {
    let s = walker(&[1.0, 2.0]);
    let st = stride::measure(&s, &flat::flatten(&s), 0).expect("a stride");
    assert!(
        (st.speed - 1.5).abs() < 0.05,
        "ground speed: expected 1.5, actual {}",
        st.speed
    );
    for (f, v) in st.feet.iter().zip([1.0, 2.0]) {
        let want = (st.speed - v).abs() / st.speed;
        assert!(
            (f.skate - want).abs() < 0.02,
            "{}: skate expected |{} − {v}| / {} = {want}, actual {}",
            f.name,
            st.speed,
            st.speed,
            f.skate
        );
    }
}

/// A clip that animates nothing measurable (no foot moves) has no stride.
#[test]
fn a_clip_without_moving_feet_has_no_stride() {
    let mut s = walker(&[1.0]);
    for v in &mut s.clips[0].channels[0].values {
        *v = DVec4::new(0.0, -1.0, 0.0, 0.0);
    }
    assert_eq!(stride::measure(&s, &flat::flatten(&s), 0), None);
}

/// `info` prints each of the Fox's clips' stride; the walk and the run
/// travel, the run faster.
#[test]
fn info_prints_the_foxs_strides() {
    let o = Command::new(env!("CARGO_BIN_EXE_orrery"))
        .args(["info", "scenes/gltf/khronos/Fox/glTF-Binary/Fox.glb"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run orrery");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}");
    let speed = |clip: &str| -> f64 {
        let at = out
            .find(&format!("{clip} —"))
            .unwrap_or_else(|| panic!("no {clip} line:\n{out}"));
        let line = out[at..]
            .lines()
            .nth(1)
            .filter(|l| l.contains("stride: ground speed"))
            .unwrap_or_else(|| panic!("no stride line after {clip}:\n{out}"));
        line.split("ground speed ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let (walk, run) = (speed("Walk"), speed("Run"));
    assert!(
        walk > 0.0 && run > 1.5 * walk,
        "walk {walk}, run {run}:\n{out}"
    );
}

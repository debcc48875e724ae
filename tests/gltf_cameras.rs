//! glTF cameras (`orrery::camera::Lens`, `render`/`view --camera gltf:N`):
//! the perspective (finite and infinite), fixed-aspect and orthographic
//! projections against hand computation; a hand-written file
//! (`tests/data/cameras/cameras.gltf`: a unit cube at the origin, one
//! camera in front, one orthographic above, one on an animated dolly)
//! rendered through each camera, the cube's pixels where the lens puts
//! them; bad cameras and bad `--camera` keys exit 2 naming the problem.

mod common;

use std::path::PathBuf;

use glam::{DAffine3, DQuat, DVec3, DVec4};
use orrery::camera::{Camera, Lens};

const FILE: &str = "tests/data/cameras/cameras.gltf";

/// Clip-space `p` (a point in the camera's space) through `lens` for a
/// viewport of `aspect`, divided: NDC x, y and depth.
fn ndc(lens: &Lens, aspect: f64, p: DVec3) -> DVec3 {
    let c = lens.projection(aspect) * DVec4::new(p.x, p.y, p.z, 1.0);
    c.truncate() / c.w
}

fn persp(aspect: Option<f64>, zfar: Option<f64>) -> Lens {
    Lens::Perspective {
        yfov: 0.8,
        aspect,
        znear: 0.5,
        zfar,
    }
}

fn ortho(xmag: f64) -> Lens {
    Lens::Orthographic {
        xmag,
        ymag: 0.5,
        znear: 1.0,
        zfar: 11.0,
    }
}

#[track_caller]
fn close(got: DVec3, want: DVec3, what: &str) {
    assert!(
        (got - want).abs().max_element() < 1e-12,
        "{what}: expected {want}, actual {got}"
    );
}

#[test]
fn lenses_project_as_the_gltf_specification_writes() {
    let f = 1.0 / (0.4f64).tan();
    // Perspective, finite: the near plane at depth 0, the far at 1, x by
    // f / aspect of the viewport.
    let finite = persp(None, Some(50.0));
    close(
        ndc(&finite, 2.0, DVec3::new(1.0, 1.0, -0.5)),
        DVec3::new(f / 2.0 / 0.5, f / 0.5, 0.0),
        "finite, near plane",
    );
    close(
        ndc(&finite, 2.0, DVec3::new(0.0, 0.0, -50.0)),
        DVec3::new(0.0, 0.0, 1.0),
        "finite, far plane",
    );
    // Infinite: depth 1 − n/d, never past 1.
    let infinite = persp(None, None);
    close(
        ndc(&infinite, 2.0, DVec3::new(0.0, 0.0, -0.5)),
        DVec3::ZERO,
        "infinite, near plane",
    );
    close(
        ndc(&infinite, 2.0, DVec3::new(0.0, 0.0, -5.0)),
        DVec3::new(0.0, 0.0, 0.9),
        "infinite, 10 × near",
    );
    let far = ndc(&infinite, 2.0, DVec3::new(0.0, 0.0, -1e12)).z;
    assert!(far < 1.0 && far > 1.0 - 1e-11, "infinite, far away: {far}");
    // A fixed aspect ratio wins over the viewport's.
    let fixed = persp(Some(1.5), Some(50.0));
    close(
        ndc(&fixed, 3.0, DVec3::new(1.0, 0.0, -1.0)),
        DVec3::new(
            f / 1.5,
            0.0,
            ndc(&finite, 1.0, DVec3::new(0.0, 0.0, -1.0)).z,
        ),
        "fixed aspect",
    );
    // Orthographic: x / xmag, y / ymag, depth linear from znear to zfar.
    let ortho = ortho(2.0);
    close(
        ndc(&ortho, 1.0, DVec3::new(2.0, 0.5, -1.0)),
        DVec3::new(1.0, 1.0, 0.0),
        "ortho, corner on the near plane",
    );
    close(
        ndc(&ortho, 7.0, DVec3::new(-1.0, 0.0, -6.0)),
        DVec3::new(-0.5, 0.0, 0.5),
        "ortho, half-way",
    );
    // Bad lenses name their problem.
    for (lens, want) in [
        (
            Lens::Perspective {
                yfov: 0.0,
                aspect: None,
                znear: 0.5,
                zfar: None,
            },
            "yfov",
        ),
        (persp(None, Some(0.1)), "zfar"),
        (persp(Some(-1.0), None), "aspectRatio"),
        (self::ortho(0.0), "xmag"),
    ] {
        let p = lens.problem().expect("a bad lens");
        assert!(p.contains(want), "{lens:?}: {p}");
    }
}

/// A camera at a node's world looks down its −Z with its +Y up, and
/// orbits a target ahead; the ray through a pixel matches the projection.
#[test]
fn a_camera_placed_by_a_world_looks_down_its_minus_z() {
    let world = DAffine3::from_scale_rotation_translation(
        DVec3::splat(3.0),
        DQuat::from_rotation_x(-std::f64::consts::FRAC_PI_2),
        DVec3::new(0.0, 10.0, 0.0),
    );
    let lens = Lens::Orthographic {
        xmag: 2.0,
        ymag: 1.0,
        znear: 0.01,
        zfar: 100.0,
    };
    let c = Camera::from_world(&world, lens, 4.0).expect("a camera");
    assert!(c.eye().distance(DVec3::new(0.0, 10.0, 0.0)) < 1e-12);
    assert!(c.target.distance(DVec3::new(0.0, 6.0, 0.0)) < 1e-12);
    // Orthographic rays are parallel, from the pixel's point on the eye plane.
    let (o, d) = c.ray(150.0, 50.0, 200.0, 100.0);
    assert!(d.distance(DVec3::NEG_Y) < 1e-12, "{d}");
    assert!(o.distance(DVec3::new(1.0, 10.0, 0.0)) < 1e-12, "{o}");
    assert!(Camera::from_world(&DAffine3::ZERO, lens, 1.0).is_none());
}

/// A directory of the test's own (tests run in parallel).
fn out_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("orrery-cameras-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Renders `file` through `camera` at `time` (clamped), with `extra`
/// arguments, at `size`; the bounding box of the cube's red pixels (x0,
/// y0, x1, y1, pixel edges) and stdout.
fn red_box_of(file: &str, camera: &str, time: &str, extra: &[&str]) -> ([f64; 4], String) {
    let png = out_dir("render").join(format!(
        "{}-{}-{time}.png",
        std::path::Path::new(file)
            .file_stem()
            .unwrap()
            .to_string_lossy(),
        camera.replace(':', "_")
    ));
    let mut args = vec![
        "render", file, "--camera", camera, "--time", time, "--wrap", "clamp", "--size", "300x200",
        "--msaa", "1", "-o",
    ];
    args.push(png.to_str().unwrap());
    args.extend_from_slice(extra);
    let o = common::orrery_output(&args, true);
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    );
    assert_eq!(o.status.code(), Some(0), "{out}{err}");
    assert!(common::validated(&err), "{err}");
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let n = info.color_type.samples();
    let b = common::red_box(&buf, n, info.width as usize, info.height as usize);
    std::fs::remove_file(&png).ok();
    (b, out)
}

/// [`red_box_of`] for the hand-written file, 300 × 200.
fn red_box(camera: &str, time: &str) -> ([f64; 4], String) {
    red_box_of(FILE, camera, time, &[])
}

#[track_caller]
fn boxed(got: [f64; 4], want: [f64; 4], what: &str) {
    let off = got
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        off <= 1.0,
        "{what}: the cube's pixels span {got:?}, the lens puts them at {want:?}"
    );
}

#[test]
fn render_looks_through_each_camera_of_the_file() {
    if common::gpu_skipped("glTF cameras") {
        return;
    }
    // Persp: at (0, 0, 5), yfov 0.8, the viewport's aspect (1.5), an
    // infinite far plane. The front face (±0.5 at 4.5 away) spans NDC
    // ±f·0.5/4.5 / 1.5 across and ±f·0.5/4.5 up.
    let f = 1.0 / (0.4f64).tan();
    let (sx, sy) = (f * 0.5 / 4.5 / 1.5, f * 0.5 / 4.5);
    let px = |ndc: f64| (ndc + 1.0) / 2.0 * 300.0;
    let py = |ndc: f64| (1.0 - ndc) / 2.0 * 200.0;
    let (b, out) = red_box("gltf:Persp", "0");
    boxed(b, [px(-sx), py(sy), px(sx), py(-sy)], "Persp");
    assert!(out.contains("zfar infinite"), "{out}");
    // Ortho: from (0, 10, 0) looking down, xmag 2 and ymag 1 over
    // 300 × 200 pixels: the top face, 1 × 1, is 75 × 100 pixels (the
    // file's magnifications, not the viewport's aspect).
    let (b, _) = red_box("gltf:1", "0");
    boxed(b, [112.5, 50.0, 187.5, 150.0], "Ortho");
    // Moving: its node travels from (0, 0, 5) to (1.5, 0, 5) over 1 s; at
    // t = 1 (clamped) the cube sits left of centre, its front face from
    // x = −2 to −1 at 4.5 away, its +x face to −1 at 5.5; aspect 1.5 fixed.
    let a = f / 1.5;
    let (b, out) = red_box("gltf:Moving", "1");
    boxed(
        b,
        [px(-a * 2.0 / 4.5), py(sy), px(-a / 5.5), py(-sy)],
        "Moving at t = 1",
    );
    assert!(
        out.contains("camera: eye (1.500, 0.000, 5.000)"),
        "the GPU's world places the camera: {out}"
    );
    let (_, out) = red_box("gltf:Moving", "0.5");
    assert!(out.contains("camera: eye (0.750, 0.000, 5.000)"), "{out}");
}

#[test]
fn bad_cameras_and_camera_keys_exit_2_naming_the_problem() {
    let dir = out_dir("bad");
    let text = std::fs::read_to_string(common::repo(FILE)).unwrap();
    for (edit, want) in [
        (
            ("\"yfov\":0.8,\"znear\"", "\"yfov\":0,\"znear\""),
            "camera 0 \"Persp\": yfov 0",
        ),
        (("\"zfar\":100}},\n", "\"zfar\":0.001}},\n"), "zfar"),
        (("\"xmag\":2", "\"xmag\":0"), "camera 1 \"Ortho\": xmag 0"),
    ] {
        let compact = text.replace([' ', '\n'], "");
        let (from, to) = (edit.0.replace('\n', ""), edit.1.replace('\n', ""));
        assert!(compact.contains(&from), "{from} in the file");
        let bad = dir.join("bad.gltf");
        std::fs::write(&bad, compact.replacen(&from, &to, 1)).unwrap();
        let (code, out, err) = common::orrery(&["info", bad.to_str().unwrap()]);
        assert_eq!(code, Some(2), "{want}: {out}{err}");
        assert!(
            err.contains("bad.gltf") && err.contains(want),
            "{want}: {err}"
        );
    }
    for (args, want) in [
        (
            vec!["render", FILE, "--camera", "gltf:Nope", "-o"],
            "no camera of that name; tests/data/cameras/cameras.gltf has cameras 0 \"Persp\", 1 \"Ortho\", 2 \"Moving\"",
        ),
        (
            vec!["render", FILE, "--camera", "gltf:3", "-o"],
            "gltf:3: out of range",
        ),
        (
            vec!["render", "builtin:robot_arm", "--camera", "gltf:0", "-o"],
            "has no cameras",
        ),
        (
            vec!["view", FILE, "--camera", "eye=1,2,3;target=0,0,0"],
            "the window takes a scene camera",
        ),
    ] {
        let png = dir.join("never.png");
        let mut a: Vec<&str> = args.clone();
        if a.last() == Some(&"-o") {
            a.push(png.to_str().unwrap());
        }
        let (code, out, err) = common::orrery(&a);
        assert_eq!(code, Some(2), "{args:?}: {out}{err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!png.exists(), "{args:?} wrote a file");
    }
    // info lists the cameras and the nodes that place them.
    let (code, out, _) = common::orrery(&["info", FILE]);
    assert_eq!(code, Some(0));
    assert!(
        out.contains("camera 1: Ortho — orthographic, xmag 2, ymag 1, znear 0.01, zfar 100; placed by node 2 \"above\""),
        "{out}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `cameras.gltf` with a second animation, "pointed", of
/// `KHR_animation_pointer` channels over the keys at times 0 and 1: the
/// dolly's translation (the first animation's keys), camera 2's yfov
/// 0.8 → 0.4, camera 1's xmag 2 → 4, a material's base colour and a light
/// (both skipped); `edit` changes it further. Written to `dir/NAME.gltf`.
fn pointed(dir: &std::path::Path, name: &str, edit: impl Fn(&mut serde_json::Value)) -> PathBuf {
    let text = std::fs::read_to_string(common::repo(FILE)).unwrap();
    let mut g: serde_json::Value = serde_json::from_str(&text).unwrap();
    let floats: Vec<u8> = [
        0.8f32, 0.4, 2.0, 4.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0,
    ]
    .iter()
    .flat_map(|f| f.to_le_bytes())
    .collect();
    let uri = format!("{name}.bin");
    std::fs::write(dir.join(&uri), &floats).unwrap();
    g["buffers"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({"byteLength": 48, "uri": uri}));
    let views = g["bufferViews"].as_array_mut().unwrap();
    let v = views.len();
    views.push(serde_json::json!({"buffer": 1, "byteOffset": 0, "byteLength": 48}));
    let accessors = g["accessors"].as_array_mut().unwrap();
    let a = accessors.len();
    for (offset, count, kind) in [(0, 2, "SCALAR"), (8, 2, "SCALAR"), (16, 2, "VEC4")] {
        accessors.push(serde_json::json!({"bufferView": v, "byteOffset": offset, "componentType": 5126, "count": count, "type": kind}));
    }
    let pointer = |sampler: usize, p: &str| {
        serde_json::json!({"sampler": sampler, "target": {"path": "pointer",
            "extensions": {"KHR_animation_pointer": {"pointer": p}}}})
    };
    let sampler = |output: usize| serde_json::json!({"input": 3, "output": output, "interpolation": "LINEAR"});
    g["animations"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({
            "name": "pointed",
            "channels": [
                pointer(0, "/nodes/3/translation"),
                pointer(1, "/cameras/2/perspective/yfov"),
                pointer(2, "/cameras/1/orthographic/xmag"),
                pointer(1, "/materials/0/pbrMetallicRoughness/metallicFactor"),
                pointer(3, "/extensions/KHR_lights_punctual/lights/0/color"),
            ],
            "samplers": [sampler(4), sampler(a), sampler(a + 1), sampler(a + 2)],
        }));
    g["extensionsUsed"] = serde_json::json!(["KHR_animation_pointer"]);
    g["extensionsRequired"] = serde_json::json!(["KHR_animation_pointer"]);
    edit(&mut g);
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, serde_json::to_string(&g).unwrap()).unwrap();
    path
}

#[test]
fn animation_pointers_play_nodes_as_plain_channels_and_move_lenses() {
    let dir = out_dir("pointers");
    let file = pointed(&dir, "pointed", |_| {});
    let scene = orrery::scene::load(&file, &orrery::scene::LoadOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scene.clips.len(), 2);
    let (plain, pointed) = (&scene.clips[0], &scene.clips[1]);
    assert_eq!(pointed.name.as_deref(), Some("pointed"));
    // The node pointer is the plain channel, key for key.
    assert_eq!(pointed.channels, plain.channels, "/nodes/3/translation");
    assert_eq!(pointed.lenses.len(), 2);
    assert_eq!(pointed.duration, 1.0);
    // The lenses at several times, against the hand lerp.
    for (t, yfov, xmag) in [
        (0.0, 0.8, 2.0),
        (0.25, 0.7, 2.5),
        (0.5, 0.6, 3.0),
        (1.0, 0.4, 4.0),
        (2.0, 0.4, 4.0),
    ] {
        let (persp, dropped) = scene.lens_at(2, Some(1), t);
        assert!(!dropped);
        match persp {
            Lens::Perspective {
                yfov: got, aspect, ..
            } => {
                assert!(
                    (got - yfov).abs() < 1e-7,
                    "yfov at {t}: expected {yfov}, actual {got}"
                );
                assert_eq!(aspect, Some(1.5), "the other numbers stay");
            }
            l => panic!("camera 2 became {l:?}"),
        }
        match scene.lens_at(1, Some(1), t).0 {
            Lens::Orthographic {
                xmag: got, ymag, ..
            } => {
                assert!(
                    (got - xmag).abs() < 1e-7,
                    "xmag at {t}: expected {xmag}, actual {got}"
                );
                assert_eq!(ymag, 1.0);
            }
            l => panic!("camera 1 became {l:?}"),
        }
        // The plain clip moves no lens.
        assert_eq!(scene.lens_at(2, Some(0), t).0, scene.cameras[2].lens);
    }
    // Under blended layers a lens number blends as a translation does: a
    // half-weight layer with the file's value filling the rest (nlerp
    // normalises it instead, past its threshold of 0.1), two layers at their
    // own times, and an additive layer's delta from its reference.
    use orrery::anim::blend::{BlendMode, PropertyLayer};
    let Lens::Perspective {
        yfov: file_yfov, ..
    } = scene.cameras[2].lens
    else {
        panic!("camera 2 is perspective");
    };
    let layer = |time: f64, weight: f64, reference: Option<(usize, f64)>| PropertyLayer {
        clip: 1,
        time,
        weight,
        reference,
    };
    for (layers, slerp, nlerp, what) in [
        (
            vec![layer(0.5, 0.5, None)],
            0.5 * 0.6 + 0.5 * file_yfov,
            0.6,
            "half of 0.6",
        ),
        (
            vec![layer(0.25, 0.5, None), layer(1.0, 0.5, None)],
            0.55,
            0.55,
            "(0.7 + 0.4) / 2",
        ),
        (
            vec![layer(0.5, 1.0, None), layer(1.0, 0.5, Some((1, 0.0)))],
            0.6 + 0.5 * (0.4 - 0.8),
            0.6 + 0.5 * (0.4 - 0.8),
            "0.6 + 0.5 (0.4 - 0.8), additive",
        ),
    ] {
        for (mode, want) in [(BlendMode::Slerp, slerp), (BlendMode::Nlerp, nlerp)] {
            match scene.lens_blended(2, &layers, mode).0 {
                Lens::Perspective { yfov, .. } => assert!(
                    (yfov - want).abs() < 1e-7,
                    "{what} ({mode:?}): expected yfov {want}, actual {yfov}"
                ),
                l => panic!("camera 2 became {l:?}"),
            }
        }
    }
    // Pointers orrery does not animate (tests/materials.rs plays the
    // material ones it does) are skipped with one warning each, naming it.
    assert!(pointed.materials.is_empty());
    for p in [
        "/materials/0/pbrMetallicRoughness/metallicFactor",
        "/extensions/KHR_lights_punctual/lights/0/color",
    ] {
        let n = scene.warnings.iter().filter(|w| w.contains(p)).count();
        assert_eq!(n, 1, "{p}: {:?}", scene.warnings);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn render_draws_through_an_animated_lens() {
    if common::gpu_skipped("animated lenses") {
        return;
    }
    let dir = out_dir("lenses");
    let file = pointed(&dir, "render", |_| {});
    let red = |camera: &str, time: &str| {
        red_box_of(
            file.to_str().unwrap(),
            camera,
            time,
            &["--animation", "pointed"],
        )
        .0
    };
    // Ortho at t = 1: xmag 4, so the 1-unit top face is 300 / 8 = 37.5
    // pixels wide (and still 100 high).
    boxed(
        red("gltf:Ortho", "1"),
        [131.25, 50.0, 168.75, 150.0],
        "Ortho, xmag 4",
    );
    // Moving at t = 0.5: at (0.75, 0, 5) with yfov 0.6 (aspect 1.5): the
    // front face from x = −1.25 to −0.25 at 4.5 away, the +x face to
    // −0.25 at 5.5.
    let f = 1.0 / (0.3f64).tan();
    let a = f / 1.5;
    let px = |ndc: f64| (ndc + 1.0) / 2.0 * 300.0;
    let py = |ndc: f64| (1.0 - ndc) / 2.0 * 200.0;
    let sy = f * 0.5 / 4.5;
    boxed(
        red("gltf:Moving", "0.5"),
        [px(-a * 1.25 / 4.5), py(sy), px(-a * 0.25 / 5.5), py(-sy)],
        "Moving at t = 0.5, yfov 0.6",
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_pointers_exit_2_naming_the_animation_and_the_pointer() {
    let dir = out_dir("bad-pointers");
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: [(&str, Edit, &str); 3] = [
        (
            "kind",
            Box::new(|g| {
                g["animations"][1]["channels"][1]["target"]["extensions"]["KHR_animation_pointer"]
                    ["pointer"] = "/cameras/0/orthographic/xmag".into();
            }),
            "animation 1, pointer \"/cameras/0/orthographic/xmag\": camera 0 is perspective",
        ),
        (
            "range",
            Box::new(|g| {
                g["animations"][1]["channels"][1]["target"]["extensions"]["KHR_animation_pointer"]
                    ["pointer"] = "/cameras/7/perspective/yfov".into();
            }),
            "pointer \"/cameras/7/perspective/yfov\": the file has 3 cameras",
        ),
        (
            "key",
            Box::new(|g| {
                // yfov keys from the xmag accessor: 2 → 4 radians, past π.
                let xmag = g["animations"][1]["samplers"][2]["output"].clone();
                g["animations"][1]["samplers"][1]["output"] = xmag;
            }),
            "key 1: 4 is not a valid Yfov",
        ),
    ];
    for (name, edit, want) in cases {
        let file = pointed(&dir, name, edit);
        let (code, out, err) = common::orrery(&["info", file.to_str().unwrap()]);
        assert_eq!(code, Some(2), "{name}: {out}{err}");
        assert!(
            err.contains(&format!("{name}.gltf")) && err.contains(want),
            "{name}: {err}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

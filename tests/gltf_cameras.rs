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

fn out_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("orrery-cameras-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Renders the file through `camera` at `time` (300 × 200); the bounding
/// box of the cube's red pixels (x0, y0, x1, y1, pixel edges) and stdout.
fn red_box(camera: &str, time: &str, size: &str) -> ([f64; 4], String) {
    let png = out_dir().join(format!("{}.png", camera.replace(':', "_")));
    let o = common::orrery_output(
        &[
            "render",
            FILE,
            "--camera",
            camera,
            "--time",
            time,
            "--wrap",
            "clamp",
            "--size",
            size,
            "--msaa",
            "1",
            "-o",
            png.to_str().unwrap(),
        ],
        true,
    );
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
    let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    for y in 0..info.height as usize {
        for x in 0..info.width as usize {
            let p = &buf[n * (y * info.width as usize + x)..];
            if p[0] > 60 && p[0] as u32 > 3 * p[1] as u32 && p[0] as u32 > 3 * p[2] as u32 {
                b = [
                    b[0].min(x as f64),
                    b[1].min(y as f64),
                    b[2].max(x as f64 + 1.0),
                    b[3].max(y as f64 + 1.0),
                ];
            }
        }
    }
    std::fs::remove_file(&png).ok();
    (b, out)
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
    let (b, out) = red_box("gltf:Persp", "0", "300x200");
    boxed(b, [px(-sx), py(sy), px(sx), py(-sy)], "Persp");
    assert!(out.contains("zfar infinite"), "{out}");
    // Ortho: from (0, 10, 0) looking down, xmag 2 and ymag 1 over
    // 300 × 200 pixels: the top face, 1 × 1, is 75 × 100 pixels (the
    // file's magnifications, not the viewport's aspect).
    let (b, _) = red_box("gltf:1", "0", "300x200");
    boxed(b, [112.5, 50.0, 187.5, 150.0], "Ortho");
    // Moving: its node travels from (0, 0, 5) to (1.5, 0, 5) over 1 s; at
    // t = 1 (clamped) the cube sits left of centre, its front face from
    // x = −2 to −1 at 4.5 away, its +x face to −1 at 5.5; aspect 1.5 fixed.
    let a = f / 1.5;
    let (b, out) = red_box("gltf:Moving", "1", "300x200");
    boxed(
        b,
        [px(-a * 2.0 / 4.5), py(sy), px(-a / 5.5), py(-sy)],
        "Moving at t = 1",
    );
    assert!(
        out.contains("camera: eye (1.500, 0.000, 5.000)"),
        "the GPU's world places the camera: {out}"
    );
    let (_, out) = red_box("gltf:Moving", "0.5", "300x200");
    assert!(out.contains("camera: eye (0.750, 0.000, 5.000)"), "{out}");
}

#[test]
fn bad_cameras_and_camera_keys_exit_2_naming_the_problem() {
    let dir = out_dir();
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
}

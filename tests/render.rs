//! Golden-image tests of headless renders on lavapipe (or whatever device
//! exists): each render is compared with a reference PNG in `tests/golden/`;
//! on failure `NAME-actual.png` and `NAME-difference.png` are written next to
//! it. `ORRERY_BLESS=1` rewrites the references (look at them before
//! committing).

mod common;

use std::path::PathBuf;

use common::{repo, with_gpu};
use orrery::{
    anim::Wrap,
    bind::Binding,
    camera::Camera,
    cpu, flat,
    gpu::Context,
    headless,
    scene::{self, LoadOptions, Scene},
};

const SIZE: (u32, u32) = (320, 240);

fn scene_from(arg: &str) -> Scene {
    match arg.strip_prefix("builtin:") {
        Some(n) => scene::builtin::load(n).unwrap(),
        None => scene::load(&repo(arg), &LoadOptions::default()).unwrap(),
    }
}

/// Renders `arg` at time `t` with the default fitted camera, or `camera`.
fn render(ctx: &Context, s: &Scene, t: f64, camera: Option<Camera>) -> Vec<u8> {
    render_in(ctx, s, t, camera, None)
}

/// As [`render`], with the ground grid laid for `grid` (the scene's own
/// bounds when `None`).
fn render_in(
    ctx: &Context,
    s: &Scene,
    t: f64,
    camera: Option<Camera>,
    grid: Option<(glam::DVec3, glam::DVec3)>,
) -> Vec<u8> {
    let f = flat::flatten(s);
    let binding = (!s.clips.is_empty()).then(|| Binding::new(s, &f, 0, None).unwrap().0);
    let locals = match &binding {
        Some(b) => b.locals_f64(&s.clips, &f, t),
        None => f.local.clone(),
    };
    let worlds = cpu::propagate_f64(&f.parent, &locals);
    let bounds = grid.or_else(|| headless::scene_bounds(s, &f, &worlds));
    let camera = camera.unwrap_or_else(|| {
        let mut c = Camera::new();
        if let Some((lo, hi)) = bounds {
            c.fit(lo, hi);
        }
        c
    });
    let shot = headless::Shot {
        bounds,
        time: t,
        ..headless::Shot::new(&camera, SIZE)
    };
    let (pixels, _) = headless::render_pixels(ctx, s, &f, binding.as_ref(), &shot).unwrap();
    pixels
}

fn read_png(path: &PathBuf) -> Option<(u32, u32, Vec<u8>)> {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).ok()?));
    let mut reader = decoder.read_info().ok()?;
    let mut buf = vec![0; reader.output_buffer_size()?];
    let info = reader.next_frame(&mut buf).ok()?;
    buf.truncate(info.buffer_size());
    Some((info.width, info.height, buf))
}

/// Share of pixels whose largest channel difference exceeds 24/255, and the
/// mean channel difference.
fn difference(a: &[u8], b: &[u8]) -> (f64, f64, Vec<u8>) {
    let mut off = 0usize;
    let mut sum = 0u64;
    let mut img = Vec::with_capacity(a.len());
    for (pa, pb) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        let d = (0..3).map(|k| pa[k].abs_diff(pb[k])).max().unwrap();
        sum += (0..3).map(|k| pa[k].abs_diff(pb[k]) as u64).sum::<u64>();
        if d > 24 {
            off += 1;
        }
        let v = (d as u32 * 4).min(255) as u8;
        img.extend([v, v, v, 255]);
    }
    let n = (a.len() / 4) as f64;
    (off as f64 / n, sum as f64 / (3.0 * n), img)
}

fn golden(ctx: &Context, name: &str, scene: &str, t: f64) -> Vec<u8> {
    golden_scene(ctx, name, &scene_from(scene), t)
}

/// [`golden`] of a scene already loaded (its clip 0 plays).
fn golden_scene(ctx: &Context, name: &str, s: &Scene, t: f64) -> Vec<u8> {
    golden_view(ctx, name, s, t, None)
}

/// [`golden_scene`] from `camera` (default: fitted to the scene).
fn golden_view(ctx: &Context, name: &str, s: &Scene, t: f64, camera: Option<Camera>) -> Vec<u8> {
    let pixels = render(ctx, s, t, camera);
    let reference = repo(&format!("tests/golden/{name}.png"));
    if std::env::var("ORRERY_BLESS").is_ok_and(|v| v == "1") {
        headless::write_png_atomically(&reference, SIZE.0, SIZE.1, &pixels).unwrap();
        return pixels;
    }
    let (w, h, want) = read_png(&reference).unwrap_or_else(|| {
        panic!(
            "missing reference {} (ORRERY_BLESS=1 writes it)",
            reference.display()
        )
    });
    assert_eq!((w, h), SIZE, "{name}: reference size");
    let (share, mean, diff) = difference(&want, &pixels);
    // Thresholds allow for MSAA and rasterisation differences between drivers.
    if share > 0.01 || mean > 2.0 {
        let actual = repo(&format!("tests/golden/{name}-actual.png"));
        let difference = repo(&format!("tests/golden/{name}-difference.png"));
        headless::write_png_atomically(&actual, w, h, &pixels).unwrap();
        headless::write_png_atomically(&difference, w, h, &diff).unwrap();
        panic!(
            "{name}: {:.2} % of pixels differ by more than 24/255 (mean difference {mean:.2}/255) from {}; wrote {} and {}",
            share * 100.0,
            reference.display(),
            actual.display(),
            difference.display()
        );
    }
    pixels
}

#[test]
fn golden_images() {
    with_gpu("golden images", |ctx| {
        golden(ctx, "box", "scenes/gltf/khronos/Box/glTF/Box.gltf", 0.0);
        golden(
            ctx,
            "box_animated_t1",
            "scenes/gltf/khronos/BoxAnimated/glTF/BoxAnimated.gltf",
            1.0,
        );
        golden(
            ctx,
            "negative_scale",
            "scenes/gltf/khronos/NegativeScaleTest/glTF/NegativeScaleTest.gltf",
            0.0,
        );
        // Materials (`--shading pbr`): COLOR_0 vertex colours against a
        // textured reference; the hand-written material cases, MASK and
        // BLEND among them (tests/materials.rs checks their pixels).
        golden(
            ctx,
            "vertex_color_test",
            "scenes/gltf/khronos/VertexColorTest/glTF-Binary/VertexColorTest.glb",
            0.0,
        );
        golden_view(
            ctx,
            "materials",
            &scene_from("tests/data/materials/materials.gltf"),
            0.0,
            Some(Camera::parse("eye=0,1.5,11;target=0,0,0").unwrap()),
        );
        golden(ctx, "robot_arm_t0.7", "builtin:robot_arm", 0.7);
        golden(ctx, "dag_demo_t1", "builtin:dag_demo", 1.0);
    });
}

#[test]
fn skinned_meshes_follow_their_skeletons() {
    with_gpu("skinned golden images", |ctx| {
        // The Fox's Walk clip at two times: two poses, both blended in the
        // draw pass's vertex shader from the GPU skinning pass's palettes.
        let mut fox = scene_from("scenes/gltf/khronos/Fox/glTF-Binary/Fox.glb");
        let walk = fox
            .clips
            .iter()
            .position(|c| c.name.as_deref() == Some("Walk"))
            .expect("a Walk clip");
        fox.clips.swap(0, walk);
        let a = golden_scene(ctx, "fox_walk_t0.3", &fox, 0.3);
        let b = golden_scene(ctx, "fox_walk_t1.1", &fox, 1.1);
        let (share, _, _) = difference(&a, &b);
        assert!(
            share > 0.01,
            "the two Walk frames differ in {:.2} % of pixels",
            share * 100.0
        );
        // Normals from the file (RiggedFigure) and flat ones made at draw
        // time (SimpleSkin, no NORMAL: its vertices are split per triangle).
        golden(
            ctx,
            "rigged_figure_t0.5",
            "scenes/gltf/khronos/RiggedFigure/glTF/RiggedFigure.gltf",
            0.5,
        );
        golden(
            ctx,
            "simple_skin_t1",
            "scenes/gltf/khronos/SimpleSkin/glTF/SimpleSkin.gltf",
            1.0,
        );
        // 1,000 foxes on rings, each playing its own clip at its own clock,
        // seen from inside the crowd: the near ones in full, the far ones
        // simplified, the ones behind culled.
        let mut inside = Camera::new();
        inside.target = glam::DVec3::new(0.0, 40.0, 0.0);
        inside.distance = 700.0;
        inside.orientation =
            glam::DQuat::from_rotation_y(0.4) * glam::DQuat::from_rotation_x(-0.25);
        golden_view(
            ctx,
            "foxes_t1",
            &scene_from("scenes/foxes.ron"),
            1.0,
            Some(inside),
        );
    });
}

/// `s` at time `t` through `camera` at 640×360, skinned by the skin-drawn
/// pass or not (`skin_drawn`), in blend `skinning`: the pixels and what
/// the frame drew.
fn render_skinned(
    ctx: &Context,
    s: &Scene,
    (t, camera): (f64, &Camera),
    skin_drawn: bool,
    skinning: orrery::skin::Skinning,
) -> (Vec<u8>, orrery::gpu::draw::Drawn) {
    let f = flat::flatten(s);
    let binding = Binding::new(s, &f, 0, None).unwrap().0;
    let shot = headless::Shot {
        time: t,
        skin_drawn,
        skinning,
        ..headless::Shot::new(camera, (640, 360))
    };
    let (pixels, stats) = headless::render_pixels(ctx, s, &f, Some(&binding), &shot).unwrap();
    (pixels, stats.drawn)
}

#[test]
fn the_skin_drawn_pass_draws_what_the_vertex_shader_blend_draws() {
    with_gpu("skin-drawn pass", |ctx| {
        // The same positions (the same skin_matrix on the same records),
        // so the same coverage and depth, and the same normals: the face's,
        // from derivatives, either way.
        let fox = scene_from("scenes/gltf/khronos/Fox/glTF-Binary/Fox.glb");
        let mut near = Camera::new();
        near.fit(
            glam::DVec3::new(-60.0, 0.0, -80.0),
            glam::DVec3::new(60.0, 90.0, 80.0),
        );
        let foxes = scene_from("scenes/foxes.ron");
        let mut inside = Camera::new();
        inside.target = glam::DVec3::new(0.0, 40.0, 0.0);
        inside.distance = 700.0;
        inside.orientation =
            glam::DQuat::from_rotation_y(0.4) * glam::DQuat::from_rotation_x(-0.25);
        for (name, s, t, camera, mode) in [
            ("one fox", &fox, 1.3, &near, orrery::skin::Skinning::Linear),
            (
                "one fox, dual quaternions",
                &fox,
                0.4,
                &near,
                orrery::skin::Skinning::DualQuaternion,
            ),
            (
                "1,000 foxes",
                &foxes,
                1.0,
                &inside,
                orrery::skin::Skinning::Linear,
            ),
        ] {
            let (a, drawn) = render_skinned(ctx, s, (t, camera), true, mode);
            let (b, before) = render_skinned(ctx, s, (t, camera), false, mode);
            assert!(
                drawn.skin_drawn > 0 && drawn.triangles > 0,
                "{name}: the pass skinned {} vertices for {} triangles",
                drawn.skin_drawn,
                drawn.triangles
            );
            assert_eq!(
                drawn, before,
                "{name}: the same placements drawn either way"
            );
            // Per drawn placement at most the level's own vertices, which
            // are welded (well under three a triangle).
            assert!(
                drawn.skin_drawn <= drawn.vertices && drawn.vertices < drawn.triangles * 3 / 2,
                "{name}: {} distinct vertices skinned for {} drawn, {} triangles",
                drawn.skin_drawn,
                drawn.vertices,
                drawn.triangles
            );
            // Identical on lavapipe (0 pixels differ); a driver that
            // contracts the blend into other fused operations in one stage
            // than in the other may move a few.
            let (share, mean, _) = difference(&a, &b);
            assert!(
                share < 0.001 && mean < 0.05,
                "{name}: {:.3} % of pixels differ by more than 24/255, mean {mean:.3}/255",
                share * 100.0
            );
        }
    });
}

#[test]
fn a_camera_change_changes_the_image_and_an_empty_scene_renders() {
    with_gpu("camera change", |ctx| {
        let s = scene_from("builtin:robot_arm");
        let a = render(ctx, &s, 0.0, None);
        let mut c = Camera::new();
        c.fit(
            glam::DVec3::new(-1.0, 0.0, -1.0),
            glam::DVec3::new(1.0, 3.0, 1.0),
        );
        c.orientation = glam::DQuat::from_rotation_y(2.0) * c.orientation;
        let b = render(ctx, &s, 0.0, Some(c));
        let (share, _, _) = difference(&a, &b);
        assert!(
            share > 0.02,
            "turning the camera changed only {:.3} % of the pixels",
            share * 100.0
        );
        // An animated frame differs from the rest pose.
        let later = render(ctx, &s, 1.3, None);
        assert!(
            difference(&a, &later).0 > 0.001,
            "the arm moves between t = 0 and t = 1.3"
        );
        // An empty scene: background and grid, no crash.
        let empty = scene::ron::load_ron_str("empty.ron", "(nodes: [])").unwrap();
        let px = render(ctx, &empty, 0.0, None);
        assert_eq!(px.len(), (SIZE.0 * SIZE.1 * 4) as usize);
        let f = flat::flatten(&empty);
        let _ = Wrap::Loop;
        assert!(f.is_empty());
    });
}

#[test]
fn png_output_is_atomic_and_names_the_file_on_error() {
    let dir = std::env::temp_dir().join(format!("orrery-png-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("x.png");
    headless::write_png_atomically(&p, 2, 1, &[255, 0, 0, 255, 0, 255, 0, 255]).unwrap();
    let (w, h, px) = read_png(&p).unwrap();
    assert_eq!((w, h, &px[..4]), (2, 1, &[255u8, 0, 0, 255][..]));
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "no temporary file is left behind");
    let e = headless::write_png_atomically(&dir.join("no/such/dir/y.png"), 1, 1, &[0, 0, 0, 255])
        .unwrap_err()
        .to_string();
    assert!(e.contains("y.png"), "{e}");
}

/// What culling left of `s` for `camera` (default: the fitted camera).
fn drawn(ctx: &Context, s: &Scene, camera: Option<Camera>) -> (headless::Rendered, Vec<u8>) {
    drawn_with(ctx, s, camera, orrery::gpu::draw::IMPOSTOR_BELOW_PIXELS, 1)
}

/// As [`drawn`], with impostors below `impostors_below` pixels of radius,
/// at `samples` MSAA samples.
fn drawn_with(
    ctx: &Context,
    s: &Scene,
    camera: Option<Camera>,
    impostors_below: f32,
    samples: u32,
) -> (headless::Rendered, Vec<u8>) {
    let f = flat::flatten(s);
    let binding = (!s.clips.is_empty()).then(|| Binding::new(s, &f, 0, None).unwrap().0);
    let worlds = cpu::propagate_f64(&f.parent, &f.local);
    let bounds = headless::scene_bounds(s, &f, &worlds);
    let camera = camera.unwrap_or_else(|| {
        let mut c = Camera::new();
        let (lo, hi) = bounds.unwrap();
        c.fit_view(lo, hi, SIZE.0 as f64 / SIZE.1 as f64);
        c
    });
    let shot = headless::Shot {
        bounds,
        samples,
        impostors_below,
        ..headless::Shot::new(&camera, SIZE)
    };
    let (pixels, r) = headless::render_pixels(ctx, s, &f, binding.as_ref(), &shot).unwrap();
    (r, pixels)
}

#[test]
fn culling_and_level_of_detail_follow_the_camera() {
    with_gpu("culling", |ctx| {
        let s = scene_from("builtin:crowd");
        // The whole crowd at 320×240: every walker in view, most limbs a few
        // pixels across, so drawn as impostors.
        let (all, _) = drawn(ctx, &s, None);
        let d = all.drawn;
        assert_eq!(all.instances, 16 * 1024);
        assert!(d.full + d.impostors <= all.instances);
        // Walkers a few pixels tall stay visible: only parts under a tenth
        // of a pixel (hands at the back) may be dropped.
        assert!(
            d.full + d.impostors >= all.instances * 97 / 100,
            "whole crowd at 320×240: {} of {} placements drawn",
            d.full + d.impostors,
            all.instances
        );
        assert!(
            d.impostors > d.full,
            "whole crowd at 320×240: {} impostors, {} full",
            d.impostors,
            d.full
        );
        assert!(
            d.triangles < all.triangles,
            "impostors draw fewer triangles: {} of {}",
            d.triangles,
            all.triangles
        );
        // Close to the middle walkers: most of the crowd is outside the view,
        // and a larger share of what is seen is drawn in full.
        let mut near = Camera::new();
        near.fit(
            glam::DVec3::new(-0.5, 0.0, -0.5),
            glam::DVec3::new(0.5, 1.8, 0.5),
        );
        near.distance = 2.5;
        let (close, _) = drawn(ctx, &s, Some(near));
        let c = close.drawn;
        assert!(
            c.full + c.impostors < all.instances / 4,
            "close up: {} full + {} impostors of {} placements drawn",
            c.full,
            c.impostors,
            all.instances
        );
        let share = |d: &orrery::gpu::draw::Drawn| d.full as f64 / (d.full + d.impostors) as f64;
        assert!(
            share(&c) > share(&d),
            "share drawn in full: close up {:.2}, whole crowd {:.2}",
            share(&c),
            share(&d)
        );
        // Looking away from the crowd: nothing is drawn.
        let mut away = near;
        away.distance = 1.0;
        away.target = glam::DVec3::new(0.0, 200.0, 0.0);
        away.orientation = glam::DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
        let (none, _) = drawn(ctx, &s, Some(away));
        assert_eq!(
            (none.drawn.full, none.drawn.impostors, none.drawn.triangles),
            (0, 0, 0),
            "camera above the crowd looking up"
        );
    });
}

#[test]
fn impostors_match_the_triangles_they_replace() {
    // Every built-in shape, rotated, stretched, mirrored and sheared, and
    // finely tessellated: drawn once as triangles and once as ray-cast
    // impostors, the two images agree but for the facets' silhouette.
    with_gpu("impostors", |ctx| {
        let s = scene_from("tests/data/solids.ron");
        // The fitted view, then one close up and off to the side, where the
        // perspective is strong and shapes reach the image's edges.
        let close = Camera::look_at(
            glam::DVec3::new(1.6, 1.9, 2.1),
            glam::DVec3::new(-0.2, 0.8, 0.0),
            glam::DVec3::Y,
        )
        .unwrap();
        for (view, camera) in [("fitted", None), ("close", Some(close))] {
            let (tri, tri_px) = drawn_with(ctx, &s, camera, 0.0, 1);
            let (imp, imp_px) = drawn_with(ctx, &s, camera, f32::MAX, 1);
            assert_eq!(tri.drawn.impostors, 0, "{view}: triangles");
            assert_eq!(imp.drawn.full, 0, "{view}: impostors");
            assert_eq!(
                imp.drawn.triangles,
                2 * imp.drawn.impostors,
                "{view}: two triangles per impostor"
            );
            if view == "fitted" {
                assert_eq!((tri.drawn.full, imp.drawn.impostors), (6, 6), "{view}");
            }
            let background =
                |p: &[u8]| p.iter().zip(&tri_px[..4]).all(|(a, b)| a.abs_diff(*b) < 40);
            let pixels = (SIZE.0 * SIZE.1) as usize;
            let (mut covered, mut differ) = (0, 0);
            let mut worst = (0u8, 0usize);
            for (i, (a, b)) in tri_px
                .chunks_exact(4)
                .zip(imp_px.chunks_exact(4))
                .enumerate()
            {
                let d = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y)).max().unwrap();
                if !background(a) || !background(b) {
                    covered += 1;
                }
                if d > 26 {
                    differ += 1;
                }
                if d > worst.0 {
                    worst = (d, i);
                }
            }
            eprintln!("{view}: {differ} of {covered} covered pixels differ");
            assert!(
                covered > pixels / 10,
                "{view}: the shapes cover {covered} of {pixels} pixels"
            );
            assert!(
                differ * 400 < covered,
                "{view}: {differ} of {covered} covered pixels differ by more than 10 % (at most 0.25 % may; worst {} at pixel ({}, {}))",
                worst.0,
                worst.1 % SIZE.0 as usize,
                worst.1 / SIZE.0 as usize
            );
        }
    });
}

#[test]
fn impostor_edges_are_antialiased_under_msaa() {
    // At 4× MSAA the triangles' silhouettes are antialiased (each sample
    // tested against the edge); impostors shaded once per sample are too,
    // so the two images agree at the silhouettes as well as inside.
    with_gpu("impostors_msaa", |ctx| {
        if !ctx.info.sample_shading {
            eprintln!(
                "{}: no sampleRateShading, impostors are tested once per pixel; not checked",
                ctx.info.name
            );
            return;
        }
        let s = scene_from("tests/data/solids.ron");
        let (_, tri) = drawn_with(ctx, &s, None, 0.0, 4);
        let (_, imp) = drawn_with(ctx, &s, None, f32::MAX, 4);
        let differ = tri
            .chunks_exact(4)
            .zip(imp.chunks_exact(4))
            .filter(|(a, b)| a.iter().zip(*b).any(|(x, y)| x.abs_diff(*y) > 26))
            .count();
        // One ray per pixel (the pixel's hit decides all four samples) made
        // 308 pixels differ by more than 10 % here, nearly all on the
        // silhouettes; one ray per sample, 12.
        assert!(
            differ <= 40,
            "{differ} of {} pixels differ by more than 10 % between triangles and impostors at 4× MSAA (at most 40 may)",
            SIZE.0 * SIZE.1
        );
    });
}

/// Frames of `s` seen by each camera in turn, rendered by one stage and one
/// offscreen target, with what each did with the backdrop: with `backdrop`,
/// frames start from a copy of one backdrop where the view held still
/// instead of drawing their grid.
fn frames(
    ctx: &Context,
    s: &Scene,
    cameras: &[Camera],
    samples: u32,
    backdrop: bool,
) -> Vec<(Vec<u8>, Option<orrery::gpu::draw::BackdropUse>)> {
    use orrery::gpu::{draw::*, stage::Stage};
    let f = flat::flatten(s);
    let worlds = cpu::propagate_f64(&f.parent, &f.local);
    let bounds = headless::scene_bounds(s, &f, &worlds);
    let samples = ctx.info.samples(samples);
    let desc = orrery::gpu::stage::StageDesc {
        color_format: OFFSCREEN_FORMAT,
        samples,
        bounds,
        skinning: Default::default(),
    };
    let stage = Stage::new(ctx, s, &f, None, &desc).unwrap();
    let off = Offscreen::new(ctx, SIZE.0, SIZE.1, stage.renderer.samples).unwrap();
    let mut back = backdrop.then(|| {
        Backdrop::new(
            ctx,
            SIZE.0,
            SIZE.1,
            OFFSCREEN_FORMAT,
            stage.renderer.samples,
        )
        .unwrap()
    });
    let pixels = cameras
        .iter()
        .map(|camera| {
            let view = stage.view(camera, SIZE.0 as f64 / SIZE.1 as f64);
            let mut used = None;
            ctx.submit_and_wait("frame", |cmd| {
                stage.propagator.record_frame(ctx, cmd, None);
                used = off.record(ctx, cmd, &stage.renderer, &view, back.as_mut());
            })
            .unwrap();
            (off.pixels(ctx).unwrap(), used)
        })
        .collect();
    if let Some(b) = back {
        b.destroy(ctx);
    }
    off.destroy(ctx);
    stage.destroy(ctx);
    pixels
}

#[test]
fn frames_started_from_the_backdrop_equal_frames_that_draw_the_grid() {
    with_gpu("backdrop", |ctx| {
        let s = scene_from("builtin:crowd");
        let look = |x, y, z| {
            Camera::look_at(glam::DVec3::new(x, y, z), glam::DVec3::Y, glam::DVec3::Y).unwrap()
        };
        let (a, b) = (look(50.0, 40.0, 75.0), look(-70.0, 25.0, 40.0));
        // The first frame draws its grid, the backdrop is rendered when the
        // view holds still and copied while it does; `b` moves the view, and
        // the backdrop must be rendered again when it rests there.
        use orrery::gpu::draw::BackdropUse::*;
        // Back at `a` (the backdrop holds `b`) a frame draws its grid; back
        // at `b` the backdrop is copied; and `a` once more is a move, not a
        // rest, however recently `a` was seen.
        let cameras = [a, a, a, b, b, b, a, b, a];
        for samples in [1, 4] {
            let direct = frames(ctx, &s, &cameras, samples, false);
            let copied = frames(ctx, &s, &cameras, samples, true);
            assert_ne!(direct[0].0, direct[3].0, "the two views should differ");
            let uses: Vec<_> = copied.iter().map(|f| f.1).collect();
            assert_eq!(
                uses,
                [
                    Bypassed, Redrawn, Copied, Bypassed, Redrawn, Copied, Bypassed, Copied,
                    Bypassed
                ]
                .map(Some),
                "{samples}× MSAA: what each frame did with the backdrop"
            );
            let direct = direct.iter().map(|f| &f.0);
            let copied = copied.iter().map(|f| &f.0);
            for (i, (d, c)) in direct.zip(copied).enumerate() {
                let differ: Vec<usize> = (0..d.len() / 4)
                    .filter(|&p| d[4 * p..4 * p + 4] != c[4 * p..4 * p + 4])
                    .collect();
                assert!(
                    differ.is_empty(),
                    "{samples}× MSAA, frame {i}: {} of {} pixels differ from the frame \
                     that draws its grid; first at ({}, {}): {:?} drawn, {:?} from the backdrop",
                    differ.len(),
                    d.len() / 4,
                    differ[0] % SIZE.0 as usize,
                    differ[0] / SIZE.0 as usize,
                    &d[4 * differ[0]..4 * differ[0] + 4],
                    &c[4 * differ[0]..4 * differ[0] + 4],
                );
            }
        }
    });
}

#[test]
fn culling_across_the_2d_grid_boundary_draws_the_same_frame() {
    with_gpu("cull_grid_boundary", |ctx| {
        // 1,024 placements per mesh: with 5 workgroups along x (320
        // invocations a row) the cull pass takes 4 rows per mesh.
        let s = scene_from("builtin:crowd");
        let (whole, pixels) = drawn(ctx, &s, None);
        ctx.cap_workgroups_x(Some(5));
        let capped =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| drawn(ctx, &s, None)));
        ctx.cap_workgroups_x(None);
        let (rows, rows_pixels) = capped.unwrap_or_else(|e| std::panic::resume_unwind(e));
        let (d, r) = (whole.drawn, rows.drawn);
        assert_eq!(
            (d.full, d.impostors, d.triangles),
            (r.full, r.impostors, r.triangles),
            "drawn (full, impostors, triangles): one row of workgroups, then rows of 5"
        );
        let differing = pixels
            .chunks(4)
            .zip(rows_pixels.chunks(4))
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(differing, 0, "pixels differing between the two grids");
    });
}

/// A mesh that a skinned node and a rigid node share is drawn skinned for
/// the one and rigid for the other: SimpleSkin at t = 1 (its upper half
/// bent by its joint) with a rigid copy of its mesh placed beside it draws
/// the skinned half exactly as SimpleSkin alone does, and the copy where
/// its own node puts the unbent mesh.
#[test]
fn a_mesh_shared_by_skinned_and_rigid_nodes_is_drawn_both_ways() {
    with_gpu("shared skinned and rigid mesh", |ctx| {
        let alone = scene_from("scenes/gltf/khronos/SimpleSkin/glTF/SimpleSkin.gltf");
        let mut shared = alone.clone();
        let mut copy = orrery::scene::Node::new(
            Some("rigid copy".into()),
            orrery::scene::Local::Trs {
                translation: glam::DVec3::new(3.0, 0.0, 0.0),
                rotation: glam::DQuat::IDENTITY,
                scale: glam::DVec3::ONE,
            },
        );
        copy.mesh = Some(0);
        shared.nodes.push(copy);
        shared.roots.push(shared.nodes.len() as u32 - 1);
        let mut camera = Camera::new();
        camera.target = glam::DVec3::new(2.0, 1.0, 0.0);
        camera.distance = 7.0;
        camera.orientation = glam::DQuat::IDENTITY;
        let grid = Some((
            glam::DVec3::new(-1.0, 0.0, -1.0),
            glam::DVec3::new(5.0, 2.0, 1.0),
        ));
        let a = render_in(ctx, &alone, 1.0, Some(camera), grid);
        let b = render_in(ctx, &shared, 1.0, Some(camera), grid);
        let rest = render_in(ctx, &alone, 0.0, Some(camera), grid);
        // The left part of the frame holds the skinned strip alone.
        let (w, h) = SIZE;
        let left = |img: &[u8]| -> Vec<u8> {
            (0..h)
                .flat_map(|y| {
                    let row = (y * w * 4) as usize;
                    img[row..row + (w as usize * 4 * 45 / 100)].to_vec()
                })
                .collect()
        };
        let (share, _, _) = difference(&left(&a), &left(&b));
        assert!(
            share < 0.002,
            "the skinned strip beside a rigid copy of its mesh differs from the strip alone in {:.2} % of its pixels",
            share * 100.0
        );
        // The bend is visible: t = 1 is not the rest pose there.
        let (bent, _, _) = difference(&left(&a), &left(&rest));
        assert!(
            bent > 0.01,
            "t = 1 differs from t = 0 in only {:.2} %",
            bent * 100.0
        );
        // And the rigid copy is drawn on the right, where the strip alone
        // leaves the background.
        let right = |img: &[u8]| -> Vec<u8> {
            (0..h)
                .flat_map(|y| {
                    let row = (y * w * 4) as usize;
                    img[row + (w as usize * 4 * 60 / 100)..row + w as usize * 4].to_vec()
                })
                .collect()
        };
        let (drawn, _, _) = difference(&right(&a), &right(&b));
        assert!(
            drawn > 0.01,
            "the rigid copy covers only {:.2} % of the right part",
            drawn * 100.0
        );
    });
}

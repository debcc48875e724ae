//! Crowds of glTF characters: glTF prototypes in RON scenes, a clip per
//! placement, ring layouts, `scenes/foxes.ron` validated, skinned bounds
//! that hold every vertex, culling and levels of detail of skinned meshes,
//! and 10,000 foxes rendered headless.

mod common;

use std::path::PathBuf;

use glam::DVec3;
use orrery::{
    bind::Binding,
    camera::Camera,
    cpu, flat, headless,
    mesh::{self, Lod},
    scene::{self, Layout, LoadOptions, Scene},
    skin::{self, Skinning},
};

const FOX: &str = "scenes/gltf/khronos/Fox/glTF-Binary/Fox.glb";
const FOXES: &str = "scenes/foxes.ron";

use common::load;

fn orrery(args: &[&str]) -> std::process::Output {
    common::orrery_output(args, true)
}

/// A RON scene in a fresh temporary directory, with `FOX` at its absolute
/// path substituted for `{fox}`.
fn ron_scene(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("orrery-crowds-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.ron"));
    let fox = common::repo(FOX);
    std::fs::write(&path, text.replace("{fox}", fox.to_str().unwrap())).unwrap();
    path
}

#[test]
fn the_foxes_scene_places_a_thousand_foxes_on_rings_with_mixed_clips() {
    let s = load(FOXES);
    let f = flat::flatten(&s);
    assert_eq!(f.placements, 1000);
    let names: Vec<_> = s.clips.iter().map(|c| c.name.clone().unwrap()).collect();
    assert_eq!(names, ["fox/Survey", "fox/Walk", "fox/Run"]);
    // Every cell chose one of the three clips, each clip for a fair share.
    let mut per_clip = [0usize; 3];
    for c in &f.placement_clip[1..] {
        per_clip[c.expect("every fox chooses its clip") as usize] += 1;
    }
    for (k, &n) in per_clip.iter().enumerate() {
        assert!((250..420).contains(&n), "{} foxes play {}", n, names[k]);
    }
    // One binding holds all three clips; each fox's joints follow its own.
    let (b, _) = Binding::new(&s, &f, 0, None).unwrap();
    assert_eq!(b.clips, [0, 1, 2]);
    assert_eq!(b.slots.len(), 1000 * 20, "20 animated joints per fox");
    for a in b.slots.iter().step_by(997) {
        assert_eq!(
            b.clip_of(a.placement),
            f.placement_clip[a.placement as usize].unwrap() as usize
        );
    }
    // Rings: the first holds m = round(2π·120/200) = 4 cells at radius 120,
    // ring r holds m·(r+1) at radius 120·(r+1), each facing along its ring.
    let node = s.nodes.iter().find(|n| n.grid.is_some()).unwrap();
    let g = node.grid.as_ref().unwrap();
    assert_eq!(g.layout, Layout::Rings);
    assert_eq!(g.ring_cells(), 4);
    let mut k = 0u64;
    for ring in 0..5u64 {
        for _ in 0..4 * (ring + 1) {
            let m = g.cell_local(k);
            let at = m.translation;
            let r = at.length();
            assert!(
                (r - 120.0 * (ring + 1) as f64).abs() < 1e-9,
                "cell {k}: radius {r}, expected ring {ring}"
            );
            let forward = m.matrix3 * DVec3::Z;
            assert!(
                forward.dot(at).abs() < 1e-9 * r,
                "cell {k}: forward {forward} is not along the ring at {at}"
            );
            k += 1;
        }
    }
    // Neighbouring rings run opposite ways.
    let turn = |k: u64| {
        let m = g.cell_local(k);
        m.translation.cross(m.matrix3 * DVec3::Z).y.signum()
    };
    assert_eq!(turn(0), -turn(4), "ring 0 and ring 1 turn the same way");
}

#[test]
fn a_placement_plays_the_clip_it_chooses() {
    // Two foxes: one walks, one runs at half speed. Each placed fox's joint
    // locals equal the Fox file's own clip at that placement's clock.
    let path = ron_scene(
        "two",
        r#"(
            prototypes: [(name: "fox", gltf: "{fox}")],
            nodes: [
                (name: "walker", instance: "fox", clip: "Walk"),
                (name: "runner", translation: (200, 0, 0), instance: "fox",
                    clip: "fox/Run", speed: 0.5),
            ],
        )"#,
    );
    let s = scene::load(&path, &LoadOptions::default()).expect("load");
    let f = flat::flatten(&s);
    let (b, _) = Binding::new(&s, &f, 0, None).unwrap();
    assert_eq!(b.clips.len(), 3, "Survey (default), Walk, Run");
    let fox = load(FOX);
    let ff = flat::flatten(&fox);
    let t = 0.9;
    let placed = b.locals_f64(&s.clips, &f, t);
    for (clip, placement, time) in [(1usize, 1u32, t), (2, 2, 0.5 * t)] {
        let (own, _) = Binding::new(&fox, &ff, clip, None).unwrap();
        let want = own.locals_f64(&fox.clips, &ff, time);
        let mut checked = 0;
        for a in own.slots.iter() {
            let node = ff.source[a.slot as usize].node;
            // The same glTF node inside the placement (merged after the
            // RON nodes and the prototype's holder).
            let slot = (0..f.len())
                .find(|&i| {
                    f.source[i].placement == placement
                        && f.source[i].node == node + s.nodes.len() as u32 - fox.nodes.len() as u32
                })
                .expect("the joint in the placement");
            let (g, w) = (placed[slot], want[a.slot as usize]);
            assert!(
                g.abs_diff_eq(w, 1e-12),
                "placement {placement} node {node}: {g:?} against the file's clip {clip}: {w:?}"
            );
            checked += 1;
        }
        assert_eq!(checked, 20);
    }
}

#[test]
fn bad_prototypes_and_clip_choices_exit_2_with_the_problem() {
    let cases = [
        (
            "missing",
            r#"(prototypes: [(name: "fox", gltf: "nowhere/Fox.glb")], nodes: [(instance: "fox")])"#,
            vec!["missing.ron", "prototype \"fox\"", "nowhere/Fox.glb"],
        ),
        (
            "notgltf",
            r#"(prototypes: [(name: "fox", gltf: "fox.ron")], nodes: [(instance: "fox")])"#,
            vec!["prototype \"fox\"", "is not a .gltf or .glb file"],
        ),
        (
            "noclip",
            r#"(prototypes: [(name: "fox", gltf: "{fox}")], nodes: [(instance: "fox", clip: "Dance")])"#,
            vec!["node 0", "no clip is named \"Dance\"", "fox/Walk"],
        ),
        (
            "clipindex",
            r#"(prototypes: [(name: "fox", gltf: "{fox}")], nodes: [(grid: (prototype: "fox", count: (2, 2), spacing: (1, 1), clips: [7]))])"#,
            vec!["clip index 7 is out of range"],
        ),
        (
            "clipnoinstance",
            r#"(nodes: [(name: "a", clip: 0)])"#,
            vec!["node 0 \"a\"", "give `instance` too"],
        ),
        (
            "flatrings",
            r#"(nodes: [(name: "a"), (grid: (prototype: "a", count: (9, 1), spacing: (0, 1), layout: Rings))])"#,
            vec!["node 1", "a ring layout needs positive spacing"],
        ),
    ];
    for (name, text, wants) in cases {
        let path = ron_scene(name, text);
        let o = orrery(&["info", path.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        for w in wants {
            assert!(err.contains(w), "{name}: expected {w:?} in: {err}");
        }
    }
}

#[test]
fn levels_of_detail_get_coarser_with_measured_errors() {
    let fox = load(FOX);
    let p = &fox.meshes[0].primitives[0];
    let tris: Vec<usize> = std::iter::once(p.indices.len() / 3)
        .chain(p.lods.iter().map(|l| l.indices.len() / 3))
        .collect();
    assert_eq!(tris.len(), 1 + mesh::LOD_LEVELS, "Fox's chain: {tris:?}");
    for w in tris.windows(2) {
        assert!(w[1] * 4 <= w[0] * 3, "each level drops a quarter: {tris:?}");
    }
    assert!(*tris.last().unwrap() >= mesh::LOD_FLOOR_TRIANGLES);
    let errors: Vec<f32> = p.lods.iter().map(|l| l.error).collect();
    for w in errors.windows(2) {
        assert!(w[0] <= w[1], "errors grow with the level: {errors:?}");
    }
    for Lod { indices, error, .. } in &p.lods {
        assert!(indices.iter().all(|&i| (i as usize) < p.positions.len()));
        // The error is the distance from the file's vertices to the level.
        let measured = mesh::surface_distance(&p.positions, indices);
        assert!(
            (measured - error).abs() <= 1e-4 * error.max(1.0) || measured <= *error,
            "level error {error} against {measured} measured"
        );
        assert!(*error > 0.0);
    }
    // The distance itself: to a unit right triangle in the XY plane.
    let pts = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.25, 0.25, 2.0],
        [2.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
    ];
    let d =
        |extra: usize| mesh::surface_distance(&[pts[0], pts[1], pts[2], pts[extra]], &[0, 1, 2]);
    assert!((d(3) - 2.0).abs() < 1e-6, "above the face: {}", d(3));
    assert!((d(4) - 1.0).abs() < 1e-6, "past a corner: {}", d(4));
    assert!(
        (d(5) - 0.5f32.sqrt()).abs() < 1e-6,
        "past the hypotenuse: {}",
        d(5)
    );
}

/// Skinned bounds, read back, against the CPU's f64 skinned vertices: every
/// vertex of every placement inside its placement's sphere.
#[test]
fn skinned_bounds_hold_every_vertex_of_every_placement() {
    common::with_gpu("skinned bounds", |ctx| {
        use orrery::gpu::{Propagator, animate::Animator, skin::Skinner};
        let s = load(FOXES);
        let f = flat::flatten(&s);
        let (b, _) = Binding::new(&s, &f, 0, None).unwrap();
        let drawn = skin::drawn_primitives(&s, &f).unwrap();
        let rest = cpu::locals_f32(&f.local);
        let p = Propagator::new(ctx, &f.parent, &f.level_offsets, &rest).unwrap();
        let a = Animator::new(ctx, &b, p.locals_buffer()).unwrap();
        let morphs = orrery::bind::morph::Morphs::default();
        let sk = Skinner::new(
            ctx,
            &s,
            (&drawn, &morphs),
            p.worlds_buffer(),
            Skinning::Linear,
            false,
        )
        .unwrap()
        .expect("skinned");
        let mut worst = 0.0f64;
        for t in [0.0, 0.37, 1.9, 3.3] {
            p.run_checked_frame_then(ctx, Some((&a, t as f32)), |cmd| {
                sk.record(ctx, cmd, t as f32)
            })
            .unwrap();
            let spheres = sk.read_bounds(ctx).unwrap();
            assert_eq!(spheres.len(), 1000);
            let worlds = cpu::propagate_f64(&f.parent, &b.locals_f64(&s.clips, &f, t));
            for d in &drawn {
                let sphere = spheres[sk.palette_index(d.slot).unwrap() as usize];
                let c = DVec3::new(sphere[0] as f64, sphere[1] as f64, sphere[2] as f64);
                for v in skin::positions_f64(&s, d, &worlds, Skinning::Linear) {
                    let ratio = v.distance(c) / sphere[3] as f64;
                    worst = worst.max(ratio);
                    assert!(
                        ratio <= 1.0,
                        "t {t}: slot {}: a vertex at {v} is {ratio} radii from {c} (radius {})",
                        d.slot,
                        sphere[3]
                    );
                }
            }
        }
        // Conservative, not wildly so: the farthest vertex is well inside
        // the outer half of the sphere.
        assert!(
            worst > 0.5,
            "the spheres are loose: worst vertex at {worst} radii"
        );
        sk.destroy(ctx);
        a.destroy(ctx);
        p.destroy(ctx);
    });
}

/// Renders `s` at 320×240 from `camera` (default: fitted) with `lod_error`.
fn render(
    ctx: &orrery::gpu::Context,
    s: &Scene,
    camera: Option<Camera>,
    lod_error: f32,
) -> headless::Rendered {
    let f = flat::flatten(s);
    let (b, _) = Binding::new(s, &f, 0, None).unwrap();
    let worlds = cpu::propagate_f64(&f.parent, &b.locals_f64(&s.clips, &f, 0.5));
    let bounds = headless::scene_bounds(s, &f, &worlds);
    let camera = camera.unwrap_or_else(|| {
        let mut c = Camera::new();
        let (lo, hi) = bounds.unwrap();
        c.fit(lo, hi);
        c
    });
    let shot = headless::Shot {
        bounds,
        time: 0.5,
        samples: 1,
        lod_error,
        ..headless::Shot::new(&camera, (320, 240))
    };
    headless::render_pixels(ctx, s, &f, Some(&b), &shot)
        .unwrap()
        .1
}

#[test]
fn skinned_placements_are_culled_by_their_joints_and_simplified_when_small() {
    common::with_gpu("skinned culling and LOD", |ctx| {
        let s = load(FOXES);
        // The whole crowd: every fox in view, each a few pixels long, so
        // drawn with a simplified mesh.
        let all = render(ctx, &s, None, orrery::gpu::draw::LOD_PIXEL_ERROR);
        assert_eq!(all.instances, 1000);
        assert_eq!(
            all.drawn.full + all.drawn.simplified,
            1000,
            "{:?}",
            all.drawn
        );
        assert!(all.drawn.simplified > 900, "{:?}", all.drawn);
        assert!(all.drawn.triangles < 576_000 / 2, "{:?}", all.drawn);
        // Without levels of detail every fox draws its 576 triangles.
        let full = render(ctx, &s, None, 0.0);
        assert_eq!(full.drawn.full, 1000, "{:?}", full.drawn);
        assert_eq!(full.drawn.triangles, 576_000);
        // ... and every one of its vertices, welded where they draw alike
        // (position, influences, colour, texture coordinates: the file
        // splits them per triangle), the skin-drawn pass skinning each
        // distinct (position, influences) once; the simplified levels fewer.
        let mut welded = std::collections::HashSet::new();
        let mut distinct = std::collections::HashSet::new();
        for p in s.meshes.iter().flat_map(|m| &m.primitives) {
            for &i in &p.indices {
                let v = i as usize;
                let skin = (
                    p.positions[v].map(f32::to_bits),
                    p.joints[v],
                    p.weights[v].map(f32::to_bits),
                );
                let uv = p.uvs.get(v).map(|t| t.map(f32::to_bits));
                let colour = p.colors.get(v).map(|c| c.map(f32::to_bits));
                welded.insert((skin, uv, colour));
                distinct.insert(skin);
            }
        }
        assert_eq!(
            (welded.len(), distinct.len()),
            (434, 290),
            "the Fox's vertices"
        );
        assert_eq!(
            (full.drawn.vertices, full.drawn.skin_drawn),
            (1000 * welded.len() as u64, 1000 * distinct.len() as u64),
            "{:?}",
            full.drawn
        );
        assert!(all.drawn.vertices < full.drawn.vertices, "{:?}", all.drawn);
        // A larger error allowance draws coarser levels.
        let coarse = render(ctx, &s, None, 8.0);
        assert!(
            coarse.drawn.triangles < all.drawn.triangles
                && coarse.drawn.vertices < all.drawn.vertices,
            "{coarse:?} {all:?}"
        );
        // Looking away from the crowd: every skinned placement is culled by
        // the sphere of its joints (its node's own world is the origin for
        // all of them).
        let mut away = Camera::new();
        away.target = DVec3::new(0.0, 5000.0, 0.0);
        away.distance = 300.0;
        away.orientation = glam::DQuat::from_rotation_x(1.2);
        let none = render(ctx, &s, Some(away), 1.0);
        assert_eq!(
            none.drawn.full + none.drawn.simplified,
            0,
            "looking at the sky: {:?}",
            none.drawn
        );
        // Close to the centre, looking along the ground: some foxes drawn
        // in full, the far ones simplified, the ones behind culled.
        let mut near = Camera::new();
        near.target = DVec3::new(0.0, 40.0, 0.0);
        near.distance = 400.0;
        near.orientation = glam::DQuat::from_rotation_x(-0.15);
        let r = render(ctx, &s, Some(near), 1.0);
        let d = r.drawn;
        assert!(d.full > 0 && d.simplified > 0, "{d:?}");
        assert!(
            d.full + d.simplified < 1000,
            "some behind the camera: {d:?}"
        );
    });
}

#[test]
fn validate_checks_a_thousand_foxes_with_mixed_clips_against_f64() {
    if common::gpu_skipped("validate foxes") {
        return;
    }
    let o = orrery(&[
        "validate", FOXES, "--json", "--frames", "0..3", "--fps", "2",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(common::validated(&err), "{err}");
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let v = doc["vertices"].as_array().expect("vertex reports");
    for r in v {
        assert_eq!(r["pass"], true, "{r}");
        assert_eq!(r["vertices"], 1000 * 1728, "{r}");
        assert!(r["worst_ratio"].as_f64().unwrap() <= 1.0, "{r}");
    }
}

#[test]
fn ten_thousand_foxes_render_headless() {
    if common::gpu_skipped("10,000 foxes") {
        return;
    }
    let path = ron_scene(
        "tenk",
        &std::fs::read_to_string(common::repo(FOXES))
            .unwrap()
            .replace("gltf/khronos/Fox/glTF-Binary/Fox.glb", "{fox}")
            .replace("count: (1000, 1)", "count: (10000, 1)"),
    );
    let out = path.with_extension("png");
    let o = orrery(&[
        "render",
        path.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--size",
        "320x180",
    ]);
    let (text, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(common::validated(&err), "{err}");
    assert!(text.contains("10000 mesh instances"), "{text}");
    assert!(out.exists());
}

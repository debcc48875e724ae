//! Picking against known placements: the Box, the instanced crowd (every
//! walker a placement of one prototype), rays that miss, the nearer of two
//! hits, and the camera's ray through a pixel.

use glam::DVec3;
use orrery::{
    bind::Binding,
    camera::Camera,
    cpu, flat,
    math::Affine32,
    pick::{Picker, Ray},
    scene::{self, LoadOptions, Scene},
    skin::Skinning,
};

fn worlds_f32(scene: &Scene, f: &flat::Flat, t: f64) -> Vec<Affine32> {
    let locals = match (!scene.clips.is_empty()).then(|| Binding::new(scene, f, 0, None)) {
        Some(b) => b.unwrap().0.locals_f64(&scene.clips, f, t),
        None => f.local.clone(),
    };
    cpu::locals_f32(&cpu::propagate_f64(&f.parent, &locals))
}

fn world_point(w: &Affine32, p: DVec3) -> DVec3 {
    let r = w.rows.map(|r| r.map(f64::from));
    DVec3::new(
        r[0][0] * p.x + r[0][1] * p.y + r[0][2] * p.z + r[0][3],
        r[1][0] * p.x + r[1][1] * p.y + r[1][2] * p.z + r[1][3],
        r[2][0] * p.x + r[2][1] * p.y + r[2][2] * p.z + r[2][3],
    )
}

#[test]
fn a_ray_at_the_box_hits_it_and_one_beside_it_misses() {
    let s = scene::load(
        std::path::Path::new("scenes/gltf/khronos/Box/glTF/Box.gltf"),
        &LoadOptions::default(),
    )
    .unwrap();
    let f = flat::flatten(&s);
    let w = worlds_f32(&s, &f, 0.0);
    let picker = Picker::new(&s, &f).unwrap();
    // The Box is the unit cube around the origin (under a root that turns it).
    let ray = Ray {
        origin: DVec3::new(0.0, 0.0, 5.0),
        dir: DVec3::NEG_Z,
    };
    let hit = picker
        .pick(&s, &w, &ray, Skinning::Linear, None)
        .expect("the box is hit");
    assert_eq!(f.path(&s, hit.slot), "#0/#1", "hit {hit:?}");
    assert!(
        (hit.distance - 4.5).abs() < 1e-6,
        "the front face is 0.5 from the centre: distance {}",
        hit.distance
    );
    let beside = Ray {
        origin: DVec3::new(0.8, 0.0, 5.0),
        dir: DVec3::NEG_Z,
    };
    assert_eq!(picker.pick(&s, &w, &beside, Skinning::Linear, None), None);
    let behind = Ray {
        origin: DVec3::new(0.0, 0.0, 5.0),
        dir: DVec3::Z,
    };
    assert_eq!(
        picker.pick(&s, &w, &behind, Skinning::Linear, None),
        None,
        "nothing behind the eye"
    );
    let b = picker
        .bounds(&s, &w, hit.slot, Skinning::Linear)
        .expect("the box's bounds");
    assert!(
        b.0.cmple(DVec3::splat(-0.5)).all() && b.1.cmpge(DVec3::splat(0.5)).all(),
        "{b:?}"
    );
}

/// In the crowd every walker is a placement of one prototype: a ray down
/// onto one walker's head picks that walker's head, not another
/// placement's, and a ray along a row picks the nearest walker.
#[test]
fn picking_tells_placements_of_one_prototype_apart() {
    let s = scene::builtin::load("crowd").unwrap();
    let f = flat::flatten(&s);
    let t = 1.3;
    let w = worlds_f32(&s, &f, t);
    let picker = Picker::new(&s, &f).unwrap();
    let heads: Vec<usize> = (0..f.len())
        .filter(|&i| f.path(&s, i).ends_with("/head"))
        .collect();
    assert_eq!(heads.len(), 1024, "one head per walker");
    for &head in [heads[0], heads[517], heads[1023]].iter() {
        // The head sphere's centre, from its mesh offset (0, 0.09, 0).
        let top = world_point(&w[head], DVec3::new(0.0, 0.09, 0.0));
        let ray = Ray {
            origin: top + DVec3::new(0.0, 10.0, 0.0),
            dir: DVec3::NEG_Y,
        };
        let hit = picker
            .pick(&s, &w, &ray, Skinning::Linear, None)
            .unwrap_or_else(|| panic!("the head of {} is hit", f.path(&s, head)));
        assert_eq!(
            hit.slot,
            head,
            "expected {}, picked {} at {:?}",
            f.path(&s, head),
            f.path(&s, hit.slot),
            hit.point
        );
        assert!(
            (hit.point.y - (top.y + 0.11)).abs() < 0.02,
            "the head's top: hit at {:?}, centre {top:?}",
            hit.point
        );
    }
    // Along a horizontal ray through two heads from outside the crowd, the
    // nearer head (or something of its walker) comes first.
    let (a, b) = (heads[0], heads[1]);
    let (pa, pb) = (
        world_point(&w[a], DVec3::new(0.0, 0.09, 0.0)),
        world_point(&w[b], DVec3::new(0.0, 0.09, 0.0)),
    );
    let dir = (pb - pa).normalize();
    let ray = Ray {
        origin: pa - dir * 0.5,
        dir,
    };
    let hit = picker.pick(&s, &w, &ray, Skinning::Linear, None).unwrap();
    assert_eq!(hit.slot, a, "picked {}", f.path(&s, hit.slot));
}

#[test]
fn the_camera_ray_through_the_centre_meets_the_target() {
    let mut c = Camera::new();
    c.target = DVec3::new(1.0, 2.0, 3.0);
    let (o, d) = c.ray(320.0, 240.0, 640.0, 480.0);
    assert!((o - c.eye()).length() < 1e-12);
    let to = (c.target - o).normalize();
    assert!((d - to).length() < 1e-12, "{d} against {to}");
    // The right edge of the view is half the horizontal field of view away.
    let (_, right) = c.ray(640.0, 240.0, 640.0, 480.0);
    let half = (c.fov_y * 0.5).tan() * 640.0 / 480.0;
    let angle = right.angle_between(d);
    assert!(
        (angle - half.atan()).abs() < 1e-12,
        "{angle} against {}",
        half.atan()
    );
    // Up in the image is up in the camera.
    let (_, top) = c.ray(320.0, 0.0, 640.0, 480.0);
    assert!(top.dot(c.orientation * DVec3::Y) > 0.0);
}

/// The selection's check along its chain of ancestors gives the numbers of
/// the whole-scene check (`validate`'s bounds), for animated, static and
/// root slots of the crowd.
#[test]
fn a_slot_checked_along_its_ancestors_matches_the_whole_scene_check() {
    let s = scene::builtin::load("crowd").unwrap();
    let f = flat::flatten(&s);
    let t = 1.3;
    let (b, _) = Binding::new(&s, &f, 0, None).unwrap();
    let locals = b.locals_f64(&s.clips, &f, t);
    let reference = cpu::propagate_f64(&f.parent, &locals);
    let sampled = b.local_errors(&s.clips, &f, t);
    let bounds = orrery::compare::error_bounds(&f.parent, &locals, &reference, &sampled);
    let worlds = cpu::propagate_f32(
        &f.parent,
        &b.locals_f32(&cpu::locals_f32(&f.local), t as f32),
    );
    let heads: Vec<usize> = (0..f.len())
        .filter(|&i| f.path(&s, i).ends_with("/head"))
        .collect();
    let animated = b.slots[b.slots.len() / 2].slot as usize;
    for slot in [0, 1, heads[0], heads[700], animated, f.len() - 1] {
        let (local, world, e) =
            orrery::headless::slot_check(&s, &f, Some(&b), t, slot, &worlds[slot]);
        let whole = orrery::compare::slot_errors(&reference[slot], &bounds[slot], &worlds[slot]);
        assert_eq!(local, locals[slot], "{}", f.path(&s, slot));
        assert_eq!(world, reference[slot], "{}", f.path(&s, slot));
        for (a, w, what) in [
            (e.position, whole.position, "position"),
            (e.position_tol, whole.position_tol, "position tolerance"),
            (e.rotation, whole.rotation, "angle"),
            (e.rotation_tol, whole.rotation_tol, "angle tolerance"),
            (e.scale_tol, whole.scale_tol, "scale tolerance"),
        ] {
            assert!(
                (a - w).abs() <= 1e-12 * w.abs().max(1e-30),
                "{} {what}: {a:e} along the chain, {w:e} for the whole scene",
                f.path(&s, slot)
            );
        }
    }
}

/// A skinned mesh is picked where its joints have moved it, not where its
/// bind pose lies: a ray along the outward normal of the triangle that
/// skinning moved farthest hits it there, at the distance it started from.
#[test]
fn a_skinned_mesh_is_picked_where_skinning_put_it() {
    let s = scene::load(
        std::path::Path::new("scenes/gltf/khronos/RiggedSimple/glTF/RiggedSimple.gltf"),
        &LoadOptions::default(),
    )
    .unwrap();
    let f = flat::flatten(&s);
    let t = s.clips[0].duration * 0.5;
    let w = worlds_f32(&s, &f, t);
    let picker = Picker::new(&s, &f).unwrap();
    let drawn = orrery::skin::drawn_primitives(&s, &f).unwrap();
    let d = drawn
        .iter()
        .find(|d| d.skin.is_some())
        .expect("RiggedSimple has a skinned primitive");
    let p = &s.meshes[d.mesh as usize].primitives[d.primitive];
    let skinned: Vec<DVec3> = orrery::skin::positions_f32(&s, d, &w, Skinning::Linear)
        .iter()
        .map(|v| v.as_dvec3())
        .collect();
    let rigid: Vec<DVec3> = p
        .positions
        .iter()
        .map(|&v| world_point(&w[d.slot], glam::Vec3::from(v).as_dvec3()))
        .collect();
    let centre = skinned.iter().sum::<DVec3>() / skinned.len() as f64;
    // The triangle skinning moved farthest from its rigid place.
    let (tri, moved) = p
        .indices
        .chunks_exact(3)
        .map(|c| {
            let m: f64 = c
                .iter()
                .map(|&i| (skinned[i as usize] - rigid[i as usize]).length())
                .sum::<f64>()
                / 3.0;
            (c, m)
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let [a, b, c] = [0, 1, 2].map(|k| skinned[tri[k] as usize]);
    let mid = (a + b + c) / 3.0;
    let mut n = (b - a).cross(c - a).normalize();
    if (mid + n - centre).length() < (mid - centre).length() {
        n = -n;
    }
    assert!(moved > 0.1, "skinning moved the triangle by only {moved}");
    let ray = Ray {
        origin: mid + n * 10.0,
        dir: -n,
    };
    let hit = picker
        .pick(&s, &w, &ray, Skinning::Linear, None)
        .expect("the skinned mesh is hit where it is drawn");
    assert_eq!(hit.slot, d.slot, "{hit:?}");
    assert!(
        (hit.distance - 10.0).abs() < 1e-3,
        "the triangle is 10 from the ray's origin: distance {}",
        hit.distance
    );
    // At the triangle's centroid each corner weighs a third: the joint of
    // the largest summed weight is the one a click selects.
    let mut sum = std::collections::BTreeMap::<u32, f64>::new();
    for &v in tri {
        for (&j, &wt) in p.joints[v as usize].iter().zip(&p.weights[v as usize]) {
            *sum.entry(j).or_default() += wt as f64 / 3.0;
        }
    }
    let (&heaviest, &weight) = sum.iter().max_by(|a, b| a.1.total_cmp(b.1)).unwrap();
    let joints = &d.skin.as_ref().unwrap().1;
    assert_eq!(
        hit.joint,
        Some(joints[heaviest as usize]),
        "expected joint {heaviest} ({}, weight {weight:.3} of {sum:?}), picked {:?}",
        f.path(&s, joints[heaviest as usize]),
        hit.joint.map(|j| f.path(&s, j))
    );
    assert_ne!(hit.joint, Some(d.slot), "a joint, not the mesh's node");
}

/// A morphed mesh is picked where its weights put it (AnimatedMorphCube
/// mid-animation): a ray along the outward normal of the triangle the
/// morph moved farthest hits it at the distance it started from, and
/// without the weights the same ray meets the unmorphed cube elsewhere.
#[test]
fn a_morphed_mesh_is_picked_where_its_weights_put_it() {
    use orrery::bind::morph::Morphs;
    let s = scene::load(
        std::path::Path::new("scenes/gltf/khronos/AnimatedMorphCube/glTF/AnimatedMorphCube.gltf"),
        &LoadOptions::default(),
    )
    .unwrap();
    let f = flat::flatten(&s);
    let t = 1.3;
    let w = worlds_f32(&s, &f, t);
    let b = Binding::new(&s, &f, 0, None).unwrap().0;
    let morphs = Morphs::new(&s, &f, Some(&b)).unwrap();
    let weights = morphs.weights_f32(Some(&b), t as f32);
    let picker = Picker::new(&s, &f).unwrap();
    let drawn = orrery::skin::drawn_primitives(&s, &f).unwrap();
    let d = &drawn[0];
    let own = morphs.of(&weights, d.slot).expect("the cube is morphed");
    assert!(
        own.iter().any(|&x| x.abs() > 0.1),
        "weights at {t}: {own:?}"
    );
    let p = &s.meshes[d.mesh as usize].primitives[d.primitive];
    let world = |m: Option<&[f32]>| -> Vec<DVec3> {
        orrery::skin::morphed_positions_f32(&s, d, &w, Skinning::Linear, m)
            .iter()
            .map(|v| v.as_dvec3())
            .collect()
    };
    let (morphed, rest) = (world(Some(own)), world(None));
    let (tri, moved) = p
        .indices
        .chunks_exact(3)
        .map(|c| {
            let m = c
                .iter()
                .map(|&i| (morphed[i as usize] - rest[i as usize]).length())
                .fold(f64::INFINITY, f64::min);
            (c, m)
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    assert!(moved > 0.05, "the morph moved the triangle by only {moved}");
    let [a, bb, c] = [0, 1, 2].map(|k| morphed[tri[k] as usize]);
    let mid = (a + bb + c) / 3.0;
    let centre = morphed.iter().sum::<DVec3>() / morphed.len() as f64;
    let mut n = (bb - a).cross(c - a).normalize();
    if (mid + n - centre).length() < (mid - centre).length() {
        n = -n;
    }
    let ray = Ray {
        origin: mid + n * 10.0,
        dir: -n,
    };
    let hit = picker
        .pick(&s, &w, &ray, Skinning::Linear, Some((&morphs, &weights)))
        .expect("the morphed cube is hit where it is drawn");
    assert!(
        (hit.distance - 10.0).abs() < 1e-3,
        "the morphed triangle is 10 from the ray's origin: distance {}",
        hit.distance
    );
    let unmorphed = picker.pick(&s, &w, &ray, Skinning::Linear, None);
    assert!(
        unmorphed.is_none_or(|h| (h.distance - 10.0).abs() > 1e-2),
        "without its weights the cube is elsewhere: {unmorphed:?}"
    );
}

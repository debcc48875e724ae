//! The native RON format: every rotation representation, scales, matrices,
//! references by name and index, prototypes, grids, and every error case
//! (each naming the file, the node and the problem).

mod common;

use common::assert_close;
use glam::{DAffine3, DMat3, DQuat, DVec3};
use orrery::{
    flat,
    math::rotation,
    scene::{Local, Scene, SceneError, builtin, graph, ron::load_ron_str},
};

fn load(text: &str) -> Result<Scene, SceneError> {
    load_ron_str("test.ron", text)
}

fn rotation_of(scene: &Scene, node: usize) -> DQuat {
    match scene.nodes[node].local {
        Local::Trs { rotation, .. } => rotation,
        Local::Matrix(_) => panic!("node {node} has a matrix"),
    }
}

fn same_rotation(expected: DQuat, actual: DQuat, what: &str) {
    let err = rotation::angle_between(DMat3::from_quat(expected), DMat3::from_quat(actual));
    assert!(
        err < 1e-12,
        "{what}: expected {expected:?}, actual {actual:?}, off by {err:e} rad"
    );
}

fn error(text: &str) -> String {
    match load(text) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => {
            let msg = e.to_string();
            assert!(
                msg.starts_with("test.ron: "),
                "the message names the file: {msg}"
            );
            msg
        }
    }
}

#[test]
fn every_rotation_representation() {
    let s = load(
        r#"(nodes: [
            (name: "quat", rotation: Quat((0, 0.70710678118654752, 0, 0.70710678118654752))),
            (name: "euler_in", rotation: Euler(order: XYZ, frame: Intrinsic, degrees: (30, 45, 60))),
            (name: "euler_ex", rotation: Euler(order: XYZ, frame: Extrinsic, degrees: (30, 45, 60))),
            (name: "proper", rotation: Euler(order: ZXZ, frame: Intrinsic, degrees: (10, 20, 30))),
            (name: "axis", rotation: AxisAngle(axis: (0, 0, 2), degrees: 90)),
            (name: "vector", rotation: RotationVector((0, 1.5707963267948966, 0))),
            (name: "matrix", rotation: Matrix(((0, -1, 0), (1, 0, 0), (0, 0, 1)))),
        ])"#,
    )
    .unwrap();
    let d = |v: f64| v.to_radians();
    same_rotation(DQuat::from_rotation_y(d(90.0)), rotation_of(&s, 0), "Quat");
    let rx = DQuat::from_rotation_x(d(30.0));
    let ry = DQuat::from_rotation_y(d(45.0));
    let rz = DQuat::from_rotation_z(d(60.0));
    same_rotation(rx * ry * rz, rotation_of(&s, 1), "intrinsic XYZ = Rx Ry Rz");
    same_rotation(rz * ry * rx, rotation_of(&s, 2), "extrinsic XYZ = Rz Ry Rx");
    let proper = DQuat::from_rotation_z(d(10.0))
        * DQuat::from_rotation_x(d(20.0))
        * DQuat::from_rotation_z(d(30.0));
    same_rotation(proper, rotation_of(&s, 3), "intrinsic ZXZ");
    same_rotation(
        DQuat::from_rotation_z(d(90.0)),
        rotation_of(&s, 4),
        "AxisAngle (non-unit axis)",
    );
    same_rotation(
        DQuat::from_rotation_y(d(90.0)),
        rotation_of(&s, 5),
        "RotationVector",
    );
    // Rows (0 -1 0), (1 0 0), (0 0 1): 90° about +Z, taking X to Y.
    same_rotation(
        DQuat::from_rotation_z(d(90.0)),
        rotation_of(&s, 6),
        "Matrix rows",
    );
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
}

#[test]
fn translation_scale_matrix_and_references() {
    let s = load(
        r#"(
            roots: ["a"],
            nodes: [
                (name: "a", translation: (1, 2, 3), scale: 2.0, children: [1, "c"]),
                (name: "b", scale: (1, -2, 3)),
                (name: "c", matrix: (1, 0, 0, 0,  0.5, 1, 0, 0,  0, 0, 1, 0,  4, 5, 6, 1)),
            ],
        )"#,
    )
    .unwrap();
    assert_eq!(s.roots, vec![0]);
    assert_eq!(
        s.nodes[0].children,
        vec![1, 2],
        "children by index and by name"
    );
    let a = s.nodes[0].local.to_affine();
    assert_close(
        &[1.0, 2.0, 3.0],
        &a.translation.to_array(),
        0.0,
        "translation",
    );
    assert_close(
        &DMat3::from_diagonal(DVec3::splat(2.0)).to_cols_array(),
        &a.matrix3.to_cols_array(),
        1e-15,
        "uniform scale",
    );
    let b = s.nodes[1].local.to_affine();
    assert_close(
        &[1.0, 0.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0, 3.0],
        &b.matrix3.to_cols_array(),
        1e-15,
        "per-axis scale",
    );
    // A sheared matrix is kept exactly (column-major, like glTF).
    match s.nodes[2].local {
        Local::Matrix(m) => {
            assert_close(
                &[1.0, 0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 1.0],
                &m.matrix3.to_cols_array(),
                0.0,
                "shear kept",
            );
            assert_close(
                &[4.0, 5.0, 6.0],
                &m.translation.to_array(),
                0.0,
                "matrix translation",
            );
        }
        _ => panic!("node c should keep its matrix"),
    }
}

#[test]
fn prototypes_instances_and_grids_expand() {
    let s = load(
        r#"(nodes: [
            (name: "world", children: ["one", "many"]),
            (name: "one", translation: (5, 0, 0), instance: "arm"),
            (name: "many", grid: (prototype: "arm", count: (3, 2), spacing: (2, 1))),
            (name: "arm", children: ["hand"]),
            (name: "hand", translation: (0, 1, 0)),
        ])"#,
    )
    .unwrap();
    assert_eq!(s.roots, vec![0], "prototypes are not roots by default");
    // world, one, many, 6 cells, 7 arms, 7 hands.
    assert_eq!(graph::validate(&s).unwrap(), 3 + 6 + 7 + 7);
    let f = flat::flatten(&s);
    assert_eq!(f.placements, 7);
    let paths: Vec<String> = (0..f.len()).map(|i| f.path(&s, i)).collect();
    assert!(
        paths.contains(&"world/one/arm/hand".to_string()),
        "{paths:?}"
    );
    assert!(
        paths.contains(&"world/many/cell[2,1]/arm/hand".to_string()),
        "{paths:?}"
    );
    // Cell (2, 1) of a 3 × 2 grid with spacing (2, 1), centred: x = 2, z = 0.5.
    let slot = paths
        .iter()
        .position(|p| p == "world/many/cell[2,1]")
        .unwrap();
    assert_close(
        &[2.0, 0.0, 0.5],
        &f.local[slot].translation.to_array(),
        1e-15,
        "grid cell offset",
    );
}

#[test]
fn non_unit_quaternion_is_normalised_with_a_warning() {
    let s = load(r#"(nodes: [(name: "n", rotation: Quat((0, 0, 0, 2)))])"#).unwrap();
    assert_eq!(rotation_of(&s, 0), DQuat::IDENTITY);
    assert_eq!(s.warnings.len(), 1);
    let w = &s.warnings[0];
    assert!(
        w.contains("test.ron") && w.contains("node 0 \"n\"") && w.contains("normalised"),
        "{w}"
    );
}

#[test]
fn errors_name_file_node_and_problem() {
    let cases: &[(&str, &[&str])] = &[
        (
            r#"(nodes: [(name: "a", children: [0])])"#,
            &["node 0 \"a\"", "own child"],
        ),
        (
            r#"(roots: ["a"], nodes: [(name: "a", children: ["b"]), (name: "b", children: ["c"]), (name: "c", children: ["a"])])"#,
            &["scene root but also a child"],
        ),
        (
            r#"(roots: [], nodes: [(name: "a", children: ["b"]), (name: "b", children: ["c"]), (name: "c", children: ["a"])])"#,
            &["cycle", "\"a\"", "\"b\"", "\"c\""],
        ),
        (
            r#"(nodes: [(name: "p", children: [2]), (name: "q", children: [2]), (name: "kid")])"#,
            &[
                "node 2 \"kid\"",
                "two parents",
                "node 0 \"p\"",
                "node 1 \"q\"",
            ],
        ),
        (
            r#"(nodes: [(name: "a", children: [7])])"#,
            &["node 0 \"a\"", "child index 7 is out of range", "1 nodes"],
        ),
        (
            r#"(nodes: [(name: "a", children: ["nobody"])])"#,
            &["node 0 \"a\"", "no node is named \"nobody\""],
        ),
        (
            r#"(nodes: [(name: "a", children: ["x"]), (name: "x"), (name: "x")])"#,
            &["ambiguous"],
        ),
        (
            r#"(nodes: [(name: "a", translation: (1, NaN, 0))])"#,
            &["node 0 \"a\"", "translation", "not finite"],
        ),
        (
            r#"(nodes: [(name: "a", scale: inf)])"#,
            &["node 0 \"a\"", "scale", "not finite"],
        ),
        (
            r#"(nodes: [(name: "a", rotation: Quat((0, 0, 0, 0)))])"#,
            &["node 0 \"a\"", "zero length"],
        ),
        (
            r#"(nodes: [(name: "a", rotation: Quat((0, NaN, 0, 1)))])"#,
            &["node 0 \"a\"", "not finite"],
        ),
        (
            r#"(nodes: [(name: "a", rotation: AxisAngle(axis: (0, 0, 0), degrees: 10))])"#,
            &["axis", "zero length"],
        ),
        (
            r#"(nodes: [(name: "a", rotation: Euler(order: XYZ, frame: Intrinsic, degrees: (0, inf, 0)))])"#,
            &["Euler", "not finite"],
        ),
        (
            r#"(nodes: [(name: "a", rotation: Matrix(((1, 0, 0), (0, 2, 0), (0, 0, 1))))])"#,
            &["node 0 \"a\"", "not orthonormal"],
        ),
        (
            r#"(nodes: [(name: "a", rotation: Matrix(((-1, 0, 0), (0, 1, 0), (0, 0, 1))))])"#,
            &["determinant -1"],
        ),
        (
            r#"(nodes: [(name: "a", matrix: (1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1), scale: 2.0)])"#,
            &["both `matrix`"],
        ),
        (
            r#"(nodes: [(name: "a", matrix: (1,0,0,1, 0,1,0,0, 0,0,1,0, 0,0,0,1))])"#,
            &["last row"],
        ),
        (
            r#"(nodes: [(name: "a", mesh: 3)])"#,
            &["node 0 \"a\"", "mesh index 3 is out of range"],
        ),
        (
            r#"(meshes: [Sphere(radius: -1)], nodes: [])"#,
            &["mesh 0", "radius is -1"],
        ),
        (r#"(nodes: [(name: "a", instance: "a")])"#, &["cycle"]),
        (
            r#"(nodes: [(name: "w", instance: "p"), (name: "p", children: ["q"]), (name: "q", instance: "p")])"#,
            &["cycle", "instance"],
        ),
        (
            r#"(nodes: [(name: "g", grid: (prototype: "p", count: (100000, 100000), spacing: (1, 1))), (name: "p")])"#,
            &["expands to 20000000001 nodes", "limit"],
        ),
        (
            r#"(nodes: [(name: "g", grid: (prototype: "p", count: (1, 1), spacing: (NaN, 1))), (name: "p")])"#,
            &["grid spacing", "not finite"],
        ),
        (r#"(nodes: [(name: "a", colour: 3)])"#, &["colour"]),
        (
            r#"(nodes: [(name: "a", rotation: Euler(order: XYZ, degrees: (0, 0, 0)))])"#,
            &["frame"],
        ),
        (
            r#"(nodes: [(name: "a",]"#,
            &["invalid orrery scene (RON) at 1:"],
        ),
        (
            r#"(roots: ["zz"], nodes: [])"#,
            &["roots", "no node is named \"zz\""],
        ),
    ];
    for (text, needles) in cases {
        let msg = error(text);
        for n in *needles {
            assert!(
                msg.contains(n),
                "message for\n  {text}\nlacks {n:?}:\n  {msg}"
            );
        }
    }
}

#[test]
fn built_in_scenes_load_and_flatten() {
    for (name, _) in builtin::SCENES {
        let s = builtin::load(name).unwrap_or_else(|e| panic!("builtin:{name}: {e}"));
        assert!(s.warnings.is_empty(), "builtin:{name}: {:?}", s.warnings);
        let f = flat::flatten(&s);
        assert!(f.len() > 10, "builtin:{name} has {} nodes", f.len());
    }
    let e = builtin::load("nope").unwrap_err().to_string();
    assert!(e.contains("builtin:solar_system"), "{e}");
}

#[test]
fn scene_files_on_disk_match_the_embedded_ones() {
    for (name, text) in builtin::SCENES {
        let disk = std::fs::read_to_string(common::repo(&format!("scenes/{name}.ron"))).unwrap();
        assert_eq!(&disk, text, "scenes/{name}.ron");
        let s = orrery::scene::load(
            &common::repo(&format!("scenes/{name}.ron")),
            &Default::default(),
        )
        .unwrap();
        assert!(!s.nodes.is_empty());
    }
}

#[test]
fn a_million_deep_chain_in_ron_loads_and_flattens() {
    const N: usize = 1_000_000;
    let mut text = String::with_capacity(N * 40);
    text.push_str("(roots: [0], nodes: [\n");
    for i in 0..N {
        if i + 1 < N {
            text.push_str(&format!(
                "(translation: (0, 1, 0), children: [{}]),\n",
                i + 1
            ));
        } else {
            text.push_str("(translation: (0, 1, 0)),\n");
        }
    }
    text.push_str("])");
    let s = load(&text).unwrap();
    let f = flat::flatten(&s);
    assert_eq!(f.levels(), N);
    let world = orrery::cpu::propagate_f64(&f.parent, &f.local);
    let last: DAffine3 = world[N - 1];
    assert_eq!(
        last.translation,
        DVec3::new(0.0, N as f64, 0.0),
        "tip of the chain"
    );
    assert_eq!(
        f.path(&s, N - 1).matches('/').count(),
        N - 1,
        "the path walks the whole chain iteratively"
    );
}

/// Every undirected edge of a closed, consistently wound mesh is used by
/// triangles as often in one direction as in the other; the signed volume is
/// positive when the faces point outwards.
fn check_closed(name: &str, p: &orrery::mesh::Primitive) {
    use std::collections::HashMap;
    // Vertices at one position (split for flat-shaded creases) are one
    // point of the surface.
    let mut welded: HashMap<[u32; 3], u32> = HashMap::new();
    let point: Vec<u32> = p
        .positions
        .iter()
        .map(|q| {
            let key = q.map(|c| ((c * 1e5).round() + 0.0).to_bits());
            let next = welded.len() as u32;
            *welded.entry(key).or_insert(next)
        })
        .collect();
    let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
    let mut volume = 0.0f64;
    let v = |i: u32| glam::DVec3::from_array(p.positions[i as usize].map(f64::from));
    for t in p.indices.chunks_exact(3) {
        for k in 0..3 {
            let (a, b) = (point[t[k] as usize], point[t[(k + 1) % 3] as usize]);
            *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
        }
        volume += v(t[0]).dot(v(t[1]).cross(v(t[2]))) / 6.0;
    }
    let open: Vec<_> = edges.iter().filter(|&(_, &n)| n != 0).collect();
    assert!(open.is_empty(), "{name}: unpaired edges {open:?}");
    assert!(volume > 0.0, "{name}: signed volume {volume}");
    for (i, n) in p.normals.iter().enumerate() {
        let len = glam::Vec3::from_array(*n).length();
        assert!(
            (len - 1.0).abs() < 1e-5,
            "{name}: normal {i} has length {len}"
        );
    }
}

#[test]
fn built_in_shapes_are_closed_and_share_their_vertices() {
    use orrery::mesh;
    let c = [1.0; 4];
    for segments in [3, 4, 6, 8, 32] {
        check_closed(
            &format!("sphere {segments}"),
            &mesh::sphere(0.5, segments, c),
        );
        check_closed(
            &format!("capsule {segments}"),
            &mesh::capsule(0.2, 1.0, segments, c),
        );
        check_closed(
            &format!("cylinder {segments}"),
            &mesh::cylinder(0.3, 1.0, segments, c),
        );
        check_closed(
            &format!("cone {segments}"),
            &mesh::cone(0.3, 1.0, segments, c),
        );
    }
    check_closed("box", &mesh::cuboid([1.0, 2.0, 3.0], c));
    // An 8-segment sphere: 3 rings of 8 plus the two poles, 8 + 16 + 16 + 8
    // triangles (fans at the poles).
    let s = mesh::sphere(1.0, 8, c);
    assert_eq!((s.positions.len(), s.indices.len() / 3), (26, 48));
}

#[test]
fn built_in_shapes_carry_the_solid_they_tessellate() {
    use orrery::mesh::SolidKind;
    let s = orrery::scene::ron::load_ron_str(
        "solids.ron",
        r#"(meshes: [
            Box(name: "b", size: (0.8, 0.5, 0.6), offset: (0, 0.1, 0)),
            Sphere(name: "s", radius: 0.4, segments: 12),
            Cylinder(name: "y", radius: 0.3, height: 0.9, offset: (0.05, 0, 0)),
            Capsule(name: "c", radius: 0.1, height: 0.5, segments: 12),
            Cone(name: "k", radius: 0.35, height: 0.8, offset: (0, 0.1, -0.2)),
        ], nodes: [])"#,
    )
    .unwrap();
    let expected = [
        (SolidKind::Box, [0.0, 0.1, 0.0], [0.4, 0.25, 0.3]),
        (SolidKind::Sphere, [0.0; 3], [0.4, 0.0, 0.0]),
        (SolidKind::Cylinder, [0.05, 0.0, 0.0], [0.3, 0.45, 0.0]),
        (SolidKind::Capsule, [0.0; 3], [0.1, 0.15, 0.0]),
        (SolidKind::Cone, [0.0, 0.1, -0.2], [0.35, 0.4, 0.0]),
    ];
    for (mesh, (kind, centre, size)) in s.meshes.iter().zip(expected) {
        let name = mesh.name.as_deref().unwrap();
        let solid = mesh.solid.unwrap_or_else(|| panic!("{name}: no solid"));
        assert_eq!(solid.kind, kind, "{name}");
        for k in 0..3 {
            assert!(
                (solid.centre[k] - centre[k]).abs() < 1e-6
                    && (solid.size[k] - size[k]).abs() < 1e-6,
                "{name}: centre {:?} size {:?}, expected {centre:?} {size:?}",
                solid.centre,
                solid.size
            );
        }
        assert_eq!(solid.color, mesh.primitives[0].base_color, "{name}: colour");
        // The impostor's quad bounds the solid's box: every vertex of the
        // tessellation lies in it, and the box is tight on each axis.
        let half = solid.half_extents();
        let mut reach = [0.0f32; 3];
        for p in &mesh.primitives[0].positions {
            for k in 0..3 {
                let d = (p[k] - solid.centre[k]).abs();
                assert!(
                    d <= half[k] + 1e-5,
                    "{name}: vertex {p:?} outside ±{half:?}"
                );
                reach[k] = reach[k].max(d);
            }
        }
        for k in 0..3 {
            assert!(
                reach[k] >= half[k] * 0.96,
                "{name}: axis {k} reaches {} of a half extent {}",
                reach[k],
                half[k]
            );
        }
    }
}

#[test]
fn info_reports_the_crowds_shape_as_numbers() {
    let scene = orrery::scene::builtin::load("crowd").expect("the built-in crowd");
    let s = orrery::cli::info::Shape::of(&scene);
    assert_eq!(
        (s.source_nodes, s.roots, s.placements, s.nodes),
        (21, 1, 1024, 21_505),
        "(source nodes, roots, placements, flattened nodes)"
    );
    assert_eq!(
        s.widths,
        [
            1, 1024, 1024, 1024, 1024, 1024, 3072, 3072, 5120, 3072, 2048
        ]
    );
    assert_eq!(s.widths.iter().sum::<usize>(), s.nodes);
    assert_eq!(s.bytes_per_node, 100, "parent 4 + local 48 + world 48");
    assert_eq!(
        s.total_bytes(),
        100 * s.nodes
            + s.animation_record_bytes
            + s.key_bytes
            + s.placement_list_bytes
            + s.mesh_bytes
    );
    // 16,384 mesh placements, each a source entry (8 bytes) and a visible one (64).
    assert_eq!(s.placement_list_bytes, 16_384 * 72);
}

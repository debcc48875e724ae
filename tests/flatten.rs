//! Level-order flattening invariants: parents precede children, levels are
//! contiguous and consistent, counts match the source, and the slot → source
//! mapping round-trips. Also the CPU paths on the deep and wide shapes.

mod common;

use std::collections::HashMap;

use orrery::{
    cpu,
    flat::{Flat, NOT_A_CELL, ROOT},
    math::Affine32,
    scene::Scene,
};

fn check_invariants(scene: &Scene, f: &Flat) {
    let levels = f.slot_levels();
    assert_eq!(f.level_offsets[0], 0);
    assert_eq!(*f.level_offsets.last().unwrap() as usize, f.len());
    for (i, &p) in f.parent.iter().enumerate() {
        if p == ROOT {
            assert_eq!(levels[i], 0, "root slot {i} is on level 0");
        } else {
            assert!((p as usize) < i, "parent {p} of slot {i} must precede it");
            assert_eq!(
                levels[p as usize] + 1,
                levels[i],
                "slot {i} is one level below its parent {p}"
            );
        }
    }
    for l in 0..f.levels() {
        assert!(!f.level_range(l).is_empty(), "level {l} is empty");
    }
    // The mapping round-trips: (node, cell, placement) identifies one slot.
    let mut by_source = HashMap::new();
    for (slot, src) in f.source.iter().enumerate() {
        assert!(
            by_source.insert(*src, slot).is_none(),
            "slot {slot}: source {src:?} appears twice"
        );
        assert!((src.node as usize) < scene.nodes.len());
        if src.cell != NOT_A_CELL {
            let g = scene.nodes[src.node as usize]
                .grid
                .as_ref()
                .expect("a cell's node has a grid");
            assert!((src.cell as u64) < g.cells());
        }
    }
    for (slot, src) in f.source.iter().enumerate() {
        assert_eq!(by_source[src], slot);
    }
}

#[test]
fn random_trees_flatten_in_level_order() {
    for (n, window, seed) in [
        (1, 1, 1),
        (2, 1, 2),
        (1000, 3, 3),
        (5000, 1000, 4),
        (20_000, 50, 5),
        (20_000, usize::MAX, 6),
    ] {
        let s = common::random_tree(n, window, seed, true);
        let f = common::flatten(&s);
        assert_eq!(f.len(), n, "every node of a tree gets one slot");
        check_invariants(&s, &f);
    }
}

#[test]
fn dag_crowd_expands_each_placement() {
    let s = common::dag_crowd(40, 25, 9);
    let f = common::flatten(&s);
    let joints = s.nodes.len() - 1;
    assert_eq!(f.placements, 1000);
    assert_eq!(
        f.len(),
        1 + 1000 * (1 + joints),
        "root + cells × (cell + prototype)"
    );
    check_invariants(&s, &f);
    // Each placement holds exactly one copy of each prototype node.
    let mut per_placement: HashMap<u32, usize> = HashMap::new();
    for src in &f.source {
        if src.placement > 0 {
            *per_placement.entry(src.placement).or_default() += 1;
        }
    }
    assert_eq!(per_placement.len(), 1000);
    assert!(
        per_placement.values().all(|&c| c == 1 + joints),
        "{per_placement:?}"
    );
}

#[test]
fn nested_dag_from_the_demo_scene() {
    let s = orrery::scene::builtin::load("dag_demo").unwrap();
    let f = orrery::flat::flatten(&s);
    check_invariants(&s, &f);
    // 24 trees × (cell + tree + 3 × (branch placement + branch + leaves)) + 2 windmills × 7 + world, grove, 2 placements.
    assert_eq!(f.len(), 24 * (2 + 3 * 3) + 2 * 7 + 4);
}

#[test]
fn every_cpu_f32_path_gives_the_same_bits() {
    let crowd = orrery::bench::shape_scene(orrery::bench::Shape::Crowd, 60_000).unwrap();
    for (name, s) in [
        ("chain", common::chain(10_000, 1)),
        ("wide", common::wide(100_000, 2)),
        ("random", common::random_tree(50_000, usize::MAX, 3, true)),
        ("crowd", crowd),
    ] {
        let f = common::flatten(&s);
        check_invariants(&s, &f);
        let locals = cpu::locals_f32(&f.local);
        let one = cpu::propagate_f32(&f.parent, &locals);
        let plan = cpu::CpuPlan::new(&f.parent, &f.level_offsets);
        if name != "chain" {
            assert!(plan.tiles() > 1, "{name}: {} tiles", plan.tiles());
        }
        for kernel in [cpu::Kernel::Portable, cpu::Kernel::Avx, cpu::Kernel::Avx512] {
            let plan = plan.clone().with_kernel(kernel);
            let mut world = vec![];
            plan.run(&f.parent, &locals, &mut world);
            let first = (0..one.len()).find(|&i| one[i] != world[i]);
            assert_eq!(
                first, None,
                "{name}, {kernel:?}, one thread: first differing slot"
            );
            world.clear();
            plan.run_parallel(&f.parent, &locals, &mut world);
            let first = (0..one.len()).find(|&i| one[i] != world[i]);
            assert_eq!(
                first, None,
                "{name}, {kernel:?}, all threads: first differing slot"
            );
        }
        let all = cpu::propagate_f32_parallel(&f.parent, &f.level_offsets, &locals);
        assert!(one == all, "{name}: propagate_f32_parallel");
    }
}

#[test]
fn a_layout_with_descending_parents_is_planned_as_one_sweep() {
    // One root, 100 children, then 100 grandchildren whose parents descend
    // within their level: a valid topological order, but not tileable.
    let mut parent = vec![u32::MAX];
    parent.extend(std::iter::repeat_n(0, 100));
    parent.extend((1..=100u32).rev());
    let offsets = [0, 1, 101, 201];
    assert_eq!(cpu::CpuPlan::new(&parent, &offsets).tiles(), 0);
    let mut ascending = parent.clone();
    ascending[101..].sort();
    assert!(cpu::CpuPlan::new(&ascending, &offsets).tiles() > 0);
    let locals: Vec<Affine32> = (0..parent.len())
        .map(|i| {
            let mut a = Affine32::IDENTITY;
            a.rows[0][3] = i as f32;
            a
        })
        .collect();
    let mut world = vec![];
    cpu::CpuPlan::new(&parent, &offsets).run(&parent, &locals, &mut world);
    assert_eq!(world, cpu::propagate_f32(&parent, &locals));
    // Slot 101's parent is slot 100: x = 0 + 100 + 101.
    assert_eq!(world[101].rows[0][3], 201.0);
}

#[test]
fn a_million_deep_chain_flattens_and_propagates() {
    let s = common::chain(1_000_000, 7);
    let f = common::flatten(&s);
    assert_eq!(f.levels(), 1_000_000);
    let w = cpu::propagate_f64(&f.parent, &f.local);
    assert!(w[999_999].translation.is_finite());
    let w32 = cpu::propagate_f32(&f.parent, &cpu::locals_f32(&f.local));
    assert!(w32[999_999].rows.iter().flatten().all(|v| v.is_finite()));
}

#[test]
fn world_determinant_signs_pick_the_culled_face() {
    // Rotations and positive scales, and one finger mirrored on purpose.
    let arm = orrery::scene::builtin::load("robot_arm").unwrap();
    let f = orrery::flat::flatten(&arm);
    let signs = orrery::flat::world_det_signs(&arm, &f);
    for (i, &sign) in signs.iter().enumerate() {
        let name = f.slot_name(&arm, i);
        let want = if name == "finger_right" { -1 } else { 1 };
        assert_eq!(sign, want, "robot arm slot {i} ({name})");
    }
    // A mirrored parent flips its subtree; an animated scale with a
    // negative key (or a cubic spline) makes the sign unknown below it.
    let text = r#"(
        meshes: [Box(name: "b", size: (1, 1, 1))],
        clips: [(name: "c", channels: [
            (node: "pulse", scale: Linear([(0, (1, 1, 1)), (1, (1, -1, 1))])),
            (node: "grow", scale: Linear([(0, (1, 1, 1)), (1, (2, 2, 2))])),
        ])],
        roots: ["mirror", "pulse", "grow"],
        nodes: [
            (name: "mirror", scale: (-1, 1, 1), children: ["m_child"]),
            (name: "m_child", mesh: "b"),
            (name: "pulse", children: ["p_child"]),
            (name: "p_child", mesh: "b"),
            (name: "grow", scale: (-2, 1, 1), children: ["g_child"]),
            (name: "g_child", mesh: "b"),
        ],
    )"#;
    let s = orrery::scene::ron::load_ron_str("signs.ron", text).unwrap();
    let f = orrery::flat::flatten(&s);
    let signs = orrery::flat::world_det_signs(&s, &f);
    let by_name = |name: &str| {
        let slot = (0..f.len())
            .find(|&i| f.slot_name(&s, i) == name)
            .unwrap_or_else(|| panic!("no slot {name}"));
        signs[slot]
    };
    assert_eq!(by_name("mirror"), -1);
    assert_eq!(by_name("m_child"), -1, "inherits the mirror");
    assert_eq!(by_name("pulse"), 0, "scale key (1, -1, 1)");
    assert_eq!(by_name("p_child"), 0);
    // The animation replaces the static mirror with positive keys.
    assert_eq!(by_name("grow"), 1);
    assert_eq!(by_name("g_child"), 1);
}

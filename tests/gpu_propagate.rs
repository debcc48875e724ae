//! GPU propagation against the f64 reference on lavapipe (or whatever Vulkan
//! device exists), validation layer on: the stress shapes of the foundation
//! issue, every example scene and glTF model, and teardown without leaks.

mod common;

use common::{check_against_reference, with_gpu};
use orrery::{
    cpu,
    gpu::{Context, plan::Step, propagate},
    scene::{self, LoadOptions, builtin},
};

#[test]
fn random_100k_tree_with_non_uniform_and_negative_scales() {
    with_gpu("random_100k_tree", |ctx| {
        let s = common::random_tree(100_000, usize::MAX, 11, true);
        let f = common::flatten(&s);
        let r = check_against_reference(ctx, &s, &f);
        eprintln!(
            "random 100k: {} levels, worst ratio {:.3}",
            f.levels(),
            r.worst_ratio
        );
    });
}

#[test]
fn chain_10k_deep_is_one_column() {
    with_gpu("chain_10k", |ctx| {
        let s = common::chain(10_000, 12);
        let f = common::flatten(&s);
        check_against_reference(ctx, &s, &f);
        assert_eq!(
            orrery::gpu::plan::plan(&f.level_offsets, &f.parent),
            vec![Step::Columns {
                first: 0,
                width: 1,
                depth: 10_000
            }]
        );
    });
}

#[test]
fn chain_1m_deep_propagates_on_the_gpu() {
    with_gpu("chain_1m", |ctx| {
        let s = common::chain(1_000_000, 13);
        let f = common::flatten(&s);
        check_against_reference(ctx, &s, &f);
    });
}

#[test]
fn one_root_with_100k_children() {
    with_gpu("wide_100k", |ctx| {
        let s = common::wide(100_000, 14);
        let f = common::flatten(&s);
        check_against_reference(ctx, &s, &f);
        assert!(
            orrery::gpu::plan::plan(&f.level_offsets, &f.parent)
                .iter()
                .any(|s| matches!(s, Step::Level { count: 100_000, .. }))
        );
    });
}

#[test]
fn a_forest_of_chains_is_one_column_step_from_its_roots() {
    with_gpu("forest", |ctx| {
        // 1,000 roots, each the top of a chain of 6 (wild scales included):
        // one column step whose first level is the roots themselves.
        let mut s = common::random_tree(6000, 1, 19, true);
        for (i, node) in s.nodes.iter_mut().enumerate() {
            node.children = if i % 6 == 5 {
                vec![]
            } else {
                vec![i as u32 + 1]
            };
        }
        s.roots = (0..1000).map(|r| r * 6).collect();
        let f = common::flatten(&s);
        assert_eq!(
            orrery::gpu::plan::plan(&f.level_offsets, &f.parent),
            vec![Step::Columns {
                first: 0,
                width: 1000,
                depth: 6
            }]
        );
        check_against_reference(ctx, &s, &f);
    });
}

#[test]
fn dag_crowd_of_1000_placements() {
    with_gpu("dag_crowd", |ctx| {
        let s = common::dag_crowd(40, 25, 15);
        let f = common::flatten(&s);
        // The prototype's limbs are runs of only children, so below the
        // placements whole levels continue the one above: columns.
        let steps = orrery::gpu::plan::plan(&f.level_offsets, &f.parent);
        assert!(
            steps.iter().any(
                |s| matches!(s, Step::Columns { width, depth, .. } if *width >= 1000 && *depth >= 2)
            ),
            "{steps:?}"
        );
        check_against_reference(ctx, &s, &f);
    });
}

#[test]
fn mixed_shapes_exercise_every_step_kind() {
    with_gpu("mixed_shapes", |ctx| {
        // A wide fan, then chains hanging off a few of its nodes, then a narrow run.
        let mut s = common::wide(2000, 16);
        let n0 = s.nodes.len() as u32;
        let tail = common::chain(300, 17);
        s.nodes.extend(tail.nodes.into_iter().map(|mut n| {
            n.children.iter_mut().for_each(|c| *c += n0);
            n
        }));
        s.nodes[5].children.push(n0);
        let f = common::flatten(&s);
        let steps = orrery::gpu::plan::plan(&f.level_offsets, &f.parent);
        assert!(
            steps.iter().any(|s| matches!(s, Step::Level { .. })),
            "{steps:?}"
        );
        assert!(
            steps
                .iter()
                .any(|s| matches!(s, Step::Columns { first, width: 1, .. } if *first > 0)),
            "{steps:?}"
        );
        check_against_reference(ctx, &s, &f);
        let s = common::random_tree(3000, 2, 18, true);
        let f = common::flatten(&s);
        assert!(
            orrery::gpu::plan::plan(&f.level_offsets, &f.parent)
                .iter()
                .any(|s| matches!(s, Step::Run { .. }))
        );
        check_against_reference(ctx, &s, &f);
    });
}

#[test]
fn example_scenes_and_gltf_models() {
    with_gpu("examples", |ctx| {
        for (name, _) in builtin::SCENES {
            let s = builtin::load(name).unwrap();
            check_against_reference(ctx, &s, &orrery::flat::flatten(&s));
        }
        for path in [
            "scenes/gltf/khronos/Box/glTF/Box.gltf",
            "scenes/gltf/khronos/BoxAnimated/glTF/BoxAnimated.gltf",
            "scenes/gltf/khronos/RiggedFigure/glTF/RiggedFigure.gltf",
            "scenes/gltf/khronos/MultipleScenes/glTF/MultipleScenes.gltf",
            "scenes/gltf/khronos/NegativeScaleTest/glTF/NegativeScaleTest.gltf",
            "scenes/gltf/asset-generator/Node_Attribute/Node_Attribute_07.gltf",
            "scenes/gltf/asset-generator/Node_Attribute/Node_Attribute_08.gltf",
            "scenes/gltf/asset-generator/Node_NegativeScale/Node_NegativeScale_06.gltf",
        ] {
            let s = scene::load(&common::repo(path), &LoadOptions::default()).unwrap();
            check_against_reference(ctx, &s, &orrery::flat::flatten(&s));
        }
    });
}

#[test]
fn node_attribute_07_and_08_identical_on_the_gpu() {
    with_gpu("node_attribute_gpu", |ctx| {
        let run = |p: &str| {
            let s = scene::load(&common::repo(p), &LoadOptions::default()).unwrap();
            let f = orrery::flat::flatten(&s);
            let w = propagate::propagate_once(
                ctx,
                &f.parent,
                &f.level_offsets,
                &cpu::locals_f32(&f.local),
                None,
            )
            .unwrap();
            w.worlds
        };
        let a = run("scenes/gltf/asset-generator/Node_Attribute/Node_Attribute_07.gltf");
        let b = run("scenes/gltf/asset-generator/Node_Attribute/Node_Attribute_08.gltf");
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            for (r, (rx, ry)) in x.rows.iter().zip(&y.rows).enumerate() {
                for c in 0..4 {
                    assert!(
                        (rx[c] - ry[c]).abs() <= 2e-7,
                        "node {i} row {r} col {c}: 07 {} vs 08 {}",
                        rx[c],
                        ry[c]
                    );
                }
            }
        }
    });
}

#[test]
fn staging_upload_and_readback_path() {
    with_gpu("staging", |ctx| {
        ctx.force_staging(true);
        let s = common::random_tree(5000, usize::MAX, 20, true);
        let f = common::flatten(&s);
        let staged = propagate::propagate_once(
            ctx,
            &f.parent,
            &f.level_offsets,
            &cpu::locals_f32(&f.local),
            None,
        );
        ctx.force_staging(false);
        let direct = propagate::propagate_once(
            ctx,
            &f.parent,
            &f.level_offsets,
            &cpu::locals_f32(&f.local),
            None,
        )
        .unwrap();
        assert!(
            staged.unwrap().worlds == direct.worlds,
            "staged and mapped transfers give the same bytes"
        );
    });
}

#[test]
fn empty_scene_does_not_crash() {
    with_gpu("empty", |ctx| {
        let s = common::scene(vec![], vec![]);
        let f = common::flatten(&s);
        let run = propagate::propagate_once(ctx, &f.parent, &f.level_offsets, &[], None).unwrap();
        assert!(run.worlds.is_empty() && run.steps.is_empty());
    });
}

/// Bytes one storage binding may see in the window tests: 1,000 worlds,
/// so scenes of a few thousand slots need several windows.
const SMALL_RANGE: u64 = 48 * 1000;

#[test]
fn scenes_past_one_storage_binding_are_split_across_windows() {
    with_gpu("windows", |ctx| {
        ctx.cap_storage_range(Some(SMALL_RANGE));
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            for (what, s) in [
                ("random tree", common::random_tree(20_000, 3_000, 71, false)),
                ("deep random tree", common::random_tree(5_000, 8, 76, false)),
                ("wide", common::wide(5_000, 72)),
                ("chain", common::chain(5_000, 73)),
                ("DAG crowd", common::dag_crowd(24, 24, 74)),
            ] {
                let f = common::flatten(&s);
                let p = propagate::Propagator::new(
                    ctx,
                    &f.parent,
                    &f.level_offsets,
                    &cpu::locals_f32(&f.local),
                )
                .unwrap();
                let (steps, dispatches) = (p.steps().len(), p.dispatches().len());
                p.destroy(ctx);
                assert!(
                    dispatches > steps,
                    "{what} ({} slots): {steps} steps, {dispatches} dispatches",
                    f.parent.len()
                );
                check_against_reference(ctx, &s, &f);
            }
            // The sampler's records and locals are windowed too.
            let s = common::animated_crowd(24, 24, 75);
            let a = common::Animated::new(&s, 0, orrery::anim::Wrap::Loop);
            let worst = common::check_animated(ctx, &a, &[0.0, 0.7, 3.1]);
            assert!(worst <= 1.0, "animated crowd across windows: {worst}");
        }));
        ctx.cap_storage_range(None);
        if let Err(e) = result {
            std::panic::resume_unwind(e);
        }
    });
}

/// A context of its own, destroyed at the end: the validation layer reports
/// any object left alive at vkDestroyDevice as an error.
#[test]
fn teardown_reports_no_leaks_or_errors() {
    if common::gpu_skipped("teardown") {
        return;
    }
    let ctx: Context = common::new_context();
    let s = common::random_tree(1000, 8, 19, true);
    let f = common::flatten(&s);
    let p = propagate::Propagator::new(
        &ctx,
        &f.parent,
        &f.level_offsets,
        &cpu::locals_f32(&f.local),
    )
    .unwrap();
    let ns = p.run(&ctx).unwrap();
    if ctx.info.timestamp_period_ns.is_some() {
        assert!(ns.is_some_and(|ns| ns > 0.0), "timestamps measured {ns:?}");
    }
    let worlds = p.read_worlds(&ctx).unwrap();
    assert_eq!(worlds.len(), 1000);
    p.destroy(&ctx);
    let before = ctx.validation_report();
    let watch = ctx.validation_watch();
    drop(ctx);
    let report = watch.report();
    assert_eq!(before.errors, 0, "{:#?}", before.messages);
    assert_eq!(report.errors, 0, "{:#?}", report.messages);
}

/// Workgroups along x in the 2-D grid tests: small, so that the boundary
/// of one row of workgroups (`CAP × 64` invocations) is a small scene, and
/// above `NARROW_LEVEL` so that such a level gets a dispatch of its own.
const CAP: u32 = 5;

#[test]
fn wide_levels_and_columns_across_the_2d_grid_boundary() {
    with_gpu("grid_boundary", |ctx| {
        let row = CAP * 64;
        ctx.cap_workgroups_x(Some(CAP));
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            for n in [row - 1, row, row + 1, 2 * row, 2 * row + 1, 5 * row + 7] {
                let s = common::wide(n as usize, 40 + n as u64);
                let f = common::flatten(&s);
                assert!(
                    orrery::gpu::plan::plan(&f.level_offsets, &f.parent)
                        .iter()
                        .any(|s| matches!(s, Step::Level { count, .. } if *count == n)),
                    "a level of {n} slots"
                );
                check_against_reference(ctx, &s, &f);
                // A forest of n chains of 4: n columns.
                let mut s = common::random_tree(4 * n as usize, 1, 50 + n as u64, true);
                for (i, node) in s.nodes.iter_mut().enumerate() {
                    node.children = if i % 4 == 3 {
                        vec![]
                    } else {
                        vec![i as u32 + 1]
                    };
                }
                s.roots = (0..n).map(|r| r * 4).collect();
                let f = common::flatten(&s);
                assert_eq!(
                    orrery::gpu::plan::plan(&f.level_offsets, &f.parent),
                    vec![Step::Columns {
                        first: 0,
                        width: n,
                        depth: 4
                    }],
                    "{n} columns"
                );
                check_against_reference(ctx, &s, &f);
            }
        }));
        ctx.cap_workgroups_x(None);
        if let Err(e) = result {
            std::panic::resume_unwind(e);
        }
    });
}

#[test]
fn sampling_across_the_2d_grid_boundary() {
    with_gpu("sampling_grid_boundary", |ctx| {
        // The animated crowd samples 10 joints per placement: with 5
        // workgroups along x (320 invocations a row), 40 and 80 placements
        // take 2 and 3 rows.
        ctx.cap_workgroups_x(Some(CAP));
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            for (nx, nz) in [(8, 5), (10, 8)] {
                let s = common::animated_crowd(nx, nz, 60);
                let a = common::Animated::new(&s, 0, orrery::anim::Wrap::Loop);
                let animated = a.binding.slots.len();
                assert!(
                    animated > (CAP * 64) as usize,
                    "{animated} animated slots reach past one row of workgroups"
                );
                common::check_animated(ctx, &a, &[0.0, 0.37, 0.9]);
            }
        }));
        ctx.cap_workgroups_x(None);
        if let Err(e) = result {
            std::panic::resume_unwind(e);
        }
    });
}

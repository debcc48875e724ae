//! The probabilistic bound (`compare::probable_bounds`, after Higham and
//! Mary): never looser than the rigorous one, holding every f32 world of
//! deep random trees, and tighter by a growing factor down a long chain.

mod common;

use orrery::{compare, cpu, math::Affine32};

type Rows = [[f64; 4]; 3];

/// A scene's f64 worlds, its f32 worlds (the GPU's formula on the CPU) and
/// both bounds, in its rest pose.
struct Checked {
    w64: Vec<glam::DAffine3>,
    w32: Vec<Affine32>,
    rigorous: Vec<Rows>,
    probable: Vec<Rows>,
    levels: usize,
}

fn worlds_and_bounds(scene: &orrery::scene::Scene) -> Checked {
    let f = common::flatten(scene);
    let w64 = cpu::propagate_f64(&f.parent, &f.local);
    let l32: Vec<Affine32> = f.local.iter().map(Affine32::from_daffine).collect();
    let w32 = cpu::propagate_f32(&f.parent, &l32);
    let rigorous = compare::error_bounds(&f.parent, &f.local, &w64, &[]);
    let probable = compare::probable_bounds(&f.parent, &f.local, &w64, &[], &rigorous);
    Checked {
        w64,
        w32,
        rigorous,
        probable,
        levels: f.levels(),
    }
}

#[test]
fn the_probabilistic_bound_holds_every_f32_world_of_deep_random_trees() {
    let (mut worst, mut checked) = ((0.0f64, 0u64, 0usize), 0usize);
    for seed in 0..40u64 {
        // Parents among the previous 3 nodes: trees ~150 levels deep.
        let scene = common::random_tree(600, 3, seed, seed % 2 == 0);
        let Checked {
            w64,
            w32,
            rigorous,
            probable,
            ..
        } = worlds_and_bounds(&scene);
        for i in 0..w64.len() {
            for r in 0..3 {
                for c in 0..4 {
                    assert!(
                        probable[i][r][c] <= rigorous[i][r][c],
                        "tree {seed} slot {i} entry ({r}, {c}): probabilistic {:e} > rigorous {:e}",
                        probable[i][r][c],
                        rigorous[i][r][c]
                    );
                }
            }
            let ratio = compare::slot_errors(&w64[i], &probable[i], &w32[i]).ratio();
            assert!(
                ratio <= 1.0,
                "tree {seed} slot {i}: the f32 world's error is {ratio:.3} of its probabilistic bound"
            );
            if ratio > worst.0 {
                worst = (ratio, seed, i);
            }
            checked += 1;
        }
    }
    println!(
        "probabilistic bound: {checked} f32 worlds of 40 random trees, worst error {:.3} of its bound (tree {}, slot {})",
        worst.0, worst.1, worst.2
    );
}

#[test]
fn down_a_400_deep_chain_the_probabilistic_bound_tightens() {
    // Window 1: each node the child of the one before.
    let scene = common::random_tree(400, 1, 7, false);
    let Checked {
        w64,
        w32,
        rigorous,
        probable,
        levels,
    } = worlds_and_bounds(&scene);
    assert_eq!(levels, 400, "a chain of 400 levels");
    let position = |b: &Rows| (b[0][3].powi(2) + b[1][3].powi(2) + b[2][3].powi(2)).sqrt();
    let mut line = String::new();
    for depth in [0usize, 10, 100, 399] {
        let (p, r) = (position(&probable[depth]), position(&rigorous[depth]));
        let e = (w64[depth].translation - w32[depth].to_daffine().translation).length();
        line += &format!(
            " depth {depth}: error {e:.2e}, probabilistic {p:.2e}, rigorous {r:.2e} ({:.2}×);",
            p / r
        );
        if depth == 0 {
            assert_eq!(p, r, "a root's one rounding gains nothing");
        }
        if depth == 399 {
            assert!(
                p < 0.25 * r,
                "at depth 399 the probabilistic position bound {p:e} is not under ¼ of the rigorous {r:e}"
            );
            assert!(e <= p, "at depth 399 the error {e:e} is over {p:e}");
        }
    }
    println!("probabilistic vs rigorous position bounds:{line}");
}

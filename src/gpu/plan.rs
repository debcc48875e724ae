//! Chooses, from the flattened shape alone, how the GPU walks the levels:
//! a dispatch per wide level, one workgroup looping over a run of narrow
//! levels, or columns: one invocation per slot of a level walking straight
//! down through the levels below it that merely continue it (every slot
//! with exactly one child, children in the same order), carrying the world
//! transform in registers. A chain of width-1 levels is one column, so a
//! 1,000,000-deep chain is one dispatch, not a million; a crowd's spines
//! are 1,024 columns side by side.
//!
//! The thresholds are from lavapipe's costs (a dispatch plus its barrier
//! ≈ 18 µs ≈ the work of ~200 slots on one core) and suit real GPUs too,
//! where a dispatch is a few µs and one workgroup is a tiny share of the chip.
//! On lavapipe each 32-bit storage access costs about the same whatever the
//! kernel, so what a scheme is worth is the accesses it saves: per slot a
//! level step makes 37 (parent index, parent world, local, world), a column
//! below its first level 24 (local, world).

/// A level at most this wide is walked inside a single-workgroup run.
pub const NARROW_LEVEL: u32 = 256;
/// Columns of narrow levels need this many levels (a chain: width 1) to get
/// their own dispatch instead of joining a run; wide columns need two.
pub const MIN_CHAIN: usize = 4;
/// The most levels one invocation walks in one dispatch (a column's depth,
/// a run's levels); deeper columns and longer runs are split into several
/// steps, each starting from the worlds the one before wrote.
///
/// llvmpipe (lavapipe) ends every shader loop after 65,535 iterations
/// (gallivm's `LP_MAX_TGSI_LOOP_ITERATIONS`, a guard against hangs), so a
/// 65,537-deep chain walked in one loop left its last slot unwritten. A
/// bound well below that also keeps one invocation's work short on GPUs
/// with a watchdog; a dispatch per 16,384 levels costs a 1,000,000-deep
/// chain 62 dispatches (~1 ms on lavapipe) against ~50 ms of composing.
pub const MAX_LOOP_LEVELS: u32 = 16_384;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// One wide level: slots `first .. first + count`, one invocation each.
    Level { first: u32, count: u32 },
    /// Levels `first_level .. end_level`, one workgroup, barrier between levels.
    Run { first_level: u32, end_level: u32 },
    /// `depth` consecutive levels of `width` slots starting at slot `first`,
    /// where the parent of slot `i` of every level but the first is slot
    /// `i - width`: invocation `k` walks slots `first + k + d·width`,
    /// `d = 0 .. depth`. A chain is `width` 1.
    Columns { first: u32, width: u32, depth: u32 },
}

/// The steps for a hierarchy with these level offsets and parents
/// (`parents[i]` for slot `i`, `u32::MAX` for roots).
pub fn plan(level_offsets: &[u32], parents: &[u32]) -> Vec<Step> {
    let levels = level_offsets.len().saturating_sub(1);
    let width = |l: usize| level_offsets[l + 1] - level_offsets[l];
    // column[l]: how many levels, from l down, each continue the one above.
    let mut column = vec![1usize; levels];
    for l in (0..levels.saturating_sub(1)).rev() {
        if continues(level_offsets, parents, l + 1) {
            column[l] = column[l + 1] + 1;
        }
    }
    let columns_at = |l: usize| {
        let depth = column[l];
        (depth >= MIN_CHAIN || (depth >= 2 && width(l) > NARROW_LEVEL)).then_some(depth)
    };
    let mut steps = Vec::new();
    let mut l = 0;
    while l < levels {
        if let Some(depth) = columns_at(l) {
            // Split at MAX_LOOP_LEVELS; a piece's first level reads its
            // parents' worlds (the previous piece's last level) from memory.
            let w = width(l);
            let mut done = 0;
            while done < depth {
                let d = (depth - done).min(MAX_LOOP_LEVELS as usize);
                steps.push(Step::Columns {
                    first: level_offsets[l + done],
                    width: w,
                    depth: d as u32,
                });
                done += d;
            }
            l += depth;
        } else if width(l) > NARROW_LEVEL {
            steps.push(Step::Level {
                first: level_offsets[l],
                count: width(l),
            });
            l += 1;
        } else {
            // A maximal run of narrow levels that start no columns.
            let start = l;
            while l < levels
                && l - start < MAX_LOOP_LEVELS as usize
                && width(l) <= NARROW_LEVEL
                && columns_at(l).is_none()
            {
                l += 1;
            }
            steps.push(Step::Run {
                first_level: start as u32,
                end_level: l as u32,
            });
        }
    }
    steps
}

/// Whether level `l` (≥ 1) continues level `l - 1`: as wide, and the parent
/// of its `k`-th slot is the `k`-th slot of the level above.
fn continues(level_offsets: &[u32], parents: &[u32], l: usize) -> bool {
    let (above, start, end) = (level_offsets[l - 1], level_offsets[l], level_offsets[l + 1]);
    end - start == start - above
        && parents[start as usize..end as usize]
            .iter()
            .zip(above..)
            .all(|(&p, k)| p == k)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROOT: u32 = u32::MAX;

    /// Level offsets and parents for levels of these widths where level `l`
    /// continues level `l - 1` when `continued[l]`, and otherwise hangs
    /// every slot from the first slot of the level above.
    fn shape(widths: &[u32], continued: &[bool]) -> (Vec<u32>, Vec<u32>) {
        let mut o = vec![0];
        let mut parents = Vec::new();
        for (l, &w) in widths.iter().enumerate() {
            let start = *o.last().unwrap();
            o.push(start + w);
            for k in 0..w {
                parents.push(match l {
                    0 => ROOT,
                    _ if continued[l] => o[l - 1] + k,
                    _ => o[l - 1],
                });
            }
        }
        (o, parents)
    }

    fn fan(widths: &[u32]) -> (Vec<u32>, Vec<u32>) {
        shape(widths, &vec![false; widths.len()])
    }

    #[test]
    fn deep_chain_is_one_column_in_pieces_of_at_most_max_loop_levels() {
        let n = 1_000_000u32;
        let (o, p) = fan(&vec![1; n as usize]);
        let m = MAX_LOOP_LEVELS;
        let mut expected: Vec<Step> = (0..n / m)
            .map(|k| Step::Columns {
                first: k * m,
                width: 1,
                depth: m,
            })
            .collect();
        expected.push(Step::Columns {
            first: n / m * m,
            width: 1,
            depth: n % m,
        });
        assert_eq!(plan(&o, &p), expected);
    }

    #[test]
    fn chains_at_the_loop_bound_split_exactly_there() {
        let m = MAX_LOOP_LEVELS;
        for (n, depths) in [
            (m - 1, vec![m - 1]),
            (m, vec![m]),
            (m + 1, vec![m, 1]),
            (2 * m, vec![m, m]),
        ] {
            let (o, p) = fan(&vec![1; n as usize]);
            let got: Vec<u32> = plan(&o, &p)
                .iter()
                .map(|s| match *s {
                    Step::Columns { depth, .. } => depth,
                    other => panic!("chain of {n}: {other:?} is not a column"),
                })
                .collect();
            assert_eq!(got, depths, "chain of {n} levels");
        }
    }

    #[test]
    fn long_narrow_runs_are_split_at_the_loop_bound() {
        // Width-2 levels whose slots swap parents: no columns, one long run.
        let m = MAX_LOOP_LEVELS;
        let levels = 2 * m + 3;
        let mut o = vec![0u32];
        let mut parents = Vec::new();
        for l in 0..levels {
            let start = *o.last().unwrap();
            o.push(start + 2);
            if l == 0 {
                parents.extend([ROOT, ROOT]);
            } else {
                parents.extend([start - 1, start - 2]);
            }
        }
        assert_eq!(
            plan(&o, &parents),
            vec![
                Step::Run {
                    first_level: 0,
                    end_level: m
                },
                Step::Run {
                    first_level: m,
                    end_level: 2 * m
                },
                Step::Run {
                    first_level: 2 * m,
                    end_level: levels
                },
            ]
        );
    }

    #[test]
    fn wide_levels_get_a_dispatch_each_and_narrow_ones_share_a_run() {
        let (o, p) = fan(&[1, 3, 1000, 5, 5, 1, 1, 1, 1, 1, 2]);
        assert_eq!(
            plan(&o, &p),
            vec![
                Step::Run {
                    first_level: 0,
                    end_level: 2
                },
                Step::Level {
                    first: 4,
                    count: 1000
                },
                Step::Run {
                    first_level: 3,
                    end_level: 5
                },
                Step::Columns {
                    first: 1014,
                    width: 1,
                    depth: 5
                },
                Step::Run {
                    first_level: 10,
                    end_level: 11
                },
            ]
        );
    }

    #[test]
    fn continued_wide_levels_become_columns() {
        // The crowd's shape: a root, 1,024 placements each on a spine of
        // five, a fan of three, one more level each, then narrower fans.
        let w = 1024;
        let widths = [1, w, w, w, w, w, 3 * w, 3 * w, 5 * w, 3 * w];
        let continued = [
            false, false, true, true, true, true, false, true, false, false,
        ];
        let (o, p) = shape(&widths, &continued);
        assert_eq!(
            plan(&o, &p),
            vec![
                Step::Run {
                    first_level: 0,
                    end_level: 1
                },
                Step::Columns {
                    first: 1,
                    width: w,
                    depth: 5
                },
                Step::Columns {
                    first: o[6],
                    width: 3 * w,
                    depth: 2
                },
                Step::Level {
                    first: o[8],
                    count: 5 * w
                },
                Step::Level {
                    first: o[9],
                    count: 3 * w
                },
            ]
        );
    }

    #[test]
    fn equal_widths_in_another_order_are_not_columns() {
        // Level 2 is as wide as level 1, but its first two slots swap parents.
        let (o, mut p) = shape(&[1, 500, 500], &[false, false, true]);
        p.swap(501, 502);
        assert_eq!(
            plan(&o, &p),
            vec![
                Step::Run {
                    first_level: 0,
                    end_level: 1
                },
                Step::Level {
                    first: 1,
                    count: 500
                },
                Step::Level {
                    first: 501,
                    count: 500
                },
            ]
        );
    }

    #[test]
    fn short_narrow_columns_stay_in_their_run() {
        let (o, p) = shape(&[2, 2, 2, 7], &[false, true, true, false]);
        assert_eq!(
            plan(&o, &p),
            vec![Step::Run {
                first_level: 0,
                end_level: 4
            }]
        );
    }

    #[test]
    fn empty_scene_has_no_steps() {
        assert_eq!(plan(&[0], &[]), vec![]);
    }
}

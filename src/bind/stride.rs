//! A clip's stride, measured in f64 from its own keys: the ground speed an
//! in-place locomotion clip implies, and how much its planted feet slide
//! when the character travels at that speed (the foot-skate figure).
//!
//! The skeleton is the flattened subtree of the lowest common ancestor of
//! the clip's animated slots in its first placement; its feet are the leaves of that
//! subtree that come within a tenth of the skeleton's height of its lowest
//! point. "Up" is +Y (glTF's), so the ground is the XZ plane of the model (the
//! frame of its placement, or the scene's outside any).
//! Over one cycle, sampled at [`SAMPLES_PER_SECOND`] (at least
//! [`MIN_SAMPLES`] frames), a foot is *planted* in the frames where its
//! height is within [`PLANTED`] of its own vertical range above its lowest.
//!
//! - **Ground speed**: the placement's travel that stops the planted feet
//!   on average (minus the mean over the feet of each one's mean
//!   horizontal velocity over its planted frames, in the skeleton's parent
//!   frame: central differences, wrapping around the loop), plus the
//!   clip's own root motion (the root's mean velocity): its length the
//!   speed, its direction the heading.
//! - **Foot skate**: with the body moving at that velocity (the placement
//!   adding what the clip's own root motion lacks), each foot's mean
//!   horizontal world speed over its planted frames divided by the body's
//!   speed (0: feet stay put; 1: they slide as fast as the body moves).

use glam::{DAffine3, DQuat, DVec3};

use crate::{
    anim::{Clip, Path, sample},
    flat::Flat,
    scene::{Local, Scene},
};

/// Frames a second the clip is sampled at.
pub const SAMPLES_PER_SECOND: f64 = 240.0;
/// The fewest frames a cycle is sampled at.
pub const MIN_SAMPLES: usize = 64;
/// Feet are the skeleton's leaves that come within this share of its
/// height of its lowest point.
pub const FOOT_REACH: f64 = 0.1;
/// A foot is planted within this share of its vertical range above its
/// lowest point.
pub const PLANTED: f64 = 0.1;

/// One foot's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Foot {
    /// Its flattened slot, and its node's name.
    pub slot: usize,
    pub name: String,
    /// Frames it is planted in, of the cycle's.
    pub planted: usize,
    /// Mean horizontal speed over its planted frames, at the measured
    /// ground velocity, divided by the body's speed.
    pub skate: f64,
    /// Its lowest and highest height over the cycle (model frame).
    pub low: f64,
    pub high: f64,
}

/// A clip's stride: see the [module](self).
#[derive(Debug, Clone, PartialEq)]
pub struct Stride {
    /// Ground speed, world units per second of clip time.
    pub speed: f64,
    /// Unit horizontal heading (zero when the speed is zero).
    pub heading: DVec3,
    /// The skeleton's root slot.
    pub root: usize,
    pub feet: Vec<Foot>,
    /// Frames sampled over the cycle.
    pub frames: usize,
    /// The skeleton's height range over the cycle (lowest to highest
    /// point), scene units.
    pub height: f64,
}

impl Stride {
    /// Whether the clip stands (an idle): its ground speed is under 1 % of
    /// its skeleton's height a second.
    pub fn stands(&self) -> bool {
        self.speed < 0.01 * self.height
    }

    /// The mean of the feet's skate figures.
    pub fn skate(&self) -> f64 {
        self.feet.iter().map(|f| f.skate).sum::<f64>() / self.feet.len().max(1) as f64
    }
}

/// Measures clip `clip` of `scene` (flattened as `flat`); `None` when the
/// clip animates no slot, lasts no time, or its skeleton has no foot that
/// moves.
pub fn measure(scene: &Scene, flat: &Flat, clip: usize) -> Option<Stride> {
    let c: &Clip = scene.clips.get(clip)?;
    if c.duration <= 0.0 || !c.duration.is_finite() {
        return None;
    }
    let animated = |node: u32| c.channels.iter().any(|ch| ch.node == node);
    let first = (0..flat.len()).find(|&s| animated(flat.source[s].node))?;
    let placement = flat.source[first].placement;
    let root = skeleton_root(flat, first, &animated)?;
    // The subtree of `root`: slots are in level order, so a slot is inside
    // when its parent is.
    let mut inside = vec![false; flat.len()];
    inside[root] = true;
    let mut slots = vec![root];
    let mut has_child = vec![false; flat.len()];
    for s in root + 1..flat.len() {
        let p = flat.parent[s];
        if p != u32::MAX && inside[p as usize] {
            inside[s] = true;
            has_child[p as usize] = true;
            slots.push(s);
        }
    }
    let above = parent_frame(flat, root, placement);
    let frames = ((c.duration * SAMPLES_PER_SECOND).ceil() as usize).max(MIN_SAMPLES);
    let dt = c.duration / frames as f64;
    // Worlds of the subtree's slots (their index in `slots`) per frame.
    let index: std::collections::HashMap<usize, usize> =
        slots.iter().enumerate().map(|(i, &s)| (s, i)).collect();
    let positions: Vec<Vec<DVec3>> = (0..frames)
        .map(|f| {
            let t = f as f64 * dt;
            let mut world = vec![DAffine3::IDENTITY; slots.len()];
            for (i, &s) in slots.iter().enumerate() {
                let local = local_at(scene, c, flat, s, t);
                world[i] = if s == root {
                    above * local
                } else {
                    world[index[&(flat.parent[s] as usize)]] * local
                };
            }
            world.iter().map(|w| w.translation).collect()
        })
        .collect();
    let height = |f: usize, i: usize| positions[f][i].y;
    let lowest = (0..frames)
        .flat_map(|f| (0..slots.len()).map(move |i| (f, i)))
        .map(|(f, i)| height(f, i))
        .fold(f64::INFINITY, f64::min);
    let highest = (0..frames)
        .flat_map(|f| (0..slots.len()).map(move |i| (f, i)))
        .map(|(f, i)| height(f, i))
        .fold(f64::NEG_INFINITY, f64::max);
    let reach = FOOT_REACH * (highest - lowest);
    let flat_xz = |v: DVec3| DVec3::new(v.x, 0.0, v.z);
    let velocity = |i: usize, f: usize| {
        let (a, b) = ((f + frames - 1) % frames, (f + 1) % frames);
        flat_xz(positions[b][i] - positions[a][i]) / (2.0 * dt)
    };
    struct Candidate {
        i: usize,
        planted: Vec<usize>,
        range: (f64, f64),
    }
    let feet: Vec<Candidate> = (0..slots.len())
        .filter(|&i| !has_child[slots[i]])
        .filter_map(|i| {
            let (lo, hi) = (0..frames).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), f| {
                (lo.min(height(f, i)), hi.max(height(f, i)))
            });
            if lo > lowest + reach || hi - lo <= 1e-9 * (highest - lowest).max(1e-300) {
                return None;
            }
            let planted: Vec<usize> = (0..frames)
                .filter(|&f| height(f, i) <= lo + PLANTED * (hi - lo))
                .collect();
            Some(Candidate {
                i,
                planted,
                range: (lo, hi),
            })
        })
        .collect();
    if feet.is_empty() {
        return None;
    }
    let mean = |v: &mut dyn Iterator<Item = DVec3>| {
        let (sum, n) = v.fold((DVec3::ZERO, 0usize), |(s, n), x| (s + x, n + 1));
        sum / n.max(1) as f64
    };
    // Minus each planted foot's velocity relative to the root.
    let ground = mean(&mut feet.iter().map(|foot| {
        mean(
            &mut foot
                .planted
                .iter()
                .map(|&f| velocity(0, f) - velocity(foot.i, f)),
        )
    }));
    let speed = ground.length();
    let heading = if speed > 0.0 {
        ground / speed
    } else {
        DVec3::ZERO
    };
    // The body moves at `ground`: the placement adds what the clip's own
    // root motion lacks.
    let root_travel = mean(&mut (0..frames).map(|f| velocity(0, f)));
    let travel = ground - root_travel;
    let body = speed.max(1e-300);
    let name = |s: usize| {
        scene.nodes[flat.source[s].node as usize]
            .name
            .clone()
            .unwrap_or_else(|| format!("slot {s}"))
    };
    let feet = feet
        .iter()
        .map(|foot| {
            let slide = foot
                .planted
                .iter()
                .map(|&f| (travel + velocity(foot.i, f)).length())
                .sum::<f64>()
                / foot.planted.len().max(1) as f64;
            Foot {
                slot: slots[foot.i],
                name: name(slots[foot.i]),
                planted: foot.planted.len(),
                skate: slide / body,
                low: foot.range.0,
                high: foot.range.1,
            }
        })
        .collect();
    Some(Stride {
        speed,
        heading,
        root,
        feet,
        frames,
        height: highest - lowest,
    })
}

/// The skeleton's root: the lowest common ancestor of the animated slots
/// of the placement of `first` (the first animated slot), or the parent of
/// a lone one.
fn skeleton_root(flat: &Flat, first: usize, animated: &dyn Fn(u32) -> bool) -> Option<usize> {
    let placement = flat.source[first].placement;
    let chain = |s: usize| flat.ancestry(s);
    let mut common = chain(first);
    for s in first + 1..flat.len() {
        let src = flat.source[s];
        if src.placement == placement && animated(src.node) {
            let other = chain(s);
            let n = common
                .iter()
                .zip(&other)
                .take_while(|(a, b)| a == b)
                .count();
            common.truncate(n);
        }
    }
    let mut root = *common.last()?;
    if root == first && common.len() > 1 && flat.parent[first] != u32::MAX {
        let lone = (first + 1..flat.len())
            .all(|s| !(flat.source[s].placement == placement && animated(flat.source[s].node)));
        if lone {
            root = flat.parent[first] as usize;
        }
    }
    Some(root)
}

/// The root's parent world within its placement (up to, not including,
/// the placement's own slot: a grid cell or an instance), once: nothing
/// above the root is animated by the clip. So the figures are in the
/// model's frame, wherever the placement stands.
fn parent_frame(flat: &Flat, root: usize, placement: u32) -> DAffine3 {
    let mut above = DAffine3::IDENTITY;
    let mut p = flat.parent[root];
    while p != u32::MAX {
        let src = flat.source[p as usize];
        if src.placement != placement
            || src.cell != crate::flat::NOT_A_CELL
            || is_placement_slot(flat, p as usize)
        {
            break;
        }
        above = flat.local[p as usize] * above;
        p = flat.parent[p as usize];
    }
    above
}

/// Slot `s`'s local at clip time `t`: its node's rest TRS with the clip's
/// channels on that node sampled, or its flattened local if none.
fn local_at(scene: &Scene, c: &Clip, flat: &Flat, s: usize, t: f64) -> DAffine3 {
    let node = flat.source[s].node;
    let mut channels = c.channels.iter().filter(|ch| ch.node == node).peekable();
    if channels.peek().is_none() {
        return flat.local[s];
    }
    let (mut tr, mut q, mut sc) = match scene.nodes[node as usize].local {
        Local::Trs {
            translation,
            rotation,
            scale,
        } => (translation, rotation, scale),
        Local::Matrix(m) => return m,
    };
    for ch in channels {
        let v = sample::sample_f64(ch, t);
        match ch.path {
            Path::Translation => tr = v.truncate(),
            Path::Rotation => q = DQuat::from_vec4(v).normalize(),
            Path::Scale => sc = v.truncate(),
        }
    }
    DAffine3::from_scale_rotation_translation(sc, q, tr)
}

/// Whether `slot` is a placement's own slot: its placement differs from
/// its parent's.
fn is_placement_slot(flat: &Flat, slot: usize) -> bool {
    let p = flat.parent[slot];
    p != u32::MAX && flat.source[p as usize].placement != flat.source[slot].placement
}

/// The foot skate of what is drawn: placement `placement`'s feet (the
/// leaves of its skeleton, as in [`measure`], that come within
/// [`FOOT_REACH`] of its height of its lowest point) in world space over
/// `frames` frames `dt` apart from `t0`, their worlds from `worlds(t)`.
/// Per foot: its mean horizontal world speed over its planted frames
/// (within [`PLANTED`] of its own vertical range above its lowest) over
/// the mean horizontal speed of the placement's own slot. `None` if the
/// placement has no animated slot or no foot, or does not move.
pub fn placement_skate(
    flat: &Flat,
    animated: &dyn Fn(usize) -> bool,
    placement: u32,
    (t0, dt, frames): (f64, f64, usize),
    worlds: &dyn Fn(f64) -> Vec<DAffine3>,
) -> Option<(f64, Vec<(usize, f64)>)> {
    let slots: Vec<usize> = (0..flat.len())
        .filter(|&s| flat.source[s].placement == placement)
        .collect();
    let top = *slots.first()?;
    if !slots.iter().any(|&s| animated(s)) || frames < 3 {
        return None;
    }
    let inside: std::collections::HashSet<usize> = slots.iter().copied().collect();
    let has_child: std::collections::HashSet<usize> = slots
        .iter()
        .filter_map(|&s| {
            let p = flat.parent[s];
            (p != u32::MAX && inside.contains(&(p as usize))).then_some(p as usize)
        })
        .collect();
    let leaves: Vec<usize> = slots
        .iter()
        .copied()
        .filter(|s| !has_child.contains(s))
        .collect();
    let track: Vec<usize> = std::iter::once(top).chain(leaves.iter().copied()).collect();
    let positions: Vec<Vec<DVec3>> = (0..frames)
        .map(|f| {
            let w = worlds(t0 + f as f64 * dt);
            track.iter().map(|&s| w[s].translation).collect()
        })
        .collect();
    let xz = |v: DVec3| DVec3::new(v.x, 0.0, v.z);
    let speed = |i: usize, f: usize| {
        let (a, b) = (f.saturating_sub(1), (f + 1).min(frames - 1));
        xz(positions[b][i] - positions[a][i]).length() / ((b - a) as f64 * dt)
    };
    let body = (0..frames).map(|f| speed(0, f)).sum::<f64>() / frames as f64;
    if body <= 0.0 {
        return None;
    }
    let positions = &positions;
    let heights = |i: usize| (0..frames).map(move |f| positions[f][i].y);
    let lowest = (1..track.len())
        .flat_map(heights)
        .fold(f64::INFINITY, f64::min);
    let highest = (0..track.len())
        .flat_map(heights)
        .fold(f64::NEG_INFINITY, f64::max);
    let reach = FOOT_REACH * (highest - lowest);
    let mut feet = Vec::new();
    for i in 1..track.len() {
        let (lo, hi) = heights(i).fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), y| {
            (l.min(y), h.max(y))
        });
        if lo > lowest + reach || hi <= lo {
            continue;
        }
        let planted: Vec<usize> = (0..frames)
            .filter(|&f| positions[f][i].y <= lo + PLANTED * (hi - lo))
            .collect();
        let slide = planted.iter().map(|&f| speed(i, f)).sum::<f64>() / planted.len() as f64;
        feet.push((track[i], slide / body));
    }
    (!feet.is_empty()).then_some((body, feet))
}

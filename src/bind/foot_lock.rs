//! Foot locking: a locomotion crowd's planted feet stay where they landed
//! while the body travels on (the foot IK of ozz's `sample_foot_ik`, with
//! the two-bone solve of its `IKTwoBoneJob`). Like the controls
//! ([`super::control`]), it is evaluated on the CPU once a frame and given
//! to every backend as inputs: per locked foot, two local rotations that
//! the GPU (`shaders/travel.wgsl`, `foot_lock`), the CPU's f32 path and the
//! f64 reference each apply to the sampled locals, `L' = L·R(c)`, before
//! propagation.
//!
//! - **Feet**: the stride's feet of the moving gaits ([`super::stride`]),
//!   in every placement; each foot's chain is its end (the foot), its
//!   parent (the knee) and that one's parent (the hip), both animated.
//! - **Stances**: the unlocked pose is sampled on a grid of [`GRID`]
//!   seconds (the CPU's f32 pipeline: the GPU's formulas). A foot's height
//!   `h` in its placement's frame is read as its share `σ = (h − lo)/(hi −
//!   lo)` of its range over the grid times [`WINDOW`] steps either side.
//!   It is planted at a grid time where `σ ≤` [`LOCK`], and a stance is a
//!   run of planted grid times `j₀..=j₁`, at most [`MAX_RUN`] steps long; a
//!   longer one, or a range under [`STANDS`] of the gaits', stands and is
//!   not locked.
//! - **Lock**: within a stance, the target is the anchor `A` (the foot's
//!   unlocked world position at the stance's middle grid time) mixed with
//!   the unlocked foot `e` by its share now: horizontally by `held =
//!   ramp((LOCK − σ)/(LOCK − HOLD))`, vertically by `set = ramp((HOLD −
//!   σ)/(HOLD − SET))` (`ramp` a smoothstep on `[0, 1]`). So a foot is held
//!   in place before it is set down, and set down before its neighbours in
//!   time see it move; a target out of the chain's reach keeps its
//!   horizontal place and gives up height ([`within_reach`]).
//! - **Solve** ([`two_bone`]): with hip `a`, knee `b` and foot `e`
//!   (unlocked worlds at the frame's time), the knee turns about its bend
//!   axis `(a − b)×(e − b)` so that `|e' − a| = |p − a|` (clamped to the
//!   reach), then the hip turns `e' − a` onto `p − a` by the shortest arc.
//!   World turns `r` about a joint become its local correction
//!   `c = q⁻¹·r·q`, `q` the joint's world rotation.
//!
//! Everything is a function of the frame's time and the controls' inputs:
//! every caller at that time gets the same corrections.

use std::{
    collections::{BTreeMap, VecDeque},
    sync::{Arc, Mutex},
};

use glam::{DAffine3, DMat3, DQuat, DVec3};
use rayon::prelude::*;

use super::{AnimSlot, Binding, LocalError, control::Control, stride};
use crate::{anim::Clip, flat::Flat, math::Affine32, scene::Scene};

const U: f64 = 1.0 / (1u64 << 24) as f64;

/// Seconds between the grid's samples of the unlocked pose.
pub const GRID: f64 = 1.0 / 15.0;
/// The longest stance locked, grid steps (1 s).
pub const MAX_RUN: i64 = 15;
/// A foot's vertical range is taken over this many grid steps either side
/// (0.6 s: a cycle of the slowest gait here, the Fox's Run).
pub const WINDOW: i64 = 9;
/// A foot is planted within this share of its vertical range above its
/// lowest point, where its lock begins; it is held in place (horizontally)
/// under [`HOLD`], and set down (vertically too) under [`SET`].
pub const LOCK: f64 = 0.5;
pub const HOLD: f64 = 0.3;
pub const SET: f64 = 0.15;
/// A foot whose range is under this share of its gaits' stands.
pub const STANDS: f64 = 0.1;
/// Grid steps either side of a frame's that its stance reads: a stance
/// from `j` or `j + 1`, its planted steps up to `MAX_RUN + 1` away, their
/// ranges `WINDOW` further.
pub const SPAN: i64 = MAX_RUN + 2 + WINDOW;
/// The most feet locked (40,000: 10,000 foxes); a larger crowd's are not.
pub const MAX_FEET: usize = 40_000;
/// Lock frames kept (the frames in flight, and the reference's of them).
const FRAMES: usize = 8;

/// One locked foot of one placement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Foot {
    pub placement: u32,
    /// The placement's own slot (its frame's heights).
    pub top: u32,
    /// Hip, knee and foot slots.
    pub start: u32,
    pub mid: u32,
    pub end: u32,
    /// The least vertical range (placement frame) of a foot that steps:
    /// [`STANDS`] of its range over the moving gaits.
    pub lift: f64,
}

/// A correction as the GPU reads it: `(slot, 0, 0, 0)` and the quaternion
/// `c` (x, y, z, w) of `L' = L·R(c)`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuLock {
    pub head: [u32; 4],
    pub q: [f32; 4],
}

impl GpuLock {
    fn identity(slot: u32) -> GpuLock {
        GpuLock {
            head: [slot, 0, 0, 0],
            q: [0.0, 0.0, 0.0, 1.0],
        }
    }

    /// Whether it changes nothing (an unlocked foot's).
    pub fn is_identity(&self) -> bool {
        self.q == [0.0, 0.0, 0.0, 1.0]
    }
}

/// One frame's corrections: per foot its hip's then its knee's record,
/// and its lock weight.
#[derive(Debug, Clone, PartialEq)]
pub struct LockFrame {
    pub records: Vec<GpuLock>,
    pub weights: Vec<f64>,
}

impl LockFrame {
    /// Feet locked (weight above 0).
    pub fn locked(&self) -> usize {
        self.weights.iter().filter(|&&w| w > 0.0).count()
    }
}

/// One foot at one grid time: its world position and its height in its
/// placement's frame.
#[derive(Debug, Clone, Copy)]
struct Sample {
    end: DVec3,
    height: f64,
}

#[derive(Default)]
struct Cache {
    edits: usize,
    grid: BTreeMap<i64, Arc<Vec<Sample>>>,
    frames: VecDeque<(u32, Arc<LockFrame>)>,
}

/// See the [module](self).
pub struct FootLock {
    pub feet: Vec<Foot>,
    /// Per corrected slot (sorted), its record's index in a frame.
    by_slot: Vec<(u32, u32)>,
    /// The binding without the lock, and what its pose is made from.
    inner: Arc<Binding>,
    parent: Arc<Vec<u32>>,
    rest: Arc<Vec<Affine32>>,
    control: Arc<Control>,
    cache: Mutex<Cache>,
}

impl std::fmt::Debug for FootLock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FootLock")
            .field("feet", &self.feet.len())
            .finish_non_exhaustive()
    }
}

impl FootLock {
    /// The feet of `binding`'s locomotion grid (`None` without one, or
    /// when its moving gaits have no foot whose hip and knee it animates).
    pub fn new(scene: &Scene, flat: &Flat, binding: &Binding) -> Option<FootLock> {
        let control = binding.travel.as_ref()?.control.clone();
        // Per foot node, its lowest and highest height over the gaits.
        let mut range: BTreeMap<u32, (f64, f64)> = BTreeMap::new();
        for g in control.gaits.iter().filter(|g| g.speed > 0.0) {
            for f in stride::measure(scene, flat, g.clip)
                .into_iter()
                .flat_map(|s| s.feet)
            {
                let r = range
                    .entry(flat.source[f.slot].node)
                    .or_insert((f64::INFINITY, f64::NEG_INFINITY));
                *r = (r.0.min(f.low), r.1.max(f.high));
            }
        }
        let mut top = vec![u32::MAX; flat.placements as usize + 1];
        let mut feet = Vec::new();
        for s in 0..flat.len() {
            let src = flat.source[s];
            let p = src.placement as usize;
            if top[p] == u32::MAX {
                top[p] = s as u32;
            }
            let Some(&(low, high)) = range.get(&src.node) else {
                continue;
            };
            let mid = flat.parent[s];
            let start = flat.parent.get(mid as usize).copied().unwrap_or(u32::MAX);
            let animated = |x: u32| x != u32::MAX && binding.record(x as usize).is_some();
            if src.placement == 0 || !animated(mid) || !animated(start) {
                continue;
            }
            feet.push(Foot {
                placement: src.placement,
                top: top[p],
                start,
                mid,
                end: s as u32,
                lift: STANDS * (high - low),
            });
        }
        if feet.is_empty() {
            return None;
        }
        let mut by_slot: Vec<(u32, u32)> = (feet.iter().enumerate())
            .flat_map(|(i, f)| [(f.start, 2 * i as u32), (f.mid, 2 * i as u32 + 1)])
            .collect();
        by_slot.sort_unstable();
        by_slot.dedup_by_key(|x| x.0);
        if by_slot.len() != 2 * feet.len() {
            // Two feet sharing a joint: lock none rather than fight.
            return None;
        }
        let mut inner = binding.clone();
        inner.foot_lock = None;
        Some(FootLock {
            feet,
            by_slot,
            inner: Arc::new(inner),
            parent: Arc::new(flat.parent.clone()),
            rest: Arc::new(flat.local.iter().map(Affine32::from_daffine).collect()),
            control,
            cache: Mutex::new(Cache::default()),
        })
    }

    /// The frame computed last, if any (computing nothing: for reports).
    pub fn latest(&self) -> Option<Arc<LockFrame>> {
        let cache = self.cache.lock().expect("foot lock cache");
        cache.frames.back().map(|(_, f)| f.clone())
    }

    /// A frame that locks nothing.
    pub fn identity(&self) -> LockFrame {
        LockFrame {
            records: (self.feet.iter())
                .flat_map(|f| [GpuLock::identity(f.start), GpuLock::identity(f.mid)])
                .collect(),
            weights: vec![0.0; self.feet.len()],
        }
    }

    /// The index in a frame's records of `slot`'s correction, if it has one.
    pub fn record_of(&self, slot: usize) -> Option<usize> {
        let i = self.by_slot.partition_point(|x| (x.0 as usize) < slot);
        (self.by_slot.get(i)).and_then(|x| (x.0 as usize == slot).then_some(x.1 as usize))
    }

    /// The unlocked f32 worlds at `t` (the GPU's formulas on the CPU).
    fn worlds(&self, t: f32, parallel: bool) -> Vec<Affine32> {
        let mut locals = self.rest.to_vec();
        self.inner.sample_into(&mut locals, t, parallel);
        let mut worlds: Vec<Affine32> = Vec::with_capacity(locals.len());
        for (i, l) in locals.iter().enumerate() {
            let p = self.parent[i];
            let w = match worlds.get(p as usize) {
                Some(above) => above.compose(l),
                None => *l,
            };
            worlds.push(w);
        }
        worlds
    }

    fn sample(&self, j: i64) -> Vec<Sample> {
        let w = self.worlds((j as f64 * GRID) as f32, false);
        (self.feet.iter())
            .map(|f| {
                let end = affine64(&w[f.end as usize]).translation;
                let frame = affine64(&w[f.top as usize]);
                Sample {
                    end,
                    height: frame.inverse().transform_point3(end).y,
                }
            })
            .collect()
    }

    /// The corrections at global time `t` (the frame's f32 time).
    pub fn frame(&self, t: f32) -> Arc<LockFrame> {
        let mut cache = self.cache.lock().expect("foot lock cache");
        let (edits, from) = self.control.edits_since(cache.edits);
        if edits != cache.edits {
            cache.edits = edits;
            cache.grid.retain(|&j, _| ((j + 1) as f64 * GRID) < from);
            cache.frames.clear();
        }
        if let Some((_, f)) = cache.frames.iter().find(|(b, _)| *b == t.to_bits()) {
            return f.clone();
        }
        let j = (t as f64 / GRID).floor() as i64;
        let reach = SPAN;
        let window = j - reach..=j + reach;
        let missing: Vec<i64> = window
            .clone()
            .filter(|k| !cache.grid.contains_key(k))
            .collect();
        let sampled: Vec<(i64, Vec<Sample>)> = missing
            .into_par_iter()
            .map(|k| (k, self.sample(k)))
            .collect();
        for (k, s) in sampled {
            cache.grid.insert(k, Arc::new(s));
        }
        cache.grid.retain(|&k, _| (k - j).abs() <= 4 * reach);
        let grid: Vec<Arc<Vec<Sample>>> = window.map(|k| cache.grid[&k].clone()).collect();
        let frame = Arc::new(self.solve(t, j, &grid));
        if cache.frames.len() == FRAMES {
            cache.frames.pop_front();
        }
        cache.frames.push_back((t.to_bits(), frame.clone()));
        frame
    }

    /// The frame at `t`, grid index `j`, from the grid samples
    /// `j ± SPAN`.
    fn solve(&self, t: f32, j: i64, grid: &[Arc<Vec<Sample>>]) -> LockFrame {
        let worlds = self.worlds(t, true);
        let first = j - SPAN;
        let at = |k: i64| &grid[(k - first) as usize];
        let u = t as f64 / GRID - j as f64;
        let per_foot: Vec<([GpuLock; 2], f64)> = (self.feet.par_iter().enumerate())
            .map(|(i, f)| {
                let none = ([GpuLock::identity(f.start), GpuLock::identity(f.mid)], 0.0);
                let height = |k: i64| at(k)[i].height;
                let range = |k: i64| range(k, &height);
                let planted = |k: i64| {
                    let (lo, hi) = range(k);
                    hi - lo >= f.lift && height(k) <= lo + LOCK * (hi - lo)
                };
                let Some((j0, j1)) = stance(j, &planted).or_else(|| stance(j + 1, &planted)) else {
                    return none;
                };
                // The foot's height now as a share of its range (the
                // range's ends interpolated between the grid times).
                let ((lo0, hi0), (lo1, hi1)) = (range(j), range(j + 1));
                let (lo, hi) = (lo0 + u * (lo1 - lo0), hi0 + u * (hi1 - hi0));
                let (a, b) = (
                    affine64(&worlds[f.start as usize]),
                    affine64(&worlds[f.mid as usize]),
                );
                let e = affine64(&worlds[f.end as usize]).translation;
                let frame = affine64(&worlds[f.top as usize]);
                let share = (frame.inverse().transform_point3(e).y - lo) / (hi - lo);
                let held = ramp((LOCK - share) / (LOCK - HOLD));
                if held <= 0.0 {
                    return none;
                }
                let set = ramp((HOLD - share) / (HOLD - SET));
                let d = at((j0 + j1).div_euclid(2))[i].end - e;
                let target = within_reach(
                    e + DVec3::new(held * d.x, set * d.y, held * d.z),
                    a.translation,
                    (b.translation - a.translation).length() + (e - b.translation).length(),
                );
                let (hip, knee) = two_bone(a.translation, b.translation, e, target);
                let local = |x: &DAffine3, r: DQuat| {
                    let q = rotation_of(x.matrix3);
                    let c = (q.inverse() * r * q).normalize();
                    c.as_quat().to_array()
                };
                let rec = |slot: u32, q: [f32; 4]| GpuLock {
                    head: [slot, 0, 0, 0],
                    q,
                };
                (
                    [rec(f.start, local(&a, hip)), rec(f.mid, local(&b, knee))],
                    held,
                )
            })
            .collect();
        LockFrame {
            records: per_foot.iter().flat_map(|(r, _)| *r).collect(),
            weights: per_foot.iter().map(|(_, w)| *w).collect(),
        }
    }
}

/// A foot's lowest and highest height over the grid times `k ± WINDOW`,
/// its height at grid time `x` being `height(x)`.
fn range(k: i64, height: &dyn Fn(i64) -> f64) -> (f64, f64) {
    (k - WINDOW..=k + WINDOW).fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
        (l.min(height(x)), h.max(height(x)))
    })
}

impl FootLock {
    /// Applies the corrections at `t` to the f32 locals.
    pub fn apply_f32(&self, locals: &mut [Affine32], t: f32) {
        for g in &self.frame(t).records {
            let s = g.head[0] as usize;
            locals[s] = apply_f32(g, &locals[s]);
        }
    }

    /// Applies the corrections at global time `t` to the f64 locals.
    pub fn apply_f64(&self, locals: &mut [DAffine3], t: f64) {
        for g in &self.frame(t as f32).records {
            let s = g.head[0] as usize;
            locals[s] = apply_f64(g, locals[s]);
        }
    }
}

impl Binding {
    /// Holds the planted feet of this binding's locomotion grid in place
    /// ([`FootLock`]); returns whether it has feet to hold, or why it
    /// holds none: more than [`MAX_FEET`] (the solve is the CPU's, every
    /// frame).
    pub fn lock_feet(&mut self, scene: &Scene, flat: &Flat) -> Result<bool, String> {
        self.foot_lock = None;
        let Some(fl) = FootLock::new(scene, flat, self) else {
            return Ok(false);
        };
        if fl.feet.len() > MAX_FEET {
            return Err(format!(
                "{} feet to lock, over the {MAX_FEET} the CPU's per-frame solve takes; \
                 feet not locked",
                fl.feet.len()
            ));
        }
        self.foot_lock = Some(Arc::new(fl));
        Ok(true)
    }

    /// The foot lock's correction of `slot` at global time `t`, if it has
    /// one.
    fn lock_of(&self, slot: usize, t: f64) -> Option<GpuLock> {
        let fl = self.foot_lock.as_ref()?;
        let i = fl.record_of(slot)?;
        Some(fl.frame(t as f32).records[i])
    }

    /// `local`, slot `slot`'s f64 local at `t`, with its correction.
    pub(super) fn locked_f64(&self, slot: usize, t: f64, local: DAffine3) -> DAffine3 {
        match self.lock_of(slot, t) {
            Some(g) => apply_f64(&g, local),
            None => local,
        }
    }

    /// `err`, the bound on record `a`'s f32 local at `t`, with its
    /// correction's ([`error`]).
    pub(super) fn locked_error(
        &self,
        clips: &[Clip],
        flat: &Flat,
        a: &AnimSlot,
        t: f64,
        err: LocalError,
    ) -> LocalError {
        match self.lock_of(a.slot as usize, t) {
            Some(g) if !g.is_identity() => error(&g, &self.local_f64(clips, flat, a, t), err),
            _ => err,
        }
    }
}

/// The stance holding grid time `j`: the run `j₀..=j₁` of planted grid
/// times around it, if `j` is planted and the run is at most
/// [`MAX_RUN`] steps (`planted` is asked within `MAX_RUN + 1` of `j`).
fn stance(j: i64, planted: &dyn Fn(i64) -> bool) -> Option<(i64, i64)> {
    if !planted(j) {
        return None;
    }
    let mut j0 = j;
    while j0 > j - MAX_RUN - 1 && planted(j0 - 1) {
        j0 -= 1;
    }
    let mut j1 = j;
    while j1 - j0 <= MAX_RUN && planted(j1 + 1) {
        j1 += 1;
    }
    (j1 - j0 <= MAX_RUN).then_some((j0, j1))
}

/// `smoothstep` of `x` clamped to `[0, 1]`.
fn ramp(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

fn affine64(a: &Affine32) -> DAffine3 {
    a.to_daffine()
}

/// The rotation of a linear part (its columns normalised: exact for a
/// rotation times a uniform scale).
fn rotation_of(m: DMat3) -> DQuat {
    let n = |v: DVec3| v.normalize_or_zero();
    DQuat::from_mat3(&DMat3::from_cols(n(m.x_axis), n(m.y_axis), n(m.z_axis))).normalize()
}

/// `p` moved vertically into the reach `reach` of a chain from `a` where
/// it is beyond it: holding the foot in place horizontally comes first.
fn within_reach(p: DVec3, a: DVec3, reach: f64) -> DVec3 {
    let r = reach * (1.0 - 2e-4);
    let h2 = (p.x - a.x).powi(2) + (p.z - a.z).powi(2);
    if (p - a).length_squared() <= r * r || h2 >= r * r {
        return p;
    }
    let dy = (r * r - h2).sqrt();
    DVec3::new(p.x, p.y.clamp(a.y - dy, a.y + dy), p.z)
}

/// The two-bone solve (see the [module](self)): world turns of the hip
/// (about `a`) and of the knee (about `b`) that bring the foot `e` to
/// `p`, or as near as the chain reaches.
pub fn two_bone(a: DVec3, b: DVec3, e: DVec3, p: DVec3) -> (DQuat, DQuat) {
    let (u, v) = (a - b, e - b);
    let (l1, l2) = (u.length(), v.length());
    if l1 <= 0.0 || l2 <= 0.0 {
        return (DQuat::IDENTITY, DQuat::IDENTITY);
    }
    let reach = (l1 + l2) * (1.0 - 1e-4);
    let d = (p - a)
        .length()
        .clamp((l1 - l2).abs() * (1.0 + 1e-4), reach);
    let n = u.cross(v);
    let knee = if n.length() > 1e-9 * l1 * l2 {
        let angle = n.length().atan2(u.dot(v));
        let want = ((l1 * l1 + l2 * l2 - d * d) / (2.0 * l1 * l2))
            .clamp(-1.0, 1.0)
            .acos();
        DQuat::from_axis_angle(n.normalize(), want - angle)
    } else {
        DQuat::IDENTITY
    };
    let e1 = b + knee * v;
    let (from, to) = ((e1 - a).normalize_or_zero(), (p - a).normalize_or_zero());
    let hip = if from == DVec3::ZERO || to == DVec3::ZERO {
        DQuat::IDENTITY
    } else {
        DQuat::from_rotation_arc(from, to)
    };
    (hip, knee)
}

/// `R(q)`'s entries `R[k][j]` (row k, column j) from the record's `q`, in
/// f32 as `shaders/travel.wgsl` forms them.
fn rotation_f32(q: [f32; 4]) -> [[f32; 3]; 3] {
    let [x, y, z, w] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// `L·R(c)` in f32, the operations of `shaders/travel.wgsl`'s `foot_lock`.
pub fn apply_f32(g: &GpuLock, l: &Affine32) -> Affine32 {
    let r = rotation_f32(g.q);
    let mut out = *l;
    for (row, o) in l.rows.iter().zip(&mut out.rows) {
        for j in 0..3 {
            o[j] = row[0] * r[0][j] + row[1] * r[1][j] + row[2] * r[2][j];
        }
    }
    out
}

/// `R(c)` in f64 from the record's (f32) quaternion, by the same formula
/// (not normalised again).
fn rotation_f64(g: &GpuLock) -> DMat3 {
    crate::math::rotation::quat_to_mat3(DQuat::from_array(g.q.map(f64::from)))
}

/// `L·R(c)` in f64: the reference.
pub fn apply_f64(g: &GpuLock, l: DAffine3) -> DAffine3 {
    DAffine3 {
        matrix3: l.matrix3 * rotation_f64(g),
        translation: l.translation,
    }
}

/// The bound on the f32 `L·R(c)` given `err`, the bound on the f32 `L`
/// against `l`: the translation is untouched; column `j` of the product
/// sums three columns of `L` times the entries of a column of `R` (unit
/// length, `|q| ≤ 1 + u`), so it carries at most `‖err‖₂ (1 + 4u)` of `L`'s
/// error (Cauchy–Schwarz), plus `R`'s entries' rounding (≤ 6u each) times
/// `Σ|L col|` and the dot product's (3u·`Σ|L col|`).
pub fn error(g: &GpuLock, l: &DAffine3, err: LocalError) -> LocalError {
    if g.is_identity() {
        return err;
    }
    let e2 = err.linear.iter().map(|e| e * e).sum::<f64>().sqrt();
    let cols = (0..3).map(|k| l.matrix3.col(k).length()).sum::<f64>();
    LocalError {
        translation: err.translation,
        linear: [e2 * (1.0 + 4.0 * U) + 10.0 * U * cols; 3],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reachable target is reached: the chain turned by the solve ends
    /// at `p`, its bones keep their lengths.
    #[test]
    fn the_two_bone_solve_reaches_a_reachable_target() {
        let (a, b, e) = (
            DVec3::new(0.0, 10.0, 0.0),
            DVec3::new(1.0, 5.0, 0.0),
            DVec3::new(0.0, 0.0, 0.0),
        );
        for p in [
            DVec3::new(2.0, 1.0, 0.5),
            DVec3::new(-1.5, 0.5, 1.0),
            DVec3::new(0.0, 3.0, -2.0),
        ] {
            let (hip, knee) = two_bone(a, b, e, p);
            let b1 = a + hip * (b - a);
            let e1 = b1 + hip * knee * (e - b);
            assert!((e1 - p).length() < 1e-9, "target {p}: foot at {e1}");
            assert!(((b1 - a).length() - (b - a).length()).abs() < 1e-12);
        }
    }

    /// Out of reach, the foot stops on the line to the target at the
    /// chain's reach.
    #[test]
    fn an_unreachable_target_is_approached_along_its_line() {
        let (a, b, e) = (
            DVec3::ZERO,
            DVec3::new(3.0, -4.0, 0.0),
            DVec3::new(0.0, -8.0, 0.0),
        );
        let p = DVec3::new(0.0, -20.0, 0.0);
        let (hip, knee) = two_bone(a, b, e, p);
        let e1 = a + hip * (b - a) + hip * knee * (e - b);
        let want = DVec3::new(0.0, -10.0 * (1.0 - 1e-4), 0.0);
        assert!((e1 - want).length() < 1e-9, "expected {want}, actual {e1}");
    }

    /// The local corrections `L·R(c)` compose to the world turns: a
    /// rotated, scaled chain's foot lands on the target.
    #[test]
    fn local_corrections_move_the_foot_to_the_target() {
        let parent = DAffine3::from_scale_rotation_translation(
            DVec3::splat(2.0),
            DQuat::from_euler(glam::EulerRot::YXZ, 0.7, -0.3, 0.2),
            DVec3::new(5.0, 1.0, -3.0),
        );
        let hip_l = DAffine3::from_rotation_translation(
            DQuat::from_rotation_z(-1.2),
            DVec3::new(0.0, 2.0, 0.0),
        );
        let knee_l = DAffine3::from_rotation_translation(
            DQuat::from_rotation_z(0.8),
            DVec3::new(3.0, 0.0, 0.0),
        );
        let foot_l = DAffine3::from_translation(DVec3::new(2.5, 0.0, 0.0));
        let world = |h: DAffine3, k: DAffine3| {
            let (wa, wb) = (parent * h, parent * h * k);
            (wa, wb, (wb * foot_l).translation)
        };
        let (wa, wb, e) = world(hip_l, knee_l);
        let p = e + DVec3::new(0.8, 0.5, -0.6);
        let (l1, l2) = (
            (wb.translation - wa.translation).length(),
            (e - wb.translation).length(),
        );
        let d = (p - wa.translation).length();
        assert!(
            d < l1 + l2 && d > (l1 - l2).abs(),
            "{d} out of reach {l1} + {l2}"
        );
        let (hip, knee) = two_bone(wa.translation, wb.translation, e, p);
        let rec = |w: &DAffine3, r: DQuat| {
            let q = rotation_of(w.matrix3);
            GpuLock {
                head: [0; 4],
                q: (q.inverse() * r * q).normalize().as_quat().to_array(),
            }
        };
        let (ga, gb) = (rec(&wa, hip), rec(&wb, knee));
        let (_, _, e1) = world(apply_f64(&ga, hip_l), apply_f64(&gb, knee_l));
        // The records are f32: the foot lands within their rounding.
        assert!((e1 - p).length() < 1e-4, "target {p}: foot at {e1}");
    }

    /// A target out of reach keeps its horizontal place and moves
    /// vertically onto the reach's sphere; one within reach stays.
    #[test]
    fn out_of_reach_the_target_gives_up_height_not_place() {
        let a = DVec3::new(0.0, 10.0, 0.0);
        let p = within_reach(DVec3::new(6.0, -5.0, 0.0), a, 10.0);
        assert_eq!((p.x, p.z), (6.0, 0.0));
        let r = 10.0 * (1.0 - 2e-4);
        assert!(((p - a).length() - r).abs() < 1e-9, "{p} not on the reach");
        assert!(p.y > -5.0 && p.y < a.y, "{p}");
        let near = DVec3::new(3.0, 4.0, 1.0);
        assert_eq!(within_reach(near, a, 10.0), near);
    }

    #[test]
    fn a_stance_is_its_run_of_planted_times_and_a_long_one_stands() {
        let planted = |k: i64| (3..=9).contains(&k);
        assert_eq!(stance(5, &planted), Some((3, 9)));
        assert_eq!(stance(9, &planted), Some((3, 9)));
        assert_eq!(stance(10, &planted), None);
        let long = |k: i64| (0..=MAX_RUN + 1).contains(&k);
        assert_eq!(stance(4, &long), None);
        assert_eq!(stance(MAX_RUN + 1, &long), None);
        let just = |k: i64| (0..=MAX_RUN).contains(&k);
        assert_eq!(stance(MAX_RUN, &just), Some((0, MAX_RUN)));
    }

    /// The f32 product and the f64 reference of the same record agree
    /// within the bound; an identity record changes nothing.
    #[test]
    fn the_f32_correction_is_within_its_bound() {
        let l = DAffine3::from_scale_rotation_translation(
            DVec3::splat(1.3),
            DQuat::from_rotation_y(0.4),
            DVec3::new(1.0, 2.0, 3.0),
        );
        let l32 = Affine32::from_daffine(&l);
        let g = GpuLock {
            head: [0; 4],
            q: DQuat::from_axis_angle(DVec3::new(1.0, 2.0, -1.0).normalize(), 0.9)
                .as_quat()
                .to_array(),
        };
        let got = affine64(&apply_f32(&g, &l32));
        let want = apply_f64(&g, l);
        let err0 = LocalError {
            translation: 0.0,
            linear: std::array::from_fn(|j| {
                (affine64(&l32).matrix3.col(j) - l.matrix3.col(j)).length()
            }),
        };
        let bound = error(&g, &l, err0);
        for j in 0..3 {
            let e = (got.matrix3.col(j) - want.matrix3.col(j)).length();
            assert!(
                e <= bound.linear[j],
                "column {j}: error {e:e} over its bound {:e}",
                bound.linear[j]
            );
        }
        let id = GpuLock::identity(0);
        assert_eq!(apply_f32(&id, &l32), l32);
    }
}

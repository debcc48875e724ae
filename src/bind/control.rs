//! A locomotion grid's controls over time: per placement and layer a clip
//! time and a weight, and per cell how far it has turned along its ring.
//! Evaluated on the CPU in f64 once per frame (an animation graph's work,
//! as in ozz, three.js and Bevy) and given to the GPU's sampler, blend and
//! travel passes as they run; the f64 reference reads the same values.
//!
//! A cell's path speed is `v(t) = v_ring · a(θ) · k(t) · λ(t)`: its ring's
//! speed, the profile `along` at its angle `θ` on the ring, the crowd's
//! speed factor `k` (the window's slider; 1 elsewhere) and the schedule's
//! weight of walking `λ` (1 − the weight of the clips its events play, which
//! stop it). Its arc length `s` and the shared phase `φ` of its moving
//! gaits ([`super::locomotion`]) follow
//!
//! ```text
//! ds/dt = v,   dφ/dt = m(v)/D(v)   (m = v/Σwᵢsᵢ the rate, D the blended cycle)
//! ```
//!
//! integrated by the midpoint rule in steps of `h` = 1/240 s from
//! checkpoints every 0.5 s, so a frame at any time costs at most 120 steps a
//! cell, and every caller gets the same numbers. Controls are evaluated at
//! the frame's f32 time, as the GPU is given it.

use std::sync::{Arc, Mutex};

use glam::DAffine3;
use rayon::prelude::*;

use super::{
    locomotion::{Gait, blend_into},
    travel::{GpuTraveller, Traveller},
};
use crate::scene::{Action, Event, SceneError, path::Polyline};

/// Seconds between checkpoints, and midpoint steps between them.
const CHECKPOINT: f64 = 0.5;
const STEPS: usize = 120;

/// One travelling cell of the grid.
#[derive(Debug, Clone)]
pub struct Cell {
    /// Its placement (index of `Flat::placement_time`).
    pub placement: u32,
    pub ring: u64,
    /// Its ring's (or lane's) path speed, scene units a second.
    pub speed: f64,
    pub route: Route,
    /// The shared phase at time 0 (cycles), and the offset of its idle
    /// gaits' own clocks.
    pub phase0: f64,
    pub offset: f64,
    /// Its slot's local at time 0, turned by the travel.
    pub traveller: Traveller,
}

/// Where a cell walks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Route {
    /// Its ring: the distance from the centre, the way it walks (+1 along
    /// `R_y`'s positive turn) and its angle about +Y at time 0 in `R_y`'s
    /// sense (`atan2(−z, x)`).
    Ring { radius: f64, sign: f64, angle0: f64 },
    /// The grid's path: its start's arc length, its lane's offset beside
    /// the line, its height, and the yaw from the clips' heading to +Z.
    Path {
        s0: f64,
        offset: f64,
        y: f64,
        heading_yaw: f64,
    },
}

/// What the schedule has a cell doing at one time.
#[derive(Debug, Clone, PartialEq)]
struct Doing {
    /// Weight of walking by speed.
    walk: f64,
    /// The clips the events play: (clip, weight, start time).
    clips: Vec<(u32, f64, f64)>,
}

impl Doing {
    const WALKING: Doing = Doing {
        walk: 1.0,
        clips: Vec::new(),
    };

    /// What an event leaves once its fade is over.
    fn settled(action: Action, start: f64) -> Doing {
        match action {
            Action::Play(c) => Doing {
                walk: 0.0,
                clips: vec![(c, 1.0, start)],
            },
            Action::Resume => Doing::WALKING,
        }
    }

    /// `self` faded towards `to` by `p`.
    fn fade(self, to: Doing, p: f64) -> Doing {
        let mut clips: Vec<(u32, f64, f64)> = self
            .clips
            .into_iter()
            .map(|(c, w, s)| (c, w * (1.0 - p), s))
            .collect();
        clips.extend(to.clips.into_iter().map(|(c, w, s)| (c, w * p, s)));
        Doing {
            walk: self.walk * (1.0 - p) + to.walk * p,
            clips,
        }
    }
}

/// The progress of a fade of `fade` seconds from `start` at `t`.
fn progress(t: f64, start: f64, fade: f64) -> f64 {
    if fade > 0.0 {
        ((t - start) / fade).clamp(0.0, 1.0)
    } else if t >= start {
        1.0
    } else {
        0.0
    }
}

/// The controls of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub time: f32,
    /// Per layer, per placement (`layer · placements + p`): clip time
    /// (before wrapping) and weight factor.
    pub tau: Vec<f64>,
    pub weight: Vec<f64>,
    /// Per cell: the arc length it has walked since time 0.
    pub walked: Vec<f64>,
}

/// What the window has changed: the speed factors and given events.
struct Inputs {
    factors: Vec<(f64, f64)>,
    given: Vec<(u32, Event)>,
}

#[derive(Debug, Clone, Copy, Default)]
struct State {
    s: f64,
    phase: f64,
}

#[derive(Debug, Default)]
struct Cache {
    /// Per cell its state at every checkpoint computed so far.
    checkpoints: Vec<Vec<State>>,
    last: Option<Arc<Frame>>,
}

/// See the [module](self).
#[derive(Debug)]
pub struct Control {
    pub gaits: Vec<Gait>,
    /// The clips events play, each a layer after the gaits'.
    pub event_clips: Vec<u32>,
    /// Per event clip, its duration (for nothing but reports).
    pub cells: Vec<Cell>,
    pub placements: usize,
    pub along: Vec<f64>,
    /// The grid's path, for cells on [`Route::Path`].
    pub path: Option<Polyline>,
    pub events: Vec<Event>,
    pub repeat: Option<f64>,
    /// The crowd's speed factor from each time on, in time order.
    factors: Mutex<Vec<(f64, f64)>>,
    /// Events given to single placements (the window's), in time order:
    /// from its first, a placement leaves its ring's schedule.
    given: Mutex<Vec<(u32, Event)>>,
    /// From what time on each change of the inputs above altered the
    /// controls, in the order made (for caches of what they drive).
    edits: Mutex<Vec<f64>>,
    cache: Mutex<Cache>,
}

impl Control {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        gaits: Vec<Gait>,
        event_clips: Vec<u32>,
        mut cells: Vec<Cell>,
        placements: usize,
        (along, path): (Vec<f64>, Option<Polyline>),
        events: Vec<Event>,
        repeat: Option<f64>,
    ) -> Control {
        cells.sort_by_key(|c| c.traveller.slot);
        let checkpoints = cells
            .iter()
            .map(|c| {
                vec![State {
                    s: 0.0,
                    phase: c.phase0,
                }]
            })
            .collect();
        Control {
            gaits,
            event_clips,
            cells,
            placements,
            along,
            path,
            events,
            repeat,
            factors: Mutex::new(Vec::new()),
            given: Mutex::new(Vec::new()),
            edits: Mutex::new(Vec::new()),
            cache: Mutex::new(Cache {
                checkpoints,
                last: None,
            }),
        }
    }

    /// Refuses events naming rings the grid lacks (`rings` of them).
    pub fn check_rings(&self, rings: u64, file: &std::path::Path) -> Result<(), SceneError> {
        for (i, e) in self.events.iter().enumerate() {
            if let Some(r) = e.rings.iter().find(|&&r| r >= rings) {
                return Err(SceneError::Scene {
                    file: file.to_path_buf(),
                    problem: format!(
                        "locomotion event {i} names ring {r}; the grid has rings 0 to {}",
                        rings.saturating_sub(1)
                    ),
                });
            }
        }
        Ok(())
    }

    /// Layers: the gaits', then one per event clip.
    pub fn layers(&self) -> usize {
        self.gaits.len() + self.event_clips.len()
    }

    /// Layer `l`'s clip time (before its clock wraps it) and weight factor
    /// for placement `p` in `frame` (one of [`Control::frame`]'s); `None`
    /// past the layers.
    pub fn layer_in(&self, frame: &Frame, l: usize, p: u32) -> Option<(f64, f64)> {
        if l >= self.layers() {
            return None;
        }
        let i = l * self.placements + p as usize;
        Some((frame.tau[i], frame.weight[i]))
    }

    fn inputs(&self) -> Inputs {
        Inputs {
            factors: self.factors.lock().expect("control factors").clone(),
            given: self.given.lock().expect("control events").clone(),
        }
    }

    /// Takes over what the window changed of `old`'s inputs (a rebuilt
    /// binding's controls).
    pub fn inherit(&self, old: &Control) {
        let k = old.inputs();
        *self.factors.lock().expect("control factors") = k.factors;
        *self.given.lock().expect("control events") = k.given;
        self.edited(f64::NEG_INFINITY);
        let mut cache = self.cache.lock().expect("control cache");
        for c in &mut cache.checkpoints {
            c.truncate(1);
        }
        cache.last = None;
    }

    fn edited(&self, from: f64) {
        self.edits.lock().expect("control edits").push(from);
    }

    /// How many changes the inputs have had, and the earliest time from
    /// which those after the first `seen` altered the controls (+∞ if
    /// none did).
    pub fn edits_since(&self, seen: usize) -> (usize, f64) {
        let e = self.edits.lock().expect("control edits");
        let from = (e.get(seen..).unwrap_or(&[]).iter()).fold(f64::INFINITY, |a, &b| a.min(b));
        (e.len(), from)
    }

    /// The crowd's speed factor at time `t`.
    pub fn factor(&self, t: f64) -> f64 {
        factor_in(&self.factors.lock().expect("control factors"), t)
    }

    /// Sets the crowd's speed factor from time `t` on (forgetting later
    /// changes): what came before `t` is unchanged, so nothing jumps.
    pub fn set_factor(&self, t: f64, k: f64) {
        let mut f = self.factors.lock().expect("control factors");
        f.retain(|&(from, _)| from < t);
        f.push((t, k));
        self.edited(t);
        let mut cache = self.cache.lock().expect("control cache");
        let keep = (t.max(0.0) / CHECKPOINT).floor() as usize + 1;
        for c in &mut cache.checkpoints {
            c.truncate(keep.max(1));
        }
        cache.last = None;
    }

    /// The speed-profile factor at `u`, a fraction of the way round.
    fn along_at(&self, u: f64) -> f64 {
        let n = self.along.len();
        if n == 0 {
            return 1.0;
        }
        let x = u.rem_euclid(1.0) * n as f64;
        let i = (x.floor() as usize).min(n - 1);
        let f = x - i as f64;
        self.along[i] * (1.0 - f) + self.along[(i + 1) % n] * f
    }

    /// What the schedule has ring `ring` doing at time `t`: the latest
    /// event started by then fades in over its `fade` from the settled
    /// state before it (events of one ring never overlap their fades).
    fn doing(&self, ring: u64, t: f64) -> Doing {
        let applies = |e: &&Event| e.rings.is_empty() || e.rings.contains(&ring);
        let (period, base) = match self.repeat {
            Some(r) => {
                let n = (t / r).floor().max(0.0);
                (Some(r), n * r)
            }
            None => (None, 0.0),
        };
        // The latest two events started by `t` (absolute start times),
        // the previous period's last carried into this one.
        let mut latest: [Option<(usize, f64)>; 2] = [None, None];
        let mut push = |e: usize, start: f64| {
            latest[0] = latest[1];
            latest[1] = Some((e, start));
        };
        let mine: Vec<usize> = (0..self.events.len())
            .filter(|&i| applies(&&self.events[i]))
            .collect();
        if let Some(r) = period
            && base >= r
        {
            for &e in mine.iter().rev().take(2).rev() {
                push(e, base - r + self.events[e].at);
            }
        }
        for &e in &mine {
            if base + self.events[e].at <= t {
                push(e, base + self.events[e].at);
            }
        }
        let latest = latest.map(|x| x.map(|(e, start)| (&self.events[e], start)));
        let settled = |x: Option<(&Event, f64)>| match x {
            Some((e, start)) => Doing::settled(e.action, start),
            None => Doing::WALKING,
        };
        let Some((now, start)) = latest[1] else {
            return Doing::WALKING;
        };
        settled(latest[0]).fade(settled(latest[1]), progress(t, start, now.fade))
    }

    /// What cell `c` is doing at `t`: its ring's schedule, until events
    /// given to its placement take over.
    fn doing_cell(&self, c: &Cell, given: &[(u32, Event)], t: f64) -> Doing {
        let mine: Vec<&Event> = given
            .iter()
            .filter(|(p, e)| *p == c.placement && e.at <= t)
            .map(|(_, e)| e)
            .collect();
        self.doing_given(c, &mine, t)
    }

    fn doing_given(&self, c: &Cell, mine: &[&Event], t: f64) -> Doing {
        let Some((last, before)) = mine.split_last() else {
            return self.doing(c.ring, t);
        };
        // From what it was doing as the event came, frozen, to the event's.
        let from = self.doing_given(c, before, last.at);
        from.fade(
            Doing::settled(last.action, last.at),
            progress(t, last.at, last.fade),
        )
    }

    /// Gives placement `placement` an event (the window's buttons): it
    /// leaves its ring's schedule from `event.at` on. Returns false where
    /// the placement is not a cell or the clip has no layer.
    pub fn give(&self, placement: u32, event: Event) -> bool {
        let Some(i) = self.cells.iter().position(|c| c.placement == placement) else {
            return false;
        };
        if let Action::Play(c) = event.action
            && !self.event_clips.contains(&c)
        {
            return false;
        }
        let at = event.at;
        let mut given = self.given.lock().expect("control events");
        given.retain(|(p, e)| *p != placement || e.at < at);
        given.push((placement, event));
        self.edited(at);
        let mut cache = self.cache.lock().expect("control cache");
        let keep = (at.max(0.0) / CHECKPOINT).floor() as usize + 1;
        cache.checkpoints[i].truncate(keep.max(1));
        cache.last = None;
        true
    }

    /// Path speed of cell `c` at time `t` and arc length `s`.
    fn speed_at(&self, c: &Cell, k: &Inputs, t: f64, s: f64) -> f64 {
        let u = match c.route {
            Route::Ring {
                radius,
                sign,
                angle0,
            } => (angle0 + sign * s / radius.max(1e-300)) / std::f64::consts::TAU,
            Route::Path { s0, .. } => (s0 + s) / self.path.as_ref().map_or(1.0, |p| p.length()),
        };
        c.speed * self.along_at(u) * factor_in(&k.factors, t) * self.doing_cell(c, &k.given, t).walk
    }

    fn derivative(&self, c: &Cell, k: &Inputs, t: f64, s: f64) -> (f64, f64) {
        let v = self.speed_at(c, k, t, s);
        let mut w = [0.0; crate::anim::blend::MAX_LAYERS];
        let (rate, cycle) = blend_into(&self.gaits, v, &mut w[..self.gaits.len()]);
        (v, rate / cycle.max(1e-9))
    }

    fn step(&self, c: &Cell, k: &Inputs, t: f64, x: State, h: f64) -> State {
        let (v1, _) = self.derivative(c, k, t, x.s);
        let (v2, r2) = self.derivative(c, k, t + 0.5 * h, x.s + 0.5 * h * v1);
        State {
            s: x.s + h * v2,
            phase: x.phase + h * r2,
        }
    }

    /// Cell `c`'s state at time `t`, from (and extending) its checkpoints.
    fn state(&self, c: &Cell, k: &Inputs, points: &mut Vec<State>, t: f64) -> State {
        let h = CHECKPOINT / STEPS as f64;
        if t < 0.0 {
            // Before the start: the state at 0 moving at its rates there.
            let (v, r) = self.derivative(c, k, 0.0, 0.0);
            return State {
                s: v * t,
                phase: points[0].phase + r * t,
            };
        }
        let j = (t / CHECKPOINT).floor() as usize;
        while points.len() <= j {
            let last = points.len() - 1;
            let mut x = points[last];
            for i in 0..STEPS {
                x = self.step(c, k, last as f64 * CHECKPOINT + i as f64 * h, x, h);
            }
            points.push(x);
        }
        let t0 = j as f64 * CHECKPOINT;
        let mut x = points[j];
        let n = (((t - t0) / h).floor() as usize).min(STEPS);
        for i in 0..n {
            x = self.step(c, k, t0 + i as f64 * h, x, h);
        }
        let rest = t - (t0 + n as f64 * h);
        if rest > 0.0 {
            x = self.step(c, k, t0 + n as f64 * h, x, rest);
        }
        x
    }

    /// The controls at global time `time` (the frame's f32 time).
    pub fn frame(&self, time: f32) -> Arc<Frame> {
        let mut cache = self.cache.lock().expect("control cache");
        if let Some(f) = &cache.last
            && f.time.to_bits() == time.to_bits()
        {
            return f.clone();
        }
        let inputs = self.inputs();
        let t = time as f64;
        let layers = self.layers();
        let p = self.placements;
        // Outside the grid: the slowest gait on the global clock.
        let mut tau = vec![t; layers * p];
        let mut weight = vec![0.0; layers * p];
        weight[..p].fill(1.0);
        let states: Vec<State> = self
            .cells
            .par_iter()
            .zip(cache.checkpoints.par_iter_mut())
            .map(|(c, points)| self.state(c, &inputs, points, t))
            .collect();
        let mut walked = Vec::with_capacity(self.cells.len());
        for (c, x) in self.cells.iter().zip(&states) {
            let q = c.placement as usize;
            let doing = self.doing_cell(c, &inputs.given, t);
            let v = self.speed_at(c, &inputs, t, x.s);
            let mut w = [0.0; crate::anim::blend::MAX_LAYERS];
            blend_into(&self.gaits, v, &mut w[..self.gaits.len()]);
            for (i, g) in self.gaits.iter().enumerate() {
                weight[i * p + q] = w[i] * doing.walk;
                tau[i * p + q] = if g.speed > 0.0 {
                    x.phase * g.duration
                } else {
                    c.offset + t
                };
            }
            for (clip, cw, start) in doing.clips {
                if let Some(k) = self.event_clips.iter().position(|&e| e == clip) {
                    let l = self.gaits.len() + k;
                    weight[l * p + q] += cw;
                    tau[l * p + q] = t - start;
                }
            }
            walked.push(x.s);
        }
        let f = Arc::new(Frame {
            time,
            tau,
            weight,
            walked,
        });
        cache.last = Some(f.clone());
        f
    }

    /// Path speed of cell `i` at global time `time`.
    pub fn cell_speed(&self, i: usize, time: f32) -> f64 {
        let inputs = self.inputs();
        let t = time as f64;
        let c = &self.cells[i];
        let s = {
            let mut cache = self.cache.lock().expect("control cache");
            self.state(c, &inputs, &mut cache.checkpoints[i], t).s
        };
        self.speed_at(c, &inputs, t, s)
    }

    /// Cell `i`'s travel record in `frame`, as the GPU is given it: a
    /// ring's turn fraction, or a path's pose (position and rotation).
    fn record(&self, frame: &Frame, i: usize) -> (Traveller, f64) {
        let c = &self.cells[i];
        let s = frame.walked[i];
        match (c.route, &self.path) {
            (Route::Ring { radius, sign, .. }, _) => (
                c.traveller,
                (sign * s / (std::f64::consts::TAU * radius.max(1e-300))).rem_euclid(1.0),
            ),
            (
                Route::Path {
                    s0,
                    offset,
                    y,
                    heading_yaw,
                },
                Some(p),
            ) => {
                let at = p.beside(s0 + s, offset);
                let h = p.heading(s0 + s);
                let yaw = h.x.atan2(h.y) - heading_yaw;
                (
                    Traveller {
                        translation: glam::DVec3::new(at.x, y, at.y),
                        rotation: glam::DQuat::from_rotation_y(yaw) * c.traveller.rotation,
                        ..c.traveller
                    },
                    0.0,
                )
            }
            (Route::Path { .. }, None) => (c.traveller, 0.0),
        }
    }

    /// The f64 local of cell `i`'s slot in `frame`.
    pub fn local_f64(&self, frame: &Frame, i: usize) -> DAffine3 {
        let (x, turn) = self.record(frame, i);
        x.local_at(turn)
    }

    /// The bound on cell `i`'s f32 local in `frame`.
    pub fn error(&self, frame: &Frame, i: usize) -> super::LocalError {
        let (x, turn) = self.record(frame, i);
        x.error(turn)
    }

    /// The GPU records of the travellers in `frame`, in slot order.
    pub fn gpu_travellers(&self, frame: &Frame) -> Vec<GpuTraveller> {
        (0..self.cells.len())
            .map(|i| {
                let (x, turn) = self.record(frame, i);
                x.gpu(turn)
            })
            .collect()
    }
}

fn factor_in(factors: &[(f64, f64)], t: f64) -> f64 {
    let i = factors.partition_point(|&(from, _)| from <= t);
    if i == 0 { 1.0 } else { factors[i - 1].1 }
}

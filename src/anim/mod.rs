//! Animation clips: channels of keyframes targeting a node's translation,
//! rotation or scale, sampled at a placement's own time.
//!
//! # Time
//! Every placement (instance or grid cell) maps the global time `t` to its
//! clip time by a [`TimeMap`] `offset + speed · t`, composed with the maps of
//! the placements it sits in; the clip's [`Wrap`] then folds that into
//! `[0, duration]`. Before the first key a channel holds its first value,
//! after the last key its last value (glTF semantics).
//!
//! # Values
//! Each key's value is a `[f64; 4]`: `xyz` for translation and scale (`w`
//! unused), `xyzw` for rotation quaternions. How many values a key has
//! depends on the interpolation (see [`Interpolation`]).

pub mod blend;
pub mod lens;
pub mod material;
pub mod sample;
pub mod spline;
pub mod weights;

use glam::DVec4;
use serde::{Deserialize, Serialize};

/// Index of a node in the scene's node list (`scene::Scene::nodes`); a
/// channel names its target by it. Defined here, below `scene`, so that
/// clips do not depend on the scene model that holds them.
pub type NodeId = u32;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Path {
    Translation,
    Rotation,
    Scale,
}

impl Path {
    pub fn index(self) -> usize {
        match self {
            Path::Translation => 0,
            Path::Rotation => 1,
            Path::Scale => 2,
        }
    }
}

/// How values between keys are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Interpolation {
    /// Holds the previous key's value. One value per key.
    Step,
    /// Lerp for vectors, slerp (shortest arc) for rotations. One value per key.
    Linear,
    /// glTF's cubic Hermite spline: three values per key (in-tangent, value,
    /// out-tangent), tangents in units per second and multiplied by the key
    /// interval; rotations normalised after evaluation.
    CubicSpline,
    /// Shoemake's squad, with time-weighted inner control points so that it
    /// is C¹ for unevenly spaced keys too. Three values per key: incoming
    /// control point, key, outgoing control point. Rotations only.
    Squad,
    /// The C¹ quaternion spline of Ramamoorthi & Barr (1997) whose key
    /// velocities minimise the integrated squared covariant acceleration,
    /// fitted at load time. Stored and evaluated exactly like `CubicSpline`
    /// (in-tangent = out-tangent = the fitted velocity). Rotations only.
    Fitted,
}

impl Interpolation {
    /// Values stored per key.
    pub fn values_per_key(self) -> usize {
        match self {
            Interpolation::Step | Interpolation::Linear => 1,
            Interpolation::CubicSpline | Interpolation::Squad | Interpolation::Fitted => 3,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Interpolation::Step => "STEP",
            Interpolation::Linear => "LINEAR",
            Interpolation::CubicSpline => "CUBICSPLINE",
            Interpolation::Squad => "SQUAD",
            Interpolation::Fitted => "FITTED (Ramamoorthi-Barr)",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
pub enum Wrap {
    /// Repeat: `t mod duration`.
    #[default]
    Loop,
    /// Hold the end values outside `[0, duration]`.
    Clamp,
    /// Forward, then backward: period `2 · duration`.
    PingPong,
}

impl Wrap {
    pub fn code(self) -> u32 {
        match self {
            Wrap::Loop => 0,
            Wrap::Clamp => 1,
            Wrap::PingPong => 2,
        }
    }
}

/// Folds a clip time into `[0, duration]`.
pub fn wrap_time(t: f64, duration: f64, wrap: Wrap) -> f64 {
    if duration <= 0.0 || !t.is_finite() {
        return 0.0;
    }
    match wrap {
        Wrap::Loop => t.rem_euclid(duration),
        Wrap::Clamp => t.clamp(0.0, duration),
        Wrap::PingPong => {
            let m = t.rem_euclid(2.0 * duration);
            if m > duration { 2.0 * duration - m } else { m }
        }
    }
}

/// `clip time = offset + speed · outer time`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimeMap {
    pub offset: f64,
    pub speed: f64,
}

impl TimeMap {
    pub const IDENTITY: TimeMap = TimeMap {
        offset: 0.0,
        speed: 1.0,
    };

    pub fn apply(&self, t: f64) -> f64 {
        self.offset + self.speed * t
    }

    /// `self ∘ outer`: first the outer placement's map, then this one.
    pub fn after(&self, outer: &TimeMap) -> TimeMap {
        TimeMap {
            offset: self.offset + self.speed * outer.offset,
            speed: self.speed * outer.speed,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub node: NodeId,
    pub path: Path,
    pub interpolation: Interpolation,
    /// Strictly increasing key times, seconds.
    pub times: Vec<f64>,
    /// `times.len() × interpolation.values_per_key()` values.
    pub values: Vec<DVec4>,
    /// For [`Interpolation::Fitted`]: how the fit went.
    pub fit: Option<FitSummary>,
}

/// What fitting a [`Interpolation::Fitted`] channel took and reached.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitSummary {
    pub seconds: f64,
    pub sweeps: usize,
    /// `∫ |covariant acceleration|² dt` before and after the fit.
    pub initial_energy: f64,
    pub energy: f64,
}

impl Channel {
    /// The key value (not a tangent or control point) of key `k`.
    pub fn key_value(&self, k: usize) -> DVec4 {
        match self.interpolation.values_per_key() {
            1 => self.values[k],
            _ => self.values[3 * k + 1],
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Clip {
    pub name: Option<String>,
    pub channels: Vec<Channel>,
    /// The last key time over all channels (0 for a clip without keys).
    pub duration: f64,
    pub wrap: Wrap,
    /// Morph-target weight channels ([`weights`]), one a node at most.
    pub weights: Vec<weights::WeightChannel>,
    /// Scene cameras' animated lens properties (`KHR_animation_pointer`).
    pub lenses: Vec<lens::LensChannel>,
    /// Animated material properties (`KHR_animation_pointer`).
    pub materials: Vec<material::MaterialChannel>,
}

impl Clip {
    pub fn new(name: Option<String>, channels: Vec<Channel>, wrap: Wrap) -> Clip {
        let duration = channels
            .iter()
            .filter_map(|c| c.times.last().copied())
            .fold(0.0, f64::max);
        Clip {
            name,
            channels,
            duration,
            wrap,
            weights: Vec::new(),
            lenses: Vec::new(),
            materials: Vec::new(),
        }
    }

    /// The clip with animated material properties; its duration covers
    /// their keys.
    pub fn with_materials(mut self, materials: Vec<material::MaterialChannel>) -> Clip {
        for m in &materials {
            if let Some(&t) = m.keys.times.last() {
                self.duration = self.duration.max(t);
            }
        }
        self.materials = materials;
        self
    }

    /// The clip with animated lens properties; its duration covers their
    /// keys.
    pub fn with_lenses(mut self, lenses: Vec<lens::LensChannel>) -> Clip {
        for l in &lenses {
            if let Some(&t) = l.keys.times.last() {
                self.duration = self.duration.max(t);
            }
        }
        self.lenses = lenses;
        self
    }

    /// The clip with morph-weight channels; its duration covers their keys.
    pub fn with_weights(mut self, weights: Vec<weights::WeightChannel>) -> Clip {
        for w in &weights {
            if let Some(&t) = w.times.last() {
                self.duration = self.duration.max(t);
            }
        }
        self.weights = weights;
        self
    }

    /// The weight channel on `node`, if any.
    pub fn weights_of(&self, node: NodeId) -> Option<&weights::WeightChannel> {
        self.weights.iter().find(|w| w.node == node)
    }

    /// Distinct interpolations used, for `info`.
    pub fn interpolations(&self) -> Vec<Interpolation> {
        let mut v: Vec<Interpolation> = Vec::new();
        for c in &self.channels {
            if !v.contains(&c.interpolation) {
                v.push(c.interpolation);
            }
        }
        v
    }
}

/// Checks key times: at least one, finite, strictly increasing.
pub fn check_times(times: &[f64]) -> Result<(), String> {
    if times.is_empty() {
        return Err("has no keys".into());
    }
    for (k, w) in times.windows(2).enumerate() {
        if w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater) {
            return Err(format!(
                "key times must increase strictly: key {} at {} s follows key {k} at {} s",
                k + 1,
                w[1],
                w[0]
            ));
        }
    }
    if let Some(k) = times.iter().position(|t| !t.is_finite()) {
        return Err(format!("key {k} has a non-finite time"));
    }
    Ok(())
}

/// Checks a channel's keys: at least one, finite, strictly increasing times,
/// the right number of finite values, non-zero rotation keys. Returns a
/// sentence saying what is wrong.
pub fn check_channel(c: &Channel) -> Result<(), String> {
    check_times(&c.times)?;
    let want = c.times.len() * c.interpolation.values_per_key();
    if c.values.len() != want {
        return Err(format!(
            "{} {:?} with {} keys needs {want} values, found {}",
            c.interpolation.name(),
            c.path,
            c.times.len(),
            c.values.len()
        ));
    }
    if let Some(i) = c.values.iter().position(|v| !v.is_finite()) {
        return Err(format!("value {i} is not finite"));
    }
    if c.path == Path::Rotation {
        for k in 0..c.times.len() {
            if c.key_value(k).length() < 1e-12 {
                return Err(format!("rotation key {k} is a zero quaternion"));
            }
        }
    } else if matches!(
        c.interpolation,
        Interpolation::Squad | Interpolation::Fitted
    ) {
        return Err(format!(
            "{} applies to rotations only",
            c.interpolation.name()
        ));
    }
    Ok(())
}

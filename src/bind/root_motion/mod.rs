//! Root motion: a looping clip whose root travels moves on, loop after loop,
//! instead of snapping back (ozz's `MotionExtraction` and its accumulation).
//!
//! Per placement, the root is the lowest common ancestor of its animated
//! slots. Its horizontal motion over one loop is a rigid transform of its
//! parent's XZ plane, `D = (R_y(ψ), Δ)`: `ψ` the yaw (the twist about +Y) of
//! `q(d)·q(0)⁻¹`, `Δ = t(d) − R_y(ψ)·t(0)` with `Δ.y = 0`. At a clip time in
//! loop `n = ⌊τ/d⌋` the root's local is `Dⁿ · L(τ mod d)`, with
//! `Dⁿ = (R_y(nψ), Sₙ·Δ)` and `Sₙ = Σ_{k<n} R_y(kψ) = R_y((n−1)ψ/2)·
//! sin(nψ/2)/sin(ψ/2)` (`n·I` as `ψ → 0`): continuous across the loop point
//! in the horizontal translation and the yaw. The f64 reference, the GPU's
//! f32 formula (`shaders/travel.wgsl`, `root_motion`) and its error bound.
//! Under blended layers the loops are accumulated wrap by wrap instead
//! ([`blended`]).

pub mod blended;

use std::{borrow::Cow, collections::HashMap, sync::Arc};

use glam::{DAffine3, DQuat, DVec3};

use super::{Binding, LocalError, mix::Mix};
use crate::{
    anim::{Channel, Clip, Path, Wrap, sample},
    flat::Flat,
    math::Affine32,
    scene::{Local, Scene},
};

const U: f64 = 1.0 / (1u64 << 24) as f64;

/// One placement's root and its clip's motion over a loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Root {
    pub slot: u32,
    pub placement: u32,
    /// Yaw over one loop, radians, and the loop's horizontal translation.
    pub yaw: f64,
    pub delta: DVec3,
    pub duration: f64,
}

/// The GPU record: `(slot, offset, speed, duration)` and `(ψ, Δx, Δz, 0)`,
/// the clock as the sampler has it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct GpuRoot {
    pub head: [u32; 4],
    pub motion: [f32; 4],
}

/// The roots of a binding, by slot.
#[derive(Debug, Clone, Default)]
pub struct RootMotion {
    /// One clip a placement: each root's loop motion (empty when blended).
    pub roots: Vec<Root>,
    /// The GPU records, in slot order (when blended, those of 0 s).
    pub gpu: Vec<GpuRoot>,
    /// Blended layers: the accumulated motion of each root of `gpu`.
    pub blended: Option<Arc<blended::Blended>>,
}

/// `Sₙ·Δ` and `nψ` in f64.
fn accumulated(yaw: f64, delta: DVec3, n: f64) -> (f64, DVec3) {
    let s = if yaw.abs() < 1e-9 {
        n
    } else {
        (0.5 * n * yaw).sin() / (0.5 * yaw).sin()
    };
    let mid = DQuat::from_rotation_y(0.5 * (n - 1.0) * yaw);
    (n * yaw, mid * delta * s)
}

impl Root {
    /// The loop index of global time `t` (f64).
    fn loops(&self, binding: &Binding, flat: &Flat, t: f64) -> f64 {
        let maps = binding.maps.as_deref().unwrap_or(&flat.placement_time);
        (maps[self.placement as usize].apply(t) / self.duration).floor()
    }

    /// `Dⁿ · local` in f64 at global time `t`.
    pub fn apply_f64(&self, binding: &Binding, flat: &Flat, t: f64, local: DAffine3) -> DAffine3 {
        let n = self.loops(binding, flat, t);
        let (a, tn) = accumulated(self.yaw, self.delta, n);
        DAffine3::from_rotation_translation(DQuat::from_rotation_y(a), tn) * local
    }

    /// The bound added to the slot's sampled error (which `Dⁿ`, rigid,
    /// carries unchanged): the angle `nψ`'s rounding (the f32 `n·ψ` and the
    /// sine and cosine) moving the local's translation and columns, and
    /// `Sₙ·Δ`'s (its sines' arguments carry `|n|·u·|nψ|`).
    pub fn error(&self, binding: &Binding, flat: &Flat, t: f64, local: &DAffine3) -> LocalError {
        let n = self.loops(binding, flat, t).abs();
        loop_error(n, self.yaw, self.delta, local)
    }
}

/// [`Root::error`] for `n` loops of `(yaw, delta)`.
fn loop_error(n: f64, yaw: f64, delta: DVec3, local: &DAffine3) -> LocalError {
    let a = n * yaw.abs();
    let angle = 6.0 * U * a + 24.0 * U;
    let (_, tn) = accumulated(yaw, delta, n);
    let d = delta.length();
    let sum = d * (n.max(1.0) * (16.0 * U + 4.0 * U * a)) + 8.0 * U * tn.length();
    LocalError {
        translation: local.translation.length() * angle + sum,
        linear: std::array::from_fn(|j| local.matrix3.col(j).length() * angle),
    }
}

/// Per placement, the lowest common ancestor of its animated slots.
fn placement_roots(flat: &Flat, binding: &Binding) -> Vec<(u32, usize)> {
    let mut chains: HashMap<u32, Vec<usize>> = HashMap::new();
    for a in &binding.slots {
        let c = flat.ancestry(a.slot as usize);
        chains
            .entry(a.placement)
            .and_modify(|common| {
                let n = common.iter().zip(&c).take_while(|(x, y)| x == y).count();
                common.truncate(n);
            })
            .or_insert(c);
    }
    let mut roots: Vec<(u32, usize)> = chains
        .into_iter()
        .filter_map(|(p, c)| c.last().map(|&r| (p, r)))
        .collect();
    roots.sort_unstable();
    roots
}

impl RootMotion {
    /// The roots of `binding`'s placements (one clip each, looping) whose
    /// clip moves its root; `None` if no clip does. Under blended layers,
    /// each placement's root where a looping layer moves it ([`blended`]);
    /// an error for a locomotion grid's (it travels by its rings).
    pub fn new(
        scene: &Scene,
        flat: &Flat,
        binding: &Binding,
    ) -> Result<Option<RootMotion>, String> {
        if let Some(mix) = &binding.mix {
            return Self::blended(scene, flat, binding, mix);
        }
        let placements = placement_roots(flat, binding);
        let mut cache: HashMap<(usize, u32), Option<(f64, DVec3)>> = HashMap::new();
        let mut roots = Vec::new();
        for (p, slot) in placements {
            let (clip, duration, wrap) = binding.placement_clip[p as usize];
            if wrap != Wrap::Loop || duration <= 0.0 {
                continue;
            }
            let node = flat.source[slot].node;
            let motion = *cache
                .entry((clip as usize, node))
                .or_insert_with(|| motion_of(scene, &scene.clips[clip as usize], node));
            if let Some((yaw, delta)) = motion {
                roots.push(Root {
                    slot: slot as u32,
                    placement: p,
                    yaw,
                    delta,
                    duration,
                });
            }
        }
        if roots.is_empty() {
            return Ok(None);
        }
        let gpu = roots
            .iter()
            .map(|r| {
                let [offset, speed, duration, _] = binding.placements[r.placement as usize];
                GpuRoot {
                    head: [
                        r.slot,
                        offset.to_bits(),
                        speed.to_bits(),
                        duration.to_bits(),
                    ],
                    motion: [r.yaw as f32, r.delta.x as f32, r.delta.z as f32, 0.0],
                }
            })
            .collect();
        roots.sort_by_key(|r| r.slot);
        let mut rm = RootMotion {
            roots,
            gpu,
            blended: None,
        };
        rm.gpu.sort_by_key(|g| g.head[0]);
        Ok(Some(rm))
    }

    /// Each placement's root under the layers of `mix`: the layers that
    /// play it, with their clocks, weights, factors and reference poses.
    /// `None` when no looping layer's clip moves a root.
    fn blended(
        scene: &Scene,
        flat: &Flat,
        top: &Binding,
        mix: &Mix,
    ) -> Result<Option<RootMotion>, String> {
        if mix.control.is_some() {
            return Err(
                "a locomotion grid travels by its rings and paths; its clips' root motion is not accumulated"
                    .into(),
            );
        }
        let mut channels: HashMap<(usize, u32), Arc<Channel>> = HashMap::new();
        let mut moves: HashMap<(usize, u32), bool> = HashMap::new();
        let mut roots = Vec::new();
        let mut any = false;
        for (p, slot) in placement_roots(flat, top) {
            let u = top.slots.partition_point(|a| (a.slot as usize) < slot);
            let node = flat.source[slot].node;
            let mut inputs = Vec::new();
            for (l, layer) in mix.layers.iter().enumerate() {
                let (b, rec) = (&layer.binding, layer.record_of[u]);
                let factor = mix.factor(l, u) as f64;
                if rec == u32::MAX || factor == 0.0 {
                    continue;
                }
                let a = &b.slots[rec as usize];
                let mut channel = |path: usize| {
                    a.channel(path).map(|ci| {
                        channels
                            .entry((l, ci))
                            .or_insert_with(|| Arc::new(b.source(&scene.clips, ci).clone()))
                            .clone()
                    })
                };
                let (translation, rotation) = (channel(0), channel(1));
                let (_, duration, wrap) = b.placement_clip[p as usize];
                let clip = layer.spec.clip;
                any |= wrap == Wrap::Loop
                    && duration > 0.0
                    && *moves
                        .entry((clip, node))
                        .or_insert_with(|| motion_of(scene, &scene.clips[clip], node).is_some());
                inputs.push(blended::Input {
                    layer: l,
                    factor,
                    map: b.maps.as_deref().unwrap_or(&flat.placement_time)[p as usize],
                    duration,
                    wrap,
                    translation,
                    rotation,
                    reference: mix.reference_f64(top, l, u).map(|(t, q, _)| (t, q)),
                    clock32: {
                        let [offset, speed, duration, _] = b.placements[p as usize];
                        [offset, speed, duration]
                    },
                });
            }
            let (rt, rq, _) = top.rest64[top.slots[u].rest as usize];
            roots.push(blended::BlendedRoot::new(slot as u32, inputs, (rt, rq)));
        }
        if !any {
            return Ok(None);
        }
        roots.sort_by_key(|r| r.slot);
        let b = blended::Blended {
            mode: mix.mode,
            layers: mix
                .layers
                .iter()
                .map(|l| blended::Layer {
                    weight: l.spec.weight,
                    clock: l.spec.clock,
                })
                .collect(),
            roots,
        };
        Ok(Some(RootMotion {
            roots: Vec::new(),
            gpu: b.records(0.0),
            blended: Some(Arc::new(b)),
        }))
    }

    /// The index of the root at `slot` (in `gpu`), if one is there.
    pub fn index(&self, slot: usize) -> Option<usize> {
        let i = self.gpu.partition_point(|g| (g.head[0] as usize) < slot);
        self.gpu
            .get(i)
            .is_some_and(|g| g.head[0] as usize == slot)
            .then_some(i)
    }

    /// Root `i`'s local at global time `t` from its sampled (or blended)
    /// `local`, in f64.
    pub fn apply_f64(
        &self,
        i: usize,
        binding: &Binding,
        flat: &Flat,
        t: f64,
        local: DAffine3,
    ) -> DAffine3 {
        match &self.blended {
            Some(b) => b.motion(i, t).affine() * local,
            None => self.roots[i].apply_f64(binding, flat, t, local),
        }
    }

    /// The bound root `i`'s motion adds to its local's error.
    pub fn error(
        &self,
        i: usize,
        binding: &Binding,
        flat: &Flat,
        t: f64,
        local: &DAffine3,
    ) -> LocalError {
        match &self.blended {
            Some(b) => {
                let m = b.motion(i, t);
                let d = DVec3::new(m.x, 0.0, m.z);
                loop_error(1.0, m.reduced_yaw(), d, local)
            }
            None => self.roots[i].error(binding, flat, t, local),
        }
    }

    /// The GPU records at global time `t` (the frame's f32 time).
    pub fn records(&self, t: f32) -> Cow<'_, [GpuRoot]> {
        match &self.blended {
            Some(b) => Cow::Owned(b.records(t)),
            None => Cow::Borrowed(&self.gpu),
        }
    }

    /// `Dⁿ · local` in f32, as `shaders/travel.wgsl` (`root_motion`) does.
    pub fn apply_f32(g: &GpuRoot, t: f32, local: &Affine32) -> Affine32 {
        let [_, offset, speed, duration] = g.head.map(f32::from_bits);
        let [yaw, dx, dz, _] = g.motion;
        let n = ((offset + speed * t) / duration).floor();
        let a = n * yaw;
        let (sa, ca) = (a.sin(), a.cos());
        let s = if yaw.abs() < 1e-6 {
            n
        } else {
            (0.5 * n * yaw).sin() / (0.5 * yaw).sin()
        };
        let mid = 0.5 * (n - 1.0) * yaw;
        let (sm, cm) = (mid.sin(), mid.cos());
        // R_y(φ)(x, z) = (x cos φ + z sin φ, −x sin φ + z cos φ).
        let tx = s * (dx * cm + dz * sm);
        let tz = s * (-dx * sm + dz * cm);
        let [r0, r1, r2] = local.rows;
        let mut out = Affine32 {
            rows: [
                std::array::from_fn(|c| r0[c] * ca + r2[c] * sa),
                r1,
                std::array::from_fn(|c| -r0[c] * sa + r2[c] * ca),
            ],
        };
        out.rows[0][3] += tx;
        out.rows[2][3] += tz;
        out
    }
}

/// A clip's horizontal motion of `node` over one loop, in its parent's
/// frame; `None` when it does not move (under 1e-9 of a unit, 1e-9 rad).
fn motion_of(scene: &Scene, clip: &Clip, node: u32) -> Option<(f64, DVec3)> {
    let (mut t0, mut q0) = match scene.nodes[node as usize].local {
        Local::Trs {
            translation,
            rotation,
            ..
        } => (translation, rotation),
        Local::Matrix(_) => return None,
    };
    let (mut t1, mut q1) = (t0, q0);
    for ch in clip.channels.iter().filter(|c| c.node == node) {
        let (a, b) = (
            sample::sample_f64(ch, 0.0),
            sample::sample_f64(ch, clip.duration),
        );
        match ch.path {
            Path::Translation => (t0, t1) = (a.truncate(), b.truncate()),
            Path::Rotation => {
                (q0, q1) = (
                    DQuat::from_vec4(a).normalize(),
                    DQuat::from_vec4(b).normalize(),
                )
            }
            Path::Scale => {}
        }
    }
    let rel = q1 * q0.conjugate();
    let yaw = 2.0 * rel.y.atan2(rel.w);
    let yaw = (yaw + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    let mut delta = t1 - DQuat::from_rotation_y(yaw) * t0;
    delta.y = 0.0;
    (delta.length() > 1e-9 || yaw.abs() > 1e-9).then_some((yaw, delta))
}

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
//! Blended layers do not carry root motion.

use glam::{DAffine3, DQuat, DVec3};

use super::{Binding, LocalError};
use crate::{
    anim::{Clip, Path, Wrap, sample},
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
    pub roots: Vec<Root>,
    pub gpu: Vec<GpuRoot>,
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
        let a = n * self.yaw.abs();
        let angle = 6.0 * U * a + 24.0 * U;
        let (_, tn) = accumulated(self.yaw, self.delta, n);
        let d = self.delta.length();
        let sum = d * (n.max(1.0) * (16.0 * U + 4.0 * U * a)) + 8.0 * U * tn.length();
        LocalError {
            translation: local.translation.length() * angle + sum,
            linear: std::array::from_fn(|j| local.matrix3.col(j).length() * angle),
        }
    }
}

impl RootMotion {
    /// The roots of `binding`'s placements (one clip each, looping) whose
    /// clip moves its root; `None` if no clip does. Errors for blended
    /// layers.
    pub fn new(
        scene: &Scene,
        flat: &Flat,
        binding: &Binding,
    ) -> Result<Option<RootMotion>, String> {
        if binding.mix.is_some() {
            return Err(
                "root motion plays one clip a placement; blended layers do not carry it".into(),
            );
        }
        // Per placement, its animated slots' lowest common ancestor.
        let mut lca: std::collections::HashMap<u32, usize> = std::collections::HashMap::new();
        let chain = |s: usize| flat.ancestry(s);
        let mut chains: std::collections::HashMap<u32, Vec<usize>> =
            std::collections::HashMap::new();
        for a in &binding.slots {
            let c = chain(a.slot as usize);
            chains
                .entry(a.placement)
                .and_modify(|common| {
                    let n = common.iter().zip(&c).take_while(|(x, y)| x == y).count();
                    common.truncate(n);
                })
                .or_insert(c);
        }
        for (p, c) in chains {
            if let Some(&root) = c.last() {
                lca.insert(p, root);
            }
        }
        let mut cache: std::collections::HashMap<(usize, u32), Option<(f64, DVec3)>> =
            std::collections::HashMap::new();
        let mut roots = Vec::new();
        let mut placements: Vec<(u32, usize)> = lca.into_iter().collect();
        placements.sort_unstable();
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
        let mut rm = RootMotion { roots, gpu };
        rm.gpu.sort_by_key(|g| g.head[0]);
        Ok(Some(rm))
    }

    /// The root at `slot`, if one is there.
    pub fn at(&self, slot: usize) -> Option<&Root> {
        let i = self.roots.partition_point(|r| (r.slot as usize) < slot);
        self.roots.get(i).filter(|r| r.slot as usize == slot)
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

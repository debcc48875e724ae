//! Blended layers bound to a flattened scene: each layer a [`Binding`] of
//! one clip that every placement plays on the layer's clock, the union of
//! their animated slots, and the reference poses of the additive layers.
//! The blend itself is [`crate::anim::blend`]'s, per channel; this module
//! runs it per slot in f64 (the reference) and in f32 (the GPU's formula,
//! `shaders/mix.wgsl`), and bounds the f32 result's error.

use arrayvec::ArrayVec;
use glam::{DAffine3, DQuat, DVec3, Quat, Vec3, Vec4};
use rayon::prelude::*;

mod bound;
mod build;

use std::sync::Arc;

use super::{
    AnimSlot, Binding, GpuTrs, Keys, LocalError,
    batch::{Lanes, Pose},
    control::Control,
    trs_to_affine32,
};
use crate::{
    anim::{
        Clip, Wrap,
        blend::{self, BlendMode, Clock, MAX_LAYERS, PropertyLayer, Weight},
    },
    flat::Flat,
    math::Affine32,
    scene::{Local, Scene, SceneError},
};

const U: f64 = 1.0 / (1u64 << 24) as f64;

fn gamma(n: f64) -> f64 {
    n * U / (1.0 - n * U)
}

/// What a layer plays, how much, and when.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerSpec {
    /// Index into `Scene::clips`.
    pub clip: usize,
    pub weight: Weight,
    pub clock: Clock,
    /// An additive layer's reference: a clip (index) and its clip time.
    pub additive: Option<(usize, f64)>,
    /// Limits the layer to the subtree of this node (itself included), in
    /// every placement; `None`: the whole scene.
    pub mask: Option<u32>,
    /// Per-joint weights, as ozz's `joint_weights`: each `(node, w)` in
    /// order sets the factor of the layer's weight in that node's subtree
    /// (later ones override); 1 elsewhere.
    pub joint_weights: Vec<(u32, f32)>,
    /// Per placement (index of `Flat::placement_time`), a factor of the
    /// layer's weight (a locomotion blend's); `None`: 1.
    pub placement_weights: Option<Vec<f32>>,
    /// Per placement, its clip-time map for this layer, replacing the
    /// flattened scene's (a locomotion blend's shared phase).
    pub placement_maps: Option<Vec<crate::anim::TimeMap>>,
}

impl LayerSpec {
    /// A whole-scene, full-weight layer of `clip` on the global clock.
    pub fn clip(clip: usize) -> LayerSpec {
        LayerSpec {
            clip,
            weight: Weight::constant(1.0),
            clock: Clock::From(0.0),
            additive: None,
            mask: None,
            joint_weights: Vec::new(),
            placement_weights: None,
            placement_maps: None,
        }
    }

    /// A crossfade from clip `a` (duration `da`, on the global clock) to
    /// clip `b` (duration `db`) over `start .. start + length`: `b`'s clock
    /// starts at `start` and the weights go linearly from (1, 0) to (0, 1);
    /// with `sync` both play one normalised phase ([`Clock::Sync`]).
    pub fn crossfade(
        (a, da): (usize, f64),
        (b, db): (usize, f64),
        start: f64,
        length: f64,
        sync: bool,
    ) -> [LayerSpec; 2] {
        let ramp = |from: f64, to: f64| Weight {
            from,
            to,
            start,
            end: start + length,
        };
        let clock = |which: u8| {
            if sync {
                Clock::Sync {
                    from: da,
                    to: db,
                    start,
                    length,
                    which,
                }
            } else if which == 0 {
                Clock::From(0.0)
            } else {
                Clock::From(start)
            }
        };
        [
            LayerSpec {
                weight: ramp(1.0, 0.0),
                clock: clock(0),
                ..LayerSpec::clip(a)
            },
            LayerSpec {
                weight: ramp(0.0, 1.0),
                clock: clock(1),
                ..LayerSpec::clip(b)
            },
        ]
    }
}

/// One placement's crossfade (the window's `sel` buttons): from clip
/// `from`, on its clock started at `from_start` (0: the placement's own
/// clock), to clip `to` from `start`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementFade {
    pub placement: u32,
    pub from: usize,
    pub from_start: f64,
    pub to: usize,
    pub start: f64,
}

/// The layers (slerp mode) that play `fades`, each over `length` seconds,
/// while every other placement plays its clip of `base` (one a
/// placement): per clip of `base`, one layer for the placements without a
/// fade that play it; per fade, its `from` clip fading out (left out once
/// over by `now`) and its `to` clip fading in, for its placement alone, so
/// that its two weights sum to 1.
pub fn placement_fades(
    base: &[usize],
    fades: &[PlacementFade],
    length: f64,
    now: f64,
) -> Vec<LayerSpec> {
    let placements = base.len();
    let only = |p: u32| {
        let mut w = vec![0.0f32; placements];
        if let Some(x) = w.get_mut(p as usize) {
            *x = 1.0;
        }
        Some(w)
    };
    let faded = |p: usize| fades.iter().any(|f| f.placement as usize == p);
    let mut clips: Vec<usize> = base.to_vec();
    clips.sort_unstable();
    clips.dedup();
    let mut layers: Vec<LayerSpec> = clips
        .into_iter()
        .map(|c| LayerSpec {
            placement_weights: Some(
                (0..placements)
                    .map(|p| f32::from(base[p] == c && !faded(p)))
                    .collect(),
            ),
            ..LayerSpec::clip(c)
        })
        .collect();
    for f in fades {
        let ramp = |from: f64, to: f64| Weight {
            from,
            to,
            start: f.start,
            end: f.start + length,
        };
        if now < f.start + length {
            layers.push(LayerSpec {
                weight: ramp(1.0, 0.0),
                clock: Clock::From(f.from_start),
                placement_weights: only(f.placement),
                ..LayerSpec::clip(f.from)
            });
        }
        layers.push(LayerSpec {
            weight: ramp(0.0, 1.0),
            clock: Clock::From(f.start),
            placement_weights: only(f.placement),
            ..LayerSpec::clip(f.to)
        });
    }
    layers
}

/// Layers (normal ones in order, additive ones after) and the blend mode;
/// or, with `locomotion`, the layers and travel of the scene's locomotion
/// grid ([`super::locomotion`]) in place of `layers`.
#[derive(Debug, Clone, PartialEq)]
pub struct MixSpec {
    pub layers: Vec<LayerSpec>,
    pub mode: BlendMode,
    pub locomotion: bool,
}

/// One bound layer.
#[derive(Debug, Clone)]
pub struct MixLayer {
    pub spec: LayerSpec,
    /// Its clip bound for every placement; each record's `slot` is its
    /// union index (where the GPU sampler writes its pose).
    pub binding: Binding,
    /// Per union entry: the index of its record in `binding.slots`, or
    /// `u32::MAX` where the layer does not animate it.
    pub record_of: Vec<u32>,
}

/// Bound layers: see the [module](self).
#[derive(Debug, Clone)]
pub struct Mix {
    pub mode: BlendMode,
    pub layers: Vec<MixLayer>,
    /// Per union entry: bit `8·path + layer` set where the layer animates
    /// that path (0 translation, 1 rotation, 2 scale).
    pub masks: Vec<u32>,
    /// Per additive layer, per union entry: its reference pose, f32 (as
    /// the GPU reads it) and f64.
    pub refs: Vec<GpuTrs>,
    refs64: Vec<(DVec3, DQuat, DVec3)>,
    /// Distinct per-layer weight factors, joint times placement (group 0:
    /// all 1), and each union entry's group.
    pub groups: Vec<[f32; MAX_LAYERS]>,
    pub group_of: Vec<u32>,
    /// Per group, the placement whose controlled weights scale it
    /// (`u32::MAX`: none).
    pub group_placement: Vec<u32>,
    /// Per placement and layer, clip times and weight factors frame by
    /// frame (a locomotion grid's); the layers' own clocks and weights are
    /// then the identity.
    pub control: Option<Arc<Control>>,
}

/// At most one item a layer, on the stack (a union entry is blended per
/// call, millions of times a frame).
type PerLayer<T> = ArrayVec<T, MAX_LAYERS>;

/// One layer's value of one union entry: weight, and per path the value
/// where the layer animates it.
struct Input<T> {
    layer: usize,
    weight: T,
    paths: [bool; 3],
}

impl Binding {
    /// What placement `p` plays at global time `t`, for the properties
    /// that blend as translations outside the node tree (materials,
    /// lenses): its one clip at its clip time, or its layers, each at its
    /// clip time (its clock, or its controlled clip time) and weight (with
    /// its placement's factor and controlled weight; masks and joint
    /// weights limit node channels only), and the blend's mode.
    pub fn property_layers(&self, flat: &Flat, p: u32, t: f64) -> (BlendMode, Vec<PropertyLayer>) {
        let Some(x) = self.mix.as_deref() else {
            let time = self.placement_clock(flat, p, t).0;
            return (
                BlendMode::Slerp,
                vec![PropertyLayer::single(self.clip_of(p), time)],
            );
        };
        let control = (x.control.as_deref()).map(|c| (c, c.frame(t as f32)));
        let layers = (x.layers.iter().enumerate())
            .map(|(l, layer)| {
                let spec = &layer.spec;
                let mut weight = spec.weight.at(t)
                    * spec
                        .placement_weights
                        .as_ref()
                        .map_or(1.0, |w| w.get(p as usize).copied().unwrap_or(0.0) as f64);
                let tau = match control.as_ref().and_then(|(c, f)| c.layer_in(f, l, p)) {
                    Some((tau, f)) => {
                        weight *= f;
                        tau
                    }
                    None => spec.clock.at(t),
                };
                PropertyLayer {
                    clip: spec.clip,
                    time: layer.binding.placement_clock(flat, p, tau).0,
                    weight,
                    reference: spec.additive,
                }
            })
            .collect();
        (x.mode, layers)
    }

    /// Binds the layers of `spec` (at most [`MAX_LAYERS`]) to `flat`: every
    /// placement plays every layer's clip on that layer's clock.
    pub fn mixed(
        scene: &Scene,
        flat: &Flat,
        spec: &MixSpec,
        wrap: Option<Wrap>,
        keys: Keys,
    ) -> Result<(Binding, Vec<String>), SceneError> {
        let bad = |problem: String| SceneError::Scene {
            file: scene.file.clone(),
            problem,
        };
        if spec.locomotion {
            let Some((inner, control)) = super::locomotion::spec(scene, flat, spec.mode)? else {
                return Err(bad("the scene has no grid with locomotion".into()));
            };
            let control = Arc::new(control);
            let (mut b, w) = Binding::mixed_with(scene, flat, &inner, wrap, keys, Some(&control))?;
            b.travel = Some(Box::new(super::travel::Travel { control }));
            return Ok((b, w));
        }
        Binding::mixed_with(scene, flat, spec, wrap, keys, None)
    }
}

/// Per scene node, whether it is `root` or below it (children, instance
/// targets, grid prototypes), without recursion.
pub(in crate::bind) fn subtree(scene: &Scene, root: u32) -> Vec<bool> {
    let mut inside = vec![false; scene.nodes.len()];
    let mut stack = vec![root];
    while let Some(n) = stack.pop() {
        if !std::mem::replace(&mut inside[n as usize], true) {
            stack.extend(scene.nodes[n as usize].targets());
        }
    }
    inside
}

fn trs_of(scene: &Scene, node: u32) -> (DVec3, DQuat, DVec3) {
    match scene.nodes[node as usize].local {
        Local::Trs {
            translation,
            rotation,
            scale,
        } => (translation, rotation, scale),
        // Matrix nodes are refused when a layer binds a channel to them,
        // and only animated nodes are in the union.
        Local::Matrix(_) => unreachable!("an animated node is TRS"),
    }
}

fn gpu_trs(t: DVec3, q: DQuat, s: DVec3) -> GpuTrs {
    GpuTrs {
        t: t.as_vec3().extend(0.0).to_array(),
        q: q.as_quat().to_array(),
        s: s.as_vec3().extend(0.0).to_array(),
    }
}

/// A group's factor of layer `l` under controls: its joint factor times
/// the placement's controlled weight, in f32 (as the GPU is given it).
fn controlled_factor(joint: f32, w: f64) -> f32 {
    joint * w as f32
}

/// What the GPU's blend is given of a mix's controls each frame: every
/// group's factors, and each layer's per-placement clocks.
#[derive(Debug, Clone)]
pub struct Controls {
    pub control: Arc<Control>,
    groups: Vec<[f32; MAX_LAYERS]>,
    group_placement: Vec<u32>,
    /// Per layer, per placement: the duration and wrap of its clock.
    clocks: Vec<Vec<[f32; 2]>>,
}

impl Controls {
    /// Every group's factors at global time `t`.
    pub fn group_values(&self, t: f32) -> Vec<[f32; MAX_LAYERS]> {
        let f = self.control.frame(t);
        let n = self.control.placements;
        self.groups
            .iter()
            .zip(&self.group_placement)
            .map(|(g, &p)| {
                std::array::from_fn(|l| {
                    if p == u32::MAX || l >= self.clocks.len() {
                        g[l]
                    } else {
                        controlled_factor(g[l], f.weight[l * n + p as usize])
                    }
                })
            })
            .collect()
    }

    /// Layer `l`'s per-placement clocks at `t` as its GPU sampler reads
    /// them: `(τ, 0, duration, wrap)`, so the clip time is `τ` rounded to
    /// f32 whatever time is pushed.
    pub fn placement_clocks(&self, l: usize, t: f32) -> Vec<[f32; 4]> {
        let f = self.control.frame(t);
        controlled_clocks(&f, self.control.placements, l, &self.clocks[l])
    }
}

/// Layer `l`'s per-placement clocks `(τ, 0, duration, wrap)` in frame `f`
/// of `n` placements, from each placement's `[duration, wrap]` (anything
/// longer: its last two items).
fn controlled_clocks<const K: usize>(
    f: &super::control::Frame,
    n: usize,
    l: usize,
    clocks: &[[f32; K]],
) -> Vec<[f32; 4]> {
    (clocks.iter().enumerate())
        .map(|(p, c)| [f.tau[l * n + p] as f32, 0.0, c[K - 2], c[K - 1]])
        .collect()
}

impl Mix {
    /// Index of `a` (a record of the union) in the union.
    fn union_index(&self, top: &Binding, a: &AnimSlot) -> usize {
        top.slots.partition_point(|x| x.slot < a.slot)
    }

    /// Additive layer `l`'s f64 reference pose at union entry `u`.
    pub(in crate::bind) fn reference_f64(
        &self,
        top: &Binding,
        l: usize,
        u: usize,
    ) -> Option<(DVec3, DQuat, DVec3)> {
        let k = self.additive_index(l)?;
        Some(self.refs64[k * top.slots.len() + u])
    }

    /// Additive layers' index among the additive layers, per layer.
    fn additive_index(&self, layer: usize) -> Option<usize> {
        self.layers[layer].spec.additive?;
        Some(
            self.layers[..layer]
                .iter()
                .filter(|l| l.spec.additive.is_some())
                .count(),
        )
    }

    /// Layer `l`'s joint-weight factor at union entry `u`.
    pub(in crate::bind) fn factor(&self, l: usize, u: usize) -> f32 {
        self.groups[self.group_of[u] as usize][l]
    }

    /// The placement of union entry `u`'s group when controls scale it.
    fn controlled(&self, u: usize) -> Option<usize> {
        let p = self.group_placement[self.group_of[u] as usize];
        (self.control.is_some() && p != u32::MAX).then_some(p as usize)
    }

    /// The f64 weight of layer `l` at union entry `u`, global time `t`.
    fn weight_f64(&self, top: &Binding, l: usize, u: usize, t: f64) -> f64 {
        let w = self.layers[l].spec.weight.at(t) * self.factor(l, u) as f64;
        match (self.controlled(u), &self.control) {
            (Some(_), Some(c)) => {
                let f = c.frame(t as f32);
                w * f.weight[l * c.placements + top.slots[u].placement as usize]
            }
            _ => w,
        }
    }

    fn group_value(&self, g: usize, l: usize, f: &super::control::Frame, placements: usize) -> f32 {
        let p = self.group_placement[g];
        if p == u32::MAX {
            self.groups[g][l]
        } else {
            controlled_factor(self.groups[g][l], f.weight[l * placements + p as usize])
        }
    }

    /// What the GPU's blend is given of the controls each frame, if any.
    pub fn controls(&self) -> Option<Controls> {
        Some(Controls {
            control: self.control.clone()?,
            groups: self.groups.clone(),
            group_placement: self.group_placement.clone(),
            clocks: self
                .layers
                .iter()
                .map(|l| l.binding.placements.iter().map(|p| [p[2], p[3]]).collect())
                .collect(),
        })
    }

    /// Layer `l`'s clock time for union entry `u` at global time `t`: its
    /// placement's controlled clip time, else the layer's clock.
    fn layer_time(&self, top: &Binding, l: usize, u: usize, t: f64) -> f64 {
        match &self.control {
            Some(c) => {
                let f = c.frame(t as f32);
                f.tau[l * c.placements + top.slots[u].placement as usize]
            }
            None => self.layers[l].spec.clock.at(t),
        }
    }

    fn inputs(&self, u: usize, weight: impl Fn(usize) -> f64) -> PerLayer<Input<f64>> {
        let mask = self.masks[u];
        self.layers
            .iter()
            .enumerate()
            .filter_map(|(l, layer)| {
                let w = weight(l);
                let paths = std::array::from_fn(|p| mask & (1 << (8 * p + l)) != 0);
                (w != 0.0 && layer.record_of[u] != u32::MAX).then_some(Input {
                    layer: l,
                    weight: w,
                    paths,
                })
            })
            .collect()
    }

    /// The f64 blended translation, rotation and scale of union entry `u`.
    fn trs_f64(
        &self,
        top: &Binding,
        clips: &[Clip],
        flat: &Flat,
        u: usize,
        t: f64,
    ) -> (DVec3, DQuat, DVec3) {
        let (rt, rq, rs) = top.rest64[top.slots[u].rest as usize];
        let inputs = self.inputs(u, |l| self.weight_f64(top, l, u, t));
        let values: PerLayer<(DVec3, DQuat, DVec3)> = inputs
            .iter()
            .map(|i| {
                let layer = &self.layers[i.layer];
                let a = &layer.binding.slots[layer.record_of[u] as usize];
                layer.binding.sample_f64(
                    clips,
                    &flat.placement_time,
                    a,
                    self.layer_time(top, i.layer, u, t),
                )
            })
            .collect();
        let normal = |p: usize| {
            inputs
                .iter()
                .zip(&values)
                .filter(move |(i, _)| i.paths[p] && self.layers[i.layer].spec.additive.is_none())
        };
        let mut tr = blend::blend_vector_f64(
            self.mode,
            &normal(0)
                .map(|(i, v)| (i.weight, v.0))
                .collect::<PerLayer<_>>(),
            rt,
        );
        let mut q = blend::blend_rotation_f64(
            self.mode,
            &normal(1)
                .map(|(i, v)| (i.weight, v.1))
                .collect::<PerLayer<_>>(),
            rq,
        );
        let mut s = blend::blend_vector_f64(
            self.mode,
            &normal(2)
                .map(|(i, v)| (i.weight, v.2))
                .collect::<PerLayer<_>>(),
            rs,
        );
        for (i, v) in inputs.iter().zip(&values) {
            let Some(k) = self.additive_index(i.layer) else {
                continue;
            };
            let (ft, fq, fs) = self.refs64[k * top.slots.len() + u];
            if i.paths[0] {
                tr = blend::add_translation_f64(tr, i.weight, ft, v.0);
            }
            if i.paths[1] {
                q = blend::add_rotation_f64(q, i.weight, fq, v.1);
            }
            if i.paths[2] {
                s = blend::add_scale_f64(s, i.weight, fs, v.2);
            }
        }
        (tr, q, s)
    }

    /// Every layer's records sampled at global time `t` in SIMD lanes
    /// (`bind::batch`), each into its own pose buffer indexed by union
    /// entry, as the GPU's per-layer samplers write theirs: each placement
    /// at the layer's clock time, or at its controlled clip time.
    fn layer_poses(&self, t: f32, parallel: bool) -> Vec<Vec<Pose>> {
        let frame = self.control.as_ref().map(|c| (c.frame(t), c.placements));
        let poses = |(l, layer): (usize, &MixLayer)| {
            let b = &layer.binding;
            let mut out = vec![Pose::default(); self.masks.len()];
            match &frame {
                Some((f, n)) => {
                    let clocks = controlled_clocks(f, *n, l, &b.placements);
                    b.sample_batches(&mut out, &clocks, 0.0, false, Lanes::best());
                }
                None => {
                    let tau = layer.spec.clock.at(t as f64) as f32;
                    b.sample_batches(&mut out, &b.placements, tau, false, Lanes::best());
                }
            }
            out
        };
        if parallel {
            self.layers.par_iter().enumerate().map(poses).collect()
        } else {
            self.layers.iter().enumerate().map(poses).collect()
        }
    }

    /// Each group's per-layer weights at global time `t`, in f32 as the GPU
    /// forms them: the layer's weight rounded to f32, times its group's
    /// factor (with its placement's controlled weight).
    fn weights_f32(&self, t: f32) -> Vec<[f32; MAX_LAYERS]> {
        let frame = self.control.as_ref().map(|c| (c.frame(t), c.placements));
        let layer: [f32; MAX_LAYERS] = std::array::from_fn(|l| {
            self.layers
                .get(l)
                .map_or(0.0, |x| x.spec.weight.at(t as f64) as f32)
        });
        (0..self.groups.len())
            .map(|g| {
                std::array::from_fn(|l| {
                    if l >= self.layers.len() {
                        return 0.0;
                    }
                    let factor = match &frame {
                        Some((f, n)) => self.group_value(g, l, f, *n),
                        None => self.groups[g][l],
                    };
                    layer[l] * factor
                })
            })
            .collect()
    }

    /// The f32 blended pose of union entry `u`, as `shaders/mix.wgsl`
    /// computes it from the layers' f32 samples (`poses`, per layer) and
    /// the groups' weights (`weights`).
    fn trs_f32(
        &self,
        top: &Binding,
        u: usize,
        poses: &[Vec<Pose>],
        weights: &[[f32; MAX_LAYERS]],
    ) -> (Vec3, Vec4, Vec3) {
        let rest = &top.rest[top.slots[u].rest as usize];
        let (rt, rq, rs) = (
            Vec4::from_array(rest.t).truncate(),
            Vec4::from_array(rest.q),
            Vec4::from_array(rest.s).truncate(),
        );
        let group = &weights[self.group_of[u] as usize];
        let inputs = self.inputs(u, |l| group[l] as f64);
        let values: PerLayer<(Vec4, Vec4, Vec4)> = inputs
            .iter()
            .map(|i| poses[i.layer][u].0.map(Vec4::from_array).into())
            .collect();
        let normal = |p: usize| {
            inputs
                .iter()
                .zip(&values)
                .filter(move |(i, _)| i.paths[p] && self.layers[i.layer].spec.additive.is_none())
        };
        let w32 = |i: &Input<f64>| i.weight as f32;
        let mut tr = blend::blend_vector_f32(
            self.mode,
            &normal(0)
                .map(|(i, v)| (w32(i), v.0.truncate()))
                .collect::<PerLayer<_>>(),
            rt,
        );
        let mut q = blend::blend_rotation_f32(
            self.mode,
            &normal(1)
                .map(|(i, v)| (w32(i), v.1))
                .collect::<PerLayer<_>>(),
            rq,
        );
        let mut s = blend::blend_vector_f32(
            self.mode,
            &normal(2)
                .map(|(i, v)| (w32(i), v.2.truncate()))
                .collect::<PerLayer<_>>(),
            rs,
        );
        for (i, v) in inputs.iter().zip(&values) {
            let Some(k) = self.additive_index(i.layer) else {
                continue;
            };
            let r = &self.refs[k * top.slots.len() + u];
            let w = w32(i);
            if i.paths[0] {
                tr = blend::add_translation_f32(
                    tr,
                    w,
                    Vec4::from_array(r.t).truncate(),
                    v.0.truncate(),
                );
            }
            if i.paths[1] {
                q = blend::add_rotation_f32(q, w, Vec4::from_array(r.q), v.1);
            }
            if i.paths[2] {
                s = blend::add_scale_f32(s, w, Vec4::from_array(r.s).truncate(), v.2.truncate());
            }
        }
        (tr, q, s)
    }

    pub(super) fn locals_f64(
        &self,
        top: &Binding,
        clips: &[Clip],
        flat: &Flat,
        t: f64,
    ) -> Vec<DAffine3> {
        let mut local = flat.local.clone();
        let sampled: Vec<(usize, DAffine3)> = (0..top.slots.len())
            .into_par_iter()
            .with_min_len(1024)
            .map(|u| {
                let (tr, q, s) = self.trs_f64(top, clips, flat, u, t);
                (
                    top.slots[u].slot as usize,
                    DAffine3::from_scale_rotation_translation(s, q, tr),
                )
            })
            .collect();
        for (slot, l) in sampled {
            local[slot] = l;
        }
        local
    }

    pub(super) fn local_f64(
        &self,
        top: &Binding,
        clips: &[Clip],
        flat: &Flat,
        a: &AnimSlot,
        t: f64,
    ) -> DAffine3 {
        let (tr, q, s) = self.trs_f64(top, clips, flat, self.union_index(top, a), t);
        DAffine3::from_scale_rotation_translation(s, q, tr)
    }

    pub(super) fn sample_into(
        &self,
        top: &Binding,
        locals: &mut [Affine32],
        t: f32,
        parallel: bool,
    ) {
        let poses = self.layer_poses(t, parallel);
        let weights = self.weights_f32(t);
        let one = |u: usize| {
            let (tr, q, s) = self.trs_f32(top, u, &poses, &weights);
            (
                top.slots[u].slot as usize,
                trs_to_affine32(tr, Quat::from_vec4(q), s),
            )
        };
        let out: Vec<(usize, Affine32)> = if parallel {
            (0..top.slots.len()).into_par_iter().map(one).collect()
        } else {
            (0..top.slots.len()).map(one).collect()
        };
        for (slot, l) in out {
            locals[slot] = l;
        }
    }

    pub(super) fn local_errors(
        &self,
        top: &Binding,
        clips: &[Clip],
        flat: &Flat,
        t: f64,
    ) -> Vec<(usize, LocalError)> {
        (0..top.slots.len())
            .into_par_iter()
            .with_min_len(1024)
            .map(|u| {
                (
                    top.slots[u].slot as usize,
                    self.error(top, clips, flat, u, t),
                )
            })
            .collect()
    }

    pub(super) fn local_error(
        &self,
        top: &Binding,
        clips: &[Clip],
        flat: &Flat,
        a: &AnimSlot,
        t: f64,
    ) -> LocalError {
        self.error(top, clips, flat, self.union_index(top, a), t)
    }

    /// Each layer's weight and clock time at global time `t`, in f32, as
    /// the GPU pass is given them.
    pub fn frame(&self, t: f32) -> Vec<(f32, f32)> {
        self.layers
            .iter()
            .map(|l| {
                (
                    l.spec.weight.at(t as f64) as f32,
                    l.spec.clock.at(t as f64) as f32,
                )
            })
            .collect()
    }

    /// Whether layer `l` is additive.
    pub fn is_additive(&self, l: usize) -> bool {
        self.layers[l].spec.additive.is_some()
    }
}

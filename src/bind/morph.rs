//! Morph-target weights bound to a flattened scene. Every slot whose node
//! draws a mesh with morph targets gets its weights at any time: the
//! `weights` channel of the clip its placement plays, else the node's own
//! `weights`, else the mesh's (glTF 2.0 §3.7.2.2). In f64 (the truth), in f32
//! from the packed keys as `shaders/morph.wgsl` samples them, with a bound
//! on the f32 weights' error; packed for the GPU.
//!
//! Under blended layers (`--blend`, `--crossfade`, a placement's crossfade,
//! a locomotion grid) a slot's weights blend, as a lerp, the layers whose
//! clips animate them (each at its layer's clock and weight, or its
//! placement's controlled clip time and weight, with its mask and joint and
//! placement factors), the static weights filling what the weights leave,
//! as [`crate::anim::blend::blend_vector_f64`] blends translations; then
//! each additive layer adds `w·(v − v_ref)` (its reference clip's weights at
//! the reference time, the static ones where that clip has none). The f32
//! blend runs on the CPU and is uploaded each frame (`gpu::skin`).

use bytemuck::{Pod, Zeroable};

use super::Binding;
use crate::{
    anim::{
        Wrap,
        blend::{self, BlendMode, Clock, Weight},
        weights::{WeightChannel, sample_packed},
    },
    flat::{Flat, NOT_A_CELL},
    scene::{Scene, SceneError},
};

/// No weight channel: the slot keeps its static weights.
pub const STATIC: u32 = u32::MAX;

/// One morphed slot, as the GPU reads it (16 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct MorphSlot {
    pub slot: u32,
    pub placement: u32,
    /// Its first weight in the weights buffer (`targets` of them, whose
    /// static values `Morphs::defaults` holds at the same place).
    pub first: u32,
    /// Its weight channel (index into `Morphs::channels`), or [`STATIC`].
    pub channel: u32,
}

/// A packed weight channel (16 bytes).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuWeights {
    pub time_start: u32,
    pub key_count: u32,
    pub value_start: u32,
    /// Interpolation code (0 STEP, 1 LINEAR, 2 CUBICSPLINE) | targets << 2.
    pub code: u32,
}

/// The morphed slots of a scene and their weights' keys.
#[derive(Debug, Clone, Default)]
pub struct Morphs {
    /// In slot order.
    pub slots: Vec<MorphSlot>,
    /// Per slot, its mesh and number of targets.
    pub meshes: Vec<(u32, u32)>,
    /// The static weights, laid out as the weights buffer.
    pub defaults: Vec<f32>,
    pub channels: Vec<GpuWeights>,
    pub times: Vec<f32>,
    pub values: Vec<f32>,
    /// Per placement, its clock as the GPU reads it (`Binding::placements`).
    pub clocks: Vec<[f32; 4]>,
    /// Per entry of `channels`: (scene clip, weight channel within it).
    sources: Vec<(u32, u32)>,
    /// Under blended layers: per slot the layers that animate its weights
    /// (empty where none does, or without layers), and what the f32 blend
    /// needs of the layers.
    mixed: Vec<Vec<MixedInput>>,
    layers: Option<MixedLayers>,
}

/// One layer of a slot's blended weights.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MixedInput {
    layer: u32,
    channel: u32,
    /// Its mask, joint and placement factors at the slot.
    factor: f32,
    /// An additive layer's reference: the weight channel of its reference
    /// clip ([`STATIC`] where that clip does not animate the slot: the
    /// static weights are the reference) and the reference clip time.
    reference: Option<(u32, f64)>,
}

/// The blend's mode, per layer its weight, clock and per-placement f32
/// clocks (offset, speed, duration, _; wrap), as the GPU sampler forms
/// clip times, and a locomotion grid's controls (per placement and layer
/// a clip time and a weight factor, frame by frame).
#[derive(Debug, Clone)]
struct MixedLayers {
    mode: BlendMode,
    layers: Vec<(Weight, Clock, Vec<PlacementClock>)>,
    control: Option<std::sync::Arc<super::control::Control>>,
}

/// A placement's f32 clock as the GPU reads it (offset, speed, duration,
/// _) and its clip's wrap.
type PlacementClock = ([f32; 4], Wrap);

impl Morphs {
    /// The morphed slots of `flat` and the weight channels their
    /// placements' clips hold, or, under blended layers, the layers that
    /// animate each slot's weights.
    pub fn new(
        scene: &Scene,
        flat: &Flat,
        binding: Option<&Binding>,
    ) -> Result<Morphs, SceneError> {
        let mut m = Morphs::default();
        let mut packed: std::collections::HashMap<(u32, u32), u32> = Default::default();
        // Blended layers (a locomotion grid's too) blend the weights.
        let mix = binding
            .filter(|b| b.maps.is_none())
            .and_then(|b| b.mix.as_deref());
        let factors = mix.map(|x| layer_factors(scene, x)).unwrap_or_default();
        for (slot, src) in flat.source.iter().enumerate() {
            let node = &scene.nodes[src.node as usize];
            let (Some(mesh), true) = (node.mesh, src.cell == NOT_A_CELL) else {
                continue;
            };
            let defaults = &scene.meshes[mesh as usize].weights;
            if defaults.is_empty() {
                continue;
            }
            let k = defaults.len();
            let weights = match &node.weights {
                Some(w) if w.len() == k => w,
                Some(w) => {
                    return Err(SceneError::Node {
                        file: scene.file.clone(),
                        node: scene.label(src.node),
                        problem: format!(
                            "has {} morph weights for its mesh's {k} targets",
                            w.len()
                        ),
                    });
                }
                None => defaults,
            };
            let (channel, inputs) = match mix {
                Some(x) => (
                    STATIC,
                    m.mixed_inputs(scene, x, &factors, src, k, &mut packed)?,
                ),
                None => (
                    m.clip_channel(scene, binding, src, k, &mut packed)?,
                    Vec::new(),
                ),
            };
            let first = m.defaults.len() as u32;
            m.defaults.extend_from_slice(weights);
            m.slots.push(MorphSlot {
                slot: slot as u32,
                placement: src.placement,
                first,
                channel,
            });
            m.meshes.push((mesh, k as u32));
            m.mixed.push(inputs);
        }
        if let Some(b) = binding {
            m.clocks = b.placements.clone();
        }
        if let Some(x) = mix.filter(|_| m.mixed.iter().any(|i| !i.is_empty())) {
            m.layers = Some(MixedLayers {
                mode: x.mode,
                layers: (x.layers.iter())
                    .map(|l| {
                        let clocks = (0..l.binding.placements.len() as u32)
                            .map(|p| l.binding.placement_clock_record(p))
                            .collect();
                        (l.spec.weight, l.spec.clock, clocks)
                    })
                    .collect(),
                control: x.control.clone(),
            });
        }
        Ok(m)
    }

    /// The weight channel of the clip `src`'s placement plays for its node
    /// (`k` weights), packed; [`STATIC`] where it has none.
    fn clip_channel(
        &mut self,
        scene: &Scene,
        binding: Option<&Binding>,
        src: &crate::flat::SlotSource,
        k: usize,
        packed: &mut std::collections::HashMap<(u32, u32), u32>,
    ) -> Result<u32, SceneError> {
        let clip = binding.map(|b| b.clip_of(src.placement) as u32);
        let found = clip.and_then(|c| {
            let clip = &scene.clips[c as usize];
            clip.weights
                .iter()
                .position(|w| w.node == src.node)
                .map(|i| (c, i as u32, &clip.weights[i]))
        });
        Ok(match found {
            None => STATIC,
            Some((c, i, w)) => {
                if binding.is_some_and(Binding::clocks_vary) {
                    return Err(SceneError::Node {
                        file: scene.file.clone(),
                        node: scene.label(src.node),
                        problem: "its morph weights are animated, and its placements' clocks are remapped per frame without blended layers, which morph weights do not follow".into(),
                    });
                }
                if w.targets != k {
                    return Err(SceneError::Node {
                        file: scene.file.clone(),
                        node: scene.label(src.node),
                        problem: format!(
                            "clip {c} animates {} morph weights of its mesh's {k} targets",
                            w.targets
                        ),
                    });
                }
                *packed.entry((c, i)).or_insert_with(|| self.pack(c, i, w))
            }
        })
    }

    /// The layers of `mix` whose clips animate the weights of `src`'s node
    /// (`k` of them), each with its factor there; their channels packed.
    fn mixed_inputs(
        &mut self,
        scene: &Scene,
        mix: &super::mix::Mix,
        factors: &[Vec<f32>],
        src: &crate::flat::SlotSource,
        k: usize,
        packed: &mut std::collections::HashMap<(u32, u32), u32>,
    ) -> Result<Vec<MixedInput>, SceneError> {
        let mut inputs = Vec::new();
        for (l, layer) in mix.layers.iter().enumerate() {
            let c = layer.spec.clip as u32;
            let clip = &scene.clips[c as usize];
            let Some(i) = clip.weights.iter().position(|w| w.node == src.node) else {
                continue;
            };
            let bad = |problem: String| SceneError::Node {
                file: scene.file.clone(),
                node: scene.label(src.node),
                problem,
            };
            let w = &clip.weights[i];
            if w.targets != k {
                return Err(bad(format!(
                    "clip {c} animates {} morph weights of its mesh's {k} targets",
                    w.targets
                )));
            }
            let reference = match layer.spec.additive {
                None => None,
                Some((rc, rt)) => {
                    let r = &scene.clips[rc];
                    let channel = match r.weights.iter().position(|w| w.node == src.node) {
                        None => STATIC,
                        Some(j) if r.weights[j].targets != k => {
                            return Err(bad(format!(
                                "the additive layer {l}'s reference clip {rc} animates {} morph weights of its mesh's {k} targets",
                                r.weights[j].targets
                            )));
                        }
                        Some(j) => *packed
                            .entry((rc as u32, j as u32))
                            .or_insert_with(|| self.pack(rc as u32, j as u32, &r.weights[j])),
                    };
                    Some((channel, rt))
                }
            };
            let placement = layer.spec.placement_weights.as_ref().map_or(1.0, |pw| {
                pw.get(src.placement as usize).copied().unwrap_or(0.0)
            });
            let factor = factors[l][src.node as usize] * placement;
            if factor == 0.0 {
                continue;
            }
            let channel = *packed
                .entry((c, i as u32))
                .or_insert_with(|| self.pack(c, i as u32, w));
            inputs.push(MixedInput {
                layer: l as u32,
                channel,
                factor,
                reference,
            });
        }
        Ok(inputs)
    }

    /// Whether some slot's weights blend layers (uploaded each frame).
    pub fn is_mixed(&self) -> bool {
        self.layers.is_some()
    }

    /// Entry `i`'s blended weights at global time `t` in f64, and per
    /// weight a bound on the f32 blend's error: each layer's sampling
    /// error (clock included) carried by the convex blend, and the blend's
    /// rounding.
    fn mixed_f64(
        &self,
        scene: &Scene,
        flat: &Flat,
        mix: &super::mix::Mix,
        i: usize,
        t: f64,
    ) -> (Vec<f64>, Vec<f64>) {
        const U: f64 = 1.0 / (1u64 << 24) as f64;
        let m = &self.slots[i];
        let k = self.meshes[i].1 as usize;
        let first = m.first as usize;
        let rest: Vec<f64> = self.defaults[first..first + k]
            .iter()
            .map(|&w| w as f64)
            .collect();
        let mut layers: Vec<(f64, Vec<f64>)> = Vec::new();
        // Additive layers: weight, value and its reference value.
        let mut added: Vec<(f64, Vec<f64>, Vec<f64>)> = Vec::new();
        let mut err = vec![0.0f64; k];
        let mut largest = rest.iter().map(|v| v.abs()).collect::<Vec<f64>>();
        let control = (mix.control.as_deref()).map(|c| (c, c.frame(t as f32)));
        for inp in &self.mixed[i] {
            let l = inp.layer as usize;
            let layer = &mix.layers[l];
            let mut w = layer.spec.weight.at(t) * inp.factor as f64;
            let tau = match control
                .as_ref()
                .and_then(|(c, f)| c.layer_in(f, l, m.placement))
            {
                Some((tau, factor)) => {
                    w *= factor;
                    tau
                }
                None => layer.spec.clock.at(t),
            };
            if w == 0.0 {
                continue;
            }
            let (tc, _, clock_err) = layer.binding.placement_clock(flat, m.placement, tau);
            let ch = self.source(scene, inp.channel);
            let (mut v, mut e) = (vec![0.0; k], vec![0.0; k]);
            ch.sample_f64(tc, &mut v);
            ch.error_f32(tc, clock_err, &mut e);
            if let Some((rc, rt)) = inp.reference {
                let (mut r, mut re) = (rest.clone(), vec![0.0; k]);
                if rc != STATIC {
                    let ch = self.source(scene, rc);
                    ch.sample_f64(rt, &mut r);
                    ch.error_f32(rt, U * rt.abs(), &mut re);
                }
                for j in 0..k {
                    err[j] +=
                        w.abs() * (e[j] + re[j]) + 4.0 * U * w.abs() * (v[j].abs() + r[j].abs());
                }
                added.push((w, v, r));
                continue;
            }
            for j in 0..k {
                err[j] = err[j].max(e[j]);
                largest[j] = largest[j].max(v[j].abs());
            }
            layers.push((w, v));
        }
        let n = layers.len() as f64;
        let mut blended = blend_chunks(k, |j, out: &mut [f64; 3]| {
            let inputs: Vec<(f64, glam::DVec3)> = layers
                .iter()
                .map(|(w, v)| (*w, glam::DVec3::from_array(chunk(v, j))))
                .collect();
            let r = blend::blend_vector_f64(
                self.mixed_mode(),
                &inputs,
                glam::DVec3::from_array(chunk(&rest, j)),
            );
            *out = r.to_array();
        });
        for j in 0..k {
            err[j] += (4.0 + 4.0 * n) * U * (largest[j] + rest[j].abs()) * 2.0;
        }
        // Then each additive layer's delta, as ozz adds translations.
        for (w, v, r) in &added {
            for j in 0..k {
                blended[j] += w * (v[j] - r[j]);
                err[j] += 2.0 * U * blended[j].abs();
            }
        }
        (blended, err)
    }

    fn mixed_mode(&self) -> BlendMode {
        self.layers.as_ref().map_or(BlendMode::Slerp, |l| l.mode)
    }

    /// Writes every blended slot's f32 weights into `out` (laid out as the
    /// weights buffer), as the GPU is given them each frame.
    pub fn mixed_into(&self, t: f32, out: &mut [f32]) {
        let Some(layers) = &self.layers else {
            return;
        };
        // The controls' frame once for every slot.
        let control = (layers.control.as_deref()).map(|c| (c, c.frame(t)));
        for (i, inputs) in self.mixed.iter().enumerate() {
            if inputs.is_empty() {
                continue;
            }
            let m = &self.slots[i];
            let k = self.meshes[i].1 as usize;
            let first = m.first as usize;
            let rest: Vec<f32> = self.defaults[first..first + k].to_vec();
            let mut sampled: Vec<(f32, Vec<f32>)> = Vec::new();
            let mut added: Vec<(f32, Vec<f32>, Vec<f32>)> = Vec::new();
            for inp in inputs {
                let l = inp.layer as usize;
                let (weight, clock, clocks) = &layers.layers[l];
                let (factor, tau) = match control
                    .as_ref()
                    .and_then(|(c, f)| c.layer_in(f, l, m.placement))
                {
                    // As the GPU's blend forms a controlled factor and clock.
                    Some((tau, f)) => (inp.factor * f as f32, tau as f32),
                    None => (inp.factor, clock.at(t as f64) as f32),
                };
                let w = weight.at(t as f64) as f32 * factor;
                if w == 0.0 {
                    continue;
                }
                let (rec, wrap) = clocks[m.placement as usize];
                let tc = super::wrap_f32(rec[0] + rec[1] * tau, rec[2], wrap);
                let v = self.sample_channel(inp.channel, k, tc);
                match inp.reference {
                    Some((rc, rt)) => {
                        let r = if rc == STATIC {
                            rest.clone()
                        } else {
                            self.sample_channel(rc, k, rt as f32)
                        };
                        added.push((w, v, r));
                    }
                    None => sampled.push((w, v)),
                }
            }
            let blended = blend_chunks(k, |j, o: &mut [f32; 3]| {
                let inputs: Vec<(f32, glam::Vec3)> = sampled
                    .iter()
                    .map(|(w, v)| (*w, glam::Vec3::from_array(chunk(v, j))))
                    .collect();
                *o = blend::blend_vector_f32(
                    layers.mode,
                    &inputs,
                    glam::Vec3::from_array(chunk(&rest, j)),
                )
                .to_array();
            });
            out[first..first + k].copy_from_slice(&blended);
            for (w, v, r) in &added {
                for j in 0..k {
                    out[first + j] += w * (v[j] - r[j]);
                }
            }
        }
    }

    /// Packed weight channel `channel`'s `k` weights at clip time `tc`, in
    /// f32 as the GPU samples them.
    fn sample_channel(&self, channel: u32, k: usize, tc: f32) -> Vec<f32> {
        let ch = &self.channels[channel as usize];
        let times = &self.times[ch.time_start as usize..(ch.time_start + ch.key_count) as usize];
        let mut v = vec![0.0f32; k];
        sample_packed(
            times,
            &self.values[ch.value_start as usize..],
            ch.code & 3,
            k,
            tc,
            &mut v,
        );
        v
    }

    fn pack(&mut self, clip: u32, index: u32, w: &WeightChannel) -> u32 {
        self.channels.push(GpuWeights {
            time_start: self.times.len() as u32,
            key_count: w.times.len() as u32,
            value_start: self.values.len() as u32,
            code: w.code() | (w.targets as u32) << 2,
        });
        self.times.extend(w.times.iter().map(|&t| t as f32));
        self.values.extend(w.values.iter().map(|&v| v as f32));
        self.sources.push((clip, index));
        (self.channels.len() - 1) as u32
    }

    /// Per mesh, a bound on how far a vertex moves from its rest position:
    /// `Σₖ reachₖ·|Δvₖ|`, the largest over the mesh's vertices.
    pub fn displacement(&self, scene: &Scene) -> Vec<f64> {
        let reach = self.reach(scene);
        scene
            .meshes
            .iter()
            .zip(&reach)
            .map(|(mesh, r)| {
                mesh.primitives
                    .iter()
                    .flat_map(|p| (0..p.positions.len()).map(move |v| (p, v)))
                    .map(|(p, v)| {
                        p.targets
                            .iter()
                            .zip(r)
                            .map(|(t, &w)| {
                                let d = t.positions[v];
                                w * ((d[0] as f64).powi(2)
                                    + (d[1] as f64).powi(2)
                                    + (d[2] as f64).powi(2))
                                .sqrt()
                            })
                            .sum::<f64>()
                    })
                    .fold(0.0, f64::max)
            })
            .collect()
    }

    /// The entry of `slot` in [`slots`](Self::slots), if it is morphed.
    pub fn index(&self, slot: usize) -> Option<usize> {
        let i = self.slots.partition_point(|m| (m.slot as usize) < slot);
        self.slots
            .get(i)
            .filter(|m| m.slot as usize == slot)
            .map(|_| i)
    }

    /// Slot `slot`'s weights within `all` (laid out as the weights buffer,
    /// [`weights_f32`](Self::weights_f32)); `None` if it is not morphed.
    pub fn of<'w, T>(&self, all: &'w [T], slot: usize) -> Option<&'w [T]> {
        let i = self.index(slot)?;
        let first = self.slots[i].first as usize;
        Some(&all[first..first + self.meshes[i].1 as usize])
    }

    /// Weights in the weights buffer.
    pub fn weight_count(&self) -> usize {
        self.defaults.len()
    }

    /// The f32 weights buffer with only the blended slots' weights at `t`
    /// (the others static; the GPU samples those with a channel).
    pub fn mixed_upload(&self, t: f32) -> Vec<f32> {
        let mut out = self.defaults.clone();
        self.mixed_into(t, &mut out);
        out
    }

    fn source<'s>(&self, scene: &'s Scene, channel: u32) -> &'s WeightChannel {
        let (c, i) = self.sources[channel as usize];
        &scene.clips[c as usize].weights[i as usize]
    }

    /// Entry `i`'s weights at global time `t` in f64, and per weight a
    /// bound on the f32 weights' error ([`weights_f32`](Self::weights_f32)).
    pub fn weights_f64(
        &self,
        scene: &Scene,
        flat: &Flat,
        binding: Option<&Binding>,
        i: usize,
        t: f64,
    ) -> (Vec<f64>, Vec<f64>) {
        let m = &self.slots[i];
        let k = self.meshes[i].1 as usize;
        let first = m.first as usize;
        let statics = &self.defaults[first..first + k];
        if !self.mixed[i].is_empty()
            && let Some(x) = binding.and_then(|b| b.mix.as_deref())
        {
            return self.mixed_f64(scene, flat, x, i, t);
        }
        match binding.filter(|_| m.channel != STATIC) {
            None => (
                statics.iter().map(|&w| w as f64).collect(),
                // Defaults are f32 already: exact.
                vec![0.0; k],
            ),
            Some(b) => {
                let (tc, _, clock_err) = b.placement_clock(flat, m.placement, t);
                let ch = self.source(scene, m.channel);
                let (mut w, mut e) = (vec![0.0; k], vec![0.0; k]);
                ch.sample_f64(tc, &mut w);
                ch.error_f32(tc, clock_err, &mut e);
                (w, e)
            }
        }
    }

    /// Every morphed slot's weights at global time `t`, in f32 as the GPU
    /// samples them, laid out as the weights buffer.
    pub fn weights_f32(&self, binding: Option<&Binding>, t: f32) -> Vec<f32> {
        let mut out = self.defaults.clone();
        let Some(b) = binding else {
            return out;
        };
        self.mixed_into(t, &mut out);
        for m in self.slots.iter().filter(|m| m.channel != STATIC) {
            let ch = &self.channels[m.channel as usize];
            let tc = b.placement_clock_f32(m.placement, t);
            let times =
                &self.times[ch.time_start as usize..(ch.time_start + ch.key_count) as usize];
            let targets = (ch.code >> 2) as usize;
            let first = m.first as usize;
            sample_packed(
                times,
                &self.values[ch.value_start as usize..],
                ch.code & 3,
                targets,
                tc,
                &mut out[first..first + targets],
            );
        }
        out
    }

    /// Per mesh, a bound on `|wₖ|` over all times for each target: the
    /// static weights and every channel's reach.
    pub fn reach(&self, scene: &Scene) -> Vec<Vec<f64>> {
        let mut reach: Vec<Vec<f64>> = scene
            .meshes
            .iter()
            .map(|m| m.weights.iter().map(|w| (*w as f64).abs()).collect())
            .collect();
        for (i, m) in self.slots.iter().enumerate() {
            let (mesh, k) = self.meshes[i];
            let r = &mut reach[mesh as usize];
            let first = m.first as usize;
            for (j, w) in self.defaults[first..first + k as usize].iter().enumerate() {
                r[j] = r[j].max((*w as f64).abs());
            }
            // A blend stays within its inputs and the static weights.
            let channels = (m.channel != STATIC)
                .then_some(m.channel)
                .into_iter()
                .chain(
                    self.mixed[i]
                        .iter()
                        .filter(|x| x.reference.is_none())
                        .map(|x| x.channel),
                );
            let mut own: Vec<f64> = self.defaults[first..first + k as usize]
                .iter()
                .map(|w| (*w as f64).abs())
                .collect();
            for c in channels {
                for (j, x) in self.source(scene, c).reach().into_iter().enumerate() {
                    own[j] = own[j].max(x);
                }
            }
            // Each additive layer then adds up to |w|·(|v| + |v_ref|).
            for x in self.mixed[i].iter() {
                let (Some((rc, _)), Some(layers)) = (x.reference, &self.layers) else {
                    continue;
                };
                let weight = &layers.layers[x.layer as usize].0;
                let w = weight.from.abs().max(weight.to.abs()) * (x.factor as f64).abs();
                let v = self.source(scene, x.channel).reach();
                let rv = if rc == STATIC {
                    self.defaults[first..first + k as usize]
                        .iter()
                        .map(|w| (*w as f64).abs())
                        .collect()
                } else {
                    self.source(scene, rc).reach()
                };
                for j in 0..k as usize {
                    own[j] += w * (v[j] + rv[j]);
                }
            }
            for (r, o) in r.iter_mut().zip(own) {
                *r = r.max(o);
            }
        }
        reach
    }
}

/// Per layer of `mix`, its factor at each scene node: 0 outside its mask's
/// subtree, its joint weights' (the last whose subtree holds the node), 1
/// elsewhere.
fn layer_factors(scene: &Scene, mix: &super::mix::Mix) -> Vec<Vec<f32>> {
    mix.layers
        .iter()
        .map(|l| {
            let mut f = vec![1.0f32; scene.nodes.len()];
            for &(node, w) in &l.spec.joint_weights {
                let inside = super::mix::subtree(scene, node);
                for (x, i) in f.iter_mut().zip(inside) {
                    if i {
                        *x = w;
                    }
                }
            }
            if let Some(root) = l.spec.mask {
                let inside = super::mix::subtree(scene, root);
                for (x, i) in f.iter_mut().zip(inside) {
                    if !i {
                        *x = 0.0;
                    }
                }
            }
            f
        })
        .collect()
}

/// Weights `3j .. 3j + 3` of `v`, zero past its end.
fn chunk<T: Copy + Default>(v: &[T], j: usize) -> [T; 3] {
    std::array::from_fn(|c| v.get(3 * j + c).copied().unwrap_or_default())
}

/// `k` blended weights, three at a time (`blend` writes chunk `j`).
fn blend_chunks<T: Copy + Default>(k: usize, mut blend: impl FnMut(usize, &mut [T; 3])) -> Vec<T> {
    let mut out = Vec::with_capacity(k + 2);
    for j in 0..k.div_ceil(3) {
        let mut c = [T::default(); 3];
        blend(j, &mut c);
        out.extend_from_slice(&c);
    }
    out.truncate(k);
    out
}

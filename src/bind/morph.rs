//! Morph-target weights bound to a flattened scene. Every slot whose node
//! draws a mesh with morph targets gets its weights at any time: the
//! `weights` channel of the clip its placement plays, else the node's own
//! `weights`, else the mesh's (glTF 2.0 §3.7.2.2). In f64 (the truth), in f32
//! from the packed keys as `shaders/morph.wgsl` samples them, with a bound
//! on the f32 weights' error; packed for the GPU.

use bytemuck::{Pod, Zeroable};

use super::Binding;
use crate::{
    anim::weights::{WeightChannel, sample_packed},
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
}

impl Morphs {
    /// The morphed slots of `flat` and the weight channels their
    /// placements' clips hold. Weight channels whose clocks change per
    /// frame (blended layers, locomotion, travel) are refused: they would
    /// need the blend's weights too.
    pub fn new(
        scene: &Scene,
        flat: &Flat,
        binding: Option<&Binding>,
    ) -> Result<Morphs, SceneError> {
        let mut m = Morphs::default();
        let mut packed: std::collections::HashMap<(u32, u32), u32> = Default::default();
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
            let clip = binding.map(|b| b.clip_of(src.placement) as u32);
            let found = clip.and_then(|c| {
                let clip = &scene.clips[c as usize];
                clip.weights
                    .iter()
                    .position(|w| w.node == src.node)
                    .map(|i| (c, i as u32, &clip.weights[i]))
            });
            let channel = match found {
                None => STATIC,
                Some((c, i, w)) => {
                    if binding.is_some_and(Binding::clocks_vary) {
                        return Err(SceneError::Node {
                            file: scene.file.clone(),
                            node: scene.label(src.node),
                            problem: "its morph weights are animated, which blended layers, crossfades, locomotion and travel do not support yet; play one clip".into(),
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
                    *packed.entry((c, i)).or_insert_with(|| m.pack(c, i, w))
                }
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
        }
        if let Some(b) = binding {
            m.clocks = b.placements.clone();
        }
        Ok(m)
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
            if m.channel != STATIC {
                for (j, x) in self
                    .source(scene, m.channel)
                    .reach()
                    .into_iter()
                    .enumerate()
                {
                    r[j] = r[j].max(x);
                }
            }
        }
        reach
    }
}

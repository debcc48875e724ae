//! Binding blended layers ([`Binding::mixed`]'s work, step by step): each
//! layer's clip bound and masked, the joint-weight factors, the union of the
//! animated slots, the weight groups, the rest and reference poses.

use std::{collections::HashMap, sync::Arc};

use glam::{DQuat, DVec3};

use super::{
    super::{AnimSlot, Binding, GpuTrs, KeySummary, Keys, control::Control},
    LayerSpec, MAX_LAYERS, Mix, MixLayer, MixSpec, gpu_trs, subtree, trs_of,
};
use crate::{
    anim::{Wrap, sample},
    flat::Flat,
    scene::{Scene, SceneError},
};

/// Weight groups: their factors, each one's controlled placement
/// (`u32::MAX`: none), and each union entry's group.
type Groups = (Vec<[f32; MAX_LAYERS]>, Vec<u32>, Vec<u32>);

/// Rest poses (f32, f64) and the additive layers' reference poses (f32,
/// f64).
type Poses = (
    Vec<GpuTrs>,
    Vec<(DVec3, DQuat, DVec3)>,
    Vec<GpuTrs>,
    Vec<(DVec3, DQuat, DVec3)>,
);

impl Binding {
    /// [`Binding::mixed`] of plain layers, their placements' clip times and
    /// weight factors given by `control` frame by frame where it is set.
    pub(super) fn mixed_with(
        scene: &Scene,
        flat: &Flat,
        spec: &MixSpec,
        wrap: Option<Wrap>,
        keys: Keys,
        control: Option<&Arc<Control>>,
    ) -> Result<(Binding, Vec<String>), SceneError> {
        let bad = |problem: String| SceneError::Scene {
            file: scene.file.clone(),
            problem,
        };
        if spec.layers.is_empty() || spec.layers.len() > MAX_LAYERS {
            return Err(bad(format!(
                "{} animation layers; 1 to {MAX_LAYERS} can be blended",
                spec.layers.len()
            )));
        }
        let (bound, warnings) = bind_layers(scene, flat, &spec.layers, wrap, keys)?;
        let factors = joint_factors(scene, &spec.layers)?;
        let (mut union, masks, layers) = union_of(bound, &spec.layers);
        let (groups, group_placement, group_of) = weight_groups(
            scene,
            flat,
            &spec.layers,
            &union,
            &factors,
            control.is_some(),
        )?;
        let (rest, rest64, refs, refs64) = poses(scene, flat, &spec.layers, &mut union)?;
        let first = &layers[0].binding;
        let mut summary = KeySummary {
            keys: first.keys.keys,
            ..Default::default()
        };
        let mut clips = Vec::new();
        for l in &layers {
            let k = &l.binding.keys;
            summary.channels += k.channels;
            summary.compressed += k.compressed;
            summary.key_count += k.key_count;
            summary.bytes += k.bytes;
            summary.full_bytes += k.full_bytes;
            summary.rotation_error = summary.rotation_error.max(k.rotation_error);
            summary.translation_error = summary.translation_error.max(k.translation_error);
            if !clips.contains(&l.spec.clip) {
                clips.push(l.spec.clip);
            }
        }
        let binding = Binding {
            clip: first.clip,
            duration: first.duration,
            wrap: first.wrap,
            clips,
            slots: union,
            channels: Vec::new(),
            times: Vec::new(),
            values: Vec::new(),
            key_error: Vec::new(),
            keys: summary,
            rest,
            rest64,
            sources: Vec::new(),
            placements: first.placements.clone(),
            placement_clip: first.placement_clip.clone(),
            batches: super::super::batch::Batches::new(&[], &[]),
            travel: None,
            root_motion: None,
            foot_lock: None,
            maps: None,
            mix: Some(Box::new(Mix {
                mode: spec.mode,
                layers,
                masks,
                refs,
                refs64,
                groups,
                group_of,
                group_placement,
                control: control.cloned(),
            })),
        };
        Ok((binding, warnings))
    }
}

fn bad(scene: &Scene, problem: String) -> SceneError {
    SceneError::Scene {
        file: scene.file.clone(),
        problem,
    }
}

/// Each layer's clip bound for every placement (a masked layer keeping only
/// its subtree's records), and the binding's warnings.
fn bind_layers(
    scene: &Scene,
    flat: &Flat,
    specs: &[LayerSpec],
    wrap: Option<Wrap>,
    keys: Keys,
) -> Result<(Vec<Binding>, Vec<String>), SceneError> {
    let mut warnings = Vec::new();
    let mut bound: Vec<Binding> = Vec::with_capacity(specs.len());
    for l in specs {
        if l.clip >= scene.clips.len() {
            return Err(bad(
                scene,
                format!(
                    "layer clip {} is out of range: the scene has {} clips",
                    l.clip,
                    scene.clips.len()
                ),
            ));
        }
        let (b, w) = Binding::bind(
            scene,
            flat,
            l.clip,
            wrap,
            keys,
            true,
            l.placement_maps.as_deref(),
        )?;
        warnings.extend(w);
        bound.push(b);
    }
    for (b, l) in bound.iter_mut().zip(specs) {
        if let Some(root) = l.mask {
            if root as usize >= scene.nodes.len() {
                return Err(bad(scene, format!("mask node {root} is out of range")));
            }
            let inside = subtree(scene, root);
            b.slots
                .retain(|a| inside[flat.source[a.slot as usize].node as usize]);
        }
    }
    Ok((bound, warnings))
}

/// Per layer, its joint-weight factor per scene node (`None`: all 1).
fn joint_factors(scene: &Scene, specs: &[LayerSpec]) -> Result<Vec<Option<Vec<f32>>>, SceneError> {
    let mut factors = Vec::with_capacity(specs.len());
    for l in specs {
        if l.joint_weights.is_empty() {
            factors.push(None);
            continue;
        }
        let mut f = vec![1.0f32; scene.nodes.len()];
        for &(root, w) in &l.joint_weights {
            if root as usize >= scene.nodes.len() {
                return Err(bad(
                    scene,
                    format!("joint-weight node {root} is out of range"),
                ));
            }
            if !(w.is_finite() && w >= 0.0) {
                return Err(bad(
                    scene,
                    format!("joint weight {w} of node {root} is not a finite number of at least 0"),
                ));
            }
            for (n, inside) in subtree(scene, root).into_iter().enumerate() {
                if inside {
                    f[n] = w;
                }
            }
        }
        factors.push(Some(f));
    }
    Ok(factors)
}

/// The union of the layers' animated slots in slot order, each entry's
/// bits `8·path + layer` where that layer animates that path, and the
/// layers with their records pointed at the union.
fn union_of(bound: Vec<Binding>, specs: &[LayerSpec]) -> (Vec<AnimSlot>, Vec<u32>, Vec<MixLayer>) {
    let mut union: Vec<AnimSlot> = bound.iter().flat_map(|b| b.slots.iter().copied()).collect();
    union.sort_by_key(|a| a.slot);
    union.dedup_by_key(|a| a.slot);
    let index_of = |slot: u32| union.partition_point(|a| a.slot < slot) as u32;
    let mut masks = vec![0u32; union.len()];
    let mut layers = Vec::with_capacity(bound.len());
    for (l, (mut b, s)) in bound.into_iter().zip(specs).enumerate() {
        let mut record_of = vec![u32::MAX; union.len()];
        for (r, a) in b.slots.iter_mut().enumerate() {
            let u = index_of(a.slot);
            record_of[u as usize] = r as u32;
            for (p, _) in a.paths() {
                masks[u as usize] |= 1 << (8 * p + l);
            }
            a.slot = u;
        }
        // Its records changed (masked, and indexed by union entry): the
        // batched sampler's order follows them.
        b.batches = super::super::batch::Batches::new(&b.slots, &b.channels);
        layers.push(MixLayer {
            spec: s.clone(),
            binding: b,
            record_of,
        });
    }
    (union, masks, layers)
}

/// Each union entry's group of weight factors, joint times placement
/// (`controlled`: one group per placement, its factors changing frame by
/// frame).
fn weight_groups(
    scene: &Scene,
    flat: &Flat,
    specs: &[LayerSpec],
    union: &[AnimSlot],
    factors: &[Option<Vec<f32>>],
    controlled: bool,
) -> Result<Groups, SceneError> {
    let placements = flat.placement_time.len();
    for l in specs {
        if let Some(w) = &l.placement_weights
            && (w.len() != placements || w.iter().any(|w| !(w.is_finite() && *w >= 0.0)))
        {
            return Err(bad(
                scene,
                format!(
                    "a layer's placement weights are not {placements} finite numbers of at least 0"
                ),
            ));
        }
        if let Some(m) = &l.placement_maps
            && m.len() != placements
        {
            return Err(bad(
                scene,
                format!(
                    "a layer has {} placement clocks for {placements} placements",
                    m.len()
                ),
            ));
        }
    }
    let mut groups = vec![[1.0f32; MAX_LAYERS]];
    let mut group_placement = vec![u32::MAX];
    let mut index = HashMap::new();
    index.insert((u32::MAX, [1.0f32.to_bits(); MAX_LAYERS]), 0u32);
    let group_of = union
        .iter()
        .map(|a| {
            let src = flat.source[a.slot as usize];
            let mut g = [1.0f32; MAX_LAYERS];
            for (l, f) in factors.iter().enumerate() {
                if let Some(f) = f {
                    g[l] = f[src.node as usize];
                }
                if let Some(w) = &specs[l].placement_weights {
                    g[l] *= w[src.placement as usize];
                }
            }
            let p = if controlled { src.placement } else { u32::MAX };
            *index.entry((p, g.map(f32::to_bits))).or_insert_with(|| {
                groups.push(g);
                group_placement.push(p);
                (groups.len() - 1) as u32
            })
        })
        .collect();
    Ok((groups, group_placement, group_of))
}

/// The union's rest poses, one per node (each entry given its index), and
/// the additive layers' reference poses: the reference clip at its time,
/// the rest pose where it does not animate a path.
fn poses(
    scene: &Scene,
    flat: &Flat,
    specs: &[LayerSpec],
    union: &mut [AnimSlot],
) -> Result<Poses, SceneError> {
    let mut rest_index = HashMap::new();
    let (mut rest, mut rest64) = (Vec::new(), Vec::new());
    for a in union.iter_mut() {
        let node = flat.source[a.slot as usize].node;
        a.rest = *rest_index.entry(node).or_insert_with(|| {
            let (t, q, s) = trs_of(scene, node);
            rest.push(gpu_trs(t, q, s));
            rest64.push((t, q, s));
            (rest.len() - 1) as u32
        });
        a.channels = 0;
    }
    let (mut refs, mut refs64) = (Vec::new(), Vec::new());
    for (clip, time) in specs.iter().filter_map(|l| l.additive) {
        let Some(c) = scene.clips.get(clip) else {
            return Err(bad(
                scene,
                format!(
                    "additive reference clip {clip} is out of range: the scene has {} clips",
                    scene.clips.len()
                ),
            ));
        };
        for a in union.iter() {
            let node = flat.source[a.slot as usize].node;
            let (mut t, mut q, mut s) = rest64[a.rest as usize];
            for ch in c.channels.iter().filter(|ch| ch.node == node) {
                let v = sample::sample_f64(ch, time);
                match ch.path.index() {
                    0 => t = v.truncate(),
                    1 => q = DQuat::from_vec4(v).normalize(),
                    _ => s = v.truncate(),
                }
            }
            refs.push(gpu_trs(t, q, s));
            refs64.push((t, q, s));
        }
    }
    Ok((rest, rest64, refs, refs64))
}

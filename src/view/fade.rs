//! The window's crossfades: the Clips panel's `fade` buttons (the whole
//! crowd) and `sel` buttons (the selected placement alone).

use super::{App, panels};
use crate::{
    anim::blend::{BlendMode, Clock, MAX_LAYERS},
    bind::mix::{LayerSpec, MixSpec, PlacementFade, placement_fades},
    gpu::GpuError,
};

/// The crossfades given to single placements, latest per placement, and
/// the clip each placement played before the first.
#[derive(Debug, Clone, Default)]
pub(super) struct SelectionFades {
    base: Vec<usize>,
    fades: Vec<PlacementFade>,
}

impl App {
    /// Crossfades from what plays now to clip `to` over
    /// [`panels::FADE_SECONDS`] from the shown time: from the one clip, or
    /// from the heaviest normal layer of a blend, which keeps its clock.
    /// `sync` matches strides (from one clip on the global clock only).
    pub(super) fn crossfade(&mut self, to: usize, sync: bool) -> Result<(), GpuError> {
        let clips = &self.scene.clips;
        if to >= clips.len() {
            return Ok(());
        }
        let now = self.time;
        let (from, mode) = match &self.options.mix {
            None => match self.clip {
                Some(c) => (LayerSpec::clip(c), BlendMode::Slerp),
                None => return self.choose_clip(to),
            },
            Some(m) => {
                let heaviest = m
                    .layers
                    .iter()
                    .filter(|l| l.additive.is_none())
                    .max_by(|a, b| a.weight.at(now).total_cmp(&b.weight.at(now)));
                match heaviest {
                    Some(l) => (l.clone(), m.mode),
                    None => return self.choose_clip(to),
                }
            }
        };
        let global = from.clock == Clock::From(0.0);
        let sync = sync && global && self.options.mix.is_none();
        let [mut a, b] = LayerSpec::crossfade(
            (from.clip, clips[from.clip].duration),
            (to, clips[to].duration),
            now,
            panels::FADE_SECONDS,
            sync,
        );
        if !sync {
            a.clock = from.clock;
        }
        a.mask = from.mask;
        a.joint_weights = from.joint_weights.clone();
        let name = |c: usize| clips[c].name.clone().unwrap_or_else(|| format!("{c}"));
        println!(
            "crossfade: {} → {} over {} s from t = {now:.3} s{}",
            name(from.clip),
            name(to),
            panels::FADE_SECONDS,
            if sync { ", strides matched" } else { "" }
        );
        self.clip = Some(from.clip);
        self.options.mix = Some(MixSpec {
            layers: vec![a, b],
            mode,
            locomotion: false,
        });
        self.restage()
    }
}

impl App {
    /// Crossfades the selected placement alone from what it plays to clip
    /// `to` over [`panels::FADE_SECONDS`] from the shown time; the others
    /// play on. Refused (with a line saying why) under a blend of another
    /// kind, during the placement's own fade, or past [`MAX_LAYERS`].
    pub(super) fn fade_selection(&mut self, to: usize) -> Result<(), GpuError> {
        let Some(slot) = self.selected.as_ref().map(|s| s.slot) else {
            return Ok(());
        };
        let placements = self.flat.placement_time.len();
        let placement = self.flat.source[slot].placement;
        if to >= self.scene.clips.len() || placement as usize >= placements {
            return Ok(());
        }
        let now = self.time;
        let mut next = self.fades.clone();
        if next.fades.is_empty() {
            if self.options.mix.is_some() {
                println!(
                    "fade: the selection alone fades only from one clip a placement; choose a clip first"
                );
                return Ok(());
            }
            let Some(b) = self.running.as_ref().and_then(|r| r.binding.as_ref()) else {
                return Ok(());
            };
            next.base = (0..placements as u32).map(|p| b.clip_of(p)).collect();
        }
        let previous = next.fades.iter().position(|f| f.placement == placement);
        let (from, from_start) = match previous.map(|i| next.fades.remove(i)) {
            Some(f) if now < f.start + panels::FADE_SECONDS => {
                println!("fade: placement {placement} is still fading; try again once it ends");
                return Ok(());
            }
            Some(f) => (f.to, f.start),
            None => (next.base[placement as usize], 0.0),
        };
        if from == to {
            println!("fade: placement {placement} plays that clip already");
            return Ok(());
        }
        next.fades.push(PlacementFade {
            placement,
            from,
            from_start,
            to,
            start: now,
        });
        let layers = placement_fades(&next.base, &next.fades, panels::FADE_SECONDS, now);
        if layers.len() > MAX_LAYERS {
            println!(
                "fade: that needs {} layers; a blend holds {MAX_LAYERS} (let a fade end, or choose a clip for all)",
                layers.len()
            );
            return Ok(());
        }
        let name = |c: usize| {
            self.scene.clips[c]
                .name
                .clone()
                .unwrap_or_else(|| format!("{c}"))
        };
        println!(
            "placement {placement}: crossfade {} → {} over {} s from t = {now:.3} s ({} layers)",
            name(from),
            name(to),
            panels::FADE_SECONDS,
            layers.len()
        );
        self.fades = next;
        self.options.mix = Some(MixSpec {
            layers,
            mode: BlendMode::Slerp,
            locomotion: false,
        });
        self.restage()
    }
}

/// The Layers panel's locomotion controls: the crowd's speed factor from
/// the shown time on, or an event for the selected placement; the next
/// frame's controls carry it (no stage rebuild).
pub(super) fn control(app: &mut App, action: panels::Action) {
    let Some(r) = app.running.as_ref() else {
        return;
    };
    let Some(c) = r
        .binding
        .as_ref()
        .and_then(|b| b.travel.as_ref())
        .map(|t| &t.control)
    else {
        return;
    };
    let now = app.time;
    match action {
        panels::Action::CrowdSpeed(k) => {
            c.set_factor(now, k);
            println!("crowd speed: ×{k:.2} from t = {now:.3} s");
        }
        panels::Action::Give(clip) => {
            let Some(slot) = app.selected.as_ref().map(|s| s.slot) else {
                return;
            };
            let placement = app.flat.source[slot].placement;
            let action = match clip {
                Some(c) => crate::scene::Action::Play(c),
                None => crate::scene::Action::Resume,
            };
            let event = crate::scene::Event {
                at: now,
                rings: Vec::new(),
                action,
                fade: panels::FADE_SECONDS,
            };
            if c.give(placement, event) {
                println!("placement {placement}: {action:?} from t = {now:.3} s");
            }
        }
        _ => {}
    }
}

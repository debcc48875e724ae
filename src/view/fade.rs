//! The window's crossfades (the Clips panel's `fade` buttons).

use super::{App, panels};
use crate::gpu::GpuError;

impl App {
    /// Crossfades from what plays now to clip `to` over
    /// [`panels::FADE_SECONDS`] from the shown time: from the one clip, or
    /// from the heaviest normal layer of a blend, which keeps its clock.
    /// `sync` matches strides (from one clip on the global clock only).
    pub(super) fn crossfade(&mut self, to: usize, sync: bool) -> Result<(), GpuError> {
        use crate::bind::mix::{LayerSpec, MixSpec};
        let clips = &self.scene.clips;
        if to >= clips.len() {
            return Ok(());
        }
        let now = self.time;
        let (from, mode) = match &self.options.mix {
            None => match self.clip {
                Some(c) => (LayerSpec::clip(c), crate::anim::blend::BlendMode::Slerp),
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
        let global = from.clock == crate::anim::blend::Clock::From(0.0);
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

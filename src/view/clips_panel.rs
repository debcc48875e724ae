//! The Clips and Layers panels: every clip (play it, or crossfade to it),
//! and the blended layers with their weights, clocks and limits.

use super::panels::{Action, FADE_SECONDS, Model, mono};

pub(super) fn clips(ui: &mut egui::Ui, m: &Model, sync: &mut bool, actions: &mut Vec<Action>) {
    if m.scene.clips.is_empty() {
        ui.label("no animations");
        return;
    }
    for (i, c) in m.scene.clips.iter().enumerate() {
        let interps: Vec<&str> = c.interpolations().iter().map(|i| i.name()).collect();
        let text = format!(
            "{}. {} — {:.2} s — {}",
            i + 1,
            c.name.as_deref().unwrap_or("(unnamed)"),
            c.duration,
            interps.join(", ")
        );
        ui.horizontal(|ui| {
            let fade = ui
                .small_button("fade")
                .on_hover_text(format!("crossfade to this clip over {FADE_SECONDS} s"));
            if fade.clicked() {
                actions.push(Action::Crossfade { to: i, sync: *sync });
            }
            // The selected placement alone (outside locomotion, whose
            // Layers panel gives the selection its own events).
            let alone = m.flat.placements > 1 && !m.mix.is_some_and(|x| x.locomotion);
            if let Some(s) = m.selected.filter(|_| alone) {
                let p = m.flat.source[s.slot].placement;
                let sel = ui.small_button("sel").on_hover_text(format!(
                    "crossfade placement {p} alone to this clip over {FADE_SECONDS} s"
                ));
                if sel.clicked() {
                    actions.push(Action::FadeSelection(i));
                }
            }
            if ui.selectable_label(m.clip == Some(i), text).clicked()
                && (m.clip != Some(i) || m.mix.is_some())
            {
                actions.push(Action::Clip(i));
            }
        });
    }
    ui.checkbox(sync, "fades match strides (sync)");
}

/// The blended layers: clip, weight and clock time now, mask and joint
/// weights; for locomotion, the crowd's speed and the selection's layers.
pub(super) fn layers(ui: &mut egui::Ui, m: &Model, actions: &mut Vec<Action>) {
    use crate::anim::blend::Clock;
    let Some(mix) = m.mix else {
        ui.label("one clip per placement");
        return;
    };
    ui.label(format!("blend mode: {:?}", mix.mode).to_lowercase());
    if mix.locomotion {
        locomotion(ui, m, actions);
        return;
    }
    let node = |n: u32| {
        m.scene.nodes[n as usize]
            .name
            .clone()
            .unwrap_or_else(|| format!("node {n}"))
    };
    egui::Grid::new("layers").num_columns(4).show(ui, |ui| {
        ui.strong("layer");
        ui.strong(if m.selected.is_some() {
            "weight (selection)"
        } else {
            "weight"
        });
        ui.strong("clock");
        ui.strong("limits");
        ui.end_row();
        for (i, l) in mix.layers.iter().enumerate() {
            let clip = &m.scene.clips[l.clip];
            let kind = match l.additive {
                Some((r, at)) => format!(
                    " + (ref {} @ {at:.2})",
                    m.scene.clips[r].name.as_deref().unwrap_or("?")
                ),
                None => String::new(),
            };
            mono(
                ui,
                format!("{i}. {}{kind}", clip.name.as_deref().unwrap_or("(unnamed)")),
            );
            // The selection's weight where the layer weighs placements apart.
            let factor = match (&l.placement_weights, m.selected) {
                (Some(w), Some(sel)) => w[m.flat.source[sel.slot].placement as usize] as f64,
                _ => 1.0,
            };
            mono(ui, format!("{:.3}", l.weight.at(m.time) * factor));
            let sync = if matches!(l.clock, Clock::Sync { .. }) {
                " sync"
            } else {
                ""
            };
            mono(ui, format!("{:.3} s{sync}", l.clock.at(m.time)));
            let mut limits: Vec<String> = l
                .mask
                .map(|n| format!("mask {}", node(n)))
                .into_iter()
                .collect();
            limits.extend(
                l.joint_weights
                    .iter()
                    .map(|&(n, w)| format!("{}×{w}", node(n))),
            );
            if let Some(w) = &l.placement_weights {
                let on: Vec<usize> = (0..w.len()).filter(|&p| w[p] > 0.0).collect();
                limits.push(match on.as_slice() {
                    [p] => format!("placement {p}"),
                    _ => format!("{} placements", on.len()),
                });
            }
            mono(
                ui,
                if limits.is_empty() {
                    "—".into()
                } else {
                    limits.join(", ")
                },
            );
            ui.end_row();
        }
    });
}

/// A locomotion crowd: its speed factor (live: the controls integrate it
/// from now on), and the selected placement's layers with buttons that
/// stop it to a clip or walk it on.
fn locomotion(ui: &mut egui::Ui, m: &Model, actions: &mut Vec<Action>) {
    ui.label("locomotion: each ring walks at its own speed, blending its grid's clips by it (`orrery info` lists the gaits)");
    let Some(c) = m.control else {
        return;
    };
    let now = c.factor(m.time);
    let mut k = now;
    ui.add(egui::Slider::new(&mut k, 0.0..=2.0).text("crowd speed ×"));
    if k != now {
        actions.push(Action::CrowdSpeed(k));
    }
    // The frame drawn last (the panel computes none of its own).
    let lock = m.foot_lock.map(|fl| (fl, fl.latest()));
    let mut on = lock.is_some();
    let held = match &lock {
        Some((fl, Some(f))) => format!(": {} of {} feet held", f.locked(), fl.feet.len()),
        _ => String::new(),
    };
    ui.checkbox(&mut on, format!("lock planted feet (foot IK){held}"))
        .on_hover_text(
            "off: the clips' own feet slide (--no-foot-lock); the lock costs CPU time each frame",
        );
    if on != lock.is_some() {
        actions.push(Action::FootLock(on));
    }
    let Some(sel) = m.selected else {
        ui.label("select a fox to see its layers");
        return;
    };
    let placement = m.flat.source[sel.slot].placement as usize;
    if !c.cells.iter().any(|x| x.placement as usize == placement) {
        ui.label("the selection is not in the locomotion grid");
        return;
    }
    let f = c.frame(m.time as f32);
    let name = |clip: usize| m.scene.clips[clip].name.clone().unwrap_or_default();
    let clips: Vec<usize> = c
        .gaits
        .iter()
        .map(|g| g.clip)
        .chain(c.event_clips.iter().map(|&e| e as usize))
        .collect();
    egui::Grid::new("placement layers")
        .num_columns(3)
        .show(ui, |ui| {
            ui.strong("layer");
            ui.strong("weight");
            ui.strong("clip time");
            ui.end_row();
            for (l, &clip) in clips.iter().enumerate() {
                let kind = if l < c.gaits.len() { "gait" } else { "event" };
                mono(ui, format!("{l}. {} ({kind})", name(clip)));
                mono(ui, format!("{:.3}", f.weight[l * c.placements + placement]));
                mono(ui, format!("{:.3} s", f.tau[l * c.placements + placement]));
                ui.end_row();
            }
        });
    if let Some((fl, Some(f))) = &lock {
        let feet: Vec<String> = (fl.feet.iter().zip(&f.weights))
            .filter(|(x, _)| x.placement as usize == placement)
            .map(|(x, w)| {
                let node = m.flat.source[x.end as usize].node as usize;
                let name = m.scene.nodes[node].name.as_deref().unwrap_or("foot");
                format!("{name} {w:.2}")
            })
            .collect();
        mono(ui, format!("held: {}", feet.join(", ")));
    }
    ui.horizontal(|ui| {
        for &e in &c.event_clips {
            if ui
                .button(format!("stop: {}", name(e as usize)))
                .on_hover_text(format!("fade the selection to it over {FADE_SECONDS} s"))
                .clicked()
            {
                actions.push(Action::Give(Some(e)));
            }
        }
        if ui.button("walk on").clicked() {
            actions.push(Action::Give(None));
        }
    });
}

//! The window's panels for one frame (`run_ui`) and what their actions do
//! (`apply`).

use std::time::Instant;

use super::{
    App, Overlay, fade,
    panels::{Action, Model},
};
use crate::{anim::Wrap, gpu::GpuError};

impl App {
    /// Builds this frame's panels from the window's state and applies what
    /// they ask for; their draws are recorded with the frame.
    pub(super) fn run_ui(&mut self) -> Result<(), GpuError> {
        let Some(r) = self.running.as_mut() else {
            return Ok(());
        };
        let (Some(presenter), Some(stage)) = (r.presenter.as_ref(), r.stage.as_ref()) else {
            return Ok(());
        };
        if r.overlay.is_none() {
            let gpu = crate::gpu::overlay::OverlayRenderer::new(&r.ctx, presenter.format)?;
            r.overlay = Some(Overlay::new(&r.window, gpu));
        }
        let clip = self.clip.and_then(|c| self.scene.clips.get(c));
        let model = Model {
            scene: &self.scene,
            flat: &self.flat,
            clip: self.clip,
            time: self.time,
            paused: self.paused,
            speed: self.speed,
            wrap: self
                .options
                .wrap
                .unwrap_or(clip.map_or(Wrap::Loop, |c| c.wrap)),
            trackball: r.trackball.mode,
            samples: presenter.samples,
            sample_choices: [1, 2, 4, 8]
                .into_iter()
                .filter(|&n| r.ctx.info.samples(n) == n)
                .collect(),
            impostors_below: self.options.impostors_below,
            skinning: self.options.skinning,
            skin_drawn: self.options.skin_drawn,
            shading: self.options.shading,
            heat: self.heat.is_some(),
            times: self.last_times,
            drawn: presenter.last_drawn,
            instances: stage.renderer.instance_count,
            selected: self.selected.as_ref(),
            camera: r.follow.map(|f| f.0),
            load_error: self.load_error.as_deref(),
            mix: self.options.mix.as_ref(),
            control: r
                .binding
                .as_ref()
                .and_then(|b| b.travel.as_ref())
                .map(|t| &*t.control),
            foot_lock: r.binding.as_ref().and_then(|b| b.foot_lock.as_deref()),
            ui_cpu_ms: self.ui_cpu.0 / self.ui_cpu.1.max(1) as f64,
        };
        let clock = Instant::now();
        let mut actions = Vec::new();
        let panels = &mut self.panels;
        let overlay = r.overlay.as_mut().expect("made above");
        let (show, skeleton) = (self.ui, self.skeleton.as_ref());
        overlay.run(&r.ctx, &r.window, |ui| {
            super::skeleton::paint(skeleton, ui.ctx(), model.selected);
            if show {
                actions = panels.show(ui, &model);
            }
        })?;
        self.ui_cpu.0 += clock.elapsed().as_secs_f64() * 1e3;
        self.ui_cpu.1 += 1;
        for a in actions {
            self.apply(a)?;
        }
        Ok(())
    }

    /// Does what a panel asked; prints what changed, as the keys do.
    pub(super) fn apply(&mut self, action: Action) -> Result<(), GpuError> {
        match action {
            Action::Seek { t, done } => {
                self.time = t;
                if done {
                    println!("timeline: t = {t:.3} s");
                }
            }
            Action::Pause(p) => self.paused = p,
            Action::Speed(s) => self.speed = s,
            Action::Wrap(w) => {
                self.options.wrap = Some(w);
                println!("wrap: {w:?}");
                self.restage()?;
            }
            Action::Clip(n) => self.choose_clip(n)?,
            Action::Crossfade { to, sync } => {
                self.fades = Default::default();
                self.crossfade(to, sync)?
            }
            Action::FadeSelection(to) => self.fade_selection(to)?,
            Action::Trackball(mode) => {
                if let Some(r) = self.running.as_mut() {
                    r.trackball.mode = mode;
                    println!("trackball: {mode:?}");
                }
            }
            Action::Samples(n) => {
                if let Some(r) = self.running.as_mut()
                    && let Some(p) = r.presenter.as_mut()
                {
                    p.samples = n;
                    let size = r.window.inner_size();
                    p.resize(&r.ctx, size.width, size.height)?;
                }
                println!("drawing with {n}× MSAA");
                self.restage()?;
            }
            Action::Impostors(px) => self.options.impostors_below = px,
            Action::Shading(s) => {
                self.options.shading = s;
                println!("shading: {}", s.name());
            }
            Action::Skinning(k) => {
                self.options.skinning = k;
                println!("skinning: {}", k.name());
                self.restage()?;
            }
            Action::Heat(on) => self.set_heat(on)?,
            Action::Camera(c) => self.use_camera(c)?,
            Action::Scene(i) => {
                let file = self.scene.file.clone();
                self.open(&file, Some(i))?;
            }
            Action::Select(slot) => self.select(Some(slot), None)?,
            Action::CrowdSpeed(..) | Action::Give(..) => fade::control(self, action),
            Action::FootLock(on) => {
                self.options.foot_lock = on;
                println!("foot lock: {}", if on { "on" } else { "off" });
                self.restage()?;
            }
        }
        Ok(())
    }
}

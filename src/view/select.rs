//! Selecting in the window: a click picks the placement under the cursor
//! from the world transforms the GPU computed at the shown time (or the
//! hierarchy panel names a node); the selection is highlighted and printed
//! with its transforms and its error against the f64 reference, and `F`
//! frames it. Also the window's other recomputations from the GPU's
//! worlds: the error heat map, and `P`'s screenshot.

use std::{fmt::Write as _, time::Instant};

use glam::{DAffine3, DQuat, DVec2, DVec3};

use super::{
    App, heat_interval,
    panels::{Selected, matrix_rows},
};
use crate::{
    gpu::GpuError,
    math::{
        Affine32,
        rotation::{
            EulerFrame, EulerOrder, quat_to_axis_angle, quat_to_euler, quat_to_rotation_vector,
        },
    },
    pick::{Picker, Ray},
};

fn v3(v: glam::DVec3) -> String {
    format!("({:.6}, {:.6}, {:.6})", v.x, v.y, v.z)
}

/// The selection's report: its local transform in every rotation
/// representation, its world matrix from the GPU and from the f64
/// reference, and its position, angle and scale errors against their
/// tolerance (the same bounds as `validate`, along its chain of ancestors:
/// [`crate::headless::slot_check`]).
fn report(sel: &Selected) -> String {
    let (s, q, t) = sel.local.to_scale_rotation_translation();
    let q: DQuat = q.normalize();
    let (axis, angle) = quat_to_axis_angle(q);
    let euler = quat_to_euler(q, EulerOrder::XYZ, EulerFrame::Intrinsic);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "  local at t = {:.4} s: translation {}, scale {}",
        sel.time,
        v3(t),
        v3(s)
    );
    let _ = writeln!(
        out,
        "    rotation: quaternion [{:.6}, {:.6}, {:.6}, {:.6}] (x, y, z, w); axis {} angle {:.4}°; \
         rotation vector {}; Euler XYZ intrinsic {}°",
        q.x,
        q.y,
        q.z,
        q.w,
        v3(axis),
        angle.to_degrees(),
        v3(quat_to_rotation_vector(q)),
        v3(euler * (180.0 / std::f64::consts::PI)),
    );
    let rows = |m: &DAffine3| matrix_rows(m.matrix3, Some(m.translation), 6).join(" ");
    let _ = writeln!(out, "  world, GPU: {}", rows(&sel.gpu));
    let _ = writeln!(out, "  world, f64: {}", rows(&sel.reference));
    let e = &sel.errors;
    let _ = write!(
        out,
        "  GPU error: position {:.3e} (tolerance {:.3e}), angle {:.3e} rad ({:.3e}), scale {:.3e} ({:.3e}): {:.3} of its tolerance",
        e.position,
        e.position_tol,
        e.rotation,
        e.rotation_tol,
        e.scale,
        e.scale_tol,
        e.ratio()
    );
    out
}

impl App {
    /// Uploads the placements' colours: the selection highlighted, the
    /// others by their error (heat map on, computed for the shown time) or
    /// their own tint.
    pub(super) fn recolor(&mut self) -> Result<(), GpuError> {
        let (scene, flat, time) = (&self.scene, &self.flat, self.time);
        let selected = self.selected.as_ref().map(|s| s.slot);
        let Some(r) = self.running.as_mut() else {
            return Ok(());
        };
        let Some(stage) = r.stage.as_mut() else {
            return Ok(());
        };
        let mut heat_worlds = None;
        let ratios = match self.heat {
            Some(_) => {
                let clock = Instant::now();
                let (worlds, ratios) = crate::headless::gpu_error_ratios(
                    &r.ctx,
                    stage,
                    scene,
                    flat,
                    r.binding.as_ref(),
                    time,
                )?;
                let cost = clock.elapsed().as_secs_f64();
                if self.heat == Some(None) {
                    println!(
                        "error heat map: {:.1} ms to read back the worlds and check them against f64, so during playback it is recomputed every {:.2} s",
                        cost * 1e3,
                        heat_interval(cost)
                    );
                }
                self.heat = Some(Some((time, Instant::now(), cost)));
                heat_worlds = Some(worlds);
                Some(ratios)
            }
            None => None,
        };
        stage.renderer.recolor(&r.ctx, &|s| {
            if Some(s) == selected {
                Some(crate::gpu::draw::HIGHLIGHT_TINT)
            } else {
                ratios.as_ref().map(|r| crate::gpu::draw::heat_tint(r[s]))
            }
        })?;
        // The heat map's worlds serve the selection's report too (with the
        // heat map on, it is refreshed only here: one readback, not two).
        if let (Some(worlds), Some(slot)) = (heat_worlds, self.selected.as_ref().map(|s| s.slot)) {
            self.refresh_with(slot, Some(worlds))?;
        }
        Ok(())
    }

    /// With the heat map on: recomputes it if the shown time changed, at
    /// most [`super::HEAT_PER_SECOND`] times a second and in [`super::HEAT_SHARE`] of
    /// the time.
    pub(super) fn refresh_heat(&mut self) -> Result<(), GpuError> {
        match self.heat {
            Some(Some((t, at, cost)))
                if t != self.time && at.elapsed().as_secs_f64() >= heat_interval(cost) =>
            {
                self.recolor()
            }
            _ => Ok(()),
        }
    }

    /// Picks the placement under window point `at` from the GPU's worlds
    /// at the shown time (recomputed, so they are exactly that time's) and
    /// selects it ([`Self::select`]); empty space clears the selection.
    pub(super) fn select_at(&mut self, at: DVec2) -> Result<(), GpuError> {
        if self.pick_joint(at)? {
            return Ok(());
        }
        if !self.make_picker() {
            return Ok(());
        }
        let Some(r) = self.running.as_mut() else {
            return Ok(());
        };
        let Some(stage) = r.stage.as_mut() else {
            return Ok(());
        };
        let picker = self.picker.as_ref().expect("made above");
        let size = r.window.inner_size();
        let (origin, dir) = r
            .camera
            .ray(at.x, at.y, size.width as f64, size.height as f64);
        let worlds = crate::headless::gpu_worlds_at(&r.ctx, stage, self.time as f32)?;
        // Morphed meshes are picked where their weights at the shown time
        // put them.
        let morphs = crate::bind::morph::Morphs::new(&self.scene, &self.flat, r.binding.as_ref())
            .ok()
            .filter(|m| !m.slots.is_empty());
        let weights = morphs
            .as_ref()
            .map(|m| m.weights_f32(r.binding.as_ref(), self.time as f32));
        let hit = picker.pick(
            &self.scene,
            &worlds,
            &Ray { origin, dir },
            self.options.skinning,
            morphs.as_ref().zip(weights.as_deref()),
        );
        // A skinned mesh's node does not move with it: its joint does.
        self.select(hit.map(|h| h.joint.unwrap_or(h.slot)), Some(worlds))
    }

    /// Selects `slot` (or nothing), highlights it and prints
    /// `selected: PATH (slot N)` and its report: a click's pick, or a node
    /// chosen in the hierarchy panel. `worlds`: the GPU's at the shown time
    /// where the caller has them, else they are recomputed.
    pub(super) fn select(
        &mut self,
        slot: Option<usize>,
        worlds: Option<Vec<Affine32>>,
    ) -> Result<(), GpuError> {
        self.make_picker();
        self.selected = match slot {
            Some(slot) => {
                let Some(s) = self.measure(slot, worlds)? else {
                    return Ok(());
                };
                println!("selected: {} (slot {slot})", s.path);
                println!("{}", report(&s));
                Some(s)
            }
            None => {
                println!("selected: nothing");
                None
            }
        };
        self.recolor()
    }

    /// Slot `slot` at the shown time: its local, its world from the GPU
    /// (`worlds`, or recomputed), the f64 reference's and the errors;
    /// `None` before the GPU stage exists.
    fn measure(
        &mut self,
        slot: usize,
        worlds: Option<Vec<Affine32>>,
    ) -> Result<Option<Selected>, GpuError> {
        let Some(r) = self.running.as_mut() else {
            return Ok(None);
        };
        let Some(stage) = r.stage.as_mut() else {
            return Ok(None);
        };
        let time = self.time as f32;
        let worlds = match worlds {
            Some(w) => w,
            None => crate::headless::gpu_worlds_at(&r.ctx, stage, time)?,
        };
        let world = worlds[slot];
        let (local, reference, errors) = crate::headless::slot_check(
            &self.scene,
            &self.flat,
            r.binding.as_ref(),
            f64::from(time),
            slot,
            &world,
        );
        Ok(Some(Selected {
            slot,
            path: self.flat.path(&self.scene, slot),
            time: f64::from(time),
            local,
            gpu: world.to_daffine(),
            reference,
            errors,
        }))
    }

    /// Keeps the selection's report (the panel's) at the shown time as it
    /// plays or is scrubbed: recomputed when that time changed, at most as
    /// often as the heat map ([`heat_interval`] of its own cost), or with
    /// the heat map's worlds while it is on ([`Self::recolor`]). Printed
    /// only when selected; the count goes into the window's summary.
    pub(super) fn refresh_selection(&mut self) -> Result<(), GpuError> {
        let Some(slot) = self.selected.as_ref().map(|s| s.slot) else {
            return Ok(());
        };
        let (at, .., cost) = self.refreshed;
        if self.heat.is_some() || at.elapsed().as_secs_f64() < heat_interval(cost) {
            return Ok(());
        }
        self.refresh_with(slot, None)
    }

    /// Remeasures the selected `slot` if the shown time moved since its
    /// report, from `worlds` where the caller has them; counted.
    fn refresh_with(&mut self, slot: usize, worlds: Option<Vec<Affine32>>) -> Result<(), GpuError> {
        if self
            .selected
            .as_ref()
            .is_none_or(|s| s.time == f64::from(self.time as f32))
        {
            return Ok(());
        }
        let clock = Instant::now();
        let read_back = worlds.is_none();
        if let Some(s) = self.measure(slot, worlds)? {
            let (_, n, total, cost) = self.refreshed;
            let took = clock.elapsed().as_secs_f64();
            self.selected = Some(s);
            self.refreshed = (
                Instant::now(),
                n + 1,
                total + took,
                if read_back { took } else { cost },
            );
        }
        Ok(())
    }

    /// Builds the picker on first use; false (and says why) where the
    /// scene's meshes cannot be picked.
    fn make_picker(&mut self) -> bool {
        if self.picker.is_none() {
            match Picker::new(&self.scene, &self.flat) {
                Ok(p) => self.picker = Some(p),
                Err(e) => {
                    eprintln!("picking: {e}");
                    return false;
                }
            }
        }
        true
    }

    /// The box around the selection as drawn now, from the GPU's worlds.
    pub(super) fn selection_bounds(&self) -> Option<(DVec3, DVec3)> {
        let (slot, picker, r) = (
            self.selected.as_ref()?.slot,
            self.picker.as_ref()?,
            self.running.as_ref()?,
        );
        let stage = r.stage.as_ref()?;
        r.ctx.wait_idle().ok()?;
        let worlds = stage.propagator.read_worlds(&r.ctx).ok()?;
        picker.bounds(&self.scene, &worlds, slot, self.options.skinning)
    }

    /// Renders what the window shows (camera, time, size, drawing options)
    /// offscreen and writes it as a PNG, atomically, to the first free
    /// `orrery-screenshot-N.png` of the working directory.
    pub(super) fn screenshot(&mut self) {
        let Some(r) = self.running.as_ref() else {
            return;
        };
        let size = r.window.inner_size();
        let (w, h) = (size.width.max(1), size.height.max(1));
        let shot = crate::headless::Shot {
            camera: &r.camera,
            bounds: r.bounds,
            size: (w, h),
            time: self.time,
            samples: r.presenter.as_ref().map_or(1, |p| p.samples),
            impostors_below: self.options.impostors_below,
            lod_error: self.options.lod_error,
            skinning: self.options.skinning,
            shading: self.options.shading,
            skin_drawn: self.options.skin_drawn,
            color_by_error: self.heat.is_some(),
            // The window's camera as shown (a scene camera's pose included).
            follow: None,
        };
        let path = (1..)
            .map(|n| std::path::PathBuf::from(format!("orrery-screenshot-{n}.png")))
            .find(|p| !p.exists())
            .expect("a free name");
        let written = r
            .ctx
            .wait_idle()
            .map_err(crate::headless::RenderError::from)
            .and_then(|()| {
                crate::headless::render_pixels(
                    &r.ctx,
                    &self.scene,
                    &self.flat,
                    r.binding.as_ref(),
                    &shot,
                )
            })
            .and_then(|(mut pixels, _)| {
                if self.heat.is_some() {
                    crate::headless::heat_legend(&mut pixels, w, h);
                }
                crate::headless::write_png_atomically(&path, w, h, &pixels)
            });
        match written {
            Ok(()) => println!("screenshot: {} ({w}×{h})", path.display()),
            Err(e) => eprintln!("screenshot failed: {e}"),
        }
    }
}

//! The skeleton overlay (`K`, as three.js's `SkeletonHelper` and the glTF
//! Sample Viewer's skeleton view): every skinned placement's joints, each
//! a dot with a bone to its parent joint, from the GPU's worlds at the
//! shown time; a click within a few pixels of a joint selects it.

use std::collections::HashSet;

use glam::{DMat4, DVec2, DVec4};

use super::{App, panels};
use crate::{flat::Flat, gpu::GpuError, scene::Scene};

/// A click selects a joint this near its dot (window pixels).
const PICK_PIXELS: f64 = 6.0;

/// More joints than this are not drawn (a warning says so).
const MAX_JOINTS: usize = 100_000;

pub(super) struct Skeleton {
    /// Each joint's slot and its parent joint's (if the parent is a joint
    /// of the same skeleton).
    bones: Vec<(usize, Option<usize>)>,
    /// Each joint's window pixel at the last refresh (`None`: behind the eye).
    pixels: Vec<Option<DVec2>>,
    /// The GPU's worlds, and the shown time they were read at (`None`
    /// after a rebuild): a still view reprojects them without a readback.
    worlds: Vec<crate::math::Affine32>,
    pub worlds_at: Option<f64>,
}

impl Skeleton {
    /// The joints of every skin the scene draws (the one-joint skins that
    /// place rigid morphed nodes are not skeletons).
    pub fn of(scene: &Scene, flat: &Flat) -> Skeleton {
        let mut joints: HashSet<usize> = HashSet::new();
        if let Ok(drawn) = crate::skin::drawn_primitives(scene, flat) {
            for d in drawn {
                let Some((skin, slots)) = d.skin else {
                    continue;
                };
                let own = scene.skins[skin as usize].joints == [d.node];
                if !own {
                    joints.extend(slots);
                }
            }
        }
        let mut slots: Vec<usize> = joints.iter().copied().collect();
        slots.sort_unstable();
        if slots.len() > MAX_JOINTS {
            eprintln!(
                "skeleton: {} joints, the first {MAX_JOINTS} drawn",
                slots.len()
            );
            slots.truncate(MAX_JOINTS);
        }
        let bones = slots
            .iter()
            .map(|&s| {
                let p = flat.parent[s] as usize;
                (s, joints.contains(&p).then_some(p))
            })
            .collect::<Vec<_>>();
        Skeleton {
            pixels: vec![None; bones.len()],
            bones,
            worlds: Vec::new(),
            worlds_at: None,
        }
    }

    pub fn joints(&self) -> usize {
        self.bones.len()
    }

    /// Projects every joint through `view_proj` into a `width × height`
    /// window, from the worlds last read.
    pub fn project(&mut self, view_proj: DMat4, (width, height): (f64, f64)) {
        for (px, &(slot, _)) in self.pixels.iter_mut().zip(&self.bones) {
            let t = self.worlds[slot].to_daffine().translation;
            let c = view_proj * DVec4::new(t.x, t.y, t.z, 1.0);
            *px = (c.w > 1e-9).then(|| {
                DVec2::new(
                    (c.x / c.w + 1.0) * 0.5 * width,
                    (1.0 - c.y / c.w) * 0.5 * height,
                )
            });
        }
    }

    /// The joint (its slot) whose dot is nearest window pixel `p`, within
    /// [`PICK_PIXELS`].
    pub fn nearest(&self, p: DVec2) -> Option<usize> {
        self.pixels
            .iter()
            .zip(&self.bones)
            .filter_map(|(px, &(slot, _))| px.map(|q| (q.distance(p), slot)))
            .filter(|&(d, _)| d <= PICK_PIXELS)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, slot)| slot)
    }

    /// Paints the bones and joints behind the panels; `selected` in amber.
    pub fn paint(&self, ctx: &egui::Context, points_per_pixel: f32, selected: Option<usize>) {
        let painter = ctx.layer_painter(egui::LayerId::background());
        let at =
            |p: DVec2| egui::pos2(p.x as f32 * points_per_pixel, p.y as f32 * points_per_pixel);
        let index: std::collections::HashMap<usize, usize> = self
            .bones
            .iter()
            .enumerate()
            .map(|(i, &(s, _))| (s, i))
            .collect();
        let bone = egui::Stroke::new(1.5, egui::Color32::from_rgb(80, 230, 255));
        for (i, &(_, parent)) in self.bones.iter().enumerate() {
            let (Some(a), Some(b)) = (self.pixels[i], parent.and_then(|p| self.pixels[index[&p]]))
            else {
                continue;
            };
            painter.line_segment([at(a), at(b)], bone);
        }
        for (i, &(slot, _)) in self.bones.iter().enumerate() {
            if let Some(p) = self.pixels[i] {
                let colour = if selected == Some(slot) {
                    egui::Color32::from_rgb(255, 190, 40)
                } else {
                    egui::Color32::WHITE
                };
                painter.circle_filled(at(p), 2.5, colour);
            }
        }
    }
}

impl App {
    /// `K`: the skeleton overlay on or off.
    pub(super) fn toggle_skeleton(&mut self) {
        if self.skeleton.take().is_some() {
            println!("skeleton: off");
            return;
        }
        let s = Skeleton::of(&self.scene, &self.flat);
        if s.joints() == 0 {
            println!("skeleton: the scene has no skinned joints");
            return;
        }
        println!("skeleton: {} joints (click one to select it)", s.joints());
        self.skeleton = Some(s);
    }

    /// Places the skeleton's joints at the shown time: the worlds read back
    /// (a compute frame of their own, where the time or the stage changed)
    /// and projected through the camera.
    pub(super) fn refresh_skeleton(&mut self) -> Result<(), GpuError> {
        let time = self.time;
        let (Some(s), Some(r)) = (self.skeleton.as_mut(), self.running.as_ref()) else {
            return Ok(());
        };
        let Some(stage) = r.stage.as_ref() else {
            return Ok(());
        };
        if s.worlds_at != Some(time) {
            s.worlds = crate::headless::gpu_worlds_at(&r.ctx, stage, time as f32)?;
            s.worlds_at = Some(time);
        }
        let size = r.window.inner_size();
        let (w, h) = (size.width.max(1) as f64, size.height.max(1) as f64);
        let vp = r.camera.projection(w / h) * r.camera.view();
        s.project(vp, (w, h));
        Ok(())
    }

    /// A click at window pixel `p` on a joint's dot selects that joint.
    pub(super) fn pick_joint(&mut self, p: DVec2) -> Result<bool, GpuError> {
        let Some(slot) = self.skeleton.as_ref().and_then(|s| s.nearest(p)) else {
            return Ok(false);
        };
        self.select(Some(slot), None)?;
        Ok(true)
    }
}

/// Paints the overlay into this frame's UI, if it is on.
pub(super) fn paint(
    skeleton: Option<&Skeleton>,
    ctx: &egui::Context,
    selected: Option<&panels::Selected>,
) {
    if let Some(s) = skeleton {
        s.paint(ctx, 1.0 / ctx.pixels_per_point(), selected.map(|s| s.slot));
    }
}

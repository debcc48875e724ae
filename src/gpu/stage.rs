//! The GPU objects of one scene — propagation, animation, drawing — and
//! what the camera sees; shared by headless renders and the window.

use ash::vk;
use glam::DVec3;

use super::{
    Context, GpuError, Propagator,
    animate::Animator,
    draw::{Renderer, View},
};
use crate::{bind::Binding, camera::Camera, cpu, flat::Flat, scene::Scene};

/// The GPU objects of one scene: propagation, animation, drawing.
pub struct Stage {
    pub propagator: Propagator,
    pub animator: Option<Animator>,
    pub renderer: Renderer,
    /// Ground height and size for the grid.
    pub ground_y: f32,
    pub extent: f32,
}

impl Stage {
    pub fn new(
        ctx: &Context,
        scene: &Scene,
        flat: &Flat,
        binding: Option<&Binding>,
        color_format: vk::Format,
        samples: u32,
        bounds: Option<(DVec3, DVec3)>,
    ) -> Result<Stage, GpuError> {
        let rest = cpu::locals_f32(&flat.local);
        let propagator = Propagator::new(ctx, &flat.parent, &flat.level_offsets, &rest)?;
        let animator = match binding
            .map(|b| Animator::new(ctx, b, propagator.locals_buffer()))
            .transpose()
        {
            Ok(a) => a,
            Err(e) => {
                propagator.destroy(ctx);
                return Err(e);
            }
        };
        let renderer = match Renderer::new(
            ctx,
            scene,
            flat,
            propagator.worlds_buffer(),
            color_format,
            samples,
        ) {
            Ok(r) => r,
            Err(e) => {
                if let Some(a) = animator {
                    a.destroy(ctx);
                }
                propagator.destroy(ctx);
                return Err(e);
            }
        };
        let (lo, hi) = bounds.unwrap_or((DVec3::splat(-1.0), DVec3::splat(1.0)));
        Ok(Stage {
            propagator,
            animator,
            renderer,
            ground_y: lo.y as f32,
            extent: ((hi - lo).length() as f32).max(1e-3),
        })
    }

    /// What the camera sees, for a viewport of `aspect` = width / height.
    pub fn view(&self, camera: &Camera, aspect: f64) -> View {
        let vp = camera.projection(aspect) * camera.view();
        // Grid cells of a 1-2-5 size near a sixteenth of the scene.
        let raw = (self.extent / 16.0).max(1e-3);
        let decade = 10f32.powf(raw.log10().floor());
        let cell = [1.0, 2.0, 5.0, 10.0]
            .into_iter()
            .map(|m| m * decade)
            .min_by(|a, b| (a - raw).abs().total_cmp(&(b - raw).abs()))
            .unwrap_or(raw);
        View {
            view_proj: vp.as_mat4(),
            eye: camera.eye().as_vec3(),
            ground_y: self.ground_y,
            grid_cell: cell,
            grid_radius: (self.extent * 3.0).max(camera.distance as f32 * 4.0),
            impostors_below: crate::gpu::draw::IMPOSTOR_BELOW_PIXELS,
        }
    }

    pub fn destroy(self, ctx: &Context) {
        self.renderer.destroy(ctx);
        if let Some(a) = self.animator {
            a.destroy(ctx);
        }
        self.propagator.destroy(ctx);
    }
}

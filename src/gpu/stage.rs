//! The GPU objects of one scene — propagation, animation, drawing — and
//! what the camera sees; shared by headless renders and the window.

use ash::vk;
use glam::DVec3;

use super::{
    Context, GpuError, Guard, Propagator,
    animate::Animator,
    draw::{Renderer, View},
    skin::Skinner,
};
use crate::{bind::Binding, camera::Camera, cpu, flat::Flat, scene::Scene, skin};

/// The GPU objects of one scene: propagation, animation, drawing.
pub struct Stage {
    pub propagator: Propagator,
    pub animator: Option<Animator>,
    /// The skinning pass, where the scene has skinned meshes.
    pub skinner: Option<Skinner>,
    pub renderer: Renderer,
    /// Ground height and size for the grid.
    pub ground_y: f32,
    pub extent: f32,
}

/// How a [`Stage`] draws: its colour target, the scene's box (for the
/// ground grid) and how skinned meshes blend.
#[derive(Debug, Clone, Copy)]
pub struct StageDesc {
    pub color_format: vk::Format,
    pub samples: u32,
    pub bounds: Option<(DVec3, DVec3)>,
    pub skinning: skin::Skinning,
}

super::guard::destroy_by_method!(Stage);

impl Stage {
    pub fn new(
        ctx: &Context,
        scene: &Scene,
        flat: &Flat,
        binding: Option<&Binding>,
        desc: &StageDesc,
    ) -> Result<Stage, GpuError> {
        let StageDesc {
            color_format,
            samples,
            bounds,
            skinning,
        } = *desc;
        let bytes = super::memory::scene_bytes(scene, flat, binding, true);
        super::memory::check(ctx, scene, flat.parent.len(), bytes)?;
        let rest = cpu::locals_f32(&flat.local);
        // Guards in creation order: an error destroys what was made, the
        // later first.
        let propagator = Guard::new(
            ctx,
            Propagator::new(ctx, &flat.parent, &flat.level_offsets, &rest)?,
        );
        let animator = Guard::new(
            ctx,
            binding
                .map(|b| Animator::new(ctx, b, propagator.locals_buffer()))
                .transpose()?,
        );
        let drawn = match skin::drawn_primitives(scene, flat) {
            Ok(d) => d,
            Err(e) => {
                // Not reachable for a loaded scene (every joint has a slot);
                // drawing in the bind pose is the safe fallback.
                log::warn!("skinned meshes are drawn in their bind pose: {e}");
                Vec::new()
            }
        };
        // The commands check the morph weights first (`cli::common::Setup`):
        // a failure here can only come from a caller that did not.
        let morphs = crate::bind::morph::Morphs::new(scene, flat, binding).unwrap_or_else(|e| {
            log::warn!("morph targets are drawn at their static weights: {e}");
            crate::bind::morph::Morphs::new(scene, flat, None).unwrap_or_default()
        });
        let skinner = Guard::new(
            ctx,
            Skinner::new(
                ctx,
                scene,
                (&drawn, &morphs),
                propagator.worlds_buffer(),
                skinning,
                false,
            )?,
        );
        let renderer = Renderer::new(
            ctx,
            scene,
            flat,
            propagator.worlds_buffer(),
            skinner.as_ref(),
            color_format,
            samples,
        )?;
        let (lo, hi) = bounds.unwrap_or((DVec3::splat(-1.0), DVec3::splat(1.0)));
        Ok(Stage {
            renderer,
            skinner: skinner.release(),
            animator: animator.release(),
            propagator: propagator.release(),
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
            lod_error: crate::gpu::draw::LOD_PIXEL_ERROR,
            shading: crate::mesh::Shading::Pbr,
            skin_drawn: true,
        }
    }

    /// Records the frame's compute work: animation, propagation
    /// ([`Propagator::record_frame_with`], timestamps into `queries`), then
    /// skinning.
    pub fn record_compute(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        time: f32,
        queries: Option<vk::QueryPool>,
    ) {
        let anim = self.animator.as_ref().map(|a| (a, time));
        self.propagator.record_frame_with(ctx, cmd, anim, queries);
        if let Some(s) = &self.skinner {
            s.record(ctx, cmd, time);
        }
    }

    /// [`record_compute`](Self::record_compute) with the propagator's own
    /// timestamp pool (headless frames).
    pub fn record_compute_own(&self, ctx: &Context, cmd: vk::CommandBuffer, time: f32) {
        self.record_compute(ctx, cmd, time, self.propagator.query_pool());
    }

    /// Destroys the renderer, skinner, animator, then the propagator
    /// (whose buffers the others' sets hold).
    pub fn destroy(self, ctx: &Context) {
        self.renderer.destroy(ctx);
        if let Some(s) = self.skinner {
            s.destroy(ctx);
        }
        if let Some(a) = self.animator {
            a.destroy(ctx);
        }
        self.propagator.destroy(ctx);
    }
}

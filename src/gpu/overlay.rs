//! The window's overlay UI on the GPU: egui's meshes and textures drawn by
//! egui-ash-renderer in a second pass over each finished frame
//! ([`crate::gpu::present::Presenter::frame`]). What is drawn is the
//! window's (`view::panels`).

use ash::vk;
use egui_ash_renderer::{DynamicRendering, Options, RenderMode, Renderer, allocator};

use super::{Context, GpuError, present::FRAMES_IN_FLIGHT};

fn failed(e: impl std::fmt::Display) -> GpuError {
    GpuError::Overlay(e.to_string())
}

pub struct OverlayRenderer {
    renderer: Renderer<allocator::DefaultAllocator>,
    /// The frame's shapes, tessellated, and its scale.
    primitives: Vec<egui::ClippedPrimitive>,
    pixels_per_point: f32,
}

impl OverlayRenderer {
    /// A renderer for a swapchain of `format` (sRGB or not).
    pub fn new(ctx: &Context, format: vk::Format) -> Result<OverlayRenderer, GpuError> {
        let srgb = matches!(
            format,
            vk::Format::B8G8R8A8_SRGB
                | vk::Format::R8G8B8A8_SRGB
                | vk::Format::A8B8G8R8_SRGB_PACK32
        );
        let renderer = Renderer::with_default_allocator(
            &ctx.instance,
            ctx.physical,
            ctx.device.clone(),
            RenderMode::DynamicRendering(DynamicRendering {
                color_attachment_format: format,
                depth_attachment_format: None,
                stencil_attachment_format: None,
            }),
            Options {
                in_flight_frames: FRAMES_IN_FLIGHT,
                enable_depth_test: false,
                enable_depth_write: false,
                srgb_framebuffer: srgb,
            },
        )
        .map_err(failed)?;
        Ok(OverlayRenderer {
            renderer,
            primitives: Vec::new(),
            pixels_per_point: 1.0,
        })
    }

    /// Applies egui's texture changes (the GPU idle first, since a frame in
    /// flight may sample them) and keeps the frame's primitives for
    /// [`Self::record`].
    pub fn prepare(
        &mut self,
        ctx: &Context,
        mut delta: egui::TexturesDelta,
        primitives: Vec<egui::ClippedPrimitive>,
        pixels_per_point: f32,
    ) -> Result<(), GpuError> {
        // Drained at once: a delta left unapplied is a bug egui asserts on.
        let set: Vec<_> = delta.set.drain().collect();
        let free: Vec<_> = delta.free.drain().collect();
        if !set.is_empty() || !free.is_empty() {
            ctx.wait_idle()?;
        }
        for (id, images) in &set {
            for image in images {
                ctx.with_command_pool(|pool| {
                    self.renderer.set_texture(ctx.queue, pool, *id, image)
                })
                .map_err(failed)?;
            }
        }
        for id in free {
            self.renderer.free_texture(id).map_err(failed)?;
        }
        self.primitives = primitives;
        self.pixels_per_point = pixels_per_point;
        Ok(())
    }

    /// Records the prepared draws into `cmd`, inside the overlay pass.
    pub(crate) fn record(
        &mut self,
        cmd: vk::CommandBuffer,
        extent: vk::Extent2D,
    ) -> Result<(), GpuError> {
        self.renderer
            .cmd_draw(cmd, extent, self.pixels_per_point, &self.primitives)
            .map_err(failed)
    }

    /// Frees its Vulkan objects (the device idle first).
    pub fn destroy(self, ctx: &Context) {
        let _ = ctx.wait_idle();
        drop(self);
    }
}

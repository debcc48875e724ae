//! The window's overlay UI, plumbing only: egui fed by winit's events
//! (egui-winit) and drawn by egui-ash-renderer in a second pass over the
//! finished picture of each frame ([`crate::gpu::present::Presenter::frame`]).
//! What the panels show is `super::panels`.

use ash::vk;
use egui_ash_renderer::{DynamicRendering, Options, RenderMode, Renderer, allocator};
use winit::window::Window;

use crate::gpu::{Context, GpuError, present::FRAMES_IN_FLIGHT};

fn failed(e: impl std::fmt::Display) -> GpuError {
    GpuError::Overlay(e.to_string())
}

pub(super) struct Overlay {
    pub egui: egui::Context,
    state: egui_winit::State,
    renderer: Renderer<allocator::DefaultAllocator>,
    /// The last run's shapes, tessellated, and its scale.
    primitives: Vec<egui::ClippedPrimitive>,
    pixels_per_point: f32,
}

impl Overlay {
    /// An overlay for a swapchain of `format` (sRGB or not).
    pub fn new(ctx: &Context, window: &Window, format: vk::Format) -> Result<Overlay, GpuError> {
        let egui = egui::Context::default();
        let state = egui_winit::State::new(
            egui.clone(),
            egui::ViewportId::ROOT,
            window,
            Some(window.scale_factor() as f32),
            None,
            None,
        );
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
        Ok(Overlay {
            egui,
            state,
            renderer,
            primitives: Vec::new(),
            pixels_per_point: 1.0,
        })
    }

    /// Gives egui a window event; true where egui takes it for itself (a
    /// press on a panel, typing into a field), so the scene must not.
    pub fn on_event(&mut self, window: &Window, event: &winit::event::WindowEvent) -> bool {
        self.state.on_window_event(window, event).consumed
    }

    /// Whether a press at `p` (points) is egui's: on one of its popups or
    /// windows (their places from the last frame), or while one of its
    /// widgets is being dragged.
    pub fn takes_pointer_at(&self, p: egui::Pos2) -> bool {
        self.egui.egui_is_using_pointer()
            || self
                .egui
                .layer_id_at(p)
                .is_some_and(|l| l.order != egui::Order::Background)
    }

    /// Window pixels per egui point.
    pub fn pixels_per_point(&self) -> f32 {
        self.egui.pixels_per_point()
    }

    /// Runs the UI for this frame: `ui` builds it; the shapes are
    /// tessellated and the textures egui changed are uploaded (the GPU
    /// idle first, since a frame in flight may sample them).
    pub fn run(
        &mut self,
        ctx: &Context,
        window: &Window,
        ui: impl FnMut(&mut egui::Ui),
    ) -> Result<(), GpuError> {
        let input = self.state.take_egui_input(window);
        let mut out = self.egui.run_ui(input, ui);
        self.state
            .handle_platform_output(window, std::mem::take(&mut out.platform_output));
        // Drained at once: a delta left unapplied is a bug egui asserts on.
        let mut delta = std::mem::take(&mut out.textures_delta);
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
        self.pixels_per_point = out.pixels_per_point;
        self.primitives = self
            .egui
            .tessellate(std::mem::take(&mut out.shapes), out.pixels_per_point);
        Ok(())
    }

    /// Records the last run's draws into `cmd`, inside the overlay pass.
    pub fn record(&mut self, cmd: vk::CommandBuffer, extent: vk::Extent2D) -> Result<(), GpuError> {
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

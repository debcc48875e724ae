//! The window's overlay UI, plumbing only: egui fed by winit's events
//! (egui-winit), drawn by [`OverlayRenderer`]. What the panels show is
//! `super::panels`.

use winit::window::Window;

use crate::gpu::{Context, GpuError, overlay::OverlayRenderer};

pub(super) struct Overlay {
    pub egui: egui::Context,
    state: egui_winit::State,
    pub gpu: OverlayRenderer,
}

impl Overlay {
    pub fn new(window: &Window, gpu: OverlayRenderer) -> Overlay {
        let egui = egui::Context::default();
        let state = egui_winit::State::new(
            egui.clone(),
            egui::ViewportId::ROOT,
            window,
            Some(window.scale_factor() as f32),
            None,
            None,
        );
        Overlay { egui, state, gpu }
    }

    /// Gives egui a window event; true where egui takes it for itself (a
    /// key while it has keyboard focus, typing into the search).
    pub fn on_event(&mut self, window: &Window, event: &winit::event::WindowEvent) -> bool {
        self.state.on_window_event(window, event).consumed
    }

    /// Whether a press at `p` (points) is egui's: on one of its popups or
    /// windows (their places from the last frame), while one of its
    /// widgets is being dragged, or anywhere while a popup is open (a combo
    /// box's list: the press that closes it does nothing else).
    pub fn takes_pointer_at(&self, p: egui::Pos2) -> bool {
        self.egui.egui_is_using_pointer()
            || egui::Popup::is_any_open(&self.egui)
            || self
                .egui
                .layer_id_at(p)
                .is_some_and(|l| l.order != egui::Order::Background)
    }

    /// Window pixels per egui point.
    pub fn pixels_per_point(&self) -> f32 {
        self.egui.pixels_per_point()
    }

    /// Runs the UI for this frame: `ui` builds it; its shapes are
    /// tessellated and its textures uploaded for the frame's draw.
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
        let primitives = self
            .egui
            .tessellate(std::mem::take(&mut out.shapes), out.pixels_per_point);
        let delta = std::mem::take(&mut out.textures_delta);
        self.gpu
            .prepare(ctx, delta, primitives, out.pixels_per_point)
    }

    pub fn destroy(self, ctx: &Context) {
        self.gpu.destroy(ctx);
    }
}

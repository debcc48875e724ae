//! The interactive window: winit 0.30 + a Vulkan swapchain, the scene
//! animated and drawn every frame, an orbit camera driven by the trackball.
//!
//! Controls (also in `README.md` and `orrery view --help`):
//! left drag rotate (trackball) · shift + left drag or middle drag pan ·
//! wheel or right drag zoom · space pause · `.` / `,` step a frame forward /
//! back · `[` / `]` slower / faster · `1`–`9` choose the animation · `R` reset
//! the camera · `F` fit the scene · `T` cycle the trackball mode · `H` print
//! the controls · `Esc` quit.

use std::time::Instant;

use glam::{DVec2, DVec3};
use raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::{
    application::ApplicationHandler,
    event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent},
    event_loop::{ActiveEventLoop, EventLoop},
    keyboard::{Key, NamedKey},
    window::{Window, WindowId},
};

mod select;

use crate::{
    anim::Wrap,
    bind::Binding,
    camera::{Camera, Trackball, TrackballMode},
    cpu,
    flat::Flat,
    gpu::{
        Context, ContextDesc, GpuError,
        draw::BackdropCounts,
        present::{PassTimes, PresentMode, Presenter, surface_extensions},
        stage::Stage,
    },
    headless::scene_bounds,
    pick::{Picker, Ray},
    scene::Scene,
};

pub const CONTROLS: &str = "\
controls:
  left drag            rotate (trackball; T cycles seed / arcball / Bell)
  shift + left drag    pan            middle drag   pan
  wheel, right drag    zoom
  space                pause / resume
  .  ,                 step one frame forward / back (pauses)
  [  ]                 half / double speed
  1 … 9                play animation 1 … 9
  click                select the placement under the cursor (prints it, its
                       transforms and its GPU error; highlighted); empty space clears
  R  F                 reset the camera / fit the selection, else the scene
  T                    cycle the trackball mode
  V                    cycle the present mode (FIFO / mailbox / immediate, where supported)
  E                    error heat map: each placement coloured by its GPU error over
                       its tolerance against f64 (blue 0, yellow 0.5, red ≥ 1)
  P                    write a screenshot (orrery-screenshot-N.png) and print its path
  H                    print these controls
  Esc                  quit";

/// How often, at most, the window recomputes the error heat map during
/// playback; and at most this share of the time (a large scene's f64
/// check takes seconds, so it is recomputed less often there).
const HEAT_PER_SECOND: f64 = 4.0;
const HEAT_SHARE: f64 = 0.25;

/// Seconds between heat-map recomputations during playback when one costs
/// `cost` seconds.
fn heat_interval(cost: f64) -> f64 {
    (1.0 / HEAT_PER_SECOND).max(cost / HEAT_SHARE)
}

pub struct ViewOptions {
    pub present_mode: PresentMode,
    pub trackball: TrackballMode,
    pub size: (u32, u32),
    pub animation: Option<usize>,
    pub wrap: Option<Wrap>,
    /// Quit after this many seconds (for tests and demos).
    pub quit_after: Option<f64>,
    /// MSAA samples (default: [`crate::gpu::DeviceInfo::default_samples`]).
    pub samples: Option<u32>,
    /// Impostors below this radius in pixels (see
    /// [`crate::gpu::draw::IMPOSTOR_BELOW_PIXELS`]).
    pub impostors_below: f32,
    /// Level-of-detail error in pixels.
    pub lod_error: f32,
    /// How skinned meshes blend their joints.
    pub skinning: crate::skin::Skinning,
}

/// What the window session did, printed when it closes.
#[derive(Debug, Clone, Default)]
pub struct ViewSummary {
    pub frames: u64,
    pub seconds: f64,
    pub device: String,
    pub last_times: Option<PassTimes>,
    pub validation_errors: u64,
    pub validation_loaded: bool,
    /// How the frames used the backdrop (all zero where the swapchain
    /// cannot be copied into).
    pub backdrop: BackdropCounts,
}

struct Running {
    window: Window,
    ctx: Context,
    presenter: Option<Presenter>,
    stage: Option<Stage>,
    binding: Option<Binding>,
    camera: Camera,
    trackball: Trackball,
    bounds: Option<(DVec3, DVec3)>,
}

struct App<'a> {
    scene: &'a Scene,
    flat: &'a Flat,
    desc: ContextDesc,
    options: ViewOptions,
    running: Option<Running>,
    error: Option<ViewError>,
    // Playback.
    clip: Option<usize>,
    time: f64,
    speed: f64,
    paused: bool,
    last_tick: Instant,
    started: Instant,
    // Selection.
    picker: Option<Picker>,
    selected: Option<usize>,
    /// The error heat map, when on: the time it was last computed for,
    /// when, and how long that took (seconds).
    heat: Option<Option<(f64, Instant, f64)>>,
    // Input.
    cursor: DVec2,
    /// Where the left button went down (a click is a release near it).
    pressed_at: Option<DVec2>,
    left: bool,
    middle: bool,
    right: bool,
    shift: bool,
    // Statistics.
    frames: u64,
    title_at: Instant,
    title_frames: u64,
    last_times: Option<PassTimes>,
    summary: ViewSummary,
}

/// Why the window could not run.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error("cannot run a window event loop (is there a display?): {0}")]
    EventLoop(#[from] winit::error::EventLoopError),
    #[error("cannot create the window: {0}")]
    Window(#[from] winit::error::OsError),
    #[error("the window system gave no usable handle: {0}")]
    Handle(#[from] winit::raw_window_handle::HandleError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
}

/// Opens the window and runs until it is closed (or `quit_after`).
pub fn run(
    scene: &Scene,
    flat: &Flat,
    desc: ContextDesc,
    options: ViewOptions,
) -> Result<ViewSummary, ViewError> {
    let event_loop = EventLoop::new()?;
    let clip = options.animation;
    let mut app = App {
        scene,
        flat,
        desc,
        options,
        running: None,
        error: None,
        clip,
        time: 0.0,
        speed: 1.0,
        paused: false,
        last_tick: Instant::now(),
        started: Instant::now(),
        cursor: DVec2::ZERO,
        pressed_at: None,
        picker: None,
        selected: None,
        heat: None,
        left: false,
        middle: false,
        right: false,
        shift: false,
        frames: 0,
        title_at: Instant::now(),
        title_frames: 0,
        last_times: None,
        summary: ViewSummary::default(),
    };
    event_loop.run_app(&mut app)?;
    if let Some(r) = app.running.take() {
        app.summary = app.teardown(r);
    }
    match app.error {
        Some(e) => {
            // What the validation layer saw, leaks at vkDestroyDevice
            // included, is reported on the way out of a failure too.
            if app.summary.validation_loaded {
                eprintln!("validation: {} errors", app.summary.validation_errors);
            }
            Err(e)
        }
        None => Ok(app.summary),
    }
}

/// Destroys the context (after everything made from it) and completes
/// `summary` with the device and the validation layer's final count.
fn close(ctx: Context, summary: ViewSummary) -> ViewSummary {
    let watch = ctx.validation_watch();
    let device = ctx.info.to_string();
    drop(ctx);
    let report = watch.report();
    ViewSummary {
        device,
        validation_errors: report.errors,
        validation_loaded: report.layer_loaded,
        ..summary
    }
}

impl App<'_> {
    fn start(&mut self, el: &ActiveEventLoop) -> Result<Running, ViewError> {
        let attrs = Window::default_attributes()
            .with_title(format!("orrery — {}", self.scene.file.display()))
            .with_inner_size(winit::dpi::PhysicalSize::new(
                self.options.size.0,
                self.options.size.1,
            ));
        let window = el.create_window(attrs)?;
        let display = el.display_handle()?.as_raw();
        let mut desc = self.desc.clone();
        desc.surface_extensions = surface_extensions(display)?;
        let ctx = Context::new(&desc)?;
        eprintln!("device: {}", ctx.info);
        let handle = window.window_handle()?.as_raw();
        let samples = match self.options.samples {
            Some(n) => ctx.info.samples(n),
            None => ctx.info.default_samples(true),
        };
        eprintln!("drawing with {samples}× MSAA (--msaa N to change)");
        let presenter =
            match Presenter::new(&ctx, display, handle, self.options.present_mode, samples) {
                Ok(p) => p,
                Err(e) => {
                    self.summary = close(ctx, ViewSummary::default());
                    return Err(e.into());
                }
            };
        let size = window.inner_size();
        let mut running = Running {
            window,
            ctx,
            presenter: Some(presenter),
            stage: None,
            binding: None,
            camera: Camera::new(),
            trackball: Trackball::new(
                self.options.trackball,
                size.width as f64,
                size.height as f64,
            ),
            bounds: None,
        };
        if let Err(e) = self.rebuild(&mut running) {
            self.summary = self.teardown(running);
            return Err(e.into());
        }
        if let Some(b) = running.bounds {
            running
                .camera
                .fit_view(b.0, b.1, size.width as f64 / size.height.max(1) as f64);
        }
        Ok(running)
    }

    /// (Re)creates the GPU stage for the current clip.
    fn rebuild(&mut self, r: &mut Running) -> Result<(), GpuError> {
        if let Some(old) = r.stage.take() {
            r.ctx.wait_idle()?;
            old.destroy(&r.ctx);
        }
        r.binding = match self.clip {
            Some(c) if c < self.scene.clips.len() => {
                Binding::new(self.scene, self.flat, c, self.options.wrap)
                    .ok()
                    .map(|b| b.0)
            }
            _ => None,
        };
        let locals = match (&r.binding, self.clip) {
            (Some(b), Some(_)) => b.locals_f64(&self.scene.clips, self.flat, self.time),
            _ => self.flat.local.clone(),
        };
        let worlds = cpu::propagate_f64(&self.flat.parent, &locals);
        r.bounds = scene_bounds(self.scene, self.flat, &worlds);
        let format = r.presenter.as_ref().map(|p| p.format).expect("a presenter");
        r.stage = Some(Stage::new(
            &r.ctx,
            self.scene,
            self.flat,
            r.binding.as_ref(),
            &crate::gpu::stage::StageDesc {
                color_format: format,
                samples: r.presenter.as_ref().map_or(1, |p| p.samples),
                bounds: r.bounds,
                skinning: self.options.skinning,
            },
        )?);
        Ok(())
    }

    fn teardown(&mut self, mut r: Running) -> ViewSummary {
        let _ = r.ctx.wait_idle();
        if let Some(s) = r.stage.take() {
            s.destroy(&r.ctx);
        }
        let mut backdrop = BackdropCounts::default();
        if let Some(p) = r.presenter.take() {
            backdrop = p.backdrop;
            p.destroy(&r.ctx);
        }
        close(
            r.ctx,
            ViewSummary {
                frames: self.frames,
                seconds: self.started.elapsed().as_secs_f64(),
                last_times: self.last_times,
                backdrop,
                ..ViewSummary::default()
            },
        )
    }

    fn fail(&mut self, el: &ActiveEventLoop, e: ViewError) {
        self.error = Some(e);
        el.exit();
    }

    fn redraw(&mut self, el: &ActiveEventLoop) {
        let now = Instant::now();
        let dt = (now - self.last_tick).as_secs_f64();
        self.last_tick = now;
        if !self.paused {
            self.time += dt * self.speed;
        }
        if let Some(limit) = self.options.quit_after
            && self.started.elapsed().as_secs_f64() >= limit
        {
            el.exit();
            return;
        }
        if let Err(e) = self.refresh_heat() {
            return self.fail(el, e.into());
        }
        let Some(r) = self.running.as_mut() else {
            return;
        };
        let size = r.window.inner_size();
        let (Some(presenter), Some(stage)) = (r.presenter.as_mut(), r.stage.as_ref()) else {
            return;
        };
        let camera = r.camera;
        let below = self.options.impostors_below;
        let lod_error = self.options.lod_error;
        let view_of = |aspect: f64| crate::gpu::draw::View {
            impostors_below: below,
            lod_error,
            ..stage.view(&camera, aspect)
        };
        match presenter.frame(
            &r.ctx,
            stage,
            &view_of,
            self.time as f32,
            (size.width, size.height),
        ) {
            Ok(times) => {
                if times.is_some() {
                    self.last_times = times;
                }
                self.frames += 1;
                self.title_frames += 1;
            }
            Err(e) => return self.fail(el, e.into()),
        }
        let since = self.title_at.elapsed().as_secs_f64();
        if since >= 0.5 {
            let fps = self.title_frames as f64 / since;
            let gpu = match self.last_times {
                Some(t) => format!(
                    "GPU animate {:.2} ms, propagate {:.2} ms, draw {:.2} ms",
                    t.sample_ms, t.propagate_ms, t.draw_ms
                ),
                None => "GPU times n/a".into(),
            };
            let state = if self.paused { ", paused" } else { "" };
            r.window.set_title(&format!(
                "orrery — {} — {fps:.0} fps — {gpu} — t {:.2} s ×{}{state} — {:?} trackball",
                self.scene.file.display(),
                self.time,
                self.speed,
                r.trackball.mode
            ));
            self.title_at = Instant::now();
            self.title_frames = 0;
        }
    }

    fn key(&mut self, el: &ActiveEventLoop, key: &Key) {
        let step = 1.0 / 30.0;
        match key {
            Key::Named(NamedKey::Escape) => el.exit(),
            Key::Named(NamedKey::Space) => self.paused = !self.paused,
            Key::Character(c) => match c.as_str() {
                "." => {
                    self.paused = true;
                    self.time += step;
                }
                "," => {
                    self.paused = true;
                    self.time -= step;
                }
                "[" => self.speed *= 0.5,
                "]" => self.speed *= 2.0,
                "h" | "H" => println!("{CONTROLS}"),
                "p" | "P" => self.screenshot(),
                "e" | "E" => {
                    self.heat = match self.heat {
                        Some(_) => None,
                        None => Some(None),
                    };
                    if self.heat.is_some() {
                        println!(
                            "error heat map: on — each placement coloured by its GPU error / tolerance against the f64 reference: blue 0, yellow 0.5, red ≥ 1; recomputed when the shown time changes, during playback at most {HEAT_PER_SECOND} times a second and in at most {:.0} % of the time",
                            HEAT_SHARE * 100.0
                        );
                    } else {
                        println!("error heat map: off");
                    }
                    if let Err(e) = self.recolor() {
                        self.fail(el, e.into());
                    }
                }
                "v" | "V" => {
                    if let Some(r) = self.running.as_mut() {
                        let size = r.window.inner_size();
                        if let Some(p) = r.presenter.as_mut() {
                            match p.cycle_present_mode(&r.ctx, size.width, size.height) {
                                Ok(m) => println!("present mode: {m:?}"),
                                Err(e) => self.fail(el, e.into()),
                            }
                        }
                    }
                }
                "t" | "T" => {
                    if let Some(r) = self.running.as_mut() {
                        r.trackball.mode = r.trackball.mode.next();
                        println!("trackball: {:?}", r.trackball.mode);
                    }
                }
                "r" | "R" | "f" | "F" => {
                    let selection = match c.eq_ignore_ascii_case("f") {
                        true => self.selection_bounds(),
                        false => None,
                    };
                    if let Some(r) = self.running.as_mut() {
                        if c.eq_ignore_ascii_case("r") {
                            r.camera = Camera::new();
                        }
                        if let Some(b) = selection.or(r.bounds) {
                            let s = r.window.inner_size();
                            r.camera
                                .fit_view(b.0, b.1, s.width as f64 / s.height.max(1) as f64);
                        }
                    }
                }
                d if d.len() == 1 && ('1'..='9').contains(&d.chars().next().unwrap()) => {
                    let n = d.parse::<usize>().unwrap() - 1;
                    if n < self.scene.clips.len() {
                        self.clip = Some(n);
                        self.time = 0.0;
                        if let Some(mut r) = self.running.take() {
                            if let Err(e) = self.rebuild(&mut r) {
                                self.running = Some(r);
                                return self.fail(el, e.into());
                            }
                            self.running = Some(r);
                        }
                        if let Err(e) = self.recolor() {
                            return self.fail(el, e.into());
                        }
                        println!(
                            "animation {n}: {}",
                            self.scene.clips[n].name.as_deref().unwrap_or("(unnamed)")
                        );
                    } else {
                        println!(
                            "no animation {}: the scene has {}",
                            n + 1,
                            self.scene.clips.len()
                        );
                    }
                }
                _ => {}
            },
            _ => {}
        }
    }
}

impl App<'_> {
    /// Uploads the placements' colours: the selection highlighted, the
    /// others by their error (heat map on, computed for the shown time) or
    /// their own tint.
    fn recolor(&mut self) -> Result<(), GpuError> {
        let (scene, flat, time, selected) = (self.scene, self.flat, self.time, self.selected);
        let Some(r) = self.running.as_mut() else {
            return Ok(());
        };
        let Some(stage) = r.stage.as_mut() else {
            return Ok(());
        };
        let ratios = match self.heat {
            Some(_) => {
                let clock = Instant::now();
                let (_, ratios) = crate::headless::gpu_error_ratios(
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
        })
    }

    /// With the heat map on: recomputes it if the shown time changed, at
    /// most [`HEAT_PER_SECOND`] times a second and in [`HEAT_SHARE`] of
    /// the time.
    fn refresh_heat(&mut self) -> Result<(), GpuError> {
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
    /// at the shown time (recomputed, so they are exactly that time's),
    /// selects and highlights it and prints `selected: PATH (slot N)` and
    /// its report; empty space clears the selection.
    fn select_at(&mut self, at: DVec2) -> Result<(), GpuError> {
        let Some(r) = self.running.as_mut() else {
            return Ok(());
        };
        let Some(stage) = r.stage.as_mut() else {
            return Ok(());
        };
        if self.picker.is_none() {
            match Picker::new(self.scene, self.flat) {
                Ok(p) => self.picker = Some(p),
                Err(e) => {
                    eprintln!("picking: {e}");
                    return Ok(());
                }
            }
        }
        let picker = self.picker.as_ref().expect("made above");
        let size = r.window.inner_size();
        let (origin, dir) = r
            .camera
            .ray(at.x, at.y, size.width as f64, size.height as f64);
        let time = self.time as f32;
        let worlds = crate::headless::gpu_worlds_at(&r.ctx, stage, time)?;
        let hit = picker.pick(
            self.scene,
            &worlds,
            &Ray { origin, dir },
            self.options.skinning,
        );
        self.selected = hit.map(|h| h.slot);
        match hit {
            Some(h) => {
                println!(
                    "selected: {} (slot {})",
                    self.flat.path(self.scene, h.slot),
                    h.slot
                );
                println!(
                    "{}",
                    select::report(
                        self.scene,
                        self.flat,
                        r.binding.as_ref(),
                        f64::from(time),
                        &worlds,
                        h.slot
                    )
                );
            }
            None => println!("selected: nothing"),
        }
        self.recolor()
    }

    /// The box around the selection as drawn now, from the GPU's worlds.
    fn selection_bounds(&self) -> Option<(DVec3, DVec3)> {
        let (slot, picker, r) = (
            self.selected?,
            self.picker.as_ref()?,
            self.running.as_ref()?,
        );
        let stage = r.stage.as_ref()?;
        r.ctx.wait_idle().ok()?;
        let worlds = stage.propagator.read_worlds(&r.ctx).ok()?;
        picker.bounds(self.scene, &worlds, slot, self.options.skinning)
    }

    /// Renders what the window shows (camera, time, size, drawing options)
    /// offscreen and writes it as a PNG, atomically, to the first free
    /// `orrery-screenshot-N.png` of the working directory.
    fn screenshot(&mut self) {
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
            color_by_error: self.heat.is_some(),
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
                    self.scene,
                    self.flat,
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

impl ApplicationHandler for App<'_> {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.running.is_some() {
            return;
        }
        match self.start(el) {
            Ok(r) => {
                r.window.request_redraw();
                self.running = Some(r);
                println!("{CONTROLS}");
            }
            Err(e) => self.fail(el, e),
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(size) => {
                if let Some(r) = self.running.as_mut() {
                    r.trackball.resize(size.width as f64, size.height as f64);
                    if let Some(p) = r.presenter.as_mut()
                        && let Err(e) = p.resize(&r.ctx, size.width, size.height)
                    {
                        self.fail(el, e.into());
                    }
                }
            }
            WindowEvent::RedrawRequested => self.redraw(el),
            WindowEvent::ModifiersChanged(m) => self.shift = m.state().shift_key(),
            WindowEvent::KeyboardInput {
                event,
                is_synthetic,
                ..
            } if event.state == ElementState::Pressed && !is_synthetic => {
                // One screenshot per press, however long it is held.
                let shot =
                    matches!(&event.logical_key, Key::Character(c) if c.eq_ignore_ascii_case("p"));
                if !(shot && event.repeat) {
                    self.key(el, &event.logical_key)
                }
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let down = state == ElementState::Pressed;
                match button {
                    MouseButton::Left => self.left = down,
                    MouseButton::Middle => self.middle = down,
                    MouseButton::Right => self.right = down,
                    _ => {}
                }
                if let Some(r) = self.running.as_mut() {
                    if button == MouseButton::Left && down && !self.shift {
                        r.trackball.begin(self.cursor, r.camera.orientation);
                    } else if button == MouseButton::Left && !down {
                        r.trackball.end();
                    }
                }
                // A click: released within a few pixels of where it went down.
                if button == MouseButton::Left {
                    let at = self.cursor;
                    match (down, self.pressed_at.take()) {
                        (true, _) => self.pressed_at = Some(at),
                        (false, Some(p)) if (p - at).length() <= 4.0 && !self.shift => {
                            if let Err(e) = self.select_at(at) {
                                self.fail(el, e.into());
                            }
                        }
                        _ => {}
                    }
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                let p = DVec2::new(position.x, position.y);
                let delta = p - self.cursor;
                self.cursor = p;
                if let Some(r) = self.running.as_mut() {
                    let h = r.window.inner_size().height as f64;
                    if self.left && r.trackball.dragging() {
                        r.camera.orientation = r.trackball.drag_to(p, r.camera.orientation);
                    } else if (self.left && self.shift) || self.middle {
                        r.camera.pan(delta.x, delta.y, h);
                    } else if self.right {
                        r.camera.zoom(-delta.y / 40.0);
                    }
                }
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let steps = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y as f64,
                    MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                };
                if let Some(r) = self.running.as_mut() {
                    r.camera.zoom(steps);
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, _el: &ActiveEventLoop) {
        if let Some(r) = self.running.as_ref() {
            r.window.request_redraw();
        }
    }

    fn exiting(&mut self, _el: &ActiveEventLoop) {
        if let Some(r) = self.running.take() {
            self.summary = self.teardown(r);
        }
    }
}

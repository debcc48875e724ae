//! The interactive window: winit 0.30 + a Vulkan swapchain, the scene
//! animated and drawn every frame, an orbit camera driven by the trackball,
//! and the overlay panels (egui: timeline, clips, controls, stats,
//! hierarchy, selection; `panels`, drawn by `overlay`).
//!
//! Controls (also in `README.md` and `orrery view --help`):
//! left drag rotate (trackball) · shift + left drag or middle drag pan ·
//! wheel or right drag zoom · space pause · `.` / `,` step a frame forward /
//! back · `[` / `]` slower / faster · `1`–`9` choose the animation · `R` reset
//! the camera · `F` fit the scene · `T` cycle the trackball mode · `U` hide
//! the panels · `H` print the controls · `Esc` quit. Keys and the mouse act
//! on the scene wherever the panels do not take them.

use std::{rc::Rc, time::Instant};

use glam::{DVec2, DVec3};
use raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::{
    application::ApplicationHandler,
    event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent},
    event_loop::{ActiveEventLoop, EventLoop},
    keyboard::{Key, NamedKey},
    window::{Window, WindowId},
};

mod cameras;
mod clips_panel;
mod fade;
mod overlay;
mod panels;
mod reload;
mod select;
mod skeleton;
mod text;
mod ui;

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
    pick::Picker,
    scene::Scene,
};
use overlay::Overlay;
use panels::{Panels, Selected};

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
  K                    skeleton overlay: every skinned placement's joints and bones,
                       from the GPU's worlds (click a joint to select it)
  S                    skinning: each drawn distinct vertex once (default) / every
                       drawn vertex in the vertex shader (--skin-in-draw), to compare
  P                    write a screenshot (orrery-screenshot-N.png) and print its path
  U                    hide / show the panels (timeline, clips, view, hierarchy,
                       stats, selection); --no-ui starts without them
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
    /// Blended layers instead of `animation`, until another clip is chosen.
    pub mix: Option<crate::bind::mix::MixSpec>,
    /// Root motion (`--root-motion`).
    pub root_motion: bool,
    /// A locomotion grid's feet held where they land (not
    /// `--no-foot-lock`).
    pub foot_lock: bool,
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
    /// How materials are lit (the View panel switches it live).
    pub shading: crate::mesh::Shading,
    /// Skinned placements skinned once per distinct vertex (`K` toggles).
    pub skin_drawn: bool,
    /// Start with the overlay panels shown (`U` toggles them).
    pub ui: bool,
    /// Start looking through this scene camera (`--camera gltf:N`).
    pub camera: Option<u32>,
    /// Reopen the scene when its file, or a file it reads, changes.
    pub watch: bool,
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
    /// Mean CPU milliseconds a frame with the panels spent building,
    /// tessellating and uploading them, and over how many frames.
    pub ui_cpu: Option<(f64, u64)>,
    /// How many times the selection's report was recomputed for a new
    /// shown time (playback or a seek), and their mean milliseconds.
    pub selection_refreshes: Option<(u64, f64)>,
}

struct Running {
    window: Window,
    ctx: Context,
    presenter: Option<Presenter>,
    stage: Option<Stage>,
    binding: Option<Binding>,
    camera: Camera,
    /// The scene camera followed (its index and its node's slot).
    follow: Option<(u32, usize)>,
    /// The shown time the followed camera was last placed at, so a still
    /// view does not place it again (`None` after a rebuild).
    placed_at: Option<f64>,
    trackball: Trackball,
    bounds: Option<(DVec3, DVec3)>,
    /// Made when the panels are first shown.
    overlay: Option<Overlay>,
}

struct App {
    /// The scene shown, replaced whole when its file is reloaded (`--watch`,
    /// a dropped file, another scene of the file).
    scene: Rc<Scene>,
    flat: Rc<Flat>,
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
    selected: Option<Selected>,
    /// The selection's recomputations for a new shown time: when the last
    /// was, how many so far, their seconds in all, and the seconds of the
    /// last that read the worlds back itself (what paces them).
    refreshed: (Instant, u64, f64, f64),
    // The panels: shown or not, their state and their CPU cost so far.
    ui: bool,
    panels: Panels,
    ui_cpu: (f64, u64),
    frame_at: Instant,
    /// The error heat map, when on: the time it was last computed for,
    /// when, and how long that took (seconds).
    heat: Option<Option<(f64, Instant, f64)>>,
    /// The skeleton overlay, when on (`K`).
    skeleton: Option<skeleton::Skeleton>,
    /// Crossfades given to single placements (the Clips panel's `sel`
    /// buttons) and the clip each placement played before them.
    fades: fade::SelectionFades,
    /// The last file that failed to open, and why (shown in the panel).
    load_error: Option<String>,
    /// `--watch`: the files the scene was read from.
    watch: Option<reload::Watch>,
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
    scene: Scene,
    flat: Flat,
    desc: ContextDesc,
    options: ViewOptions,
) -> Result<ViewSummary, ViewError> {
    let event_loop = EventLoop::new()?;
    let clip = options.animation;
    let ui = options.ui;
    let mut app = App {
        scene: Rc::new(scene),
        flat: Rc::new(flat),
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
        refreshed: (Instant::now(), 0, 0.0, 0.0),
        ui,
        panels: Panels::new(),
        ui_cpu: (0.0, 0),
        frame_at: Instant::now(),
        heat: None,
        skeleton: None,
        fades: Default::default(),
        load_error: None,
        watch: None,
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
    if app.options.watch {
        app.watch = Some(reload::Watch::new(&app.scene.file));
    }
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

impl App {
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
        // SAFETY: the handles are `window`'s, which `Running` owns; its
        // teardown destroys the presenter before the window is dropped.
        let made =
            unsafe { Presenter::new(&ctx, display, handle, self.options.present_mode, samples) };
        let presenter = match made {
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
            follow: None,
            placed_at: None,
            trackball: Trackball::new(
                self.options.trackball,
                size.width as f64,
                size.height as f64,
            ),
            bounds: None,
            overlay: None,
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
        r.placed_at = None;
        if let Some(s) = self.skeleton.as_mut() {
            s.worlds_at = None;
        }
        if let Some(old) = r.stage.take() {
            r.ctx.wait_idle()?;
            old.destroy(&r.ctx);
        }
        let old = r.binding.take();
        r.binding = match (&self.options.mix, self.clip) {
            (Some(m), Some(_)) => Binding::mixed(
                &self.scene,
                &self.flat,
                m,
                self.options.wrap,
                crate::bind::Keys::Full,
            )
            .ok()
            .map(|b| b.0),
            (None, Some(c)) if c < self.scene.clips.len() => {
                Binding::new(&self.scene, &self.flat, c, self.options.wrap)
                    .ok()
                    .map(|b| b.0)
            }
            _ => None,
        };
        // A new binding keeps what the window changed of the controls.
        if let (Some(o), Some(n)) = (
            old.as_ref().and_then(|b| b.travel.as_ref()),
            r.binding.as_ref().and_then(|b| b.travel.as_ref()),
        ) {
            n.control.inherit(&o.control);
        }
        if self.options.foot_lock
            && let Some(b) = r.binding.as_mut()
            && b.travel.is_some()
            && let Err(why) = b.lock_feet(&self.scene, &self.flat)
        {
            println!("{}: {why}", self.scene.file.display());
        }
        if self.options.root_motion
            && let Some(b) = r.binding.as_mut()
        {
            match crate::bind::root_motion::RootMotion::new(&self.scene, &self.flat, b) {
                Ok(rm) => b.root_motion = rm.map(Box::new),
                Err(e) => println!("root motion: {e}"),
            }
        }
        let locals = match (&r.binding, self.clip) {
            (Some(b), Some(_)) => b.locals_f64(&self.scene.clips, &self.flat, self.time),
            _ => self.flat.local.clone(),
        };
        let worlds = cpu::propagate_f64(&self.flat.parent, &locals);
        r.bounds = scene_bounds(&self.scene, &self.flat, &worlds);
        let format = r.presenter.as_ref().map(|p| p.format).expect("a presenter");
        r.stage = Some(Stage::new(
            &r.ctx,
            &self.scene,
            &self.flat,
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
        if let Some(o) = r.overlay.take() {
            o.destroy(&r.ctx);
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
                ui_cpu: (self.ui_cpu.1 > 0)
                    .then(|| (self.ui_cpu.0 / self.ui_cpu.1 as f64, self.ui_cpu.1)),
                selection_refreshes: (self.refreshed.1 > 0).then(|| {
                    (
                        self.refreshed.1,
                        self.refreshed.2 * 1e3 / self.refreshed.1 as f64,
                    )
                }),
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
        let refreshed = (self.poll_watch())
            .and_then(|_| self.refresh_heat())
            .and_then(|_| self.refresh_selection())
            .and_then(|_| self.follow_camera())
            .and_then(|_| self.refresh_skeleton());
        if let Err(e) = refreshed {
            return self.fail(el, e.into());
        }
        let frame_ms = (now - self.frame_at).as_secs_f64() * 1e3;
        self.frame_at = now;
        self.panels
            .frame_time(self.started.elapsed().as_secs_f64(), frame_ms);
        if (self.ui || self.skeleton.is_some())
            && let Err(e) = self.run_ui()
        {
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
        let shading = self.options.shading;
        let skin_drawn = self.options.skin_drawn;
        let view_of = |aspect: f64| crate::gpu::draw::View {
            impostors_below: below,
            lod_error,
            shading,
            skin_drawn,
            ..stage.view(&camera, aspect)
        };
        let shown = self.ui || self.skeleton.is_some();
        let overlay = r.overlay.as_mut().filter(|_| shown).map(|o| &mut o.gpu);
        crate::headless::animate_materials(
            &self.scene,
            &self.flat,
            r.binding.as_ref(),
            &stage.renderer,
            self.time,
        );
        match presenter.frame(
            &r.ctx,
            stage,
            &view_of,
            self.time as f32,
            (size.width, size.height),
            overlay,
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
                "u" | "U" => {
                    self.ui = !self.ui;
                    println!("panels: {}", if self.ui { "shown" } else { "hidden" });
                }
                "k" | "K" => self.toggle_skeleton(),
                "s" | "S" => {
                    self.options.skin_drawn = !self.options.skin_drawn;
                    println!(
                        "skinning: {}",
                        match self.options.skin_drawn {
                            true => "each drawn distinct vertex once (the skin-drawn pass)",
                            false => "every drawn vertex in the vertex shader",
                        }
                    );
                }
                "e" | "E" => {
                    if let Err(e) = self.set_heat(self.heat.is_none()) {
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
                        r.take_control();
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
                    if let Err(e) = self.choose_clip(n) {
                        self.fail(el, e.into());
                    }
                }
                _ => {}
            },
            _ => {}
        }
    }
}

impl App {
    /// Turns the error heat map on or off (`E`, the View panel).
    fn set_heat(&mut self, on: bool) -> Result<(), GpuError> {
        self.heat = on.then_some(None);
        if on {
            println!(
                "error heat map: on — each placement coloured by its GPU error / tolerance against the f64 reference: blue 0, yellow 0.5, red ≥ 1; recomputed when the shown time changes, during playback at most {HEAT_PER_SECOND} times a second and in at most {:.0} % of the time",
                HEAT_SHARE * 100.0
            );
        } else {
            println!("error heat map: off");
        }
        self.recolor()
    }

    /// Plays animation `n` (0-based) from its start (`1`–`9`, the Clips
    /// panel).
    fn choose_clip(&mut self, n: usize) -> Result<(), GpuError> {
        if n >= self.scene.clips.len() {
            println!(
                "no animation {}: the scene has {}",
                n + 1,
                self.scene.clips.len()
            );
            return Ok(());
        }
        self.clip = Some(n);
        self.options.mix = None;
        self.fades = Default::default();
        self.time = 0.0;
        self.restage()?;
        println!(
            "animation {n}: {}",
            self.scene.clips[n].name.as_deref().unwrap_or("(unnamed)")
        );
        Ok(())
    }

    /// Rebuilds the GPU stage (clip, wrap, samples or skinning changed)
    /// and restores the placements' colours.
    fn restage(&mut self) -> Result<(), GpuError> {
        if let Some(mut r) = self.running.take() {
            let rebuilt = self.rebuild(&mut r);
            self.running = Some(r);
            rebuilt?;
        }
        self.recolor()
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.running.is_some() {
            return;
        }
        match self.start(el) {
            Ok(r) => {
                r.window.request_redraw();
                self.running = Some(r);
                println!("{CONTROLS}");
                if let Some(c) = self.options.camera
                    && let Err(e) = self.use_camera(Some(c))
                {
                    self.fail(el, e.into());
                }
            }
            Err(e) => self.fail(el, e),
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        // The panels see every event first; what they take for themselves
        // (a press on a panel, typing into the search) the scene does not.
        let mut taken = false;
        if self.ui
            && let Some(r) = self.running.as_mut()
            && let Some(o) = r.overlay.as_mut()
        {
            taken = o.on_event(&r.window, &event);
            // For the mouse, egui answers from the pointer of its last
            // frame; where the pointer is now decides: on a panel, on a
            // popup of one, or dragging one of their widgets.
            if matches!(
                event,
                WindowEvent::MouseInput { .. } | WindowEvent::MouseWheel { .. }
            ) {
                let at = self.cursor.as_vec2() / o.pixels_per_point();
                taken = o.takes_pointer_at(egui::pos2(at.x, at.y))
                    || self.panels.covers(egui::pos2(at.x, at.y));
            }
        }
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::DroppedFile(path) => {
                if let Err(e) = self.dropped(&path) {
                    self.fail(el, e.into());
                }
            }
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
            } if event.state == ElementState::Pressed && !is_synthetic && !taken => {
                // One screenshot per press, however long it is held.
                let shot =
                    matches!(&event.logical_key, Key::Character(c) if c.eq_ignore_ascii_case("p"));
                if !(shot && event.repeat) {
                    self.key(el, &event.logical_key)
                }
            }
            WindowEvent::MouseInput { state, .. } if taken && state == ElementState::Pressed => {}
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
                        r.take_control();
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
                        r.take_control();
                        r.camera.pan(delta.x, delta.y, h);
                    } else if self.right {
                        r.take_control();
                        r.camera.zoom(-delta.y / 40.0);
                    }
                }
            }
            WindowEvent::MouseWheel { delta, .. } if !taken => {
                let steps = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y as f64,
                    MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                };
                if let Some(r) = self.running.as_mut() {
                    r.take_control();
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

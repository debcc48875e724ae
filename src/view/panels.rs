//! The window's panels (egui): the timeline along the bottom; on the left
//! the clips, the view's controls and the hierarchy with its search; on
//! the right the statistics and the selection's transforms and error. They
//! read a [`Model`] of the window's state and answer with [`Action`]s,
//! which the window applies as it does its keys.

use std::collections::{HashSet, VecDeque};

use egui::{Color32, RichText};

pub(super) use super::text::{matrix_rows, mono};
use super::text::{matrix_text, mono_fit, rotation_text, v3};
use glam::{DAffine3, DQuat};

use crate::{
    anim::{Wrap, wrap_time},
    camera::TrackballMode,
    compare::SlotErrors,
    flat::{Flat, ROOT},
    gpu::{draw::Drawn, present::PassTimes},
    math::rotation::{EulerFrame, EulerOrder},
    scene::Scene,
    skin::Skinning,
};

/// Seconds of frame times the stats panel's graph shows.
const GRAPH_SECONDS: f64 = 5.0;
/// Search results listed at most.
const MAX_HITS: usize = 1000;

/// The selection as the panel shows it ([`crate::headless::slot_check`]).
pub(super) struct Selected {
    pub slot: usize,
    pub path: String,
    pub time: f64,
    pub local: DAffine3,
    pub gpu: DAffine3,
    pub reference: DAffine3,
    pub errors: SlotErrors,
}

/// What the panels show: the window's state this frame.
pub(super) struct Model<'a> {
    pub scene: &'a Scene,
    pub flat: &'a Flat,
    pub clip: Option<usize>,
    pub time: f64,
    pub paused: bool,
    pub speed: f64,
    pub wrap: Wrap,
    pub trackball: TrackballMode,
    pub samples: u32,
    /// Sample counts the device can draw with.
    pub sample_choices: Vec<u32>,
    pub impostors_below: f32,
    pub skinning: Skinning,
    /// The skin-drawn pass is on (`S`).
    pub skin_drawn: bool,
    pub shading: crate::mesh::Shading,
    pub heat: bool,
    pub times: Option<PassTimes>,
    pub drawn: Option<Drawn>,
    /// Placements with a mesh (drawn, as impostors or culled).
    pub instances: u64,
    pub selected: Option<&'a Selected>,
    /// The scene camera looked through, if any (else the orbit camera).
    pub camera: Option<u32>,
    /// The last file that failed to open, and why.
    pub load_error: Option<&'a str>,
    /// The blended layers playing, if any.
    pub mix: Option<&'a crate::bind::mix::MixSpec>,
    /// A locomotion grid's controls (its speed factor, its events).
    pub control: Option<&'a crate::bind::control::Control>,
    /// Its planted feet's lock, if on.
    pub foot_lock: Option<&'a crate::bind::foot_lock::FootLock>,
    /// CPU milliseconds the last UI frame took to build, tessellate and
    /// upload.
    pub ui_cpu_ms: f64,
}

/// A change the panels ask of the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Action {
    /// Show global time `t`; `done`: the scrubber was let go (or clicked).
    Seek {
        t: f64,
        done: bool,
    },
    Pause(bool),
    Speed(f64),
    Wrap(Wrap),
    Clip(usize),
    /// Crossfade from what plays to a clip over [`FADE_SECONDS`]; `sync`:
    /// matching strides.
    Crossfade {
        to: usize,
        sync: bool,
    },
    /// Crossfade the selected placement alone to a clip.
    FadeSelection(usize),
    Trackball(TrackballMode),
    Samples(u32),
    Impostors(f32),
    /// Light materials as authored or flat.
    Shading(crate::mesh::Shading),
    Skinning(Skinning),
    Heat(bool),
    /// Look through a scene camera, or the orbit camera (`None`).
    Camera(Option<u32>),
    /// Open another scene of the file shown.
    Scene(usize),
    Select(usize),
    /// The locomotion crowd's speed factor from now on.
    CrowdSpeed(f64),
    /// The selected placement fades to a clip (stopping), or back to
    /// walking (`None`), over [`FADE_SECONDS`].
    Give(Option<u32>),
    /// A locomotion grid's planted feet locked (foot IK) or not.
    FootLock(bool),
}

/// How the selection panel writes its local rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Repr {
    Quaternion,
    Euler(EulerOrder, EulerFrame),
    AxisAngle,
    RotationVector,
    Matrix,
}

impl Repr {
    fn label(self) -> String {
        match self {
            Repr::Quaternion => "quaternion (x, y, z, w)".into(),
            Repr::Euler(o, f) => format!("Euler {o:?} {}", frame_name(f)),
            Repr::AxisAngle => "axis-angle".into(),
            Repr::RotationVector => "rotation vector".into(),
            Repr::Matrix => "matrix".into(),
        }
    }

    fn all() -> Vec<Repr> {
        let mut v = vec![Repr::Quaternion];
        for f in [EulerFrame::Intrinsic, EulerFrame::Extrinsic] {
            v.extend(EulerOrder::ALL.iter().map(|&o| Repr::Euler(o, f)));
        }
        v.extend([Repr::AxisAngle, Repr::RotationVector, Repr::Matrix]);
        v
    }
}

fn frame_name(f: EulerFrame) -> &'static str {
    match f {
        EulerFrame::Intrinsic => "intrinsic",
        EulerFrame::Extrinsic => "extrinsic",
    }
}

/// The hierarchy panel's tree: children lists built when it is first
/// shown (one pass over the parents), the rows of the expanded nodes only,
/// and a list that lays out only the rows in view, so a 2M-node crowd
/// opens at once.
#[derive(Default)]
struct Tree {
    built: bool,
    /// Children of slot `s`: `children[start[s]..start[s + 1]]`.
    start: Vec<u32>,
    children: Vec<u32>,
    roots: Vec<u32>,
    expanded: HashSet<u32>,
    /// Visible rows: (slot, depth).
    rows: Vec<(u32, u32)>,
    /// A row to scroll to on the next frame (a selection made elsewhere).
    scroll_to: Option<usize>,
}

impl Tree {
    fn build(&mut self, parent: &[u32]) {
        let n = parent.len();
        let mut count = vec![0u32; n + 1];
        for &p in parent {
            if p != ROOT {
                count[p as usize + 1] += 1;
            }
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        self.children = vec![0; count[n] as usize];
        self.roots.clear();
        for (s, &p) in parent.iter().enumerate() {
            if p == ROOT {
                self.roots.push(s as u32);
            } else {
                self.children[fill[p as usize] as usize] = s as u32;
                fill[p as usize] += 1;
            }
        }
        self.start = count;
        self.built = true;
        self.relayout();
    }

    fn kids(&self, s: u32) -> &[u32] {
        &self.children[self.start[s as usize] as usize..self.start[s as usize + 1] as usize]
    }

    fn relayout(&mut self) {
        let mut rows = Vec::new();
        let mut stack: Vec<(u32, u32)> = self.roots.iter().rev().map(|&r| (r, 0)).collect();
        while let Some((s, d)) = stack.pop() {
            rows.push((s, d));
            if self.expanded.contains(&s) {
                stack.extend(self.kids(s).iter().rev().map(|&c| (c, d + 1)));
            }
        }
        self.rows = rows;
    }

    /// Expands the ancestors of `slot` and scrolls to it.
    fn reveal(&mut self, parent: &[u32], slot: usize) {
        if !self.built {
            return;
        }
        let mut p = parent[slot];
        while p != ROOT {
            self.expanded.insert(p);
            p = parent[p as usize];
        }
        self.relayout();
        self.scroll_to = self.rows.iter().position(|&(s, _)| s as usize == slot);
    }
}

/// How long the Clips panel's crossfades take.
pub(super) const FADE_SECONDS: f64 = 0.5;

pub(super) struct Panels {
    /// Whether the Clips panel's crossfades synchronise strides.
    fade_sync: bool,
    /// (seconds since the window opened, frame milliseconds).
    frame_ms: VecDeque<(f64, f64)>,
    /// Frames per second the timeline counts frames at.
    frame_rate: f64,
    repr: Repr,
    tree: Tree,
    search: String,
    /// The search the hits are for, the hit slots, and whether there were
    /// more than [`MAX_HITS`].
    hits: Option<(String, Vec<u32>, bool)>,
    shown_selection: Option<usize>,
    /// Where the panels were drawn last frame, in points.
    rects: Vec<egui::Rect>,
}

impl Panels {
    pub fn new() -> Panels {
        Panels {
            fade_sync: false,
            frame_ms: VecDeque::new(),
            frame_rate: 30.0,
            repr: Repr::Quaternion,
            tree: Tree::default(),
            search: String::new(),
            hits: None,
            shown_selection: None,
            rects: Vec::new(),
        }
    }

    /// Adds one frame's time to the stats panel's graph.
    pub fn frame_time(&mut self, at: f64, ms: f64) {
        self.frame_ms.push_back((at, ms));
        while self
            .frame_ms
            .front()
            .is_some_and(|&(t, _)| t < at - GRAPH_SECONDS)
        {
            self.frame_ms.pop_front();
        }
    }

    /// Whether point `p` (in points) is on a panel: a press there is the
    /// panel's, even before egui has seen the pointer over it.
    pub fn covers(&self, p: egui::Pos2) -> bool {
        self.rects.iter().any(|r| r.contains(p))
    }

    pub fn show(&mut self, ui: &mut egui::Ui, m: &Model) -> Vec<Action> {
        let mut actions = Vec::new();
        if m.selected.map(|s| s.slot) != self.shown_selection {
            self.shown_selection = m.selected.map(|s| s.slot);
            if let Some(s) = m.selected {
                self.tree.reveal(&m.flat.parent, s.slot);
            }
        }
        let mut rects = Vec::new();
        let timeline =
            egui::Panel::bottom("timeline").show(ui, |ui| self.timeline(ui, m, &mut actions));
        rects.push(timeline.response.rect);
        let left = egui::Panel::left("scene")
            .resizable(true)
            .default_size(270.0)
            .show(ui, |ui| {
                egui::CollapsingHeader::new("Clips")
                    .default_open(true)
                    .show(ui, |ui| {
                        super::clips_panel::clips(ui, m, &mut self.fade_sync, &mut actions)
                    });
                egui::CollapsingHeader::new("Layers")
                    .default_open(m.mix.is_some())
                    .show(ui, |ui| super::clips_panel::layers(ui, m, &mut actions));
                egui::CollapsingHeader::new("View")
                    .default_open(true)
                    .show(ui, |ui| controls(ui, m, &mut actions));
                egui::CollapsingHeader::new("Hierarchy")
                    .default_open(true)
                    .show(ui, |ui| self.hierarchy(ui, m, &mut actions));
            });
        rects.push(left.response.rect);
        let right = egui::Panel::right("inspector")
            .resizable(true)
            .default_size(330.0)
            .show(ui, |ui| {
                egui::ScrollArea::both()
                    .id_salt("inspector")
                    .show(ui, |ui| {
                        egui::CollapsingHeader::new("Stats")
                            .default_open(true)
                            .show(ui, |ui| self.stats(ui, m));
                        egui::CollapsingHeader::new("Selection")
                            .default_open(true)
                            .show(ui, |ui| self.selection(ui, m));
                    });
            });
        rects.push(right.response.rect);
        self.rects = rects;
        actions
    }

    fn timeline(&mut self, ui: &mut egui::Ui, m: &Model, actions: &mut Vec<Action>) {
        // A locomotion crowd runs on the global clock: the timeline spans
        // its schedule's period (or its events and 10 s more).
        let (duration, shown) = match m.control {
            Some(c) => {
                let d = c.repeat.unwrap_or_else(|| {
                    c.events.iter().map(|e| e.at + e.fade).fold(0.0, f64::max) + 10.0
                });
                (d, m.time.rem_euclid(d))
            }
            None => {
                let d = m
                    .clip
                    .and_then(|c| m.scene.clips.get(c))
                    .map_or(0.0, |c| c.duration);
                (d, wrap_time(m.time, d, m.wrap))
            }
        };
        let mut t = shown;
        ui.spacing_mut().slider_width = ui.available_width();
        let scrub = ui.add_enabled(
            duration > 0.0,
            egui::Slider::new(&mut t, 0.0..=duration.max(1e-9)).show_value(false),
        );
        if scrub.changed() || scrub.drag_stopped() {
            actions.push(Action::Seek {
                t,
                done: !scrub.dragged(),
            });
        }
        ui.horizontal(|ui| {
            let label = if m.paused { "▶ play" } else { "⏸ pause" };
            if ui.button(label).on_hover_text("space").clicked() {
                actions.push(Action::Pause(!m.paused));
            }
            mono(
                ui,
                format!(
                    "t {shown:7.3} s / {duration:.3} s · frame {}",
                    (shown * self.frame_rate).floor() as i64
                ),
            );
            ui.label("at");
            ui.add(
                egui::DragValue::new(&mut self.frame_rate)
                    .range(1.0..=240.0)
                    .suffix(" fps"),
            );
            ui.separator();
            let mut speed = m.speed;
            ui.label("speed");
            if ui
                .add(
                    egui::DragValue::new(&mut speed)
                        .range(-16.0..=16.0)
                        .speed(0.05)
                        .suffix("×"),
                )
                .changed()
            {
                actions.push(Action::Speed(speed));
            }
            ui.separator();
            let mut wrap = m.wrap;
            egui::ComboBox::from_id_salt("wrap")
                .selected_text(wrap_name(wrap))
                .show_ui(ui, |ui| {
                    for w in [Wrap::Loop, Wrap::Clamp, Wrap::PingPong] {
                        ui.selectable_value(&mut wrap, w, wrap_name(w));
                    }
                });
            if wrap != m.wrap {
                actions.push(Action::Wrap(wrap));
            }
            ui.separator();
            ui.weak("U hides the panels · H lists the keys");
        });
    }

    fn stats(&mut self, ui: &mut egui::Ui, m: &Model) {
        let recent: Vec<f64> = self.frame_ms.iter().map(|&(_, ms)| ms).collect();
        let mean = recent.iter().sum::<f64>() / recent.len().max(1) as f64;
        ui.label(format!(
            "{:.1} fps ({mean:.1} ms a frame, over the last {GRAPH_SECONDS:.0} s)",
            1e3 / mean.max(1e-9)
        ));
        frame_graph(ui, &self.frame_ms);
        match m.times {
            Some(t) => {
                mono(
                    ui,
                    format!(
                        "GPU  sample    {:7.3} ms\n     propagate {:7.3} ms\n     draw      {:7.3} ms\n     UI        {}",
                        t.sample_ms,
                        t.propagate_ms,
                        t.draw_ms,
                        t.ui_ms.map_or("n/a".into(), |ms| format!("{ms:7.3} ms")),
                    ),
                );
            }
            None => {
                ui.label("GPU times: no timestamps on this device");
            }
        }
        mono(ui, format!("CPU  UI        {:7.3} ms", m.ui_cpu_ms));
        mono(
            ui,
            format!(
                "nodes {}  placements {}  levels {}",
                m.flat.len(),
                m.flat.placements,
                m.flat.levels()
            ),
        );
        if let Some(d) = m.drawn {
            let drawn = d.full + d.simplified + d.impostors;
            mono(
                ui,
                format!(
                    "drawn {}  (full {}, simplified {})\nimpostors {}  culled {}\ntriangles {}  vertices {}",
                    d.full + d.simplified,
                    d.full,
                    d.simplified,
                    d.impostors,
                    m.instances.saturating_sub(drawn),
                    d.triangles,
                    d.vertices
                ),
            );
            if d.skin_drawn > 0 {
                mono(
                    ui,
                    match m.skin_drawn {
                        true => format!("skinned once {} vertices (S)", d.skin_drawn),
                        false => "skinned in the vertex shader (S)".into(),
                    },
                );
            }
        }
    }

    fn selection(&mut self, ui: &mut egui::Ui, m: &Model) {
        let Some(s) = m.selected else {
            ui.label("Click a placement, or a node in the hierarchy.");
            return;
        };
        ui.label(RichText::new(&s.path).strong());
        ui.label(format!(
            "slot {} · at t = {:.4} s · F frames it",
            s.slot, s.time
        ));
        let (scale, q, t) = s.local.to_scale_rotation_translation();
        let q: DQuat = q.normalize();
        ui.label("local transform");
        mono(
            ui,
            format!("translation {}\nscale       {}", v3(t), v3(scale)),
        );
        egui::ComboBox::from_id_salt("rotation as")
            .selected_text(self.repr.label())
            .height(400.0)
            .show_ui(ui, |ui| {
                for r in Repr::all() {
                    let label = r.label();
                    ui.selectable_value(&mut self.repr, r, label);
                }
            });
        mono_fit(ui, rotation_text(q, self.repr));
        ui.label("world, GPU");
        mono_fit(ui, matrix_text(&s.gpu));
        ui.label("world, f64 reference");
        mono_fit(ui, matrix_text(&s.reference));
        let e = &s.errors;
        let ratio = e.ratio();
        mono(
            ui,
            format!(
                "position {:.3e} (tol {:.3e})\nangle    {:.3e} rad (tol {:.3e})\nscale    {:.3e} (tol {:.3e})",
                e.position, e.position_tol, e.rotation, e.rotation_tol, e.scale, e.scale_tol
            ),
        );
        let color = if ratio < 1.0 {
            Color32::from_rgb(90, 200, 90)
        } else {
            Color32::from_rgb(230, 70, 60)
        };
        ui.colored_label(color, format!("{ratio:.3} of its tolerance"));
    }

    fn hierarchy(&mut self, ui: &mut egui::Ui, m: &Model, actions: &mut Vec<Action>) {
        if !self.tree.built {
            self.tree.build(&m.flat.parent);
            if let Some(s) = m.selected {
                self.tree.reveal(&m.flat.parent, s.slot);
            }
        }
        ui.horizontal(|ui| {
            ui.label("search");
            ui.add(egui::TextEdit::singleline(&mut self.search).hint_text("node name"));
        });
        let query = self.search.trim().to_string();
        let selected = m.selected.map(|s| s.slot);
        let row_height = ui.text_style_height(&egui::TextStyle::Body) + 2.0;
        if !query.is_empty() {
            if self.hits.as_ref().is_none_or(|h| h.0 != query) {
                let (hits, more) = search(m.scene, m.flat, &query);
                self.hits = Some((query.clone(), hits, more));
            }
            let (_, hits, more) = self.hits.as_ref().expect("set above");
            ui.label(format!(
                "{}{} matches",
                hits.len(),
                if *more { "+ (the first)" } else { "" }
            ));
            egui::ScrollArea::vertical()
                .id_salt("hits")
                .auto_shrink([false, false])
                .show_rows(ui, row_height, hits.len(), |ui, range| {
                    for &s in &hits[range] {
                        let s = s as usize;
                        let name = m.flat.short_path(m.scene, s);
                        if ui
                            .selectable_label(selected == Some(s), format!("{name}  ({s})"))
                            .clicked()
                        {
                            actions.push(Action::Select(s));
                        }
                    }
                });
            return;
        }
        let mut area = egui::ScrollArea::vertical()
            .id_salt("tree")
            .auto_shrink([false, false]);
        if let Some(row) = self.tree.scroll_to.take() {
            let spacing = ui.spacing().item_spacing.y;
            area =
                area.vertical_scroll_offset((row as f32 - 3.0).max(0.0) * (row_height + spacing));
        }
        let mut toggled = None;
        area.show_rows(ui, row_height, self.tree.rows.len(), |ui, range| {
            for &(s, depth) in &self.tree.rows[range] {
                ui.horizontal(|ui| {
                    ui.add_space(depth as f32 * 12.0);
                    let kids = self.tree.kids(s).len();
                    if kids > 0 {
                        let open = self.tree.expanded.contains(&s);
                        if ui
                            .small_button(if open { "-" } else { "+" })
                            .on_hover_text(format!("{kids} children"))
                            .clicked()
                        {
                            toggled = Some(s);
                        }
                    } else {
                        ui.add_space(16.0);
                    }
                    let name = m.flat.slot_name(m.scene, s as usize);
                    if ui
                        .selectable_label(selected == Some(s as usize), name)
                        .clicked()
                    {
                        actions.push(Action::Select(s as usize));
                    }
                });
            }
        });
        if let Some(s) = toggled {
            if !self.tree.expanded.remove(&s) {
                self.tree.expanded.insert(s);
            }
            self.tree.relayout();
        }
    }
}

/// A scene camera's name in the View panel.
fn camera_name(m: &Model, c: Option<u32>) -> String {
    match c {
        None => "orbit (trackball)".into(),
        Some(i) => match &m.scene.cameras[i as usize].name {
            Some(n) => format!("{i}: {n}"),
            None => format!("camera {i}"),
        },
    }
}

fn controls(ui: &mut egui::Ui, m: &Model, actions: &mut Vec<Action>) {
    if let Some(e) = m.load_error {
        ui.colored_label(egui::Color32::from_rgb(255, 120, 90), e);
    }
    egui::Grid::new("controls").num_columns(2).show(ui, |ui| {
        if let Some((shown, count)) = m.scene.scene_index.filter(|s| s.1 > 1) {
            ui.label("scene");
            let mut chosen = shown;
            egui::ComboBox::from_id_salt("scene")
                .selected_text(format!("{shown} of {count}"))
                .show_ui(ui, |ui| {
                    for i in 0..count {
                        ui.selectable_value(&mut chosen, i, format!("scene {i}"));
                    }
                });
            if chosen != shown {
                actions.push(Action::Scene(chosen));
            }
            ui.end_row();
        }
        if !m.scene.cameras.is_empty() {
            ui.label("camera");
            let mut chosen = m.camera;
            egui::ComboBox::from_id_salt("camera")
                .selected_text(camera_name(m, chosen))
                .show_ui(ui, |ui| {
                    let all =
                        std::iter::once(None).chain((0..m.scene.cameras.len() as u32).map(Some));
                    for c in all {
                        ui.selectable_value(&mut chosen, c, camera_name(m, c));
                    }
                });
            if chosen != m.camera {
                actions.push(Action::Camera(chosen));
            }
            ui.end_row();
        }
        ui.label("trackball");
        let mut mode = m.trackball;
        egui::ComboBox::from_id_salt("trackball")
            .selected_text(format!("{mode:?}"))
            .show_ui(ui, |ui| {
                for t in [
                    TrackballMode::Seed,
                    TrackballMode::Arcball,
                    TrackballMode::Bell,
                ] {
                    ui.selectable_value(&mut mode, t, format!("{t:?}"));
                }
            });
        if mode != m.trackball {
            actions.push(Action::Trackball(mode));
        }
        ui.end_row();
        ui.label("MSAA");
        let mut samples = m.samples;
        egui::ComboBox::from_id_salt("msaa")
            .selected_text(format!("{samples}×"))
            .show_ui(ui, |ui| {
                for &n in &m.sample_choices {
                    ui.selectable_value(&mut samples, n, format!("{n}×"));
                }
            });
        if samples != m.samples {
            actions.push(Action::Samples(samples));
        }
        ui.end_row();
        ui.label("impostors below");
        let mut below = m.impostors_below;
        if ui
            .add(egui::Slider::new(&mut below, 0.0..=64.0).suffix(" px"))
            .changed()
        {
            actions.push(Action::Impostors(below));
        }
        ui.end_row();
        ui.label("shading");
        let mut shading = m.shading;
        egui::ComboBox::from_id_salt("shading")
            .selected_text(shading.name())
            .show_ui(ui, |ui| {
                for s in [crate::mesh::Shading::Pbr, crate::mesh::Shading::Flat] {
                    ui.selectable_value(&mut shading, s, s.name());
                }
            });
        if shading != m.shading {
            actions.push(Action::Shading(shading));
        }
        ui.end_row();
        if !m.scene.skins.is_empty() {
            ui.label("skinning");
            let mut skinning = m.skinning;
            egui::ComboBox::from_id_salt("skinning")
                .selected_text(skinning.name())
                .show_ui(ui, |ui| {
                    for k in [Skinning::Linear, Skinning::DualQuaternion] {
                        ui.selectable_value(&mut skinning, k, k.name());
                    }
                });
            if skinning != m.skinning {
                actions.push(Action::Skinning(skinning));
            }
            ui.end_row();
        }
        ui.label("error heat map");
        let mut heat = m.heat;
        if ui.checkbox(&mut heat, "E").changed() {
            actions.push(Action::Heat(heat));
        }
        ui.end_row();
    });
}

fn wrap_name(w: Wrap) -> &'static str {
    match w {
        Wrap::Loop => "loop",
        Wrap::Clamp => "clamp",
        Wrap::PingPong => "ping-pong",
    }
}

/// Slots whose node's name contains `query` (ignoring case): the names of
/// the scene's nodes are matched once, then the slots of the matching
/// nodes listed, at most [`MAX_HITS`] of them.
fn search(scene: &Scene, flat: &Flat, query: &str) -> (Vec<u32>, bool) {
    let q = query.to_lowercase();
    let matching: Vec<bool> = scene
        .nodes
        .iter()
        .enumerate()
        .map(|(i, n)| {
            n.name
                .as_deref()
                .map_or_else(|| format!("#{i}"), str::to_lowercase)
                .contains(&q)
        })
        .collect();
    let mut hits = Vec::new();
    for (s, src) in flat.source.iter().enumerate() {
        if src.cell == crate::flat::NOT_A_CELL && matching[src.node as usize] {
            if hits.len() == MAX_HITS {
                return (hits, true);
            }
            hits.push(s as u32);
        }
    }
    (hits, false)
}

fn frame_graph(ui: &mut egui::Ui, samples: &VecDeque<(f64, f64)>) {
    let width = ui.available_width();
    let (rect, _) = ui.allocate_exact_size(egui::vec2(width, 60.0), egui::Sense::hover());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, Color32::from_black_alpha(120));
    let Some(&(last, _)) = samples.back() else {
        return;
    };
    let top = samples.iter().map(|&(_, ms)| ms).fold(1.0, f64::max) * 1.1;
    let points: Vec<egui::Pos2> = samples
        .iter()
        .map(|&(t, ms)| {
            let x = rect.right() - ((last - t) / GRAPH_SECONDS) as f32 * rect.width();
            let y = rect.bottom() - (ms / top) as f32 * rect.height();
            egui::pos2(x, y)
        })
        .collect();
    painter.add(egui::Shape::line(
        points,
        egui::Stroke::new(1.0, Color32::from_rgb(120, 200, 255)),
    ));
    painter.text(
        rect.left_top() + egui::vec2(4.0, 2.0),
        egui::Align2::LEFT_TOP,
        format!("{top:.0} ms"),
        egui::FontId::monospace(10.0),
        Color32::GRAY,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tree_lists_expanded_children_only_and_reveals_a_deep_slot() {
        // 0 → 1, 2; 1 → 3; 3 → 4 (level order).
        let parent = [ROOT, 0, 0, 1, 3];
        let mut tree = Tree::default();
        tree.build(&parent);
        assert_eq!(tree.rows, vec![(0, 0)], "only the root is shown at first");
        tree.expanded.insert(0);
        tree.relayout();
        assert_eq!(tree.rows, vec![(0, 0), (1, 1), (2, 1)]);
        tree.reveal(&parent, 4);
        assert_eq!(
            tree.rows,
            vec![(0, 0), (1, 1), (3, 2), (4, 3), (2, 1)],
            "revealing slot 4 expands 0, 1 and 3"
        );
        assert_eq!(tree.scroll_to, Some(3), "row of slot 4");
    }

    /// A crowd past 2¹⁶ slots (with_crowd(4000): 84,001): the tree holds
    /// every slot once, and revealing the last one expands its chain and
    /// lists only the roots and the expanded children.
    #[test]
    fn the_tree_of_a_crowd_past_two_to_the_sixteen_slots() {
        let scene = crate::scene::builtin::load("crowd")
            .unwrap()
            .with_crowd(4000)
            .unwrap();
        let flat = crate::flat::flatten(&scene);
        let n = flat.parent.len();
        assert!(n > 1 << 16, "{n} slots");
        let mut tree = Tree::default();
        tree.build(&flat.parent);
        assert_eq!(tree.children.len() + tree.roots.len(), n, "every slot once");
        let last = n - 1;
        tree.reveal(&flat.parent, last);
        let mut chain = vec![last as u32];
        while let Some(&p) = chain.last().map(|&s| &flat.parent[s as usize])
            && p != ROOT
        {
            chain.push(p);
        }
        let expected = tree.roots.len()
            + chain[1..]
                .iter()
                .map(|&p| tree.kids(p).len())
                .sum::<usize>();
        assert_eq!(tree.rows.len(), expected, "roots and the chain's children");
        let row = tree.scroll_to.expect("the last slot is shown");
        assert_eq!(tree.rows[row].0 as usize, last);
        assert_eq!(tree.rows[row].1 as usize, chain.len() - 1, "its depth");
    }
}

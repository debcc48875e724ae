//! What the commands share: the animation arguments, loading a scene with
//! the global edits (`--crowd`, `--instances`), a flattened scene with its
//! bound clip, opening and closing the GPU, and the errors that map to exit
//! statuses.

use std::{path::PathBuf, sync::OnceLock};

use crate::{
    anim::{Clip, Wrap},
    bind::{Binding, Keys},
    cpu,
    flat::{self, Flat},
    gpu::{Context, ContextDesc, GpuError},
    math::Affine32,
    scene::{self, LoadOptions, Scene, SceneError, builtin},
};

/// Which clip plays, and when.
#[derive(clap::Args, Debug, Clone)]
pub struct AnimArgs {
    /// Animation to play: index, name, or `none` for the rest pose
    /// (default: the first animation, if any).
    #[arg(long, value_name = "N|NAME|none")]
    pub animation: Option<String>,
    /// Global time in seconds.
    #[arg(long, default_value_t = 0.0, value_name = "T")]
    pub time: f64,
    /// How clip time wraps past its duration (default: the clip's own, loop for glTF).
    #[arg(long, value_enum)]
    pub wrap: Option<Wrap>,
    /// Store the key values compressed: rotations as smallest three (3 × 16
    /// bits), translations as half floats. `validate` then checks against
    /// the authored clip, its tolerance widened by each channel's measured
    /// key error.
    #[arg(long)]
    pub compress_keys: bool,
    #[command(flatten)]
    pub layers: LayerArgs,
}

/// How a check reports and which frames it checks (`validate`,
/// `compare`).
#[derive(clap::Args)]
pub struct CheckArgs {
    /// Multiplies every derived tolerance (see ARCHITECTURE.md).
    #[arg(long, default_value_t = 1.0, value_name = "X")]
    pub tolerance_scale: f64,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Check every frame of a range instead of one time: `A..B` (B
    /// excluded) or `A..=B`, frame numbers at --fps.
    #[arg(long, value_name = "A..B")]
    pub frames: Option<String>,
    /// Frames per second for --frames.
    #[arg(long, default_value_t = 30.0, value_name = "F")]
    pub fps: f64,
}

impl CheckArgs {
    /// `--tolerance-scale`, refused unless positive and finite.
    pub fn scale(&self) -> Result<f64, Failure> {
        let x = self.tolerance_scale;
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(usage(format!(
                "--tolerance-scale must be a positive number, not {x}"
            )))
        }
    }

    /// The times checked: `--frames` at `--fps`, else `time`.
    pub fn times(&self, time: f64) -> Result<Vec<f64>, Failure> {
        Ok(frame_times(self.frames.as_deref(), self.fps, time)?.1)
    }
}

/// The report line of the times checked: one time, or a range of frames.
pub(crate) fn write_times(out: &mut dyn std::io::Write, times: &[f64]) -> std::io::Result<()> {
    if times.len() == 1 {
        writeln!(out, "time: {} s", times[0])
    } else {
        writeln!(
            out,
            "frames: {} from {:.4} s to {:.4} s (per level: the worst over all frames)",
            times.len(),
            times[0],
            times[times.len() - 1]
        )
    }
}

/// Blended layers instead of one clip ([`mix_spec`]).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct LayerArgs {
    /// Blend clips as weighted layers (at most 8 in all), each on its own
    /// clock: CLIP is a name or an index, `@START` starts that layer's
    /// clock at global time START (default 0). Replaces --animation.
    #[arg(long, value_name = "CLIP:WEIGHT[@START][,…]")]
    pub blend: Option<String>,
    /// Additive layers, applied after the others: each clip's pose less its
    /// reference pose (by default its own first key; or REF at its clip
    /// time TIME), times WEIGHT. Without --blend or --crossfade they go on
    /// top of --animation's clip.
    #[arg(long, value_name = "CLIP:WEIGHT[:REF[@TIME]][,…]")]
    pub additive: Option<String>,
    /// How weighted layers combine: slerp (three.js, Bevy: successive
    /// slerps by w/Σw, the rest pose filling below a total weight of 1) or
    /// nlerp (ozz: the normalised weighted sum, the rest pose filling below
    /// a total weight of 0.1).
    #[arg(long, value_enum, default_value = "slerp")]
    pub blend_mode: crate::anim::blend::BlendMode,
    /// Fade from clip FROM to clip TO over DURATION seconds from global time
    /// START: TO's clock starts at START, the weights go linearly from (1, 0)
    /// to (0, 1). With `sync`, TO starts at FROM's normalised phase and both
    /// play at a rate going from FROM's natural one to TO's, so strides stay
    /// matched.
    #[arg(long, value_name = "FROM:TO:START:DURATION[:sync]")]
    pub crossfade: Option<String>,
    /// Limit layers to subtrees: layer LAYER (from 0, in the order --blend,
    /// --crossfade, --additive) moves only node NODE (a name or an index)
    /// and what is below it, in every placement.
    #[arg(long, value_name = "LAYER:NODE[,…]")]
    pub mask: Option<String>,
    /// Per-joint weights (ozz's joint_weights): layer LAYER's weight is
    /// multiplied by W in node NODE's subtree; later entries override
    /// earlier ones, e.g. `1:b_Spine01_02=0.5,1:b_Head_05=1`.
    #[arg(long, value_name = "LAYER:NODE=W[,…]")]
    pub joint_weights: Option<String>,
    /// Root motion: a looping clip whose root travels moves on loop after
    /// loop (each placement's root, the common ancestor of its animated
    /// joints, accumulates the clip's horizontal translation and yaw per
    /// loop) instead of snapping back. Under blended layers, what each
    /// layer's wrap would take back is kept, weighted as the blend weights
    /// it; not for a locomotion grid (it travels by its rings and paths).
    #[arg(long)]
    pub root_motion: bool,
    /// A locomotion grid's planted feet are held where they land (foot
    /// IK, on by default): this turns that off, to compare.
    #[arg(long)]
    pub no_foot_lock: bool,
}

impl LayerArgs {
    /// Whether any layer option is given.
    pub fn blends(&self) -> bool {
        self.blend.is_some() || self.additive.is_some() || self.crossfade.is_some()
    }
}

pub(crate) use super::layers::mix_spec;

/// Gives `binding` root motion (`--root-motion`): exits 2 for a
/// locomotion grid, warns when no clip moves its root.
pub(crate) fn add_root_motion(
    scene: &Scene,
    flat: &flat::Flat,
    binding: &mut Binding,
) -> Result<(), Failure> {
    match crate::bind::root_motion::RootMotion::new(scene, flat, binding) {
        Err(problem) => Err(usage(format!("--root-motion: {problem}"))),
        Ok(None) => {
            eprintln!(
                "warning: --root-motion: no looping clip of {} moves its root; nothing accumulates",
                scene.file.display()
            );
            Ok(())
        }
        Ok(Some(rm)) => {
            binding.root_motion = Some(Box::new(rm));
            Ok(())
        }
    }
}

/// A failed command and the exit status it maps to.
pub struct Failure {
    pub status: u8,
    pub error: anyhow::Error,
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Failure {
        let error = e.into();
        // A scene too large for the device is bad input; any other GPU
        // failure is the machine's.
        let gpu = |g: &GpuError| {
            if matches!(g, GpuError::TooLarge { .. } | GpuError::DeviceMemory { .. }) {
                2
            } else {
                3
            }
        };
        let status = if error.downcast_ref::<SceneError>().is_some() {
            2
        } else if let Some(crate::headless::RenderError::Gpu(g)) =
            error.downcast_ref::<crate::headless::RenderError>()
        {
            gpu(g)
        } else if let Some(crate::headless::RenderError::Camera(_)) =
            error.downcast_ref::<crate::headless::RenderError>()
        {
            // A scene camera whose node cannot place it: the file's fault.
            2
        } else if let Some(crate::view::ViewError::Gpu(g)) =
            error.downcast_ref::<crate::view::ViewError>()
        {
            gpu(g)
        } else if let Some(g) = error.downcast_ref::<GpuError>() {
            gpu(g)
        } else {
            3
        };
        Failure { status, error }
    }
}

/// A bad command-line value: exit status 2.
pub(crate) fn usage(message: String) -> Failure {
    Failure {
        status: 2,
        error: anyhow::anyhow!(message),
    }
}

pub(crate) fn parse_size(s: &str) -> Result<(u32, u32), Failure> {
    let bad = || {
        usage(format!(
            "--size {s:?}: expected WxH, e.g. 1280x720, each 1..=16384"
        ))
    };
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if !(1..=16384).contains(&w) || !(1..=16384).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// The drawing options every drawing command shares.
#[derive(Debug, Clone, Copy)]
pub struct Drawing {
    pub msaa: Option<u32>,
    pub impostors_below: f32,
    pub lod_error: f32,
    pub skinning: crate::skin::Skinning,
    pub shading: crate::mesh::Shading,
    /// Skin drawn placements once per distinct vertex (not
    /// `--skin-in-draw`).
    pub skin_drawn: bool,
    /// `render --color-by error`: the error heat map.
    pub color_by_error: bool,
}

pub(crate) fn parse_pixels(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "expected a number of pixels, 0 or more (such as 8), not `{s}`"
        )),
    }
}

pub(crate) fn parse_msaa(s: &str) -> Result<u32, String> {
    match s.parse::<u32>() {
        Ok(n @ (1 | 2 | 4 | 8)) => Ok(n),
        _ => Err(format!("{s:?} is not 1, 2, 4 or 8")),
    }
}

/// The first frame number and the frame times of `--frames A..B --fps F`,
/// or frame 0 at the single `--time`.
pub(crate) fn frame_times(
    frames: Option<&str>,
    fps: f64,
    time: f64,
) -> Result<(i64, Vec<f64>), Failure> {
    if !time.is_finite() {
        return Err(usage(format!(
            "--time must be a finite number of seconds, not {time}"
        )));
    }
    let Some(spec) = frames else {
        return Ok((0, vec![time]));
    };
    if !(fps.is_finite() && fps > 0.0) {
        return Err(usage(format!("--fps must be a positive number, not {fps}")));
    }
    let bad = || {
        usage(format!(
            "--frames {spec:?}: expected A..B or A..=B with whole frame numbers"
        ))
    };
    let (a, b, inclusive) = match spec.split_once("..=") {
        Some((a, b)) => (a, b, true),
        None => {
            let (a, b) = spec.split_once("..").ok_or_else(bad)?;
            (a, b, false)
        }
    };
    let a: i64 = a.trim().parse().map_err(|_| bad())?;
    let b: i64 = b.trim().parse().map_err(|_| bad())?;
    let end = if inclusive { b + 1 } else { b };
    if end <= a {
        return Err(usage(format!("--frames {spec:?} is empty")));
    }
    const MAX_FRAMES: i64 = 1_000_000;
    if end - a > MAX_FRAMES {
        return Err(usage(format!(
            "--frames {spec:?} has {} frames; at most {MAX_FRAMES}",
            end - a
        )));
    }
    Ok((a, (a..end).map(|f| f as f64 / fps).collect()))
}

/// A progress bar over `frames` frames: `PREFIX [====>   ] 3/10 frames, 2s left`.
pub(crate) fn frames_bar(frames: usize, prefix: &'static str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(frames as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} frames, {eta} left",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(prefix);
    bar
}

/// The clip `--animation` asks for (default: the first, if any).
pub(crate) fn choose_clip(scene: &Scene, arg: Option<&str>) -> Result<Option<usize>, Failure> {
    choose_clip_for(scene, "--animation", arg)
}

/// [`choose_clip`] for option `flag`, named in the messages.
pub(crate) fn choose_clip_for(
    scene: &Scene,
    flag: &str,
    arg: Option<&str>,
) -> Result<Option<usize>, Failure> {
    let n = scene.clips.len();
    match arg {
        None => Ok((n > 0).then_some(0)),
        Some("none") => Ok(None),
        Some(a) => {
            if let Ok(i) = a.parse::<usize>() {
                return if i < n {
                    Ok(Some(i))
                } else {
                    Err(usage(format!(
                        "{flag} {i} is out of range: {} has {n} animations",
                        scene.file.display()
                    )))
                };
            }
            scene
                .clips
                .iter()
                .position(|c| c.name.as_deref() == Some(a))
                .map(Some)
                .ok_or_else(|| {
                    let names: Vec<String> = scene
                        .clips
                        .iter()
                        .enumerate()
                        .map(|(i, c)| format!("{i}: {}", c.name.as_deref().unwrap_or("(unnamed)")))
                        .collect();
                    usage(format!(
                        "{flag} {a:?}: {} has no animation of that name (animations: {})",
                        scene.file.display(),
                        if names.is_empty() {
                            "none".into()
                        } else {
                            names.join(", ")
                        }
                    ))
                })
        }
    }
}

/// A flattened scene with its bound clip, if any.
pub struct Setup<'a> {
    pub scene: &'a Scene,
    pub flat: Flat,
    pub rest32: Vec<Affine32>,
    pub anim: Option<(Binding, &'a Clip)>,
    /// The morphed slots and their weights' keys.
    pub morphs: crate::bind::morph::Morphs,
}

impl Setup<'_> {
    /// Slot `slot`'s morph weights at `t` in f64 and their f32 error
    /// bounds; `None` if it is not morphed.
    pub fn morph_weights_f64(&self, slot: usize, t: f64) -> Option<(Vec<f64>, Vec<f64>)> {
        let i = self.morphs.index(slot)?;
        let binding = self.anim.as_ref().map(|(b, _)| b);
        Some(
            self.morphs
                .weights_f64(self.scene, &self.flat, binding, i, t),
        )
    }

    /// Every morphed slot's weights at `t` in f32, as the GPU samples them
    /// (slice one with `morphs.of`).
    pub fn morph_weights_f32(&self, t: f64) -> Vec<f32> {
        let binding = self.anim.as_ref().map(|(b, _)| b);
        self.morphs.weights_f32(binding, t as f32)
    }
}

/// The latest time a command shows a locomotion grid at: its controls are
/// integrated from 0 s, about 0.2 ms a second for 1,000 cells.
pub const MAX_CONTROL_TIME: f64 = 3600.0;

/// Host bytes a node costs the commands that flatten a scene and run it on
/// the GPU and the CPU (measured peak RSS of `validate` on a 420,000-node
/// crowd: 1,045 bytes a node, lavapipe's device memory included).
pub const HOST_BYTES_PER_NODE: u64 = 1_200;
/// What `info` alone needs a node (measured: 123 bytes a node at 33.5M).
pub const INFO_BYTES_PER_NODE: u64 = 160;

/// Refuses, before any allocation, a scene whose expansion needs more host
/// memory (`per_node` bytes a node) than this machine has available
/// (`MemAvailable` of /proc/meminfo; no check where that is unknown).
pub fn check_host_memory(scene: &Scene, per_node: u64) -> Result<(), Failure> {
    let nodes = scene::graph::validate(scene)?;
    let need = nodes.saturating_mul(per_node);
    if let Some(available) = host_memory_available()
        && need > available
    {
        return Err(usage(format!(
            "{}: the scene expands to {nodes} nodes, which need about {:.1} GB of host memory (~{per_node} bytes a node); this machine has {:.1} GB available",
            scene.file.display(),
            need as f64 / 1e9,
            available as f64 / 1e9
        )));
    }
    Ok(())
}

/// `MemAvailable` in bytes, where the OS reports it (`ORRERY_HOST_MEMORY`,
/// in bytes, stands in for it: the tests' hook).
fn host_memory_available() -> Option<u64> {
    if let Some(v) = std::env::var("ORRERY_HOST_MEMORY")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        return Some(v);
    }
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

impl<'a> Setup<'a> {
    pub fn new(scene: &'a Scene, args: &AnimArgs) -> Result<Setup<'a>, Failure> {
        check_host_memory(scene, HOST_BYTES_PER_NODE)?;
        let flat = flat::flatten(scene);
        let rest32 = cpu::locals_f32(&flat.local);
        let mix = mix_spec(scene, args.animation.as_deref(), &args.layers)?;
        let keys = if args.compress_keys {
            Keys::Compressed
        } else {
            Keys::Full
        };
        let anim = match (mix, choose_clip(scene, args.animation.as_deref())?) {
            (Some(m), _) => {
                let (binding, warnings) = Binding::mixed(scene, &flat, &m, args.wrap, keys)?;
                for w in warnings {
                    eprintln!("warning: {w}");
                }
                let clip = &scene.clips[binding.clip];
                Some((binding, clip))
            }
            (None, Some(i)) => {
                let clip = &scene.clips[i];
                let (binding, warnings) = Binding::with_keys(scene, &flat, i, args.wrap, keys)?;
                for w in warnings {
                    eprintln!("warning: {w}");
                }
                Some((binding, clip))
            }
            (None, None) => None,
        };
        let mut anim = anim;
        match anim.as_mut() {
            // A locomotion grid's feet lock unless told not to.
            Some((b, _)) if b.travel.is_some() && !args.layers.no_foot_lock => {
                if let Err(why) = b.lock_feet(scene, &flat) {
                    eprintln!("warning: {}: {why}", scene.file.display());
                }
            }
            Some((b, _)) if b.travel.is_some() => {}
            _ if args.layers.no_foot_lock => {
                return Err(usage(
                    "--no-foot-lock: the scene has no locomotion grid whose feet lock".into(),
                ));
            }
            _ => {}
        }
        if args.layers.root_motion {
            match anim.as_mut() {
                Some((b, _)) => add_root_motion(scene, &flat, b)?,
                None => {
                    return Err(usage("--root-motion: the scene plays no animation".into()));
                }
            }
        }
        let morphs = crate::bind::morph::Morphs::new(scene, &flat, anim.as_ref().map(|(b, _)| b))?;
        let setup = Setup {
            scene,
            flat,
            rest32,
            anim,
            morphs,
        };
        setup.check_times(&[args.time])?;
        Ok(setup)
    }

    /// Refuses times a locomotion grid's controls, or blended layers' root
    /// motion, cannot reach promptly: both are integrated from 0 s
    /// (`bind::control`, `bind::root_motion::blended`), at most
    /// [`MAX_CONTROL_TIME`] seconds either way.
    pub fn check_times(&self, times: &[f64]) -> Result<(), Failure> {
        let b = self.anim.as_ref().map(|(b, _)| b);
        let what = if b.is_some_and(|b| b.travel.is_some()) {
            "its locomotion is"
        } else if b.is_some_and(|b| b.root_motion.as_ref().is_some_and(|r| r.blended.is_some())) {
            "its blended root motion is"
        } else {
            return Ok(());
        };
        match times.iter().find(|&&t| t.abs() > MAX_CONTROL_TIME) {
            Some(t) => Err(usage(format!(
                "{}: {what} integrated from 0 s, so times up to {MAX_CONTROL_TIME} s can be shown; {t} s was asked for",
                self.scene.file.display()
            ))),
            None => Ok(()),
        }
    }

    pub fn locals_f64(&self, t: f64) -> Vec<glam::DAffine3> {
        match &self.anim {
            Some((b, _)) => b.locals_f64(&self.scene.clips, &self.flat, t),
            None => self.flat.local.clone(),
        }
    }

    pub fn locals_f32(&self, t: f64) -> Vec<Affine32> {
        match &self.anim {
            Some((b, _)) => b.locals_f32(&self.rest32, t as f32),
            None => self.rest32.clone(),
        }
    }

    pub fn describe(&self) -> String {
        if let Some((b, _)) = &self.anim
            && let Some(m) = &b.mix
        {
            let layers: Vec<String> = m
                .layers
                .iter()
                .map(|l| {
                    let name = self.scene.clips[l.spec.clip]
                        .name
                        .as_deref()
                        .unwrap_or("(unnamed)");
                    format!(
                        "{}{} {name:?} weight {}",
                        if l.spec.additive.is_some() {
                            "additive "
                        } else {
                            ""
                        },
                        l.spec.clip,
                        if l.spec.weight.from == l.spec.weight.to {
                            format!("{}", l.spec.weight.from)
                        } else {
                            format!(
                                "{}→{} over {}..{} s",
                                l.spec.weight.from,
                                l.spec.weight.to,
                                l.spec.weight.start,
                                l.spec.weight.end
                            )
                        }
                    )
                })
                .collect();
            let lock = b.foot_lock.as_ref().map_or(String::new(), |fl| {
                format!(
                    "; feet locked: {} feet, each a hip and a knee corrected",
                    fl.feet.len()
                )
            });
            return format!(
                "{} blended layers ({:?}: {}; {} animated slots{lock})",
                m.layers.len(),
                m.mode,
                layers.join(", "),
                b.slots.len()
            );
        }
        match &self.anim {
            Some((b, clip)) => format!(
                "animation {} {:?} ({:.3} s, wrap {:?}, {} animated slots)",
                b.clip,
                clip.name.as_deref().unwrap_or("(unnamed)"),
                b.duration,
                b.wrap,
                b.slots.len()
            ),
            None => "rest pose".into(),
        }
    }
}

/// `--crowd` and `--instances`, applied to every scene a command loads.
pub(crate) static SCENE_EDITS: OnceLock<(Option<u64>, Option<u64>)> = OnceLock::new();

pub(crate) fn load(arg: &str, scene_index: Option<usize>) -> Result<Scene, SceneError> {
    let scene = match arg.strip_prefix(builtin::PREFIX) {
        Some(name) => builtin::load(name)?,
        None => scene::load(
            &PathBuf::from(arg),
            &LoadOptions {
                scene: scene_index,
                ..Default::default()
            },
        )?,
    };
    report_warnings(&scene);
    edit_scene(scene)
}

pub(crate) fn edit_scene(mut scene: Scene) -> Result<Scene, SceneError> {
    let (crowd, instances) = SCENE_EDITS.get().copied().unwrap_or_default();
    if let Some(n) = crowd {
        scene = scene.with_crowd(n)?;
    }
    if let Some(n) = instances {
        // Space the copies by the scene's rest-pose size.
        let f = flat::flatten(&scene);
        let w = cpu::propagate_f64(&f.parent, &f.local);
        let spacing = crate::headless::scene_bounds(&scene, &f, &w)
            .map(|(lo, hi)| {
                let d = hi - lo;
                d.x.max(d.z).max(1e-3) * 1.25
            })
            .unwrap_or(1.0);
        let phases = scene.clips.iter().map(|c| c.duration).fold(0.0, f64::max);
        scene = scene.instanced(n, spacing, phases)?;
    }
    Ok(scene)
}

pub(crate) fn report_warnings(scene: &Scene) {
    const SHOWN: usize = 10;
    for w in scene.warnings.iter().take(SHOWN) {
        eprintln!("warning: {w}");
    }
    if scene.warnings.len() > SHOWN {
        eprintln!(
            "warning: … and {} more warnings",
            scene.warnings.len() - SHOWN
        );
    }
}

pub(crate) fn open_gpu(desc: &ContextDesc) -> Result<Context, GpuError> {
    let ctx = Context::new(desc)?;
    eprintln!("device: {}", ctx.info);
    Ok(ctx)
}

/// Fails when the validation layer reported errors during the command.
pub(crate) fn finish_gpu(ctx: Context) -> Result<(), Failure> {
    let watch = ctx.validation_watch();
    drop(ctx);
    let report = watch.report();
    if report.layer_loaded {
        eprintln!(
            "validation: {} errors, {} warnings",
            report.errors, report.warnings
        );
        if report.errors > 0 {
            return Err(anyhow::anyhow!(
                "the validation layer reported {} errors; first: {}",
                report.errors,
                report.messages.first().map(String::as_str).unwrap_or("")
            )
            .into());
        }
    } else if report.requested {
        eprintln!("validation: layer not loaded");
    }
    Ok(())
}

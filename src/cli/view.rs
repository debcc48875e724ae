//! `orrery view [SCENE]`: the interactive window, and its closing summary.

use std::process::ExitCode;

use super::{
    Failure,
    common::{Drawing, choose_clip, edit_scene, load, parse_size},
};
use crate::{
    anim::Wrap,
    flat,
    gpu::ContextDesc,
    scene::{Scene, builtin},
};

/// `orrery view`'s arguments (its help is the subcommand's, in `cli`).
#[derive(clap::Args)]
pub struct Args {
    scene: Option<String>,
    /// glTF scene index (default: the file's default scene).
    #[arg(long = "scene", value_name = "N")]
    scene_index: Option<usize>,
    /// Animation to play: index, name, or `none`.
    #[arg(long, value_name = "N|NAME|none")]
    animation: Option<String>,
    #[arg(long, value_enum)]
    wrap: Option<Wrap>,
    #[command(flatten)]
    layers: super::common::LayerArgs,
    #[arg(long, value_enum, default_value = "fifo")]
    present_mode: crate::gpu::present::PresentMode,
    #[arg(long, value_enum, default_value = "seed")]
    trackball: crate::camera::TrackballMode,
    /// Window size.
    #[arg(long, default_value = "1280x720", value_name = "WxH")]
    size: String,
    /// Close the window after this many seconds.
    #[arg(long, value_name = "SECONDS")]
    quit_after: Option<f64>,
    /// Start without the panels (timeline, clips, view, hierarchy, stats,
    /// selection); `U` shows them.
    #[arg(long)]
    no_ui: bool,
    /// Look through a camera of the glTF file, `gltf:N` or `gltf:NAME`,
    /// placed at its node's GPU world every frame; a drag hands its pose
    /// to the trackball (the View panel lists the cameras).
    #[arg(long, value_name = "gltf:N|gltf:NAME")]
    camera: Option<String>,
    /// Reopen the scene when its file (or a glTF or buffer it reads)
    /// changes, keeping the camera and the time; a file that fails to load
    /// leaves the last good scene, with the error on stderr and in the panel.
    #[arg(long)]
    watch: bool,
}

pub fn exec(desc: &ContextDesc, drawing: Drawing, args: Args) -> Result<ExitCode, Failure> {
    let size = parse_size(&args.size)?;
    let scene = match &args.scene {
        Some(s) => load(s, args.scene_index)?,
        None => edit_scene(builtin::load(builtin::default_name())?)?,
    };
    let mix = super::common::mix_spec(&scene, args.animation.as_deref(), &args.layers)?;
    if let Some(spec) = &args.camera
        && crate::camera::scene_camera_key(spec).is_none()
    {
        return Err(super::common::usage(format!(
            "--camera {spec:?}: the window takes a scene camera, gltf:N or gltf:NAME \
             (the trackball moves its own)"
        )));
    }
    view(
        desc,
        scene,
        (
            args.animation.as_deref(),
            mix,
            args.layers.root_motion,
            !args.layers.no_foot_lock,
        ),
        (
            args.camera
                .as_deref()
                .and_then(crate::camera::scene_camera_key),
            args.watch,
        ),
        args.wrap,
        args.present_mode,
        args.trackball,
        size,
        args.quit_after,
        !args.no_ui,
        drawing,
    )
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn view(
    desc: &ContextDesc,
    scene: Scene,
    (animation, mix, root_motion, foot_lock): (
        Option<&str>,
        Option<crate::bind::mix::MixSpec>,
        bool,
        bool,
    ),
    (camera, watch): (Option<&str>, bool),
    wrap: Option<Wrap>,
    present_mode: crate::gpu::present::PresentMode,
    trackball: crate::camera::TrackballMode,
    size: (u32, u32),
    quit_after: Option<f64>,
    ui: bool,
    drawing: Drawing,
) -> Result<ExitCode, Failure> {
    let clip = match &mix {
        Some(m) => m
            .layers
            .first()
            .map(|l| l.clip)
            .or_else(|| crate::bind::locomotion::first_clip(&scene)),
        None => choose_clip(&scene, animation)?,
    };
    super::common::check_host_memory(&scene, super::common::HOST_BYTES_PER_NODE)?;
    let flat = flat::flatten(&scene);
    let camera = camera
        .map(|key| crate::headless::find_scene_camera(&scene, &flat, key))
        .transpose()
        .map_err(super::common::usage)?
        .map(|(index, _)| index);
    if watch && scene.file.to_string_lossy().starts_with("builtin:") {
        return Err(super::common::usage(
            "--watch: a built-in scene has no file to watch".into(),
        ));
    }
    let options = crate::view::ViewOptions {
        camera,
        watch,
        present_mode,
        trackball,
        size,
        animation: clip,
        mix,
        root_motion,
        foot_lock,
        wrap,
        quit_after,
        samples: drawing.msaa,
        impostors_below: drawing.impostors_below,
        lod_error: drawing.lod_error,
        skinning: drawing.skinning,
        shading: drawing.shading,
        skin_drawn: drawing.skin_drawn,
        ui,
    };
    let summary = crate::view::run(scene, flat, desc.clone(), options)?;
    println!(
        "closed after {} frames in {:.1} s ({:.1} fps) on {}",
        summary.frames,
        summary.seconds,
        summary.frames as f64 / summary.seconds.max(1e-9),
        summary.device
    );
    if let Some(t) = summary.last_times {
        println!(
            "GPU per frame: animate {:.3} ms, propagate {:.3} ms, draw {:.3} ms{}",
            t.sample_ms,
            t.propagate_ms,
            t.draw_ms,
            t.ui_ms
                .map_or(String::new(), |ms| format!(", panels {ms:.3} ms"))
        );
    }
    if let Some((ms, frames)) = summary.ui_cpu {
        println!(
            "panels: {ms:.3} ms of CPU a frame to build, tessellate and upload them (mean of {frames} frames)"
        );
    }
    if let Some((n, ms)) = summary.selection_refreshes {
        println!(
            "selection: its report recomputed {n} times for a new shown time ({ms:.2} ms each)"
        );
    }
    let b = summary.backdrop;
    if b.frames() > 0 {
        let times = |n: u64| match n {
            1 => "once".to_string(),
            n => format!("{n} times"),
        };
        let frames = |n: u64| match n {
            1 => "1 frame".to_string(),
            n => format!("{n} frames"),
        };
        println!(
            "backdrop (clear colour and ground grid): copied into {} of {}, rendered {} when the view came to rest; grid drawn in the pass in {} (the view moving)",
            b.started,
            frames(b.frames()),
            times(b.rendered),
            frames(b.bypassed)
        );
    }
    if summary.validation_loaded {
        eprintln!("validation: {} errors", summary.validation_errors);
        if summary.validation_errors > 0 {
            return Err(anyhow::anyhow!(
                "the validation layer reported {} errors",
                summary.validation_errors
            )
            .into());
        }
    }
    Ok(ExitCode::SUCCESS)
}

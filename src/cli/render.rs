//! `orrery render SCENE -o FILE.png`: one frame offscreen, written
//! atomically, with a summary of what was drawn; with `--frames A..B`, one
//! PNG per frame (`-o DIR/frame_%04d.png`), each written atomically.

use std::{path::PathBuf, process::ExitCode, time::Instant};

use super::{
    Failure,
    common::{
        AnimArgs, Drawing, Setup, finish_gpu, frame_times, load, open_gpu, parse_size, usage,
    },
};
use crate::{camera::Camera, cpu, gpu::ContextDesc};

/// Render one frame offscreen to a PNG.
#[derive(clap::Args)]
pub struct Args {
    scene: String,
    /// Output PNG (written atomically); with --frames a pattern whose
    /// `%d` or `%04d` (any width) becomes the frame number.
    #[arg(short, long, value_name = "FILE.png")]
    output: PathBuf,
    /// Render every frame of a range instead of one time: `A..B` (B
    /// excluded) or `A..=B`, frame numbers at --fps.
    #[arg(long, value_name = "A..B")]
    frames: Option<String>,
    /// Frames per second for --frames.
    #[arg(long, default_value_t = 30.0, value_name = "F")]
    fps: f64,
    /// Image size.
    #[arg(long, default_value = "1280x720", value_name = "WxH")]
    size: String,
    /// glTF scene index (default: the file's default scene).
    #[arg(long = "scene", value_name = "N")]
    scene_index: Option<usize>,
    #[command(flatten)]
    anim: AnimArgs,
    /// Camera: `eye=X,Y,Z;target=X,Y,Z[;up=X,Y,Z]`,
    /// `quat=X,Y,Z,W;distance=D[;target=X,Y,Z]`, or a camera of the glTF
    /// file, `gltf:N` or `gltf:NAME`, placed at its node's GPU world every
    /// frame (default: fit the scene).
    #[arg(long, value_name = "SPEC")]
    camera: Option<String>,
    /// What colours each placement: its own tint, or its GPU error over its
    /// tolerance against the f64 reference (blue 0, yellow 0.5, red ≥ 1;
    /// a legend in the corner).
    #[arg(long, value_enum, default_value = "tint")]
    color_by: ColorBy,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum ColorBy {
    Tint,
    Error,
}

pub fn exec(desc: &ContextDesc, drawing: Drawing, args: Args) -> Result<ExitCode, Failure> {
    let size = parse_size(&args.size)?;
    let drawing = Drawing {
        color_by_error: args.color_by == ColorBy::Error,
        ..drawing
    };
    let given = match args.camera.as_deref() {
        Some(spec) if crate::camera::scene_camera_key(spec).is_none() => {
            Some(Camera::parse(spec).map_err(usage)?)
        }
        _ => None,
    };
    // A sequence's pattern and directory are checked before any work.
    let sequence = match &args.frames {
        Some(spec) => {
            let (first, times) = frame_times(Some(spec), args.fps, args.anim.time)?;
            let pattern = FramePattern::parse(&args.output)?;
            Some((times, pattern, first))
        }
        None => None,
    };
    let scene = load(&args.scene, args.scene_index)?;
    let setup = Setup::new(&scene, &args.anim)?;
    let camera = match args
        .camera
        .as_deref()
        .and_then(crate::camera::scene_camera_key)
    {
        Some(key) => Viewpoint::scene(&setup, key)?,
        None => Viewpoint {
            camera: given,
            follow: None,
        },
    };
    if let Some((times, pattern, first)) = sequence {
        setup.check_times(&times)?;
        let frames = Frames {
            pattern: &pattern,
            first,
            times: &times,
            fps: args.fps,
        };
        render_sequence(desc, &setup, &frames, size, camera, drawing)?;
        return Ok(ExitCode::SUCCESS);
    }
    render(
        desc,
        &setup,
        &args.output,
        size,
        args.anim.time,
        camera,
        drawing,
    )?;
    Ok(ExitCode::SUCCESS)
}

/// What `render` looks through: a camera given, fitted (`None`), or a
/// scene camera and its node's slot (`follow`).
#[derive(Clone, Copy)]
pub(crate) struct Viewpoint {
    pub camera: Option<Camera>,
    pub follow: Option<(u32, usize)>,
}

impl Viewpoint {
    /// The scene camera `--camera gltf:KEY` names.
    fn scene(setup: &Setup, key: &str) -> Result<Viewpoint, Failure> {
        let (index, slot) =
            crate::headless::find_scene_camera(setup.scene, &setup.flat, key).map_err(usage)?;
        let lens = setup.scene.cameras[index as usize].lens;
        let name = setup.scene.cameras[index as usize]
            .name
            .as_ref()
            .map(|n| format!(" {n:?}"))
            .unwrap_or_default();
        println!(
            "camera {index}{name}: {}, at {} (slot {slot}), placed by the GPU's worlds",
            lens.describe(),
            setup.scene.label(setup.flat.source[slot].node)
        );
        Ok(Viewpoint {
            camera: Some(Camera {
                lens: Some(lens),
                ..Camera::new()
            }),
            follow: Some((index, slot)),
        })
    }

    pub(crate) const FIT: Viewpoint = Viewpoint {
        camera: None,
        follow: None,
    };
}

/// An output pattern with one frame-number field: `%d` or `%0Nd`.
pub(crate) struct FramePattern {
    before: String,
    width: usize,
    after: String,
}

impl FramePattern {
    /// Parses `path` and checks that its directory exists and is writable.
    pub(crate) fn parse(path: &std::path::Path) -> Result<FramePattern, Failure> {
        let text = path.to_string_lossy();
        let bad = || {
            usage(format!(
                "-o {text:?}: with --frames the output needs one frame number field, \
                 %d or %04d (any width), e.g. out/frame_%04d.png"
            ))
        };
        let (before, rest) = text.split_once('%').ok_or_else(bad)?;
        let (digits, after) = rest.split_once('d').ok_or_else(bad)?;
        let width = match digits {
            "" => 0,
            d if d.starts_with('0') && d.len() <= 3 => d.parse().map_err(|_| bad())?,
            _ => return Err(bad()),
        };
        if after.contains('%') {
            return Err(bad());
        }
        let pattern = FramePattern {
            before: before.to_string(),
            width,
            after: after.to_string(),
        };
        let sample = pattern.path(0);
        let dir = sample
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(std::path::Path::new("."));
        if !dir.is_dir() {
            return Err(usage(format!(
                "-o {text:?}: the directory {} does not exist",
                dir.display()
            )));
        }
        // Writable: make and remove a file there, before rendering anything.
        let probe = dir.join(format!(".orrery-write-test-{}", std::process::id()));
        match std::fs::File::create(&probe) {
            Ok(_) => {
                let _ = std::fs::remove_file(&probe);
            }
            Err(e) => {
                return Err(usage(format!(
                    "-o {text:?}: cannot write in {}: {e}",
                    dir.display()
                )));
            }
        }
        Ok(pattern)
    }

    pub(crate) fn path(&self, frame: i64) -> PathBuf {
        PathBuf::from(format!(
            "{}{:0width$}{}",
            self.before,
            frame,
            self.after,
            width = self.width
        ))
    }
}

/// A frame sequence: frame `first + i` at `times[i]` goes to `pattern`.
struct Frames<'a> {
    pattern: &'a FramePattern,
    first: i64,
    times: &'a [f64],
    fps: f64,
}

/// Renders `frames` with a progress bar.
fn render_sequence(
    desc: &ContextDesc,
    setup: &Setup,
    frames: &Frames,
    size: (u32, u32),
    viewpoint: Viewpoint,
    drawing: Drawing,
) -> Result<(), Failure> {
    let &Frames {
        pattern,
        first,
        times,
        fps,
    } = frames;
    // One camera for the whole sequence: given, or fitted at its first frame.
    let (camera, bounds) = framing(setup, times[0], size, viewpoint.camera);
    let ctx = open_gpu(desc)?;
    let shot = crate::headless::Shot {
        follow: viewpoint.follow,
        ..shot(&ctx, &camera, bounds, size, times[0], drawing)
    };
    let bar = super::common::frames_bar(times.len(), "rendering");
    let clock = Instant::now();
    let binding = setup.anim.as_ref().map(|(b, _)| b);
    let result = crate::headless::render_frames(
        &ctx,
        setup.scene,
        &setup.flat,
        binding,
        &shot,
        times,
        |i, mut pixels| {
            let path = pattern.path(first + i as i64);
            if drawing.color_by_error {
                crate::headless::heat_legend(&mut pixels, size.0, size.1);
            }
            crate::headless::write_png_atomically(&path, size.0, size.1, &pixels)?;
            bar.inc(1);
            Ok(())
        },
    );
    bar.finish_and_clear();
    let wall = clock.elapsed().as_secs_f64();
    finish_gpu(ctx)?;
    let r = result?;
    let last = first + times.len() as i64 - 1;
    println!(
        "wrote {} frames, {} … {} ({}×{}, {}× MSAA), at {} fps from t = {:.4} s to {:.4} s",
        times.len(),
        pattern.path(first).display(),
        pattern.path(last).display(),
        r.width,
        r.height,
        r.samples,
        fps,
        times[0],
        times[times.len() - 1]
    );
    println!(
        "scene: {} — {} nodes, {} mesh instances; {}",
        setup.scene.file.display(),
        setup.flat.len(),
        r.instances,
        setup.describe()
    );
    print_heat(&r);
    println!(
        "time: {:.1} ms a frame wall (render, readback and PNG), {:.2} s in all",
        wall * 1e3 / times.len() as f64,
        wall
    );
    Ok(())
}

/// The camera (`camera`, or one fitting the scene at `time` in a `size`
/// image) and the scene's box at `time`.
fn framing(
    setup: &Setup,
    time: f64,
    size: (u32, u32),
    camera: Option<Camera>,
) -> (Camera, Option<(glam::DVec3, glam::DVec3)>) {
    let worlds = cpu::propagate_f64(&setup.flat.parent, &setup.locals_f64(time));
    let bounds = crate::headless::scene_bounds(setup.scene, &setup.flat, &worlds);
    let camera = camera.unwrap_or_else(|| {
        let mut c = Camera::new();
        if let Some((lo, hi)) = bounds {
            c.fit_view(lo, hi, size.0 as f64 / size.1 as f64);
        }
        c
    });
    (camera, bounds)
}

/// The offscreen shot the drawing options ask for.
fn shot<'a>(
    ctx: &crate::gpu::Context,
    camera: &'a Camera,
    bounds: Option<(glam::DVec3, glam::DVec3)>,
    size: (u32, u32),
    time: f64,
    drawing: Drawing,
) -> crate::headless::Shot<'a> {
    crate::headless::Shot {
        camera,
        bounds,
        size,
        time,
        samples: drawing
            .msaa
            .unwrap_or_else(|| ctx.info.default_samples(false)),
        impostors_below: drawing.impostors_below,
        lod_error: drawing.lod_error,
        skinning: drawing.skinning,
        shading: drawing.shading,
        skin_drawn: drawing.skin_drawn,
        color_by_error: drawing.color_by_error,
        follow: None,
    }
}

/// Renders one frame of `setup` at `time` to `output` and prints a summary.
pub(crate) fn render(
    desc: &ContextDesc,
    setup: &Setup,
    output: &std::path::Path,
    size: (u32, u32),
    time: f64,
    viewpoint: Viewpoint,
    drawing: Drawing,
) -> Result<(), Failure> {
    let (camera, bounds) = framing(setup, time, size, viewpoint.camera);
    let ctx = open_gpu(desc)?;
    let binding = setup.anim.as_ref().map(|(b, _)| b);
    let clock = Instant::now();
    let shot = crate::headless::Shot {
        follow: viewpoint.follow,
        ..shot(&ctx, &camera, bounds, size, time, drawing)
    };
    let result = crate::headless::render_pixels(&ctx, setup.scene, &setup.flat, binding, &shot)
        .and_then(|(mut pixels, r)| {
            if drawing.color_by_error {
                crate::headless::heat_legend(&mut pixels, size.0, size.1);
            }
            crate::headless::write_png_atomically(output, size.0, size.1, &pixels)?;
            Ok(crate::headless::Rendered {
                path: output.to_path_buf(),
                ..r
            })
        });
    let wall = clock.elapsed().as_secs_f64();
    finish_gpu(ctx)?;
    let r = result?;
    println!(
        "wrote {} ({}×{}, {}× MSAA)",
        r.path.display(),
        r.width,
        r.height,
        r.samples
    );
    println!(
        "scene: {} — {} nodes, {} mesh instances, {} triangles; {} at t = {time} s",
        setup.scene.file.display(),
        setup.flat.len(),
        r.instances,
        r.triangles,
        setup.describe()
    );
    println!(
        "drawn: {} placements in full, {} simplified (levels of detail), {} as ray-cast impostors (under {} px in radius), {} culled (outside the view or under {} px); {} triangles, {} vertices",
        r.drawn.full,
        r.drawn.simplified,
        r.drawn.impostors,
        drawing.impostors_below,
        r.instances - r.drawn.full - r.drawn.simplified - r.drawn.impostors,
        crate::gpu::draw::HIDDEN_BELOW_PIXELS,
        r.drawn.triangles,
        r.drawn.vertices
    );
    print_heat(&r);
    let camera = r.camera;
    let e = camera.eye();
    println!(
        "camera: eye ({:.3}, {:.3}, {:.3}), target ({:.3}, {:.3}, {:.3}), distance {:.3}{}",
        e.x,
        e.y,
        e.z,
        camera.target.x,
        camera.target.y,
        camera.target.z,
        camera.distance,
        camera
            .lens
            .map(|l| format!("; {}", l.describe()))
            .unwrap_or_default()
    );
    match (r.gpu_propagate_ms, r.gpu_draw_ms) {
        (Some(p), Some(d)) => println!(
            "GPU: animate {}, propagate {p:.3} ms, draw {d:.3} ms; {:.1} ms wall for set-up, frame and readback",
            r.gpu_sample_ms
                .map(|s| format!("{s:.3} ms"))
                .unwrap_or_else(|| "—".into()),
            wall * 1e3
        ),
        _ => println!(
            "time: {:.1} ms wall for set-up, frame and readback (no GPU timestamps)",
            wall * 1e3
        ),
    }
    Ok(())
}

/// The heat map's line of the summary.
fn print_heat(r: &crate::headless::Rendered) {
    if let Some(h) = r.heat {
        println!(
            "coloured by GPU error / tolerance against the f64 reference (blue 0, yellow 0.5, red ≥ 1; legend bottom left): worst {:.3}, {} of {} drawn slot-frames at or over 1",
            h.worst, h.over, h.slots
        );
    }
}

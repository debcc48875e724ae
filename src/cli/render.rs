//! `orrery render SCENE -o FILE.png`: one frame offscreen, written
//! atomically, with a summary of what was drawn.

use std::{path::PathBuf, process::ExitCode, time::Instant};

use super::{
    Failure,
    common::{AnimArgs, Drawing, Setup, finish_gpu, load, open_gpu, parse_size, usage},
};
use crate::{camera::Camera, cpu, gpu::ContextDesc};

/// Render one frame offscreen to a PNG.
#[derive(clap::Args)]
pub struct Args {
    scene: String,
    /// Output PNG (written atomically).
    #[arg(short, long, value_name = "FILE.png")]
    output: PathBuf,
    /// Image size.
    #[arg(long, default_value = "1280x720", value_name = "WxH")]
    size: String,
    /// glTF scene index (default: the file's default scene).
    #[arg(long = "scene", value_name = "N")]
    scene_index: Option<usize>,
    #[command(flatten)]
    anim: AnimArgs,
    /// Camera: `eye=X,Y,Z;target=X,Y,Z[;up=X,Y,Z]` or
    /// `quat=X,Y,Z,W;distance=D[;target=X,Y,Z]` (default: fit the scene).
    #[arg(long, value_name = "SPEC")]
    camera: Option<String>,
}

pub fn exec(desc: &ContextDesc, drawing: Drawing, args: Args) -> Result<ExitCode, Failure> {
    let size = parse_size(&args.size)?;
    let camera = args
        .camera
        .as_deref()
        .map(Camera::parse)
        .transpose()
        .map_err(usage)?;
    let scene = load(&args.scene, args.scene_index)?;
    let setup = Setup::new(&scene, &args.anim)?;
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

/// Renders one frame of `setup` at `time` to `output` and prints a summary.
pub(crate) fn render(
    desc: &ContextDesc,
    setup: &Setup,
    output: &std::path::Path,
    size: (u32, u32),
    time: f64,
    camera: Option<Camera>,
    drawing: Drawing,
) -> Result<(), Failure> {
    let worlds = cpu::propagate_f64(&setup.flat.parent, &setup.locals_f64(time));
    let bounds = crate::headless::scene_bounds(setup.scene, &setup.flat, &worlds);
    let camera = camera.unwrap_or_else(|| {
        let mut c = Camera::new();
        if let Some((lo, hi)) = bounds {
            c.fit_view(lo, hi, size.0 as f64 / size.1 as f64);
        }
        c
    });
    let ctx = open_gpu(desc)?;
    let binding = setup.anim.as_ref().map(|(b, _)| b);
    let clock = Instant::now();
    let shot = crate::headless::Shot {
        camera: &camera,
        bounds,
        size,
        time,
        samples: drawing
            .msaa
            .unwrap_or_else(|| ctx.info.default_samples(false)),
        impostors_below: drawing.impostors_below,
        lod_error: drawing.lod_error,
        skinning: drawing.skinning,
    };
    let result =
        crate::headless::render_png(&ctx, setup.scene, &setup.flat, binding, &shot, output);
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
        "drawn: {} placements in full, {} simplified (levels of detail), {} as ray-cast impostors (under {} px in radius), {} culled (outside the view or under {} px); {} triangles",
        r.drawn.full,
        r.drawn.simplified,
        r.drawn.impostors,
        drawing.impostors_below,
        r.instances - r.drawn.full - r.drawn.simplified - r.drawn.impostors,
        crate::gpu::draw::HIDDEN_BELOW_PIXELS,
        r.drawn.triangles
    );
    let e = camera.eye();
    println!(
        "camera: eye ({:.3}, {:.3}, {:.3}), target ({:.3}, {:.3}, {:.3}), distance {:.3}",
        e.x, e.y, e.z, camera.target.x, camera.target.y, camera.target.z, camera.distance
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

//! The `orrery` command line: the global options, one module per command
//! (each owning its arguments, its work and its output), and the mapping of
//! errors to exit statuses (0 success, 1 over tolerance, 2 bad input, 3 no
//! usable Vulkan device or another failure of the machine). `anyhow` is used
//! here and nowhere else in the crate.

pub mod bench;
mod common;
pub mod compare;
mod default;
pub mod dump;
pub mod info;
mod layers;
pub mod render;
pub mod validate;
pub mod view;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub use common::Failure;
use common::{Drawing, SCENE_EDITS, parse_msaa, parse_pixels, usage};

use crate::gpu::ContextDesc;

#[derive(Parser)]
#[command(
    name = "orrery",
    version,
    after_long_help = crate::view::CONTROLS,
    about = "Scene-graph transforms composed by Vulkan compute shaders, checked against a CPU reference",
    long_about = "Scene-graph transforms composed by Vulkan compute shaders, checked against a CPU \
                  reference.\n\nWith no command, opens a window on the default embedded scene \
                  (builtin:crowd, 1,024 walkers) when there is a display, else renders it headless to \
                  orrery-default.png and prints a summary.\n\nSCENE is a .gltf, .glb \
                  or .ron file, or builtin:NAME (crowd, solar_system, robot_arm, dag_demo).\n\nExit status: \
                  0 success, 1 over tolerance, 2 bad input, 3 no usable Vulkan device or other failure."
)]
pub struct Cli {
    /// Enable the Khronos validation layer (also ORRERY_VALIDATION=1).
    #[arg(long, global = true)]
    validation: bool,
    /// Use the first Vulkan device whose name contains this text.
    #[arg(long, global = true, value_name = "SUBSTRING")]
    device: Option<String>,
    /// Number of walkers of the crowd scene (builtin:crowd, the default).
    #[arg(long, global = true, value_name = "N")]
    crowd: Option<u64>,
    /// Place the loaded scene N times on a grid, each on its own clock (a
    /// pseudo-random phase and a speed in [0.8, 1.25)).
    #[arg(long, global = true, value_name = "N")]
    instances: Option<u64>,
    /// MSAA samples for drawing: 1, 2, 4 or 8 (default 4; 1 in a window on
    /// a CPU implementation such as lavapipe, where 4× costs more than half
    /// the frame rate). The device's largest supported count not above N is
    /// used. Under MSAA, impostors are shaded once per sample where the
    /// device can, so their edges are antialiased too.
    #[arg(long, global = true, value_name = "N", value_parser = parse_msaa)]
    msaa: Option<u32>,
    /// Draw a built-in shape as a ray-cast impostor (one quad, exact
    /// surface) where it covers fewer than PX pixels of radius; 0 draws
    /// every placement's triangles.
    #[arg(long, global = true, value_name = "PX", default_value_t = crate::gpu::draw::IMPOSTOR_BELOW_PIXELS, value_parser = parse_pixels)]
    impostors_below: f32,
    /// Draw the coarsest level of detail (simplified at load with
    /// meshoptimizer) whose measured error projects to at most PX pixels;
    /// 0 draws every placement's full mesh.
    #[arg(long, global = true, value_name = "PX", default_value_t = crate::gpu::draw::LOD_PIXEL_ERROR, value_parser = parse_pixels)]
    lod_error: f32,
    /// How skinned meshes blend their joints: linear (as glTF viewers do)
    /// or dual-quaternion (Kavan et al. 2008: twists keep their volume;
    /// scale and shear blended linearly first). `validate` checks the
    /// chosen blend against f64 with its own derived tolerance.
    #[arg(long, global = true, value_enum, default_value = "linear")]
    skinning: crate::skin::Skinning,
    /// How materials are lit: pbr (glTF materials by the metallic-roughness
    /// BRDF with their normal, occlusion and emissive maps, or unlit; the
    /// built-in shapes flat) or flat (every material in orrery's flat look).
    #[arg(long, global = true, value_enum, default_value = "pbr")]
    shading: crate::mesh::Shading,
    /// Blend every drawn skinned vertex in the draw's vertex shader, as
    /// orrery did before its skin-drawn pass (which skins each distinct
    /// vertex of the placements drawn once a frame, for flat-shaded
    /// skinned meshes without morph targets, such as the Fox); the same
    /// positions, for comparing speed. The window's `S` toggles it.
    #[arg(long, global = true)]
    skin_in_draw: bool,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Nodes, placements, depth, nodes per level, meshes, animations.
    Info(info::Args),
    /// World transform of every flattened node.
    Dump(dump::Args),
    /// Open a window and play the scene, with a trackball camera and panels
    /// (timeline, clips, view controls, stats, hierarchy, selection; `U`
    /// hides them) (default scene: builtin:crowd).
    #[command(after_help = crate::view::CONTROLS)]
    View(view::Args),
    /// Time every stage per frame over hierarchy shapes and sizes, with
    /// rooflines (a CPU copy and a GPU copy kernel of the same bytes).
    Bench(bench::Args),
    /// Render one frame offscreen to a PNG.
    Render(render::Args),
    /// GPU and f32 CPU against the f64 reference, per level.
    Validate(validate::Args),
    /// Another engine's world matrices (in `dump`'s schema) against the
    /// f64 reference, per slot and per level; exit 1 when over.
    Compare(compare::Args),
}

impl Cli {
    fn drawing(&self) -> Drawing {
        Drawing {
            msaa: self.msaa,
            impostors_below: self.impostors_below,
            lod_error: self.lod_error,
            skinning: self.skinning,
            shading: self.shading,
            skin_drawn: !self.skin_in_draw,
            color_by_error: false,
        }
    }
}

/// Runs the command line's command.
pub fn run(cli: Cli) -> Result<ExitCode, Failure> {
    let desc = ContextDesc::from_env(cli.validation, cli.device.clone());
    for (flag, v) in [("--crowd", cli.crowd), ("--instances", cli.instances)] {
        if v == Some(0) {
            return Err(usage(format!("{flag} must be at least 1")));
        }
    }
    let _ = SCENE_EDITS.set((cli.crowd, cli.instances));
    let drawing = cli.drawing();
    match cli.command {
        None => default::exec(&desc, drawing),
        Some(Command::View(a)) => view::exec(&desc, drawing, a),
        Some(Command::Info(a)) => info::exec(a),
        Some(Command::Dump(a)) => dump::exec(&desc, drawing, a),
        Some(Command::Bench(a)) => bench::exec(&desc, drawing, a),
        Some(Command::Render(a)) => render::exec(&desc, drawing, a),
        Some(Command::Validate(a)) => validate::exec(&desc, drawing, a),
        Some(Command::Compare(a)) => compare::exec(a),
    }
}

//! `orrery dump SCENE`: the world transform of every flattened node, from
//! the GPU, the CPU's f32 formula or the f64 reference.

use std::{
    io::{BufWriter, Write},
    process::ExitCode,
};

use anyhow::Context as _;
use clap::ValueEnum;

use super::{
    Failure,
    common::{AnimArgs, Drawing, Setup, finish_gpu, load, open_gpu},
};
use crate::{
    cpu,
    gpu::{self, ContextDesc},
    output::{self, DumpFormat, PositionList, Vertices, Worlds},
    scene::Scene,
    skin::{self, Skinning},
};

/// World transform of every flattened node.
#[derive(clap::Args)]
pub struct Args {
    scene: String,
    #[arg(long, value_enum, default_value = "gpu")]
    backend: Backend,
    /// glTF scene index (default: the file's default scene).
    #[arg(long = "scene", value_name = "N")]
    scene_index: Option<usize>,
    #[arg(long, value_enum, default_value = "json")]
    format: DumpFormat,
    #[command(flatten)]
    anim: AnimArgs,
    /// Write every drawn primitive's vertex positions in world space, after
    /// skinning, instead of the node transforms.
    #[arg(long)]
    vertices: bool,
    /// Print every node's whole path; by default paths longer than eight
    /// names are shortened to `…/` and their last four, so the output stays
    /// linear in the scene (a deep chain's whole paths grow as depth²).
    #[arg(long)]
    paths: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// Vulkan compute (f32).
    Gpu,
    /// CPU, the GPU's f32 formula.
    Cpu,
    /// CPU f64 reference.
    F64,
}

pub fn exec(desc: &ContextDesc, drawing: Drawing, args: Args) -> Result<ExitCode, Failure> {
    let scene = load(&args.scene, args.scene_index)?;
    if args.vertices {
        vertices(
            desc,
            &scene,
            args.backend,
            args.format,
            &args.anim,
            drawing.skinning,
        )?;
    } else {
        dump(
            desc,
            &scene,
            args.backend,
            args.format,
            &args.anim,
            args.paths,
        )?;
    }
    Ok(ExitCode::SUCCESS)
}

/// `dump --vertices`: f64 (the truth), the CPU's f32, or the GPU's skinning
/// pass read back.
fn vertices(
    desc: &ContextDesc,
    scene: &Scene,
    backend: Backend,
    format: DumpFormat,
    args: &AnimArgs,
    mode: Skinning,
) -> Result<(), Failure> {
    let setup = Setup::new(scene, args)?;
    let flat = &setup.flat;
    let t = args.time;
    let drawn = skin::drawn_primitives(scene, flat)?;
    let f32s = |d: skin::DrawnPrimitive, p: Vec<glam::Vec3>| Vertices {
        primitive: d,
        positions: PositionList::F32(p.iter().flat_map(|v| v.to_array()).collect()),
    };
    let (name, meshes) = if backend == Backend::Gpu {
        let ctx = open_gpu(desc)?;
        let anim = setup.anim.as_ref().map(|(b, _)| (b, t as f32));
        let result = gpu::skin::vertices_once(
            &ctx,
            scene,
            flat,
            &setup.rest32,
            anim,
            (&drawn, &setup.morphs),
            mode,
        );
        finish_gpu(ctx)?;
        let positions = result?;
        let meshes = drawn
            .into_iter()
            .zip(positions)
            .map(|(d, p)| f32s(d, p))
            .collect();
        ("gpu", meshes)
    } else if backend == Backend::F64 {
        let worlds = cpu::propagate_f64(&flat.parent, &setup.locals_f64(t));
        let meshes = drawn
            .into_iter()
            .map(|d| {
                let w = setup.morph_weights_f64(d.slot, t).map(|w| w.0);
                let p = skin::morphed_positions_f64(scene, &d, &worlds, mode, w.as_deref());
                Vertices {
                    primitive: d,
                    positions: PositionList::F64(p.iter().flat_map(|v| v.to_array()).collect()),
                }
            })
            .collect::<Vec<_>>();
        ("f64", meshes)
    } else {
        let worlds = cpu::propagate_f32(&flat.parent, &setup.locals_f32(t));
        let weights = setup.morph_weights_f32(t);
        let meshes = drawn
            .into_iter()
            .map(|d| {
                let w = setup.morphs.of(&weights, d.slot);
                let p = skin::morphed_positions_f32(scene, &d, &worlds, mode, w);
                f32s(d, p)
            })
            .collect::<Vec<_>>();
        ("cpu", meshes)
    };
    let mut out = BufWriter::new(std::io::stdout().lock());
    output::write_vertices(&mut out, format, name, &meshes)
        .and_then(|_| out.flush())
        .context("writing the vertices to standard output")?;
    Ok(())
}

fn dump(
    desc: &ContextDesc,
    scene: &Scene,
    backend: Backend,
    format: DumpFormat,
    args: &AnimArgs,
    full_paths: bool,
) -> Result<(), Failure> {
    let setup = Setup::new(scene, args)?;
    let flat = &setup.flat;
    let t = args.time;
    let (name, worlds, ctx) = match backend {
        Backend::F64 => (
            "f64",
            Worlds::F64(cpu::propagate_f64(&flat.parent, &setup.locals_f64(t))),
            None,
        ),
        Backend::Cpu => (
            "cpu",
            Worlds::F32(cpu::propagate_f32(&flat.parent, &setup.locals_f32(t))),
            None,
        ),
        Backend::Gpu => {
            let ctx = open_gpu(desc)?;
            let anim = setup.anim.as_ref().map(|(b, _)| (b, t as f32));
            let run = gpu::propagate::propagate_once(
                &ctx,
                &flat.parent,
                &flat.level_offsets,
                &setup.rest32,
                anim,
            )?;
            ("gpu", Worlds::F32(run.worlds), Some(ctx))
        }
    };
    let stdout = std::io::stdout().lock();
    let mut out = BufWriter::new(stdout);
    output::write_dump(&mut out, format, name, scene, flat, &worlds, full_paths)
        .and_then(|_| out.flush())
        .context("writing the dump to standard output")?;
    if let Some(ctx) = ctx {
        finish_gpu(ctx)?;
    }
    Ok(())
}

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
    common::{AnimArgs, Setup, finish_gpu, load, open_gpu},
};
use crate::{
    cpu,
    gpu::{self, ContextDesc},
    output::{self, DumpFormat, Worlds},
    scene::Scene,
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

pub fn exec(desc: &ContextDesc, args: Args) -> Result<ExitCode, Failure> {
    let scene = load(&args.scene, args.scene_index)?;
    dump(desc, &scene, args.backend, args.format, &args.anim)?;
    Ok(ExitCode::SUCCESS)
}

fn dump(
    desc: &ContextDesc,
    scene: &Scene,
    backend: Backend,
    format: DumpFormat,
    args: &AnimArgs,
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
    output::write_dump(&mut out, format, name, scene, flat, &worlds)
        .and_then(|_| out.flush())
        .context("writing the dump to standard output")?;
    if let Some(ctx) = ctx {
        finish_gpu(ctx)?;
    }
    Ok(())
}

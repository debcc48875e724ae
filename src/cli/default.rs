//! `orrery` with no command: the main job. The default embedded scene in a
//! window when there is a display, else rendered headless to
//! `orrery-default.png` with a printed summary.

use std::{path::PathBuf, process::ExitCode};

use super::{
    Failure,
    common::{AnimArgs, Drawing, Setup, edit_scene},
    render::render,
    view::view,
};
use crate::{gpu::ContextDesc, scene::builtin};

pub fn exec(desc: &ContextDesc, drawing: Drawing) -> Result<ExitCode, Failure> {
    let scene = edit_scene(builtin::load(builtin::default_name())?)?;
    let has_display = ["DISPLAY", "WAYLAND_DISPLAY"]
        .iter()
        .any(|v| std::env::var_os(v).is_some_and(|x| !x.is_empty()));
    if has_display {
        return view(
            desc,
            scene,
            (None, None, false, false),
            (None, false),
            None,
            Default::default(),
            Default::default(),
            (1280, 720),
            None,
            true,
            drawing,
        );
    }
    let anim = AnimArgs {
        animation: None,
        time: 2.0,
        wrap: None,
        compress_keys: false,
        layers: Default::default(),
    };
    let output = PathBuf::from("orrery-default.png");
    println!(
        "orrery: no display (DISPLAY / WAYLAND_DISPLAY unset): rendering {}{} headless",
        builtin::PREFIX,
        builtin::default_name()
    );
    let setup = Setup::new(&scene, &anim)?;
    render(
        desc,
        &setup,
        &output,
        (1280, 720),
        anim.time,
        super::render::Viewpoint::FIT,
        drawing,
    )?;
    println!(
        "open a window with `orrery view` where there is a display; `orrery --help` lists the commands"
    );
    Ok(ExitCode::SUCCESS)
}

//! The window's scene cameras (`--camera gltf:N`, the View panel's camera
//! list): while one is chosen, every frame places it at its node's GPU
//! world at the shown time; a drag, pan, zoom or `R`/`F` hands the pose to
//! the trackball.

use super::{App, Running};
use crate::gpu::GpuError;

impl App {
    /// Looks through scene camera `index` from now on (placed before the
    /// next frame), or through the orbit camera (`None`) from the pose
    /// shown.
    pub(super) fn use_camera(&mut self, index: Option<u32>) -> Result<(), GpuError> {
        let (scene, flat) = (&self.scene, &self.flat);
        let Some(r) = self.running.as_mut() else {
            return Ok(());
        };
        let Some(index) = index else {
            r.take_control();
            return Ok(());
        };
        let slot = match crate::headless::find_scene_camera(scene, flat, &index.to_string()) {
            Ok((_, slot)) => slot,
            Err(e) => {
                eprintln!("{e}");
                return Ok(());
            }
        };
        r.camera.lens = Some(scene.cameras[index as usize].lens);
        r.follow = Some((index, slot));
        r.placed_at = None;
        println!(
            "camera {index}{}: {}",
            scene.cameras[index as usize]
                .name
                .as_ref()
                .map(|n| format!(" {n:?}"))
                .unwrap_or_default(),
            scene.cameras[index as usize].lens.describe()
        );
        self.follow_camera()
    }

    /// Places the chosen scene camera at its node's GPU world at the shown
    /// time (a compute frame of its own, one world read back), unless it was
    /// placed at that time already.
    pub(super) fn follow_camera(&mut self) -> Result<(), GpuError> {
        let (time, scene, flat) = (self.time, &self.scene, &self.flat);
        let Some(r) = self.running.as_mut() else {
            return Ok(());
        };
        if r.placed_at == Some(time) {
            return Ok(());
        }
        r.placed_at = Some(time);
        let (Some(followed), Some(stage)) = (r.follow, r.stage.as_ref()) else {
            return Ok(());
        };
        let of = (&**scene, &**flat, r.binding.as_ref());
        match crate::headless::scene_camera_frame(&r.ctx, stage, of, followed, r.bounds, time) {
            Ok(c) => r.camera = c,
            Err(crate::headless::RenderError::Gpu(e)) => return Err(e),
            Err(e) => {
                eprintln!("{e}; back to the orbit camera");
                r.take_control();
            }
        }
        Ok(())
    }
}

impl Running {
    /// Hands the camera to the trackball, from the pose shown: the scene
    /// camera stops following its node and the orbit camera's projection
    /// (its field of view kept) replaces the lens.
    pub(super) fn take_control(&mut self) {
        if self.follow.take().is_some() {
            println!("camera: the orbit camera, from the scene camera's pose");
        }
        self.camera.lens = None;
    }
}

//! A glTF file's cameras (glTF 2.0 §3.10, §5.12-14), each lens checked.

use std::path::Path;

use crate::scene::SceneError;

/// The file's cameras, each lens checked (glTF 2.0 §5.12-14): a bad one
/// is an error naming the camera.
pub(super) fn read_cameras(
    file: &Path,
    json: &gltf::json::Root,
) -> Result<Vec<crate::camera::SceneCamera>, SceneError> {
    use crate::camera::{Lens, SceneCamera};
    use gltf::json::{camera::Type, validation::Checked};
    let mut cameras = Vec::with_capacity(json.cameras.len());
    for (i, c) in json.cameras.iter().enumerate() {
        let bad = |problem: String| SceneError::Parse {
            file: file.to_path_buf(),
            message: format!(
                "camera {i}{}: {problem}",
                c.name
                    .as_ref()
                    .map(|n| format!(" {n:?}"))
                    .unwrap_or_default()
            ),
        };
        let f = |x: f32| x as f64;
        let lens = match (&c.type_, &c.perspective, &c.orthographic) {
            (Checked::Valid(Type::Perspective), Some(p), _) => Lens::Perspective {
                yfov: f(p.yfov),
                aspect: p.aspect_ratio.map(f),
                znear: f(p.znear),
                zfar: p.zfar.map(f),
            },
            (Checked::Valid(Type::Orthographic), _, Some(o)) => Lens::Orthographic {
                xmag: f(o.xmag),
                ymag: f(o.ymag),
                znear: f(o.znear),
                zfar: f(o.zfar),
            },
            (Checked::Valid(t), _, _) => {
                return Err(bad(format!("its type is {t:?} but it has no such object")));
            }
            (Checked::Invalid, _, _) => return Err(bad("its type is not valid".into())),
        };
        if let Some(problem) = lens.problem() {
            return Err(bad(problem));
        }
        cameras.push(SceneCamera {
            name: c.name.clone(),
            lens,
        });
    }
    Ok(cameras)
}

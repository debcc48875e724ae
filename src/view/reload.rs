//! Opening another scene in the window: a file dropped on it, the file
//! shown changing on disk (`view --watch`, polled twice a second, the
//! glTF files and buffers it references included), or another scene of a
//! multi-scene glTF file (the View panel). The camera and the time are
//! kept; a file that fails to load leaves the last good scene on screen,
//! with the error on stderr and in the panel.

use std::{
    path::{Path, PathBuf},
    rc::Rc,
    time::{Instant, SystemTime},
};

use super::App;
use crate::{gpu::GpuError, scene::LoadOptions};

/// How often `--watch` looks at the files (seconds).
const POLL_SECONDS: f64 = 0.5;

/// The files a scene was read from and their modification times.
pub(super) struct Watch {
    files: Vec<(PathBuf, Option<SystemTime>)>,
    polled: Instant,
}

impl Watch {
    pub fn new(file: &Path) -> Watch {
        let files = dependencies(file)
            .into_iter()
            .map(|f| {
                let t = modified(&f);
                (f, t)
            })
            .collect();
        Watch {
            files,
            polled: Instant::now(),
        }
    }

    /// Whether a file changed since the last look (at most every
    /// [`POLL_SECONDS`]).
    fn changed(&mut self) -> bool {
        if self.polled.elapsed().as_secs_f64() < POLL_SECONDS {
            return false;
        }
        self.polled = Instant::now();
        let mut any = false;
        for (f, t) in &mut self.files {
            let now = modified(f);
            if now != *t {
                *t = now;
                any = true;
            }
        }
        any
    }
}

fn modified(f: &Path) -> Option<SystemTime> {
    std::fs::metadata(f).and_then(|m| m.modified()).ok()
}

/// `file` and the files it reads: a `.gltf`'s buffer and image URIs
/// (not `data:` ones), a `.ron`'s prototype glTF files and theirs.
pub(super) fn dependencies(file: &Path) -> Vec<PathBuf> {
    let mut out = vec![file.to_path_buf()];
    let dir = file.parent().unwrap_or(Path::new("."));
    let text = std::fs::read_to_string(file).unwrap_or_default();
    match file.extension().and_then(|e| e.to_str()) {
        Some("gltf") => {
            let json: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
            for list in ["buffers", "images"] {
                for item in json[list].as_array().into_iter().flatten() {
                    if let Some(uri) = item["uri"].as_str().filter(|u| !u.starts_with("data:")) {
                        out.push(dir.join(uri));
                    }
                }
            }
        }
        Some("ron") => {
            // `gltf: "PATH"`, as a prototype names its file.
            for part in text.split("gltf:").skip(1) {
                let Some(rest) = part.trim_start().strip_prefix('"') else {
                    continue;
                };
                if let Some(end) = rest.find('"') {
                    out.extend(dependencies(&dir.join(&rest[..end])));
                }
            }
        }
        _ => {}
    }
    out
}

impl App {
    /// Opens `file` (its scene `index`, else the file's default) in place
    /// of the scene shown. Fails only on the GPU; a file that does not load
    /// is reported and the last good scene stays.
    pub(super) fn open(&mut self, file: &Path, index: Option<usize>) -> Result<(), GpuError> {
        let loaded = crate::scene::load(
            file,
            &LoadOptions {
                scene: index,
                ..Default::default()
            },
        );
        let scene = match loaded {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}; the last good scene stays");
                self.load_error = Some(e.to_string());
                return Ok(());
            }
        };
        for w in &scene.warnings {
            eprintln!("warning: {w}");
        }
        let flat = crate::flat::flatten(&scene);
        let clips = scene.clips.len();
        self.clip = match self.clip {
            Some(c) if c < clips => Some(c),
            _ if clips > 0 => Some(0),
            _ => None,
        };
        if let Some(m) = &self.options.mix
            && m.layers.iter().any(|l| l.clip >= clips)
        {
            println!("blended layers: dropped (the new scene lacks their clips)");
            self.options.mix = None;
            self.fades = Default::default();
        }
        let camera = self.running.as_ref().and_then(|r| r.follow).map(|f| f.0);
        self.scene = Rc::new(scene);
        self.flat = Rc::new(flat);
        self.load_error = None;
        self.selected = None;
        self.picker = None;
        if self.skeleton.take().is_some() {
            self.toggle_skeleton();
        }
        println!(
            "opened {}{}: {} nodes, {} clips",
            file.display(),
            self.scene
                .scene_index
                .map(|(i, n)| format!(" (scene {i} of {n})"))
                .unwrap_or_default(),
            self.flat.len(),
            clips
        );
        self.restage()?;
        match camera {
            // The same camera of the new file, placed anew.
            Some(c) if (c as usize) < self.scene.cameras.len() => self.use_camera(Some(c)),
            _ => {
                if let Some(r) = self.running.as_mut() {
                    r.take_control();
                }
                Ok(())
            }
        }
    }

    /// `--watch`: reopens the scene when one of its files changed.
    pub(super) fn poll_watch(&mut self) -> Result<(), GpuError> {
        let Some(w) = self.watch.as_mut() else {
            return Ok(());
        };
        if !w.changed() {
            return Ok(());
        }
        let file = self.scene.file.clone();
        let index = self.scene.scene_index.map(|(i, _)| i);
        println!("watch: {} changed", file.display());
        self.open(&file, index)?;
        // The files a new version reads.
        self.watch = Some(Watch::new(&file));
        Ok(())
    }

    /// A file dropped on the window: opened if it is a scene.
    pub(super) fn dropped(&mut self, file: &Path) -> Result<(), GpuError> {
        let scene = matches!(
            file.extension().and_then(|e| e.to_str()),
            Some("gltf" | "glb" | "ron")
        );
        if !scene {
            eprintln!("{}: not a .gltf, .glb or .ron file", file.display());
            return Ok(());
        }
        self.open(file, None)?;
        if self.watch.is_some() {
            self.watch = Some(Watch::new(file));
        }
        Ok(())
    }
}

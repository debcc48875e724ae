//! Headless rendering: one frame of a scene — animation, propagation and the
//! instanced draws, in one command buffer — into an offscreen image, written
//! to a PNG atomically (a temporary file in the same folder, then a rename).

use std::path::{Path, PathBuf};

use glam::{DAffine3, DVec3};

use crate::{
    bind::Binding,
    camera::Camera,
    flat::{Flat, NOT_A_CELL},
    gpu::{
        Context, GpuError,
        draw::{Offscreen, View},
        stage::Stage,
    },
    mesh::Mesh,
    scene::Scene,
};

/// Bounds of every drawn mesh instance (or of the node positions when
/// nothing is drawn) in the given world transforms.
pub fn scene_bounds(scene: &Scene, flat: &Flat, worlds: &[DAffine3]) -> Option<(DVec3, DVec3)> {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    let mut any = false;
    let mesh_bounds: Vec<Option<(DVec3, DVec3)>> = scene.meshes.iter().map(mesh_box).collect();
    for (slot, src) in flat.source.iter().enumerate() {
        let w = &worlds[slot];
        let mesh = if src.cell == NOT_A_CELL {
            scene.nodes[src.node as usize].mesh
        } else {
            None
        };
        match mesh.and_then(|m| mesh_bounds[m as usize]) {
            Some((a, b)) => {
                for k in 0..8 {
                    let c = DVec3::new(
                        if k & 1 == 0 { a.x } else { b.x },
                        if k & 2 == 0 { a.y } else { b.y },
                        if k & 4 == 0 { a.z } else { b.z },
                    );
                    let p = w.transform_point3(c);
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
                any = true;
            }
            None if !scene.meshes.iter().any(|m| !m.primitives.is_empty()) => {
                lo = lo.min(w.translation);
                hi = hi.max(w.translation);
                any = true;
            }
            None => {}
        }
    }
    (any && lo.is_finite() && hi.is_finite()).then_some((lo, hi))
}

fn mesh_box(m: &Mesh) -> Option<(DVec3, DVec3)> {
    let mut out: Option<(DVec3, DVec3)> = None;
    for p in &m.primitives {
        if let Some((a, b)) = p.bounds() {
            let (a, b) = (
                DVec3::from_array(a.map(f64::from)),
                DVec3::from_array(b.map(f64::from)),
            );
            out = Some(match out {
                Some((lo, hi)) => (lo.min(a), hi.max(b)),
                None => (a, b),
            });
        }
    }
    out
}

/// A finished headless render.
#[derive(Debug, Clone)]
pub struct Rendered {
    pub path: PathBuf,
    pub width: u32,
    pub height: u32,
    pub instances: u64,
    pub triangles: u64,
    pub gpu_sample_ms: Option<f64>,
    pub gpu_propagate_ms: Option<f64>,
    pub gpu_draw_ms: Option<f64>,
    pub samples: u32,
    /// What survived culling: in full and as impostors.
    pub drawn: crate::gpu::draw::Drawn,
}

/// One offscreen frame: what the camera sees of the scene (whose box is
/// `bounds`, for the ground grid) at global time `time`.
#[derive(Debug, Clone, Copy)]
pub struct Shot<'a> {
    pub camera: &'a Camera,
    pub bounds: Option<(DVec3, DVec3)>,
    pub size: (u32, u32),
    pub time: f64,
    /// MSAA samples (the device's largest supported count not above this).
    pub samples: u32,
    /// Impostors below this radius in pixels
    /// ([`crate::gpu::draw::IMPOSTOR_BELOW_PIXELS`]; 0: never).
    pub impostors_below: f32,
    /// Level-of-detail error in pixels ([`crate::gpu::draw::LOD_PIXEL_ERROR`]).
    pub lod_error: f32,
    /// How skinned meshes blend their joints.
    pub skinning: crate::skin::Skinning,
}

/// Renders one frame and writes it to `path` as PNG.
pub fn render_png(
    ctx: &Context,
    scene: &Scene,
    flat: &Flat,
    binding: Option<&Binding>,
    shot: &Shot,
    path: &Path,
) -> Result<Rendered, RenderError> {
    let (pixels, stats) = render_pixels(ctx, scene, flat, binding, shot)?;
    write_png_atomically(path, shot.size.0, shot.size.1, &pixels)?;
    Ok(Rendered {
        path: path.to_path_buf(),
        ..stats
    })
}

/// Renders one frame and returns its RGBA8 (sRGB) pixels.
pub fn render_pixels(
    ctx: &Context,
    scene: &Scene,
    flat: &Flat,
    binding: Option<&Binding>,
    shot: &Shot,
) -> Result<(Vec<u8>, Rendered), RenderError> {
    let mut out = None;
    let stats = render_frames(ctx, scene, flat, binding, shot, &[shot.time], |_, px| {
        out = Some(px);
        Ok(())
    })?;
    Ok((out.expect("one frame rendered"), stats))
}

/// Renders `shot` at each time of `times` with one set of GPU objects,
/// handing frame `i`'s RGBA8 (sRGB) pixels to `each(i, pixels)` as it is
/// read back; stops at the first error. The statistics are the last
/// frame's.
pub fn render_frames(
    ctx: &Context,
    scene: &Scene,
    flat: &Flat,
    binding: Option<&Binding>,
    shot: &Shot,
    times: &[f64],
    mut each: impl FnMut(usize, Vec<u8>) -> Result<(), RenderError>,
) -> Result<Rendered, RenderError> {
    let &Shot {
        camera,
        bounds,
        size: (width, height),
        time: _,
        samples,
        impostors_below,
        lod_error,
        skinning: _,
    } = shot;
    let samples = ctx.info.samples(samples);
    let stage = Stage::new(
        ctx,
        scene,
        flat,
        binding,
        &crate::gpu::stage::StageDesc {
            color_format: crate::gpu::draw::OFFSCREEN_FORMAT,
            samples,
            bounds,
            skinning: shot.skinning,
        },
    )?;
    let offscreen = match Offscreen::new(ctx, width, height, stage.renderer.samples) {
        Ok(o) => o,
        Err(e) => {
            stage.destroy(ctx);
            return Err(e.into());
        }
    };
    let view = View {
        impostors_below,
        lod_error,
        ..stage.view(camera, width as f64 / height as f64)
    };
    let mut stats = Rendered {
        path: PathBuf::new(),
        width,
        height,
        instances: stage.renderer.instance_count,
        triangles: stage.renderer.triangle_count,
        gpu_sample_ms: None,
        gpu_propagate_ms: None,
        gpu_draw_ms: None,
        samples: stage.renderer.samples,
        drawn: Default::default(),
    };
    let mut result = Ok(());
    for (i, &time) in times.iter().enumerate() {
        let pixels = ctx
            .submit_and_wait("render", |cmd| {
                stage.record_compute_own(ctx, cmd, time as f32);
                offscreen.record(ctx, cmd, &stage.renderer, &view, None);
                stage.propagator.record_end_timestamp(ctx, cmd);
            })
            .and_then(|_| offscreen.pixels(ctx));
        let pixels = match pixels {
            Ok(p) => p,
            Err(e) => {
                result = Err(e.into());
                break;
            }
        };
        result = each(i, pixels);
        if result.is_err() {
            break;
        }
    }
    // The last frame's timestamps and counts, read once.
    if result.is_ok() {
        let times = stage.propagator.read_frame_times(ctx);
        stats.gpu_sample_ms = times.map(|t| t[0]).filter(|_| binding.is_some());
        stats.gpu_propagate_ms = times.map(|t| t[1]);
        stats.gpu_draw_ms = times.map(|t| t[2]);
        stats.drawn = stage.renderer.read_drawn(ctx).unwrap_or_default();
    }
    offscreen.destroy(ctx);
    stage.destroy(ctx);
    result.map(|()| stats)
}

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot encode {}: {source}", path.display())]
    Encode {
        path: PathBuf,
        source: png::EncodingError,
    },
}

/// Writes RGBA8 pixels as a PNG: to a temporary file beside `path`, then
/// renamed over it, so a reader never sees a half-written file.
pub fn write_png_atomically(
    path: &Path,
    width: u32,
    height: u32,
    rgba: &[u8],
) -> Result<(), RenderError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "render.png".into());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let werr = |source| RenderError::Write {
        path: path.to_path_buf(),
        source,
    };
    let write = || -> Result<(), RenderError> {
        let file = std::fs::File::create(&tmp).map_err(werr)?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let eerr = |source| RenderError::Encode {
            path: path.to_path_buf(),
            source,
        };
        let mut w = enc.write_header().map_err(eerr)?;
        w.write_image_data(rgba).map_err(eerr)?;
        w.finish().map_err(eerr)?;
        std::fs::rename(&tmp, path).map_err(werr)
    };
    let r = write();
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

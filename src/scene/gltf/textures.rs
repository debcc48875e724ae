//! glTF textures: images decoded (PNG, JPEG) with their
//! samplers, and `KHR_texture_transform` applied to texture coordinates.

use std::{borrow::Cow, path::Path};

use super::no_panic;
use crate::scene::SceneError;

/// `KHR_texture_transform` of a texture reference, applied to its
/// coordinates: `uv' = T(offset) · R(rotation) · S(scale) · uv`, with the
/// extension's rotation (counter-clockwise in uv space, whose v runs down).
pub(super) fn texture_transform(
    transform: Option<super::materials::Transform>,
    uvs: Vec<[f32; 2]>,
) -> Vec<[f32; 2]> {
    let Some(t) = transform else {
        return uvs;
    };
    let m = crate::mesh::uv_affine(t);
    uvs.into_iter()
        .map(|[u, v]| {
            let p = m.transform_point2(glam::DVec2::new(u as f64, v as f64));
            [p.x as f32, p.y as f32]
        })
        .collect()
}

/// Every texture whose image decodes (PNG or JPEG, from the GLB, a data URI
/// or a file beside the scene), as RGBA8 with its sampler; per glTF
/// texture, its index among them. An image that cannot be read, or would
/// take the file's textures past `budget` bytes of RGBA8 (each texture
/// counted, as each is uploaded), gets one warning, and primitives using it
/// are drawn with their factor alone. Images no texture uses are not read.
#[allow(clippy::type_complexity)]
pub(super) fn read_textures(
    file: &Path,
    document: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    budget: u64,
    warnings: &mut Vec<String>,
) -> Result<(Vec<crate::mesh::Texture>, Vec<Option<u32>>), SceneError> {
    use crate::mesh::{Sampler, TexWrap, Texture};
    use gltf::texture::{MagFilter, MinFilter, WrappingMode};
    let base = file.parent().filter(|p| !p.as_os_str().is_empty());
    let base = base.unwrap_or(Path::new("."));
    let sources: Vec<usize> = document.textures().map(|t| t.source().index()).collect();
    // Decoded images by glTF image index: not read yet, read (kept until
    // the last texture using it takes it), or refused (warned about).
    let mut images: Vec<Option<Result<Image, ()>>> = vec![None; document.images().len()];
    let mut used = 0u64;
    let wrap = |w: WrappingMode| match w {
        WrappingMode::Repeat => TexWrap::Repeat,
        WrappingMode::MirroredRepeat => TexWrap::MirroredRepeat,
        WrappingMode::ClampToEdge => TexWrap::ClampToEdge,
    };
    let (mut textures, mut index_of) = (Vec::new(), Vec::new());
    for (k, texture) in document.textures().enumerate() {
        let source = sources[k];
        let Some(image) = document.images().nth(source) else {
            index_of.push(None);
            continue;
        };
        if images[source].is_none() {
            let read = no_panic(file, "decoding an image", || {
                decode(&image, base, buffers, budget - used)
            })?;
            images[source] = Some(read.map_err(|why| {
                warnings.push(format!(
                    "{}: image {source}: {why}; textures using it are drawn with their factor",
                    file.display()
                ));
            }));
        }
        let Some(Ok(decoded)) = &images[source] else {
            index_of.push(None);
            continue;
        };
        let bytes = decoded.rgba.len() as u64;
        if used + bytes > budget {
            warnings.push(format!(
                "{}: texture {k}: its image {source} ({}×{}) would take the file's textures past {} of RGBA8; it is drawn with its factor",
                file.display(),
                decoded.width,
                decoded.height,
                size(budget)
            ));
            index_of.push(None);
            continue;
        }
        used += bytes;
        // The last texture using an image takes it; the others copy it.
        let last = !sources[k + 1..].contains(&source);
        let (width, height) = (decoded.width, decoded.height);
        let rgba = match last {
            true => match images[source].take() {
                Some(Ok(i)) => i.rgba,
                _ => unreachable!("the image was read above"),
            },
            false => decoded.rgba.clone(),
        };
        let s = texture.sampler();
        let (min_linear, mipmaps, mip_linear) = match s.min_filter() {
            None | Some(MinFilter::LinearMipmapLinear) => (true, true, true),
            Some(MinFilter::Nearest) => (false, false, false),
            Some(MinFilter::Linear) => (true, false, false),
            Some(MinFilter::NearestMipmapNearest) => (false, true, false),
            Some(MinFilter::LinearMipmapNearest) => (true, true, false),
            Some(MinFilter::NearestMipmapLinear) => (false, true, true),
        };
        index_of.push(Some(textures.len() as u32));
        textures.push(Texture {
            name: texture.name().map(str::to_string),
            width,
            height,
            rgba,
            sampler: Sampler {
                wrap: [wrap(s.wrap_s()), wrap(s.wrap_t())],
                mag_linear: s.mag_filter() != Some(MagFilter::Nearest),
                min_linear,
                mipmaps,
                mip_linear,
            },
        });
    }
    Ok((textures, index_of))
}

/// The widest or tallest image read: the `maxImageDimension2D` of common
/// Vulkan devices.
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// A decoded image, RGBA8.
#[derive(Clone)]
struct Image {
    width: u32,
    height: u32,
    rgba: Vec<u8>,
}

/// Reads and decodes `image` to RGBA8 if it takes at most `budget` bytes
/// so; its header's size is checked before any pixel is allocated.
fn decode(
    image: &gltf::Image,
    base: &Path,
    buffers: &[gltf::buffer::Data],
    budget: u64,
) -> Result<Image, String> {
    let (bytes, mime) = encoded(image, base, buffers, budget)?;
    let reader = || -> Result<image::ImageReader<std::io::Cursor<&[u8]>>, String> {
        let mut r = image::ImageReader::new(std::io::Cursor::new(&bytes[..]));
        r = r.with_guessed_format().map_err(|e| e.to_string())?;
        if r.format().is_none() {
            match mime.as_deref().and_then(image::ImageFormat::from_mime_type) {
                Some(f) => r.set_format(f),
                None => return Err("its bytes are neither PNG nor JPEG".into()),
            }
        }
        Ok(r)
    };
    let (w, h) = reader()?
        .into_dimensions()
        .map_err(|e| format!("cannot be read ({e})"))?;
    let need = 4 * w as u64 * h as u64;
    if w.max(h) > MAX_IMAGE_SIDE || need > budget {
        return Err(format!(
            "its header says {w}×{h}, which is {} of RGBA8: past {}",
            size(need),
            match w.max(h) > MAX_IMAGE_SIDE {
                true => format!("the {MAX_IMAGE_SIDE} texels a side orrery reads"),
                false => format!("the {} left of the file's texture budget", size(budget)),
            }
        ));
    }
    let mut r = reader()?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_IMAGE_SIDE);
    limits.max_image_height = Some(MAX_IMAGE_SIDE);
    limits.max_alloc = Some(need.max(1 << 20));
    r.limits(limits);
    let decoded = r.decode().map_err(|e| format!("cannot be read ({e})"))?;
    let (width, height) = (decoded.width(), decoded.height());
    if (width, height) != (w, h) || width == 0 || height == 0 {
        return Err(format!(
            "cannot be read (its header says {w}×{h}, its pixels are {width}×{height})"
        ));
    }
    Ok(Image {
        width,
        height,
        rgba: decoded.into_rgba8().into_raw(),
    })
}

/// The encoded bytes of `image` and its declared MIME type: a buffer
/// view's, a `data:` URI's, or a file's beside the scene (refused past
/// `limit` bytes: an encoded image is not larger than its pixels).
fn encoded<'b>(
    image: &gltf::Image,
    base: &Path,
    buffers: &'b [gltf::buffer::Data],
    limit: u64,
) -> Result<(Cow<'b, [u8]>, Option<String>), String> {
    use gltf::image::Source;
    match image.source() {
        Source::View { view, mime_type } => {
            let buffer = buffers.get(view.buffer().index()).map(|b| &b.0[..]);
            let range = view.offset()..view.offset().saturating_add(view.length());
            let bytes = buffer.and_then(|b| b.get(range.clone())).ok_or_else(|| {
                format!(
                    "cannot be read (its buffer view {} spans bytes {range:?} of buffer {}, which has {})",
                    view.index(),
                    view.buffer().index(),
                    buffer.map_or(0, <[u8]>::len)
                )
            })?;
            Ok((Cow::Borrowed(bytes), Some(mime_type.to_string())))
        }
        Source::Uri { uri, mime_type } => {
            let bytes = super::uri::read(uri, base, limit, false)
                .map_err(|e| format!("cannot be read ({e})"))?;
            Ok((Cow::Owned(bytes), mime_type.map(str::to_string)))
        }
    }
}

/// `bytes` in MiB, or in bytes below one.
pub(super) fn size(bytes: u64) -> String {
    match bytes >> 20 {
        0 => format!("{bytes} bytes"),
        m => format!("{m} MiB"),
    }
}

//! glTF textures: images decoded (PNG, JPEG) with their
//! samplers, and `KHR_texture_transform` applied to texture coordinates.

use std::path::Path;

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
/// texture, its index among them. An image that cannot be read gets one
/// warning, and primitives using it are drawn with their factor alone.
#[allow(clippy::type_complexity)]
pub(super) fn read_textures(
    file: &Path,
    document: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    warnings: &mut Vec<String>,
) -> Result<(Vec<crate::mesh::Texture>, Vec<Option<u32>>), SceneError> {
    use crate::mesh::{Sampler, TexWrap, Texture};
    use gltf::texture::{MagFilter, MinFilter, WrappingMode};
    let base = file.parent().filter(|p| !p.as_os_str().is_empty());
    let base = base.unwrap_or(Path::new("."));
    // Decoded images by glTF image index (None: not readable).
    let mut images: Vec<Option<(u32, u32, Vec<u8>)>> = Vec::new();
    for image in document.images() {
        let decoded = no_panic(file, "decoding an image", || {
            gltf::image::Data::from_source(image.source(), Some(base), buffers)
        })?;
        images.push(match decoded {
            Ok(d) => match to_rgba8(&d) {
                Some(rgba) => Some((d.width, d.height, rgba)),
                None => {
                    warnings.push(format!(
                        "{}: image {}: its pixel format {:?} is not supported; textures using it are drawn with their factor",
                        file.display(),
                        image.index(),
                        d.format
                    ));
                    None
                }
            },
            Err(e) => {
                warnings.push(format!(
                    "{}: image {}: cannot be read ({e}); textures using it are drawn with their factor",
                    file.display(),
                    image.index()
                ));
                None
            }
        });
    }
    let wrap = |w: WrappingMode| match w {
        WrappingMode::Repeat => TexWrap::Repeat,
        WrappingMode::MirroredRepeat => TexWrap::MirroredRepeat,
        WrappingMode::ClampToEdge => TexWrap::ClampToEdge,
    };
    let (mut textures, mut index_of) = (Vec::new(), Vec::new());
    for texture in document.textures() {
        let Some((width, height, rgba)) =
            images.get(texture.source().index()).and_then(|i| i.clone())
        else {
            index_of.push(None);
            continue;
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

/// Decoded pixels as RGBA8 (16-bit channels keep their high byte).
pub(super) fn to_rgba8(d: &gltf::image::Data) -> Option<Vec<u8>> {
    use gltf::image::Format;
    let p = &d.pixels;
    let px = (d.width as usize) * (d.height as usize);
    let out: Vec<u8> = match d.format {
        Format::R8G8B8A8 => p.clone(),
        Format::R8G8B8 => p
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], 255])
            .collect(),
        Format::R8G8 => p
            .chunks_exact(2)
            .flat_map(|c| [c[0], c[0], c[0], c[1]])
            .collect(),
        Format::R8 => p.iter().flat_map(|&c| [c, c, c, 255]).collect(),
        Format::R16G16B16A16 => p.chunks_exact(2).map(|c| c[1]).collect(),
        Format::R16G16B16 => p
            .chunks_exact(6)
            .flat_map(|c| [c[1], c[3], c[5], 255])
            .collect(),
        _ => return None,
    };
    (out.len() == 4 * px && px > 0).then_some(out)
}

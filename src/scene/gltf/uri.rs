//! A glTF file's URIs (`data:` base64, `file:`, or a path relative to the
//! file, percent-decoded) and its buffers, read with bounds: a URI naming
//! a device or a huge file is read no further than the bytes it may hold.

use std::{
    io::Read,
    path::{Path, PathBuf},
};

/// The bytes `uri` names, relative to `base`. A file is read up to `limit`
/// bytes; past that it is refused (`exact == false`) or cut at `limit`
/// (`exact`: a buffer reads the `byteLength` it declares).
pub(super) fn read(uri: &str, base: &Path, limit: u64, exact: bool) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let payload = rest.split_once(";base64,").map_or(rest, |(_, p)| p);
        return base64::decode(payload).map_err(|e| format!("its data URI is not base64: {e}"));
    }
    let path = match uri
        .strip_prefix("file://")
        .or_else(|| uri.strip_prefix("file:"))
    {
        Some(p) => PathBuf::from(p),
        None if uri.contains(':') => {
            return Err(format!(
                "its URI {uri:?} has a scheme other than data: or file:"
            ));
        }
        None => base.join(
            &*urlencoding::decode(uri)
                .map_err(|e| format!("its URI {uri:?} is not UTF-8 once decoded: {e}"))?,
        ),
    };
    let mut bytes = Vec::new();
    std::fs::File::open(&path)
        .and_then(|f| f.take(limit.saturating_add(1)).read_to_end(&mut bytes))
        .map_err(|e| format!("{}: {e}", path.display()))?;
    if bytes.len() as u64 > limit {
        if !exact {
            return Err(format!(
                "{}: longer than the {} left of the file's texture budget",
                path.display(),
                super::textures::size(limit)
            ));
        }
        bytes.truncate(limit as usize);
    }
    Ok(bytes)
}

/// Every buffer of `document`: the GLB's binary chunk (`blob`), a `data:`
/// URI's or a file's, each at least its `byteLength` and padded to a
/// multiple of 4 (as `gltf::import_buffers`, which reads a file to its end).
pub(super) fn read_buffers(
    document: &gltf::Document,
    base: &Path,
    mut blob: Option<Vec<u8>>,
) -> Result<Vec<gltf::buffer::Data>, String> {
    let mut out = Vec::new();
    for buffer in document.buffers() {
        let (i, length) = (buffer.index(), buffer.length());
        let mut data = match buffer.source() {
            gltf::buffer::Source::Bin => blob
                .take()
                .ok_or_else(|| format!("buffer {i}: no GLB binary chunk holds it"))?,
            gltf::buffer::Source::Uri(uri) => {
                read(uri, base, length as u64, true).map_err(|e| format!("buffer {i}: {e}"))?
            }
        };
        if data.len() < length {
            return Err(format!(
                "buffer {i}: its byteLength is {length}, its data {} bytes",
                data.len()
            ));
        }
        data.resize(data.len().next_multiple_of(4), 0);
        out.push(gltf::buffer::Data(data));
    }
    Ok(out)
}

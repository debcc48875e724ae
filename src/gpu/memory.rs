//! What a scene needs of device memory, checked against what the device
//! offers before anything is allocated: a clear refusal instead of an
//! allocation failure midway (or, on a CPU implementation whose device
//! memory is host memory, an OOM kill).

use super::{Context, GpuError, window::Window};
use crate::{bind::Binding, flat::Flat, scene::Scene};

/// Bytes per slot of the propagation buffers: parent index, local and world.
const PROPAGATION_BYTES: u64 = 4 + 48 + 48;
/// Bytes per animated slot (its record) and per placement (its clock).
const SAMPLING_BYTES: u64 = 24;
const CLOCK_BYTES: u64 = 16;
/// Bytes per drawn placement and level of detail: its place in the
/// placement list and its visible-list entry.
const DRAW_BYTES: u64 = 8 + 64;

/// Device bytes of the per-slot and per-placement buffers of `flat`'s
/// propagation, of `binding`'s sampling and, with `draw`, of the draw
/// pass's placement lists (meshes, textures and skinning are small beside
/// them and left out).
pub fn scene_bytes(scene: &Scene, flat: &Flat, binding: Option<&Binding>, draw: bool) -> u64 {
    let slots = Window::new(flat.parent.len() as u32, 1, u64::MAX).padded as u64;
    let mut bytes = slots * PROPAGATION_BYTES;
    if let Some(b) = binding {
        bytes += b.slots.len() as u64 * SAMPLING_BYTES + b.placements.len() as u64 * CLOCK_BYTES;
    }
    if draw {
        let levels: Vec<u64> = scene.meshes.iter().map(|m| m.levels() as u64).collect();
        bytes += flat
            .source
            .iter()
            .filter(|s| s.cell == crate::flat::NOT_A_CELL)
            .filter_map(|s| scene.nodes[s.node as usize].mesh)
            .map(|m| levels[m as usize] * DRAW_BYTES)
            .sum::<u64>();
    }
    bytes
}

/// Refuses `scene` of `nodes` nodes needing `bytes` of device memory when
/// the device offers less ([`super::DeviceInfo::device_memory`]).
pub fn check(ctx: &Context, scene: &Scene, nodes: usize, bytes: u64) -> Result<(), GpuError> {
    let (available, source) = ctx.info.device_memory;
    if bytes > available {
        return Err(GpuError::DeviceMemory {
            file: scene.file.clone(),
            nodes,
            bytes,
            available,
            origin: source,
        });
    }
    Ok(())
}

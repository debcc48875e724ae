//! The Vulkan layer: the only module that imports `ash`.
//!
//! - [`context`]: instance (+ validation layer and a counting debug
//!   messenger), physical-device choice, device, queue, allocator.
//! - [`buffer`]: named buffers from gpu-allocator, upload and readback.
//! - [`pipeline`]: compute pipelines from the SPIR-V `build.rs` made.
//! - [`plan`]: how levels are grouped into dispatches (no `ash` here).
//! - [`animate`]: the animation-sampling pass writing animated locals.
//! - [`propagate`]: the world-transform pass and its buffers, and one frame
//!   (sample → propagate) in one command buffer.
//!
//! Ownership and destruction order are in `ARCHITECTURE.md`; objects made
//! in sequence are owned by [`guard`]s.

pub mod animate;
pub mod buffer;
pub mod context;
pub mod draw;
pub mod fault;
pub mod guard;
pub mod image;
pub mod memory;
pub mod overlay;
pub mod pipeline;
pub mod plan;
pub mod present;
pub mod propagate;
pub mod roofline;
pub mod skin;
pub mod stage;
pub mod storage_window;

pub use buffer::{Buffer, BufferDesc};
pub use context::{
    Context, ContextDesc, DeviceInfo, SKIP_VALIDATION_LAYER_ENV, ValidationReport, ValidationWatch,
    validation_layer_optional,
};
pub use guard::{Destroy, Guard, build};
pub use propagate::Propagator;

use ash::vk;

/// What an install needs, printed wherever Vulkan is missing.
pub const INSTALL_HINT: &str = "install a Vulkan driver and loader; on Debian/Ubuntu without a GPU: \
     `apt-get install mesa-vulkan-drivers libvulkan1` (add `vulkan-validationlayers` for --validation)";

#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("cannot load the Vulkan library ({0}); {INSTALL_HINT}")]
    NoLoader(String),
    #[error("no Vulkan device found; {INSTALL_HINT}")]
    NoDevice,
    #[error("no Vulkan device matches --device {filter:?}; devices: {available}")]
    NoMatchingDevice { filter: String, available: String },
    #[error(
        "validation was asked for (--validation or ORRERY_VALIDATION=1) but the layer \
         VK_LAYER_KHRONOS_validation is not installed: `apt-get install vulkan-validationlayers` \
         (or set ORRERY_SKIP_VALIDATION_LAYER=1 to run without it)"
    )]
    NoValidationLayer,
    #[error(
        "this Vulkan device cannot draw: orrery needs Vulkan 1.3 dynamic rendering \
         (use a current driver; lavapipe from Mesa 22.3 or later has it)"
    )]
    NoRendering,
    #[error(
        "this Vulkan device or window cannot present (no VK_KHR_swapchain or no supported surface format)"
    )]
    NoSwapchain,
    #[error(
        "{}: the scene ({nodes} nodes) needs about {} of device memory but this device offers {} ({origin})",
        file.display(), human_bytes(*bytes), human_bytes(*available)
    )]
    DeviceMemory {
        file: std::path::PathBuf,
        nodes: usize,
        bytes: u64,
        available: u64,
        origin: &'static str,
    },
    #[error("the window's overlay UI failed: {0}")]
    Overlay(String),
    #[error("the validation layer reported {0} errors")]
    ValidationErrors(u64),
    #[error("Vulkan call {call} failed: {result}")]
    Vk {
        call: &'static str,
        result: vk::Result,
    },
    #[error("GPU memory allocation for {name} failed: {source}")]
    Alloc {
        name: String,
        source: gpu_allocator::AllocationError,
    },
    #[error(
        "the scene is too large for this device: buffer {buffer} needs {bytes} bytes \
         ({nodes} {unit} × {per_node} bytes) but the device's maxStorageBufferRange is {limit} bytes \
         (at most {max_nodes} {unit})"
    )]
    TooLarge {
        buffer: &'static str,
        /// What `nodes` counts: "nodes", "placements", "skinned vertices", ….
        unit: &'static str,
        nodes: usize,
        per_node: u64,
        bytes: u64,
        limit: u64,
        max_nodes: u64,
    },
}

impl GpuError {
    /// A buffer of `items` `unit` of `per` bytes each, past `limit` bytes.
    pub fn too_large(
        buffer: &'static str,
        unit: &'static str,
        items: u64,
        per: u64,
        limit: u64,
    ) -> GpuError {
        GpuError::TooLarge {
            buffer,
            unit,
            nodes: items as usize,
            per_node: per,
            bytes: items * per,
            limit,
            max_nodes: limit / per.max(1),
        }
    }
}

/// `1.23 GB`, `45.6 MB`.
fn human_bytes(b: u64) -> String {
    if b >= 1_000_000_000 {
        format!("{:.2} GB", b as f64 / 1e9)
    } else {
        format!("{:.1} MB", b as f64 / 1e6)
    }
}

/// Attaches the name of the Vulkan call to a `vk::Result`.
pub(crate) trait VkCall<T> {
    fn call(self, name: &'static str) -> Result<T, GpuError>;
}

impl<T> VkCall<T> for Result<T, vk::Result> {
    fn call(self, name: &'static str) -> Result<T, GpuError> {
        self.map_err(|result| GpuError::Vk { call: name, result })
    }
}

/// Asks the C allocator to keep memory it frees instead of handing it back
/// to the kernel at once. A software Vulkan implementation (lavapipe)
/// allocates and frees a few 4 MB blocks per frame on its queue thread;
/// glibc returned each to the kernel (`madvise`) and the next frame faulted
/// it back in page by page: ~14 % of a 1280×720 window frame here, 24 → 28
/// fps. Up to 64 MB stay reserved per arena; blocks over 32 MB are still
/// mapped and unmapped on their own. Elsewhere than glibc, nothing to do.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; called before other
    // threads start allocating.
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
    }
}

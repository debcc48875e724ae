//! Fault injection, for the tests: makes the k-th Vulkan object creation or
//! memory allocation of this thread fail as if the device were out of
//! memory, so every error path of every constructor can be run (and the
//! validation layer can count what it leaves alive at `vkDestroyDevice`).
//!
//! Every creation in `gpu` calls [`check`] just before it. Off unless
//! [`fail_at`] is called, or `ORRERY_FAULT_AT=k` is set when a
//! [`super::Context`] is created (the commands' hook).

use std::cell::Cell;

use ash::vk;

use super::GpuError;

thread_local! {
    /// (creations so far, the one that fails; 0: none).
    static FAULT: Cell<(u64, u64)> = const { Cell::new((0, 0)) };
}

/// Makes the `k`-th creation from now on fail (`None`: none), and restarts
/// the count.
pub fn fail_at(k: Option<u64>) {
    FAULT.with(|f| f.set((0, k.unwrap_or(0))));
}

/// Creations counted since [`fail_at`].
pub fn creations() -> u64 {
    FAULT.with(|f| f.get().0)
}

/// Reads `ORRERY_FAULT_AT` (once per context, at its creation).
pub(crate) fn from_env() {
    if let Some(k) = std::env::var("ORRERY_FAULT_AT")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        fail_at(Some(k));
    }
}

/// Counts one creation of `call`, failing it if it is the chosen one.
pub(crate) fn check(call: &'static str) -> Result<(), GpuError> {
    FAULT.with(|f| {
        let (n, k) = f.get();
        f.set((n + 1, k));
        if n + 1 == k {
            log::warn!("fault injection: {call} (creation {k}) fails");
            Err(GpuError::Vk {
                call,
                result: vk::Result::ERROR_OUT_OF_DEVICE_MEMORY,
            })
        } else {
            Ok(())
        }
    })
}

/// [`check`] as a bool, for calls whose error type is not [`GpuError`]
/// (gpu-allocator's): whether this creation is the one that fails.
pub(crate) fn injected(call: &'static str) -> bool {
    check(call).is_err()
}

/// [`check`] for call sites that match on a `vk::Result`.
pub(crate) fn vk(call: &'static str) -> Result<(), vk::Result> {
    check(call).map_err(|_| vk::Result::ERROR_OUT_OF_DEVICE_MEMORY)
}

//! What the fuzz targets share: an allocation cap and the checks each runs
//! on whatever loads.

use std::{
    alloc::{GlobalAlloc, Layout, System},
    path::Path,
    sync::atomic::{AtomicUsize, Ordering},
};

use orrery::{
    bind::Binding,
    cpu, flat,
    scene::{self, Format, LoadOptions, graph},
    skin,
};

/// No input may make orrery hold more than this at once: a small file that
/// asks for gigabytes must be refused by the loader before it allocates.
pub const ALLOCATION_CAP: usize = 512 << 20;

/// The texture budget the targets load with ([`LoadOptions::texture_budget`];
/// the default, 1 GiB, is past [`ALLOCATION_CAP`]).
pub const TEXTURE_BUDGET: u64 = 64 << 20;

/// Flattening and propagation run only on scenes that expand to at most this
/// many nodes (the loaders accept up to 2²⁵; the budget check for those is
/// the loaders' own job, not a fuzzer's).
pub const MAX_FLAT_NODES: u64 = 1 << 16;

/// The system allocator, counting live bytes and aborting past
/// [`ALLOCATION_CAP`] (libFuzzer then reports the input).
pub struct Capped;

static LIVE: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to `System`, only counting.
unsafe impl GlobalAlloc for Capped {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let live = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        if live > ALLOCATION_CAP {
            eprintln!(
                "allocation cap: {} bytes live after a request of {} (cap {ALLOCATION_CAP})",
                live,
                layout.size()
            );
            std::process::abort();
        }
        // SAFETY: the caller's layout, passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: `ptr` came from `alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > layout.size() {
            let grow = new_size - layout.size();
            if LIVE.fetch_add(grow, Ordering::Relaxed) + grow > ALLOCATION_CAP {
                eprintln!("allocation cap: a reallocation to {new_size} bytes");
                std::process::abort();
            }
        } else {
            LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
        }
        // SAFETY: as `alloc`/`dealloc`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Loads `data` as `format`; on success, checks what every command does
/// next: the graph's expanded size, clip binding, skinned primitives, and,
/// for scenes of at most [`MAX_FLAT_NODES`], flattening and (with
/// `propagate`) f64, f32 and tiled CPU propagation.
pub fn check(data: &[u8], format: Format, propagate: bool) {
    let name = match format {
        Format::Gltf => "fuzz.gltf",
        Format::Ron => "fuzz.ron",
    };
    let Ok(s) = scene::load_bytes(Path::new(name), data, format, &LoadOptions {
        texture_budget: TEXTURE_BUDGET,
        ..LoadOptions::default()
    }) else {
        return;
    };
    let Ok(size) = graph::validate(&s) else {
        panic!("a scene that loaded fails validation");
    };
    if size > MAX_FLAT_NODES {
        return;
    }
    let f = flat::flatten(&s);
    assert_eq!(f.len() as u64, size, "flattened size against the validated size");
    let _ = skin::drawn_primitives(&s, &f);
    let binding = (!s.clips.is_empty())
        .then(|| Binding::new(&s, &f, 0, None).ok().map(|b| b.0))
        .flatten();
    if !propagate {
        return;
    }
    let locals = match &binding {
        Some(b) => b.locals_f64(&s.clips, &f, 0.37),
        None => f.local.clone(),
    };
    let w64 = cpu::propagate_f64(&f.parent, &locals);
    let l32 = match &binding {
        Some(b) => b.locals_f32(&cpu::locals_f32(&f.local), 0.37),
        None => cpu::locals_f32(&f.local),
    };
    let w32 = cpu::propagate_f32(&f.parent, &l32);
    let plan = cpu::CpuPlan::new(&f.parent, &f.level_offsets);
    let mut tiled = Vec::new();
    plan.run(&f.parent, &l32, &mut tiled);
    assert_eq!(w64.len(), f.len());
    assert_eq!(w32.len(), f.len());
    assert_eq!(tiled.len(), f.len());
}

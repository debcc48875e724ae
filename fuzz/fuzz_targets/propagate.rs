//! Whatever loads (the first byte picks RON or glTF), flattened and
//! propagated on the CPU in f64, f32 and tiled f32, bounded in size.
#![no_main]

#[global_allocator]
static ALLOC: orrery_fuzz::Capped = orrery_fuzz::Capped;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Some((&first, rest)) = data.split_first() else {
        return;
    };
    let format = if first & 1 == 0 {
        orrery::scene::Format::Ron
    } else {
        orrery::scene::Format::Gltf
    };
    orrery_fuzz::check(rest, format, true);
});

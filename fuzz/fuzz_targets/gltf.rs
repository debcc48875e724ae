//! glTF and GLB bytes through the whole loader (container, JSON, validation,
//! buffers, meshes, skins, textures, animation), then clip binding.
#![no_main]

#[global_allocator]
static ALLOC: orrery_fuzz::Capped = orrery_fuzz::Capped;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    orrery_fuzz::check(data, orrery::scene::Format::Gltf, false);
});

//! RON bytes: parsing, graph validation, flattening and clip binding.
#![no_main]

#[global_allocator]
static ALLOC: orrery_fuzz::Capped = orrery_fuzz::Capped;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    orrery_fuzz::check(data, orrery::scene::Format::Ron, false);
});

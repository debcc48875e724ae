// Bindings 0-6 of the sets that draw.wgsl and skin_drawn.wgsl share (the
// same buffers, src/gpu/draw/pipelines.rs and drawn.rs): the visible
// entries cull.wgsl wrote, four vec4 each (rows of [L | t], tint bits in x;
// a skinned entry's fourth vec4 holds its first palette entry's bits in y
// and its first morph weight's in z), and the list lengths; the skinning
// pass's palettes, their rigid parts (dual-quaternion mode) and vertex
// records (joints, weights: skin.wgsl, skin_blend.inc); the morph deltas
// and every morphed placement's weights (skin.wgsl sample_weights).
@group(0) @binding(0) var<storage, read> entries: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read> counts: array<u32>;
@group(0) @binding(2) var<storage, read> palette: array<Affine>;
@group(0) @binding(3) var<storage, read> rigid: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> skin_records: array<vec4<u32>>;
@group(0) @binding(5) var<storage, read> deltas: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> morph_weights: array<f32>;

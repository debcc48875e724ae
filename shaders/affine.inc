// A 3×4 affine matrix as three rows (src/math/affine.rs, Affine32: the
// layout of every locals, worlds and palette buffer).
struct Affine {
    r0: vec4<f32>,
    r1: vec4<f32>,
    r2: vec4<f32>,
}

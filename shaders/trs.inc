// The local transform T·R·S as the three rows of a 3×4 affine matrix, from
// a unit quaternion (the same operations as src/bind/mod.rs,
// trs_to_affine32). Shared by the sampler, the blend and the travel pass;
// include affine.inc first.

fn trs_to_affine(t: vec3<f32>, q: vec4<f32>, s: vec3<f32>) -> Affine {
    let x = q.x;
    let y = q.y;
    let z = q.z;
    let w = q.w;
    let c0 = vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)) * s.x;
    let c1 = vec3<f32>(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)) * s.y;
    let c2 = vec3<f32>(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)) * s.z;
    return Affine(
        vec4<f32>(c0.x, c1.x, c2.x, t.x),
        vec4<f32>(c0.y, c1.y, c2.y, t.y),
        vec4<f32>(c0.z, c1.z, c2.z, t.z),
    );
}

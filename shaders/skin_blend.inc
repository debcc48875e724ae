// The skinning blend, shared by draw.wgsl's vs_skinned (what is drawn) and
// skin.wgsl's skin_vertices (its compute mirror, read back by `dump
// --vertices` and `validate`): both include this file (build.rs), so the
// positions checked are the positions drawn.
//
// Morph targets come first (glTF's order): morph_position / morph_normal
// add Σ wⱼ·Δⱼ to the vertex, target by target, zero weights skipped (as
// src/skin.rs morph_f32), from the `k` weights at `weights` and the deltas
// the vertex record names.
//
// The including shader declares:
//   palette: array<Affine>          per palette entry, world(joint) × IBM
//   rigid: array<vec4<f32>>         dual-quaternion mode: per entry its polar
//                                   stretch P (three rows), then the unit dual
//                                   quaternion (real, dual) of its rigid part
//   skin_records: array<vec4<u32>>  per vertex of a skinned primitive, four
//                                   vec4: (position bits, first delta), the
//                                   eight joints as u16 pairs, weights 0-3,
//                                   weights 4-7
//   deltas: array<vec4<f32>>        per vertex and target: position delta,
//                                   normal delta
//   morph_weights: array<f32>       per morphed placement, its weights
//
// skin_matrix(base, rec, own, mode, eight): the blended matrix of the vertex whose
// record starts at vec4 `rec`, for the placement whose palette starts at
// `base`; `own` is the entry of the node's own world, used when every weight
// is zero; influences 5-8 are read only where `eight` says the primitive has
// any. Both blends use the weights divided by their sum (summed left to
// right, one reciprocal, one product each: src/skin.rs blend_weights_f32);
// zero weights are skipped, in order. mode 0: linear blending; mode 1:
// two-phase dual quaternions (Kavan et al. 2008): the stretches blended
// linearly, the rigid parts as dual quaternions flipped to the hemisphere of
// the heaviest influence (the first of equal weights: src/skin.rs heaviest),
// as src/skin.rs does on the CPU.

fn morph_position(p: vec3<f32>, rec: u32, weights: u32, k: u32) -> vec3<f32> {
    var q = p;
    let first = skin_records[rec].w;
    for (var j = 0u; j < k; j++) {
        let w = morph_weights[weights + j];
        if w != 0.0 {
            q = q + deltas[first + 2u * j].xyz * w;
        }
    }
    return q;
}

fn morph_normal(n: vec3<f32>, rec: u32, weights: u32, k: u32) -> vec3<f32> {
    var m = n;
    let first = skin_records[rec].w;
    for (var j = 0u; j < k; j++) {
        let w = morph_weights[weights + j];
        if w != 0.0 {
            m = m + deltas[first + 2u * j + 1u].xyz * w;
        }
    }
    return m;
}

fn skin_quat_mul(a: vec4<f32>, b: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(
        a.w * b.xyz + b.w * a.xyz + cross(a.xyz, b.xyz),
        a.w * b.w - dot(a.xyz, b.xyz),
    );
}

// The blend so far. The eight influences are added by straight-line calls
// with constant components, not a loop indexing a vector: llvmpipe spills a
// dynamically indexed vector to memory and pays for it per vertex.
struct SkinAcc {
    m0: vec4<f32>,
    m1: vec4<f32>,
    m2: vec4<f32>,
    // Dual quaternions: the blended real and dual parts, and the heaviest
    // influence's real part (the hemisphere the others are flipped to).
    real: vec4<f32>,
    dual: vec4<f32>,
    pivot: vec4<f32>,
    any: bool,
}

fn skin_add_linear(a: SkinAcc, base: u32, w: f32, joint: u32) -> SkinAcc {
    if !(w > 0.0) {
        return a;
    }
    var r = a;
    let e = palette[base + joint];
    r.m0 += e.r0 * w;
    r.m1 += e.r1 * w;
    r.m2 += e.r2 * w;
    r.any = true;
    return r;
}

fn skin_add_dq(a: SkinAcc, base: u32, w: f32, joint: u32) -> SkinAcc {
    if !(w > 0.0) {
        return a;
    }
    var r = a;
    let k = (base + joint) * 5u;
    r.m0 += rigid[k] * w;
    r.m1 += rigid[k + 1u] * w;
    r.m2 += rigid[k + 2u] * w;
    let q = rigid[k + 3u];
    var s = w;
    if dot(r.pivot, q) < 0.0 {
        s = -w;
    }
    r.real += q * s;
    r.dual += rigid[k + 4u] * s;
    r.any = true;
    return r;
}

fn skin_add(a: SkinAcc, base: u32, w: f32, joint: u32, mode: u32) -> SkinAcc {
    if mode == 1u {
        return skin_add_dq(a, base, w, joint);
    }
    return skin_add_linear(a, base, w, joint);
}

// The joint of the heaviest of the weights so far (`h`: weight, joint),
// against weight `w` of `joint`: strictly heavier replaces it, so the first
// of equal weights stays.
fn skin_heavier(h: vec2<u32>, w: f32, joint: u32) -> vec2<u32> {
    if w > bitcast<f32>(h.x) {
        return vec2<u32>(bitcast<u32>(w), joint);
    }
    return h;
}

fn skin_matrix(base: u32, rec: u32, own: u32, mode: u32, eight: bool) -> Affine {
    let j = skin_records[rec + 1u];
    var wa = bitcast<vec4<f32>>(skin_records[rec + 2u]);
    var wb = vec4<f32>(0.0);
    if eight {
        wb = bitcast<vec4<f32>>(skin_records[rec + 3u]);
    }
    let sum = wa.x + wa.y + wa.z + wa.w + wb.x + wb.y + wb.z + wb.w;
    var inv = 0.0;
    if sum > 0.0 {
        inv = 1.0 / sum;
    }
    let zero = vec4<f32>(0.0);
    var a = SkinAcc(zero, zero, zero, zero, zero, zero, false);
    // The pivot is chosen from the weights as stored (before the division).
    if mode == 1u {
        var h = vec2<u32>(0u, 0u);
        h = skin_heavier(h, wa.x, j.x & 0xffffu);
        h = skin_heavier(h, wa.y, j.x >> 16u);
        h = skin_heavier(h, wa.z, j.y & 0xffffu);
        h = skin_heavier(h, wa.w, j.y >> 16u);
        h = skin_heavier(h, wb.x, j.z & 0xffffu);
        h = skin_heavier(h, wb.y, j.z >> 16u);
        h = skin_heavier(h, wb.z, j.w & 0xffffu);
        h = skin_heavier(h, wb.w, j.w >> 16u);
        a.pivot = rigid[(base + h.y) * 5u + 3u];
    }
    wa = wa * inv;
    wb = wb * inv;
    a = skin_add(a, base, wa.x, j.x & 0xffffu, mode);
    a = skin_add(a, base, wa.y, j.x >> 16u, mode);
    a = skin_add(a, base, wa.z, j.y & 0xffffu, mode);
    a = skin_add(a, base, wa.w, j.y >> 16u, mode);
    if eight {
        a = skin_add(a, base, wb.x, j.z & 0xffffu, mode);
        a = skin_add(a, base, wb.y, j.z >> 16u, mode);
        a = skin_add(a, base, wb.z, j.w & 0xffffu, mode);
        a = skin_add(a, base, wb.w, j.w >> 16u, mode);
    }
    if !a.any {
        let e = palette[own];
        return e;
    }
    if mode != 1u {
        return Affine(a.m0, a.m1, a.m2);
    }
    let n = length(a.real);
    let real = a.real / n;
    let dual = a.dual / n;
    let t = skin_quat_mul(dual, vec4<f32>(-real.xyz, real.w)) * 2.0;
    // M = R(real)·S, with the translation in w.
    let x = real.x;
    let y = real.y;
    let z = real.z;
    let ww = real.w;
    let r0 = vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * ww), 2.0 * (x * z + y * ww));
    let r1 = vec3<f32>(2.0 * (x * y + z * ww), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * ww));
    let r2 = vec3<f32>(2.0 * (x * z - y * ww), 2.0 * (y * z + x * ww), 1.0 - 2.0 * (x * x + y * y));
    let s0 = a.m0.xyz;
    let s1 = a.m1.xyz;
    let s2 = a.m2.xyz;
    return Affine(
        vec4<f32>(s0 * r0.x + s1 * r0.y + s2 * r0.z, t.x),
        vec4<f32>(s0 * r1.x + s1 * r1.y + s2 * r1.z, t.y),
        vec4<f32>(s0 * r2.x + s1 * r2.y + s2 * r2.z, t.z),
    );
}

// The vertex `p` placed by a blended matrix (draw.wgsl's place() uses the
// same expression).
fn skin_apply(w: Affine, p: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(w.r0.xyz, p) + w.r0.w, dot(w.r1.xyz, p) + w.r1.w, dot(w.r2.xyz, p) + w.r2.w);
}

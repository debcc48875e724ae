// GPU skinning, after propagation (src/gpu/skin.rs).
//
// skin_palette: one invocation per palette entry: palette[i] =
//   worlds[joint slot] × inverse_bind[ibm index] (the same operation order
//   as propagate.wgsl's compose and Affine32::compose). Each skinned
//   placement has one entry per joint and a last one, its node's own world
//   (with an identity "inverse bind"), for vertices whose weights are all
//   zero. In dual-quaternion mode the entry is also split into its polar
//   stretch and unit dual quaternion.
// skin_bounds: one invocation per skinned placement: a sphere holding every
//   vertex it can draw. The vertices a joint influences lie, in the joint's
//   frame, in a sphere (centre c, radius r, from the bind pose, computed on
//   the CPU); world(joint) moves it to centre W·c, radius r·‖L‖_F. A
//   linear blend with weights summing to one is a convex combination, so it
//   stays in the sphere around all the joints' spheres (grown by the
//   weights' distance from a sum of one). The cull pass tests that sphere
//   and picks the level of detail by its size.
// skin_vertices: the compute mirror of draw.wgsl's vs_skinned, for readback
//   (`dump --vertices`, `validate`): one invocation per (placement, vertex)
//   of one skinned primitive, the same morph_position() and skin_matrix()
//   (skin_blend.inc).
// sample_weights: first, one invocation per morphed slot whose weights a
//   clip animates: its placement's clip time (as sample.wgsl forms it), the
//   key by binary search, then per target STEP, LINEAR or CUBICSPLINE (the
//   tangents times the key interval), as src/anim/weights.rs sample_packed.
//   Other slots keep the static weights the buffer was filled with.

//!include affine.inc

struct Params {
    // skin_palette: a = entries. skin_bounds: a = skinned placements.
    // skin_vertices: a = first vertex record, b = vertices, c = first
    // placement record, d = placements, e = first output vertex, f = joints
    // of the skin (the index of the node's own world in a palette).
    a: u32,
    b: u32,
    c: u32,
    d: u32,
    e: u32,
    f: u32,
    // 0: linear blending; 1: dual quaternions (two-phase).
    mode: u32,
    // skin_vertices: 1 where the primitive has influences 5-8.
    g: u32,
    // skin_vertices: the primitive's morph targets.
    h: u32,
    // sample_weights: the frame's time.
    time: f32,
    // skin_palette, skin_bounds: the first slot of the worlds window.
    worlds_base: u32,
    pad1: u32,
}

const WORKGROUP: u32 = 64u;

var<immediate> params: Params;

@group(0) @binding(0) var<storage, read> worlds: array<Affine>;
// Per palette entry: joint slot, inverse-bind index.
@group(0) @binding(1) var<storage, read> palette_src: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read> inverse_bind: array<Affine>;
@group(0) @binding(3) var<storage, read_write> palette: array<Affine>;
// Per vertex of each skinned primitive: four vec4 (skin_blend.inc).
@group(0) @binding(4) var<storage, read> skin_records: array<vec4<u32>>;
// Per skinned placement of a primitive (skin_vertices): its first palette
// entry.
@group(0) @binding(5) var<storage, read> placements: array<u32>;
// skin_vertices' output: one vec4 (x, y, z, 1) per vertex per placement.
@group(0) @binding(6) var<storage, read_write> skinned: array<vec4<f32>>;
// Per palette entry: the sphere (centre xyz in the joint's frame, radius w;
// w < 0 for a joint that moves no vertex) of the vertices it influences.
@group(0) @binding(7) var<storage, read> joint_spheres: array<vec4<f32>>;
// Dual-quaternion mode: per palette entry five vec4 (skin_blend.inc).
@group(0) @binding(8) var<storage, read_write> rigid: array<vec4<f32>>;
// Per skinned placement: (first palette entry, entries, weight-sum slack
// bits, first morph weight or ~0) in, and two vec4 out: the world sphere
// (centre, radius), then (first palette entry bits, first morph weight
// bits, _, _) for the cull pass to hand on.
@group(0) @binding(9) var<storage, read> bound_src: array<vec4<u32>>;
@group(0) @binding(10) var<storage, read_write> bounds: array<vec4<f32>>;
// Per vertex of a morphed primitive, per target: its position and normal
// deltas (two vec4), from the index in the vertex record's first vec4.
@group(0) @binding(11) var<storage, read> deltas: array<vec4<f32>>;
// Per morphed slot: (slot, placement, first weight, weight channel or ~0).
@group(0) @binding(12) var<storage, read> morph_slots: array<vec4<u32>>;
// Per weight channel: (first time, keys, first value, interpolation |
// targets << 2); then the keys' times and values.
@group(0) @binding(13) var<storage, read> weight_channels: array<vec4<u32>>;
@group(0) @binding(14) var<storage, read> weight_times: array<f32>;
@group(0) @binding(15) var<storage, read> weight_values: array<f32>;
// Every morphed slot's weights (static ones as uploaded).
@group(0) @binding(16) var<storage, read_write> morph_weights: array<f32>;
// Per placement: clock offset, speed, clip duration, wrap code.
@group(0) @binding(17) var<storage, read> morph_clocks: array<vec4<f32>>;
// skin_vertices: per placement record, its first weight (~0: unmorphed).
@group(0) @binding(18) var<storage, read> placement_morph: array<u32>;

fn compose_row(a: vec4<f32>, l: Affine) -> vec4<f32> {
    return l.r0 * a.x + l.r1 * a.y + l.r2 * a.z + vec4<f32>(0.0, 0.0, 0.0, a.w);
}

fn index(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    return gid.x + gid.y * groups.x * WORKGROUP;
}

@compute @workgroup_size(64)
fn skin_palette(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let i = index(gid, groups);
    if i >= params.a {
        return;
    }
    let src = palette_src[i];
    let w = worlds[src.x - params.worlds_base];
    let b = inverse_bind[src.y];
    let p = Affine(compose_row(w.r0, b), compose_row(w.r1, b), compose_row(w.r2, b));
    palette[i] = p;
    if params.mode == 1u {
        split(i, p);
    }
}

// A = Q·P by the polar decomposition (Newton's X ← (X + X⁻ᵀ)/2, eight
// steps, as skin.rs's split_f32; a reflection goes into P); writes P's rows
// and the unit dual quaternion of (Q, t).
fn split(i: u32, m: Affine) {
    let a0 = vec3<f32>(m.r0.x, m.r1.x, m.r2.x);
    let a1 = vec3<f32>(m.r0.y, m.r1.y, m.r2.y);
    let a2 = vec3<f32>(m.r0.z, m.r1.z, m.r2.z);
    var c0 = a0;
    var c1 = a1;
    var c2 = a2;
    for (var k = 0u; k < 8u; k++) {
        let det = dot(c0, cross(c1, c2));
        if abs(det) < 1e-30 {
            break;
        }
        let i0 = cross(c1, c2) / det;
        let i1 = cross(c2, c0) / det;
        let i2 = cross(c0, c1) / det;
        c0 = (c0 + i0) * 0.5;
        c1 = (c1 + i1) * 0.5;
        c2 = (c2 + i2) * 0.5;
    }
    if dot(c0, cross(c1, c2)) < 0.0 {
        c0 = -c0;
        c1 = -c1;
        c2 = -c2;
    }
    let q = quat_from_rotation(c0, c1, c2);
    let t = vec3<f32>(m.r0.w, m.r1.w, m.r2.w);
    let base = i * 5u;
    // P = Qᵀ·A: row r is column r of Q against each column of A.
    rigid[base] = vec4<f32>(dot(c0, a0), dot(c0, a1), dot(c0, a2), 0.0);
    rigid[base + 1u] = vec4<f32>(dot(c1, a0), dot(c1, a1), dot(c1, a2), 0.0);
    rigid[base + 2u] = vec4<f32>(dot(c2, a0), dot(c2, a1), dot(c2, a2), 0.0);
    rigid[base + 3u] = q;
    rigid[base + 4u] = skin_quat_mul(vec4<f32>(t, 0.0), q) * 0.5;
}

// (x, y, z, w) of the rotation with columns c0, c1, c2 (Shepperd's method).
fn quat_from_rotation(c0: vec3<f32>, c1: vec3<f32>, c2: vec3<f32>) -> vec4<f32> {
    let trace = c0.x + c1.y + c2.z;
    var q: vec4<f32>;
    if trace > 0.0 {
        let s = sqrt(trace + 1.0) * 2.0;
        q = vec4<f32>((c1.z - c2.y) / s, (c2.x - c0.z) / s, (c0.y - c1.x) / s, 0.25 * s);
    } else if c0.x > c1.y && c0.x > c2.z {
        let s = sqrt(1.0 + c0.x - c1.y - c2.z) * 2.0;
        q = vec4<f32>(0.25 * s, (c1.x + c0.y) / s, (c2.x + c0.z) / s, (c1.z - c2.y) / s);
    } else if c1.y > c2.z {
        let s = sqrt(1.0 + c1.y - c0.x - c2.z) * 2.0;
        q = vec4<f32>((c1.x + c0.y) / s, 0.25 * s, (c2.y + c1.z) / s, (c2.x - c0.z) / s);
    } else {
        let s = sqrt(1.0 + c2.z - c0.x - c1.y) * 2.0;
        q = vec4<f32>((c2.x + c0.z) / s, (c2.y + c1.z) / s, 0.25 * s, (c0.y - c1.x) / s);
    }
    return normalize(q);
}

// The centre and radius of joint sphere `k` in the world.
fn joint_sphere(k: u32) -> vec4<f32> {
    let s = joint_spheres[k];
    if s.w < 0.0 {
        return s;
    }
    let w = worlds[palette_src[k].x - params.worlds_base];
    let c = vec3<f32>(dot(w.r0.xyz, s.xyz) + w.r0.w, dot(w.r1.xyz, s.xyz) + w.r1.w, dot(w.r2.xyz, s.xyz) + w.r2.w);
    let frobenius = sqrt(dot(w.r0.xyz, w.r0.xyz) + dot(w.r1.xyz, w.r1.xyz) + dot(w.r2.xyz, w.r2.xyz));
    return vec4<f32>(c, s.w * frobenius);
}

@compute @workgroup_size(64)
fn skin_bounds(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let i = index(gid, groups);
    if i >= params.a {
        return;
    }
    let src = bound_src[i];
    var lo = vec3<f32>(3.0e38);
    var hi = vec3<f32>(-3.0e38);
    for (var k = 0u; k < src.y; k++) {
        let s = joint_sphere(src.x + k);
        if s.w >= 0.0 {
            lo = min(lo, s.xyz - vec3<f32>(s.w));
            hi = max(hi, s.xyz + vec3<f32>(s.w));
        }
    }
    let centre = (lo + hi) * 0.5;
    var radius = 0.0;
    for (var k = 0u; k < src.y; k++) {
        let s = joint_sphere(src.x + k);
        if s.w >= 0.0 {
            radius = max(radius, length(s.xyz - centre) + s.w);
        }
    }
    // Weights summing to 1 + ε scale the blend about the origin; then f32
    // rounding of the sums above.
    radius += bitcast<f32>(src.z) * (length(centre) + radius);
    radius = radius * 1.001 + 1e-6 * length(centre);
    bounds[2u * i] = vec4<f32>(centre, radius);
    bounds[2u * i + 1u] = vec4<f32>(bitcast<f32>(src.x), bitcast<f32>(src.w), 0.0, 0.0);
}

@compute @workgroup_size(64)
fn skin_vertices(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let k = index(gid, groups);
    let n = params.b;
    if k >= n * params.d {
        return;
    }
    let placement = k / n;
    let v = k - placement * n;
    let base = placements[params.c + placement];
    let rec = (params.a + v) * 4u;
    var p = bitcast<vec4<f32>>(skin_records[rec]).xyz;
    let weights = placement_morph[params.c + placement];
    if params.h > 0u && weights != 0xffffffffu {
        p = morph_position(p, rec, weights, params.h);
    }
    let m = skin_matrix(base, rec, base + params.f, params.mode, params.g != 0u);
    skinned[params.e + k] = vec4<f32>(skin_apply(m, p), 1.0);
}

//!include clock.inc

@compute @workgroup_size(64)
fn sample_weights(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let i = index(gid, groups);
    if i >= params.a {
        return;
    }
    let m = morph_slots[i];
    if m.w == 0xffffffffu {
        return;
    }
    let ch = weight_channels[m.w];
    let clock = morph_clocks[m.y];
    let t = wrap_time(clock.x + clock.y * params.time, clock.z, clock.w);
    let n = ch.y;
    var k = 0u;
    var s = 0.0;
    var dt = 0.0;
    if n > 1u && t > weight_times[ch.x] {
        if t >= weight_times[ch.x + n - 1u] {
            k = n - 1u;
        } else {
            var lo = 0u;
            var hi = n - 1u;
            while hi - lo > 1u {
                let mid = (lo + hi) / 2u;
                if weight_times[ch.x + mid] <= t {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            k = lo;
            dt = weight_times[ch.x + lo + 1u] - weight_times[ch.x + lo];
            s = (t - weight_times[ch.x + lo]) * (1.0 / dt);
        }
    }
    let code = ch.w & 3u;
    let targets = ch.w >> 2u;
    let per = select(1u, 3u, code == 2u);
    let mid = per / 2u;
    let s2 = s * s;
    let s3 = s2 * s;
    for (var j = 0u; j < targets; j++) {
        let key = ch.z + (k * per + mid) * targets + j;
        var w = weight_values[key];
        if s != 0.0 && code == 1u {
            let b = weight_values[key + per * targets];
            w = w + (b - w) * s;
        } else if s != 0.0 && code == 2u {
            let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
            let h10 = s3 - 2.0 * s2 + s;
            let h01 = -2.0 * s3 + 3.0 * s2;
            let h11 = s3 - s2;
            let out_k = weight_values[key + targets];
            let next = weight_values[key + 3u * targets];
            let in_next = weight_values[key + 2u * targets];
            w = h00 * w + h10 * dt * out_k + h01 * next + h11 * dt * in_next;
        }
        morph_weights[m.z + j] = w;
    }
}

//!include skin_blend.inc

// Linear blend skinning on the GPU, after propagation (src/gpu/skin.rs).
//
// skin_palette: one invocation per palette entry: palette[i] =
//   worlds[joint slot] × inverse_bind[ibm index] (the same operation order
//   as propagate.wgsl's compose and Affine32::compose). Each skinned
//   placement has one entry per joint and a last one, its node's own world
//   (with an identity "inverse bind"), for vertices whose weights are all
//   zero.
// skin_vertices: one invocation per (placement, vertex) of one skinned
//   primitive: blends the placement's palette entries by the vertex's eight
//   weights (skipping zero weights, in order; linearly, or in dual-
//   quaternion mode the polar stretches linearly and the rigid parts as dual
//   quaternions, as skin.rs does) and writes the world position
//   (the same order as skin::positions_f32 on the CPU) and the blended
//   matrix, which the draw pass applies (draw.wgsl vs_skinned).

struct Affine {
    r0: vec4<f32>,
    r1: vec4<f32>,
    r2: vec4<f32>,
}

struct Params {
    // skin_palette: a = entries.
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
}

const WORKGROUP: u32 = 64u;
// Words per vertex record: position (3 f32), 8 joints (u32), 8 weights (f32), pad.
const VERTEX_WORDS: u32 = 20u;

var<immediate> params: Params;

@group(0) @binding(0) var<storage, read> worlds: array<Affine>;
// Per palette entry: joint slot, inverse-bind index.
@group(0) @binding(1) var<storage, read> palette_src: array<vec2<u32>>;
@group(0) @binding(2) var<storage, read> inverse_bind: array<Affine>;
@group(0) @binding(3) var<storage, read_write> palette: array<Affine>;
@group(0) @binding(4) var<storage, read> vertices: array<u32>;
// Per skinned placement of a primitive: its first palette entry.
@group(0) @binding(5) var<storage, read> placements: array<u32>;
@group(0) @binding(6) var<storage, read_write> skinned: array<vec4<f32>>;
// The blended matrix of every output vertex (three rows), which the draw
// pass's vs_skinned applies to the vertex and, by its cofactor, the normal.
@group(0) @binding(7) var<storage, read_write> matrices: array<vec4<f32>>;
// Dual-quaternion mode: per palette entry its polar stretch P (three rows),
// then the unit dual quaternion (real, dual) of its rigid part.
@group(0) @binding(8) var<storage, read_write> rigid: array<vec4<f32>>;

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
    let w = worlds[src.x];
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
    rigid[base + 4u] = quat_mul(vec4<f32>(t, 0.0), q) * 0.5;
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

fn quat_mul(a: vec4<f32>, b: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(
        a.w * b.xyz + b.w * a.xyz + cross(a.xyz, b.xyz),
        a.w * b.w - dot(a.xyz, b.xyz),
    );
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
    let rec = (params.a + v) * VERTEX_WORDS;
    let p = vec4<f32>(
        bitcast<f32>(vertices[rec]),
        bitcast<f32>(vertices[rec + 1u]),
        bitcast<f32>(vertices[rec + 2u]),
        1.0,
    );
    var m0 = vec4<f32>(0.0);
    var m1 = vec4<f32>(0.0);
    var m2 = vec4<f32>(0.0);
    var any = false;
    if params.mode == 1u {
        // Stretches blended linearly, rigid parts as dual quaternions
        // flipped to the first influence's hemisphere.
        var real = vec4<f32>(0.0);
        var dual = vec4<f32>(0.0);
        var pivot = vec4<f32>(0.0);
        for (var j = 0u; j < 8u; j++) {
            let w = bitcast<f32>(vertices[rec + 11u + j]);
            if w > 0.0 {
                let r = (base + vertices[rec + 3u + j]) * 5u;
                m0 += rigid[r] * w;
                m1 += rigid[r + 1u] * w;
                m2 += rigid[r + 2u] * w;
                let q = rigid[r + 3u];
                if !any {
                    pivot = q;
                }
                var s = w;
                if dot(pivot, q) < 0.0 {
                    s = -w;
                }
                real += q * s;
                dual += rigid[r + 4u] * s;
                any = true;
            }
        }
        if any {
            let n = length(real);
            real = real / n;
            dual = dual / n;
            let t = quat_mul(dual, vec4<f32>(-real.xyz, real.w)) * 2.0;
            // M = R(real)·S, with the translation in w.
            let x = real.x;
            let y = real.y;
            let z = real.z;
            let ww = real.w;
            let r0 = vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * ww), 2.0 * (x * z + y * ww));
            let r1 = vec3<f32>(2.0 * (x * y + z * ww), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * ww));
            let r2 = vec3<f32>(2.0 * (x * z - y * ww), 2.0 * (y * z + x * ww), 1.0 - 2.0 * (x * x + y * y));
            let s0 = m0.xyz;
            let s1 = m1.xyz;
            let s2 = m2.xyz;
            m0 = vec4<f32>(s0 * r0.x + s1 * r0.y + s2 * r0.z, t.x);
            m1 = vec4<f32>(s0 * r1.x + s1 * r1.y + s2 * r1.z, t.y);
            m2 = vec4<f32>(s0 * r2.x + s1 * r2.y + s2 * r2.z, t.z);
        }
    } else {
        for (var j = 0u; j < 8u; j++) {
            let w = bitcast<f32>(vertices[rec + 11u + j]);
            if w > 0.0 {
                let e = palette[base + vertices[rec + 3u + j]];
                m0 += e.r0 * w;
                m1 += e.r1 * w;
                m2 += e.r2 * w;
                any = true;
            }
        }
    }
    if !any {
        let e = palette[base + params.f];
        m0 = e.r0;
        m1 = e.r1;
        m2 = e.r2;
    }
    let out = params.e + k;
    skinned[out] = vec4<f32>(dot(m0, p), dot(m1, p), dot(m2, p), 1.0);
    matrices[out * 3u] = m0;
    matrices[out * 3u + 1u] = m1;
    matrices[out * 3u + 2u] = m2;
}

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
//   weights (skipping zero weights, in order) and writes the world position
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
    palette[i] = Affine(compose_row(w.r0, b), compose_row(w.r1, b), compose_row(w.r2, b));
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

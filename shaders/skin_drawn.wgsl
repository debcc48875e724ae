// The skin-drawn pass (src/gpu/draw/drawn.rs): after culling, one
// invocation per (placement drawn at a level, distinct vertex of the
// level) blends that vertex once, with the same skin_matrix() and
// skin_apply() as draw.wgsl's vs_skinned and skin.wgsl's readback mirror
// (skin_blend.inc), so the positions drawn are the positions checked. The
// level's draw (draw.wgsl vs_skinned_drawn) reads them back by its
// vertices' distinct index. One indirect dispatch per level, sized by
// cull.wgsl's finish from the level's list length.

//!include affine.inc

struct Push {
    // First entry of the level's list (relative to the bound window),
    // distinct vertices of the level, first output vertex, the list's
    // counter.
    list: vec4<u32>,
    // First vertex record of the primitive, joints of its skin, blend mode
    // (0 linear, 1 dual quaternions), 1 where it has influences 5-8.
    skin: vec4<u32>,
    // First source of the level's distinct vertices.
    sources: vec4<u32>,
}

var<immediate> pc: Push;

// Bindings 0-6 as draw.wgsl's (levels with morph targets do not take this
// pass: the deltas and weights are only declared for skin_blend.inc).
//!include skinned_set.inc
// Per distinct vertex of every skin-drawn level: its index in the file's
// primitive.
@group(0) @binding(7) var<storage, read> sources: array<u32>;
// Per placement slot of every skin-drawn level, its distinct vertices'
// world positions, three f32 each.
@group(0) @binding(8) var<storage, read_write> drawn: array<f32>;

//!include skin_blend.inc

@compute @workgroup_size(64)
fn skin_drawn(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let i = gid.x + gid.y * groups.x * 64u;
    let distinct = pc.list.y;
    if i >= counts[pc.list.w] * distinct {
        return;
    }
    let k = i / distinct;
    let v = i - k * distinct;
    let base = bitcast<u32>(entries[(pc.list.x + k) * 4u + 3u].y);
    let rec = (pc.skin.x + sources[pc.sources.x + v]) * 4u;
    let w = skin_matrix(base, rec, base + pc.skin.y, pc.skin.z, pc.skin.w != 0u);
    let p = skin_apply(w, bitcast<vec3<f32>>(skin_records[rec].xyz));
    let o = (pc.list.z + i) * 3u;
    drawn[o] = p.x;
    drawn[o + 1u] = p.y;
    drawn[o + 2u] = p.z;
}

// Frustum culling and level of detail for the instanced draws, on the GPU
// from the world transforms propagation wrote (no CPU round trip).
//
// cull: one dispatch per mesh, one invocation per placement of the mesh.
// The mesh's bounding sphere is moved to the world (its radius scaled by the
// Frobenius norm of L, an upper bound of the largest stretch, so culling is
// conservative under any scale or shear) and tested against the frustum's
// six planes, taken from the rows of view_proj. A skinned placement's sphere
// is the one skin.wgsl's skin_bounds wrote from its joints (in dual-
// quaternion mode it is only sized, never culled: the blend of rigid parts
// is not a convex combination of the joints' spheres). A visible placement
// whose sphere covers fewer than `lod.y` pixels of radius goes to the
// impostor list (a ray-cast quad of the mesh's solid, draw.wgsl vs_solid);
// otherwise to the list of the coarsest level of detail whose simplification
// error stays under a pixel at that size (`lods`). Each list is compacted
// with an atomic counter, so the order within a list is not deterministic.
// A placement whose sphere is under a tenth of a pixel in radius is not
// drawn. A list entry is what the vertex stage pulls per placement: the
// world rows and the tint, four vec4, so a vertex reads its placement with
// four loads and no indirection through the slot (a skinned entry: the tint
// and the placement's first palette entry).
//
// finish: copies each list's count into the instanceCount of every indirect
// draw that reads the list (one per primitive of the mesh, or its impostor
// draw), divided by the copies of the primitive one instance draws; and
// sizes the skin-drawn dispatch of a level that has one: one invocation
// per (placement, distinct vertex), in rows of at most 65,535 workgroups.

//!include affine.inc

struct Push {
    view_proj: mat4x4<f32>,
    // Mesh-space bounding sphere: centre (xyz), radius (w).
    sphere: vec4<f32>,
    // (viewport height / 2 in pixels, impostor below this radius in pixels
    // or 0 for no impostor, not drawn below this radius in pixels, the
    // mesh's number of levels of detail ≥ 1).
    lod: vec4<f32>,
    // cull: (first placement of the mesh, placements, 0 rigid / 1 skinned /
    // 2 skinned with dual quaternions, first of the mesh's counters: one per
    // level of detail, then the impostor list's). finish: (draws, _, _, _).
    range: vec4<u32>,
    // A mesh with a solid (one level): the solid's mesh-space centre (xyz),
    // where an impostor entry's translation is moved, so the vertex shader
    // needs no offset. A mesh with levels of detail: level l ≥ 1 is drawn
    // at or under extra[l - 1] pixels of radius (decreasing; −1 past its
    // levels). 128 bytes in all, the Vulkan minimum of maxPushConstantsSize.
    extra: vec4<f32>,
}

var<immediate> pc: Push;

@group(0) @binding(0) var<storage, read> worlds: array<Affine>;
// Per placement: (slot, RGBA8 tint), meshes one after another.
@group(0) @binding(1) var<storage, read> instances: array<vec2<u32>>;
// The visible entries, four vec4 each (rows 0-2 of [L | t], then the tint's
// bits in x and the placement's index within the mesh in y, for skinned
// meshes). A mesh owns entries first .. first + count: its full list
// fills them from the start, its impostor list from the end, so one entry
// per placement suffices for both.
@group(0) @binding(2) var<storage, read_write> visible: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> counters: array<atomic<u32>>;
// Per skinned placement, two vec4 (skin.wgsl skin_bounds): the world
// sphere, then the first palette entry's bits in x, the first morph
// weight's in y.
@group(0) @binding(6) var<storage, read> skin_bounds: array<vec4<f32>>;
// Per indirect draw: which counter holds its list's length, how many
// entries one instance of the draw covers (copies of the primitive), and
// for a skin-drawn level its distinct vertices (0: none) and its slot in
// `drawn_args`.
@group(0) @binding(4) var<storage, read> draw_counter: array<vec4<u32>>;
// VkDrawIndexedIndirectCommand records, five words each.
@group(0) @binding(5) var<storage, read_write> indirect: array<u32>;
// VkDispatchIndirectCommand records of the skin-drawn pass (skin_drawn.wgsl),
// three words each.
@group(0) @binding(7) var<storage, read_write> drawn_args: array<u32>;


fn outside(plane: vec4<f32>, p: vec4<f32>, radius: f32) -> bool {
    return dot(plane, p) < -radius * length(plane.xyz);
}

@compute @workgroup_size(64)
fn cull(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let i = gid.x + gid.y * groups.x * 64u;
    if i >= pc.range.y {
        return;
    }
    let src = instances[pc.range.x + i];
    let skinned = pc.range.z != 0u;
    var w: Affine;
    var p: vec4<f32>;
    var radius: f32;
    var size: f32;
    if skinned {
        let b = skin_bounds[2u * src.x];
        p = vec4<f32>(b.xyz, 1.0);
        radius = b.w;
        size = b.w;
    } else {
        w = worlds[src.x];
        let c = pc.sphere.xyz;
        p = vec4<f32>(
            dot(w.r0.xyz, c) + w.r0.w,
            dot(w.r1.xyz, c) + w.r1.w,
            dot(w.r2.xyz, c) + w.r2.w,
            1.0,
        );
        let frobenius = sqrt(dot(w.r0.xyz, w.r0.xyz) + dot(w.r1.xyz, w.r1.xyz) + dot(w.r2.xyz, w.r2.xyz));
        radius = pc.sphere.w * frobenius;
        // The usual size: the largest column stretch of L.
        let c0 = vec3<f32>(w.r0.x, w.r1.x, w.r2.x);
        let c1 = vec3<f32>(w.r0.y, w.r1.y, w.r2.y);
        let c2 = vec3<f32>(w.r0.z, w.r1.z, w.r2.z);
        size = pc.sphere.w * max(length(c0), max(length(c1), length(c2)));
    }
    let m = pc.view_proj;
    let row0 = vec4<f32>(m[0].x, m[1].x, m[2].x, m[3].x);
    let row1 = vec4<f32>(m[0].y, m[1].y, m[2].y, m[3].y);
    let row2 = vec4<f32>(m[0].z, m[1].z, m[2].z, m[3].z);
    let row3 = vec4<f32>(m[0].w, m[1].w, m[2].w, m[3].w);
    // Left, right, bottom, top, near (depth 0), far (depth 1).
    if pc.range.z != 2u && (outside(row3 + row0, p, radius) || outside(row3 - row0, p, radius)
        || outside(row3 + row1, p, radius) || outside(row3 - row1, p, radius)
        || outside(row2, p, radius) || outside(row3 - row2, p, radius)) {
        return;
    }
    // Pixels of radius: the size, the focal scale (|row 1| of a rigid view
    // times P11), depth.
    let depth = max(dot(row3, p), 1e-6);
    let pixels = size * length(row1.xyz) * pc.lod.x / depth;
    if pixels < pc.lod.z && pc.range.z != 2u {
        // Far under a pixel: it would cover a sample ~3 % of the time.
        return;
    }
    let levels = u32(pc.lod.w);
    // Thresholds decrease, so the level is how many of them `pixels` is
    // under.
    var level = 0u;
    if levels > 1u {
        let one = vec4<f32>(1.0);
        level = u32(dot(select(vec4<f32>(0.0), one, vec4<f32>(pixels) <= pc.extra), one));
    }
    let impostor = pixels < pc.lod.y;
    var counter = pc.range.w + level;
    if impostor {
        counter = pc.range.w + levels;
    }
    let k = atomicAdd(&counters[counter], 1u);
    // Whole-vec4 stores, no private array (lavapipe pays dearly for
    // dynamically indexed ones). Level l fills entries l·count.. of the
    // mesh's range from the start; the impostor list fills the last block
    // from its end.
    var entry = pc.range.x + level * pc.range.y + k;
    if impostor {
        entry = pc.range.x + levels * pc.range.y - 1u - k;
    }
    let e = entry * 4u;
    if skinned {
        let handed = skin_bounds[2u * src.x + 1u];
        visible[e + 3u] = vec4<f32>(bitcast<f32>(src.y), handed.x, handed.y, 0.0);
        return;
    }
    var r0 = w.r0;
    var r1 = w.r1;
    var r2 = w.r2;
    if impostor {
        let s = pc.extra.xyz;
        r0.w += dot(w.r0.xyz, s);
        r1.w += dot(w.r1.xyz, s);
        r2.w += dot(w.r2.xyz, s);
    }
    visible[e] = r0;
    visible[e + 1u] = r1;
    visible[e + 2u] = r2;
    visible[e + 3u] = vec4<f32>(bitcast<f32>(src.y), bitcast<f32>(i), 0.0, 0.0);
}

@compute @workgroup_size(64)
fn finish(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let d = gid.x + gid.y * groups.x * 64u;
    if d >= pc.range.x {
        return;
    }
    let c = draw_counter[d];
    let n = atomicLoad(&counters[c.x]);
    indirect[d * 5u + 1u] = (n + c.y - 1u) / c.y;
    if c.z != 0u {
        let groups = (n * c.z + 63u) / 64u;
        let x = min(groups, 65535u);
        drawn_args[c.w * 3u] = x;
        drawn_args[c.w * 3u + 1u] = select(1u, (groups + x - 1u) / x, x > 0u);
        drawn_args[c.w * 3u + 2u] = 1u;
    }
}

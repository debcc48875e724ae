// Drawing the placements culling left visible.
//
// vs_mesh/fs_mesh: one indirect instanced draw per mesh primitive and level
// of detail. Each instance brings its world rows [L | t] (src/math/affine.rs)
// and RGBA8 tint as instance-rate vertex attributes, copied from the world
// buffer by cull.wgsl, so the vertex shader reads no storage buffer.
// Normals use the cofactor of L, correct under non-uniform and negative
// scale. Back faces are culled where every placement's determinant sign is
// known (front faces where all are mirrored); elsewhere (double-sided
// materials, signs that vary or are animated) culling is off and a
// back-facing fragment flips its normal.
// vs_grid/fs_grid: an anti-aliased ground grid, alpha-blended.

struct Affine {
    r0: vec4<f32>,
    r1: vec4<f32>,
    r2: vec4<f32>,
}

struct Push {
    view_proj: mat4x4<f32>,
    // Mesh: base colour. Grid: (cell size, ground y, fade radius, _).
    color: vec4<f32>,
    // Direction towards the light (xyz), ambient share (w).
    light: vec4<f32>,
    // Camera position (xyz).
    eye: vec4<f32>,
    // Mesh draws: (first entry of the mesh's range, copies per instance,
    // counter holding the list's length, 0 for the full list or the end of
    // the range for the coarse list, which fills it backwards).
    batch: vec4<u32>,
}

// The visible entries cull.wgsl wrote, four vec4 each (rows of [L | t], tint
// bits in x), and the list lengths.
@group(0) @binding(0) var<storage, read> entries: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read> counts: array<u32>;

var<immediate> pc: Push;


struct MeshOut {
    @builtin(position) position: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec4<f32>,
    @location(2) world: vec3<f32>,
}

@vertex
fn vs_mesh(
    @location(0) p: vec3<f32>,
    @location(1) n: vec3<f32>,
    @location(2) c: vec4<f32>,
    @location(3) copy: u32,
    @builtin(instance_index) instance: u32,
) -> MeshOut {
    let k = instance * pc.batch.y + copy;
    let count = counts[pc.batch.z];
    let kk = min(k, max(count, 1u) - 1u);
    var entry = pc.batch.x + kk;
    if pc.batch.w != 0u {
        entry = pc.batch.w - 1u - kk;
    }
    let e = entry * 4u;
    let w = Affine(entries[e], entries[e + 1u], entries[e + 2u]);
    let tint = bitcast<u32>(entries[e + 3u].x);
    let wp = vec3<f32>(dot(w.r0.xyz, p) + w.r0.w, dot(w.r1.xyz, p) + w.r1.w, dot(w.r2.xyz, p) + w.r2.w);
    let c0 = vec3<f32>(w.r0.x, w.r1.x, w.r2.x);
    let c1 = vec3<f32>(w.r0.y, w.r1.y, w.r2.y);
    let c2 = vec3<f32>(w.r0.z, w.r1.z, w.r2.z);
    var out: MeshOut;
    out.position = pc.view_proj * vec4<f32>(wp, 1.0);
    // cof(L) n = det(L) L^-T n.
    out.normal = cross(c1, c2) * n.x + cross(c2, c0) * n.y + cross(c0, c1) * n.z;
    out.color = c * pc.color * unpack4x8unorm(tint);
    out.world = wp;
    if k >= count {
        // A copy past the list's end: beyond the far plane, clipped away.
        out.position = vec4<f32>(0.0, 0.0, 2.0, 1.0);
    }
    return out;
}

@fragment
fn fs_mesh(in: MeshOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    var n = normalize(in.normal);
    if !front {
        n = -n;
    }
    let l = normalize(pc.light.xyz);
    let v = normalize(pc.eye.xyz - in.world);
    let diffuse = max(dot(n, l), 0.0);
    let h = normalize(l + v);
    let specular = pow(max(dot(n, h), 0.0), 48.0) * 0.25;
    // A little light from the sky side keeps shadowed faces readable.
    let sky = 0.5 + 0.5 * n.y;
    let ambient = pc.light.w * (0.6 + 0.4 * sky);
    let rgb = in.color.rgb * (ambient + (1.0 - pc.light.w) * diffuse) + vec3<f32>(specular);
    return vec4<f32>(rgb, in.color.a);
}

struct GridOut {
    @builtin(position) position: vec4<f32>,
    @location(0) world: vec3<f32>,
}

@vertex
fn vs_grid(@builtin(vertex_index) i: u32) -> GridOut {
    // Two triangles covering a square of half-size `fade radius` around the eye.
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let c = corners[i] * pc.color.z;
    let wp = vec3<f32>(pc.eye.x + c.x, pc.color.y, pc.eye.z + c.y);
    var out: GridOut;
    out.position = pc.view_proj * vec4<f32>(wp, 1.0);
    out.world = wp;
    return out;
}

@fragment
fn fs_grid(in: GridOut) -> @location(0) vec4<f32> {
    let cell = pc.color.x;
    let q = in.world.xz / cell;
    let d = abs(fract(q - 0.5) - 0.5) / max(fwidth(q), vec2<f32>(1e-6));
    let line = 1.0 - min(min(d.x, d.y), 1.0);
    let major_q = q / 10.0;
    let dm = abs(fract(major_q - 0.5) - 0.5) / max(fwidth(major_q), vec2<f32>(1e-6));
    let major = 1.0 - min(min(dm.x, dm.y), 1.0);
    let fade = 1.0 - smoothstep(0.3, 1.0, length(in.world.xz - pc.eye.xz) / pc.color.z);
    let a = max(line * 0.22, major * 0.55) * fade;
    return vec4<f32>(vec3<f32>(0.62, 0.66, 0.72), a);
}

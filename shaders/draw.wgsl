// Drawing the placements culling left visible.
//
// vs_mesh/fs_mesh: one indirect instanced draw per mesh primitive. Several
// copies of a small primitive make one instance (the vertex `copy`
// attribute says which); the vertex shader pulls its placement's entry
// (world rows [L | t] and RGBA8 tint, four vec4 that cull.wgsl compacted)
// from the visible list. Normals use the cofactor of L, correct under
// non-uniform and negative scale. Back faces are culled where every
// placement's determinant sign is known (front faces where all are
// mirrored); elsewhere (double-sided materials, signs that vary or are
// animated) culling is off and a back-facing fragment flips its normal.
// vs_solid/fs_solid: the impostor level of a built-in shape, for placements
// under a few pixels: one quad facing the eye, bounding the projection of
// the shape's box, on which each fragment intersects its ray with the exact
// surface (box, sphere, cylinder, capsule or cone) in the shape's own frame,
// so any affine L, mirrored or sheared, is exact; it writes the hit's depth
// and shades the hit's normal like fs_mesh. Two triangles per placement
// instead of tens: lavapipe pays ~0.2-0.3 us to set up and bin each one.
// vs_grid/fs_grid: an anti-aliased ground grid, alpha-blended.

//!include affine.inc

struct Push {
    view_proj: mat4x4<f32>,
    // Mesh: base colour. Grid: (cell size, ground y, fade radius, _).
    color: vec4<f32>,
    // Impostor draws: the solid's size (src/mesh.rs Solid) and its kind as
    // a number (uniform, so a fragment runs only that kind's intersection;
    // a flat varying would run all five, masked, on a SIMD CPU device).
    solid: vec4<f32>,
    // Camera position (xyz); w: 1 where materials are lit as authored
    // (`--shading pbr`), 0 where all are flat.
    eye: vec4<f32>,
    // Mesh draws: (first entry of the mesh's range, copies per instance,
    // counter holding the list's length, 0 for the full list). Impostor
    // draws: (_, copies per instance, counter, end of the mesh's range: the
    // impostor list fills it backwards).
    batch: vec4<u32>,
}

// Direction towards the light (xyz), ambient share (w).
const LIGHT: vec4<f32> = vec4<f32>(0.45, 0.8, 0.35, 0.3);

//!include skinned_set.inc
// Skin-drawn draws: the world positions skin_drawn.wgsl wrote this frame,
// three f32 per distinct vertex of each placement slot of the level.
@group(0) @binding(7) var<storage, read> drawn: array<f32>;
// Mesh draws: the primitive's material (src/gpu/draw/texture.rs): its five
// textures with their samplers (a white texel where it has none; colour
// ones sRGB, data ones linear) and its factors.
struct Material {
    // A factor of the base colour: an animated material's base colour
    // (its draws push white), else 1.
    base: vec4<f32>,
    // Rows of the 2x3 map from the coordinates as loaded to an animated
    // texture transform's (the identity where none is).
    uv0: vec4<f32>,
    uv1: vec4<f32>,
    // Emitted radiance (rgb), alpha cutoff.
    emissive: vec4<f32>,
    // Metalness, roughness, normal scale, occlusion strength.
    factors: vec4<f32>,
    // Model (0 flat, 1 PBR, 2 unlit), alpha mode (0 opaque, 1 mask,
    // 2 blend), 1 with a normal map.
    flags: vec4<u32>,
}
@group(1) @binding(0) var base_texture: texture_2d<f32>;
@group(1) @binding(1) var base_sampler: sampler;
@group(1) @binding(2) var mr_texture: texture_2d<f32>;
@group(1) @binding(3) var mr_sampler: sampler;
@group(1) @binding(4) var normal_texture: texture_2d<f32>;
@group(1) @binding(5) var normal_sampler: sampler;
@group(1) @binding(6) var occlusion_texture: texture_2d<f32>;
@group(1) @binding(7) var occlusion_sampler: sampler;
@group(1) @binding(8) var emissive_texture: texture_2d<f32>;
@group(1) @binding(9) var emissive_sampler: sampler;
@group(1) @binding(10) var<uniform> material: Material;

var<immediate> pc: Push;


struct MeshOut {
    @builtin(position) position: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec4<f32>,
    @location(2) world: vec3<f32>,
    @location(3) uv: vec2<f32>,
}

// The tangent pipelines' (primitives with TANGENTs and a normal map): as
// MeshOut, with the world tangent and its bitangent sign.
struct MeshTangentOut {
    @builtin(position) position: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec4<f32>,
    @location(2) world: vec3<f32>,
    @location(3) uv: vec2<f32>,
    @location(4) tangent: vec4<f32>,
}

fn with_tangent(o: MeshOut, t: vec4<f32>) -> MeshTangentOut {
    return MeshTangentOut(o.position, o.normal, o.color, o.world, o.uv, t);
}

// A tangent placed by `w`: its direction by L (a tangent is a surface
// vector, as an edge is), its sign kept: B = w·N×T still holds with the
// cofactor normal, mirrored or not, as (Lt)×(Lb) = cof(L)(t×b).
fn place_tangent(w: Affine, t: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(dot(w.r0.xyz, t.xyz), dot(w.r1.xyz, t.xyz), dot(w.r2.xyz, t.xyz), t.w);
}

// The first vec4 of the visible entry that copy `copy` of `instance` draws,
// and whether that copy is past the list's end.
fn mesh_entry(instance: u32, copy: u32) -> vec2<u32> {
    let k = instance * pc.batch.y + copy;
    let count = counts[pc.batch.z];
    let kk = min(k, max(count, 1u) - 1u);
    var entry = pc.batch.x + kk;
    if pc.batch.w != 0u {
        entry = pc.batch.w - 1u - kk;
    }
    return vec2<u32>(entry * 4u, u32(k >= count));
}

// The world of the placement that copy `copy` of `instance` draws, its
// tint, and whether that copy is past the list's end.
struct Placed {
    w: Affine,
    tint: u32,
    past_end: bool,
}

fn mesh_placed(instance: u32, copy: u32) -> Placed {
    let entry = mesh_entry(instance, copy);
    let e = entry.x;
    let w = Affine(entries[e], entries[e + 1u], entries[e + 2u]);
    return Placed(w, bitcast<u32>(entries[e + 3u].x), entry.y != 0u);
}

@vertex
fn vs_mesh(
    @location(0) p: vec3<f32>,
    @location(1) n: vec3<f32>,
    @location(2) c: vec4<f32>,
    @location(3) copy: u32,
    @location(5) uv: vec2<f32>,
    @builtin(instance_index) instance: u32,
) -> MeshOut {
    let m = mesh_placed(instance, copy);
    return place(m.w, p, n, c, uv, m.tint, m.past_end);
}

@vertex
fn vs_mesh_tangent(
    @location(0) p: vec3<f32>,
    @location(1) n: vec3<f32>,
    @location(2) c: vec4<f32>,
    @location(3) copy: u32,
    @location(5) uv: vec2<f32>,
    @location(6) t: vec4<f32>,
    @builtin(instance_index) instance: u32,
) -> MeshTangentOut {
    let m = mesh_placed(instance, copy);
    return with_tangent(place(m.w, p, n, c, uv, m.tint, m.past_end), place_tangent(m.w, t));
}

// vs_skinned: as vs_mesh, placed by the vertex's blend of its placement's
// palette (skin_matrix, shared with skin.wgsl's readback mirror) instead of
// the placement's world, after its morph targets: `source` is the vertex's
// index in the file's primitive, the entry's y the first palette entry of
// the placement and z its first morph weight (the cull pass copied them
// from the placement's bounds), and pc.solid's bits (first vertex record
// of the primitive, joints of its skin, blend mode, 1 where it has
// influences 5-8 | its morph targets << 1).
// A skinned vertex: its blended matrix, morphed position and normal, tint,
// whether its copy is past the list's end, and what morph_tangent needs:
// its record, its first morph weight and its targets (0: not morphed).
struct Skinned {
    w: Affine,
    p: vec3<f32>,
    n: vec3<f32>,
    tint: u32,
    past_end: bool,
    rec: u32,
    weights: u32,
    targets: u32,
}

fn skinned_vertex(p: vec3<f32>, n: vec3<f32>, copy: u32, source: u32, instance: u32) -> Skinned {
    let entry = mesh_entry(instance, copy);
    let e = entry.x;
    let tail = bitcast<vec4<u32>>(entries[e + 3u]);
    let base = tail.y;
    let rec = (bitcast<u32>(pc.solid.x) + source) * 4u;
    let bits = bitcast<u32>(pc.solid.w);
    let w = skin_matrix(
        base,
        rec,
        base + bitcast<u32>(pc.solid.y),
        bitcast<u32>(pc.solid.z),
        (bits & 1u) != 0u,
    );
    var targets = bits >> 1u;
    var pm = p;
    var nm = n;
    if targets > 0u && tail.z != 0xffffffffu {
        pm = morph_position(p, rec, tail.z, targets);
        nm = morph_normal(n, rec, tail.z, targets);
    } else {
        targets = 0u;
    }
    return Skinned(w, pm, nm, tail.x, entry.y != 0u, rec, tail.z, targets);
}

// The tangent after the morph targets: a primitive whose normal map its
// tangents frame (the only ones these pipelines draw) stores, after its
// vertex's position and normal deltas, one tangent delta per target
// (src/gpu/skin/mod.rs vertex_records).
fn morph_tangent(t: vec3<f32>, rec: u32, weights: u32, k: u32) -> vec3<f32> {
    var m = t;
    let first = skin_records[rec].w + 2u * k;
    for (var j = 0u; j < k; j++) {
        let w = morph_weights[weights + j];
        if w != 0.0 {
            m = m + deltas[first + j].xyz * w;
        }
    }
    return m;
}

@vertex
fn vs_skinned(
    @location(0) p: vec3<f32>,
    @location(1) n: vec3<f32>,
    @location(2) c: vec4<f32>,
    @location(3) copy: u32,
    @location(4) source: u32,
    @location(5) uv: vec2<f32>,
    @builtin(instance_index) instance: u32,
) -> MeshOut {
    let s = skinned_vertex(p, n, copy, source, instance);
    return place(s.w, s.p, s.n, c, uv, s.tint, s.past_end);
}

@vertex
fn vs_skinned_tangent(
    @location(0) p: vec3<f32>,
    @location(1) n: vec3<f32>,
    @location(2) c: vec4<f32>,
    @location(3) copy: u32,
    @location(4) source: u32,
    @location(5) uv: vec2<f32>,
    @location(6) t: vec4<f32>,
    @builtin(instance_index) instance: u32,
) -> MeshTangentOut {
    let s = skinned_vertex(p, n, copy, source, instance);
    var tm = t.xyz;
    if s.targets > 0u {
        tm = morph_tangent(t.xyz, s.rec, s.weights, s.targets);
    }
    let out = place(s.w, s.p, s.n, c, uv, s.tint, s.past_end);
    return with_tangent(out, place_tangent(s.w, vec4<f32>(tm, t.w)));
}

// vs_skinned_drawn: a level the skin-drawn pass skinned this frame
// (src/gpu/draw/drawn.rs): its vertex's world position is read, not
// blended: `distinct` is its distinct vertex, pc.solid's bits (the level's
// first output vertex for its list, its distinct vertices). Its normal is
// left to the fragment shader (zero: the face's, from derivatives).
@vertex
fn vs_skinned_drawn(
    @location(2) c: vec4<f32>,
    @location(3) copy: u32,
    @location(5) uv: vec2<f32>,
    @location(7) distinct: u32,
    @builtin(instance_index) instance: u32,
) -> MeshOut {
    let entry = mesh_entry(instance, copy);
    let k = entry.x / 4u - pc.batch.x;
    let o = (bitcast<u32>(pc.solid.x) + k * bitcast<u32>(pc.solid.y) + distinct) * 3u;
    let wp = vec3<f32>(drawn[o], drawn[o + 1u], drawn[o + 2u]);
    var out: MeshOut;
    out.position = pc.view_proj * vec4<f32>(wp, 1.0);
    out.normal = vec3<f32>(0.0);
    out.color = tinted(c * pc.color, bitcast<u32>(entries[entry.x + 3u].x));
    out.world = wp;
    out.uv = uv;
    if entry.y != 0u {
        out.position = vec4<f32>(0.0, 0.0, 2.0, 1.0);
    }
    return out;
}

// A placement's tint multiplies its colour; a tint whose alpha byte is 1
// marks the selection (src/gpu/draw/mod.rs HIGHLIGHT_TINT): the colour is
// drawn most of the way to the tint's, whatever it was.
fn tinted(c: vec4<f32>, tint: u32) -> vec4<f32> {
    let t = unpack4x8unorm(tint);
    return select(c * t, vec4<f32>(mix(c.rgb, t.rgb, 0.7), c.a), (tint >> 24u) == 1u);
}

// A vertex placed by `w`: position, the normal by the cofactor of L, colour.
fn place(
    w: Affine,
    p: vec3<f32>,
    n: vec3<f32>,
    c: vec4<f32>,
    uv: vec2<f32>,
    tint: u32,
    past_end: bool,
) -> MeshOut {
    let wp = skin_apply(w, p);
    let c0 = vec3<f32>(w.r0.x, w.r1.x, w.r2.x);
    let c1 = vec3<f32>(w.r0.y, w.r1.y, w.r2.y);
    let c2 = vec3<f32>(w.r0.z, w.r1.z, w.r2.z);
    var out: MeshOut;
    out.position = pc.view_proj * vec4<f32>(wp, 1.0);
    // cof(L) n = det(L) L^-T n.
    out.normal = cross(c1, c2) * n.x + cross(c2, c0) * n.y + cross(c0, c1) * n.z;
    out.color = tinted(c * pc.color, tint);
    out.world = wp;
    out.uv = uv;
    if past_end {
        // A copy past the list's end: beyond the far plane, clipped away.
        out.position = vec4<f32>(0.0, 0.0, 2.0, 1.0);
    }
    return out;
}

// The unit vector from `world` towards the viewer: towards the eye under a
// perspective projection; under an orthographic one (clip w independent of
// the point: row 3 of view_proj is (0, 0, 0, 1)) the constant direction
// against which depth (row 2) decreases.
fn toward_viewer(world: vec3<f32>) -> vec3<f32> {
    let m = pc.view_proj;
    if m[0].w == 0.0 && m[1].w == 0.0 && m[2].w == 0.0 {
        return -normalize(vec3<f32>(m[0].z, m[1].z, m[2].z));
    }
    return normalize(pc.eye.xyz - world);
}

// Lit colour of a surface point `world` with unit normal `n`.
fn shade(n: vec3<f32>, world: vec3<f32>, color: vec4<f32>) -> vec4<f32> {
    let l = normalize(LIGHT.xyz);
    let v = toward_viewer(world);
    let diffuse = max(dot(n, l), 0.0);
    let h = normalize(l + v);
    let specular = pow(max(dot(n, h), 0.0), 48.0) * 0.25;
    // A little light from the sky side keeps shadowed faces readable.
    let sky = 0.5 + 0.5 * n.y;
    let ambient = LIGHT.w * (0.6 + 0.4 * sky);
    let rgb = color.rgb * (ambient + (1.0 - LIGHT.w) * diffuse) + vec3<f32>(specular);
    return vec4<f32>(rgb, color.a);
}

// The light's radiance: a white Lambertian surface facing it reflects
// `1 - LIGHT.w`, as the flat look's diffuse term does.
const PI: f32 = 3.14159265;
const RADIANCE: f32 = 0.7 * PI;

// The split-sum environment BRDF's scale and bias, fitted analytically
// (Karis, "Physically Based Shading on Mobile", 2014): the ambient term's
// specular share without an environment map.
fn env_brdf(f0: vec3<f32>, roughness: f32, nv: f32) -> vec3<f32> {
    let r = roughness * vec4<f32>(-1.0, -0.0275, -0.572, 0.022) + vec4<f32>(1.0, 0.0425, 1.04, -0.04);
    let a004 = min(r.x * r.x, exp2(-9.28 * nv)) * r.x + r.y;
    let ab = vec2<f32>(-1.04, 1.04) * a004 + r.zw;
    return f0 * ab.x + ab.y;
}

// glTF metallic-roughness (the specification's Appendix B: Schlick
// Fresnel, GGX distribution, height-correlated Smith visibility) under the
// one directional light, plus the flat look's sky ambient (diffuse, and
// specular by env_brdf) darkened by occlusion, plus emission.
fn shade_pbr(
    n: vec3<f32>,
    world: vec3<f32>,
    base: vec3<f32>,
    metallic: f32,
    roughness: f32,
    occlusion: f32,
    emitted: vec3<f32>,
) -> vec3<f32> {
    let l = normalize(LIGHT.xyz);
    let v = toward_viewer(world);
    let h = normalize(l + v);
    let nl = max(dot(n, l), 0.0);
    let nv = max(dot(n, v), 1e-4);
    let nh = max(dot(n, h), 0.0);
    let vh = max(dot(v, h), 0.0);
    let c_diff = base * (1.0 - metallic);
    let f0 = mix(vec3<f32>(0.04), base, metallic);
    let fresnel = f0 + (vec3<f32>(1.0) - f0) * pow(1.0 - vh, 5.0);
    let a = max(roughness * roughness, 1e-3);
    let a2 = a * a;
    let dd = nh * nh * (a2 - 1.0) + 1.0;
    let distribution = a2 / (PI * dd * dd);
    let smith = nl * sqrt(nv * nv * (1.0 - a2) + a2) + nv * sqrt(nl * nl * (1.0 - a2) + a2);
    let visibility = select(0.0, 0.5 / smith, smith > 0.0);
    let brdf = (vec3<f32>(1.0) - fresnel) * c_diff / PI + fresnel * (distribution * visibility);
    let sky = 0.5 + 0.5 * n.y;
    let ambient = LIGHT.w * (0.6 + 0.4 * sky);
    let indirect = (c_diff + env_brdf(f0, roughness, nv)) * (ambient * occlusion);
    return brdf * (RADIANCE * nl) + indirect + emitted;
}

// The normal map's normal, on the side the fragment faces: the tangent
// frame of the vertex's TANGENT (`tangent.w` ±1, B = w·N×T, glTF §3.7.2.1)
// where it has one (w ≠ 0), else from the derivatives of the position and
// coordinates (the glTF Sample Viewer's, for primitives without tangents).
fn mapped_normal(
    normal: vec3<f32>,
    tangent: vec4<f32>,
    front: bool,
    texel: vec3<f32>,
    scale: f32,
    dp: mat2x3<f32>,
    duv: mat2x2<f32>,
) -> vec3<f32> {
    var ng = normalize(normal);
    var t0 = tangent.xyz;
    var handed = sign(tangent.w);
    if tangent.w == 0.0 {
        let det = duv[0].x * duv[1].y - duv[1].x * duv[0].y;
        t0 = (duv[1].y * dp[0] - duv[0].y * dp[1]) * sign(det);
        handed = 1.0;
    }
    var t = t0 - ng * dot(ng, t0);
    if !(dot(t, t) > 1e-30) {
        return select(-ng, ng, front);
    }
    t = normalize(t);
    var b = cross(ng, t) * handed;
    if !front {
        t = -t;
        b = -b;
        ng = -ng;
    }
    let m = (texel * 2.0 - vec3<f32>(1.0)) * vec3<f32>(scale, scale, 1.0);
    return normalize(m.x * t + m.y * b + m.z * ng);
}

@fragment
fn fs_mesh(in: MeshOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    return mesh_fragment(in, vec4<f32>(0.0), front, false);
}

// A material with no texture but its base colour's (src/gpu/draw/batch.rs
// Draw::plain): the others are white, so not sampled (llvmpipe pays for
// each sample of every fragment).
@fragment
fn fs_mesh_plain(in: MeshOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    return mesh_fragment(in, vec4<f32>(0.0), front, true);
}

@fragment
fn fs_mesh_tangent(in: MeshTangentOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    let m = MeshOut(in.position, in.normal, in.color, in.world, in.uv);
    return mesh_fragment(m, in.tangent, front, false);
}

// A mesh fragment's colour; `tangent` is its interpolated TANGENT (w 0
// where it has none); `plain`: the material has no texture but the base
// colour's (the others read as the white texel they are bound to).
fn mesh_fragment(in: MeshOut, tangent: vec4<f32>, front: bool, plain: bool) -> vec4<f32> {
    // The derivatives and the base texture first, in uniform control flow;
    // the others by those derivatives (a constant `plain` leaves them out
    // of the compiled shader).
    let uv = vec2<f32>(dot(material.uv0.xyz, vec3<f32>(in.uv, 1.0)), dot(material.uv1.xyz, vec3<f32>(in.uv, 1.0)));
    var base = in.color * material.base * textureSample(base_texture, base_sampler, uv);
    let dp = mat2x3<f32>(dpdx(in.world), dpdy(in.world));
    let duv = mat2x2<f32>(dpdx(uv), dpdy(uv));
    var mr = vec4<f32>(1.0);
    var texel = vec3<f32>(1.0);
    var ao = 1.0;
    var glow = vec3<f32>(1.0);
    if !plain {
        mr = textureSampleGrad(mr_texture, mr_sampler, uv, duv[0], duv[1]);
        texel = textureSampleGrad(normal_texture, normal_sampler, uv, duv[0], duv[1]).xyz;
        ao = textureSampleGrad(occlusion_texture, occlusion_sampler, uv, duv[0], duv[1]).r;
        glow = textureSampleGrad(emissive_texture, emissive_sampler, uv, duv[0], duv[1]).rgb;
    }
    let alpha_mode = material.flags.y;
    if alpha_mode == 1u && base.a < material.emissive.w {
        discard;
    }
    if alpha_mode != 2u {
        base.a = 1.0;
    }
    var model = material.flags.x;
    if pc.eye.w < 0.5 {
        model = 0u;
    }
    if model == 2u {
        return base;
    }
    // A zero normal (skin-drawn levels, whose corners are welded: every
    // vertex of vs_skinned_drawn, and of vs_skinned on their vertices): the
    // face's, from the derivatives of the position (the drawn triangle's
    // own plane), towards the viewer on a front face.
    var ng = in.normal;
    if dot(ng, ng) == 0.0 {
        ng = cross(dp[0], dp[1]);
        if (dot(ng, toward_viewer(in.world)) < 0.0) == front {
            ng = -ng;
        }
    }
    var n = normalize(ng);
    if !front {
        n = -n;
    }
    if model == 0u {
        return shade(n, in.world, base);
    }
    if material.flags.z != 0u {
        n = mapped_normal(ng, tangent, front, texel, material.factors.z, dp, duv);
    }
    let metallic = clamp(material.factors.x * mr.b, 0.0, 1.0);
    let roughness = clamp(material.factors.y * mr.g, 0.0, 1.0);
    let occlusion = 1.0 + material.factors.w * (ao - 1.0);
    let emitted = material.emissive.rgb * glow;
    let rgb = shade_pbr(n, in.world, base.rgb, metallic, roughness, occlusion, emitted);
    return vec4<f32>(rgb, base.a);
}

struct SolidOut {
    @builtin(position) position: vec4<f32>,
    // The quad's point in world space, and in the solid's frame (L^-1 of
    // it, origin at the solid's centre) with the ray towards it from the
    // eye: all linear over the quad, so interpolation keeps them exact.
    @location(0) world: vec3<f32>,
    @location(1) local: vec3<f32>,
    @location(2) ray: vec3<f32>,
    // Rows of L^-1: the normal of the hit is L^-T n.
    @location(3) @interpolate(flat) inv0: vec3<f32>,
    @location(4) @interpolate(flat) inv1: vec3<f32>,
    @location(5) @interpolate(flat) inv2: vec3<f32>,
    @location(6) @interpolate(flat) color: vec4<f32>,
}

// The extent along `axis` (a unit vector in the plane through the solid's
// centre facing the eye, at `dist` along the unit `n` from it) of the
// central projection onto that plane of the ellipsoid centred `delta` from
// the solid's centre with the columns of `m` as its semi-axes. A plane
// through the eye that holds the plane's other axis and the plane's point
// x·axis has normal N = -dist·axis + x·n (up to scale); it touches the
// ellipsoid where the centre's offset along N equals the ellipsoid's support
// |mᵀN|: (α + xβ)² = |A + xB|² with α = -dist axis·delta, β = dist + n·delta,
// A = -dist mᵀaxis, B = mᵀn. Its two roots are the extent (lo, hi); lo > hi
// where the ellipsoid reaches the plane through the eye facing along n.
fn ellipsoid_extent(axis: vec3<f32>, n: vec3<f32>, dist: f32, delta: vec3<f32>, m: mat3x3<f32>) -> vec2<f32> {
    let alpha = -dist * dot(axis, delta);
    let beta = dist + dot(n, delta);
    let a = -dist * (axis * m);
    let b = n * m;
    let qa = beta * beta - dot(b, b);
    let qb = alpha * beta - dot(a, b);
    let qc = alpha * alpha - dot(a, a);
    if !(qa > 1e-6 * dist * dist && beta > 0.0) {
        return vec2<f32>(1.0, -1.0);
    }
    // In front of the eye the discriminant is >= 0; a point (m = 0, a
    // cone's apex) makes it exactly 0, which rounding may take below.
    let root = sqrt(max(qb * qb - qa * qc, 0.0));
    return vec2<f32>(-qb - root, -qb + root) / qa;
}

@vertex
fn vs_solid(@builtin(vertex_index) v: u32, @builtin(instance_index) instance: u32) -> SolidOut {
    var out: SolidOut;
    let k = instance * pc.batch.y + v / 4u;
    let count = counts[pc.batch.z];
    let entry = pc.batch.w - 1u - min(k, max(count, 1u) - 1u);
    let e = entry * 4u;
    let w = Affine(entries[e], entries[e + 1u], entries[e + 2u]);
    let tint = bitcast<u32>(entries[e + 3u].x);
    // cull.wgsl moved the entry's origin to the solid's centre.
    let c0 = vec3<f32>(w.r0.x, w.r1.x, w.r2.x);
    let c1 = vec3<f32>(w.r0.y, w.r1.y, w.r2.y);
    let c2 = vec3<f32>(w.r0.z, w.r1.z, w.r2.z);
    // Rows of L^-1 are the cross products of column pairs over det L.
    let x0 = cross(c1, c2);
    let det = dot(c0, x0);
    let inv0 = x0 / det;
    let inv1 = cross(c2, c0) / det;
    let inv2 = cross(c0, c1) / det;
    let cw = vec3<f32>(w.r0.w, w.r1.w, w.r2.w);
    let to = cw - pc.eye.xyz;
    let dist = length(to);
    let n = to / dist;
    let kind = pc.solid.w;
    let size = pc.solid.xyz;
    // The quad lies in the plane through the centre facing the eye. Its
    // sides run along `right` and `up2`: for a solid of revolution, right
    // follows the solid's axis as seen from the eye, so a slanted limb gets
    // a slanted, tight quad.
    var up = vec3<f32>(0.0, 1.0, 0.0);
    if abs(n.y) > 0.9 {
        up = vec3<f32>(1.0, 0.0, 0.0);
    }
    var right = normalize(cross(n, up));
    let seen_axis = c1 - n * dot(c1, n);
    if kind > 1.5 && dot(seen_axis, seen_axis) > 1e-6 * dot(c1, c1) {
        right = normalize(seen_axis);
    }
    let up2 = cross(right, n);
    var lo = vec2<f32>(1e30);
    var hi = vec2<f32>(-1e30);
    var behind = false;
    if kind < 0.5 {
        // A box (half extents `size`): the central projection onto the plane
        // of its eight corners.
        for (var i = 0u; i < 8u; i++) {
            let sx = select(-size.x, size.x, (i & 1u) != 0u);
            let sy = select(-size.y, size.y, (i & 2u) != 0u);
            let sz = select(-size.z, size.z, (i & 4u) != 0u);
            let r = to + c0 * sx + c1 * sy + c2 * sz;
            let along = dot(r, n);
            behind = behind || along <= 1e-4 * dist;
            let p = r * (dist / max(along, 1e-30)) - to;
            let uv = vec2<f32>(dot(p, right), dot(p, up2));
            lo = min(lo, uv);
            hi = max(hi, uv);
        }
    } else {
        // The others are convex hulls of one or two ellipsoids (a sphere; the
        // end spheres of a capsule; the end discs of a cylinder; a cone's base
        // disc and apex), affine images under L of a ball, a disc or a point,
        // and the central projection keeps hulls: the bound of the ends'
        // exact projected extents bounds the solid.
        let r = size.x;
        let h = size.y;
        let disc = (kind > 1.5 && kind < 2.5) || kind > 3.5;
        let flat_y = select(r, 0.0, disc);
        let m = mat3x3<f32>(c0 * r, c1 * flat_y, c2 * r);
        var ends = array<vec3<f32>, 2>(vec3<f32>(0.0), vec3<f32>(0.0));
        var count = 1u;
        if kind > 1.5 {
            ends[0] = -c1 * h;
            ends[1] = c1 * h;
            count = 2u;
        }
        for (var i = 0u; i < count; i++) {
            // A cone's second end is its apex, a point.
            let keep = f32(!(kind > 3.5 && i == 1u));
            let mi = m * keep;
            let u = ellipsoid_extent(right, n, dist, ends[i], mi);
            let v2 = ellipsoid_extent(up2, n, dist, ends[i], mi);
            behind = behind || !(u.x <= u.y && v2.x <= v2.y);
            lo = min(lo, vec2<f32>(u.x, v2.x));
            hi = max(hi, vec2<f32>(u.y, v2.y));
        }
    }
    let corner = select(lo, hi, vec2<bool>((v & 1u) != 0u, (v & 2u) != 0u));
    let world = cw + right * corner.x + up2 * corner.y;
    let ray = world - pc.eye.xyz;
    let rel = world - cw;
    out.position = pc.view_proj * vec4<f32>(world, 1.0);
    out.world = world;
    out.local = vec3<f32>(dot(inv0, rel), dot(inv1, rel), dot(inv2, rel));
    out.ray = vec3<f32>(dot(inv0, ray), dot(inv1, ray), dot(inv2, ray));
    out.inv0 = inv0;
    out.inv1 = inv1;
    out.inv2 = inv2;
    out.color = tinted(pc.color, tint);
    // Past the list's end, a singular L (the solid is flat: nothing to
    // hit) or a corner behind the eye: beyond the far plane, clipped away.
    let tiny = dot(c0, c0) * length(c0) * 1e-9;
    if k >= count || !(abs(det) > tiny) || behind {
        out.position = vec4<f32>(0.0, 0.0, 2.0, 1.0);
    }
    return out;
}

// A ray's first hit: (normal in the solid's frame, distance along it), or a
// negative distance for none. `o` is near the solid, `d` has unit length.
const MISS: vec4<f32> = vec4<f32>(0.0, 0.0, 0.0, -1e30);

fn nearer(a: vec4<f32>, b: vec4<f32>, after: f32) -> vec4<f32> {
    if b.w > after && (a.w <= after || b.w < a.w) {
        return b;
    }
    return a;
}

fn hit_sphere(o: vec3<f32>, d: vec3<f32>, r: f32) -> vec4<f32> {
    let b = dot(o, d);
    let h = b * b - (dot(o, o) - r * r);
    if h < 0.0 {
        return MISS;
    }
    let t = -b - sqrt(h);
    return vec4<f32>((o + t * d) / r, t);
}

// The side of the infinite cylinder of radius r about y, within |y| <= h.
fn hit_side(o: vec3<f32>, d: vec3<f32>, r: f32, h: f32) -> vec4<f32> {
    let a = d.x * d.x + d.z * d.z;
    if a < 1e-12 {
        return MISS;
    }
    let b = o.x * d.x + o.z * d.z;
    let disc = b * b - a * (o.x * o.x + o.z * o.z - r * r);
    if disc < 0.0 {
        return MISS;
    }
    let t = (-b - sqrt(disc)) / a;
    let p = o + t * d;
    if abs(p.y) > h {
        return MISS;
    }
    return vec4<f32>(p.x / r, 0.0, p.z / r, t);
}

// Capsule about y: the cylinder of radius r over |y| <= h with a hemisphere
// on each end. It lies inside the infinite cylinder, so a ray missing that
// misses it; one entering it at |y| <= h hits the side there; one entering
// beyond an end (or running along the axis) can only hit that end's sphere
// first: two quadratics instead of three.
fn hit_capsule(o: vec3<f32>, d: vec3<f32>, r: f32, h: f32) -> vec4<f32> {
    let a = d.x * d.x + d.z * d.z;
    let b = o.x * d.x + o.z * d.z;
    let disc = b * b - a * (o.x * o.x + o.z * o.z - r * r);
    if disc < 0.0 {
        return MISS;
    }
    // Along the axis (a ~ 0) the entry is where the ray meets y = ∓h.
    var y = o.y - sign(d.y) * 1e30;
    if a >= 1e-12 {
        let t = (-b - sqrt(disc)) / a;
        y = o.y + t * d.y;
        if abs(y) <= h {
            let p = o + t * d;
            return vec4<f32>(p.x / r, 0.0, p.z / r, t);
        }
    }
    return hit_sphere(o - vec3<f32>(0.0, sign(y) * h, 0.0), d, r);
}

// The disc y = y0 of radius r, facing `sign` along y.
fn hit_disc(o: vec3<f32>, d: vec3<f32>, y0: f32, r: f32, sign: f32) -> vec4<f32> {
    if abs(d.y) < 1e-12 {
        return MISS;
    }
    let t = (y0 - o.y) / d.y;
    let p = o + t * d;
    if p.x * p.x + p.z * p.z > r * r {
        return MISS;
    }
    return vec4<f32>(0.0, sign, 0.0, t);
}

fn hit_box(o: vec3<f32>, d: vec3<f32>, half: vec3<f32>) -> vec4<f32> {
    // Slabs. A component of d near zero is made a tiny positive one: its
    // slab is then entered and left far away (or never), without relying on
    // division by zero, which Vulkan leaves undefined.
    let inv = 1.0 / select(d, vec3<f32>(1e-20), abs(d) < vec3<f32>(1e-20));
    let t0 = (-half - o) * inv;
    let t1 = (half - o) * inv;
    let near = min(t0, t1);
    let far = max(t0, t1);
    let enter = max(near.x, max(near.y, near.z));
    let exit = min(far.x, min(far.y, far.z));
    if enter > exit {
        return MISS;
    }
    var n = vec3<f32>(0.0, 0.0, -sign(d.z));
    if enter == near.x {
        n = vec3<f32>(-sign(d.x), 0.0, 0.0);
    } else if enter == near.y {
        n = vec3<f32>(0.0, -sign(d.y), 0.0);
    }
    return vec4<f32>(n, enter);
}

// Cone about y: base disc of radius r at y = -h, apex at y = +h.
fn hit_cone(o: vec3<f32>, d: vec3<f32>, r: f32, h: f32, after: f32) -> vec4<f32> {
    let k = r / (2.0 * h);
    let k2 = k * k;
    let w = h - o.y;
    let a = d.x * d.x + d.z * d.z - k2 * d.y * d.y;
    let b = o.x * d.x + o.z * d.z + k2 * w * d.y;
    let c = o.x * o.x + o.z * o.z - k2 * w * w;
    var t0 = MISS.w;
    var t1 = MISS.w;
    if abs(a) > 1e-12 {
        let disc = b * b - a * c;
        if disc >= 0.0 {
            let q = sqrt(disc);
            t0 = (-b - q) / a;
            t1 = (-b + q) / a;
        }
    } else if abs(b) > 1e-12 {
        t0 = -c / (2.0 * b);
    }
    let base = hit_disc(o, d, -h, r, -1.0);
    return nearer(base, nearer(cone_side(o, d, t0, k2, h), cone_side(o, d, t1, k2, h), after), after);
}

// The point at distance t on the cone's side (one nappe, |y| <= h), or MISS.
fn cone_side(o: vec3<f32>, d: vec3<f32>, t: f32, k2: f32, h: f32) -> vec4<f32> {
    let p = o + t * d;
    if t <= MISS.w || abs(p.y) > h {
        return MISS;
    }
    return vec4<f32>(normalize(vec3<f32>(p.x, k2 * (h - p.y), p.z)), t);
}

fn hit_solid(kind: f32, size: vec3<f32>, o: vec3<f32>, d: vec3<f32>, after: f32) -> vec4<f32> {
    let r = size.x;
    let h = size.y;
    if kind < 0.5 {
        return hit_box(o, d, size);
    } else if kind < 1.5 {
        return hit_sphere(o, d, r);
    } else if kind < 2.5 {
        let side = hit_side(o, d, r, h);
        let caps = nearer(hit_disc(o, d, h, r, 1.0), hit_disc(o, d, -h, r, -1.0), after);
        return nearer(side, caps, after);
    } else if kind < 3.5 {
        return hit_capsule(o, d, r, h);
    }
    return hit_cone(o, d, r, h, after);
}

struct SolidFragment {
    @builtin(frag_depth) depth: f32,
    @location(0) color: vec4<f32>,
}

// fs_solid's inputs interpolated at each sample instead of the pixel's
// centre: under MSAA the shader then runs once per covered sample, each
// sample casting its own ray, so an impostor's edges and depth are exact
// per sample (antialiased) rather than one test for the whole pixel.
struct SolidSampleIn {
    @location(0) @interpolate(perspective, sample) world: vec3<f32>,
    @location(1) @interpolate(perspective, sample) local: vec3<f32>,
    @location(2) @interpolate(perspective, sample) ray: vec3<f32>,
    @location(3) @interpolate(flat) inv0: vec3<f32>,
    @location(4) @interpolate(flat) inv1: vec3<f32>,
    @location(5) @interpolate(flat) inv2: vec3<f32>,
    @location(6) @interpolate(flat) color: vec4<f32>,
}

// The ray-cast of one impostor fragment: `world_q` and `local` are the
// quad's point in world space and in the solid's frame, `ray` the ray to it
// from the eye, `inv` the rows of L^-1 as columns (see SolidOut).
fn solid_fragment(
    world_q: vec3<f32>,
    local: vec3<f32>,
    ray: vec3<f32>,
    inv: mat3x3<f32>,
    color: vec4<f32>,
) -> SolidFragment {
    // Distances along the unit ray, from the quad's point; the eye is at
    // -|ray|, and hits must lie ahead of it.
    let span = length(ray);
    let d = ray / span;
    let hit = hit_solid(pc.solid.w, pc.solid.xyz, local, d, -span);
    if hit.w <= -span {
        discard;
    }
    let world = world_q + (hit.w / span) * (world_q - pc.eye.xyz);
    let n = normalize(inv[0] * hit.x + inv[1] * hit.y + inv[2] * hit.z);
    let clip = pc.view_proj * vec4<f32>(world, 1.0);
    var out: SolidFragment;
    out.depth = clamp(clip.z / clip.w, 0.0, 1.0);
    out.color = shade(n, world, color);
    return out;
}

@fragment
fn fs_solid(in: SolidOut) -> SolidFragment {
    let inv = mat3x3<f32>(in.inv0, in.inv1, in.inv2);
    return solid_fragment(in.world, in.local, in.ray, inv, in.color);
}

@fragment
fn fs_solid_per_sample(in: SolidSampleIn) -> SolidFragment {
    let inv = mat3x3<f32>(in.inv0, in.inv1, in.inv2);
    return solid_fragment(in.world, in.local, in.ray, inv, in.color);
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

//!include skin_blend.inc

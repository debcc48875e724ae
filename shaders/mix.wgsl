// Blending animation layers (src/anim/blend.rs, src/bind/mix.rs): after
// each layer's sampler has written its poses (shaders/sample.wgsl with
// trs_out: translation, rotation, scale per union entry), one invocation
// per animated slot blends them per channel and writes the local T·R·S.
// The same operations, in the same order, as the CPU's f32 blend
// (src/anim/blend.rs, *_f32; src/bind/mix.rs, Mix::trs_f32).
//
//   mix_slots: per union entry (slot, rest pose, mask: bit 8·path + layer
//              where the layer animates that path, joint-weight group)
//   rest:      rest poses, three vec4 each (t, q, s)
//   refs:      per additive layer k, per union entry, its reference pose
//   locals:    the propagation pass's local transforms (written here)
//   pose0..7:  layer l's sampled poses, three vec4 per union entry
//   joint_w:   per joint-weight group, the 8 layers' factors (two vec4;
//              group 0 is all 1)
//
// Layers are visited by straight-line calls with constant indices (each
// layer's poses are their own binding), so nothing is indexed dynamically;
// each layer count (and whether any layer is additive) has its own entry
// point, so a 4-layer blend runs no code of layers 5-8.

//!include affine.inc
//!include trs.inc

struct Params {
    count: u32,
    layers: u32,
    // 0 slerp (three.js), 1 nlerp (ozz).
    mode: u32,
    // Bit l: layer l is additive.
    additive: u32,
    union_count: u32,
    _p0: u32,
    _p1: u32,
    _p2: u32,
    // Layer weights 0-3 and 4-7.
    w0: vec4<f32>,
    w1: vec4<f32>,
}

var<immediate> params: Params;

// ozz BlendingJob::threshold (src/anim/blend.rs NLERP_THRESHOLD).
const THRESHOLD: f32 = 0.1;

@group(0) @binding(0) var<storage, read> mix_slots: array<vec4<u32>>;
@group(0) @binding(1) var<storage, read> rest: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> refs: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> locals: array<Affine>;
@group(0) @binding(4) var<storage, read> pose0: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> pose1: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> pose2: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> pose3: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read> pose4: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read> pose5: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read> pose6: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read> pose7: array<vec4<f32>>;
@group(0) @binding(12) var<storage, read> joint_w: array<vec4<f32>>;

// This invocation's joint-weight factors, layers 0-3 and 4-7.
var<private> jw0: vec4<f32>;
var<private> jw1: vec4<f32>;

fn pose(l: u32, i: u32) -> vec4<f32> {
    switch l {
        case 0u: { return pose0[i]; }
        case 1u: { return pose1[i]; }
        case 2u: { return pose2[i]; }
        case 3u: { return pose3[i]; }
        case 4u: { return pose4[i]; }
        case 5u: { return pose5[i]; }
        case 6u: { return pose6[i]; }
        default: { return pose7[i]; }
    }
}

// Layer l's weight at this entry: the layer's times its joint factor
// (src/bind/mix.rs, Mix::weight_f32).
fn weight(l: u32) -> f32 {
    if l < 4u {
        return params.w0[l] * jw0[l];
    }
    return params.w1[l - 4u] * jw1[l - 4u];
}

// Whether layer l blends path p of the entry whose mask is `mask` as a
// normal (additive == false) or additive layer.
fn plays(l: u32, p: u32, mask: u32, additive: bool) -> bool {
    return l < params.layers && weight(l) != 0.0 && (mask & (1u << (8u * p + l))) != 0u
        && (((params.additive >> l) & 1u) != 0u) == additive;
}

fn slerp_short(a: vec4<f32>, b0: vec4<f32>, u: f32) -> vec4<f32> {
    var b = b0;
    if dot(a, b) < 0.0 {
        b = -b0;
    }
    let theta = 2.0 * atan2(length(a - b), length(a + b));
    if theta < 1e-6 {
        return normalize(a + (b - a) * u);
    }
    let s = sin(theta);
    return a * (sin((1.0 - u) * theta) / s) + b * (sin(u * theta) / s);
}

fn quat_mul(a: vec4<f32>, b: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(b.xyz * a.w + a.xyz * b.w + cross(a.xyz, b.xyz), a.w * b.w - dot(a.xyz, b.xyz));
}

// The blend so far of one path: slerp mode keeps the result `r`, nlerp
// mode the sum; `cw` the weight so far, `first` nlerp's hemisphere.
struct Acc {
    r: vec4<f32>,
    cw: f32,
    first: vec4<f32>,
    any: bool,
}

fn start(rest_value: vec4<f32>) -> Acc {
    if params.mode == 0u {
        return Acc(rest_value, 0.0, vec4<f32>(0.0), false);
    }
    return Acc(vec4<f32>(0.0), 0.0, vec4<f32>(0.0), false);
}

fn step(a: Acc, l: u32, u: u32, p: u32, mask: u32) -> Acc {
    if !plays(l, p, mask, false) {
        return a;
    }
    let w = weight(l);
    let v = pose(l, 3u * u + p);
    var r = a;
    if params.mode == 0u {
        if a.cw == 0.0 {
            r.r = v;
            r.cw = w;
        } else {
            r.cw = a.cw + w;
            if p == 1u {
                r.r = slerp_short(a.r, v, w / r.cw);
            } else {
                r.r = a.r + (v - a.r) * (w / r.cw);
            }
        }
    } else {
        var f = a.first;
        if !a.any {
            f = v;
            r.first = v;
        }
        var s = w;
        if p == 1u && dot(f, v) < 0.0 {
            s = -w;
        }
        r.r = a.r + v * s;
        r.cw = a.cw + w;
    }
    r.any = true;
    return r;
}

fn finish(a: Acc, rest_value: vec4<f32>, p: u32) -> vec4<f32> {
    if !a.any {
        return rest_value;
    }
    if params.mode == 0u {
        if a.cw < 1.0 {
            if p == 1u {
                return slerp_short(a.r, rest_value, 1.0 - a.cw);
            }
            return a.r + (rest_value - a.r) * (1.0 - a.cw);
        }
        return a.r;
    }
    var acc = a.r;
    var cw = a.cw;
    if p == 1u {
        if cw < THRESHOLD {
            var r = rest_value;
            if dot(a.first, rest_value) < 0.0 {
                r = -rest_value;
            }
            acc = acc + r * (THRESHOLD - cw);
        }
        return normalize(acc);
    }
    if cw < THRESHOLD {
        acc = acc + rest_value * (THRESHOLD - cw);
        cw = THRESHOLD;
    }
    return acc / cw;
}

// `n`: the layer count, a constant from the entry point, so the steps of
// layers past it drop out (llvmpipe runs every side of a branch, masked).
fn blend_path(u: u32, p: u32, mask: u32, rest_value: vec4<f32>, n: u32) -> vec4<f32> {
    var a = start(rest_value);
    a = step(a, 0u, u, p, mask);
    if n > 1u {
        a = step(a, 1u, u, p, mask);
    }
    if n > 2u {
        a = step(a, 2u, u, p, mask);
    }
    if n > 3u {
        a = step(a, 3u, u, p, mask);
    }
    if n > 4u {
        a = step(a, 4u, u, p, mask);
    }
    if n > 5u {
        a = step(a, 5u, u, p, mask);
    }
    if n > 6u {
        a = step(a, 6u, u, p, mask);
    }
    if n > 7u {
        a = step(a, 7u, u, p, mask);
    }
    return finish(a, rest_value, p);
}

fn add_scale(s: f32, w: f32, r: f32, a: f32) -> f32 {
    if r == 0.0 {
        return s;
    }
    let ratio = a / r;
    var sign = 1.0;
    if ratio < 0.0 {
        sign = -1.0;
    }
    return s * sign * exp2(w * log2(abs(ratio)));
}

struct Pose {
    t: vec3<f32>,
    q: vec4<f32>,
    s: vec3<f32>,
}

// Additive layer l on top of `b`: q·(q_r⁻¹·q_a)^w, t + w·(t_a − t_r),
// s ⊙ (s_a ⊘ s_r)^w.
fn add(b: Pose, l: u32, u: u32, mask: u32) -> Pose {
    var r = b;
    let w = weight(l);
    let k = countOneBits(params.additive & ((1u << l) - 1u));
    let ref_at = 3u * (k * params.union_count + u);
    if plays(l, 0u, mask, true) {
        r.t = b.t + (pose(l, 3u * u).xyz - refs[ref_at].xyz) * w;
    }
    if plays(l, 1u, mask, true) {
        let fq = refs[ref_at + 1u];
        let delta = quat_mul(vec4<f32>(-fq.xyz, fq.w), pose(l, 3u * u + 1u));
        r.q = normalize(quat_mul(b.q, slerp_short(vec4<f32>(0.0, 0.0, 0.0, 1.0), delta, w)));
    }
    if plays(l, 2u, mask, true) {
        let fs = refs[ref_at + 2u].xyz;
        let sa = pose(l, 3u * u + 2u).xyz;
        r.s = vec3<f32>(
            add_scale(b.s.x, w, fs.x, sa.x),
            add_scale(b.s.y, w, fs.y, sa.y),
            add_scale(b.s.z, w, fs.z, sa.z),
        );
    }
    return r;
}

// One union entry, with `n` layers, additive ones among them if `additive`
// (both constants from the entry points below: the blend's code for the
// layers that are not there drops out).
fn mix_entry(u: u32, n: u32, additive: bool) {
    if u >= params.count {
        return;
    }
    let e = mix_slots[u];
    jw0 = joint_w[2u * e.w];
    jw1 = joint_w[2u * e.w + 1u];
    let r = 3u * e.y;
    var b = Pose(
        blend_path(u, 0u, e.z, rest[r], n).xyz,
        blend_path(u, 1u, e.z, rest[r + 1u], n),
        blend_path(u, 2u, e.z, rest[r + 2u], n).xyz,
    );
    if additive {
        b = add(b, 0u, u, e.z);
        if n > 1u {
            b = add(b, 1u, u, e.z);
        }
        if n > 2u {
            b = add(b, 2u, u, e.z);
        }
        if n > 3u {
            b = add(b, 3u, u, e.z);
        }
        if n > 4u {
            b = add(b, 4u, u, e.z);
        }
        if n > 5u {
            b = add(b, 5u, u, e.z);
        }
        if n > 6u {
            b = add(b, 6u, u, e.z);
        }
        if n > 7u {
            b = add(b, 7u, u, e.z);
        }
    }
    locals[e.x] = trs_to_affine(b.t, b.q, b.s);
}

fn index(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    return gid.x + gid.y * groups.x * 64u;
}

// Entry points mix_N (N layers, none additive) and mix_N_add.
@compute @workgroup_size(64)
fn mix_1(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 1u, false); }
@compute @workgroup_size(64)
fn mix_1_add(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 1u, true); }
@compute @workgroup_size(64)
fn mix_2(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 2u, false); }
@compute @workgroup_size(64)
fn mix_2_add(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 2u, true); }
@compute @workgroup_size(64)
fn mix_3(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 3u, false); }
@compute @workgroup_size(64)
fn mix_3_add(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 3u, true); }
@compute @workgroup_size(64)
fn mix_4(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 4u, false); }
@compute @workgroup_size(64)
fn mix_4_add(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 4u, true); }
@compute @workgroup_size(64)
fn mix_5(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 5u, false); }
@compute @workgroup_size(64)
fn mix_5_add(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 5u, true); }
@compute @workgroup_size(64)
fn mix_6(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 6u, false); }
@compute @workgroup_size(64)
fn mix_6_add(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 6u, true); }
@compute @workgroup_size(64)
fn mix_7(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 7u, false); }
@compute @workgroup_size(64)
fn mix_7_add(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 7u, true); }
@compute @workgroup_size(64)
fn mix_8(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 8u, false); }
@compute @workgroup_size(64)
fn mix_8_add(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) w: vec3<u32>) { mix_entry(index(g, w), 8u, true); }

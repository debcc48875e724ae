// Animation sampling: writes the local transform of every animated slot of
// every placement at that placement's own clip time, before propagation.
//
// The same operations, in the same order, as the CPU f32 sampler
// (src/anim/sample.rs, f32s; src/bind/mod.rs, Binding::locals_f32).
// Key lookup is O(1) where the keys are evenly spaced (a guess from the
// channel's keys per second, moved to the exact bracket: the same key as a
// binary search), a binary search otherwise.
//
// Buffers (src/gpu/animate.rs):
//   slots:  one AnimSlot per animated slot: (slot, placement, rest pose,
//           first channel << 3 | mask of translation 1, rotation 2, scale 4)
//   clip:   u32 words: channel table at 0, one vec4 each (key times' start,
//           key count | packing code << 28 (src/bind/pack.rs, mod code), values' start, keys per second
//           as f32 bits, 0 where uneven), key times (f32 bits)
//           at params.times_base, key values (4 words each) at
//           params.values_base (a multiple of 4); bound twice, as words and
//           as vec4, so a channel header or a key value is one load
//   poses:  f32: rest poses (12 each: t.xyz_, q.xyzw, s.xyz_) at 0, and
//           per placement (clock offset, clock speed, its clip's duration,
//           wrap code) at params.placements_base (a multiple of 4); bound
//           twice, as floats and as vec4
//   locals: the propagation pass's local transforms (written here), or a
//           blended layer's poses (params.trs_out: t, q, s per record)
//
// A scene larger than one binding is sampled in chunks (src/gpu/window.rs):
// slots is bound at a window of records and locals at a window of slots, so
// a chunk's record k is slots[params.first + k] and its local is
// locals[slot - params.locals_base]. When it fits, both bases are 0.
//
// Loads are what lavapipe pays for (per load, per invocation, about the same
// for a vec4 as for a word), so each datum is read whole and rest-pose parts
// only where no channel replaces them.

//!include affine.inc
//!include trs.inc

struct Params {
    time: f32,
    count: u32,
    times_base: u32,
    values_base: u32,
    placements_base: u32,
    first: u32,
    locals_base: u32,
    // 1: write the sampled translation, rotation and scale (one vec4 each,
    // in the place of the matrix's rows) for the blend (shaders/mix.wgsl)
    // instead of T·R·S.
    trs_out: u32,
}

const WORKGROUP: u32 = 64u;

var<immediate> params: Params;

// AnimSlot (src/bind/mod.rs).
@group(0) @binding(0) var<storage, read> slots: array<vec4<u32>>;
@group(0) @binding(1) var<storage, read> clip: array<u32>;
@group(0) @binding(2) var<storage, read> poses: array<f32>;
@group(0) @binding(3) var<storage, read_write> locals: array<Affine>;
@group(0) @binding(4) var<storage, read> clip4: array<vec4<u32>>;
@group(0) @binding(5) var<storage, read> poses4: array<vec4<f32>>;

fn key_time(i: u32) -> f32 {
    return bitcast<f32>(clip[params.times_base + i]);
}

fn value(i: u32) -> vec4<f32> {
    return bitcast<vec4<f32>>(clip4[params.values_base / 4u + i]);
}

// Wrap codes: 0 loop, 1 clamp, 2 ping-pong (src/anim/mod.rs Wrap::code).
//!include clock.inc

fn slerp_arc(a: vec4<f32>, b: vec4<f32>, u: f32) -> vec4<f32> {
    let theta = 2.0 * atan2(length(a - b), length(a + b));
    if theta < 1e-6 {
        return normalize(a + (b - a) * u);
    }
    let s = sin(theta);
    return a * (sin((1.0 - u) * theta) / s) + b * (sin(u * theta) / s);
}

// Compressed values (src/bind/pack.rs): two words each, two to a vec4.
// Smallest three: three 16-bit fractions of 1/sqrt(2), the dropped
// (largest) component's index and its sign.
fn quat3(w: vec2<u32>) -> vec4<f32> {
    // 1 / (32767 sqrt 2), rounded to f32 as the CPU sampler has it.
    let k = bitcast<f32>(0x37b5065du);
    let c0 = f32(bitcast<i32>(w.x << 16u) >> 16u) * k;
    let c1 = f32(bitcast<i32>(w.x) >> 16u) * k;
    let c2 = f32(bitcast<i32>(w.y << 16u) >> 16u) * k;
    let l = sqrt(max(1.0 - c0 * c0 - c1 * c1 - c2 * c2, 0.0));
    let m = (w.y >> 16u) & 3u;
    var q = vec4<f32>(c0, c1, c2, l);
    if m == 0u {
        q = vec4<f32>(l, c0, c1, c2);
    } else if m == 1u {
        q = vec4<f32>(c0, l, c1, c2);
    } else if m == 2u {
        q = vec4<f32>(c0, c1, l, c2);
    }
    // Bit 18: the authored sign was negative.
    return select(q, -q, (w.y & 0x40000u) != 0u);
}

// The channel's i-th compressed value: a smallest-three rotation, or four
// half floats.
fn unit(vstart: u32, i: u32, rotation: bool) -> vec4<f32> {
    let v = clip4[params.values_base / 4u + vstart + i / 2u];
    let w = select(v.zw, v.xy, (i & 1u) == 0u);
    if rotation {
        return quat3(w);
    }
    return vec4<f32>(unpack2x16float(w.x), unpack2x16float(w.y));
}

// A channel's value `i` half-vec4 units from its start: a compressed one
// (two words), or an uncompressed vec4 (i even).
fn fetch(vstart: u32, i: u32, packed: bool, rotation: bool) -> vec4<f32> {
    let v = clip4[params.values_base / 4u + vstart + (i >> 1u)];
    let w = select(v.zw, v.xy, (i & 1u) == 0u);
    var d: vec4<f32>;
    if rotation {
        d = quat3(w);
    } else {
        d = vec4<f32>(unpack2x16float(w.x), unpack2x16float(w.y));
    }
    return select(bitcast<vec4<f32>>(v), d, packed);
}

// Slerp along an arc measured at bind time: (theta, 1 / sin theta), 0 for
// the latter below the normalised-lerp threshold (src/bind/pack.rs, arc).
fn slerp_known(a: vec4<f32>, b: vec4<f32>, u: f32, theta: f32, inv_sin: f32) -> vec4<f32> {
    if inv_sin == 0.0 {
        return normalize(a + (b - a) * u);
    }
    return a * (sin((1.0 - u) * theta) * inv_sin) + b * (sin(u * theta) * inv_sin);
}

fn hermite(v0: vec4<f32>, m0: vec4<f32>, v1: vec4<f32>, m1: vec4<f32>, u: f32) -> vec4<f32> {
    let u2 = u * u;
    let u3 = u2 * u;
    return v0 * (2.0 * u3 - 3.0 * u2 + 1.0) + m0 * (u3 - 2.0 * u2 + u) + v1 * (-2.0 * u3 + 3.0 * u2) + m1 * (u3 - u2);
}

// `base_code`: the channel's packing code without the compressed flag when
// the caller knows it (a constant: the other codes' work drops out), else 8.
fn sample(channel: u32, t: f32, rotation: bool, base_code: u32) -> vec4<f32> {
    let header = clip4[channel];
    let start = header.x;
    let n = header.y & 0x0fffffffu;
    let interp = header.y >> 28u;
    let vstart = header.z;
    let inv_dt = bitcast<f32>(header.w);
    // k is the last key with time <= t, u the fraction after it, h the
    // interval (src/anim/sample.rs find_key_uniform).
    var k = 0u;
    var u = 0.0;
    var h = 0.0;
    let first_time = key_time(start);
    if n > 1u && t > first_time {
        if inv_dt > 0.0 {
            k = u32(clamp(floor((t - first_time) * inv_dt), 0.0, f32(n - 2u)));
            var tk = key_time(start + k);
            var tk1 = key_time(start + k + 1u);
            while k > 0u && tk > t {
                k -= 1u;
                tk1 = tk;
                tk = key_time(start + k);
            }
            while k + 2u < n && t >= tk1 {
                k += 1u;
                tk = tk1;
                tk1 = key_time(start + k + 1u);
            }
            if t >= tk1 {
                k = n - 1u;
            } else {
                h = tk1 - tk;
                u = (t - tk) / h;
            }
        } else if t >= key_time(start + n - 1u) {
            k = n - 1u;
        } else {
            var lo = 0u;
            var hi = n - 1u;
            while hi - lo > 1u {
                let mid = (lo + hi) / 2u;
                if key_time(start + mid) <= t {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            k = lo;
            let t0 = key_time(start + k);
            h = key_time(start + k + 1u) - t0;
            u = (t - t0) / h;
        }
    }
    // Codes and layouts: src/bind/pack.rs, mod code. llvmpipe runs every
    // side of a branch (masked), so this is straight-line: the operands'
    // places from the code, four values and the arcs fetched, every
    // interpolant evaluated and the code's one selected.
    let hold = k + 1u >= n || u == 0.0;
    let packed = interp >= 8u;
    let base = select(interp & 7u, base_code, base_code < 8u);
    // Per key: s half-vec4 units; from key k's first unit, x0 (the value
    // at k), y0 (CUBIC: its out-tangent; SQUAD: b) and the arcs; from key
    // k + 1's, x1 (its value) and y1 (CUBIC: its in-tangent; SQUAD: a).
    let c = select(vec4<u32>(2u, 0u, 0u, 0u), vec4<u32>(1u, 0u, 0u, 0u), packed);
    var s = c.x;
    var ox = 0u;
    var oy0 = 0u;
    var oy1 = 0u;
    var oa = 0u;
    s = select(s, select(6u, 3u, packed), base == 2u);
    s = select(s, select(8u, 6u, packed), base == 3u);
    s = select(s, select(4u, 2u, packed), base == 4u);
    ox = select(ox, select(2u, 1u, packed), base == 2u || (base == 3u && !packed));
    oy0 = select(oy0, select(4u, 2u, packed), base == 2u);
    oy0 = select(oy0, select(4u, 1u, packed), base == 3u);
    oy1 = select(oy1, select(0u, 4u, packed), base == 3u);
    oa = select(oa, select(6u, 2u, packed), base == 3u);
    oa = select(oa, s / 2u, base == 4u);
    let k1 = min(k + 1u, n - 1u);
    let x0 = fetch(vstart, s * k + ox, packed, rotation);
    let x1 = fetch(vstart, s * k1 + ox, packed, rotation);
    let y0 = fetch(vstart, s * k + oy0, packed, rotation);
    let y1 = fetch(vstart, s * k1 + oy1, packed, rotation);
    var out = x0;
    if base == 1u && !hold {
        out = x0 + (x1 - x0) * u;
    }
    if base == 2u && !hold {
        out = hermite(x0, y0 * h, x1, y1 * h, u);
    }
    if rotation {
        let ai = s * k + oa;
        let av = clip4[params.values_base / 4u + vstart + (ai >> 1u)];
        let arcs = bitcast<vec4<f32>>(select(av, av.zwzw, (ai & 1u) != 0u));
        let p = slerp_known(x0, x1, u, arcs.x, arcs.y);
        let q = slerp_known(y0, y1, u, arcs.z, arcs.w);
        let squad = slerp_arc(p, q, 2.0 * u * (1.0 - u));
        out = select(out, p, base == 4u && !hold);
        out = select(out, squad, base == 3u && !hold);
    }
    if rotation {
        return normalize(out);
    }
    return out;
}

// One animated slot whose channels are `paths` (1 translation, 2 rotation,
// 4 scale) and whose rotation channel, if any, has packing code
// `rotation_code` (compressed or not). Every record of a dispatch has the
// same (src/gpu/animate.rs groups them), and each entry point below passes
// its own as constants, so the compiler drops the other paths' and codes'
// work; llvmpipe would otherwise run all of it, masked, for every slot.
// Entry points: sample_P for the paths without rotation, sample_P_C for
// those with one (C: 0 STEP, 2 CUBIC, 3 SQUAD, 4 SLERP).
fn sample_slot(i: u32, paths: u32, rotation_code: u32) {
    if i >= params.count {
        return;
    }
    let a = slots[params.first + i];
    let pm = poses4[params.placements_base / 4u + a.y];
    let tc = wrap_time(pm.x + pm.y * params.time, pm.z, pm.w);
    let r = 3u * a.z;
    var ch = a.w >> 3u;
    var t: vec3<f32>;
    var q: vec4<f32>;
    var s: vec3<f32>;
    if (paths & 1u) != 0u {
        t = sample(ch, tc, false, 8u).xyz;
        ch += 1u;
    } else {
        t = poses4[r].xyz;
    }
    if (paths & 2u) != 0u {
        q = sample(ch, tc, true, rotation_code);
        ch += 1u;
    } else {
        q = poses4[r + 1u];
    }
    if (paths & 4u) != 0u {
        s = sample(ch, tc, false, 8u).xyz;
    } else {
        s = poses4[r + 2u].xyz;
    }
    if params.trs_out != 0u {
        locals[a.x - params.locals_base] = Affine(vec4<f32>(t, 0.0), q, vec4<f32>(s, 0.0));
    } else {
        locals[a.x - params.locals_base] = trs_to_affine(t, q, s);
    }
}

fn index(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    return gid.x + gid.y * groups.x * WORKGROUP;
}

@compute @workgroup_size(64)
fn sample_1(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 1u, 8u); }
@compute @workgroup_size(64)
fn sample_4(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 4u, 8u); }
@compute @workgroup_size(64)
fn sample_5(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 5u, 8u); }
@compute @workgroup_size(64)
fn sample_2_0(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 2u, 0u); }
@compute @workgroup_size(64)
fn sample_2_2(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 2u, 2u); }
@compute @workgroup_size(64)
fn sample_2_3(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 2u, 3u); }
@compute @workgroup_size(64)
fn sample_2_4(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 2u, 4u); }
@compute @workgroup_size(64)
fn sample_3_0(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 3u, 0u); }
@compute @workgroup_size(64)
fn sample_3_2(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 3u, 2u); }
@compute @workgroup_size(64)
fn sample_3_3(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 3u, 3u); }
@compute @workgroup_size(64)
fn sample_3_4(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 3u, 4u); }
@compute @workgroup_size(64)
fn sample_6_0(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 6u, 0u); }
@compute @workgroup_size(64)
fn sample_6_2(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 6u, 2u); }
@compute @workgroup_size(64)
fn sample_6_3(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 6u, 3u); }
@compute @workgroup_size(64)
fn sample_6_4(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 6u, 4u); }
@compute @workgroup_size(64)
fn sample_7_0(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 7u, 0u); }
@compute @workgroup_size(64)
fn sample_7_2(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 7u, 2u); }
@compute @workgroup_size(64)
fn sample_7_3(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 7u, 3u); }
@compute @workgroup_size(64)
fn sample_7_4(@builtin(global_invocation_id) g: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>) { sample_slot(index(g, n), 7u, 4u); }

// Animation sampling: writes the local transform of every animated slot of
// every placement at that placement's own clip time, before propagation.
//
// The same operations, in the same order, as the CPU f32 sampler
// (src/anim/sample.rs, f32s; src/anim/bind.rs, Binding::locals_f32).
// Key lookup is O(1) where the keys are evenly spaced (a guess from the
// channel's keys per second, moved to the exact bracket: the same key as a
// binary search), a binary search otherwise.
//
// Buffers (src/gpu/animate.rs):
//   slots:  one AnimSlot per animated slot: (slot, placement, rest pose,
//           first channel << 3 | mask of translation 1, rotation 2, scale 4)
//   clip:   u32 words: channel table at 0, one vec4 each (key times' start,
//           key count | packing code << 28 (src/bind.rs, mod code), values' start, keys per second
//           as f32 bits, 0 where uneven), key times (f32 bits)
//           at params.times_base, key values (4 words each) at
//           params.values_base (a multiple of 4); bound twice, as words and
//           as vec4, so a channel header or a key value is one load
//   poses:  f32: rest poses (12 each: t.xyz_, q.xyzw, s.xyz_) at 0, and
//           per placement (clock offset, clock speed, its clip's duration,
//           wrap code) at params.placements_base (a multiple of 4); bound
//           twice, as floats and as vec4
//   locals: the propagation pass's local transforms (written here)
//
// A scene larger than one binding is sampled in chunks (src/gpu/window.rs):
// slots is bound at a window of records and locals at a window of slots, so
// a chunk's record k is slots[params.first + k] and its local is
// locals[slot - params.locals_base]. When it fits, both bases are 0.
//
// Loads are what lavapipe pays for (per load, per invocation, about the same
// for a vec4 as for a word), so each datum is read whole and rest-pose parts
// only where no channel replaces them.

struct Affine {
    r0: vec4<f32>,
    r1: vec4<f32>,
    r2: vec4<f32>,
}

struct Params {
    time: f32,
    count: u32,
    times_base: u32,
    values_base: u32,
    placements_base: u32,
    first: u32,
    locals_base: u32,
}

const WORKGROUP: u32 = 64u;

var<immediate> params: Params;

// AnimSlot (src/bind.rs).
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
fn wrap_time(t: f32, d: f32, wrap: f32) -> f32 {
    if d <= 0.0 {
        return 0.0;
    }
    if wrap == 0.0 {
        return t - floor(t / d) * d;
    }
    if wrap == 1.0 {
        return clamp(t, 0.0, d);
    }
    let m = t - floor(t / (2.0 * d)) * (2.0 * d);
    return select(m, 2.0 * d - m, m > d);
}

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

// Slerp along an arc measured at bind time: (theta, 1 / sin theta), 0 for
// the latter below the normalised-lerp threshold (src/bind.rs, arc).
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

fn sample(channel: u32, t: f32, rotation: bool) -> vec4<f32> {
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
    // Codes and layouts: src/bind.rs, mod code.
    let hold = k + 1u >= n || u == 0.0;
    var out: vec4<f32>;
    if interp == 0u {
        out = value(vstart + k);
    } else if interp == 1u {
        if hold {
            out = value(vstart + k);
        } else {
            let a = value(vstart + k);
            out = a + (value(vstart + k + 1u) - a) * u;
        }
    } else if interp == 4u {
        if hold {
            out = value(vstart + 2u * k);
        } else {
            let arc = value(vstart + 2u * k + 1u);
            out = slerp_known(value(vstart + 2u * k), value(vstart + 2u * k + 2u), u, arc.x, arc.y);
        }
    } else if interp == 2u {
        if hold {
            out = value(vstart + 3u * k + 1u);
        } else {
            out = hermite(
                value(vstart + 3u * k + 1u),
                value(vstart + 3u * k + 2u) * h,
                value(vstart + 3u * k + 4u),
                value(vstart + 3u * k + 3u) * h,
                u,
            );
        }
    } else if interp == 3u {
        if hold {
            out = value(vstart + 4u * k + 1u);
        } else {
            let arcs = value(vstart + 4u * k + 3u);
            let q = slerp_known(value(vstart + 4u * k + 1u), value(vstart + 4u * k + 5u), u, arcs.x, arcs.y);
            let s = slerp_known(value(vstart + 4u * k + 2u), value(vstart + 4u * k + 4u), u, arcs.z, arcs.w);
            out = slerp_arc(q, s, 2.0 * u * (1.0 - u));
        }
    } else if interp == 8u {
        out = unit(vstart, k, rotation);
    } else if interp == 9u {
        if hold {
            out = unit(vstart, k, rotation);
        } else {
            let a = unit(vstart, k, rotation);
            out = a + (unit(vstart, k + 1u, rotation) - a) * u;
        }
    } else if interp == 10u {
        if hold {
            out = unit(vstart, 3u * k + 1u, rotation);
        } else {
            out = hermite(
                unit(vstart, 3u * k + 1u, rotation),
                unit(vstart, 3u * k + 2u, rotation) * h,
                unit(vstart, 3u * k + 4u, rotation),
                unit(vstart, 3u * k + 3u, rotation) * h,
                u,
            );
        }
    } else if interp == 12u {
        if hold {
            out = unit(vstart, 2u * k, true);
        } else {
            let a = clip4[params.values_base / 4u + vstart + k];
            out = slerp_known(quat3(a.xy), unit(vstart, 2u * k + 2u, true), u, bitcast<f32>(a.z), bitcast<f32>(a.w));
        }
    } else {
        // 11: SQUAD, compressed: [q, b], [arcs], [a, unused] a key.
        if hold {
            out = unit(vstart, 6u * k, true);
        } else {
            let qb = clip4[params.values_base / 4u + vstart + 3u * k];
            let arcs = value(vstart + 3u * k + 1u);
            let q = slerp_known(quat3(qb.xy), unit(vstart, 6u * k + 6u, true), u, arcs.x, arcs.y);
            let s = slerp_known(quat3(qb.zw), unit(vstart, 6u * k + 10u, true), u, arcs.z, arcs.w);
            out = slerp_arc(q, s, 2.0 * u * (1.0 - u));
        }
    }
    if rotation {
        return normalize(out);
    }
    return out;
}

fn trs_to_affine(t: vec3<f32>, q: vec4<f32>, s: vec3<f32>) -> Affine {
    let x = q.x;
    let y = q.y;
    let z = q.z;
    let w = q.w;
    let c0 = vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)) * s.x;
    let c1 = vec3<f32>(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)) * s.y;
    let c2 = vec3<f32>(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)) * s.z;
    return Affine(
        vec4<f32>(c0.x, c1.x, c2.x, t.x),
        vec4<f32>(c0.y, c1.y, c2.y, t.y),
        vec4<f32>(c0.z, c1.z, c2.z, t.z),
    );
}

@compute @workgroup_size(64)
fn sample_locals(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let i = gid.x + gid.y * groups.x * WORKGROUP;
    if i >= params.count {
        return;
    }
    let a = slots[params.first + i];
    let pm = poses4[params.placements_base / 4u + a.y];
    let tc = wrap_time(pm.x + pm.y * params.time, pm.z, pm.w);
    let r = 3u * a.z;
    let mask = a.w & 7u;
    var ch = a.w >> 3u;
    var t: vec3<f32>;
    var q: vec4<f32>;
    var s: vec3<f32>;
    if (mask & 1u) != 0u {
        t = sample(ch, tc, false).xyz;
        ch += 1u;
    } else {
        t = poses4[r].xyz;
    }
    if (mask & 2u) != 0u {
        q = sample(ch, tc, true);
        ch += 1u;
    } else {
        q = poses4[r + 1u];
    }
    if (mask & 4u) != 0u {
        s = sample(ch, tc, false).xyz;
    } else {
        s = poses4[r + 2u].xyz;
    }
    locals[a.x - params.locals_base] = trs_to_affine(t, q, s);
}

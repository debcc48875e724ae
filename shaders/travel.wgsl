// Travelling placements (src/bind/travel.rs): each writes its local
// L(t) = R_y(2π·f·t) · L(0), f its signed turns per second, after the
// sampler and the blend and before propagation. The same operations, in
// the same order, as the CPU's f32 formula (Traveller::local_f32).
//
//   travellers: per traveller (slot, f as f32 bits, 0, 0), t₀.xyz_, q₀,
//               s₀.xyz_
//   locals:     the propagation pass's local transforms (written here)

//!include affine.inc
//!include trs.inc

struct Params {
    time: f32,
    count: u32,
}

var<immediate> params: Params;

const PI: f32 = 3.14159265358979323846;

@group(0) @binding(0) var<storage, read> travellers: array<vec4<u32>>;
@group(0) @binding(1) var<storage, read_write> locals: array<Affine>;

@compute @workgroup_size(64)
fn travel(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let i = gid.x + gid.y * groups.x * 64u;
    if i >= params.count {
        return;
    }
    let head = travellers[4u * i];
    let t0 = bitcast<vec4<f32>>(travellers[4u * i + 1u]).xyz;
    let q0 = bitcast<vec4<f32>>(travellers[4u * i + 2u]);
    let s0 = bitcast<vec4<f32>>(travellers[4u * i + 3u]).xyz;
    let x = params.time * bitcast<f32>(head.y);
    let phase = x - floor(x);
    let half = PI * phase;
    let s = sin(half);
    let c = cos(half);
    let q = vec4<f32>(
        c * q0.x + s * q0.z,
        c * q0.y + s * q0.w,
        c * q0.z - s * q0.x,
        c * q0.w - s * q0.y,
    );
    let cb = 1.0 - 2.0 * s * s;
    let sb = 2.0 * s * c;
    let t = vec3<f32>(t0.x * cb + t0.z * sb, t0.y, -t0.x * sb + t0.z * cb);
    locals[head.x] = trs_to_affine(t, q, s0);
}

// Root motion (src/bind/root_motion.rs): per root, (slot, clock offset,
// speed and duration as f32 bits), then (ψ, Δx, Δz, 0); its local, as the
// sampler wrote it, becomes Dⁿ · L with n = ⌊(offset + speed·t)/d⌋ (the
// sampler's loop count), Dⁿ = (R_y(nψ), Sₙ·Δ). Same operations, in the same
// order, as RootMotion::apply_f32.
@compute @workgroup_size(64)
fn root_motion(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let i = gid.x + gid.y * groups.x * 64u;
    if i >= params.count {
        return;
    }
    let head = travellers[2u * i];
    let m = bitcast<vec4<f32>>(travellers[2u * i + 1u]);
    let offset = bitcast<f32>(head.y);
    let speed = bitcast<f32>(head.z);
    let duration = bitcast<f32>(head.w);
    let yaw = m.x;
    let n = floor((offset + speed * params.time) / duration);
    let a = n * yaw;
    let sa = sin(a);
    let ca = cos(a);
    var s = n;
    if abs(yaw) >= 1e-6 {
        s = sin(0.5 * n * yaw) / sin(0.5 * yaw);
    }
    let mid = 0.5 * (n - 1.0) * yaw;
    let sm = sin(mid);
    let cm = cos(mid);
    let tx = s * (m.y * cm + m.z * sm);
    let tz = s * (-m.y * sm + m.z * cm);
    var l = locals[head.x];
    let r0 = l.r0;
    let r2 = l.r2;
    l.r0 = r0 * ca + r2 * sa;
    l.r2 = -r0 * sa + r2 * ca;
    l.r0.w = l.r0.w + tx;
    l.r2.w = l.r2.w + tz;
    locals[head.x] = l;
}

// Foot locking (src/bind/foot_lock.rs): per record (slot, 0, 0, 0), then
// the correction c = (x, y, z, w); the slot's local, as the sampler and the
// blend wrote it, becomes L·R(c) (its translation kept). Same operations,
// in the same order, as foot_lock::apply_f32.
@compute @workgroup_size(64)
fn foot_lock(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let i = gid.x + gid.y * groups.x * 64u;
    if i >= params.count {
        return;
    }
    let slot = travellers[2u * i].x;
    let q = bitcast<vec4<f32>>(travellers[2u * i + 1u]);
    let x = q.x;
    let y = q.y;
    let z = q.z;
    let w = q.w;
    let c0 = vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y));
    let c1 = vec3<f32>(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x));
    let c2 = vec3<f32>(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y));
    let l = locals[slot];
    locals[slot] = Affine(
        vec4<f32>(dot(l.r0.xyz, c0), dot(l.r0.xyz, c1), dot(l.r0.xyz, c2), l.r0.w),
        vec4<f32>(dot(l.r1.xyz, c0), dot(l.r1.xyz, c1), dot(l.r1.xyz, c2), l.r1.w),
        vec4<f32>(dot(l.r2.xyz, c0), dot(l.r2.xyz, c1), dot(l.r2.xyz, c2), l.r2.w),
    );
}

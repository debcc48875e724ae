// Travelling placements (src/bind/travel.rs): each writes its local
// L(t) = R_y(2π·f·t) · L(0), f its signed turns per second, after the
// sampler and the blend and before propagation. The same operations, in
// the same order, as the CPU's f32 formula (Traveller::local_f32).
//
//   travellers: per traveller (slot, f as f32 bits, 0, 0), t₀.xyz_, q₀,
//               s₀.xyz_
//   locals:     the propagation pass's local transforms (written here)

struct Affine {
    r0: vec4<f32>,
    r1: vec4<f32>,
    r2: vec4<f32>,
}

struct Params {
    time: f32,
    count: u32,
}

var<immediate> params: Params;

const PI: f32 = 3.14159265358979323846;

@group(0) @binding(0) var<storage, read> travellers: array<vec4<u32>>;
@group(0) @binding(1) var<storage, read_write> locals: array<Affine>;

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

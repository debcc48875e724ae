// The GPU roofline of `orrery bench`: copies the bytes propagation reads and
// writes per node (a 48-byte local in, a 48-byte world out), nothing else.
// Past one binding the copy is dispatched in binding-sized pieces over the
// same pair of buffers (src/gpu/roofline.rs): items `first .. count`.

struct Params {
    count: u32,
    first: u32,
}

var<immediate> params: Params;

@group(0) @binding(0) var<storage, read> src: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> dst: array<vec4<f32>>;

@compute @workgroup_size(64)
fn copy_vec4(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let i = params.first + gid.x + gid.y * groups.x * 64u;
    if i < params.count {
        dst[i] = src[i];
    }
}

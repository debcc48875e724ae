// World-transform propagation: world = parent_world × local, per slot.
//
// Slots are in breadth-first level order (src/flat.rs): a level is a
// contiguous slot range and every parent precedes its children. The host
// picks one of three entry points per group of levels (src/gpu/plan.rs):
//
// - propagate_level: one dispatch for one wide level, one invocation per slot;
// - propagate_run:   one workgroup walks a run of narrow levels, with a
//                    storage barrier between levels (no dispatch per level);
// - propagate_columns: levels of equal width where each slot's parent is the
//                    slot one level-width before it: one invocation per
//                    column walks down it, carrying the world transform in
//                    registers (a chain is one column).
//
// A scene larger than one binding is seen through windows (src/gpu/window.rs):
// parents, locals and worlds are bound at slot params.out_base, and the
// parents' worlds a second time at params.in_base, so every index below is
// relative to its window. When the scene fits one binding both are 0.
//
// An affine transform is three rows of [L | t] (src/math/affine.rs); the
// composition below is the same operation sequence as Affine32::compose.

//!include affine.inc

struct Params {
    // propagate_level:   first slot, slot count.
    // propagate_run:     first level, end level (exclusive).
    // propagate_columns: first slot, level width (the stride), depth
    //                    (levels), columns walked (from the first slot).
    a: u32,
    b: u32,
    c: u32,
    d: u32,
    // The first slot of the window through which parents, locals and
    // worlds are bound, and of the one through which worlds_in is bound.
    out_base: u32,
    in_base: u32,
}

const ROOT: u32 = 0xffffffffu;
const WORKGROUP: u32 = 64u;

var<immediate> params: Params;

@group(0) @binding(0) var<storage, read> parents: array<u32>;
@group(0) @binding(1) var<storage, read> locals: array<Affine>;
@group(0) @binding(2) var<storage, read_write> worlds: array<Affine>;
@group(0) @binding(3) var<storage, read> level_offsets: array<u32>;
// The same buffer as `worlds`, windowed at the parents of what a level or
// column step writes (never written through this binding).
@group(0) @binding(4) var<storage, read> worlds_in: array<Affine>;

fn compose_row(a: vec4<f32>, l: Affine) -> vec4<f32> {
    return l.r0 * a.x + l.r1 * a.y + l.r2 * a.z + vec4<f32>(0.0, 0.0, 0.0, a.w);
}

fn compose(p: Affine, l: Affine) -> Affine {
    return Affine(compose_row(p.r0, l), compose_row(p.r1, l), compose_row(p.r2, l));
}

// Slot `i`'s world. Its parent's world is read from the input window, or
// `in_place` through the output window (a run, whose window holds its
// levels and their parents).
fn propagate_slot(i: u32, in_place: bool) {
    let j = i - params.out_base;
    let parent = parents[j];
    let local = locals[j];
    if parent == ROOT {
        worlds[j] = local;
    } else if in_place {
        worlds[j] = compose(worlds[parent - params.out_base], local);
    } else {
        worlds[j] = compose(worlds_in[parent - params.in_base], local);
    }
}

@compute @workgroup_size(64)
fn propagate_level(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let k = gid.x + gid.y * groups.x * WORKGROUP;
    if k < params.b {
        propagate_slot(params.a + k, false);
    }
}

@compute @workgroup_size(64)
fn propagate_run(@builtin(local_invocation_index) lane: u32) {
    for (var level = params.a; level < params.b; level++) {
        let end = level_offsets[level + 1u];
        for (var i = level_offsets[level] + lane; i < end; i += WORKGROUP) {
            propagate_slot(i, true);
        }
        // Makes this level's writes visible to the whole workgroup before
        // the next level reads them as parents.
        storageBarrier();
    }
}

@compute @workgroup_size(64)
fn propagate_columns(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let width = params.b;
    let k = gid.x + gid.y * groups.x * WORKGROUP;
    if k >= params.d {
        return;
    }
    var i = params.a + k - params.out_base;
    let parent = parents[i];
    var world = locals[i];
    if parent != ROOT {
        world = compose(worlds_in[parent - params.in_base], world);
    }
    worlds[i] = world;
    // Below the first level the parent of slot i is slot i - width, whose
    // world this invocation has just computed.
    for (var d = 1u; d < params.c; d++) {
        i += width;
        world = compose(world, locals[i]);
        worlds[i] = world;
    }
}

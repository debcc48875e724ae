//! Fault injection: the k-th Vulkan object creation or memory allocation
//! fails (`orrery::gpu::fault`), for every k along a whole set-up, from the
//! context to the last readback. Every run must return an error (not
//! panic), and leave no object alive: each run has its own context, and the
//! validation layer counts what is still alive at `vkDestroyDevice` as
//! errors. The window's presenter is covered the same way through the
//! command, in `tests/window.rs`.

mod common;

use orrery::{
    bind::Binding,
    camera::Camera,
    cpu, flat,
    gpu::{Context, fault, propagate, roofline::CopyKernel},
    headless,
};

/// What one run did: its error, if any, and the validation layer's errors
/// (leaks at `vkDestroyDevice` included).
struct Run {
    error: Option<String>,
    validation_errors: u64,
    messages: Vec<String>,
}

fn run(work: &dyn Fn(&Context) -> Result<(), String>) -> Run {
    let ctx = match Context::new(&common::context_desc()) {
        Ok(c) => c,
        Err(e) => {
            return Run {
                error: Some(e.to_string()),
                validation_errors: 0,
                messages: vec![],
            };
        }
    };
    let watch = ctx.validation_watch();
    let error = work(&ctx).err();
    drop(ctx);
    let report = watch.report();
    Run {
        error,
        validation_errors: report.errors,
        messages: report.messages,
    }
}

/// Runs `work` once cleanly to count its creations, then once failing at
/// each of them.
fn fail_at_every_creation(what: &str, work: &dyn Fn(&Context) -> Result<(), String>) {
    fault::fail_at(None);
    let clean = run(work);
    let creations = fault::creations();
    assert!(clean.error.is_none(), "{what}: {:?}", clean.error);
    assert_eq!(clean.validation_errors, 0, "{what}: {:#?}", clean.messages);
    assert!(creations > 10, "{what}: only {creations} creations counted");
    for k in 1..=creations {
        fault::fail_at(Some(k));
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(work)));
        fault::fail_at(None);
        let r =
            r.unwrap_or_else(|_| panic!("{what}: creation {k} of {creations} failing panicked"));
        let error = r.error.unwrap_or_else(|| {
            panic!("{what}: creation {k} of {creations} failed but the run succeeded")
        });
        assert!(
            error.contains("memory allocation has failed") || error.contains("Out of memory"),
            "{what}: creation {k}: an error that hides the cause: {error}"
        );
        assert_eq!(
            r.validation_errors, 0,
            "{what}: creation {k} of {creations} failing leaves objects alive or misuses the API: {:#?}",
            r.messages
        );
    }
    eprintln!("{what}: each of {creations} creations failed in turn, cleanly");
}

use common::load;

#[test]
fn a_render_fails_cleanly_at_every_creation() {
    if common::gpu_skipped("faults_render") {
        return;
    }
    // Skinned, textured and animated: context, propagation, animation,
    // skinning, textures, the draw pass, the offscreen target and readback.
    let s = load("scenes/gltf/khronos/Fox/glTF-Binary/Fox.glb");
    let f = flat::flatten(&s);
    let b = Binding::new(&s, &f, 0, None).unwrap().0;
    let worlds = cpu::propagate_f64(&f.parent, &b.locals_f64(&s.clips, &f, 0.5));
    let bounds = headless::scene_bounds(&s, &f, &worlds);
    let mut camera = Camera::new();
    if let Some((lo, hi)) = bounds {
        camera.fit(lo, hi);
    }
    let shot = headless::Shot {
        bounds,
        time: 0.5,
        ..headless::Shot::new(&camera, (64, 48))
    };
    fail_at_every_creation("render Fox", &|ctx| {
        headless::render_pixels(ctx, &s, &f, Some(&b), &shot)
            .map(|_| ())
            .map_err(|e| e.to_string())
    });
}

#[test]
fn validation_frames_and_the_bench_kernels_fail_cleanly_at_every_creation() {
    if common::gpu_skipped("faults_validate") {
        return;
    }
    // The readback path `validate` and `dump` take, skinning's compute
    // mirror, and the bench's copy kernel.
    let s = load("scenes/gltf/khronos/RiggedSimple/glTF/RiggedSimple.gltf");
    let f = flat::flatten(&s);
    let b = Binding::new(&s, &f, 0, None).unwrap().0;
    let rest = cpu::locals_f32(&f.local);
    let drawn = orrery::skin::drawn_primitives(&s, &f).unwrap();
    fail_at_every_creation("validate RiggedSimple", &|ctx| {
        let e = |e: orrery::gpu::GpuError| e.to_string();
        propagate::propagate_once(ctx, &f.parent, &f.level_offsets, &rest, Some((&b, 0.3)))
            .map_err(e)?;
        orrery::gpu::skin::vertices_once(
            ctx,
            &s,
            &f,
            &rest,
            Some((&b, 0.3)),
            (&drawn, &Default::default()),
            Default::default(),
        )
        .map_err(e)?;
        let k = CopyKernel::new(ctx, 1000).map_err(e)?;
        let r = k.run(ctx);
        k.destroy(ctx);
        r.map(|_| ()).map_err(e)
    });
}

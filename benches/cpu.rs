//! Criterion benches of the CPU paths: f32 propagation (one thread and all
//! threads) against a plain copy of the same bytes, and the f32 / f64
//! animation samplers, on the default crowd.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use orrery::{
    bench::{Shape, shape_scene},
    bind::{Binding, Keys, Lanes},
    cpu, flat,
    math::Affine32,
};

fn propagation(c: &mut Criterion) {
    let mut g = c.benchmark_group("propagate");
    for shape in [Shape::Crowd, Shape::Random] {
        let s = shape_scene(shape, 100_000).unwrap();
        let f = flat::flatten(&s);
        let locals = cpu::locals_f32(&f.local);
        g.throughput(Throughput::Elements(f.len() as u64));
        let plan = cpu::CpuPlan::new(&f.parent, &f.level_offsets);
        let mut world = Vec::new();
        g.bench_function(format!("{shape:?}/f32_sweep"), |b| {
            b.iter(|| cpu::propagate_f32_into(&f.parent, &locals, &mut world))
        });
        g.bench_function(format!("{shape:?}/f32_1t"), |b| {
            b.iter(|| plan.run(&f.parent, &locals, &mut world))
        });
        g.bench_function(format!("{shape:?}/f32_mt"), |b| {
            b.iter(|| plan.run_parallel(&f.parent, &locals, &mut world))
        });
        let mut dst = vec![Affine32::IDENTITY; f.len()];
        g.bench_function(format!("{shape:?}/copy_roofline"), |b| {
            b.iter(|| {
                dst.copy_from_slice(&locals);
                std::hint::black_box(&dst);
            })
        });
        g.bench_function(format!("{shape:?}/f64_reference"), |b| {
            b.iter(|| cpu::propagate_f64(&f.parent, &f.local))
        });
    }
    g.finish();
}

fn sampling(c: &mut Criterion) {
    let s = shape_scene(Shape::Crowd, 100_000).unwrap();
    let f = flat::flatten(&s);
    let (binding, _) = Binding::new(&s, &f, 0, None).unwrap();
    let rest = cpu::locals_f32(&f.local);
    let mut g = c.benchmark_group("sample");
    g.throughput(Throughput::Elements(binding.slots.len() as u64));
    g.bench_function("crowd/f32", |b| b.iter(|| binding.locals_f32(&rest, 3.7)));
    // `orrery bench`'s cpu_sample_1t and cpu_sample_mt: into a reused buffer.
    let mut locals = rest.clone();
    g.bench_function("crowd/cpu_sample_1t", |b| {
        b.iter(|| binding.sample_into(&mut locals, 3.7, false))
    });
    g.bench_function("crowd/cpu_sample_mt", |b| {
        b.iter(|| binding.sample_into(&mut locals, 3.7, true))
    });
    // Each lane width this CPU has.
    for lanes in Lanes::ALL.into_iter().filter(|l| l.available()) {
        g.bench_function(format!("crowd/cpu_sample_1t_{lanes:?}"), |b| {
            b.iter(|| binding.sample_into_with(&mut locals, 3.7, false, lanes))
        });
    }
    let (compressed, _) = Binding::with_keys(&s, &f, 0, None, Keys::Compressed).unwrap();
    g.bench_function("crowd/cpu_sample_compressed_1t", |b| {
        b.iter(|| compressed.sample_into(&mut locals, 3.7, false))
    });
    let mut copy = rest.clone();
    g.bench_function("crowd/cpu_copy_1t", |b| {
        b.iter(|| copy.copy_from_slice(std::hint::black_box(&rest)))
    });
    g.bench_function("crowd/f64", |b| {
        b.iter(|| binding.locals_f64(&s.clips, &f, 3.7))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(3));
    targets = propagation, sampling
}
criterion_main!(benches);

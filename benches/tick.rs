//! Per-tick latency of one character on a model of the real DFN sizes (dfn-model.md defaults,
//! seeded random weights: a FIXTURE, the cost does not depend on the weights' values).

use criterion::{Criterion, criterion_group, criterion_main};
use dfn::dfn::fixture;
use dfn::{Character, Transform};
use std::hint::black_box;
use std::sync::Arc;

fn bench_tick(c: &mut Criterion) {
    let model = Arc::new(fixture::dfn_sized_model());
    println!(
        "model: {} parameters, {} FLOPs per tick",
        model.parameter_count(),
        model.flops_per_tick()
    );
    let mut ch = Character::new(model.clone(), 0, 1).unwrap();
    c.bench_function("tick/1 character (DFN sizes)", |b| {
        b.iter(|| {
            ch.tick();
            black_box(ch.pose());
        })
    });
    let mut pose = vec![Transform::IDENTITY; model.joint_count()];
    c.bench_function("interpolated_pose (24 joints)", |b| {
        b.iter(|| black_box(ch.interpolated_pose(black_box(0.5), &mut pose).unwrap()))
    });
    let mut snap = vec![0u8; ch.snapshot_len()];
    c.bench_function("snapshot+restore", |b| {
        b.iter(|| {
            ch.snapshot(&mut snap).unwrap();
            ch.restore(black_box(&snap)).unwrap();
        })
    });
}

criterion_group!(benches, bench_tick);
criterion_main!(benches);

//! Per-tick latency of one character on a model of the real DFN sizes (docs/dfn-model.md defaults,
//! seeded random weights: a FIXTURE, the cost does not depend on the weights' values).

use criterion::{Criterion, criterion_group, criterion_main};
use dfn::fixture;
use dfn::{Character, Transform};
use std::hint::black_box;
use std::sync::Arc;

#[path = "../tests/common/mod.rs"]
mod common;
use common::{bundled, seeded};

fn bench_tick(c: &mut Criterion) {
    let model = Arc::new(fixture::dfn_sized_model());
    println!(
        "model: {} parameters, {} FLOPs per tick",
        model.parameter_count(),
        model.flops_per_tick()
    );
    let mut ch = Character::new(model.clone(), &seeded(0, 1)).unwrap();
    c.bench_function("tick/1 character (DFN sizes)", |b| {
        b.iter(|| {
            ch.tick();
            black_box(ch.pose());
        })
    });
    // The same stream without the foot lock (the fixture's feet are pinned on about 40 % of
    // ticks, so the lock's IK runs often).
    let options = dfn::CharacterOptions {
        foot_lock: false,
        ..seeded(0, 1)
    };
    let mut raw = Character::new(model.clone(), &options).unwrap();
    c.bench_function("tick/1 character (DFN sizes, foot lock off)", |b| {
        b.iter(|| {
            raw.tick();
            black_box(raw.pose());
        })
    });
    // A controllable model of the same sizes (its prior takes the control vector), steering
    // toward a point: the steering is evaluated after every tick.
    let controlled = Arc::new(fixture::dfn_sized_control_model());
    let steer = |model: &Arc<dfn::Model>| {
        let mut c = Character::new(model.clone(), &seeded(1, 1)).unwrap();
        c.set_style_by_name("walk").unwrap();
        c.set_steering(dfn::Steering::Toward {
            target: [5.0, 3.0],
            speed: 1.2,
        })
        .unwrap();
        c
    };
    let mut steered = steer(&controlled);
    c.bench_function("tick/1 character (DFN sizes, control, steering)", |b| {
        b.iter(|| {
            steered.tick();
            black_box(steered.pose());
        })
    });
    // The same with style guidance (the bundled model's 1): the future prior runs twice.
    let guided = Arc::new(controlled.with_style_guidance(1.0).unwrap());
    let mut steered_guided = steer(&guided);
    c.bench_function(
        "tick/1 character (DFN sizes, control, steering, style guidance)",
        |b| {
            b.iter(|| {
                steered_guided.tick();
                black_box(steered_guided.pose());
            })
        },
    );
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

fn bench_retarget(c: &mut Criterion) {
    use dfn::retarget::{GltfAsset, SkinSelect, Trs};
    let model = Arc::new(fixture::dfn_sized_model());
    let mut ch = Character::new(model.clone(), &seeded(0, 1)).unwrap();
    ch.tick();
    let glb = dfn_io::rigs::mannequin_glb().unwrap();
    let asset = GltfAsset::from_slice(&glb, None).unwrap();
    let rig = asset.rig(SkinSelect::First).unwrap();
    let b = rig.bind(model.skeleton(), None).unwrap();
    let mut sc = b.scratch();
    let mut out = vec![
        Trs {
            translation: [0.0; 3],
            rotation: [0.0, 0.0, 0.0, 1.0],
            scale: [1.0; 3],
        };
        b.joint_count()
    ];
    let mut skin = vec![[0.0f32; 16]; b.joint_count()];
    let root = ch.root_transform();
    let pose = ch.pose().to_vec();
    c.bench_function("retarget apply (mannequin, 24 joints, TRS)", |bn| {
        bn.iter(|| {
            b.apply(&root, black_box(&pose), &mut sc, &mut out, None)
                .unwrap()
        })
    });
    c.bench_function("retarget apply (mannequin, TRS + skinning)", |bn| {
        bn.iter(|| {
            b.apply(&root, black_box(&pose), &mut sc, &mut out, Some(&mut skin))
                .unwrap()
        })
    });
    // With foot contacts: hips from the legs, leg IK on both feet, one planted.
    let contacts = model
        .manifest()
        .contacts
        .clone()
        .unwrap_or_else(|| dfn::model::FootContacts::canonical(|_| 0.05, 0.05));
    let fb = b.clone().with_contacts(&contacts).unwrap();
    let mut fsc = fb.scratch();
    c.bench_function("retarget apply_planted (mannequin, feet, TRS)", |bn| {
        bn.iter(|| {
            fb.apply_planted(
                &root,
                black_box(&pose),
                &[true, false],
                &mut fsc,
                &mut out,
                None,
            )
            .unwrap()
        })
    });
}

/// The same tick with the dense kernels compiled for each instruction set this CPU has, side by
/// side in one run (every set gives the same bits, `dfn::nn::isa`).
fn bench_isa(c: &mut Criterion) {
    use dfn::nn::isa::{self, Isa};
    let model = Arc::new(fixture::dfn_sized_model());
    let mut g = c.benchmark_group("tick by instruction set (DFN sizes)");
    for set in Isa::ALL.into_iter().filter(|i| i.is_supported()) {
        assert!(isa::set_active(set));
        let mut ch = Character::new(model.clone(), &seeded(0, 1)).unwrap();
        g.bench_function(set.name(), |b| {
            b.iter(|| {
                ch.tick();
                black_box(ch.pose());
            })
        });
    }
    g.finish();
    isa::set_active(Isa::detected());
}

/// The bundled model's tick (an undirected character) with f32, bf16 and int8 weights, with
/// the kernels of each instruction set, side by side in one run.
fn bench_precision(c: &mut Criterion) {
    use dfn::model::Dtype;
    use dfn::nn::isa::{self, Isa};
    let mut g = c.benchmark_group("tick by precision (bundled model)");
    for dtype in [Dtype::F32, Dtype::Bf16, Dtype::I8] {
        let model = bundled(dtype);
        for set in Isa::ALL.into_iter().filter(|i| i.is_supported()) {
            assert!(isa::set_active(set));
            let mut ch = Character::new(model.clone(), &seeded(0, 1)).unwrap();
            g.bench_function(format!("{} {}", dtype.name(), set.name()), |b| {
                b.iter(|| {
                    ch.tick();
                    black_box(ch.pose());
                })
            });
        }
    }
    g.finish();
    isa::set_active(Isa::detected());
}

/// N characters ticked one by one against the same N ticked by a `Crowd` (each weight row read
/// once per layer for the batch), side by side.
fn bench_crowd(c: &mut Criterion) {
    let model = Arc::new(fixture::dfn_sized_model());
    for n in [8usize, 32] {
        let mut chars: Vec<Character> = (0..n)
            .map(|i| Character::new(model.clone(), &seeded(i % 2, i as u64)).unwrap())
            .collect();
        let mut g = c.benchmark_group(format!("crowd of {n} (DFN sizes)"));
        g.bench_function("one by one", |b| {
            b.iter(|| {
                for ch in chars.iter_mut() {
                    ch.tick();
                }
                black_box(chars[0].pose());
            })
        });
        let mut crowd = dfn::Crowd::new(model.clone(), n).unwrap();
        g.bench_function("Crowd::tick", |b| {
            b.iter(|| {
                crowd.tick(&mut chars).unwrap();
                black_box(chars[0].pose());
            })
        });
        g.finish();
    }
}

criterion_group!(
    benches,
    bench_tick,
    bench_isa,
    bench_precision,
    bench_crowd,
    bench_retarget
);
criterion_main!(benches);

//! Self-healing streams (docs/reliability.md): a tick never hands the caller a non-finite or
//! exploded value. A root step beyond any motion is replaced by standing still, a GRU state
//! out of its range by the model's first seed state; each such tick counts in `fault_ticks`,
//! and the stream goes on.

use dfn::{Character, Crowd, Model};
use std::sync::Arc;

mod common;
use common::seeded;

fn finite_and_near(c: &Character, reach: f32) -> bool {
    let root = c.root_transform().translation;
    c.world_positions()
        .iter()
        .flatten()
        .chain(&root)
        .all(|v| v.is_finite() && v.abs() < reach)
        && c.pose().iter().all(|t| {
            t.rotation
                .iter()
                .chain(&t.translation)
                .all(|v| v.is_finite())
        })
}

#[test]
fn an_exploding_root_step_is_never_seen() {
    let model = Arc::new(Model::from_bytes(&dfn::fixture::exploding_root_model_bytes()).unwrap());
    let mut c = Character::new(model.clone(), &seeded(0, 3)).unwrap();
    let start = c.root_transform().translation;
    for _ in 0..300 {
        c.tick();
        assert!(finite_and_near(&c, 10.0));
    }
    assert_eq!(c.fault_ticks(), c.ticks());
    // A faulted step stands still (the foot lock's refit may still shift it by the feet).
    let end = c.root_transform().translation;
    let moved = ((end[0] - start[0]).powi(2) + (end[2] - start[2]).powi(2)).sqrt();
    assert!(moved < 0.5, "moved {moved} m in 300 faulted ticks");
    // The same in a crowd, whose steps run batched.
    let mut chars: Vec<Character> = (0..3)
        .map(|i| Character::new(model.clone(), &seeded(i % 2, i as u64)).unwrap())
        .collect();
    let mut crowd = Crowd::new(model, 3).unwrap();
    for _ in 0..100 {
        crowd.tick(&mut chars).unwrap();
    }
    for c in &chars {
        assert!(finite_and_near(c, 10.0));
        assert_eq!(c.fault_ticks(), c.ticks());
    }
}

#[test]
fn a_corrupt_state_recovers_and_the_stream_goes_on() {
    let model = common::bundled(dfn::model::Dtype::F32);
    let mut c = Character::new(model.clone(), &seeded(1, 5)).unwrap();
    for _ in 0..30 {
        c.tick();
    }
    assert_eq!(c.fault_ticks(), 0);
    c.corrupt_state_for_tests();
    c.tick();
    assert!(finite_and_near(&c, 1e4));
    assert_eq!(c.fault_ticks(), 1);
    // From the first seed state on: sound ticks again, and the character moves.
    let before = c.world_positions().to_vec();
    for _ in 0..300 {
        c.tick();
        assert!(finite_and_near(&c, 1e4));
    }
    assert_eq!(c.fault_ticks(), 1);
    assert_ne!(c.world_positions(), &before[..]);
    // Deterministic: the same fault at the same tick gives the same stream.
    let mut d = Character::new(model, &seeded(1, 5)).unwrap();
    for _ in 0..30 {
        d.tick();
    }
    d.corrupt_state_for_tests();
    for _ in 0..301 {
        d.tick();
    }
    assert_eq!(common::bits(&c), common::bits(&d));
}

#[test]
fn wild_sampling_never_moves_the_root_beyond_any_motion() {
    // At the largest temperature the poses are wild, and the foot lock's fit of the root step
    // to the feet can ask for more than any motion: the checked decoded step stands instead.
    let model = common::bundled(dfn::model::Dtype::F32);
    for seed in 0..4 {
        let mut c = Character::new(model.clone(), &seeded(seed as usize % 2, seed)).unwrap();
        c.set_temperature(10.0).unwrap();
        let mut last = c.root_position();
        for t in 0..4_000 {
            c.tick();
            let r = c.root_position();
            let step = ((r[0] - last[0]).powi(2) + (r[2] - last[2]).powi(2)).sqrt();
            assert!(
                step <= 20.0 * c.tick_seconds() * 1.0001,
                "seed {seed} tick {t}: {step} m"
            );
            assert!(finite_and_near(&c, 1e6));
            last = r;
        }
    }
}

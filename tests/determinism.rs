//! Determinism: same model + seed state + RNG seed gives bit-identical poses; snapshot/restore
//! replays bit-identically; different RNG seeds give different poses.

use dfn::Character;
use dfn::fixture;
use std::sync::Arc;

mod common;
use common::{bits, seeded};

fn model() -> Arc<dfn::Model> {
    Arc::new(fixture::dfn_sized_model())
}

#[test]
fn same_seed_same_poses_for_10000_ticks() {
    let m = model();
    let mut a = Character::new(m.clone(), &seeded(1, 1234)).unwrap();
    let mut b = Character::new(m.clone(), &seeded(1, 1234)).unwrap();
    let mut c = Character::new(m, &seeded(1, 1235)).unwrap();
    let mut differs = 0;
    for t in 0..10_000 {
        a.tick();
        b.tick();
        c.tick();
        assert_eq!(bits(&a), bits(&b), "tick {t}");
        differs += (bits(&a) != bits(&c)) as usize;
    }
    assert!(
        differs > 9_900,
        "different seeds gave equal poses on {} ticks",
        10_000 - differs
    );
    assert!(
        a.world_positions().iter().flatten().all(|v| v.is_finite()),
        "non-finite output"
    );
}

#[test]
fn variable_dt_matches_fixed_ticks() {
    let m = model();
    let mut a = Character::new(m.clone(), &seeded(0, 5)).unwrap();
    let mut b = Character::new(m, &seeded(0, 5)).unwrap();
    // b advances with awkward frame times; a ticks directly the same number of times.
    let mut dt = 0.001;
    for _ in 0..3000 {
        dt = if dt > 0.07 { 0.001 } else { dt * 1.21 };
        for _ in 0..b.advance(dt).unwrap() {
            a.tick();
        }
        assert_eq!(bits(&a), bits(&b));
    }
}

#[test]
fn snapshot_restore_replays_bit_identically() {
    let m = model();
    let mut a = Character::new(m.clone(), &seeded(0, 77)).unwrap();
    for _ in 0..500 {
        a.advance(0.021).unwrap();
    }
    let mut snap = vec![0u8; a.snapshot_len()];
    assert_eq!(a.snapshot(&mut snap).unwrap(), snap.len());
    let mut first = Vec::new();
    for _ in 0..2000 {
        a.advance(0.017).unwrap();
        first.push((bits(&a), a.alpha().to_bits()));
    }
    // Rewind the same character, and also restore into a fresh character of the same model.
    a.restore(&snap).unwrap();
    let mut b = Character::new(m, &seeded(1, 1)).unwrap();
    b.restore(&snap).unwrap();
    for f in &first {
        a.advance(0.017).unwrap();
        b.advance(0.017).unwrap();
        assert_eq!(&(bits(&a), a.alpha().to_bits()), f);
        assert_eq!(&(bits(&b), b.alpha().to_bits()), f);
    }
}

#[test]
fn priming_is_deterministic() {
    let m = model();
    let j = m.joint_count();
    let frames = 30;
    let rot = vec![[0.0, 0.0, 0.0, 1.0]; frames * j];
    let hips: Vec<[f32; 3]> = (0..frames).map(|i| [0.0, 0.9, 0.03 * i as f32]).collect();
    let options = dfn::CharacterOptions {
        start: dfn::Start::Prefix {
            rotations: &rot,
            hips: &hips,
        },
        rng_seed: 3,
        ..Default::default()
    };
    let mut a = Character::new(m.clone(), &options).unwrap();
    let mut b = Character::new(m, &options).unwrap();
    assert_eq!(a.gru_state(), b.gru_state());
    for _ in 0..1000 {
        a.tick();
        b.tick();
        assert_eq!(bits(&a), bits(&b));
    }
}

/// The complete state of a character: its snapshot bytes.
fn state(c: &Character) -> Vec<u8> {
    let mut b = vec![0u8; c.snapshot_len()];
    c.snapshot(&mut b).unwrap();
    b
}

#[test]
fn options_give_the_stream_of_configuring_then_restarting() {
    // What callers did before the options existed: create with the defaults, change the
    // settings, restart (the constructor had run its first tick with the defaults).
    let m = model();
    let j = m.joint_count();
    let frames = 20;
    let rot = vec![[0.0, 0.0, 0.0, 1.0]; frames * j];
    let hips: Vec<[f32; 3]> = (0..frames).map(|i| [0.0, 0.92, 0.04 * i as f32]).collect();
    let starts = [
        dfn::Start::SeedState(1),
        dfn::Start::SeedStateName("walk"),
        dfn::Start::Prefix {
            rotations: &rot,
            hips: &hips,
        },
    ];
    for start in starts {
        for (temperature, foot_lock, cap) in [(1.0, true, 30), (0.4, true, 5), (1.7, false, 30)] {
            let options = dfn::CharacterOptions {
                start,
                rng_seed: 31,
                temperature,
                foot_lock,
                max_ticks_per_advance: cap,
                control: dfn::Control::NONE,
                command_tracking: true,
            };
            let mut a = Character::new(m.clone(), &options).unwrap();
            let mut b = Character::new(m.clone(), &seeded(0, 31)).unwrap();
            b.set_temperature(temperature).unwrap();
            b.set_foot_lock(foot_lock).unwrap();
            b.set_max_ticks_per_advance(cap).unwrap();
            match start {
                dfn::Start::Prefix { rotations, hips } => b.prime(rotations, hips, 31).unwrap(),
                _ => b.reset(1, 31).unwrap(),
            }
            assert_eq!(a.temperature(), temperature);
            assert_eq!(a.is_foot_lock_on(), foot_lock);
            assert_eq!(a.max_ticks_per_advance(), cap);
            let what = format!("{start:?} {temperature} {foot_lock} {cap}");
            assert_eq!(state(&a), state(&b), "{what}");
            for _ in 0..200 {
                assert_eq!(a.advance(0.037).unwrap(), b.advance(0.037).unwrap());
                assert_eq!(state(&a), state(&b), "{what}");
            }
            assert_eq!(a.advance(10.0).unwrap(), cap);
        }
    }
}

#[test]
fn default_options_start_from_the_first_seed_state_with_seed_0() {
    let m = model();
    let a = Character::new(m.clone(), &dfn::CharacterOptions::default()).unwrap();
    let mut b = Character::new(m.clone(), &seeded(1, 9)).unwrap();
    b.reset(0, 0).unwrap();
    assert_eq!(state(&a), state(&b));
    assert_eq!(
        (a.ticks(), a.temperature(), a.is_foot_lock_on()),
        (1, 1.0, true)
    );
    assert_eq!(
        a.max_ticks_per_advance(),
        dfn::DEFAULT_MAX_TICKS_PER_ADVANCE
    );
}

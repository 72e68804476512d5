//! Proof that the tick path allocates nothing: a counting global allocator wraps the system
//! allocator; after the character is created, priming, 10,000 ticks with variable `advance(dt)`,
//! interpolated pose reads, snapshots, restores, resets and error paths must allocate zero times;
//! so must setting a control, a style by name and a steering, and ticking with them, on a
//! controllable model.

use dfn::fixture;
use dfn::{Character, Control, Steering, Transform};
use std::sync::Arc;

mod common;

use common::{counted, seeded};

#[global_allocator]
static GLOBAL: common::Counting = common::Counting;

#[test]
fn tick_path_allocates_nothing() {
    // The real DFN sizes, so every buffer has its production size.
    let model = Arc::new(fixture::dfn_sized_model());
    let j = model.joint_count();
    let mut c = Character::new(model.clone(), &seeded(0, 7)).unwrap();
    let mut pose = vec![Transform::IDENTITY; j];
    let mut snap = vec![0u8; c.snapshot_len()];
    let frames = 40;
    let rotations = vec![[0.0, 0.0, 0.0, 1.0]; frames * j];
    let hips: Vec<[f32; 3]> = (0..frames).map(|i| [0.0, 0.95, i as f32 * 0.04]).collect();
    let mut bad = rotations.clone();
    bad[5 * j + 3] = [f32::NAN, 0.0, 0.0, 1.0];
    let too_long = vec![[0.0, 0.95, 0.0]; dfn::MAX_PREFIX_FRAMES + 1];

    let (pinned, n) = counted(|| {
        c.prime(&rotations, &hips, 11).unwrap();
        let mut dt = 0.004;
        let mut total = 0u64;
        let mut k = 0;
        let mut pinned = 0u64;
        while total < 10_000 {
            dt = if dt > 0.05 { 0.003 } else { dt * 1.37 };
            total += c.advance(dt).unwrap() as u64;
            c.interpolated_pose(c.alpha(), &mut pose).unwrap();
            let _ = c.pose();
            let _ = c.world_positions();
            pinned += (c.is_foot_pinned(0) || c.is_foot_pinned(1)) as u64;
            k += 1;
            if k % 997 == 0 {
                c.snapshot(&mut snap).unwrap();
                c.advance(0.1).unwrap();
                c.restore(&snap).unwrap();
            }
        }
        pinned
    });
    assert_eq!(n, 0, "the tick path allocated {n} times");
    // The foot lock ran (it is on by default for a model with contacts) and pinned feet, so
    // its IK path was among the counted ticks.
    assert!(c.is_foot_lock_on());
    assert!(
        pinned > 0,
        "no foot was ever pinned: the IK path did not run"
    );
    let ((), n) = counted(|| {
        assert!(c.set_foot_lock(false).is_ok());
        c.advance(0.5).unwrap();
        assert!(c.set_foot_lock(true).is_ok());
        c.set_temperature(0.5).unwrap();
        c.reset(1, 99).unwrap();
        // Error paths allocate nothing either.
        assert!(c.advance(f64::NAN).is_err());
        assert!(c.advance(-1.0).is_err());
        assert!(c.interpolated_pose(0.5, &mut pose[..3]).is_err());
        assert!(c.snapshot(&mut snap[..10]).is_err());
        assert!(c.restore(&snap[..10]).is_err());
        assert!(c.prime(&bad, &hips, 1).is_err());
        assert!(c.prime(&rotations, &too_long, 1).is_err());
        assert!(c.restore(&snap[..snap.len() - 1]).is_err());
        assert!(c.interpolated_pose(f32::NAN, &mut pose).is_err());
        assert!(c.reset(99, 1).is_err());
        assert!(c.set_temperature(f32::NAN).is_err());
    });
    assert_eq!(n, 0, "the tick path allocated {n} times");
    assert!(c.ticks() > 0);
    // A model stating its own sampling scales (the bundled model's kind) ticks the same way.
    let scaled = Arc::new(
        model
            .with_sampling(dfn::model::Sampling {
                future: 0.8,
                current: 0.0,
            })
            .unwrap(),
    );
    let mut c = Character::new(scaled, &seeded(0, 7)).unwrap();
    let ((), n) = counted(|| {
        for _ in 0..2_000 {
            c.tick();
        }
        let _ = c.sampling();
    });
    assert_eq!(n, 0, "the tick path allocated {n} times");
}

#[test]
fn control_and_steering_allocate_nothing() {
    // A controllable model at the real DFN sizes, with style guidance (a second future-prior
    // evaluation per tick while a style is given).
    let model = Arc::new(
        fixture::dfn_sized_control_model()
            .with_style_guidance(1.0)
            .unwrap(),
    );
    let walk = Control {
        style: Some(1),
        velocity: Some([0.0, 1.0]),
        turn: Some(0.1),
    };
    let options = dfn::CharacterOptions {
        control: walk,
        ..seeded(1, 3)
    };
    let mut c = Character::new(model.clone(), &options).unwrap();
    let mut snap = vec![0u8; c.snapshot_len()];
    let j = model.joint_count();
    let rotations = vec![[0.0, 0.0, 0.0, 1.0]; 12 * j];
    let hips: Vec<[f32; 3]> = (0..12).map(|i| [0.0, 0.95, i as f32 * 0.04]).collect();
    let mut pose = vec![Transform::IDENTITY; j];
    let waypoints = [[2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [0.0, 0.0]];
    let ((), n) = counted(|| {
        let mut k = 0usize;
        for t in 0..3_000 {
            if t % 150 == 0 {
                let target = waypoints[(t / 150) % 4];
                c.set_steering(Steering::Toward { target, speed: 1.2 })
                    .unwrap();
            }
            if t % 400 == 200 {
                c.set_steering(Steering::Along {
                    direction: [-1.0, 0.5],
                    speed: 0.8,
                })
                .unwrap();
            }
            if t % 500 == 0 {
                c.set_style_by_name(if t % 1000 == 0 { "idle" } else { "walk" })
                    .unwrap();
            }
            if t % 700 == 0 {
                c.set_control(Control {
                    velocity: Some([0.3, 0.5]),
                    ..walk
                })
                .unwrap();
            }
            if t % 600 == 300 {
                // Command tracking off for a while, then on again.
                c.set_command_tracking(!c.is_command_tracking_on());
            }
            k += c.advance(0.02).unwrap() as usize;
            c.interpolated_pose(c.alpha(), &mut pose).unwrap();
            let _ = (c.control(), c.steering(), c.control_vector());
            if t % 997 == 0 {
                c.snapshot(&mut snap).unwrap();
                c.advance(0.1).unwrap();
                c.restore(&snap).unwrap();
            }
        }
        c.set_steering(Steering::Off).unwrap();
        c.tick();
        c.prime(&rotations, &hips, 4).unwrap();
        c.reset(0, 5).unwrap();
        c.set_control(Control::NONE).unwrap();
        c.tick();
        // Error paths.
        assert!(
            c.set_control(Control {
                style: Some(9),
                ..walk
            })
            .is_err()
        );
        assert!(
            c.set_control(Control {
                velocity: Some([f32::NAN, 0.0]),
                ..walk
            })
            .is_err()
        );
        assert!(
            c.set_control(Control {
                turn: Some(f32::INFINITY),
                ..walk
            })
            .is_err()
        );
        assert!(c.set_style_by_name("jump").is_err());
        assert!(
            c.set_steering(Steering::Along {
                direction: [0.0, 0.0],
                speed: 1.0
            })
            .is_err()
        );
        assert!(
            c.set_steering(Steering::Toward {
                target: [f32::NAN, 0.0],
                speed: 1.0
            })
            .is_err()
        );
        assert!(
            c.set_steering(Steering::Toward {
                target: [0.0, 0.0],
                speed: -1.0
            })
            .is_err()
        );
        assert!(k > 1_000);
    });
    assert_eq!(n, 0, "control and steering allocated {n} times");
    assert_eq!(c.fault_ticks(), 0);
    // A model without control refuses commands without allocating.
    let mut plain = Character::new(Arc::new(fixture::dfn_sized_model()), &seeded(0, 1)).unwrap();
    let ((), n) = counted(|| {
        assert!(plain.set_control(walk).is_err());
        assert!(plain.set_style_by_name("walk").is_err());
        assert!(
            plain
                .set_steering(Steering::Toward {
                    target: [1.0, 0.0],
                    speed: 1.0
                })
                .is_err()
        );
        plain.set_control(Control::NONE).unwrap();
        plain.set_steering(Steering::Off).unwrap();
        plain.tick();
    });
    assert_eq!(n, 0, "a model without control allocated {n} times");
}

#[test]
fn crowd_ticks_allocate_nothing() {
    let model = Arc::new(fixture::dfn_sized_control_model());
    let mut chars: Vec<Character> = (0..6)
        .map(|i| Character::new(model.clone(), &seeded(i % 2, i as u64)).unwrap())
        .collect();
    chars[1].set_style_by_name("walk").unwrap();
    chars[2]
        .set_steering(Steering::Toward {
            target: [2.0, 1.0],
            speed: 1.0,
        })
        .unwrap();
    let mut crowd = dfn::Crowd::new(model.clone(), 6).unwrap();
    let mut small = dfn::Crowd::new(model.clone(), 1).unwrap();
    let ((), n) = counted(|| {
        let mut dt = 0.004;
        for _ in 0..500 {
            crowd.tick(&mut chars).unwrap();
            dt = if dt > 0.05 { 0.003 } else { dt * 1.37 };
            crowd.advance(&mut chars, dt).unwrap();
            crowd.tick(&mut chars[2..5]).unwrap();
            let budget = dfn::Budget {
                ticks: 3,
                rest_ticks: 1,
                max_lag_ticks: 2,
            };
            let p = [dt as f32, 1.0, -2.0, f32::NAN, 0.0, 3.0];
            crowd.advance_within(&mut chars, &p, dt, &budget).unwrap();
            let mut left = 2u32;
            let mut count = || {
                left = left.saturating_sub(1);
                left
            };
            crowd
                .advance_until(&mut chars, &p, dt, &budget, &mut count)
                .unwrap();
        }
        // Error paths allocate nothing either.
        assert!(crowd.advance(&mut chars, f64::NAN).is_err());
        assert!(small.tick(&mut chars).is_err());
        let b = dfn::Budget::from_seconds(1e-3, 1e-4);
        assert!(crowd.advance_within(&mut chars, &[0.0], 0.1, &b).is_err());
    });
    assert_eq!(n, 0, "the crowd tick path allocated {n} times");
}

#[test]
fn reduced_precision_ticks_allocate_nothing() {
    let bytes = fixture::control_model_bytes(
        fixture::dfn_default_dims(),
        &fixture::Hidden::dfn_default(),
        1,
    );
    let f = dfn::model::ModelFile::from_bytes(&bytes).unwrap();
    for dtype in [dfn::model::Dtype::Bf16, dfn::model::Dtype::I8] {
        let reduced = f.to_bytes_with_weights(&f.manifest, dtype).unwrap();
        let model = Arc::new(dfn::Model::from_bytes(&reduced).unwrap());
        let mut chars: Vec<Character> = (0..4)
            .map(|i| Character::new(model.clone(), &seeded(i % 2, i as u64)).unwrap())
            .collect();
        let mut crowd = dfn::Crowd::new(model.clone(), 4).unwrap();
        let ((), n) = counted(|| {
            for _ in 0..200 {
                chars[0].tick();
                crowd.tick(&mut chars).unwrap();
            }
        });
        assert_eq!(n, 0, "the {} tick path allocated {n} times", dtype.name());
    }
}

#[test]
fn a_character_holds_at_most_16_kb() {
    // The bundled model's real sizes (docs/performance.md, "Memory per character"): the
    // `Character` struct and everything it allocates.
    let model = common::bundled(dfn::model::Dtype::F32);
    let (c, _, heap) = common::counted_bytes(|| Character::new(model.clone(), &seeded(0, 1)));
    let bytes = std::mem::size_of::<Character>() + heap;
    assert!(bytes <= 16_000, "a character holds {bytes} B");
    drop(c);
}

#[test]
fn placement_and_far_ticks_allocate_nothing() {
    let model = Arc::new(fixture::dfn_sized_model());
    let mut c = Character::new(model.clone(), &seeded(0, 3)).unwrap();
    let mut out = vec![[0.0f32; 3]; model.joint_count()];
    let ((), n) = counted(|| {
        c.set_position(10_000.0, -10_000.0).unwrap();
        assert!(c.set_position(f64::NAN, 0.0).is_err());
        assert!(c.set_position(1e12, 0.0).is_err());
        for i in 0..600 {
            c.tick();
            // Far out of its frame every tick, so that every tick moves the frame.
            c.set_position(10_000.0 + 300.0 * (i % 2) as f64, 0.0)
                .unwrap();
            c.world_positions_from(c.root_position(), &mut out).unwrap();
            assert!(c.world_positions_from([f64::NAN; 3], &mut out).is_err());
            assert!(c.world_positions_from([0.0; 3], &mut out[1..]).is_err());
        }
    });
    assert_eq!(n, 0, "placement allocated {n} times");
}

#[test]
fn faulting_ticks_allocate_nothing() {
    // A model whose root steps explode, and a GRU state broken by the test hook: every tick
    // faults and recovers (docs/reliability.md, "Self-healing streams").
    let model = Arc::new(dfn::Model::from_bytes(&fixture::exploding_root_model_bytes()).unwrap());
    let mut c = Character::new(model.clone(), &seeded(0, 3)).unwrap();
    let sound = Arc::new(fixture::dfn_sized_model());
    let mut d = Character::new(sound.clone(), &seeded(0, 3)).unwrap();
    let mut crowd = dfn::Crowd::new(model.clone(), 2).unwrap();
    let mut chars = vec![c.clone(), c.clone()];
    let ((), n) = counted(|| {
        for _ in 0..300 {
            c.tick();
            d.corrupt_state_for_tests();
            d.tick();
            chars[1].corrupt_state_for_tests();
            crowd.tick(&mut chars).unwrap();
        }
    });
    assert_eq!(n, 0, "faulting ticks allocated {n} times");
    assert_eq!(c.fault_ticks(), c.ticks());
    assert!(d.fault_ticks() >= 300);
    assert!(chars.iter().all(|c| c.fault_ticks() >= 300));
}

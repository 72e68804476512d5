//! Crowds: characters ticked together by a `Crowd` are bit-identical to the same characters
//! ticked alone, whatever their options, controls and clocks; chunks of a crowd ticked on
//! several threads (one `Crowd` each) give the same bits; bad calls change nothing.

use dfn::{Character, CharacterOptions, Control, Crowd, Error, Steering, fixture};
use std::sync::Arc;

mod common;
use common::{bits, seeded};

/// Characters of a controllable DFN-sized model (style guidance on) with every kind of
/// option: seed states, RNG seeds, temperatures, foot lock on and off, a style, a velocity
/// and turn command, steering toward a point and along a direction.
fn characters(model: &Arc<dfn::Model>, n: usize) -> Vec<Character> {
    (0..n)
        .map(|i| {
            let options = CharacterOptions {
                temperature: [1.0, 0.7, 1.3][i % 3],
                foot_lock: i % 4 != 1,
                ..seeded(i % 2, 1000 + i as u64)
            };
            let mut c = Character::new(model.clone(), &options).unwrap();
            match i % 5 {
                0 => {}
                1 => c.set_style_by_name("walk").unwrap(),
                2 => c
                    .set_control(Control {
                        style: Some(0),
                        velocity: Some([0.1, 0.05]),
                        turn: Some(0.3),
                    })
                    .unwrap(),
                3 => c
                    .set_steering(Steering::Toward {
                        target: [3.0, -2.0],
                        speed: 1.2,
                    })
                    .unwrap(),
                _ => c
                    .set_steering(Steering::Along {
                        direction: [1.0, 1.0],
                        speed: 0.8,
                    })
                    .unwrap(),
            }
            c
        })
        .collect()
}

fn model() -> Arc<dfn::Model> {
    Arc::new(
        fixture::dfn_sized_control_model()
            .with_style_guidance(1.0)
            .unwrap(),
    )
}

#[test]
fn a_crowd_tick_equals_each_character_ticked_alone() {
    let m = model();
    let mut crowd_chars = characters(&m, 13);
    let mut alone = crowd_chars.clone();
    let mut crowd = Crowd::new(m.clone(), 16).unwrap();
    for t in 0..200 {
        crowd.tick(&mut crowd_chars).unwrap();
        for (i, (a, b)) in alone.iter_mut().zip(&crowd_chars).enumerate() {
            a.tick();
            assert_eq!(bits(a), bits(b), "tick {t}, character {i}");
        }
        if t == 100 {
            // A command change mid-stream, effective from the next tick, on both copies.
            for c in [&mut crowd_chars[2], &mut alone[2]] {
                c.set_style_by_name("idle").unwrap();
            }
        }
    }
    for (a, b) in alone.iter().zip(&crowd_chars) {
        assert_eq!(a.gru_state(), b.gru_state());
        assert_eq!(a.latent_z(), b.latent_z());
        assert_eq!(a.ticks(), b.ticks());
    }
    // A subset, and a crowd of one.
    crowd.tick(&mut crowd_chars[3..7]).unwrap();
    for a in &mut alone[3..7] {
        a.tick();
    }
    // A slice of references (characters that live elsewhere).
    let (left, right) = crowd_chars.split_at_mut(6);
    let mut refs = [&mut left[1], &mut right[2]];
    crowd.tick(&mut refs).unwrap();
    alone[1].tick();
    alone[8].tick();
    let mut one = Crowd::new(m, 1).unwrap();
    one.tick(&mut crowd_chars[..1]).unwrap();
    alone[0].tick();
    for (i, (a, b)) in alone.iter().zip(&crowd_chars).enumerate() {
        assert_eq!(bits(a), bits(b), "character {i} after the subset ticks");
    }
}

#[test]
fn a_crowd_advance_equals_each_character_advanced_alone() {
    let m = model();
    let mut crowd_chars = characters(&m, 9);
    // Different clocks: some characters are part-way into a tick, one has a low tick cap.
    for (i, c) in crowd_chars.iter_mut().enumerate() {
        c.advance(i as f64 * 0.004).unwrap();
    }
    crowd_chars[4].set_max_ticks_per_advance(1).unwrap();
    let mut alone = crowd_chars.clone();
    let mut crowd = Crowd::new(m, 9).unwrap();
    let mut dt = 0.003;
    for step in 0..400 {
        dt = if dt > 0.09 { 0.002 } else { dt * 1.29 };
        let ran = crowd.advance(&mut crowd_chars, dt).unwrap();
        let mut want = 0u64;
        for (i, (a, b)) in alone.iter_mut().zip(&crowd_chars).enumerate() {
            want += a.advance(dt).unwrap() as u64;
            assert_eq!(bits(a), bits(b), "step {step}, character {i}");
            assert_eq!(
                a.alpha().to_bits(),
                b.alpha().to_bits(),
                "step {step}: clock"
            );
        }
        assert_eq!(ran, want, "step {step}");
    }
}

#[test]
fn chunks_on_threads_equal_one_thread() {
    let m = model();
    let mut single = characters(&m, 16);
    let mut threaded = single.clone();
    let mut crowd = Crowd::new(m.clone(), 16).unwrap();
    for _ in 0..60 {
        crowd.tick(&mut single).unwrap();
    }
    std::thread::scope(|s| {
        for chunk in threaded.chunks_mut(5) {
            let m = m.clone();
            s.spawn(move || {
                let mut crowd = Crowd::new(m, 5).unwrap();
                for _ in 0..60 {
                    crowd.tick(chunk).unwrap();
                }
            });
        }
    });
    for (i, (a, b)) in single.iter().zip(&threaded).enumerate() {
        assert_eq!(bits(a), bits(b), "character {i}");
    }
}

#[test]
fn bad_calls_are_refused_and_change_nothing() {
    let m = model();
    let mut chars = characters(&m, 4);
    let state = |cs: &[Character]| -> Vec<(Vec<u32>, u32)> {
        cs.iter().map(|c| (bits(c), c.alpha().to_bits())).collect()
    };
    let before = state(&chars);
    let mut small = Crowd::new(m.clone(), 3).unwrap();
    assert!(matches!(
        small.tick(&mut chars),
        Err(Error::BufferTooSmall { needed: 4, got: 3 })
    ));
    assert!(small.advance(&mut chars[..2], f64::NAN).is_err());
    assert!(small.advance(&mut chars[..2], -1.0).is_err());
    // Another Arc of an equal model is another model.
    let other = model();
    let mut crowd = Crowd::new(other, 8).unwrap();
    assert!(matches!(
        crowd.tick(&mut chars),
        Err(Error::InvalidArgument(_))
    ));
    assert!(crowd.advance(&mut chars, 0.1).is_err());
    assert_eq!(before, state(&chars));
    assert!(Crowd::new(m.clone(), 0).is_err());
    assert!(Crowd::new(m, dfn::MAX_CROWD + 1).is_err());
    // An empty slice is fine.
    assert!(small.tick::<Character>(&mut []).is_ok());
}

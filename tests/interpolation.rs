//! Render-time interpolation: `alpha()` stays in `[0, 1)`, and `interpolated_pose` clamps its
//! alpha to `[0, 1]`, giving the previous and the current tick's pose bit for bit at and
//! beyond the ends.

use dfn::{Character, Error, Transform, fixture};
use std::sync::Arc;

fn character() -> Character {
    let options = dfn::CharacterOptions {
        rng_seed: 8,
        ..Default::default()
    };
    Character::new(Arc::new(fixture::dfn_sized_model()), &options).unwrap()
}

fn bits(pose: &[Transform]) -> Vec<u32> {
    pose.iter()
        .flat_map(|t| t.rotation.iter().chain(&t.translation))
        .map(|x| x.to_bits())
        .collect()
}

#[test]
fn alpha_is_below_one_when_the_fraction_rounds_to_one() {
    let mut c = character();
    let tick = c.tick_seconds();
    // Just short of a tick: no tick runs, and the fraction rounds to 1 in f32.
    assert_eq!(c.advance(tick - 1e-10).unwrap(), 0);
    assert!(
        (((tick - 1e-10) / tick) as f32) == 1.0,
        "the case under test"
    );
    let a = c.alpha();
    assert!(a < 1.0, "{a}");
    assert_eq!(a, 1.0 - f32::EPSILON / 2.0, "the largest f32 below 1");
    // The longest possible frame: the tick cap runs, the remainder is a fraction of a tick.
    let mut c = character();
    assert_eq!(
        c.advance(f64::MAX).unwrap(),
        dfn::DEFAULT_MAX_TICKS_PER_ADVANCE
    );
    let a = c.alpha();
    assert!((0.0..1.0).contains(&a), "{a}");
    // And over many awkward frames.
    let mut dt = 0.001;
    for _ in 0..5000 {
        dt = if dt > 0.09 { 0.0007 } else { dt * 1.13 };
        c.advance(dt).unwrap();
        let a = c.alpha();
        assert!((0.0..1.0).contains(&a), "{a}");
    }
}

#[test]
fn the_ends_of_interpolation_are_the_poses_bit_for_bit() {
    let mut c = character();
    let mut out = vec![Transform::IDENTITY; c.model().joint_count()];
    for _ in 0..25 {
        let before = c.root_transform();
        c.tick();
        for alpha in [0.0, -0.0, -1.0, -1e30, f32::MIN] {
            let root = c.interpolated_pose(alpha, &mut out).unwrap();
            assert_eq!(bits(&out), bits(c.previous_pose()), "alpha {alpha}");
            assert_eq!(bits(&[root]), bits(&[before]), "alpha {alpha}");
        }
        for alpha in [1.0, 1.0001, 7.0, f32::MAX] {
            let root = c.interpolated_pose(alpha, &mut out).unwrap();
            assert_eq!(bits(&out), bits(c.pose()), "alpha {alpha}");
            assert_eq!(bits(&[root]), bits(&[c.root_transform()]), "alpha {alpha}");
        }
        // In between: a blend of the two (different from both for a moving character).
        c.interpolated_pose(0.5, &mut out).unwrap();
        assert_ne!(bits(&out), bits(c.pose()));
        assert_ne!(bits(&out), bits(c.previous_pose()));
    }
    for alpha in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        out.fill(Transform::IDENTITY);
        assert_eq!(
            c.interpolated_pose(alpha, &mut out).unwrap_err(),
            Error::InvalidArgument("alpha must be finite")
        );
        assert!(
            out.iter().all(|t| *t == Transform::IDENTITY),
            "nothing written"
        );
    }
}

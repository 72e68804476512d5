//! Far from the world origin (docs/reliability.md): a character keeps its precision at any
//! distance. It computes in its own frame, which follows it (`stream::placement`); the world
//! positions it hands out are rounded once, and `world_positions_from` is as precise anywhere.

use dfn::model::Dtype;
use dfn::{Character, Control, Error, MAX_WORLD_DISTANCE, Model, Steering};
use std::sync::Arc;

mod common;
use common::{bundled, seeded};

fn state(c: &Character) -> Vec<u8> {
    let mut b = vec![0u8; c.snapshot_len()];
    c.snapshot(&mut b).unwrap();
    b
}

fn from(c: &Character, origin: [f64; 3]) -> Vec<[f32; 3]> {
    let mut out = vec![[0.0f32; 3]; c.world_positions().len()];
    c.world_positions_from(origin, &mut out).unwrap();
    out
}

fn walking(model: &Arc<Model>) -> Character {
    let mut c = Character::new(model.clone(), &seeded(0, 11)).unwrap();
    c.set_control(Control {
        style: model.style_index("walk"),
        velocity: Some([0.0, 1.4]),
        turn: Some(0.3),
    })
    .unwrap();
    c
}

#[test]
fn a_character_placed_far_away_moves_exactly_as_at_the_origin() {
    let model = bundled(Dtype::F32);
    let mut here = walking(&model);
    let mut there = walking(&model);
    let (x, z) = (10_000.0, -12_345.678);
    there.set_position(x, z).unwrap();
    assert_eq!(there.root_position(), [x, 0.0, z]);
    let (a0, b0) = (here.root_position(), there.root_position());
    let d = [b0[0] - a0[0], 0.0, b0[2] - a0[2]];
    for t in 0..900 {
        here.tick();
        there.tick();
        let (a, b) = (here.root_position(), there.root_position());
        assert_eq!([b[0] - a[0], b[2] - a[2]], [d[0], d[2]], "tick {t}");
        // The same joint positions, bit for bit, seen from points at the same place relative
        // to each character.
        assert_eq!(
            from(&there, [a[0] + d[0], 0.0, a[2] + d[2]]),
            from(&here, [a[0], 0.0, a[2]]),
            "tick {t}"
        );
        assert_eq!(there.pose(), here.pose(), "tick {t}");
        // The rounded world positions: within half an f32 step of 12 km (0.49 mm).
        let exact = from(&there, [0.0; 3]);
        for (p, q) in there.world_positions().iter().zip(&exact) {
            for k in 0..3 {
                assert!((p[k] - q[k]).abs() <= 0.00049, "tick {t}: {p:?} {q:?}");
            }
        }
    }
}

/// The largest difference (m) between a bone's length in `p` and in the model's skeleton.
fn bone_error(model: &Model, p: &[[f32; 3]]) -> f32 {
    let s = model.skeleton();
    (1..p.len())
        .map(|j| {
            let q = s.parents[j] as usize;
            let len = |v: [f32; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            let d = [p[j][0] - p[q][0], p[j][1] - p[q][1], p[j][2] - p[q][2]];
            (len(d) - len(s.offsets[j])).abs()
        })
        .fold(0.0, f32::max)
}

/// The x and z of the next tick's root in the character's own frame: the first root of the
/// snapshot (`src/stream/snapshot.rs` documents the layout: 72 bytes before it).
fn own_frame_root(c: &Character) -> [f32; 2] {
    let b = state(c);
    let f = |at: usize| f32::from_le_bytes(b[at..at + 4].try_into().unwrap());
    [f(72), f(80)]
}

#[test]
fn a_character_that_runs_10_km_keeps_its_precision() {
    let model = bundled(Dtype::F32);
    let mut c = Character::new(model.clone(), &seeded(0, 5)).unwrap();
    c.set_control(Control {
        style: model.style_index("run"),
        ..Control::NONE
    })
    .unwrap();
    c.set_steering(Steering::Along {
        direction: [1.0, 0.0],
        speed: 4.0,
    })
    .unwrap();
    let dt = c.tick_seconds();
    let (mut bones_near, mut bones_far) = (0.0f32, 0.0f32);
    let (mut far_ticks, mut own_max) = (0, 0.0f32);
    let mut last = (c.root_position(), from(&c, [0.0; 3]));
    let mut mid = vec![dfn::Transform::IDENTITY; model.joint_count()];
    for t in 0..200_000 {
        c.tick();
        let r = c.root_position();
        let world = from(&c, [0.0; 3]);
        // No jump where the frame moves: the root within 20 m/s, the joints within 40 m/s.
        let step =
            |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        assert!(step(r, last.0) <= 20.0 * dt, "tick {t}: root jumped");
        for (p, q) in world.iter().zip(&last.1) {
            let (p, q) = (p.map(|v| v as f64), q.map(|v| v as f64));
            assert!(step(p, q) <= 40.0 * dt + 1e-3, "tick {t}: a joint jumped");
        }
        // The interpolated root lies between the two ticks'.
        let m = c.interpolated_pose(0.5, &mut mid).unwrap().translation;
        let m = m.map(|v| v as f64);
        assert!(
            step(m, r) <= step(r, last.0) + 1e-3,
            "tick {t}: interpolated root"
        );
        let [x, z] = own_frame_root(&c);
        own_max = own_max.max(x.abs()).max(z.abs());
        let e = bone_error(&model, &from(&c, r));
        if r[0] > 10_000.0 {
            bones_far = bones_far.max(e);
            far_ticks += 1;
            if far_ticks == 3_000 {
                break;
            }
        } else if r[0] < 100.0 {
            bones_near = bones_near.max(e);
        }
        assert!(world.iter().flatten().all(|v| v.is_finite()), "tick {t}");
        last = (r, world);
    }
    assert_eq!(
        far_ticks,
        3_000,
        "did not get 10 km out: {:?}",
        c.root_position()
    );
    assert_eq!(c.fault_ticks(), 0);
    // The character computes within 300 m of its frame's origin all the way...
    assert!(own_max <= 300.0, "{own_max} m from its frame's origin");
    // ...so its bones keep their lengths as well 10 km out as within 100 m of the start (in
    // f32 coordinates 10 km out, the spacing alone is a millimetre).
    assert!(
        bones_far <= bones_near.max(1e-5) * 1.5,
        "bone length error {bones_far} m far out, {bones_near} m near"
    );
    // The rounded world positions 10 km out: bones within a millimetre and a half.
    assert!(bone_error(&model, c.world_positions()) < 1.5e-3);
}

#[test]
fn bad_positions_and_origins_are_refused_without_a_change() {
    let model = bundled(Dtype::F32);
    let mut c = walking(&model);
    c.tick();
    let before = state(&c);
    for (x, z) in [
        (f64::NAN, 0.0),
        (0.0, f64::INFINITY),
        (MAX_WORLD_DISTANCE * 1.5, 0.0),
        (0.0, -MAX_WORLD_DISTANCE * 2.0),
    ] {
        let e = c.set_position(x, z).unwrap_err();
        assert!(
            matches!(e, Error::NonFinite { .. } | Error::InvalidArgument(_)),
            "{e}"
        );
        assert_eq!(state(&c), before);
    }
    c.set_position(MAX_WORLD_DISTANCE, -MAX_WORLD_DISTANCE)
        .unwrap();
    assert!(c.world_positions().iter().flatten().all(|v| v.is_finite()));
    let mut out = vec![[0.0f32; 3]; c.world_positions().len()];
    assert!(matches!(
        c.world_positions_from([0.0, f64::NAN, 0.0], &mut out),
        Err(Error::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        c.world_positions_from([0.0; 3], &mut out[1..]),
        Err(Error::BufferTooSmall { .. })
    ));
}

#[test]
fn the_frame_is_in_the_snapshot_and_a_reset_returns_to_the_origin() {
    let model = bundled(Dtype::F32);
    let mut a = walking(&model);
    a.set_position(5_000.25, 7_000.5).unwrap();
    for _ in 0..60 {
        a.tick();
    }
    let mut b = walking(&model);
    b.restore(&state(&a)).unwrap();
    assert_eq!(b.root_position(), a.root_position());
    for _ in 0..60 {
        a.tick();
        b.tick();
        assert_eq!(b.world_positions(), a.world_positions());
        assert_eq!(b.root_position(), a.root_position());
    }
    // A snapshot with a frame beyond the world is refused.
    let mut bytes = state(&a);
    let n = bytes.len();
    bytes[n - 24..n - 16].copy_from_slice(&(2.0 * MAX_WORLD_DISTANCE).to_le_bytes());
    let c = dfn::model::checksum(&bytes[..n - 8]);
    bytes[n - 8..].copy_from_slice(&c.to_le_bytes());
    assert!(matches!(b.restore(&bytes), Err(Error::Snapshot(_))));
    a.reset(0, 11).unwrap();
    let r = a.root_position();
    assert!(r[0].abs() < 1.0 && r[2].abs() < 1.0, "{r:?}");
}

#[test]
fn a_steering_target_stays_where_it_is_in_the_world() {
    let model = bundled(Dtype::F32);
    let mut c = walking(&model);
    c.set_position(20_000.0, 20_000.0).unwrap();
    c.set_steering(Steering::Toward {
        target: [20_010.0, 20_000.0],
        speed: 1.3,
    })
    .unwrap();
    for _ in 0..900 {
        c.tick();
    }
    let r = c.root_position();
    let d = ((r[0] - 20_010.0).powi(2) + (r[2] - 20_000.0).powi(2)).sqrt();
    assert!(d < 1.0, "{d} m from the target after 30 s: {r:?}");
}

//! Runtime control (`docs/control.md`): `Control` and `Steering` per character. A model without
//! control refuses commands and streams as before; bad commands are refused without changing
//! anything; control changes the stream deterministically; steering encodes the facing-frame
//! command the trainer's data has; command tracking corrects the commands by the achieved root
//! motion; control, steering and tracking are part of the snapshot.

use dfn::generator::control::{clamp_turn, clamped, encode, range_scales, write};
use dfn::skeleton::RootMotion;
use dfn::{Character, CharacterOptions, Control, Error, Start, Steering, fixture};
use glam::{Quat, Vec3};
use std::sync::Arc;

mod common;
use common::{bits, seeded};

/// The complete state of a character: its snapshot bytes.
fn state(c: &Character) -> Vec<u8> {
    let mut b = vec![0u8; c.snapshot_len()];
    c.snapshot(&mut b).unwrap();
    b
}

fn controllable() -> Arc<dfn::Model> {
    Arc::new(fixture::tiny_control_model())
}

const WALK: Control = Control {
    style: Some(1),
    velocity: Some([0.0, 1.2]),
    turn: Some(0.2),
};

#[test]
fn the_fixture_has_two_styles() {
    let m = controllable();
    assert_eq!(m.style_count(), 2);
    assert_eq!(m.style_index("walk"), Some(1));
    assert_eq!(m.style_name(0), Some("idle"));
    assert_eq!(m.style_name(2), None);
    assert_eq!(m.style_index("run"), None);
    let plain = fixture::tiny_model();
    assert_eq!(plain.style_count(), 0);
    assert!(plain.control().is_none());
    assert_eq!(plain.style_index("walk"), None);
}

#[test]
fn a_model_without_control_refuses_commands_and_streams_as_before() {
    let m = Arc::new(fixture::tiny_model());
    let mut c = Character::new(m.clone(), &seeded(1, 5)).unwrap();
    let mut untouched = Character::new(m.clone(), &seeded(1, 5)).unwrap();
    let before = state(&c);
    let commands = [
        WALK,
        Control {
            style: Some(0),
            ..Control::NONE
        },
        Control {
            velocity: Some([1.0, 0.0]),
            ..Control::NONE
        },
        Control {
            turn: Some(0.0),
            ..Control::NONE
        },
    ];
    for k in commands {
        let e = c.set_control(k).unwrap_err();
        assert!(
            matches!(e, Error::InvalidArgument(s) if s.contains("takes no control")),
            "{e}"
        );
        let o = CharacterOptions {
            control: k,
            ..seeded(0, 1)
        };
        assert!(matches!(
            Character::new(m.clone(), &o),
            Err(Error::InvalidArgument(_))
        ));
    }
    for s in [
        Steering::Toward {
            target: [1.0, 1.0],
            speed: 1.0,
        },
        Steering::Along {
            direction: [1.0, 0.0],
            speed: 0.0,
        },
    ] {
        let e = c.set_steering(s).unwrap_err();
        assert!(
            matches!(e, Error::InvalidArgument(s) if s.contains("takes no control")),
            "{e}"
        );
    }
    assert!(matches!(
        c.set_style_by_name("walk"),
        Err(Error::InvalidArgument(_))
    ));
    // Asking for nothing is fine on any model.
    c.set_control(Control::NONE).unwrap();
    c.set_steering(Steering::Off).unwrap();
    assert_eq!(state(&c), before, "refused commands changed the character");
    assert_eq!((c.control(), c.steering()), (Control::NONE, Steering::Off));
    assert!(c.control_vector().is_empty());
    for t in 0..300 {
        c.tick();
        untouched.tick();
        assert_eq!(bits(&c), bits(&untouched), "tick {t}");
    }
}

#[test]
fn bad_commands_are_refused_and_change_nothing() {
    let m = controllable();
    // Command tracking off: the clamping of the commands is checked on the plain vector.
    let o = CharacterOptions {
        command_tracking: false,
        ..seeded(0, 3)
    };
    let mut c = Character::new(m, &o).unwrap();
    c.set_control(WALK).unwrap();
    let steer = Steering::Toward {
        target: [2.0, -1.0],
        speed: 1.0,
    };
    c.set_steering(steer).unwrap();
    c.advance(0.3).unwrap();
    let before = (state(&c), c.control_vector().to_vec());
    let bad_controls = [
        (
            Control {
                style: Some(2),
                ..WALK
            },
            "style",
        ),
        (
            Control {
                style: Some(usize::MAX),
                ..WALK
            },
            "style",
        ),
        (
            Control {
                velocity: Some([f32::NAN, 0.0]),
                ..WALK
            },
            "control velocity",
        ),
        (
            Control {
                velocity: Some([0.0, f32::INFINITY]),
                ..WALK
            },
            "control velocity",
        ),
        (
            Control {
                turn: Some(f32::NAN),
                ..WALK
            },
            "control turn",
        ),
        (
            Control {
                turn: Some(f32::NEG_INFINITY),
                ..WALK
            },
            "control turn",
        ),
    ];
    for (k, what) in bad_controls {
        let e = c.set_control(k).unwrap_err();
        assert!(e.to_string().contains(what), "{k:?}: {e}");
        if what == "style" {
            assert!(matches!(e, Error::InvalidArgument(_)), "{e}");
        } else {
            assert!(matches!(e, Error::NonFinite { .. }), "{e}");
        }
        let o = CharacterOptions {
            control: k,
            ..seeded(0, 1)
        };
        assert!(Character::new(c.model().clone(), &o).is_err());
    }
    assert_eq!(
        c.set_control(Control {
            velocity: Some([0.0, f32::NAN]),
            ..WALK
        }),
        Err(Error::NonFinite {
            what: "control velocity",
            index: 1
        })
    );
    for name in ["run", "", "Walk", "walk "] {
        let e = c.set_style_by_name(name).unwrap_err();
        assert!(
            matches!(e, Error::InvalidArgument(s) if s.contains("unknown style name")),
            "{name:?}: {e}"
        );
    }
    let bad_steering = [
        Steering::Along {
            direction: [0.0, 0.0],
            speed: 1.0,
        },
        Steering::Along {
            direction: [-0.0, 0.0],
            speed: 1.0,
        },
        Steering::Along {
            direction: [f32::NAN, 1.0],
            speed: 1.0,
        },
        Steering::Toward {
            target: [0.0, f32::INFINITY],
            speed: 1.0,
        },
        Steering::Toward {
            target: [0.0, 0.0],
            speed: -0.5,
        },
        Steering::Toward {
            target: [0.0, 0.0],
            speed: f32::NAN,
        },
        Steering::Along {
            direction: [1.0, 0.0],
            speed: Steering::MAX_SPEED + 0.1,
        },
        Steering::Along {
            direction: [1.0, 0.0],
            speed: f32::INFINITY,
        },
    ];
    for s in bad_steering {
        let e = c.set_steering(s).unwrap_err();
        assert!(e.to_string().contains("steering"), "{s:?}: {e}");
    }
    assert_eq!(
        (state(&c), c.control_vector().to_vec()),
        before,
        "refused commands changed the character"
    );
    assert_eq!((c.control(), c.steering()), (WALK, steer));
    // Edge values that are fine.
    c.set_steering(Steering::Along {
        direction: [1e-30, 0.0],
        speed: Steering::MAX_SPEED,
    })
    .unwrap();
    c.set_control(Control {
        velocity: Some([f32::MAX, -f32::MAX]),
        turn: Some(-1e30),
        ..WALK
    })
    .unwrap();
    c.set_steering(Steering::Off).unwrap();
    let v = c.control_vector();
    assert!(v.iter().all(|x| x.is_finite()), "{v:?}");
    // Clamped to walk's range: speed 1.8 m/s (velocity scale 2), turn -1.5 rad/s.
    assert!(
        ((v[3] * v[3] + v[4] * v[4]).sqrt() * 2.0 - 1.8).abs() < 1e-5,
        "{v:?}"
    );
    assert_eq!(v[6], -1.5);
    for _ in 0..20 {
        c.tick();
    }
    assert_eq!(c.fault_ticks(), 0);
}

#[test]
fn set_style_by_name_keeps_velocity_and_turn() {
    let m = controllable();
    let mut c = Character::new(m, &seeded(0, 3)).unwrap();
    c.set_control(Control {
        style: None,
        ..WALK
    })
    .unwrap();
    c.set_style_by_name("idle").unwrap();
    assert_eq!(
        c.control(),
        Control {
            style: Some(0),
            ..WALK
        }
    );
    c.set_style_by_name("walk").unwrap();
    assert_eq!(c.control(), WALK);
}

/// Ticks `c` through a script of commands: at tick `t`, `script(t)` may change the control or
/// steering. Returns the stream's bits per tick.
fn run(c: &mut Character, ticks: usize, script: &dyn Fn(usize, &mut Character)) -> Vec<Vec<u32>> {
    (0..ticks)
        .map(|t| {
            script(t, c);
            c.tick();
            bits(c)
        })
        .collect()
}

fn script_a(t: usize, c: &mut Character) {
    match t {
        50 => c.set_control(WALK).unwrap(),
        120 => c
            .set_steering(Steering::Toward {
                target: [3.0, 2.0],
                speed: 1.5,
            })
            .unwrap(),
        200 => c.set_style_by_name("idle").unwrap(),
        260 => c
            .set_steering(Steering::Along {
                direction: [-1.0, 0.5],
                speed: 0.8,
            })
            .unwrap(),
        330 => c.set_steering(Steering::Off).unwrap(),
        _ => {}
    }
}

#[test]
fn control_changes_the_stream_and_is_deterministic() {
    let m = controllable();
    let mut a = Character::new(m.clone(), &seeded(1, 42)).unwrap();
    let mut b = Character::new(m.clone(), &seeded(1, 42)).unwrap();
    let sa = run(&mut a, 400, &script_a);
    let sb = run(&mut b, 400, &script_a);
    assert_eq!(sa, sb, "same seed and commands: the same stream");
    // Without the commands the stream is the same up to the first one, then differs.
    let mut free = Character::new(m.clone(), &seeded(1, 42)).unwrap();
    let sf = run(&mut free, 400, &|_, _| {});
    assert_eq!(sa[..50], sf[..50]);
    let differs = (50..400).filter(|&t| sa[t] != sf[t]).count();
    assert!(differs > 340, "control changed only {differs} of 350 ticks");
    // Another velocity alone differs too.
    let mut other = Character::new(m.clone(), &seeded(1, 42)).unwrap();
    let so = run(&mut other, 200, &|t, c| {
        if t == 50 {
            c.set_control(Control {
                velocity: Some([0.5, -0.5]),
                ..WALK
            })
            .unwrap()
        }
    });
    assert_eq!(sa[..50], so[..50]);
    assert!((50..200).filter(|&t| sa[t] != so[t]).count() > 140);
    // Steering moves with the root: the encoded command changes from tick to tick.
    let mut s = Character::new(m, &seeded(1, 42)).unwrap();
    s.set_control(WALK).unwrap();
    s.set_steering(Steering::Toward {
        target: [3.0, 2.0],
        speed: 1.5,
    })
    .unwrap();
    let mut vectors = Vec::new();
    for _ in 0..30 {
        s.tick();
        vectors.push(s.control_vector().to_vec());
    }
    vectors.dedup();
    assert!(vectors.len() > 20, "{} distinct commands", vectors.len());
    assert!(sa.iter().flatten().all(|&x| f32::from_bits(x).is_finite()));
}

#[test]
fn options_control_is_set_before_the_first_tick() {
    let m = controllable();
    let o = CharacterOptions {
        control: WALK,
        ..seeded(1, 9)
    };
    let a = Character::new(m.clone(), &o).unwrap();
    let mut b = Character::new(m.clone(), &seeded(0, 0)).unwrap();
    b.set_control(WALK).unwrap();
    b.reset(1, 9).unwrap();
    assert_eq!(a.control(), WALK);
    assert_eq!(state(&a), state(&b));
    let c = Character::new(m, &seeded(1, 9)).unwrap();
    assert_ne!(
        bits(&a),
        bits(&c),
        "the first tick already ran with the control"
    );
}

/// The control vector the runtime should build for `steering` from `root`, computed here
/// independently with glam: velocity `R(-yaw) w`, turn = heading error / TURN_TIME (faded
/// within the arrival radius), then the model's clamping and layout.
fn expected(
    spec: &dfn::model::ControlSpec,
    style: Option<usize>,
    steering: Steering,
    root: RootMotion,
) -> Vec<f32> {
    let p = Vec3::new(root.position[0], 0.0, root.position[2]);
    let (d, speed, fade) = match steering {
        Steering::Toward { target, speed } => {
            let d = Vec3::new(target[0], 0.0, target[1]) - p;
            let k = (d.length() / Steering::ARRIVE_RADIUS).min(1.0);
            (d, speed * k, k)
        }
        Steering::Along { direction, speed } => {
            (Vec3::new(direction[0], 0.0, direction[1]), speed, 1.0)
        }
        Steering::Off => unreachable!(),
    };
    let world = d.normalize() * speed;
    let local = Quat::from_rotation_y(-root.yaw) * world;
    let heading = d.x.atan2(d.z);
    let err = dfn::skeleton::wrap_angle(heading - root.yaw);
    let turn = clamp_turn(spec, style, err / Steering::TURN_TIME * fade);
    let mut out = vec![0.0; spec.len()];
    encode(spec, style, Some([local.x, local.z]), Some(turn), &mut out);
    out
}

fn assert_close(a: &[f32], b: &[f32], what: &str) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() < 1e-4, "{what}: {a:?} vs {b:?}");
    }
}

#[test]
fn steering_encodes_the_facing_frame_command() {
    let m = controllable();
    let spec = m.control().unwrap().clone();
    // Command tracking off: the vector is the steering's command alone (tracking's
    // corrections are tested below).
    let o = CharacterOptions {
        command_tracking: false,
        ..seeded(1, 7)
    };
    let mut c = Character::new(m.clone(), &o).unwrap();
    c.set_control(WALK).unwrap();
    for steering in [
        Steering::Toward {
            target: [3.0, 4.0],
            speed: 1.0,
        },
        Steering::Toward {
            target: [-2.0, 0.5],
            speed: 3.0,
        },
        Steering::Along {
            direction: [0.0, -2.0],
            speed: 0.7,
        },
        Steering::Along {
            direction: [1.0, 1.0],
            speed: 0.0,
        },
    ] {
        c.set_steering(steering).unwrap();
        for t in 0..60 {
            let want = expected(&spec, WALK.style, steering, c.next_root());
            assert_close(c.control_vector(), &want, &format!("{steering:?} tick {t}"));
            c.tick();
        }
    }
    // The idle style has no locomotion: steering only turns it.
    c.set_style_by_name("idle").unwrap();
    let v = c.control_vector();
    assert_eq!(&v[..3], &[1.0, 0.0, 1.0]);
    assert_eq!(&v[3..6], &[0.0, 0.0, 0.0], "no velocity command");
    assert_eq!(v[7], 1.0, "a turn command");
    assert!((-0.5..=0.5).contains(&v[6]));
    // Off: the control as given.
    c.set_steering(Steering::Off).unwrap();
    c.set_control(WALK).unwrap();
    let mut want = vec![0.0; spec.len()];
    encode(&spec, WALK.style, WALK.velocity, WALK.turn, &mut want);
    assert_eq!(c.control_vector(), &want[..]);
    assert_eq!(
        c.control_vector(),
        &[0.0, 1.0, 1.0, 0.0, 0.6, 1.0, 0.2, 1.0]
    );
}

#[test]
fn steering_from_a_known_root() {
    // A still prefix with identity rotations: the root stands at the hips' ground point facing
    // +z, not moving.
    let m = controllable();
    let j = m.joint_count();
    let rot = vec![[0.0, 0.0, 0.0, 1.0]; 8 * j];
    let hips = vec![[1.0, 0.9, 2.0]; 8];
    let o = CharacterOptions {
        start: Start::Prefix {
            rotations: &rot,
            hips: &hips,
        },
        control: WALK,
        ..Default::default()
    };
    let mut c = Character::new(m, &o).unwrap();
    let r = c.next_root();
    assert!(
        (r.position[0] - 1.0).abs() < 1e-3 && (r.position[2] - 2.0).abs() < 1e-3,
        "{r:?}"
    );
    assert!(r.yaw.abs() < 1e-3, "{r:?}");
    // A target 10 m along world +x is to the character's left: facing-frame velocity
    // (+speed, 0), a left turn of pi/2 over TURN_TIME clamped to walk's 1.5 rad/s.
    c.set_steering(Steering::Toward {
        target: [11.0, 2.0],
        speed: 1.0,
    })
    .unwrap();
    assert_close(
        c.control_vector(),
        &[0.0, 1.0, 1.0, 0.5, 0.0, 1.0, 1.5, 1.0],
        "left",
    );
    // Straight ahead (+z) at 4 m/s: clamped to walk's 1.8 m/s, no turn.
    c.set_steering(Steering::Along {
        direction: [0.0, 3.0],
        speed: 4.0,
    })
    .unwrap();
    assert_close(
        c.control_vector(),
        &[0.0, 1.0, 1.0, 0.0, 0.9, 1.0, 0.0, 1.0],
        "ahead",
    );
    // Behind and to the right: backwards-right velocity, a right turn (clamped).
    c.set_steering(Steering::Along {
        direction: [-1.0, -1.0],
        speed: 1.0,
    })
    .unwrap();
    let h = std::f32::consts::FRAC_1_SQRT_2 / 2.0;
    assert_close(
        c.control_vector(),
        &[0.0, 1.0, 1.0, -h, -h, 1.0, -1.5, 1.0],
        "behind",
    );
}

#[test]
fn priming_does_not_depend_on_the_control() {
    let m = controllable();
    let j = m.joint_count();
    let rot = vec![[0.0, 0.0, 0.0, 1.0]; 20 * j];
    let hips: Vec<[f32; 3]> = (0..20).map(|i| [0.0, 0.9, 0.04 * i as f32]).collect();
    let start = Start::Prefix {
        rotations: &rot,
        hips: &hips,
    };
    let a = Character::new(
        m.clone(),
        &CharacterOptions {
            start,
            ..Default::default()
        },
    )
    .unwrap();
    let mut b = Character::new(
        m.clone(),
        &CharacterOptions {
            start,
            control: WALK,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(a.gru_state(), b.gru_state());
    assert_eq!(b.control(), WALK);
    // Priming again while steering: the same state, and the steering goes on from the new root.
    let steer = Steering::Toward {
        target: [5.0, 5.0],
        speed: 1.0,
    };
    b.set_steering(steer).unwrap();
    b.advance(1.0).unwrap();
    b.prime(&rot, &hips, 0).unwrap();
    assert_eq!(a.gru_state(), b.gru_state());
    let spec = m.control().unwrap();
    let want = expected(spec, WALK.style, steer, b.next_root());
    assert_close(b.control_vector(), &want, "after priming");
}

#[test]
fn snapshots_carry_control_and_steering() {
    let m = controllable();
    let mut a = Character::new(m.clone(), &seeded(0, 77)).unwrap();
    a.set_control(WALK).unwrap();
    a.set_steering(Steering::Toward {
        target: [-3.0, 1.0],
        speed: 1.1,
    })
    .unwrap();
    for _ in 0..40 {
        a.advance(0.021).unwrap();
    }
    let snap = state(&a);
    let (control, steering) = (a.control(), a.steering());
    let script = |t: usize, c: &mut Character| {
        if t == 100 {
            c.set_steering(Steering::Along {
                direction: [0.3, -1.0],
                speed: 0.9,
            })
            .unwrap();
        }
        if t == 150 {
            c.set_control(Control { turn: None, ..WALK }).unwrap();
        }
    };
    let first = run(&mut a, 200, &script);
    // Rewind the same character (after changing its commands), and restore into a fresh one.
    a.set_control(Control::NONE).unwrap();
    a.set_steering(Steering::Off).unwrap();
    a.restore(&snap).unwrap();
    assert_eq!((a.control(), a.steering()), (control, steering));
    let mut b = Character::new(m.clone(), &seeded(1, 1)).unwrap();
    b.restore(&snap).unwrap();
    assert_eq!((b.control(), b.steering()), (control, steering));
    assert_eq!(b.control_vector(), a.control_vector());
    assert_eq!(state(&b), snap);
    assert_eq!(run(&mut a, 200, &script), first);
    assert_eq!(run(&mut b, 200, &script), first);
}

/// `snap` with the control block's bytes `at..at + 4` replaced, checksum fixed.
fn patched(snap: &[u8], at: usize, v: [u8; 4]) -> Vec<u8> {
    let mut b = snap.to_vec();
    let n = b.len();
    // The control block (56 bytes) sits before the frame (16) and the checksum (8).
    let base = n - 8 - 16 - 56;
    b[base + at..base + at + 4].copy_from_slice(&v);
    let sum = dfn::model::checksum(&b[..n - 8]);
    b[n - 8..].copy_from_slice(&sum.to_le_bytes());
    b
}

#[test]
fn snapshots_with_bad_control_are_refused() {
    let m = controllable();
    let mut c = Character::new(m.clone(), &seeded(0, 5)).unwrap();
    c.set_control(WALK).unwrap();
    c.set_steering(Steering::Along {
        direction: [1.0, 0.0],
        speed: 1.0,
    })
    .unwrap();
    let snap = state(&c);
    assert_eq!(&snap[..8], b"DFNSNAP5");
    // The unpatched bytes restore (the patch helper is right).
    assert!(c.restore(&patched(&snap, 0, 1u32.to_le_bytes())).is_ok());
    assert_eq!(c.control().style, Some(1));
    let before = state(&c);
    let f = |x: f32| x.to_le_bytes();
    let u = |x: u32| x.to_le_bytes();
    for (at, v, why) in [
        (0, u(2), "style out of range"),
        (0, u(u32::MAX - 1), "style out of range"),
        (4, u(2), "velocity flag"),
        (8, f(f32::NAN), "velocity"),
        (16, u(7), "turn flag"),
        (20, f(f32::INFINITY), "turn"),
        (24, u(3), "steering kind"),
        (28, f(0.0), "zero direction"),
        (32, f(f32::NAN), "direction"),
        (36, f(-1.0), "speed"),
        (36, f(Steering::MAX_SPEED * 2.0), "speed"),
        (40, u(2), "tracking flag"),
        (44, f(f32::NAN), "velocity correction"),
        (48, f(1e6), "velocity correction out of range"),
        (52, f(-1e6), "turn correction out of range"),
    ] {
        let bad = patched(&snap, at, v);
        assert!(
            matches!(c.restore(&bad), Err(Error::Snapshot(_))),
            "{why} accepted"
        );
    }
    assert_eq!(state(&c), before, "refused snapshots changed the character");
    // Absent values must still be finite; a control on a model without control is refused.
    let mut p = Character::new(Arc::new(fixture::tiny_model()), &seeded(0, 5)).unwrap();
    let ps = state(&p);
    assert!(matches!(
        p.restore(&patched(&ps, 0, u(0))),
        Err(Error::Snapshot(s)) if s.contains("does not take")
    ));
    assert!(matches!(
        p.restore(&patched(&ps, 24, u(1))),
        Err(Error::Snapshot(s)) if s.contains("does not take")
    ));
    assert!(matches!(
        p.restore(&patched(&ps, 20, f(f32::NAN))),
        Err(Error::Snapshot(_))
    ));
    assert!(matches!(
        p.restore(&patched(&ps, 52, f(0.1))),
        Err(Error::Snapshot(s)) if s.contains("corrections")
    ));
    // The older layout is refused by its magic.
    let mut old = ps.clone();
    old[..8].copy_from_slice(b"DFNSNAP3");
    assert!(matches!(p.restore(&old), Err(Error::Snapshot(s)) if s.contains("magic")));
    p.restore(&ps).unwrap();
}

/// The root's facing-frame velocity and turn rate over one tick, computed here with glam.
fn achieved_motion(prev: RootMotion, cur: RootMotion, dt: f32) -> ([f32; 2], f32) {
    let d = Vec3::new(
        cur.position[0] - prev.position[0],
        0.0,
        cur.position[2] - prev.position[2],
    );
    let local = Quat::from_rotation_y(-prev.yaw) * d / dt;
    let w = dfn::skeleton::wrap_angle(cur.yaw - prev.yaw) / dt;
    ([local.x, local.z], w)
}

#[test]
fn command_tracking_integrates_the_error_of_the_achieved_motion() {
    let m = controllable();
    let spec = m.control().unwrap().clone();
    let mut c = Character::new(m.clone(), &seeded(1, 3)).unwrap();
    assert!(c.is_command_tracking_on(), "on by default");
    c.set_control(WALK).unwrap();
    let dt = c.tick_seconds() as f32;
    let (v, w) = clamped(&spec, WALK.style, WALK.velocity, WALK.turn);
    let (v, w) = (v.unwrap(), w.unwrap());
    let s = range_scales(&spec, WALK.style);
    let (lv, lw) = (dfn::TRACKING_LIMIT[0] * s[0], dfn::TRACKING_LIMIT[1] * s[1]);
    // The corrections, integrated independently from the roots the character reports.
    let (mut cv, mut cw) = ([0.0f32; 2], 0.0f32);
    let mut prev = c.current_root();
    let mut moved = 0;
    for t in 0..200 {
        c.tick();
        let cur = c.current_root();
        let (a, aw) = achieved_motion(prev, cur, dt);
        let k = dfn::TRACKING_GAIN * dt;
        for i in 0..2 {
            cv[i] = (cv[i] + k * (v[i] - a[i])).clamp(-lv, lv);
        }
        cw = (cw + k * (w - aw)).clamp(-lw, lw);
        prev = cur;
        let mut want = vec![0.0; spec.len()];
        write(
            &spec,
            WALK.style,
            Some([v[0] + cv[0], v[1] + cv[1]]),
            Some(w + cw),
            &mut want,
        );
        assert_close(c.control_vector(), &want, &format!("tick {t}"));
        moved += (cv != [0.0; 2]) as usize;
    }
    assert!(moved > 150, "the corrections move: {moved}");
    // A snapshot carries the corrections: the restored copy continues bit for bit.
    let snap = state(&c);
    let mut d = Character::new(m.clone(), &seeded(0, 0)).unwrap();
    d.restore(&snap).unwrap();
    assert_eq!(d.control_vector(), c.control_vector());
    for _ in 0..50 {
        c.tick();
        d.tick();
        assert_eq!(bits(&c), bits(&d));
    }
    // Off: the corrections are cleared and the command reaches the model as given.
    c.set_command_tracking(false);
    assert!(!c.is_command_tracking_on());
    let mut plain = vec![0.0; spec.len()];
    encode(&spec, WALK.style, WALK.velocity, WALK.turn, &mut plain);
    assert_eq!(c.control_vector(), &plain[..]);
    c.tick();
    assert_eq!(c.control_vector(), &plain[..]);
    // A new style starts from no correction.
    c.set_command_tracking(true);
    for _ in 0..10 {
        c.tick();
    }
    assert_ne!(c.control_vector(), &plain[..]);
    c.set_style_by_name("idle").unwrap();
    let mut idle = vec![0.0; spec.len()];
    encode(&spec, Some(0), WALK.velocity, WALK.turn, &mut idle);
    assert_eq!(c.control_vector(), &idle[..]);
}

#[test]
fn tracking_off_in_the_options_streams_the_plain_commands() {
    let m = controllable();
    let o = CharacterOptions {
        control: WALK,
        command_tracking: false,
        ..seeded(1, 5)
    };
    let mut a = Character::new(m.clone(), &o).unwrap();
    let mut b = Character::new(
        m,
        &CharacterOptions {
            control: WALK,
            ..seeded(1, 5)
        },
    )
    .unwrap();
    assert!(!a.is_command_tracking_on());
    let first = a.control_vector().to_vec();
    let mut differ = false;
    for _ in 0..60 {
        a.tick();
        b.tick();
        assert_eq!(a.control_vector(), &first[..]);
        differ |= bits(&a) != bits(&b);
    }
    assert!(differ, "tracking changes the stream");
}

/// Mean ground speed (m/s) of `c` over `ticks` ticks.
fn speed_over(c: &mut Character, ticks: usize) -> f32 {
    let a = c.current_root().position;
    for _ in 0..ticks {
        c.tick();
    }
    let b = c.current_root().position;
    (b[0] - a[0]).hypot(b[2] - a[2]) / (ticks as f32 * c.tick_seconds() as f32)
}

#[test]
fn the_shipped_model_walks_at_the_commanded_speed() {
    // The bundled controllable model (docs/models.md), as the README's example drives it.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/models/dfn-control.dfn");
    let m = Arc::new(dfn::Model::load(path).unwrap());
    let walk = m.style_index("walk").unwrap();
    let control = Control {
        style: Some(walk),
        ..Control::NONE
    };
    // Mean over four RNG seeds of the speed over 6 s after a 2-s settle, with and without
    // command tracking.
    let mut got = Vec::new();
    for tracking in [true, false] {
        let mut sum = 0.0;
        for seed in 0..4 {
            let o = CharacterOptions {
                start: Start::SeedStateName("walk"),
                control,
                command_tracking: tracking,
                ..seeded(0, 300 + seed)
            };
            let mut c = Character::new(m.clone(), &o).unwrap();
            // Along a world direction (the steering keeps the heading; a facing-frame
            // velocity alone lets the heading wander, and the net displacement with it).
            c.set_steering(Steering::Along {
                direction: [0.0, 1.0],
                speed: 1.2,
            })
            .unwrap();
            speed_over(&mut c, 60);
            sum += speed_over(&mut c, 180) / 4.0;
            assert_eq!(c.fault_ticks(), 0);
        }
        got.push(sum);
    }
    eprintln!(
        "walk at 1.2 m/s: {:.3} m/s tracked, {:.3} m/s untracked",
        got[0], got[1]
    );
    assert!((got[0] - 1.2).abs() < 0.15, "tracked: {got:?}");
    assert!(got[1] < got[0], "tracking speeds the walk up: {got:?}");
}

#[test]
fn style_guidance_moves_only_styled_streams() {
    let m = controllable();
    let guided = Arc::new(m.with_style_guidance(2.0).unwrap());
    assert_eq!(guided.control().unwrap().style_guidance, 2.0);
    for bad in [-0.5, 10.5, f32::NAN, f32::INFINITY] {
        assert!(m.with_style_guidance(bad).is_err(), "{bad}");
    }
    assert!(
        Arc::new(fixture::tiny_model())
            .with_style_guidance(1.0)
            .is_err(),
        "a model without control has no style to guide"
    );
    let stream = |model: &Arc<dfn::Model>, control: Control| {
        let o = CharacterOptions {
            control,
            ..seeded(1, 21)
        };
        let mut c = Character::new(model.clone(), &o).unwrap();
        run(&mut c, 60, &|_, _| {})
    };
    // No style given: guidance does not apply, the streams are the same bit for bit.
    let free = Control {
        style: None,
        ..WALK
    };
    assert_eq!(stream(&m, free), stream(&guided, free));
    // A style given: guidance changes the stream, deterministically.
    let a = stream(&guided, WALK);
    assert_ne!(stream(&m, WALK), a);
    assert_eq!(stream(&guided, WALK), a);
    assert!(a.iter().flatten().all(|&x| f32::from_bits(x).is_finite()));
}

#[test]
fn undirected_characters_sample_with_the_free_scales() {
    use dfn::model::Sampling;
    let m = controllable();
    let mean = Sampling {
        future: 0.0,
        current: 0.0,
    };
    let two = Arc::new(m.with_free_sampling(Some(mean)).unwrap());
    assert_eq!(
        m.free_sampling(),
        m.sampling(),
        "absent: the model's sampling"
    );
    assert_eq!(two.free_sampling(), mean);
    assert_eq!(two.sampling(), m.sampling());
    for bad in [-0.5, 10.5, f32::NAN] {
        let s = Sampling {
            future: bad,
            current: 0.0,
        };
        assert!(m.with_free_sampling(Some(s)).is_err(), "{bad}");
    }
    assert!(
        fixture::tiny_model()
            .with_free_sampling(Some(mean))
            .is_err(),
        "a model without control is never directed"
    );
    let character = |control: Control, seed: u64| {
        let o = CharacterOptions {
            control,
            rng_seed: seed,
            ..seeded(1, 21)
        };
        Character::new(two.clone(), &o).unwrap()
    };
    // Which commands direct: velocity or turn (after clamping), or a steering; a style alone
    // and a velocity the style drops do not.
    let idle_walking = Control {
        style: Some(0),
        velocity: Some([0.0, 1.0]),
        turn: None,
    };
    let styled = Control {
        style: Some(1),
        ..Control::NONE
    };
    for (control, directed) in [
        (Control::NONE, false),
        (styled, false),
        (idle_walking, false),
        (WALK, true),
        (
            Control {
                turn: Some(0.0),
                ..Control::NONE
            },
            true,
        ),
    ] {
        let c = character(control, 1);
        assert_eq!(c.is_directed(), directed, "{control:?}");
        let want = if directed { two.sampling() } else { mean };
        assert_eq!(c.sampling(), want, "{control:?}");
    }
    let mut c = character(Control::NONE, 1);
    c.set_steering(Steering::Along {
        direction: [1.0, 0.0],
        speed: 1.0,
    })
    .unwrap();
    assert!(c.is_directed());
    c.set_steering(Steering::Off).unwrap();
    assert!(!c.is_directed());
    // The streams: undirected at scale 0 the RNG seed does not matter (the mean path);
    // directed it does, and the same seed gives the same stream.
    let stream = |control: Control, seed: u64| run(&mut character(control, seed), 40, &|_, _| {});
    assert_eq!(stream(styled, 1), stream(styled, 2));
    assert_ne!(stream(WALK, 1), stream(WALK, 2));
    assert_eq!(stream(WALK, 1), stream(WALK, 1));
    // A switch mid-stream takes effect from the next tick.
    let switched = |seed: u64| {
        run(&mut character(styled, seed), 40, &|t, c| {
            if t == 20 {
                c.set_control(WALK).unwrap();
            }
        })
    };
    let (a, b) = (switched(1), switched(2));
    assert_eq!(a[..20], b[..20]);
    assert_ne!(a[20..], b[20..]);
}

//! Bad input: every kind of broken model file gives its own error, and bad caller data is
//! rejected with an error (never a panic, never a silently wrong stream).

use dfn::fixture::{self, Hidden};
use dfn::model::ModelError;
use dfn::{Character, Error, Model, Transform};
use std::sync::Arc;

mod common;
use common::seeded;

fn good() -> Vec<u8> {
    fixture::model_bytes(fixture::tiny_dims(), &Hidden::tiny(), &["idle", "walk"], 3)
}

#[test]
fn good_fixture_loads() {
    let m = Model::from_bytes(&good()).unwrap();
    assert_eq!(m.joint_count(), 24);
    assert_eq!(m.seed_state_names().collect::<Vec<_>>(), ["idle", "walk"]);
}

#[test]
fn truncated_at_every_length_is_truncated() {
    let b = good();
    for n in (0..b.len()).step_by(7).chain([b.len() - 1]) {
        match Model::from_bytes(&b[..n]) {
            Err(ModelError::Truncated { got, .. }) => assert_eq!(got, n as u64),
            other => panic!("length {n}: {other:?}"),
        }
    }
}

/// Store a fresh checksum in `b` (as a writer of an intact file would).
fn rechecksum(b: &mut [u8]) {
    let n = b.len();
    let c = dfn::model::checksum(&b[..n - 8]);
    b[n - 8..].copy_from_slice(&c.to_le_bytes());
}

#[test]
fn a_flipped_bit_in_any_header_field_reads_as_corruption() {
    let b = good();
    // magic 0..8, version 8..12, reserved 12..16, manifest length 16..24, blob offset 24..32,
    // blob length 32..40: every bit of the fixed header.
    for at in 0..dfn::model::HEADER_LEN {
        for bit in 0..8 {
            let mut c = b.clone();
            c[at] ^= 1 << bit;
            let e = Model::from_bytes(&c).unwrap_err();
            assert!(
                matches!(
                    e,
                    ModelError::ChecksumMismatch { .. } | ModelError::Truncated { .. }
                ),
                "byte {at} bit {bit}: {e:?}"
            );
            assert!(
                e.to_string().contains("corrupted"),
                "byte {at} bit {bit}: {e}"
            );
            // The size fields are the only ones that can make the file look short.
            if at < 24 {
                assert!(
                    matches!(e, ModelError::ChecksumMismatch { .. }),
                    "byte {at} bit {bit}: {e:?}"
                );
            }
        }
    }
    // The checksum itself, the manifest and the blob.
    let n = b.len();
    for at in [n - 8, n - 1, dfn::model::HEADER_LEN, n / 2, n - 9] {
        let mut c = b.clone();
        c[at] ^= 0x01;
        let e = Model::from_bytes(&c).unwrap_err();
        assert!(
            matches!(e, ModelError::ChecksumMismatch { .. }),
            "byte {at}: {e:?}"
        );
        assert!(
            e.to_string().starts_with("model file corrupted: checksum"),
            "{e}"
        );
    }
}

#[test]
fn bit_flips_are_checksum_errors() {
    let b = good();
    // A flip anywhere after the fixed header (manifest, padding, blob, checksum).
    for at in (48..b.len()).step_by(b.len() / 97) {
        let mut c = b.clone();
        c[at] ^= 0x10;
        assert!(
            matches!(
                Model::from_bytes(&c),
                Err(ModelError::ChecksumMismatch { .. })
            ),
            "flip at {at}"
        );
    }
}

#[test]
fn wrong_version_and_magic() {
    // A newer file (intact: its checksum matches) is an unsupported version...
    let mut b = good();
    b[8] = 4;
    rechecksum(&mut b);
    assert_eq!(
        Model::from_bytes(&b).unwrap_err(),
        ModelError::UnsupportedVersion {
            found: 4,
            supported: 3
        }
    );
    // Version 0 never existed.
    let mut b = good();
    b[8] = 0;
    rechecksum(&mut b);
    assert!(matches!(
        Model::from_bytes(&b),
        Err(ModelError::UnsupportedVersion { found: 0, .. })
    ));
    // An all-f32 file is version 1 and reads as version 2 or 3 as well (2 only adds bf16, 3
    // int8).
    for v in [2, 3] {
        let mut b = good();
        assert_eq!(b[8], 1);
        b[8] = v;
        rechecksum(&mut b);
        assert!(Model::from_bytes(&b).is_ok());
    }
    // ... the same change without the checksum is damage.
    let mut b = good();
    b[8] = 3;
    assert!(matches!(
        Model::from_bytes(&b),
        Err(ModelError::ChecksumMismatch { .. })
    ));
    // Another magic: another kind of file, whether its checksum matches or not.
    let mut b = good();
    b[..8].copy_from_slice(b"DFNSNAP2");
    assert_eq!(Model::from_bytes(&b).unwrap_err(), ModelError::BadMagic);
    rechecksum(&mut b);
    assert_eq!(Model::from_bytes(&b).unwrap_err(), ModelError::BadMagic);
    // A magic a few bits off in an intact file is still another kind of file.
    let mut b = good();
    b[0] = b'X';
    rechecksum(&mut b);
    assert_eq!(Model::from_bytes(&b).unwrap_err(), ModelError::BadMagic);
    // Bytes appended to an intact file.
    let mut b = good();
    b.extend_from_slice(&[0; 3]);
    match Model::from_bytes(&b) {
        Err(ModelError::Layout(m)) => assert!(m.contains("3 trailing bytes"), "{m}"),
        other => panic!("{other:?}"),
    }
    // Header sizes inconsistent with the file in an intact file.
    let mut b = good();
    let len = u64::from_le_bytes(b[32..40].try_into().unwrap());
    b[32..40].copy_from_slice(&(len - 4).to_le_bytes());
    rechecksum(&mut b);
    assert!(matches!(Model::from_bytes(&b), Err(ModelError::Layout(_))));
}

#[test]
fn shape_inconsistent_with_dims() {
    let d = fixture::tiny_dims();
    let w = fixture::writer(d, &Hidden::tiny(), &["idle"], 3);
    let mut man = fixture::manifest(d, &["idle"]);
    man.dims.m += 1;
    let e = Model::from_bytes(&w.to_bytes(&man)).unwrap_err();
    assert!(matches!(e, ModelError::ShapeMismatch { .. }), "{e}");
    assert!(e.to_string().contains("shape"), "{e}");

    let mut man = fixture::manifest(d, &["idle"]);
    man.dims.feature = 75;
    assert!(matches!(
        Model::from_bytes(&w.to_bytes(&man)),
        Err(ModelError::Dims(_))
    ));

    let mut man = fixture::manifest(d, &["idle"]);
    man.skeleton.parents[3] = 7;
    assert!(matches!(
        Model::from_bytes(&w.to_bytes(&man)),
        Err(ModelError::Skeleton(_))
    ));

    let mut man = fixture::manifest(d, &["idle"]);
    man.rate_hz = f32::NAN;
    assert!(matches!(
        Model::from_bytes(&w.to_bytes(&man)),
        Err(ModelError::Invalid(_))
    ));
}

#[test]
fn missing_and_non_finite_tensors() {
    let d = fixture::tiny_dims();
    let man = fixture::manifest(d, &[]);
    let mut w = dfn::model::ModelWriter::new();
    w.add("norm.mean", &[76], vec![0.0; 76]);
    let e = Model::from_bytes(&w.to_bytes(&man)).unwrap_err();
    assert!(matches!(e, ModelError::MissingTensor(_)), "{e}");

    let mut w = fixture::writer(d, &Hidden::tiny(), &[], 3);
    w.add("extra", &[2], vec![1.0, f32::INFINITY]);
    let e = Model::from_bytes(&w.to_bytes(&man)).unwrap_err();
    assert_eq!(
        e,
        ModelError::NonFinite {
            tensor: "extra".into(),
            index: 1
        }
    );
}

#[test]
fn garbage_never_panics() {
    let b = good();
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    for _ in 0..300 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let mut c = b.clone();
        let at = (x as usize) % c.len();
        c[at] = (x >> 32) as u8;
        let _ = Model::from_bytes(&c);
        let n = (x >> 40) as usize % c.len();
        let _ = Model::from_bytes(&c[..n]);
    }
    let _ = Model::from_bytes(b"");
    let _ = Model::from_bytes(b"DFNMODEL");
}

#[test]
fn missing_file_is_io_error() {
    assert!(matches!(
        Model::load("/nonexistent/x.dfn"),
        Err(ModelError::Io(_))
    ));
}

#[test]
fn bad_caller_data() {
    let m = Arc::new(Model::from_bytes(&good()).unwrap());
    let j = m.joint_count();
    assert_eq!(
        Character::new(m.clone(), &seeded(5, 1)).unwrap_err(),
        Error::UnknownSeedState
    );
    assert_eq!(
        Character::new(
            m.clone(),
            &dfn::CharacterOptions {
                start: dfn::Start::SeedStateName("nope"),
                ..Default::default()
            }
        )
        .unwrap_err(),
        Error::UnknownSeedState
    );
    let mut c = Character::new(m.clone(), &seeded(0, 1)).unwrap();
    let before = c.gru_state().to_vec();
    let rot = vec![[0.0, 0.0, 0.0, 1.0]; 10 * j];
    let hips = vec![[0.0, 0.9, 0.0]; 10];
    let mut bad = rot.clone();
    bad[4 * j + 2][1] = f32::NAN;
    assert_eq!(
        c.prime(&bad, &hips, 1).unwrap_err(),
        Error::NonFinite {
            what: "prefix rotations",
            index: 4
        }
    );
    let mut badh = hips.clone();
    badh[7][0] = f32::INFINITY;
    assert!(matches!(
        c.prime(&rot, &badh, 1),
        Err(Error::NonFinite { index: 7, .. })
    ));
    bad[4 * j + 2] = [0.0; 4];
    assert!(c.prime(&bad, &hips, 1).is_err(), "zero quaternion");
    assert!(c.prime(&rot[..j * 9], &hips, 1).is_err(), "length mismatch");
    assert!(c.prime(&[], &[], 1).is_err(), "empty prefix");
    assert_eq!(
        c.gru_state(),
        &before[..],
        "rejected prime changed the state"
    );
    assert!(c.advance(f64::NAN).is_err());
    assert!(c.advance(f64::INFINITY).is_err());
    assert!(c.advance(-0.1).is_err());
    assert!(c.set_temperature(-1.0).is_err());
    assert!(c.set_max_ticks_per_advance(0).is_err());
    let mut out = vec![Transform::IDENTITY; j - 1];
    assert_eq!(
        c.interpolated_pose(0.5, &mut out).unwrap_err(),
        Error::BufferTooSmall {
            needed: j,
            got: j - 1
        }
    );
    // A huge dt runs at most the tick cap and keeps the stream sane.
    assert_eq!(c.advance(1e12).unwrap(), 30);
    assert!(c.alpha() < 1.0);
    // Snapshots: corrupted and foreign ones are refused, the character unchanged.
    let mut snap = vec![0u8; c.snapshot_len()];
    c.snapshot(&mut snap).unwrap();
    let mut bad_snap = snap.clone();
    bad_snap[40] ^= 1;
    assert!(matches!(c.restore(&bad_snap), Err(Error::Snapshot(_))));
    let other = Arc::new(
        Model::from_bytes(&fixture::model_bytes(
            fixture::tiny_dims(),
            &Hidden::tiny(),
            &["idle"],
            4,
        ))
        .unwrap(),
    );
    let mut o = Character::new(other, &seeded(0, 1)).unwrap();
    assert!(matches!(o.restore(&snap), Err(Error::Snapshot(_))));
    // A wrong length gives both lengths.
    let n = snap.len();
    for len in [0, 9, n - 1] {
        let e = c.restore(&snap[..len]).unwrap_err();
        assert_eq!(
            e,
            Error::SnapshotLength {
                expected: n,
                got: len
            }
        );
        assert_eq!(
            e.to_string(),
            format!("invalid snapshot: {len} bytes, this character's snapshots are {n} bytes")
        );
    }
    let mut long = snap.clone();
    long.push(0);
    assert_eq!(
        c.restore(&long).unwrap_err(),
        Error::SnapshotLength {
            expected: n,
            got: n + 1
        }
    );
}

#[test]
fn a_prefix_longer_than_the_limit_is_refused_with_the_numbers() {
    let m = Arc::new(Model::from_bytes(&good()).unwrap());
    let j = m.joint_count();
    let max = dfn::MAX_PREFIX_FRAMES;
    assert_eq!(max, 65_536);
    let hips = vec![[0.0, 0.9, 0.0]; max + 1];
    let mut c = Character::new(m.clone(), &seeded(0, 1)).unwrap();
    // Checked before the rotations are looked at.
    let e = c.prime(&[], &hips, 1).unwrap_err();
    assert_eq!(
        e,
        Error::PrefixTooLong {
            frames: max + 1,
            max
        }
    );
    assert_eq!(
        e.to_string(),
        "invalid argument: the prefix holds 65537 frames, more than the limit of 65536 \
         (MAX_PREFIX_FRAMES)"
    );
    let options = dfn::CharacterOptions {
        start: dfn::Start::Prefix {
            rotations: &[],
            hips: &hips,
        },
        ..Default::default()
    };
    assert_eq!(Character::new(m.clone(), &options).unwrap_err(), e);
    // Exactly the limit is accepted.
    let rot = vec![[0.0, 0.0, 0.0, 1.0]; max * j];
    c.prime(&rot, &hips[..max], 1).unwrap();
    assert_eq!(c.ticks(), 0);
}

#[test]
fn bad_options_are_refused() {
    let m = Arc::new(Model::from_bytes(&good()).unwrap());
    let with = |o: dfn::CharacterOptions<'_>| Character::new(m.clone(), &o).map(|_| ());
    for temperature in [-0.1, 10.01, f32::NAN, f32::INFINITY] {
        let e = with(dfn::CharacterOptions {
            temperature,
            ..Default::default()
        });
        assert!(matches!(e, Err(Error::InvalidArgument(m)) if m.contains("temperature")));
    }
    for max_ticks_per_advance in [0, 100_001] {
        let e = with(dfn::CharacterOptions {
            max_ticks_per_advance,
            ..Default::default()
        });
        assert!(matches!(e, Err(Error::InvalidArgument(m)) if m.contains("max ticks")));
    }
    for start in [
        dfn::Start::SeedState(2),
        dfn::Start::SeedState(usize::MAX),
        dfn::Start::SeedStateName(""),
        dfn::Start::SeedStateName("Walk"),
    ] {
        let e = with(dfn::CharacterOptions {
            start,
            ..Default::default()
        });
        assert_eq!(e, Err(Error::UnknownSeedState), "{start:?}");
    }
    // The foot lock option asks for the lock where the model has foot contacts; this fixture
    // has them.
    let c = Character::new(m.clone(), &dfn::CharacterOptions::default()).unwrap();
    assert!(c.is_foot_lock_on());
}

/// A character of the good fixture after `ticks` ticks, and its snapshot.
fn ticked_snapshot(ticks: usize) -> (Arc<Model>, Character, Vec<u8>) {
    let m = Arc::new(Model::from_bytes(&good()).unwrap());
    let mut c = Character::new(m.clone(), &seeded(0, 1)).unwrap();
    for _ in 0..ticks {
        c.tick();
    }
    let mut snap = vec![0u8; c.snapshot_len()];
    c.snapshot(&mut snap).unwrap();
    (m, c, snap)
}

/// `snap` with the `f32` at byte `at` set to `v` and its checksum recomputed.
fn patched(snap: &[u8], at: usize, v: f32) -> Vec<u8> {
    let mut b = snap.to_vec();
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
    let n = b.len();
    let sum = dfn::model::checksum(&b[..n - 8]);
    b[n - 8..].copy_from_slice(&sum.to_le_bytes());
    b
}

/// Found by fuzzing (`fuzz/`, target `snapshot_bytes`): a snapshot with an intact checksum but
/// a GRU state of 1e31, or a joint offset of 1e36, restored and then ticked into non-finite
/// poses. Such values are refused, and the character is unchanged.
#[test]
fn snapshots_with_impossible_magnitudes_are_refused() {
    let (m, mut c, snap) = ticked_snapshot(3);
    let joints = m.skeleton().len();
    // Layout (src/stream/snapshot.rs): 120 fixed bytes, then the GRU state, then the current
    // pose (per joint a rotation x, y, z, w and a translation x, y, z).
    let state = 120;
    let pose = state + 4 * c.gru_state().len();
    let patched = |at: usize, v: f32| patched(&snap, at, v);
    let joint = |j: usize, k: usize| pose + 4 * (7 * j + k);
    let before = c.pose().to_vec();
    for (what, bytes) in [
        ("GRU state 7.4e31", patched(state + 4, 7.4e31)),
        ("GRU state 1.6", patched(state, 1.6)),
        (
            "translation -1.97e36",
            patched(joint(joints - 1, 5), -1.97e36),
        ),
        ("rotation of norm 2", patched(joint(1, 3), 2.0)),
        // Finite and modest, but not the model's bone: it would stay in the pose for good.
        ("a bone 6 m long", patched(joint(3, 5), 6.0)),
        ("the hips beside the root", patched(joint(0, 4), 0.5)),
    ] {
        match c.restore(&bytes) {
            Err(Error::Snapshot(s)) => {
                assert!(s.starts_with("GRU state, rotations"), "{what}: {s}")
            }
            other => panic!("{what}: {other:?}"),
        }
        assert_eq!(c.pose(), &before[..], "{what}: the character changed");
    }
    // The three roots (next, current, previous: x, y, z, yaw from byte 72) one tick apart
    // at most, and the joints near the current root; the world positions follow the previous
    // pose.
    let world = pose + 4 * 2 * 7 * joints;
    for (what, bytes, why) in [
        ("next root 3 m on", patched(72, 3.0), "roots further apart"),
        (
            "current yaw turned",
            patched(88 + 12, 3.0),
            "roots further apart",
        ),
        ("root lifted", patched(104 + 4, 0.5), "roots further apart"),
        (
            "a joint 50 m away",
            patched(world + 12, 50.0),
            "joint positions far",
        ),
        (
            "a joint 2 km up",
            patched(world + 4, 2000.0),
            "joint positions far",
        ),
    ] {
        match c.restore(&bytes) {
            Err(Error::Snapshot(s)) => assert!(s.starts_with(why), "{what}: {s}"),
            other => panic!("{what}: {other:?}"),
        }
        assert_eq!(c.pose(), &before[..], "{what}: the character changed");
    }
    // The snapshot as written restores and ticks on.
    c.restore(&snap).unwrap();
    c.tick();
    assert!(
        c.pose()
            .iter()
            .all(|t| t.rotation.iter().all(|v| v.is_finite()))
    );
}

/// Found by fuzzing (`snapshot_bytes`): the three roots with the same yaw of about 1e38 are
/// a tick apart (no turn between them), and the root's rotation came out infinite. Yaws
/// beyond ±π (every tick wraps them) and roots beyond their frame (which follows the root) are
/// refused; the character is unchanged.
#[test]
fn snapshots_with_a_root_no_stream_holds_are_refused() {
    let (_, mut c, snap) = ticked_snapshot(3);
    let before = c.pose().to_vec();
    let root = c.root_transform();
    // The three roots (next, current, previous: x, y, z, yaw) from byte 72.
    let all = |k: usize, v: f32| {
        let mut b = snap.clone();
        for r in 0..3 {
            b = patched(&b, 72 + 16 * r + 4 * k, v);
        }
        b
    };
    for (what, bytes) in [
        ("yaws of 1e38", all(3, 1.0e38)),
        ("yaws of 4 rad", all(3, 4.0)),
        ("roots 1e30 m away", all(0, 1.0e30)),
        ("roots 400 m away", all(2, -400.0)),
    ] {
        match c.restore(&bytes) {
            Err(Error::Snapshot(s)) => assert!(s.starts_with("a root's yaw"), "{what}: {s}"),
            other => panic!("{what}: {other:?}"),
        }
        assert_eq!(c.pose(), &before[..], "{what}: the character changed");
        assert_eq!(c.root_transform(), root, "{what}: the root changed");
    }
}

#[test]
fn snapshots_with_a_foot_lock_beyond_its_limits_are_refused() {
    let (_, mut c, snap) = ticked_snapshot(30);
    // The foot-lock block (src/stream/snapshot.rs): two flags, the last decoded root step,
    // the previous contact points (4 feet x 2 points x 3), then per point of each foot: locked,
    // target x, z, offset x, z. It ends before the control (56 bytes), the frame (16) and
    // the checksum (8).
    let n = snap.len();
    let lock = n - 8 - 16 - 56 - (8 + 4 * (3 + 4 * 2 * 3 + 4 * 10));
    let step = lock + 8;
    let points = step + 12;
    let offset = points + 4 * 24 + 12;
    let patched = |at: usize, v: f32| patched(&snap, at, v);
    let before = c.pose().to_vec();
    for (what, bytes) in [
        ("a decoded step of 5 m", patched(step, 5.0)),
        ("a decoded turn of 2 rad", patched(step + 8, 2.0)),
        ("a contact point 40 m away", patched(points, 40.0)),
        ("an ankle offset of 3 m", patched(offset, 3.0)),
    ] {
        match c.restore(&bytes) {
            Err(Error::Snapshot(s)) => assert!(s.starts_with("foot-lock state"), "{what}: {s}"),
            other => panic!("{what}: {other:?}"),
        }
        assert_eq!(c.pose(), &before[..], "{what}: the character changed");
    }
    c.restore(&snap).unwrap();
}

#[test]
fn a_prefix_that_jumps_at_its_end_does_not_carry_the_jump_on() {
    let m = Arc::new(Model::from_bytes(&good()).unwrap());
    let j = m.joint_count();
    let frames = 10;
    let rotations = vec![[0.0, 0.0, 0.0, 1.0]; frames * j];
    // Walking 4 cm a frame, then 30 m in the last frame.
    let hips: Vec<[f32; 3]> = (0..frames)
        .map(|i| {
            [
                0.0,
                0.95,
                if i + 1 == frames {
                    30.0
                } else {
                    i as f32 * 0.04
                },
            ]
        })
        .collect();
    let mut c = Character::new(m.clone(), &seeded(0, 1)).unwrap();
    c.prime(&rotations, &hips, 3).unwrap();
    let before = c.root_position();
    c.tick();
    let after = c.root_position();
    let step = ((after[0] - before[0]).powi(2) + (after[2] - before[2]).powi(2)).sqrt();
    assert!(
        step <= 20.0 * c.tick_seconds(),
        "the first tick moved {step} m"
    );
}

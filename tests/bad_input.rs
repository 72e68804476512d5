//! Bad input: every kind of broken model file gives its own error, and bad caller data is
//! rejected with an error (never a panic, never a silently wrong stream).

use dfn::fixture::{self, Hidden};
use dfn::model::ModelError;
use dfn::{Character, Error, Model, Transform};
use std::sync::Arc;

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
    let mut b = good();
    b[8] = 2;
    assert_eq!(
        Model::from_bytes(&b).unwrap_err(),
        ModelError::UnsupportedVersion {
            found: 2,
            supported: 1
        }
    );
    let mut b = good();
    b[0] = b'X';
    assert_eq!(Model::from_bytes(&b).unwrap_err(), ModelError::BadMagic);
    let mut b = good();
    b.push(0);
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
        Character::new(m.clone(), 5, 1).unwrap_err(),
        Error::UnknownSeedState
    );
    assert_eq!(
        Character::with_seed_state(m.clone(), "nope", 1).unwrap_err(),
        Error::UnknownSeedState
    );
    let mut c = Character::new(m.clone(), 0, 1).unwrap();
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
    let mut o = Character::new(other, 0, 1).unwrap();
    assert!(matches!(o.restore(&snap), Err(Error::Snapshot(_))));
}

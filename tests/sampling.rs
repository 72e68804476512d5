//! The model's sampling scales (`Manifest::sampling`): absent means the plain prior, the
//! temperature multiplies them, `Model::with_sampling` makes a different model, and bad scales
//! are refused at load.

use dfn::fixture;
use dfn::model::{ModelError, ModelFile, Sampling};
use dfn::{Character, Model};
use std::sync::Arc;

mod common;
use common::seeded;

fn stream(model: &Arc<Model>, temperature: f32, ticks: usize) -> Vec<[f32; 3]> {
    let mut c = Character::new(model.clone(), &seeded(0, 11)).unwrap();
    c.set_temperature(temperature).unwrap();
    c.reset(0, 11).unwrap();
    let mut out = Vec::new();
    for _ in 0..ticks {
        c.tick();
        out.extend_from_slice(c.world_positions());
    }
    out
}

fn with(model: &Model, future: f32, current: f32) -> Arc<Model> {
    Arc::new(model.with_sampling(Sampling { future, current }).unwrap())
}

#[test]
fn a_file_without_sampling_samples_the_plain_prior() {
    let m = fixture::tiny_model();
    assert!(m.manifest().sampling.is_none());
    assert_eq!(m.sampling(), Sampling::PRIOR);
    let c = Character::new(Arc::new(m), &seeded(0, 1)).unwrap();
    assert_eq!(c.sampling(), Sampling::PRIOR);
}

#[test]
fn temperature_multiplies_the_model_scales() {
    let base = fixture::tiny_model();
    // Scales (0.5, 0.5) at temperature 1 are the plain prior at temperature 0.5, bit for bit.
    let half = with(&base, 0.5, 0.5);
    let prior = Arc::new(base.clone());
    assert_eq!(stream(&half, 1.0, 50), stream(&prior, 0.5, 50));
    let mut c = Character::new(half.clone(), &seeded(0, 1)).unwrap();
    c.set_temperature(0.4).unwrap();
    assert_eq!(
        c.sampling(),
        Sampling {
            future: 0.2,
            current: 0.2
        }
    );
    // Temperature 0 is the mean path whatever the scales.
    let odd = with(&base, 2.0, 0.0);
    assert_eq!(stream(&odd, 0.0, 50), stream(&prior, 0.0, 50));
}

#[test]
fn each_scale_acts_on_its_own_latent() {
    let base = fixture::tiny_model();
    let prior = stream(&Arc::new(base.clone()), 1.0, 50);
    let no_current = stream(&with(&base, 1.0, 0.0), 1.0, 50);
    let no_future = stream(&with(&base, 0.0, 1.0), 1.0, 50);
    let mean = stream(&with(&base, 0.0, 0.0), 1.0, 50);
    assert_ne!(no_current, prior);
    assert_ne!(no_future, prior);
    assert_ne!(no_current, no_future);
    assert_ne!(no_current, mean);
    assert_ne!(no_future, mean);
    // Same scales, same seed: the same stream (determinism).
    assert_eq!(no_current, stream(&with(&base, 1.0, 0.0), 1.0, 50));
}

#[test]
fn with_sampling_is_a_different_model_with_the_same_networks() {
    let base = fixture::tiny_model();
    let s = Sampling {
        future: 0.8,
        current: 0.0,
    };
    let m = base.with_sampling(s).unwrap();
    assert_eq!(m.sampling(), s);
    assert_eq!(m.manifest().sampling, Some(s));
    assert_ne!(m.fingerprint(), base.fingerprint());
    assert_eq!(m.params(), base.params());
    assert_eq!(m.seed_state(0), base.seed_state(0));
    // A snapshot of one does not restore into the other.
    let a = Character::new(Arc::new(base), &seeded(0, 1)).unwrap();
    let mut b = Character::new(Arc::new(m), &seeded(0, 1)).unwrap();
    let mut buf = vec![0u8; a.snapshot_len()];
    a.snapshot(&mut buf).unwrap();
    assert!(b.restore(&buf).is_err());
}

#[test]
fn bad_scales_are_refused() {
    let base = fixture::tiny_model();
    for (f, c) in [
        (f32::NAN, 1.0),
        (1.0, f32::INFINITY),
        (-0.1, 1.0),
        (1.0, -1.0),
        (10.5, 1.0),
    ] {
        let s = Sampling {
            future: f,
            current: c,
        };
        assert!(!s.is_valid());
        match base.with_sampling(s) {
            Err(ModelError::Invalid(msg)) => assert!(msg.contains("sampling"), "{msg}"),
            other => panic!("{s:?}: {other:?}"),
        }
        // The same scales written into a file directly are refused by the loader too.
        let file = ModelFile::from_bytes(&fixture::model_bytes(
            fixture::tiny_dims(),
            &fixture::Hidden::tiny(),
            &["idle"],
            5,
        ))
        .unwrap();
        let mut man = file.manifest.clone();
        man.sampling = Some(s);
        assert!(Model::from_bytes(&file.to_bytes_with(&man)).is_err());
    }
    // The bounds themselves are fine.
    let edge = base.with_sampling(Sampling {
        future: 0.0,
        current: Sampling::MAX,
    });
    assert!(edge.is_ok());
}

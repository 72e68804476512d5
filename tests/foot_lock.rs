//! The foot lock of a character: on by default for a model with foot contacts, pins grounded
//! feet (a pinned ankle does not slide), is deterministic, survives snapshot/restore, can be
//! turned off (then the stream is the model's raw output), and refuses to run without contacts.

use dfn::fixture;
use dfn::model::ModelWriter;
use dfn::{Character, Model};
use std::sync::Arc;

mod common;
use common::seeded;

fn sized() -> Arc<Model> {
    Arc::new(fixture::dfn_sized_model())
}

/// Run `n` ticks; return the horizontal ankle travel (m) over ticks where a foot stayed pinned
/// on both ticks, and the number of such foot-ticks.
fn pinned_travel(c: &mut Character, n: usize) -> (f32, usize) {
    let contacts = c.model().manifest().contacts.clone().unwrap();
    let mut prev: Vec<[f32; 3]> = c.world_positions().to_vec();
    let mut was: Vec<bool> = (0..contacts.feet.len())
        .map(|i| c.is_foot_pinned(i))
        .collect();
    let (mut travel, mut count) = (0.0, 0);
    for _ in 0..n {
        c.tick();
        let w = c.world_positions();
        for (i, f) in contacts.feet.iter().enumerate() {
            let now = c.is_foot_pinned(i);
            if now && was[i] {
                let (a, b) = (prev[f.ankle], w[f.ankle]);
                travel += (b[0] - a[0]).hypot(b[2] - a[2]);
                count += 1;
            }
            was[i] = now;
        }
        prev.copy_from_slice(w);
    }
    (travel, count)
}

#[test]
fn on_by_default_and_a_pinned_ankle_stays_put() {
    let mut c = Character::new(sized(), &seeded(0, 3)).unwrap();
    assert!(c.is_foot_lock_on());
    let (travel, count) = pinned_travel(&mut c, 3000);
    assert!(count > 100, "feet were pinned on only {count} ticks");
    // Held exactly, except where the pin is dragged at MAX_REACH or the leg cannot reach.
    let mean = travel / count as f32;
    assert!(mean < 0.002, "a pinned ankle moved {mean} m per tick");
    // Without the lock the same ankles slide.
    let mut raw = Character::new(sized(), &seeded(0, 3)).unwrap();
    raw.set_foot_lock(false).unwrap();
    assert!(!raw.is_foot_lock_on() && !raw.is_foot_pinned(0));
    let contacts = raw.model().manifest().contacts.clone().unwrap();
    let ankle = contacts.feet[0].ankle;
    let (mut slide, mut n) = (0.0, 0);
    let mut prev = raw.world_positions()[ankle];
    for _ in 0..3000 {
        raw.tick();
        let w = raw.world_positions()[ankle];
        if w[1] < contacts.feet[0].ankle_ground + contacts.threshold {
            slide += (w[0] - prev[0]).hypot(w[2] - prev[2]);
            n += 1;
        }
        prev = w;
    }
    assert!(
        n > 0 && slide / n as f32 > 10.0 * mean,
        "raw {} vs locked {mean}",
        slide / n as f32
    );
}

#[test]
fn locked_streams_are_deterministic_and_restorable() {
    let m = sized();
    let mut a = Character::new(m.clone(), &seeded(1, 42)).unwrap();
    let mut b = Character::new(m.clone(), &seeded(1, 42)).unwrap();
    for _ in 0..500 {
        a.tick();
        b.tick();
    }
    assert_eq!(a.world_positions(), b.world_positions());
    assert_eq!(a.pose(), b.pose());
    // A snapshot taken with feet pinned reproduces the continuation bit for bit.
    while !(a.is_foot_pinned(0) || a.is_foot_pinned(1)) {
        a.tick();
    }
    let mut snap = vec![0u8; a.snapshot_len()];
    a.snapshot(&mut snap).unwrap();
    let mut after = Vec::new();
    for _ in 0..200 {
        a.tick();
        after.push(a.world_positions().to_vec());
    }
    let mut c = Character::new(m.clone(), &seeded(0, 1)).unwrap();
    c.set_foot_lock(false).unwrap();
    c.restore(&snap).unwrap();
    assert!(c.is_foot_lock_on(), "the snapshot carries the setting");
    for w in &after {
        c.tick();
        assert_eq!(c.world_positions(), &w[..]);
    }
}

#[test]
fn turning_the_lock_off_gives_the_raw_stream() {
    let m = sized();
    let mut a = Character::new(m.clone(), &seeded(0, 9)).unwrap();
    let mut b = Character::new(m.clone(), &seeded(0, 9)).unwrap();
    a.set_foot_lock(false).unwrap();
    b.set_foot_lock(false).unwrap();
    b.set_foot_lock(true).unwrap();
    b.set_foot_lock(false).unwrap();
    for _ in 0..300 {
        a.tick();
        b.tick();
    }
    assert_eq!(a.pose(), b.pose());
    // The lock changes legs and root, never the generated latent stream.
    let mut l = Character::new(m, &seeded(0, 9)).unwrap();
    for _ in 0..300 {
        l.tick();
    }
    assert_eq!(l.latent_z(), a.latent_z());
    assert_ne!(l.world_positions(), a.world_positions());
}

#[test]
fn a_model_without_contacts_has_no_lock() {
    let d = fixture::tiny_dims();
    let mut man = fixture::manifest(d, &["idle", "walk"]);
    man.contacts = None;
    let w: ModelWriter = fixture::writer(d, &fixture::Hidden::tiny(), &["idle", "walk"], 1);
    let m = Arc::new(Model::from_bytes(&w.to_bytes(&man)).unwrap());
    let mut c = Character::new(m, &seeded(0, 1)).unwrap();
    assert!(!c.is_foot_lock_on());
    assert!(c.set_foot_lock(true).is_err());
    assert!(!c.is_foot_lock_on());
    assert!(c.set_foot_lock(false).is_ok());
    assert!(!c.is_foot_pinned(0) && !c.is_foot_pinned(99));
}

#[test]
fn bad_contacts_are_rejected_at_load() {
    let d = fixture::tiny_dims();
    let w = fixture::writer(d, &fixture::Hidden::tiny(), &["idle"], 1);
    let good = fixture::manifest(d, &["idle"]);
    let cases: [fn(&mut dfn::model::FootContacts); 7] = [
        |c| c.threshold = f32::NAN,
        |c| c.threshold = 0.0,
        |c| c.feet[0].ankle = 99,
        |c| c.feet[0].toe = c.feet[1].toe,
        |c| c.feet[0].upper = 0,
        |c| c.feet[1].toe_ground = f32::INFINITY,
        |c| {
            let f = c.feet[0];
            c.feet = vec![f; 5];
        },
    ];
    for (i, f) in cases.iter().enumerate() {
        let mut man = good.clone();
        f(man.contacts.as_mut().unwrap());
        let e = Model::from_bytes(&w.to_bytes(&man));
        assert!(e.is_err(), "case {i} was accepted");
        assert!(e.unwrap_err().to_string().contains("contacts"), "case {i}");
    }
}

//! Helpers shared by the fuzz targets (each target includes this file with `mod common;`).
#![allow(dead_code)] // not every target uses every helper

use dfn::{Character, Model, Transform};
use std::sync::{Arc, OnceLock};

/// The bundled model file.
pub const MODEL_PATH: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../assets/models/dfn-control.dfn"
);
/// The bundled glTF mannequin.
pub const MANNEQUIN_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/mannequin.glb");

/// The bundled model, loaded once per process.
pub fn bundled_model() -> &'static Arc<Model> {
    static MODEL: OnceLock<Arc<Model>> = OnceLock::new();
    MODEL.get_or_init(|| {
        Arc::new(Model::load(MODEL_PATH).unwrap_or_else(|e| panic!("{MODEL_PATH}: {e}")))
    })
}

/// The tiny controllable fixture model, built once per process.
pub fn tiny_control_model() -> &'static Arc<Model> {
    static MODEL: OnceLock<Arc<Model>> = OnceLock::new();
    MODEL.get_or_init(|| Arc::new(dfn::fixture::tiny_control_model()))
}

/// `bytes` with their trailing 8-byte FNV-1a checksum (the one model files and snapshots end
/// with) recomputed, or `None` when it already matches or there is no room for one.
pub fn with_checksum_fixed(bytes: &[u8]) -> Option<Vec<u8>> {
    let n = bytes.len().checked_sub(8)?;
    let sum = dfn::model::checksum(&bytes[..n]).to_le_bytes();
    if bytes[n..] == sum {
        return None;
    }
    let mut fixed = bytes.to_vec();
    fixed[n..].copy_from_slice(&sum);
    Some(fixed)
}

/// Assert every transform holds finite values only.
pub fn assert_finite(what: &str, ts: &[Transform]) {
    for (j, t) in ts.iter().enumerate() {
        assert!(
            t.rotation
                .iter()
                .chain(&t.translation)
                .all(|v| v.is_finite()),
            "{what}: joint {j} is not finite: {t:?}"
        );
    }
}

/// Assert every pose value the character hands out is finite (the runtime's promise).
pub fn check_character(c: &Character, when: &str) {
    assert_finite(&format!("pose {when}"), c.pose());
    assert_finite(&format!("previous pose {when}"), c.previous_pose());
    assert_finite(&format!("root {when}"), &[c.root_transform()]);
    for (j, p) in c.world_positions().iter().enumerate() {
        assert!(
            p.iter().all(|v| v.is_finite()),
            "world position of joint {j} {when} is not finite: {p:?}"
        );
    }
    let mut pose = vec![Transform::IDENTITY; c.pose().len()];
    let root = c
        .interpolated_pose(c.alpha(), &mut pose)
        .expect("a buffer of joint_count transforms and a finite alpha are accepted");
    assert_finite(&format!("interpolated root {when}"), &[root]);
    assert_finite(&format!("interpolated pose {when}"), &pose);
}

/// Tick `n` times, checking the pose after each.
pub fn tick_checked(c: &mut Character, n: usize, when: &str) {
    for i in 0..n {
        c.tick();
        check_character(c, &format!("{when}, tick {i}"));
    }
}

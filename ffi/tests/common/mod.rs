//! Helpers shared by the C ABI tests: fixture models loaded through the exported functions,
//! the last-error message as a Rust string.

#![allow(dead_code)]

use dfn::*;
use dfn_rt::fixture;
use std::ptr;

/// Bytes of the tiny fixture model (seed states `idle`, `walk`).
pub fn tiny_bytes() -> Vec<u8> {
    fixture::model_bytes(
        fixture::tiny_dims(),
        &fixture::Hidden::tiny(),
        &["idle", "walk"],
        1,
    )
}

/// Bytes of the fixture at the real DFN sizes.
pub fn dfn_sized_bytes() -> Vec<u8> {
    fixture::model_bytes(
        fixture::dfn_default_dims(),
        &fixture::Hidden::dfn_default(),
        &["idle", "walk"],
        1,
    )
}

/// Bytes of the tiny controllable fixture (styles and seed states `idle`, `walk`).
pub fn control_bytes() -> Vec<u8> {
    fixture::control_model_bytes(fixture::tiny_dims(), &fixture::Hidden::tiny(), 1)
}

/// Bytes of the controllable fixture at the real DFN sizes.
pub fn dfn_sized_control_bytes() -> Vec<u8> {
    fixture::control_model_bytes(
        fixture::dfn_default_dims(),
        &fixture::Hidden::dfn_default(),
        1,
    )
}

/// Load model bytes through `dfn_model_load_bytes`, panicking with the message on failure.
pub fn load(bytes: &[u8]) -> *mut dfn_model {
    let mut m = ptr::null_mut();
    // SAFETY: a valid slice and a valid out pointer.
    let s = unsafe { dfn_model_load_bytes(bytes.as_ptr(), bytes.len(), &mut m) };
    assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
    assert!(!m.is_null());
    m
}

/// The default options (`dfn_character_options_default`) with seed state `seed_state` and
/// RNG seed `rng_seed`.
pub fn options(seed_state: usize, rng_seed: u64) -> dfn_character_options {
    // SAFETY: `dfn_character_options_default` overwrites every field; zeroed bytes are a valid
    // value of the struct (integers, floats, NULL pointers) to start from.
    let mut o: dfn_character_options = unsafe { std::mem::zeroed() };
    // SAFETY: a valid out pointer.
    assert_eq!(
        unsafe { dfn_character_options_default(&mut o) },
        dfn_status::DFN_OK
    );
    o.seed_state_index = seed_state;
    o.rng_seed = rng_seed;
    o
}

/// A character of `model` made by `dfn_character_new` with `options`, panicking with the
/// message on failure.
pub fn character_with(
    model: *const dfn_model,
    options: &dfn_character_options,
) -> *mut dfn_character {
    let mut c = ptr::null_mut();
    // SAFETY: a live model, valid options and a valid out pointer.
    let s = unsafe { dfn_character_new(model, options, &mut c) };
    assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
    assert!(!c.is_null());
    c
}

/// A character of `model` from seed state 0.
pub fn character(model: *const dfn_model, seed: u64) -> *mut dfn_character {
    character_with(model, &options(0, seed))
}

/// The calling thread's last error message.
pub fn last_error() -> String {
    let mut buf = [0u8; DFN_ERROR_MESSAGE_MAX];
    let mut n = 0usize;
    // SAFETY: buf holds DFN_ERROR_MESSAGE_MAX bytes, n is writable.
    let s = unsafe { dfn_last_error_message(buf.as_mut_ptr().cast(), buf.len(), &mut n) };
    assert_eq!(s, dfn_status::DFN_OK);
    assert_eq!(buf[n], 0, "message is NUL-terminated");
    String::from_utf8(buf[..n].to_vec()).expect("message is UTF-8")
}

/// Assert that `status` is `want` and that the last error message contains every needle.
#[track_caller]
pub fn expect_err(status: dfn_status, want: dfn_status, needles: &[&str]) -> String {
    let msg = last_error();
    assert_eq!(status, want, "message: {msg}");
    for n in needles {
        assert!(msg.contains(n), "{msg:?} does not contain {n:?}");
    }
    msg
}

/// An identity transform (sentinel-free).
pub const ID: dfn_transform = dfn_transform {
    rotation: [0.0, 0.0, 0.0, 1.0],
    translation: [0.0; 3],
};

/// A sentinel transform that no call writes by accident.
pub const SENTINEL: dfn_transform = dfn_transform {
    rotation: [7.0; 4],
    translation: [7.0; 3],
};

/// Default options starting from seed state `seed_state` with RNG seed `rng_seed`.
pub fn seeded(seed_state: usize, rng_seed: u64) -> dfn_rt::CharacterOptions<'static> {
    dfn_rt::CharacterOptions {
        start: dfn_rt::Start::SeedState(seed_state),
        rng_seed,
        ..Default::default()
    }
}

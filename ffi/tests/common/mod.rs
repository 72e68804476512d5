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

/// Load model bytes through `dfn_model_load_bytes`, panicking with the message on failure.
pub fn load(bytes: &[u8]) -> *mut dfn_model {
    let mut m = ptr::null_mut();
    // SAFETY: a valid slice and a valid out pointer.
    let s = unsafe { dfn_model_load_bytes(bytes.as_ptr(), bytes.len(), &mut m) };
    assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
    assert!(!m.is_null());
    m
}

/// A character of `model` from seed state 0.
pub fn character(model: *const dfn_model, seed: u64) -> *mut dfn_character {
    let mut c = ptr::null_mut();
    // SAFETY: a live model and a valid out pointer.
    let s = unsafe { dfn_character_new(model, 0, seed, &mut c) };
    assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
    c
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

//! # dfn-ffi — the C ABI of the dfn runtime
//!
//! Builds `libdfn` (`libdfn.a`, `libdfn.so`) for game engines and other C/C++ hosts; the
//! header is `include/dfn.h`, generated from this crate by a pinned cbindgen (0.29.4, see
//! `ffi/cbindgen.toml`), and the guide is `docs/c-api.md`.
//!
//! The crate only translates: each export checks its pointer arguments, calls the matching
//! function of the runtime crate ([`dfn_rt`]) and converts the result into a [`dfn_status`].
//! Conventions every export follows:
//!
//! - Fallible calls return [`dfn_status`]; on failure a message is recorded for
//!   [`dfn_last_error_message`] (per thread, in a fixed buffer: recording allocates nothing).
//! - Every pointer argument is checked for NULL (`DFN_ERR_NULL`) and alignment.
//! - Outputs are written only on success (the string-copy functions also report the size they
//!   need on `DFN_ERR_BUFFER_TOO_SMALL`).
//! - Every body runs under `catch_unwind`; a panic becomes `DFN_ERR_PANIC`.
//! - Handles: `dfn_model` wraps an `Arc<dfn::Model>` (immutable, usable from any number of
//!   threads at once); `dfn_character` owns a `dfn::Character` (one thread at a time) and keeps
//!   its model alive; `dfn_rig` wraps an `Arc<dfn::retarget::RigBinding>` (immutable, any
//!   number of threads); `dfn_rig_scratch` owns a `BindingScratch` (one thread at a time) and
//!   keeps its rig alive.

// The exported names follow C conventions (`dfn_status`, `DFN_OK`), as in rustls-ffi.
#![allow(non_camel_case_types)]
#![warn(missing_docs)]

// Declaration order is the order of the header's sections (cbindgen follows it).
mod error;

mod model;

mod character;

mod control;

mod placement;

mod rig;

mod crowd;

mod ptr;

pub use character::*;
pub use control::*;
pub use crowd::*;
pub use error::{DFN_ERROR_MESSAGE_MAX, dfn_status};
pub use model::*;
pub use placement::*;
pub use rig::*;

use error::{Failure, fail, guard};
use ptr::Out;
use std::ffi::c_char;

/// Major version of the library (the workspace version in Cargo.toml).
pub const DFN_VERSION_MAJOR: u32 = 0;
/// Minor version of the library.
pub const DFN_VERSION_MINOR: u32 = 2;
/// Patch version of the library.
pub const DFN_VERSION_PATCH: u32 = 0;
/// The version as one number, `MAJOR * 1000000 + MINOR * 1000 + PATCH`; `dfn_abi_version()`
/// returns the library's value. A program built with header version H runs with library
/// version L when, while the major version is 0, H and L have the same major and minor version
/// (`H / 1000 == L / 1000`); from 1.0 on, the same major version and L's minor version >= H's.
pub const DFN_ABI_VERSION: u32 = 2_000;

/// Parse a decimal version component at compile time.
const fn parse_u32(s: &str) -> u32 {
    let b = s.as_bytes();
    let mut i = 0;
    let mut v = 0u32;
    while i < b.len() {
        assert!(b[i].is_ascii_digit(), "version component is not a number");
        v = v * 10 + (b[i] - b'0') as u32;
        i += 1;
    }
    v
}

// The constants (which cbindgen writes into the header) must follow Cargo.toml's version: a
// version bump without updating them fails to compile.
const _: () = {
    assert!(DFN_VERSION_MAJOR == parse_u32(env!("CARGO_PKG_VERSION_MAJOR")));
    assert!(DFN_VERSION_MINOR == parse_u32(env!("CARGO_PKG_VERSION_MINOR")));
    assert!(DFN_VERSION_PATCH == parse_u32(env!("CARGO_PKG_VERSION_PATCH")));
    assert!(DFN_VERSION_MINOR < 1000 && DFN_VERSION_PATCH < 1000);
    assert!(
        DFN_ABI_VERSION
            == DFN_VERSION_MAJOR * 1_000_000 + DFN_VERSION_MINOR * 1_000 + DFN_VERSION_PATCH
    );
};

const VERSION_STRING: &str = concat!(env!("CARGO_PKG_VERSION"), "\0");

/// The library's ABI version (the `DFN_ABI_VERSION` it was built with). Compare it with the
/// header's `DFN_ABI_VERSION` at start-up; the compatibility rule is at `DFN_ABI_VERSION`.
#[unsafe(no_mangle)]
pub extern "C" fn dfn_abi_version() -> u32 {
    DFN_ABI_VERSION
}

/// The library's version as a static NUL-terminated string, e.g. `"0.2.0"`. Never free it.
#[unsafe(no_mangle)]
pub extern "C" fn dfn_version() -> *const c_char {
    VERSION_STRING.as_ptr().cast()
}

/// The name of a status code as a static NUL-terminated string (`"DFN_ERR_NULL"`), or
/// `"DFN_UNKNOWN_STATUS"` for a value that is not a `dfn_status`. Never free it.
#[unsafe(no_mangle)]
pub extern "C" fn dfn_status_name(status: u32) -> *const c_char {
    use dfn_status::*;
    let s: &'static str = match status {
        x if x == DFN_OK as u32 => "DFN_OK\0",
        x if x == DFN_ERR_NULL as u32 => "DFN_ERR_NULL\0",
        x if x == DFN_ERR_INVALID_ARG as u32 => "DFN_ERR_INVALID_ARG\0",
        x if x == DFN_ERR_BUFFER_TOO_SMALL as u32 => "DFN_ERR_BUFFER_TOO_SMALL\0",
        x if x == DFN_ERR_IO as u32 => "DFN_ERR_IO\0",
        x if x == DFN_ERR_FORMAT as u32 => "DFN_ERR_FORMAT\0",
        x if x == DFN_ERR_UNKNOWN_SEED_STATE as u32 => "DFN_ERR_UNKNOWN_SEED_STATE\0",
        x if x == DFN_ERR_NON_FINITE as u32 => "DFN_ERR_NON_FINITE\0",
        x if x == DFN_ERR_SNAPSHOT as u32 => "DFN_ERR_SNAPSHOT\0",
        x if x == DFN_ERR_PANIC as u32 => "DFN_ERR_PANIC\0",
        x if x == DFN_ERR_UNSUPPORTED_VERSION as u32 => "DFN_ERR_UNSUPPORTED_VERSION\0",
        x if x == DFN_ERR_NOT_HUMANOID as u32 => "DFN_ERR_NOT_HUMANOID\0",
        _ => "DFN_UNKNOWN_STATUS\0",
    };
    s.as_ptr().cast()
}

/// Copy the calling thread's last error message into `buf` (`len` bytes) and store its length
/// in `*written`.
///
/// Every failing `dfn_*` call (other than this one) replaces the message; successful calls
/// leave it unchanged, so read it right after the failing call, on the same thread. It is
/// empty before the first failure. Messages start with the name of the function that failed
/// and are at most `DFN_ERROR_MESSAGE_MAX - 1` bytes of UTF-8; a longer message is cut at a
/// character boundary and ends with `...`.
///
/// String-copy rules (shared with `dfn_model_joint_name`, `dfn_model_seed_state_name` and
/// `dfn_model_style_name`):
/// - If `len` > the message length: copies the message and a NUL, sets `*written` to the
///   message length (without the NUL) and returns `DFN_OK`.
/// - Otherwise: copies the longest prefix that fits in `len - 1` bytes without splitting a
///   UTF-8 character, NUL-terminates it (when `len > 0`), sets `*written` to the buffer size
///   needed (message length + 1) and returns `DFN_ERR_BUFFER_TOO_SMALL`.
/// - `buf` may be NULL when `len` is 0 (a size query). `written` must not be NULL.
///
/// This function never changes the last error message, even when it fails.
///
/// # Safety
/// `buf` must be valid for writes of `len` bytes; `written` must be valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_last_error_message(
    buf: *mut c_char,
    len: usize,
    written: *mut usize,
) -> dfn_status {
    let r = std::panic::catch_unwind(|| {
        if written.is_null() || (buf.is_null() && len > 0) {
            return dfn_status::DFN_ERR_NULL;
        }
        if !written.is_aligned() {
            return dfn_status::DFN_ERR_INVALID_ARG;
        }
        let r = error::with_message(|m| {
            // SAFETY: the caller guarantees `buf` is writable for `len` bytes (and it is only
            // written when `len > 0`, where it is non-NULL).
            unsafe { error::copy_c_string(m.bytes(), buf.cast(), len) }
        })
        .unwrap_or_else(|| {
            // The thread is exiting: report an empty message.
            // SAFETY: as above.
            unsafe { error::copy_c_string(b"", buf.cast(), len) }
        });
        let (n, status) = match r {
            Ok(n) => (n, dfn_status::DFN_OK),
            Err(needed) => (needed, dfn_status::DFN_ERR_BUFFER_TOO_SMALL),
        };
        // SAFETY: `written` is non-NULL and aligned (checked); the caller guarantees it is
        // writable.
        unsafe { written.write(n) };
        status
    });
    r.unwrap_or(dfn_status::DFN_ERR_PANIC)
}

/// Copy a Rust string out under the string-copy rules of [`dfn_last_error_message`],
/// recording a message on `DFN_ERR_BUFFER_TOO_SMALL`.
///
/// # Safety
/// `buf` must be valid for writes of `len` bytes (it may be NULL only when `len` is 0).
pub(crate) unsafe fn copy_string_out(
    s: &str,
    buf: *mut c_char,
    len: usize,
    written: Out<usize>,
    what: &'static str,
) -> Result<(), Failure> {
    ptr::string_buf(buf, len, "buf")?;
    // SAFETY: forwarded contract; `buf` is non-NULL whenever `len > 0` (checked above).
    match unsafe { error::copy_c_string(s.as_bytes(), buf.cast(), len) } {
        Ok(n) => {
            written.write(n);
            Ok(())
        }
        Err(needed) => {
            written.write(needed);
            Err(fail(
                dfn_status::DFN_ERR_BUFFER_TOO_SMALL,
                format_args!("buffer too small: the {what} needs {needed} bytes, got {len}"),
            ))
        }
    }
}

/// Run an export body (see [`error::guard`]).
pub(crate) fn run(name: &'static str, f: impl FnOnce() -> Result<(), Failure>) -> dfn_status {
    guard(name, f)
}

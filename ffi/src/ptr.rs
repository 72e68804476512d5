//! Checked conversions of C pointer arguments into Rust references and slices.
//!
//! Every helper rejects NULL (`DFN_ERR_NULL`) and misaligned pointers (`DFN_ERR_INVALID_ARG`),
//! and slices whose byte size would exceed `isize::MAX`, recording a message that names the
//! argument. What they cannot check (that a non-NULL pointer really points at what the header
//! says) is the caller's part of the contract, stated on each `unsafe fn`.

use crate::error::{Failure, dfn_status, fail};
use std::ffi::{CStr, c_char};

fn check<T>(p: *const T, name: &'static str) -> Result<(), Failure> {
    if p.is_null() {
        return Err(fail(
            dfn_status::DFN_ERR_NULL,
            format_args!("argument '{name}' is NULL"),
        ));
    }
    if !p.is_aligned() {
        return Err(fail(
            dfn_status::DFN_ERR_INVALID_ARG,
            format_args!(
                "argument '{name}' is not aligned to {} bytes",
                std::mem::align_of::<T>()
            ),
        ));
    }
    Ok(())
}

fn check_len<T>(len: usize, name: &'static str) -> Result<(), Failure> {
    match len.checked_mul(std::mem::size_of::<T>()) {
        Some(b) if b <= isize::MAX as usize => Ok(()),
        _ => Err(fail(
            dfn_status::DFN_ERR_INVALID_ARG,
            format_args!("argument '{name}': length {len} is too large"),
        )),
    }
}

/// A shared reference from a handle or input pointer.
///
/// # Safety
/// When non-NULL and aligned, `p` must point at a live `T` not mutated during `'a`.
pub(crate) unsafe fn arg<'a, T>(p: *const T, name: &'static str) -> Result<&'a T, Failure> {
    check(p, name)?;
    // SAFETY: non-NULL and aligned (checked); validity is the caller's contract.
    Ok(unsafe { &*p })
}

/// An exclusive reference from a handle pointer.
///
/// # Safety
/// When non-NULL and aligned, `p` must point at a live `T` that nothing else accesses during
/// `'a`.
pub(crate) unsafe fn arg_mut<'a, T>(p: *mut T, name: &'static str) -> Result<&'a mut T, Failure> {
    check(p, name)?;
    // SAFETY: non-NULL and aligned (checked); validity and exclusivity are the caller's contract.
    Ok(unsafe { &mut *p })
}

/// A checked output pointer; [`Out::write`] stores the result (only on success).
pub(crate) struct Out<T>(*mut T);

/// Check an output pointer.
///
/// # Safety
/// When non-NULL and aligned, `p` must be valid for a write of one `T` (it need not be
/// initialised).
pub(crate) unsafe fn out<T>(p: *mut T, name: &'static str) -> Result<Out<T>, Failure> {
    check(p, name)?;
    Ok(Out(p))
}

impl<T: Copy> Out<T> {
    /// Store `v` (a plain write: the old contents are not read or dropped).
    pub(crate) fn write(self, v: T) {
        // SAFETY: `out` checked the pointer, and its caller promised it is writable.
        unsafe { self.0.write(v) }
    }
}

/// A shared slice of `len` elements from an input array pointer.
///
/// # Safety
/// When non-NULL and aligned, `p` must point at `len` initialised `T`s not mutated during `'a`.
pub(crate) unsafe fn slice<'a, T>(
    p: *const T,
    len: usize,
    name: &'static str,
) -> Result<&'a [T], Failure> {
    check(p, name)?;
    check_len::<T>(len, name)?;
    // SAFETY: non-NULL, aligned, size within isize::MAX (checked); the rest is the caller's
    // contract.
    Ok(unsafe { std::slice::from_raw_parts(p, len) })
}

/// An exclusive slice of `len` elements from an output array pointer. Only used for element
/// types that are plain `f32`/`i32`/`u8` data, so any contents are valid values; the dfn
/// functions given the slice only write to it.
///
/// # Safety
/// When non-NULL and aligned, `p` must be valid for reads and writes of `len` `T`s that
/// nothing else accesses during `'a`.
pub(crate) unsafe fn slice_mut<'a, T>(
    p: *mut T,
    len: usize,
    name: &'static str,
) -> Result<&'a mut [T], Failure> {
    check(p, name)?;
    check_len::<T>(len, name)?;
    // SAFETY: non-NULL, aligned, size within isize::MAX (checked); the rest is the caller's
    // contract.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, len) })
}

/// A NUL-terminated C string argument.
///
/// # Safety
/// When non-NULL, `p` must point at a NUL-terminated string that outlives `'a`.
pub(crate) unsafe fn c_str<'a>(p: *const c_char, name: &'static str) -> Result<&'a CStr, Failure> {
    check(p, name)?;
    // SAFETY: non-NULL (checked); NUL termination and lifetime are the caller's contract.
    Ok(unsafe { CStr::from_ptr(p) })
}

/// A NUL-terminated UTF-8 C string argument.
///
/// # Safety
/// As for [`c_str`].
pub(crate) unsafe fn utf8<'a>(p: *const c_char, name: &'static str) -> Result<&'a str, Failure> {
    // SAFETY: forwarded contract.
    let s = unsafe { c_str(p, name)? };
    s.to_str().map_err(|e| {
        fail(
            dfn_status::DFN_ERR_INVALID_ARG,
            format_args!(
                "argument '{name}' is not valid UTF-8 (at byte {})",
                e.valid_up_to()
            ),
        )
    })
}

/// A NUL-terminated path argument: any bytes on Unix, UTF-8 elsewhere.
///
/// # Safety
/// As for [`c_str`].
pub(crate) unsafe fn path<'a>(
    p: *const c_char,
    name: &'static str,
) -> Result<&'a std::path::Path, Failure> {
    // SAFETY: forwarded contract.
    let s = unsafe { c_str(p, name)? };
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        Ok(std::path::Path::new(std::ffi::OsStr::from_bytes(
            s.to_bytes(),
        )))
    }
    #[cfg(not(unix))]
    {
        s.to_str().map(std::path::Path::new).map_err(|_| {
            fail(
                dfn_status::DFN_ERR_INVALID_ARG,
                format_args!("argument '{name}' is not valid UTF-8"),
            )
        })
    }
}

/// A buffer for the string-copy functions: `buf` may be NULL only when `len` is 0 (a size
/// query).
pub(crate) fn string_buf(buf: *mut c_char, len: usize, name: &'static str) -> Result<(), Failure> {
    if buf.is_null() && len > 0 {
        return Err(fail(
            dfn_status::DFN_ERR_NULL,
            format_args!("argument '{name}' is NULL but its length is {len}"),
        ));
    }
    Ok(())
}

/// Release a handle made by `Box::into_raw`: drop the box. NULL is ignored; a panic in a drop
/// is caught (nothing unwinds into C).
///
/// # Safety
/// `p` must be NULL or a pointer from `Box::into_raw` not released before; it must not be used
/// afterwards.
pub(crate) unsafe fn free_box<T>(p: *mut T) {
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        if !p.is_null() {
            // SAFETY: a live box (the caller's contract); ownership returns.
            drop(unsafe { Box::from_raw(p) });
        }
    }));
}

//! `dfn_model`: loading, freeing and querying a frozen model.

use crate::error::{Failure, dfn_status, fail};
use crate::ptr::{self, arg, out};
use crate::{copy_string_out, run};
use dfn_rt::Model;
use std::ffi::c_char;
use std::sync::Arc;

/// A loaded, fully validated, immutable model (opaque; internally an `Arc<dfn::Model>`).
///
/// Thread safety: a model may be used from any number of threads at once (every function
/// taking a `const dfn_model*` only reads it), including creating characters concurrently.
/// Lifetime: created by `dfn_model_load_file` / `dfn_model_load_bytes`, freed by
/// `dfn_model_free`. Each character holds its own reference, so a model may be freed while
/// characters made from it are still in use; its memory goes when the last of them is freed.
pub struct dfn_model {
    pub(crate) inner: Arc<Model>,
}

/// A rigid transform, 28 bytes, no padding; the layout of `dfn::Transform`.
///
/// `rotation` is a unit quaternion `[x, y, z, w]`; `translation` is in metres. Conventions:
/// right-handed, Y up, a character faces +Z at yaw 0.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct dfn_transform {
    /// Unit quaternion `[x, y, z, w]`.
    pub rotation: [f32; 4],
    /// Translation, metres.
    pub translation: [f32; 3],
}

// `dfn_transform` and `dfn::Transform` must be interchangeable (the exports cast pointers).
const _: () = {
    use std::mem::{align_of, offset_of, size_of};
    assert!(size_of::<dfn_transform>() == 28);
    assert!(size_of::<dfn_transform>() == size_of::<dfn_rt::Transform>());
    assert!(align_of::<dfn_transform>() == align_of::<dfn_rt::Transform>());
    assert!(offset_of!(dfn_transform, rotation) == offset_of!(dfn_rt::Transform, rotation));
    assert!(offset_of!(dfn_transform, translation) == offset_of!(dfn_rt::Transform, translation));
};

impl From<dfn_rt::Transform> for dfn_transform {
    fn from(t: dfn_rt::Transform) -> Self {
        dfn_transform {
            rotation: t.rotation,
            translation: t.translation,
        }
    }
}

impl From<dfn_transform> for dfn_rt::Transform {
    fn from(t: dfn_transform) -> Self {
        dfn_rt::Transform {
            rotation: t.rotation,
            translation: t.translation,
        }
    }
}

/// `got` elements where `needed` are required.
pub(crate) fn too_small(
    name: &'static str,
    unit: &'static str,
    needed: usize,
    got: usize,
) -> Failure {
    fail(
        dfn_status::DFN_ERR_BUFFER_TOO_SMALL,
        format_args!("buffer too small: '{name}' holds {got} {unit}, needs {needed}"),
    )
}

fn index_out_of_range(what: &'static str, index: usize, count: usize) -> Failure {
    fail(
        dfn_status::DFN_ERR_INVALID_ARG,
        format_args!("{what} index {index} is out of range (the model has {count})"),
    )
}

fn boxed(m: Model) -> *mut dfn_model {
    Box::into_raw(Box::new(dfn_model { inner: Arc::new(m) }))
}

/// Load and fully validate a model file (`.dfn`): container, checksum, manifest, skeleton,
/// every network's shapes, statistics and seed states. On success stores a new handle in
/// `*out` (free it with `dfn_model_free`).
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_IO` (cannot read `path`), `DFN_ERR_FORMAT`,
/// `DFN_ERR_UNSUPPORTED_VERSION`, `DFN_ERR_INVALID_ARG` (on Windows: `path` not UTF-8).
///
/// # Safety
/// `path` must be a NUL-terminated string; `out` must be valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_load_file(
    path: *const c_char,
    out: *mut *mut dfn_model,
) -> dfn_status {
    run("dfn_model_load_file", || {
        // SAFETY: the caller's contract above.
        let (path, out) = unsafe { (ptr::c_str(path, "path")?, ptr::out(out, "out")?) };
        #[cfg(unix)]
        let p = {
            use std::os::unix::ffi::OsStrExt;
            std::path::Path::new(std::ffi::OsStr::from_bytes(path.to_bytes()))
        };
        #[cfg(not(unix))]
        let p = std::path::Path::new(path.to_str().map_err(|_| {
            fail(
                dfn_status::DFN_ERR_INVALID_ARG,
                format_args!("argument 'path' is not valid UTF-8"),
            )
        })?);
        out.write(boxed(Model::load(p)?));
        Ok(())
    })
}

/// Parse and fully validate a model held in memory (`len` bytes at `bytes`; the bytes are
/// copied, so the buffer may be freed afterwards). On success stores a new handle in `*out`.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_FORMAT` (truncated, corrupted, inconsistent),
/// `DFN_ERR_UNSUPPORTED_VERSION`.
///
/// # Safety
/// `bytes` must be valid for reads of `len` bytes; `out` must be valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_load_bytes(
    bytes: *const u8,
    len: usize,
    out: *mut *mut dfn_model,
) -> dfn_status {
    run("dfn_model_load_bytes", || {
        // SAFETY: the caller's contract above.
        let (bytes, out) = unsafe { (ptr::slice(bytes, len, "bytes")?, ptr::out(out, "out")?) };
        out.write(boxed(Model::from_bytes(bytes)?));
        Ok(())
    })
}

/// Release a model handle. NULL is ignored. Characters made from the model stay valid.
///
/// # Safety
/// `model` must be NULL or a handle from `dfn_model_load_*` not freed before; it must not be
/// used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_free(model: *mut dfn_model) {
    // SAFETY: NULL or a live handle from its constructor (the caller's contract).
    unsafe { ptr::free_box(model) }
}

/// Store the number of joints of the model's canonical skeleton in `*count`.
///
/// # Safety
/// `model` must be a live model handle; `count` must be valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_joint_count(
    model: *const dfn_model,
    count: *mut usize,
) -> dfn_status {
    run("dfn_model_joint_count", || {
        // SAFETY: the caller's contract above.
        let (m, count) = unsafe { (arg(model, "model")?, out(count, "count")?) };
        count.write(m.inner.joint_count());
        Ok(())
    })
}

/// Copy the name of joint `index` (NUL-terminated UTF-8) into `buf` (`len` bytes), under the
/// string-copy rules of `dfn_last_error_message`. Joint names are the canonical ones
/// (`"Hips"`, `"LowerBack"`, ...), in joint order.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (index out of range),
/// `DFN_ERR_BUFFER_TOO_SMALL` (`*written` = size needed).
///
/// # Safety
/// `model` must be a live model handle; `buf` valid for writes of `len` bytes (or NULL with
/// `len` 0); `written` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_joint_name(
    model: *const dfn_model,
    index: usize,
    buf: *mut c_char,
    len: usize,
    written: *mut usize,
) -> dfn_status {
    run("dfn_model_joint_name", || {
        // SAFETY: the caller's contract above.
        let (m, written) = unsafe { (arg(model, "model")?, out(written, "written")?) };
        let names = &m.inner.skeleton().names;
        let name = names
            .get(index)
            .ok_or_else(|| index_out_of_range("joint", index, names.len()))?;
        // SAFETY: the caller's contract above.
        unsafe { copy_string_out(name, buf, len, written, "joint name") }
    })
}

/// Write the parent index of every joint into `parents` (`capacity` entries, at least the joint
/// count): `-1` for joint 0 (the hips), otherwise a smaller joint index.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_BUFFER_TOO_SMALL`.
///
/// # Safety
/// `model` must be a live model handle; `parents` valid for writes of `capacity` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_joint_parents(
    model: *const dfn_model,
    parents: *mut i32,
    capacity: usize,
) -> dfn_status {
    run("dfn_model_joint_parents", || {
        // SAFETY: the caller's contract above.
        let (m, buf) = unsafe {
            (
                arg(model, "model")?,
                ptr::slice_mut(parents, capacity, "parents")?,
            )
        };
        let p = &m.inner.skeleton().parents;
        let dst = buf
            .get_mut(..p.len())
            .ok_or_else(|| too_small("parents", "entries", p.len(), capacity))?;
        dst.copy_from_slice(p);
        Ok(())
    })
}

/// Write the rest pose into `joints` (`capacity` transforms, at least the joint count): per
/// joint, `translation` = bone offset in the parent's frame (metres; joint 0's is zero) and
/// `rotation` = rest local rotation. Use these offsets for the skeleton a pose is applied to:
/// posed local transforms (`dfn_character_pose`) carry the same offsets.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_BUFFER_TOO_SMALL`.
///
/// # Safety
/// `model` must be a live model handle; `joints` valid for writes of `capacity` transforms.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_rest_pose(
    model: *const dfn_model,
    joints: *mut dfn_transform,
    capacity: usize,
) -> dfn_status {
    run("dfn_model_rest_pose", || {
        // SAFETY: the caller's contract above.
        let (m, buf) = unsafe {
            (
                arg(model, "model")?,
                ptr::slice_mut(joints, capacity, "joints")?,
            )
        };
        let s = m.inner.skeleton();
        let dst = buf
            .get_mut(..s.len())
            .ok_or_else(|| too_small("joints", "transforms", s.len(), capacity))?;
        for ((d, o), r) in dst.iter_mut().zip(&s.offsets).zip(&s.rest_rotations) {
            *d = dfn_transform {
                rotation: *r,
                translation: *o,
            };
        }
        Ok(())
    })
}

/// Store the model's tick rate (ticks per second, e.g. 30) in `*rate_hz`.
///
/// # Safety
/// `model` must be a live model handle; `rate_hz` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_rate_hz(
    model: *const dfn_model,
    rate_hz: *mut f32,
) -> dfn_status {
    run("dfn_model_rate_hz", || {
        // SAFETY: the caller's contract above.
        let (m, rate) = unsafe { (arg(model, "model")?, out(rate_hz, "rate_hz")?) };
        rate.write(m.inner.rate_hz());
        Ok(())
    })
}

/// Store the number of seed states (starting states a character can be created from) in
/// `*count`.
///
/// # Safety
/// `model` must be a live model handle; `count` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_seed_state_count(
    model: *const dfn_model,
    count: *mut usize,
) -> dfn_status {
    run("dfn_model_seed_state_count", || {
        // SAFETY: the caller's contract above.
        let (m, count) = unsafe { (arg(model, "model")?, out(count, "count")?) };
        count.write(m.inner.seed_state_count());
        Ok(())
    })
}

/// Copy the name of seed state `index` into `buf` (`len` bytes), under the string-copy rules of
/// `dfn_last_error_message`.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_UNKNOWN_SEED_STATE` (index out of range),
/// `DFN_ERR_BUFFER_TOO_SMALL` (`*written` = size needed).
///
/// # Safety
/// `model` must be a live model handle; `buf` valid for writes of `len` bytes (or NULL with
/// `len` 0); `written` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_seed_state_name(
    model: *const dfn_model,
    index: usize,
    buf: *mut c_char,
    len: usize,
    written: *mut usize,
) -> dfn_status {
    run("dfn_model_seed_state_name", || {
        // SAFETY: the caller's contract above.
        let (m, written) = unsafe { (arg(model, "model")?, out(written, "written")?) };
        let name = m.inner.seed_state_names().nth(index).ok_or_else(|| {
            fail(
                dfn_status::DFN_ERR_UNKNOWN_SEED_STATE,
                format_args!(
                    "unknown seed state index {index} (the model has {} seed states)",
                    m.inner.seed_state_count()
                ),
            )
        })?;
        // SAFETY: the caller's contract above.
        unsafe { copy_string_out(name, buf, len, written, "seed state name") }
    })
}

/// Store the index of the seed state called `name` (NUL-terminated UTF-8) in `*index`.
///
/// Errors: `DFN_ERR_NULL`, `DFN_ERR_INVALID_ARG` (not UTF-8), `DFN_ERR_UNKNOWN_SEED_STATE`.
///
/// # Safety
/// `model` must be a live model handle; `name` a NUL-terminated string; `index` valid for a
/// write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_seed_state_index(
    model: *const dfn_model,
    name: *const c_char,
    index: *mut usize,
) -> dfn_status {
    run("dfn_model_seed_state_index", || {
        // SAFETY: the caller's contract above.
        let (m, name, index) = unsafe {
            (
                arg(model, "model")?,
                ptr::utf8(name, "name")?,
                out(index, "index")?,
            )
        };
        let i = m
            .inner
            .seed_state_index(name)
            .ok_or_else(|| unknown_seed_name(&m.inner, name))?;
        index.write(i);
        Ok(())
    })
}

/// The failure for an unknown seed-state name, listing the model's names.
pub(crate) fn unknown_seed_name(m: &Model, name: &str) -> Failure {
    struct Names<'a>(&'a Model);
    impl std::fmt::Display for Names<'_> {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            for (i, n) in self.0.seed_state_names().enumerate() {
                if i > 0 {
                    f.write_str(", ")?;
                }
                write!(f, "{n:?}")?;
            }
            Ok(())
        }
    }
    fail(
        dfn_status::DFN_ERR_UNKNOWN_SEED_STATE,
        format_args!("unknown seed state {name:?}; the model has: {}", Names(m)),
    )
}

/// Store the model's total number of parameters in `*count`.
///
/// # Safety
/// `model` must be a live model handle; `count` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_parameter_count(
    model: *const dfn_model,
    count: *mut usize,
) -> dfn_status {
    run("dfn_model_parameter_count", || {
        // SAFETY: the caller's contract above.
        let (m, count) = unsafe { (arg(model, "model")?, out(count, "count")?) };
        count.write(m.inner.parameter_count());
        Ok(())
    })
}

/// Store the model's fingerprint (a checksum of the exact file; snapshots carry it and are
/// only accepted by characters of the same model) in `*fingerprint`.
///
/// # Safety
/// `model` must be a live model handle; `fingerprint` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_fingerprint(
    model: *const dfn_model,
    fingerprint: *mut u64,
) -> dfn_status {
    run("dfn_model_fingerprint", || {
        // SAFETY: the caller's contract above.
        let (m, fp) = unsafe { (arg(model, "model")?, out(fingerprint, "fingerprint")?) };
        fp.write(m.inner.fingerprint());
        Ok(())
    })
}

/// Store the model's sampling scales (the noise scale of the future latent f and of the
/// current latent s at temperature 1; `dfn_character_set_temperature` multiplies both) in
/// `*future` and `*current`. A model file that states none samples the plain prior (1, 1).
///
/// # Safety
/// `model` must be a live model handle; `future` and `current` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_sampling(
    model: *const dfn_model,
    future: *mut f32,
    current: *mut f32,
) -> dfn_status {
    run("dfn_model_sampling", || {
        // SAFETY: the caller's contract above.
        let (m, f, c) = unsafe {
            (
                arg(model, "model")?,
                out(future, "future")?,
                out(current, "current")?,
            )
        };
        let s = m.inner.sampling();
        f.write(s.future);
        c.write(s.current);
        Ok(())
    })
}

/// Store the model's sampling scales for a character that is not directed (no velocity or
/// turn command and no steering reach it; docs/control.md, "Sampling by mode") in `*future`
/// and `*current`. The same as `dfn_model_sampling` for a file that states none, or a model
/// without control.
///
/// # Safety
/// `model` must be a live model handle; `future` and `current` valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dfn_model_free_sampling(
    model: *const dfn_model,
    future: *mut f32,
    current: *mut f32,
) -> dfn_status {
    run("dfn_model_free_sampling", || {
        // SAFETY: the caller's contract above.
        let (m, f, c) = unsafe {
            (
                arg(model, "model")?,
                out(future, "future")?,
                out(current, "current")?,
            )
        };
        let s = m.inner.free_sampling();
        f.write(s.future);
        c.write(s.current);
        Ok(())
    })
}

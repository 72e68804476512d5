//! The C ABI's failure surface: NULL for every pointer argument of every function, wrong buffer
//! sizes, misaligned pointers, bad model bytes, unknown seed states, bad numbers. Each call
//! returns its status and records a useful message (checked here), never crashes, writes no
//! output, and leaves the character usable.

mod common;

use common::*;
use dfn::*;
use dfn_status::*;
use std::ffi::{CString, c_char};
use std::ptr::{null, null_mut};

/// Assert a `DFN_ERR_NULL` naming the function and the argument.
#[track_caller]
fn null_arg(status: dfn_status, function: &str, arg: &str) {
    let msg = expect_err(status, DFN_ERR_NULL, &[]);
    assert!(
        msg.starts_with(&format!("{function}: ")),
        "{msg:?} should start with {function}"
    );
    assert!(
        msg.contains(&format!("argument '{arg}' is NULL")),
        "{msg:?} should name '{arg}'"
    );
}

struct Fixture {
    m: *mut dfn_model,
    c: *mut dfn_character,
    pose: Vec<dfn_transform>,
    snap: Vec<u8>,
}

impl Fixture {
    fn new() -> Fixture {
        let m = load(&tiny_bytes());
        let c = character(m, 1);
        let mut size = 0;
        // SAFETY: live character, valid out pointer.
        unsafe { dfn_character_snapshot_size(c, &mut size) };
        let mut snap = vec![0u8; size];
        let mut w = 0;
        // SAFETY: buffer of `size` bytes.
        let s = unsafe { dfn_character_snapshot(c, snap.as_mut_ptr(), size, &mut w) };
        assert_eq!(s, DFN_OK);
        Fixture {
            m,
            c,
            pose: vec![SENTINEL; 24],
            snap,
        }
    }

    /// The character's pose now (for "unchanged" checks).
    fn state(&self) -> Vec<dfn_transform> {
        let mut p = vec![SENTINEL; 24];
        let mut r = SENTINEL;
        // SAFETY: live character, 24-element buffer.
        let s = unsafe { dfn_character_pose(self.c, p.as_mut_ptr(), 24, &mut r) };
        assert_eq!(s, DFN_OK);
        p.push(r);
        p
    }

    /// The character still streams.
    fn still_works(&self) {
        let mut n = 0;
        // SAFETY: live character.
        let s = unsafe { dfn_character_advance(self.c, 0.05, &mut n) };
        assert_eq!(s, DFN_OK, "{}", last_error());
    }
}

impl Drop for Fixture {
    fn drop(&mut self) {
        // SAFETY: both handles are live and freed once.
        unsafe {
            dfn_character_free(self.c);
            dfn_model_free(self.m);
        }
    }
}

#[test]
fn null_for_every_pointer_argument_of_every_function() {
    let f = Fixture::new();
    let (m, c) = (f.m, f.c);
    let bytes = tiny_bytes();
    let name = CString::new("walk").unwrap();
    let path = CString::new("/nonexistent/x.dfn").unwrap();
    let mut pose = f.pose.clone();
    let pp = pose.as_mut_ptr();
    let mut root = SENTINEL;
    let mut out_m = null_mut();
    let mut out_c = null_mut();
    let mut sz = 0usize;
    let mut u32_ = 0u32;
    let mut i32_ = 0i32;
    let mut u64_ = 0u64;
    let mut f32_ = 0f32;
    let mut f64_ = 0f64;
    let mut i32s = [0i32; 24];
    let mut xyz = [0f32; 72];
    let mut buf = [0u8; 64];
    let bp: *mut c_char = buf.as_mut_ptr().cast();
    let mut snap = f.snap.clone();
    let (rot, hips) = ([0.0f32, 0.0, 0.0, 1.0].repeat(24), [0.0f32, 0.9, 0.0]);
    let np = null_mut();
    // SAFETY: for the whole block: every non-NULL pointer is valid for what the header requires.
    unsafe {
        // Model loading.
        null_arg(
            dfn_model_load_file(null(), &mut out_m),
            "dfn_model_load_file",
            "path",
        );
        null_arg(
            dfn_model_load_file(path.as_ptr(), np),
            "dfn_model_load_file",
            "out",
        );
        null_arg(
            dfn_model_load_bytes(null(), 5, &mut out_m),
            "dfn_model_load_bytes",
            "bytes",
        );
        null_arg(
            dfn_model_load_bytes(null(), 0, &mut out_m),
            "dfn_model_load_bytes",
            "bytes",
        );
        null_arg(
            dfn_model_load_bytes(bytes.as_ptr(), bytes.len(), np),
            "dfn_model_load_bytes",
            "out",
        );
        assert!(out_m.is_null(), "no handle on failure");
        // Model queries.
        let fname = "dfn_model_joint_count";
        null_arg(dfn_model_joint_count(null(), &mut sz), fname, "model");
        null_arg(dfn_model_joint_count(m, null_mut()), fname, "count");
        let fname = "dfn_model_joint_name";
        null_arg(
            dfn_model_joint_name(null(), 0, bp, 64, &mut sz),
            fname,
            "model",
        );
        null_arg(
            dfn_model_joint_name(m, 0, bp, 64, null_mut()),
            fname,
            "written",
        );
        null_arg(
            dfn_model_joint_name(m, 0, null_mut(), 64, &mut sz),
            fname,
            "buf",
        );
        let fname = "dfn_model_joint_parents";
        null_arg(
            dfn_model_joint_parents(null(), i32s.as_mut_ptr(), 24),
            fname,
            "model",
        );
        null_arg(dfn_model_joint_parents(m, null_mut(), 24), fname, "parents");
        let fname = "dfn_model_rest_pose";
        null_arg(dfn_model_rest_pose(null(), pp, 24), fname, "model");
        null_arg(dfn_model_rest_pose(m, null_mut(), 24), fname, "joints");
        let fname = "dfn_model_rate_hz";
        null_arg(dfn_model_rate_hz(null(), &mut f32_), fname, "model");
        null_arg(dfn_model_rate_hz(m, null_mut()), fname, "rate_hz");
        let fname = "dfn_model_seed_state_count";
        null_arg(dfn_model_seed_state_count(null(), &mut sz), fname, "model");
        null_arg(dfn_model_seed_state_count(m, null_mut()), fname, "count");
        let fname = "dfn_model_seed_state_name";
        null_arg(
            dfn_model_seed_state_name(null(), 0, bp, 64, &mut sz),
            fname,
            "model",
        );
        null_arg(
            dfn_model_seed_state_name(m, 0, bp, 64, null_mut()),
            fname,
            "written",
        );
        null_arg(
            dfn_model_seed_state_name(m, 0, null_mut(), 64, &mut sz),
            fname,
            "buf",
        );
        let fname = "dfn_model_seed_state_index";
        null_arg(
            dfn_model_seed_state_index(null(), name.as_ptr(), &mut sz),
            fname,
            "model",
        );
        null_arg(
            dfn_model_seed_state_index(m, null(), &mut sz),
            fname,
            "name",
        );
        null_arg(
            dfn_model_seed_state_index(m, name.as_ptr(), null_mut()),
            fname,
            "index",
        );
        let fname = "dfn_model_parameter_count";
        null_arg(dfn_model_parameter_count(null(), &mut sz), fname, "model");
        null_arg(dfn_model_parameter_count(m, null_mut()), fname, "count");
        let fname = "dfn_model_fingerprint";
        null_arg(dfn_model_fingerprint(null(), &mut u64_), fname, "model");
        null_arg(dfn_model_fingerprint(m, null_mut()), fname, "fingerprint");
        let fname = "dfn_model_sampling";
        let mut f32_ = 0.0f32;
        let mut f32b = 0.0f32;
        null_arg(
            dfn_model_sampling(null(), &mut f32_, &mut f32b),
            fname,
            "model",
        );
        null_arg(
            dfn_model_sampling(m, null_mut(), &mut f32b),
            fname,
            "future",
        );
        null_arg(
            dfn_model_sampling(m, &mut f32_, null_mut()),
            fname,
            "current",
        );
        let fname = "dfn_model_style_guidance";
        null_arg(dfn_model_style_guidance(null(), &mut f32_), fname, "model");
        null_arg(dfn_model_style_guidance(m, null_mut()), fname, "guidance");
        let fname = "dfn_model_free_sampling";
        null_arg(
            dfn_model_free_sampling(null(), &mut f32_, &mut f32b),
            fname,
            "model",
        );
        null_arg(
            dfn_model_free_sampling(m, null_mut(), &mut f32b),
            fname,
            "future",
        );
        null_arg(
            dfn_model_free_sampling(m, &mut f32_, null_mut()),
            fname,
            "current",
        );
        // Character creation.
        let fname = "dfn_character_options_default";
        null_arg(dfn_character_options_default(null_mut()), fname, "options");
        let fname = "dfn_character_new";
        let o = options(0, 1);
        null_arg(dfn_character_new(null(), &o, &mut out_c), fname, "model");
        null_arg(dfn_character_new(m, null(), &mut out_c), fname, "options");
        null_arg(dfn_character_new(m, &o, null_mut()), fname, "out");
        // A prefix needs both arrays.
        let (r, h) = (rot.as_ptr(), hips.as_ptr());
        let mut po = options(0, 1);
        po.prefix_frames = 1;
        po.prefix_rotations = r;
        null_arg(
            dfn_character_new(m, &po, &mut out_c),
            fname,
            "options.prefix_hips",
        );
        po.prefix_rotations = null();
        po.prefix_hips = h;
        null_arg(
            dfn_character_new(m, &po, &mut out_c),
            fname,
            "options.prefix_rotations",
        );
        assert!(out_c.is_null(), "no handle on failure");
        // The character's functions.
        null_arg(
            dfn_character_reset(null_mut(), 0, 1),
            "dfn_character_reset",
            "character",
        );
        let fname = "dfn_character_prime";
        null_arg(
            dfn_character_prime(null_mut(), r, h, 1, 1),
            fname,
            "character",
        );
        null_arg(dfn_character_prime(c, null(), h, 1, 1), fname, "rotations");
        null_arg(dfn_character_prime(c, r, null(), 1, 1), fname, "hips");
        let fname = "dfn_character_advance";
        null_arg(
            dfn_character_advance(null_mut(), 0.1, &mut u32_),
            fname,
            "character",
        );
        null_arg(
            dfn_character_advance(c, 0.1, null_mut()),
            fname,
            "ticks_run",
        );
        null_arg(
            dfn_character_tick(null_mut()),
            "dfn_character_tick",
            "character",
        );
        let fname = "dfn_character_alpha";
        null_arg(dfn_character_alpha(null(), &mut f32_), fname, "character");
        null_arg(dfn_character_alpha(c, null_mut()), fname, "alpha");
        let fname = "dfn_character_tick_seconds";
        null_arg(
            dfn_character_tick_seconds(null(), &mut f64_),
            fname,
            "character",
        );
        null_arg(dfn_character_tick_seconds(c, null_mut()), fname, "seconds");
        let fname = "dfn_character_ticks";
        null_arg(dfn_character_ticks(null(), &mut u64_), fname, "character");
        null_arg(dfn_character_ticks(c, null_mut()), fname, "ticks");
        let fname = "dfn_character_fault_ticks";
        null_arg(
            dfn_character_fault_ticks(null(), &mut u64_),
            fname,
            "character",
        );
        null_arg(dfn_character_fault_ticks(c, null_mut()), fname, "ticks");
        let fname = "dfn_character_joint_count";
        null_arg(
            dfn_character_joint_count(null(), &mut sz),
            fname,
            "character",
        );
        null_arg(dfn_character_joint_count(c, null_mut()), fname, "count");
        let fname = "dfn_character_pose";
        null_arg(
            dfn_character_pose(null(), pp, 24, &mut root),
            fname,
            "character",
        );
        null_arg(
            dfn_character_pose(c, null_mut(), 24, &mut root),
            fname,
            "joints",
        );
        null_arg(dfn_character_pose(c, pp, 24, null_mut()), fname, "root");
        let fname = "dfn_character_interpolated_pose";
        null_arg(
            dfn_character_interpolated_pose(null(), 0.5, pp, 24, &mut root),
            fname,
            "character",
        );
        null_arg(
            dfn_character_interpolated_pose(c, 0.5, null_mut(), 24, &mut root),
            fname,
            "joints",
        );
        null_arg(
            dfn_character_interpolated_pose(c, 0.5, pp, 24, null_mut()),
            fname,
            "root",
        );
        let fname = "dfn_character_world_positions";
        null_arg(
            dfn_character_world_positions(null(), xyz.as_mut_ptr(), 24),
            fname,
            "character",
        );
        null_arg(
            dfn_character_world_positions(c, null_mut(), 24),
            fname,
            "xyz",
        );
        let fname = "dfn_character_temperature";
        null_arg(
            dfn_character_temperature(null(), &mut f32_),
            fname,
            "character",
        );
        null_arg(
            dfn_character_temperature(c, null_mut()),
            fname,
            "temperature",
        );
        let fname = "dfn_character_sampling";
        let mut f32b = 0.0f32;
        null_arg(
            dfn_character_sampling(null(), &mut f32_, &mut f32b),
            fname,
            "character",
        );
        null_arg(
            dfn_character_sampling(c, null_mut(), &mut f32b),
            fname,
            "future",
        );
        null_arg(
            dfn_character_sampling(c, &mut f32_, null_mut()),
            fname,
            "current",
        );
        let fname = "dfn_character_set_temperature";
        null_arg(
            dfn_character_set_temperature(null_mut(), 1.0),
            fname,
            "character",
        );
        let fname = "dfn_character_foot_lock";
        null_arg(
            dfn_character_foot_lock(null(), &mut i32_),
            fname,
            "character",
        );
        null_arg(dfn_character_foot_lock(c, null_mut()), fname, "enabled");
        let fname = "dfn_character_set_foot_lock";
        null_arg(
            dfn_character_set_foot_lock(null_mut(), 1),
            fname,
            "character",
        );
        let fname = "dfn_character_foot_pinned";
        null_arg(
            dfn_character_foot_pinned(null(), 0, &mut i32_),
            fname,
            "character",
        );
        null_arg(dfn_character_foot_pinned(c, 0, null_mut()), fname, "pinned");
        let fname = "dfn_character_max_ticks_per_advance";
        null_arg(
            dfn_character_max_ticks_per_advance(null(), &mut u32_),
            fname,
            "character",
        );
        null_arg(
            dfn_character_max_ticks_per_advance(c, null_mut()),
            fname,
            "max_ticks",
        );
        let fname = "dfn_character_set_max_ticks_per_advance";
        null_arg(
            dfn_character_set_max_ticks_per_advance(null_mut(), 3),
            fname,
            "character",
        );
        let fname = "dfn_character_snapshot_size";
        null_arg(
            dfn_character_snapshot_size(null(), &mut sz),
            fname,
            "character",
        );
        null_arg(dfn_character_snapshot_size(c, null_mut()), fname, "size");
        let fname = "dfn_character_snapshot";
        let (sp, sl) = (snap.as_mut_ptr(), snap.len());
        null_arg(
            dfn_character_snapshot(null(), sp, sl, &mut sz),
            fname,
            "character",
        );
        null_arg(
            dfn_character_snapshot(c, null_mut(), sl, &mut sz),
            fname,
            "buf",
        );
        null_arg(
            dfn_character_snapshot(c, sp, sl, null_mut()),
            fname,
            "written",
        );
        let fname = "dfn_character_restore";
        null_arg(
            dfn_character_restore(null_mut(), sp, sl),
            fname,
            "character",
        );
        null_arg(dfn_character_restore(c, null(), sl), fname, "bytes");
        // The error-message function reports NULL without recording anything.
        let before = last_error();
        assert_eq!(dfn_last_error_message(bp, 64, null_mut()), DFN_ERR_NULL);
        assert_eq!(
            dfn_last_error_message(null_mut(), 64, &mut sz),
            DFN_ERR_NULL
        );
        assert_eq!(last_error(), before);
        // The free functions ignore NULL.
        dfn_model_free(null_mut());
        dfn_character_free(null_mut());
    }
    // No output was written by any failing call.
    assert!(pose.iter().all(|t| *t == SENTINEL));
    assert_eq!(root, SENTINEL);
    assert_eq!((sz, u32_, u64_, f32_, f64_), (0, 0, 0, 0.0, 0.0));
    assert_eq!(snap, f.snap);
    f.still_works();
}

#[test]
fn buffers_that_are_too_small() {
    let f = Fixture::new();
    let (m, c) = (f.m, f.c);
    let before = f.state();
    let mut pose = vec![SENTINEL; 24];
    let mut root = SENTINEL;
    let mut xyz = [7.0f32; 72];
    let mut parents = [7i32; 24];
    let mut snap = vec![7u8; f.snap.len()];
    let mut w = 12345usize;
    // SAFETY: for the whole block: every buffer is at least as large as the length passed.
    unsafe {
        let p = pose.as_mut_ptr();
        let s = dfn_character_pose(c, p, 23, &mut root);
        expect_err(
            s,
            DFN_ERR_BUFFER_TOO_SMALL,
            &["dfn_character_pose", "'joints'", "23", "24"],
        );
        let s = dfn_character_pose(c, p, 0, &mut root);
        expect_err(
            s,
            DFN_ERR_BUFFER_TOO_SMALL,
            &["holds 0 transforms, needs 24"],
        );
        let s = dfn_character_interpolated_pose(c, 0.5, p, 3, &mut root);
        expect_err(
            s,
            DFN_ERR_BUFFER_TOO_SMALL,
            &[
                "dfn_character_interpolated_pose",
                "buffer too small: needs 24, got 3",
            ],
        );
        let s = dfn_character_world_positions(c, xyz.as_mut_ptr(), 23);
        expect_err(
            s,
            DFN_ERR_BUFFER_TOO_SMALL,
            &["'xyz' holds 23 joint positions, needs 24"],
        );
        let s = dfn_model_joint_parents(m, parents.as_mut_ptr(), 1);
        expect_err(
            s,
            DFN_ERR_BUFFER_TOO_SMALL,
            &["'parents' holds 1 entries, needs 24"],
        );
        let s = dfn_model_rest_pose(m, p, 10);
        expect_err(
            s,
            DFN_ERR_BUFFER_TOO_SMALL,
            &["dfn_model_rest_pose", "needs 24"],
        );
        let n = snap.len();
        let s = dfn_character_snapshot(c, snap.as_mut_ptr(), n - 1, &mut w);
        let needle = format!("buffer too small: needs {n}, got {}", n - 1);
        expect_err(
            s,
            DFN_ERR_BUFFER_TOO_SMALL,
            &["dfn_character_snapshot", &needle],
        );
        let s = dfn_character_snapshot(c, snap.as_mut_ptr(), 0, &mut w);
        expect_err(s, DFN_ERR_BUFFER_TOO_SMALL, &["got 0"]);
        assert_eq!(w, 12345, "written is only set on success");
        // Restore wants exactly a snapshot's length.
        for len in [0, 7, 8, n - 1] {
            let s = dfn_character_restore(c, f.snap.as_ptr(), len);
            expect_err(
                s,
                DFN_ERR_SNAPSHOT,
                &[&format!(
                    "{len} bytes, this character's snapshots are {n} bytes"
                )],
            );
        }
        let longer = [f.snap.clone(), vec![0]].concat();
        let s = dfn_character_restore(c, longer.as_ptr(), n + 1);
        expect_err(
            s,
            DFN_ERR_SNAPSHOT,
            &["dfn_character_restore", &format!("{} bytes", n + 1)],
        );
        // Names: the size needed comes back in `written`, with a truncated prefix.
        let mut small = [7u8; 4];
        let s = dfn_model_seed_state_name(m, 0, small.as_mut_ptr().cast(), 4, &mut w);
        expect_err(
            s,
            DFN_ERR_BUFFER_TOO_SMALL,
            &["seed state name needs 5 bytes, got 4"],
        );
        assert_eq!(w, 5);
        assert_eq!(&small, b"idl\0");
        let s = dfn_model_joint_name(m, 0, null_mut(), 0, &mut w);
        expect_err(
            s,
            DFN_ERR_BUFFER_TOO_SMALL,
            &["joint name needs 5 bytes, got 0"],
        );
        assert_eq!(w, 5);
    }
    assert!(pose.iter().all(|t| *t == SENTINEL));
    assert_eq!(root, SENTINEL);
    assert!(xyz.iter().all(|v| *v == 7.0));
    assert!(parents.iter().all(|v| *v == 7));
    assert!(snap.iter().all(|v| *v == 7));
    assert_eq!(f.state(), before, "the character is unchanged");
    f.still_works();
}

#[test]
fn misaligned_pointers_are_rejected() {
    let f = Fixture::new();
    let mut raw = vec![0u8; 28 * 25 + 4];
    let mut root = SENTINEL;
    let mut words = [0u64; 4];
    // SAFETY: the misaligned pointers are rejected before any access.
    unsafe {
        let p = raw.as_mut_ptr().add(1).cast::<dfn_transform>();
        let s = dfn_character_pose(f.c, p, 24, &mut root);
        expect_err(
            s,
            DFN_ERR_INVALID_ARG,
            &["argument 'joints' is not aligned to 4 bytes"],
        );
        let q = words.as_mut_ptr().cast::<u8>().add(2).cast::<u32>();
        let s = dfn_character_advance(f.c, 0.1, q);
        expect_err(s, DFN_ERR_INVALID_ARG, &["'ticks_run' is not aligned"]);
        let bad = (f.c as *mut u8).add(1).cast::<dfn_character>();
        let s = dfn_character_tick(bad);
        expect_err(s, DFN_ERR_INVALID_ARG, &["'character' is not aligned"]);
    }
    f.still_works();
}

#[test]
fn bad_model_bytes_are_rejected_with_their_reason() {
    let good = tiny_bytes();
    let load_err = |bytes: &[u8]| {
        let mut m = null_mut();
        // SAFETY: a valid slice and out pointer.
        let s = unsafe { dfn_model_load_bytes(bytes.as_ptr(), bytes.len(), &mut m) };
        assert!(m.is_null(), "no handle on failure");
        (s, last_error())
    };
    // Truncated at several lengths.
    for len in [0, 7, 8, 39, 40, 100, good.len() / 2, good.len() - 1] {
        let (s, msg) = load_err(&good[..len]);
        assert_eq!(s, DFN_ERR_FORMAT, "len {len}: {msg}");
        assert!(msg.starts_with("dfn_model_load_bytes: "), "{msg}");
        assert!(
            msg.contains("model file truncated or corrupted: needs "),
            "len {len}: {msg}"
        );
        assert!(msg.ends_with(&format!("has {len}")), "len {len}: {msg}");
    }
    // A flipped bit in the magic, the version, the reserved field, the manifest length, the
    // manifest, the blob and the checksum: corruption (the checksum is verified before the
    // header is interpreted).
    let flipped = |at: usize| {
        let mut b = good.clone();
        b[at] ^= 0x40;
        load_err(&b)
    };
    for at in [
        0,
        8,
        12,
        16,
        45,
        good.len() / 2,
        good.len() - 20,
        good.len() - 1,
    ] {
        let (s, msg) = flipped(at);
        assert_eq!(s, DFN_ERR_FORMAT, "{msg}");
        assert!(
            msg.contains("model file corrupted: checksum"),
            "byte {at}: {msg}"
        );
    }
    // A flipped bit in a size field: truncated or corrupted.
    for at in [24 + 1, 32 + 3] {
        let (s, msg) = flipped(at);
        assert_eq!(s, DFN_ERR_FORMAT, "{msg}");
        assert!(msg.contains("corrupted"), "byte {at}: {msg}");
    }
    // Another format version (an intact file: its checksum matches).
    let mut v4 = good.clone();
    v4[8] = 4;
    let n = v4.len();
    let sum = dfn_rt::model::checksum(&v4[..n - 8]);
    v4[n - 8..].copy_from_slice(&sum.to_le_bytes());
    let (s, msg) = load_err(&v4);
    assert_eq!(s, DFN_ERR_UNSUPPORTED_VERSION);
    assert!(msg.contains("version 4 is not supported"), "{msg}");
    // Not a model at all.
    let (s, msg) = load_err(b"hello, world; this is not a model file at all, not even close");
    assert_eq!(s, DFN_ERR_FORMAT);
    assert!(msg.contains("bad magic"), "{msg}");
    // A missing file: DFN_ERR_IO with the path in the message.
    let path = CString::new("/nonexistent/dir/model.dfn").unwrap();
    let mut m = null_mut();
    // SAFETY: NUL-terminated path, valid out pointer.
    let s = unsafe { dfn_model_load_file(path.as_ptr(), &mut m) };
    expect_err(
        s,
        DFN_ERR_IO,
        &[
            "dfn_model_load_file: cannot read model file",
            "/nonexistent/dir/model.dfn",
        ],
    );
    assert!(m.is_null());
}

#[test]
fn unknown_seed_states() {
    let f = Fixture::new();
    let mut out = null_mut();
    let jump = CString::new("jump").unwrap();
    let mut i = 99usize;
    // SAFETY: for the whole block: live handles, valid pointers.
    unsafe {
        let mut named = options(0, 1);
        named.seed_state_name = jump.as_ptr();
        let s = dfn_character_new(f.m, &named, &mut out);
        expect_err(
            s,
            DFN_ERR_UNKNOWN_SEED_STATE,
            &["dfn_character_new: unknown seed state \"jump\"; the model has: \"idle\", \"walk\""],
        );
        let s = dfn_model_seed_state_index(f.m, jump.as_ptr(), &mut i);
        expect_err(
            s,
            DFN_ERR_UNKNOWN_SEED_STATE,
            &["unknown seed state \"jump\""],
        );
        assert_eq!(i, 99);
        let s = dfn_character_new(f.m, &options(2, 1), &mut out);
        expect_err(
            s,
            DFN_ERR_UNKNOWN_SEED_STATE,
            &["dfn_character_new: unknown seed state index 2 (the model has 2 seed states)"],
        );
        assert!(out.is_null());
        let s = dfn_character_reset(f.c, usize::MAX, 1);
        expect_err(
            s,
            DFN_ERR_UNKNOWN_SEED_STATE,
            &["dfn_character_reset", "index 18446744073709551615"],
        );
        let mut buf = [0u8; 16];
        let s = dfn_model_seed_state_name(f.m, 5, buf.as_mut_ptr().cast(), 16, &mut i);
        expect_err(s, DFN_ERR_UNKNOWN_SEED_STATE, &["index 5"]);
        let s = dfn_model_joint_name(f.m, 24, buf.as_mut_ptr().cast(), 16, &mut i);
        expect_err(
            s,
            DFN_ERR_INVALID_ARG,
            &["joint index 24 is out of range (the model has 24)"],
        );
        // Not UTF-8.
        let bad = [0xffu8, 0xfe, 0];
        named.seed_state_name = bad.as_ptr().cast();
        let s = dfn_character_new(f.m, &named, &mut out);
        expect_err(
            s,
            DFN_ERR_INVALID_ARG,
            &["argument 'options.seed_state_name' is not valid UTF-8"],
        );
        assert!(out.is_null());
    }
    f.still_works();
}

#[test]
fn bad_numbers() {
    let f = Fixture::new();
    let c = f.c;
    let before = f.state();
    let mut n = 77u32;
    let mut pose = vec![SENTINEL; 24];
    let mut root = SENTINEL;
    // SAFETY: for the whole block: live character, valid pointers.
    unsafe {
        for dt in [-1e-9, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let s = dfn_character_advance(c, dt, &mut n);
            expect_err(
                s,
                DFN_ERR_INVALID_ARG,
                &["dfn_character_advance: invalid argument: dt must be finite and >= 0"],
            );
        }
        assert_eq!(n, 77, "ticks_run is only written on success");
        for a in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let s = dfn_character_interpolated_pose(c, a, pose.as_mut_ptr(), 24, &mut root);
            expect_err(s, DFN_ERR_INVALID_ARG, &["alpha must be finite"]);
        }
        for t in [f32::NAN, -0.1, 10.5, f32::INFINITY] {
            let s = dfn_character_set_temperature(c, t);
            expect_err(
                s,
                DFN_ERR_INVALID_ARG,
                &["temperature must be finite and within 0..=10"],
            );
        }
        for cap in [0, 100_001] {
            let s = dfn_character_set_max_ticks_per_advance(c, cap);
            expect_err(
                s,
                DFN_ERR_INVALID_ARG,
                &["max ticks per advance must be within 1..=100000"],
            );
        }
    }
    assert!(pose.iter().all(|t| *t == SENTINEL));
    assert_eq!(f.state(), before);
    f.still_works();
}

#[test]
fn bad_character_options() {
    let f = Fixture::new();
    let mut out = null_mut();
    // SAFETY: for the whole block: a live model, valid options and out pointers.
    unsafe {
        for t in [f32::NAN, -0.1, 10.5, f32::INFINITY] {
            let mut o = options(0, 1);
            o.temperature = t;
            let s = dfn_character_new(f.m, &o, &mut out);
            expect_err(
                s,
                DFN_ERR_INVALID_ARG,
                &[
                    "dfn_character_new: invalid argument: temperature must be finite and within 0..=10",
                ],
            );
        }
        for cap in [0, 100_001, u32::MAX] {
            let mut o = options(0, 1);
            o.max_ticks_per_advance = cap;
            let s = dfn_character_new(f.m, &o, &mut out);
            expect_err(
                s,
                DFN_ERR_INVALID_ARG,
                &[
                    "dfn_character_new: invalid argument: max ticks per advance must be within 1..=100000",
                ],
            );
        }
        // A misaligned options pointer.
        let o = [options(0, 1); 2];
        let bad = o
            .as_ptr()
            .cast::<u8>()
            .add(1)
            .cast::<dfn_character_options>();
        let s = dfn_character_new(f.m, bad, &mut out);
        expect_err(s, DFN_ERR_INVALID_ARG, &["'options' is not aligned"]);
        let mut o = options(0, 1);
        let bad = (&mut o as *mut dfn_character_options)
            .cast::<u8>()
            .add(1)
            .cast::<dfn_character_options>();
        let s = dfn_character_options_default(bad);
        expect_err(s, DFN_ERR_INVALID_ARG, &["'options' is not aligned"]);
    }
    assert!(out.is_null(), "no handle on failure");
    f.still_works();
}

#[test]
fn bad_prefixes() {
    let f = Fixture::new();
    let before = f.state();
    let frames = 6;
    let rot = [0.0f32, 0.0, 0.0, 1.0].repeat(24 * frames);
    let hips: Vec<f32> = (0..frames)
        .flat_map(|i| [0.0, 0.9, i as f32 * 0.04])
        .collect();
    let mut out = null_mut();
    // SAFETY: for the whole block: live handles; arrays hold `frames` frames.
    unsafe {
        let s = dfn_character_prime(f.c, rot.as_ptr(), hips.as_ptr(), 0, 1);
        expect_err(
            s,
            DFN_ERR_INVALID_ARG,
            &["dfn_character_prime", "at least one frame"],
        );
        let mut h = hips.clone();
        h[3 * 4 + 1] = f32::NAN;
        let s = dfn_character_prime(f.c, rot.as_ptr(), h.as_ptr(), frames, 1);
        expect_err(
            s,
            DFN_ERR_NON_FINITE,
            &["prefix hips positions holds a non-finite or degenerate value at index 4"],
        );
        let mut r = rot.clone();
        r[(2 * 24 + 5) * 4..(2 * 24 + 6) * 4].fill(0.0);
        let s = dfn_character_prime(f.c, r.as_ptr(), hips.as_ptr(), frames, 1);
        expect_err(s, DFN_ERR_NON_FINITE, &["prefix rotations", "index 2"]);
        r[7] = f32::INFINITY;
        let mut po = options(0, 1);
        po.prefix_rotations = r.as_ptr();
        po.prefix_hips = hips.as_ptr();
        po.prefix_frames = frames;
        let s = dfn_character_new(f.m, &po, &mut out);
        expect_err(s, DFN_ERR_NON_FINITE, &["dfn_character_new", "index 0"]);
        assert!(out.is_null());
        po.prefix_rotations = rot.as_ptr();
        po.prefix_frames = 0;
        let s = dfn_character_new(f.m, &po, &mut out);
        expect_err(
            s,
            DFN_ERR_INVALID_ARG,
            &["dfn_character_new", "at least one frame"],
        );
        // A name and a prefix at once.
        let walk = CString::new("walk").unwrap();
        po.prefix_frames = frames;
        po.seed_state_name = walk.as_ptr();
        let s = dfn_character_new(f.m, &po, &mut out);
        expect_err(
            s,
            DFN_ERR_INVALID_ARG,
            &[
                "dfn_character_new: invalid",
                "both a seed state name and a prefix",
            ],
        );
        assert!(out.is_null());
        // More frames than DFN_MAX_PREFIX_FRAMES are rejected with the numbers, before any
        // read (the arrays need not exist).
        assert_eq!(DFN_MAX_PREFIX_FRAMES, 65_536);
        for n in [DFN_MAX_PREFIX_FRAMES + 1, usize::MAX / 8, usize::MAX] {
            let s = dfn_character_prime(f.c, rot.as_ptr(), hips.as_ptr(), n, 1);
            expect_err(
                s,
                DFN_ERR_INVALID_ARG,
                &[
                    "dfn_character_prime: argument 'frames' is ",
                    &format!("{n}, more than DFN_MAX_PREFIX_FRAMES (65536)"),
                ],
            );
            po.seed_state_name = null();
            po.prefix_frames = n;
            let s = dfn_character_new(f.m, &po, &mut out);
            expect_err(
                s,
                DFN_ERR_INVALID_ARG,
                &[&format!(
                    "dfn_character_new: argument 'options.prefix_frames' is {n}, more than \
                     DFN_MAX_PREFIX_FRAMES (65536)"
                )],
            );
            assert!(out.is_null());
        }
    }
    assert_eq!(
        f.state(),
        before,
        "a rejected prefix leaves the character unchanged"
    );
    f.still_works();
}

#[test]
fn bad_snapshots() {
    let f = Fixture::new();
    let n = f.snap.len();
    let before = f.state();
    let restore = |b: &[u8]| {
        // SAFETY: live character, valid slice.
        unsafe { dfn_character_restore(f.c, b.as_ptr(), b.len()) }
    };
    let mut b = f.snap.clone();
    b[0] ^= 1;
    expect_err(restore(&b), DFN_ERR_SNAPSHOT, &["bad magic"]);
    // A wrong length says what was expected and what was given.
    for len in [0, 10, n - 1] {
        expect_err(
            restore(&f.snap[..len]),
            DFN_ERR_SNAPSHOT,
            &[&format!(
                "dfn_character_restore: invalid snapshot: {len} bytes, this character's \
                 snapshots are {n} bytes"
            )],
        );
    }
    let mut long = f.snap.clone();
    long.push(0);
    expect_err(
        restore(&long),
        DFN_ERR_SNAPSHOT,
        &[&format!(
            "{} bytes, this character's snapshots are {n} bytes",
            n + 1
        )],
    );
    let mut b = f.snap.clone();
    b[n / 2] ^= 1;
    expect_err(
        restore(&b),
        DFN_ERR_SNAPSHOT,
        &["dfn_character_restore: invalid snapshot: checksum mismatch"],
    );
    // A snapshot of a character of another model with the same sizes.
    let other_bytes = dfn_rt::fixture::model_bytes(
        dfn_rt::fixture::tiny_dims(),
        &dfn_rt::fixture::Hidden::tiny(),
        &["idle", "walk"],
        2,
    );
    let om = load(&other_bytes);
    let oc = character(om, 1);
    let mut os = vec![0u8; n];
    let mut w = 0;
    // SAFETY: live handles, buffer of `n` bytes (same dims, same size); freed once.
    unsafe {
        assert_eq!(
            dfn_character_snapshot(oc, os.as_mut_ptr(), n, &mut w),
            DFN_OK
        );
        expect_err(restore(&os), DFN_ERR_SNAPSHOT, &["another model"]);
        dfn_character_free(oc);
        dfn_model_free(om);
    }
    assert_eq!(
        f.state(),
        before,
        "rejected snapshots leave the character unchanged"
    );
    assert_eq!(restore(&f.snap), DFN_OK);
    f.still_works();
}

/// A character of the controllable fixture with a control and a steering set.
struct ControlFixture {
    m: *mut dfn_model,
    c: *mut dfn_character,
}

impl ControlFixture {
    fn new() -> ControlFixture {
        let m = load(&control_bytes());
        let c = character(m, 1);
        let k = dfn_control {
            style: 1,
            has_velocity: 1,
            velocity: [0.0, 1.0],
            has_turn: 1,
            turn: 0.2,
        };
        // SAFETY: live character, valid pointer.
        unsafe {
            assert_eq!(dfn_character_set_control(c, &k), DFN_OK);
            assert_eq!(dfn_character_steer_toward(c, 1.0, 2.0, 1.0), DFN_OK);
        }
        ControlFixture { m, c }
    }

    /// The complete state: snapshot bytes, control and steering.
    fn state(&self) -> (Vec<u8>, dfn_control, dfn_steering) {
        let mut size = 0;
        let mut w = 0;
        let mut k = dfn_control::default();
        let mut s = dfn_steering {
            kind: 9,
            xz: [0.0; 2],
            speed: 0.0,
        };
        // SAFETY: live character; buffers as sized.
        unsafe {
            assert_eq!(dfn_character_snapshot_size(self.c, &mut size), DFN_OK);
            let mut b = vec![0u8; size];
            assert_eq!(
                dfn_character_snapshot(self.c, b.as_mut_ptr(), size, &mut w),
                DFN_OK
            );
            assert_eq!(dfn_character_control(self.c, &mut k), DFN_OK);
            assert_eq!(dfn_character_steering(self.c, &mut s), DFN_OK);
            (b, k, s)
        }
    }
}

impl Drop for ControlFixture {
    fn drop(&mut self) {
        // SAFETY: both handles are live and freed once.
        unsafe {
            dfn_character_free(self.c);
            dfn_model_free(self.m);
        }
    }
}

#[test]
fn null_for_every_pointer_argument_of_the_control_functions() {
    let f = ControlFixture::new();
    let (m, c) = (f.m, f.c);
    let before = f.state();
    let name = CString::new("walk").unwrap();
    let k = dfn_control::default();
    let mut ko = dfn_control {
        style: 42,
        ..Default::default()
    };
    let mut so = dfn_steering {
        kind: 42,
        xz: [0.0; 2],
        speed: 0.0,
    };
    let mut sz = 0usize;
    let mut two = [7.0f32; 2];
    let mut two_b = [7.0f32; 2];
    let mut buf = [0u8; 64];
    let bp: *mut c_char = buf.as_mut_ptr().cast();
    // SAFETY: for the whole block: every non-NULL pointer is valid for what the header requires.
    unsafe {
        let fname = "dfn_model_style_count";
        null_arg(dfn_model_style_count(null(), &mut sz), fname, "model");
        null_arg(dfn_model_style_count(m, null_mut()), fname, "count");
        let fname = "dfn_model_style_name";
        null_arg(
            dfn_model_style_name(null(), 0, bp, 64, &mut sz),
            fname,
            "model",
        );
        null_arg(
            dfn_model_style_name(m, 0, bp, 64, null_mut()),
            fname,
            "written",
        );
        null_arg(
            dfn_model_style_name(m, 0, null_mut(), 64, &mut sz),
            fname,
            "buf",
        );
        let fname = "dfn_model_style_index";
        null_arg(
            dfn_model_style_index(null(), name.as_ptr(), &mut sz),
            fname,
            "model",
        );
        null_arg(dfn_model_style_index(m, null(), &mut sz), fname, "name");
        null_arg(
            dfn_model_style_index(m, name.as_ptr(), null_mut()),
            fname,
            "index",
        );
        let fname = "dfn_model_style_ranges";
        let (a, b) = (two.as_mut_ptr(), two_b.as_mut_ptr());
        null_arg(dfn_model_style_ranges(null(), 0, a, b), fname, "model");
        null_arg(dfn_model_style_ranges(m, 0, null_mut(), b), fname, "speed");
        null_arg(dfn_model_style_ranges(m, 0, a, null_mut()), fname, "turn");
        let fname = "dfn_character_set_control";
        null_arg(
            dfn_character_set_control(null_mut(), &k),
            fname,
            "character",
        );
        null_arg(dfn_character_set_control(c, null()), fname, "control");
        let fname = "dfn_character_control";
        null_arg(dfn_character_control(null(), &mut ko), fname, "character");
        null_arg(dfn_character_control(c, null_mut()), fname, "control");
        let fname = "dfn_character_set_style_by_name";
        null_arg(
            dfn_character_set_style_by_name(null_mut(), name.as_ptr()),
            fname,
            "character",
        );
        null_arg(dfn_character_set_style_by_name(c, null()), fname, "name");
        null_arg(
            dfn_character_steer_toward(null_mut(), 0.0, 0.0, 1.0),
            "dfn_character_steer_toward",
            "character",
        );
        null_arg(
            dfn_character_steer_along(null_mut(), 1.0, 0.0, 1.0),
            "dfn_character_steer_along",
            "character",
        );
        null_arg(
            dfn_character_steer_off(null_mut()),
            "dfn_character_steer_off",
            "character",
        );
        let fname = "dfn_character_steering";
        null_arg(dfn_character_steering(null(), &mut so), fname, "character");
        null_arg(dfn_character_steering(c, null_mut()), fname, "steering");
        null_arg(
            dfn_character_set_command_tracking(null_mut(), 1),
            "dfn_character_set_command_tracking",
            "character",
        );
        let fname = "dfn_character_command_tracking";
        let mut tr = 42;
        null_arg(
            dfn_character_command_tracking(null(), &mut tr),
            fname,
            "character",
        );
        null_arg(
            dfn_character_command_tracking(c, null_mut()),
            fname,
            "enabled",
        );
        assert_eq!(tr, 42);
        // Misaligned pointers.
        let words = [0u64; 8];
        let bad = words.as_ptr().cast::<u8>().add(1).cast::<dfn_control>();
        let s = dfn_character_set_control(c, bad);
        expect_err(s, DFN_ERR_INVALID_ARG, &["'control' is not aligned"]);
    }
    // Nothing was written, nothing changed.
    assert_eq!((sz, two, two_b), (0, [7.0; 2], [7.0; 2]));
    assert_eq!((ko.style, so.kind), (42, 42));
    assert_eq!(f.state(), before);
}

#[test]
fn bad_controls_and_steering_are_refused_and_change_nothing() {
    let f = ControlFixture::new();
    let c = f.c;
    let before = f.state();
    let good = before.1;
    let jump = CString::new("jump").unwrap();
    let set = |k: dfn_control| {
        // SAFETY: live character, valid pointer.
        unsafe { dfn_character_set_control(c, &k) }
    };
    // SAFETY: for the whole block: live handles, valid pointers.
    unsafe {
        for style in [2, 64, i32::MAX] {
            expect_err(
                set(dfn_control { style, ..good }),
                DFN_ERR_INVALID_ARG,
                &[&format!(
                    "dfn_character_set_control: invalid argument: unknown style index {style} in \
                     control.style (the model has 2 styles)"
                )],
            );
        }
        for style in [-2, i32::MIN] {
            expect_err(
                set(dfn_control { style, ..good }),
                DFN_ERR_INVALID_ARG,
                &[&format!(
                    "control.style is {style}: neither a style index nor DFN_STYLE_NONE (-1)"
                )],
            );
        }
        for (v, i) in [([f32::NAN, 0.0], 0), ([0.0, f32::INFINITY], 1)] {
            expect_err(
                set(dfn_control {
                    velocity: v,
                    ..good
                }),
                DFN_ERR_NON_FINITE,
                &[&format!(
                    "dfn_character_set_control: control velocity holds a non-finite or \
                     degenerate value at index {i}"
                )],
            );
        }
        for t in [f32::NAN, f32::NEG_INFINITY] {
            expect_err(
                set(dfn_control { turn: t, ..good }),
                DFN_ERR_NON_FINITE,
                &["dfn_character_set_control: control turn holds a non-finite"],
            );
        }
        expect_err(
            dfn_character_set_style_by_name(c, jump.as_ptr()),
            DFN_ERR_INVALID_ARG,
            &[
                "dfn_character_set_style_by_name: invalid argument: unknown style \"jump\"; the \
                 model has: \"idle\", \"walk\"",
            ],
        );
        let bad = [0xffu8, 0];
        expect_err(
            dfn_character_set_style_by_name(c, bad.as_ptr().cast()),
            DFN_ERR_INVALID_ARG,
            &["argument 'name' is not valid UTF-8"],
        );
        for (x, z) in [(f32::NAN, 0.0), (0.0, f32::INFINITY)] {
            expect_err(
                dfn_character_steer_toward(c, x, z, 1.0),
                DFN_ERR_NON_FINITE,
                &["dfn_character_steer_toward: steering target holds a non-finite"],
            );
            expect_err(
                dfn_character_steer_along(c, x, z, 1.0),
                DFN_ERR_NON_FINITE,
                &["dfn_character_steer_along: steering direction holds a non-finite"],
            );
        }
        expect_err(
            dfn_character_steer_along(c, 0.0, -0.0, 1.0),
            DFN_ERR_INVALID_ARG,
            &["dfn_character_steer_along: invalid argument: steering direction must not be zero"],
        );
        for speed in [-0.1, 20.5, f32::NAN, f32::INFINITY] {
            let msg = "invalid argument: steering speed must be finite and within 0..=20 m/s";
            expect_err(
                dfn_character_steer_toward(c, 1.0, 1.0, speed),
                DFN_ERR_INVALID_ARG,
                &["dfn_character_steer_toward", msg],
            );
            expect_err(
                dfn_character_steer_along(c, 1.0, 1.0, speed),
                DFN_ERR_INVALID_ARG,
                &["dfn_character_steer_along", msg],
            );
        }
        // Queries of styles that do not exist.
        let mut i = 99usize;
        let s = dfn_model_style_index(f.m, jump.as_ptr(), &mut i);
        expect_err(
            s,
            DFN_ERR_INVALID_ARG,
            &[
                "dfn_model_style_index: invalid argument: unknown style \"jump\"; ",
                "the model has: \"idle\", \"walk\"",
            ],
        );
        let mut buf = [7u8; 16];
        let s = dfn_model_style_name(f.m, 2, buf.as_mut_ptr().cast(), 16, &mut i);
        expect_err(
            s,
            DFN_ERR_INVALID_ARG,
            &["dfn_model_style_name: style index 2 is out of range (the model has 2)"],
        );
        let s = dfn_model_style_name(f.m, 1, buf.as_mut_ptr().cast(), 3, &mut i);
        expect_err(
            s,
            DFN_ERR_BUFFER_TOO_SMALL,
            &["style name needs 5 bytes, got 3"],
        );
        assert_eq!((i, &buf[..3]), (5, &b"wa\0"[..]));
        i = 99;
        let (mut sp, mut tu) = ([7.0f32; 2], [7.0f32; 2]);
        let s = dfn_model_style_ranges(f.m, 2, sp.as_mut_ptr(), tu.as_mut_ptr());
        expect_err(s, DFN_ERR_INVALID_ARG, &["style index 2 is out of range"]);
        assert_eq!((i, sp, tu), (99, [7.0; 2], [7.0; 2]));
        // A bad control in the options creates nothing.
        let mut out = null_mut();
        let mut o = options(0, 1);
        o.control = dfn_control {
            style: 5,
            ..Default::default()
        };
        expect_err(
            dfn_character_new(f.m, &o, &mut out),
            DFN_ERR_INVALID_ARG,
            &[
                "dfn_character_new: invalid argument: ",
                "unknown style index 5 in options.control.style",
            ],
        );
        o.control = dfn_control {
            has_turn: 1,
            turn: f32::NAN,
            ..Default::default()
        };
        expect_err(
            dfn_character_new(f.m, &o, &mut out),
            DFN_ERR_NON_FINITE,
            &["dfn_character_new: control turn"],
        );
        assert!(out.is_null());
    }
    assert_eq!(f.state(), before, "refused commands changed the character");
    // A flag of 0 means "no command": its value is not looked at.
    let free = dfn_control {
        style: DFN_STYLE_NONE,
        has_velocity: 0,
        velocity: [f32::NAN; 2],
        has_turn: 0,
        turn: f32::INFINITY,
    };
    assert_eq!(set(free), DFN_OK);
    let mut n = 0;
    // SAFETY: live character.
    assert_eq!(unsafe { dfn_character_advance(c, 0.5, &mut n) }, DFN_OK);
}

#[test]
fn a_model_without_control_refuses_commands() {
    let f = Fixture::new();
    let c = f.c;
    let before = f.state();
    let walk = CString::new("walk").unwrap();
    let take_none = "this model takes no control";
    // SAFETY: for the whole block: live handles, valid pointers.
    unsafe {
        let mut n = 9usize;
        assert_eq!(dfn_model_style_count(f.m, &mut n), DFN_OK);
        assert_eq!(n, 0);
        for style in [0, 1] {
            let k = dfn_control {
                style,
                ..Default::default()
            };
            expect_err(
                dfn_character_set_control(c, &k),
                DFN_ERR_INVALID_ARG,
                &["dfn_character_set_control: invalid argument: ", take_none],
            );
        }
        let k = dfn_control {
            has_velocity: 1,
            velocity: [1.0, 0.0],
            ..Default::default()
        };
        expect_err(
            dfn_character_set_control(c, &k),
            DFN_ERR_INVALID_ARG,
            &[take_none],
        );
        expect_err(
            dfn_character_set_style_by_name(c, walk.as_ptr()),
            DFN_ERR_INVALID_ARG,
            &["dfn_character_set_style_by_name", take_none],
        );
        expect_err(
            dfn_character_steer_toward(c, 1.0, 1.0, 1.0),
            DFN_ERR_INVALID_ARG,
            &["dfn_character_steer_toward", take_none],
        );
        expect_err(
            dfn_character_steer_along(c, 1.0, 1.0, 1.0),
            DFN_ERR_INVALID_ARG,
            &["dfn_character_steer_along", take_none],
        );
        expect_err(
            dfn_model_style_index(f.m, walk.as_ptr(), &mut n),
            DFN_ERR_INVALID_ARG,
            &["unknown style \"walk\": this model takes no control (it has no styles)"],
        );
        let mut buf = [0u8; 8];
        expect_err(
            dfn_model_style_name(f.m, 0, buf.as_mut_ptr().cast(), 8, &mut n),
            DFN_ERR_INVALID_ARG,
            &["style index 0 is out of range (the model has 0)"],
        );
        let (mut a, mut b) = ([0.0f32; 2], [0.0f32; 2]);
        expect_err(
            dfn_model_style_ranges(f.m, 0, a.as_mut_ptr(), b.as_mut_ptr()),
            DFN_ERR_INVALID_ARG,
            &["out of range"],
        );
        let mut out = null_mut();
        let mut o = options(0, 1);
        o.control.style = 0;
        expect_err(
            dfn_character_new(f.m, &o, &mut out),
            DFN_ERR_INVALID_ARG,
            &["dfn_character_new", take_none],
        );
        assert!(out.is_null());
        // Asking for nothing is fine.
        assert_eq!(
            dfn_character_set_control(c, &dfn_control::default()),
            DFN_OK
        );
        assert_eq!(dfn_character_steer_off(c), DFN_OK);
    }
    assert_eq!(f.state(), before);
    f.still_works();
}

#[test]
fn a_broken_model_never_hands_out_an_exploded_value() {
    // Every decoded root step of this model is beyond any motion (docs/reliability.md).
    let m = load(&dfn_rt::fixture::exploding_root_model_bytes());
    let c = character(m, 4);
    let mut joints = 0;
    // SAFETY: live handles, valid out pointers and buffers of the sizes given.
    unsafe {
        assert_eq!(dfn_character_joint_count(c, &mut joints), DFN_OK);
        let mut xyz = vec![0.0f32; 3 * joints];
        let mut ran = 0u32;
        for _ in 0..100 {
            assert_eq!(dfn_character_advance(c, 0.1, &mut ran), DFN_OK);
            let s = dfn_character_world_positions(c, xyz.as_mut_ptr(), joints);
            assert_eq!(s, DFN_OK);
            assert!(
                xyz.iter().all(|v| v.is_finite() && v.abs() < 10.0),
                "{xyz:?}"
            );
        }
        let (mut ticks, mut faults) = (0, 0);
        assert_eq!(dfn_character_ticks(c, &mut ticks), DFN_OK);
        assert_eq!(dfn_character_fault_ticks(c, &mut faults), DFN_OK);
        assert!(ticks > 100);
        assert_eq!(faults, ticks);
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

//! The C ABI's success paths, driven through the exported `extern "C"` functions: versions tied
//! to Cargo.toml and the header, the `dfn_transform` layout, model queries, and streams that
//! match the Rust API bit for bit (the C ABI only translates).

mod common;

use common::*;
use dfn::*;
use dfn_rt::{Character, Model, Transform};
use std::ffi::{CStr, CString, c_char};
use std::ptr;
use std::sync::Arc;

const HEADER: &str = include_str!("../../include/dfn.h");
const ROOT_CARGO_TOML: &str = include_str!("../../Cargo.toml");

/// The value of `#define NAME value` in the header.
fn define(name: &str) -> String {
    let prefix = format!("#define {name} ");
    let line = HEADER
        .lines()
        .find(|l| l.starts_with(&prefix))
        .unwrap_or_else(|| panic!("header has no #define {name}"));
    line[prefix.len()..].trim().to_string()
}

/// The workspace version in the root Cargo.toml (`[workspace.package] version = "..."`).
fn workspace_version() -> (u32, u32, u32) {
    let mut in_section = false;
    for line in ROOT_CARGO_TOML.lines() {
        let l = line.trim();
        if l.starts_with('[') {
            in_section = l == "[workspace.package]";
        } else if in_section && l.starts_with("version") {
            let v = l.split('"').nth(1).expect("version = \"x.y.z\"");
            let p: Vec<u32> = v.split('.').map(|s| s.parse().unwrap()).collect();
            return (p[0], p[1], p[2]);
        }
    }
    panic!("no [workspace.package] version in Cargo.toml");
}

#[test]
fn versions_match_cargo_toml_header_and_runtime() {
    let (major, minor, patch) = workspace_version();
    assert_eq!(
        env!("CARGO_PKG_VERSION"),
        format!("{major}.{minor}.{patch}")
    );
    let abi = major * 1_000_000 + minor * 1_000 + patch;
    // The header's macros...
    assert_eq!(define("DFN_VERSION_MAJOR"), major.to_string());
    assert_eq!(define("DFN_VERSION_MINOR"), minor.to_string());
    assert_eq!(define("DFN_VERSION_PATCH"), patch.to_string());
    assert_eq!(define("DFN_ABI_VERSION"), abi.to_string());
    // ...the Rust constants they are generated from...
    assert_eq!(
        (DFN_VERSION_MAJOR, DFN_VERSION_MINOR, DFN_VERSION_PATCH),
        (major, minor, patch)
    );
    assert_eq!(DFN_ABI_VERSION, abi);
    // ...and the run-time functions.
    assert_eq!(dfn_abi_version(), abi);
    // SAFETY: dfn_version returns a static NUL-terminated string.
    let v = unsafe { CStr::from_ptr(dfn_version()) };
    assert_eq!(v.to_str().unwrap(), format!("{major}.{minor}.{patch}"));
    assert_eq!(
        define("DFN_ERROR_MESSAGE_MAX"),
        DFN_ERROR_MESSAGE_MAX.to_string()
    );
}

#[test]
fn status_codes_match_the_header() {
    use dfn_status::*;
    let all = [
        (DFN_OK, "DFN_OK"),
        (DFN_ERR_NULL, "DFN_ERR_NULL"),
        (DFN_ERR_INVALID_ARG, "DFN_ERR_INVALID_ARG"),
        (DFN_ERR_BUFFER_TOO_SMALL, "DFN_ERR_BUFFER_TOO_SMALL"),
        (DFN_ERR_IO, "DFN_ERR_IO"),
        (DFN_ERR_FORMAT, "DFN_ERR_FORMAT"),
        (DFN_ERR_UNKNOWN_SEED_STATE, "DFN_ERR_UNKNOWN_SEED_STATE"),
        (DFN_ERR_NON_FINITE, "DFN_ERR_NON_FINITE"),
        (DFN_ERR_SNAPSHOT, "DFN_ERR_SNAPSHOT"),
        (DFN_ERR_PANIC, "DFN_ERR_PANIC"),
        (DFN_ERR_UNSUPPORTED_VERSION, "DFN_ERR_UNSUPPORTED_VERSION"),
        (DFN_ERR_NOT_HUMANOID, "DFN_ERR_NOT_HUMANOID"),
    ];
    assert_eq!(DFN_OK as u32, 0);
    for (i, (s, name)) in all.iter().enumerate() {
        assert_eq!(*s as u32, i as u32, "codes are dense and stable");
        let line = format!("    {name} = {i},");
        assert!(HEADER.contains(&line), "header lacks {line:?}");
        // SAFETY: a static NUL-terminated string.
        let n = unsafe { CStr::from_ptr(dfn_status_name(*s as u32)) };
        assert_eq!(n.to_str().unwrap(), *name);
    }
    // SAFETY: as above.
    let n = unsafe { CStr::from_ptr(dfn_status_name(999)) };
    assert_eq!(n.to_str().unwrap(), "DFN_UNKNOWN_STATUS");
    assert!(HEADER.contains("typedef uint32_t dfn_status;"));
    assert_eq!(std::mem::size_of::<dfn_status>(), 4);
}

#[test]
fn transform_layout_matches_the_runtime_and_the_header() {
    use std::mem::{align_of, offset_of, size_of};
    assert_eq!(size_of::<dfn_transform>(), 28);
    assert_eq!(align_of::<dfn_transform>(), 4);
    assert_eq!(offset_of!(dfn_transform, rotation), 0);
    assert_eq!(offset_of!(dfn_transform, translation), 16);
    assert_eq!(size_of::<Transform>(), 28);
    assert_eq!(align_of::<Transform>(), 4);
    assert_eq!(offset_of!(Transform, rotation), 0);
    assert_eq!(offset_of!(Transform, translation), 16);
    assert!(HEADER.contains(
        "typedef struct dfn_transform {\n    // Unit quaternion `[x, y, z, w]`.\n    float rotation[4];"
    ));
    assert!(HEADER.contains("    float translation[3];\n} dfn_transform;"));
}

fn name_of(
    f: unsafe extern "C" fn(*const dfn_model, usize, *mut c_char, usize, *mut usize) -> dfn_status,
    m: *const dfn_model,
    i: usize,
) -> String {
    let mut buf = [0u8; 64];
    let mut n = 0;
    // SAFETY: live model, 64-byte buffer, writable length.
    let s = unsafe { f(m, i, buf.as_mut_ptr().cast(), buf.len(), &mut n) };
    assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
    String::from_utf8(buf[..n].to_vec()).unwrap()
}

#[test]
fn model_queries_match_the_rust_model() {
    let bytes = tiny_bytes();
    let rust = Model::from_bytes(&bytes).unwrap();
    let m = load(&bytes);
    let skel = rust.skeleton();
    // SAFETY: for the whole block: `m` is a live model; every out pointer and buffer is valid.
    unsafe {
        let mut n = 0usize;
        assert_eq!(dfn_model_joint_count(m, &mut n), dfn_status::DFN_OK);
        assert_eq!(n, 24);
        for j in 0..n {
            assert_eq!(name_of(dfn_model_joint_name, m, j), skel.names[j]);
        }
        assert_eq!(name_of(dfn_model_joint_name, m, 0), "Hips");
        let mut parents = [99i32; 30];
        assert_eq!(
            dfn_model_joint_parents(m, parents.as_mut_ptr(), parents.len()),
            dfn_status::DFN_OK
        );
        assert_eq!(&parents[..24], &skel.parents[..]);
        assert_eq!(parents[24], 99, "nothing written past the joint count");
        let mut rest = [SENTINEL; 24];
        assert_eq!(
            dfn_model_rest_pose(m, rest.as_mut_ptr(), 24),
            dfn_status::DFN_OK
        );
        for (j, t) in rest.iter().enumerate() {
            assert_eq!(t.translation, skel.offsets[j]);
            assert_eq!(t.rotation, skel.rest_rotations[j]);
        }
        let mut rate = 0.0f32;
        assert_eq!(dfn_model_rate_hz(m, &mut rate), dfn_status::DFN_OK);
        assert_eq!(rate, 30.0);
        assert_eq!(dfn_model_seed_state_count(m, &mut n), dfn_status::DFN_OK);
        assert_eq!(n, 2);
        assert_eq!(name_of(dfn_model_seed_state_name, m, 0), "idle");
        assert_eq!(name_of(dfn_model_seed_state_name, m, 1), "walk");
        let walk = CString::new("walk").unwrap();
        assert_eq!(
            dfn_model_seed_state_index(m, walk.as_ptr(), &mut n),
            dfn_status::DFN_OK
        );
        assert_eq!(n, 1);
        assert_eq!(dfn_model_parameter_count(m, &mut n), dfn_status::DFN_OK);
        assert_eq!(n, rust.parameter_count());
        let mut fp = 0u64;
        assert_eq!(dfn_model_fingerprint(m, &mut fp), dfn_status::DFN_OK);
        assert_eq!(fp, rust.fingerprint());
        let (mut future, mut current) = (-1.0f32, -1.0f32);
        assert_eq!(
            dfn_model_sampling(m, &mut future, &mut current),
            dfn_status::DFN_OK
        );
        assert_eq!(
            (future, current),
            (1.0, 1.0),
            "no sampling in the file: the prior"
        );
        dfn_model_free(m);
    }
}

#[test]
fn model_sampling_reports_the_file_scales() {
    let s = dfn_rt::model::Sampling {
        future: 0.8,
        current: 0.0,
    };
    let bytes = {
        let f = dfn_rt::model::ModelFile::from_bytes(&tiny_bytes()).unwrap();
        let mut man = f.manifest.clone();
        man.sampling = Some(s);
        f.to_bytes_with(&man)
    };
    let m = load(&bytes);
    // SAFETY: `m` is a live model; the out pointers are valid.
    unsafe {
        let (mut future, mut current) = (-1.0f32, -1.0f32);
        assert_eq!(
            dfn_model_sampling(m, &mut future, &mut current),
            dfn_status::DFN_OK
        );
        assert_eq!((future, current), (s.future, s.current));
        dfn_model_free(m);
    }
}

#[test]
fn load_file_reads_a_model_from_disk() {
    let dir = std::env::temp_dir().join(format!("dfn-ffi-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("tiny.dfn");
    std::fs::write(&path, tiny_bytes()).unwrap();
    let c = CString::new(path.to_str().unwrap()).unwrap();
    let mut m = ptr::null_mut();
    // SAFETY: a NUL-terminated path and a valid out pointer.
    let s = unsafe { dfn_model_load_file(c.as_ptr(), &mut m) };
    assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
    let mut n = 0;
    // SAFETY: live model, valid out pointer; freed once.
    unsafe {
        assert_eq!(dfn_model_joint_count(m, &mut n), dfn_status::DFN_OK);
        dfn_model_free(m);
    }
    assert_eq!(n, 24);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Read the C character's pose, root and world positions.
fn c_state(c: *const dfn_character) -> (Vec<dfn_transform>, dfn_transform, Vec<[f32; 3]>) {
    let mut pose = vec![SENTINEL; 24];
    let mut root = SENTINEL;
    let mut world = vec![[0.0f32; 3]; 24];
    // SAFETY: live character; buffers of 24 elements.
    unsafe {
        assert_eq!(
            dfn_character_pose(c, pose.as_mut_ptr(), 24, &mut root),
            dfn_status::DFN_OK
        );
        assert_eq!(
            dfn_character_world_positions(c, world.as_mut_ptr().cast(), 24),
            dfn_status::DFN_OK
        );
    }
    (pose, root, world)
}

fn rust_state(r: &Character) -> (Vec<dfn_transform>, dfn_transform, Vec<[f32; 3]>) {
    (
        r.pose().iter().map(|t| (*t).into()).collect(),
        r.root_transform().into(),
        r.world_positions().to_vec(),
    )
}

#[test]
fn a_stream_matches_the_rust_api_bit_for_bit() {
    let bytes = tiny_bytes();
    let rust_model = Arc::new(Model::from_bytes(&bytes).unwrap());
    let m = load(&bytes);
    let mut r = Character::new(rust_model.clone(), &seeded(1, 42)).unwrap();
    let c = character_with(m, &options(1, 42));
    assert_eq!(c_state(c), rust_state(&r));
    let mut dt = 0.004;
    let mut pose = vec![SENTINEL; 24];
    for i in 0..200 {
        dt = if dt > 0.05 { 0.003 } else { dt * 1.37 };
        let mut n = 99u32;
        // SAFETY: live character, valid out pointers and buffers.
        unsafe {
            assert_eq!(dfn_character_advance(c, dt, &mut n), dfn_status::DFN_OK);
            assert_eq!(n, r.advance(dt).unwrap());
            let mut a = -1.0f32;
            assert_eq!(dfn_character_alpha(c, &mut a), dfn_status::DFN_OK);
            assert_eq!(a, r.alpha());
            let mut root = SENTINEL;
            assert_eq!(
                dfn_character_interpolated_pose(c, a, pose.as_mut_ptr(), 24, &mut root),
                dfn_status::DFN_OK
            );
            let mut want = vec![Transform::IDENTITY; 24];
            let want_root: dfn_transform = r.interpolated_pose(a, &mut want).unwrap().into();
            assert_eq!(root, want_root);
            assert!(pose.iter().zip(&want).all(|(p, w)| *p == (*w).into()));
            if i % 50 == 0 {
                assert_eq!(dfn_character_tick(c), dfn_status::DFN_OK);
                r.tick();
            }
        }
        assert_eq!(
            c_state(c),
            rust_state(&r),
            "tick-for-tick parity at frame {i}"
        );
    }
    let (mut ticks, mut faults, mut secs) = (0u64, 9u64, 0.0f64);
    // SAFETY: live character, valid out pointers; freed once.
    unsafe {
        assert_eq!(dfn_character_ticks(c, &mut ticks), dfn_status::DFN_OK);
        assert_eq!(
            dfn_character_fault_ticks(c, &mut faults),
            dfn_status::DFN_OK
        );
        assert_eq!(dfn_character_tick_seconds(c, &mut secs), dfn_status::DFN_OK);
        let mut j = 0;
        assert_eq!(dfn_character_joint_count(c, &mut j), dfn_status::DFN_OK);
        assert_eq!(j, 24);
        dfn_character_free(c);
        dfn_model_free(m);
    }
    assert_eq!(ticks, r.ticks());
    assert_eq!(faults, r.fault_ticks());
    assert_eq!(secs, r.tick_seconds());
}

#[test]
fn named_characters_resets_and_settings() {
    let m = load(&tiny_bytes());
    let walk = CString::new("walk").unwrap();
    let (mut a, mut b) = (ptr::null_mut(), ptr::null_mut());
    // SAFETY: live model and characters, valid pointers; each handle freed once.
    unsafe {
        let mut named = options(0, 5);
        named.seed_state_name = walk.as_ptr();
        assert_eq!(dfn_character_new(m, &named, &mut a), dfn_status::DFN_OK);
        assert_eq!(
            dfn_character_new(m, &options(1, 5), &mut b),
            dfn_status::DFN_OK
        );
        assert_eq!(
            c_state(a),
            c_state(b),
            "name and index select the same state"
        );
        let mut n = 0;
        for _ in 0..10 {
            assert_eq!(dfn_character_advance(a, 0.05, &mut n), dfn_status::DFN_OK);
        }
        assert_ne!(c_state(a), c_state(b));
        assert_eq!(dfn_character_reset(a, 1, 5), dfn_status::DFN_OK);
        assert_eq!(c_state(a), c_state(b), "reset restarts the stream");

        let mut t = 0.0f32;
        assert_eq!(dfn_character_temperature(a, &mut t), dfn_status::DFN_OK);
        assert_eq!(t, 1.0);
        assert_eq!(dfn_character_set_temperature(a, 0.25), dfn_status::DFN_OK);
        assert_eq!(dfn_character_temperature(a, &mut t), dfn_status::DFN_OK);
        assert_eq!(t, 0.25);
        let mut on = -1i32;
        assert_eq!(dfn_character_foot_lock(a, &mut on), dfn_status::DFN_OK);
        assert_eq!(on, 1, "on by default for a model with foot contacts");
        assert_eq!(dfn_character_set_foot_lock(a, 0), dfn_status::DFN_OK);
        assert_eq!(dfn_character_foot_lock(a, &mut on), dfn_status::DFN_OK);
        assert_eq!(on, 0);
        let mut pinned = -1i32;
        assert_eq!(
            dfn_character_foot_pinned(a, 0, &mut pinned),
            dfn_status::DFN_OK
        );
        assert_eq!(pinned, 0, "nothing is pinned with the lock off");
        assert_eq!(dfn_character_set_foot_lock(a, 7), dfn_status::DFN_OK);
        assert_eq!(dfn_character_foot_lock(a, &mut on), dfn_status::DFN_OK);
        assert_eq!(on, 1, "any non-zero value turns it on");
        assert_eq!(
            dfn_character_foot_pinned(a, 1000, &mut pinned),
            dfn_status::DFN_OK
        );
        assert_eq!(pinned, 0, "an unknown foot is never pinned");
        let mut cap = 0u32;
        assert_eq!(
            dfn_character_max_ticks_per_advance(a, &mut cap),
            dfn_status::DFN_OK
        );
        assert_eq!(cap, 30);
        assert_eq!(
            dfn_character_set_max_ticks_per_advance(a, 2),
            dfn_status::DFN_OK
        );
        assert_eq!(dfn_character_advance(a, 10.0, &mut n), dfn_status::DFN_OK);
        assert_eq!(n, 2, "the cap limits one advance");
        dfn_character_free(a);
        dfn_character_free(b);
        dfn_model_free(m);
    }
}

/// A C character's complete state: its snapshot bytes.
fn c_snapshot(c: *const dfn_character) -> Vec<u8> {
    let mut size = 0;
    let mut w = 0;
    // SAFETY: live character; a buffer of the size it reports.
    unsafe {
        assert_eq!(
            dfn_character_snapshot_size(c, &mut size),
            dfn_status::DFN_OK
        );
        let mut b = vec![0u8; size];
        assert_eq!(
            dfn_character_snapshot(c, b.as_mut_ptr(), size, &mut w),
            dfn_status::DFN_OK
        );
        b
    }
}

fn rust_snapshot(r: &Character) -> Vec<u8> {
    let mut b = vec![0u8; r.snapshot_len()];
    r.snapshot(&mut b).unwrap();
    b
}

#[test]
fn options_default_matches_the_rust_defaults() {
    // SAFETY: any bit pattern of these fields is a valid value; the call overwrites all.
    let mut o: dfn_character_options = unsafe { std::mem::zeroed() };
    o.temperature = -3.0;
    o.seed_state_index = 7;
    // SAFETY: a valid out pointer.
    assert_eq!(
        unsafe { dfn_character_options_default(&mut o) },
        dfn_status::DFN_OK
    );
    let d = dfn_rt::CharacterOptions::default();
    assert_eq!(d.start, dfn_rt::Start::SeedState(0));
    assert_eq!(o.seed_state_index, 0);
    assert!(o.seed_state_name.is_null());
    assert!(o.prefix_rotations.is_null() && o.prefix_hips.is_null());
    assert_eq!(o.prefix_frames, 0);
    assert_eq!(o.rng_seed, d.rng_seed);
    assert_eq!(o.temperature, d.temperature);
    assert_eq!(o.foot_lock != 0, d.foot_lock);
    assert_eq!(o.max_ticks_per_advance, d.max_ticks_per_advance);
    assert_eq!(
        (
            o.rng_seed,
            o.temperature,
            o.foot_lock,
            o.max_ticks_per_advance
        ),
        (0, 1.0, 1, 30)
    );
    assert_eq!(d.control, dfn_rt::Control::NONE);
    assert_eq!(
        o.control,
        dfn_control {
            style: DFN_STYLE_NONE,
            has_velocity: 0,
            velocity: [0.0; 2],
            has_turn: 0,
            turn: 0.0
        }
    );
}

#[test]
fn options_set_up_the_stream_like_the_rust_api() {
    let bytes = dfn_sized_bytes();
    let model = Arc::new(Model::from_bytes(&bytes).unwrap());
    let m = load(&bytes);
    let walk = CString::new("walk").unwrap();
    let (rot, hips) = prefix(9);
    let rot4: Vec<[f32; 4]> = rot.chunks(4).map(|q| [q[0], q[1], q[2], q[3]]).collect();
    let hips3: Vec<[f32; 3]> = hips.chunks(3).map(|p| [p[0], p[1], p[2]]).collect();
    for (start, temperature, foot_lock, cap, tracking) in [
        (0, 0.5, 0, 3, 1),
        (1, 1.0, 1, 30, 0),
        (2, 2.5, 1, 7, 1),
        (0, 0.0, 1, 1, 0),
    ] {
        let mut o = options(1, 11);
        let rust_start = match start {
            0 => dfn_rt::Start::SeedState(1),
            1 => {
                o.seed_state_name = walk.as_ptr();
                dfn_rt::Start::SeedStateName("walk")
            }
            _ => {
                o.prefix_rotations = rot.as_ptr();
                o.prefix_hips = hips.as_ptr();
                o.prefix_frames = 9;
                dfn_rt::Start::Prefix {
                    rotations: &rot4,
                    hips: &hips3,
                }
            }
        };
        o.temperature = temperature;
        o.foot_lock = foot_lock;
        o.max_ticks_per_advance = cap;
        o.command_tracking = tracking;
        let c = character_with(m, &o);
        let ro = dfn_rt::CharacterOptions {
            start: rust_start,
            rng_seed: 11,
            temperature,
            foot_lock: foot_lock != 0,
            max_ticks_per_advance: cap,
            control: dfn_rt::Control::NONE,
            command_tracking: tracking != 0,
        };
        let mut r = Character::new(model.clone(), &ro).unwrap();
        // SAFETY: a live character, valid out pointers; freed once.
        unsafe {
            let (mut t, mut on, mut n, mut tr) = (-1.0f32, -1i32, 0u32, -1i32);
            assert_eq!(dfn_character_temperature(c, &mut t), dfn_status::DFN_OK);
            assert_eq!(dfn_character_foot_lock(c, &mut on), dfn_status::DFN_OK);
            assert_eq!(
                dfn_character_command_tracking(c, &mut tr),
                dfn_status::DFN_OK
            );
            assert_eq!(tr, tracking);
            assert_eq!(
                dfn_character_max_ticks_per_advance(c, &mut n),
                dfn_status::DFN_OK
            );
            assert_eq!((t, on, n), (temperature, foot_lock, cap));
            assert_eq!(c_snapshot(c), rust_snapshot(&r), "{ro:?}");
            for _ in 0..40 {
                assert_eq!(dfn_character_advance(c, 0.07, &mut n), dfn_status::DFN_OK);
                assert_eq!(n, r.advance(0.07).unwrap());
                assert_eq!(c_snapshot(c), rust_snapshot(&r), "{ro:?}");
            }
            assert_eq!(dfn_character_advance(c, 100.0, &mut n), dfn_status::DFN_OK);
            assert_eq!(n, cap);
            dfn_character_free(c);
        }
    }
    // SAFETY: the last use of the handle.
    unsafe { dfn_model_free(m) };
}

fn transform_bits(t: &dfn_transform) -> [u32; 7] {
    let [a, b, c, d] = t.rotation.map(f32::to_bits);
    let [x, y, z] = t.translation.map(f32::to_bits);
    [a, b, c, d, x, y, z]
}

#[test]
fn alpha_stays_below_one_and_the_ends_are_the_poses() {
    let bytes = tiny_bytes();
    let model = Arc::new(Model::from_bytes(&bytes).unwrap());
    let m = load(&bytes);
    let c = character(m, 4);
    let mut r = Character::new(model, &seeded(0, 4)).unwrap();
    let (mut a, mut n) = (-1.0f32, 0u32);
    let mut tick = 0.0f64;
    // SAFETY: live handles, valid out pointers and buffers of 24 transforms; freed once.
    unsafe {
        assert_eq!(dfn_character_tick_seconds(c, &mut tick), dfn_status::DFN_OK);
        for dt in [tick - 1e-10, 1e-300, f64::MAX, tick * (1.0 - 1e-12)] {
            assert_eq!(dfn_character_advance(c, dt, &mut n), dfn_status::DFN_OK);
            r.advance(dt).unwrap();
            assert_eq!(dfn_character_alpha(c, &mut a), dfn_status::DFN_OK);
            assert!((0.0..1.0).contains(&a), "alpha {a} after advance({dt})");
            assert_eq!(a, r.alpha());
        }
        // Interpolation: 0 and below are the previous tick's pose, 1 and above the current.
        let mut cur = vec![SENTINEL; 24];
        let mut cur_root = SENTINEL;
        assert_eq!(
            dfn_character_pose(c, cur.as_mut_ptr(), 24, &mut cur_root),
            dfn_status::DFN_OK
        );
        let prev: Vec<dfn_transform> = r.previous_pose().iter().map(|t| (*t).into()).collect();
        let mut pose = vec![SENTINEL; 24];
        let mut root = SENTINEL;
        for (alpha, want, want_root) in [
            (0.0, &prev, None),
            (-0.5, &prev, None),
            (f32::MIN, &prev, None),
            (1.0, &cur, Some(cur_root)),
            (1.5, &cur, Some(cur_root)),
            (f32::MAX, &cur, Some(cur_root)),
        ] {
            assert_eq!(
                dfn_character_interpolated_pose(c, alpha, pose.as_mut_ptr(), 24, &mut root),
                dfn_status::DFN_OK
            );
            let got: Vec<[u32; 7]> = pose.iter().map(transform_bits).collect();
            let want: Vec<[u32; 7]> = want.iter().map(transform_bits).collect();
            assert_eq!(got, want, "alpha {alpha}");
            if let Some(w) = want_root {
                assert_eq!(transform_bits(&root), transform_bits(&w), "alpha {alpha}");
            }
        }
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

#[test]
fn snapshot_restore_reproduces_the_stream() {
    let m = load(&tiny_bytes());
    let c = character(m, 3);
    // SAFETY: live handles; buffers sized by snapshot_size; freed once.
    unsafe {
        let mut n = 0u32;
        assert_eq!(dfn_character_advance(c, 0.37, &mut n), dfn_status::DFN_OK);
        let mut size = 0;
        assert_eq!(
            dfn_character_snapshot_size(c, &mut size),
            dfn_status::DFN_OK
        );
        let mut snap = vec![0u8; size + 5];
        let mut written = 0;
        assert_eq!(
            dfn_character_snapshot(c, snap.as_mut_ptr(), snap.len(), &mut written),
            dfn_status::DFN_OK
        );
        assert_eq!(written, size);
        let mut after = Vec::new();
        for _ in 0..20 {
            assert_eq!(dfn_character_advance(c, 0.021, &mut n), dfn_status::DFN_OK);
            after.push(c_state(c));
        }
        assert_eq!(
            dfn_character_restore(c, snap.as_ptr(), size),
            dfn_status::DFN_OK
        );
        for want in &after {
            assert_eq!(dfn_character_advance(c, 0.021, &mut n), dfn_status::DFN_OK);
            assert_eq!(&c_state(c), want);
        }
        // A snapshot moves to another character of the same model.
        let other = character(m, 99);
        assert_eq!(
            dfn_character_restore(other, snap.as_ptr(), size),
            dfn_status::DFN_OK
        );
        assert_eq!(
            dfn_character_advance(other, 0.021, &mut n),
            dfn_status::DFN_OK
        );
        assert_eq!(c_state(other), after[0]);
        dfn_character_free(other);
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

/// A prefix of `frames` frames: identity rotations, hips walking along +Z.
fn prefix(frames: usize) -> (Vec<f32>, Vec<f32>) {
    let mut rot = Vec::new();
    for _ in 0..frames * 24 {
        rot.extend_from_slice(&[0.0, 0.0, 0.0, 1.0]);
    }
    let hips = (0..frames)
        .flat_map(|i| [0.0, 0.95, i as f32 * 0.04])
        .collect();
    (rot, hips)
}

#[test]
fn priming_matches_the_rust_api() {
    let bytes = tiny_bytes();
    let model = Arc::new(Model::from_bytes(&bytes).unwrap());
    let m = load(&bytes);
    let (rot, hips) = prefix(12);
    let rot4: Vec<[f32; 4]> = rot.chunks(4).map(|q| [q[0], q[1], q[2], q[3]]).collect();
    let hips3: Vec<[f32; 3]> = hips.chunks(3).map(|p| [p[0], p[1], p[2]]).collect();
    let ro = dfn_rt::CharacterOptions {
        start: dfn_rt::Start::Prefix {
            rotations: &rot4,
            hips: &hips3,
        },
        rng_seed: 8,
        ..Default::default()
    };
    let mut r = Character::new(model.clone(), &ro).unwrap();
    let c = character(m, 1);
    let mut p = ptr::null_mut();
    // SAFETY: live handles; prefix arrays of 12 frames; freed once.
    unsafe {
        assert_eq!(
            dfn_character_prime(c, rot.as_ptr(), hips.as_ptr(), 12, 8),
            dfn_status::DFN_OK,
            "{}",
            last_error()
        );
        let mut po = options(0, 8);
        po.prefix_rotations = rot.as_ptr();
        po.prefix_hips = hips.as_ptr();
        po.prefix_frames = 12;
        assert_eq!(dfn_character_new(m, &po, &mut p), dfn_status::DFN_OK);
        assert_eq!(c_state(c), rust_state(&r));
        assert_eq!(c_state(p), rust_state(&r));
        let mut n = 0;
        for _ in 0..30 {
            assert_eq!(dfn_character_advance(c, 0.03, &mut n), dfn_status::DFN_OK);
            assert_eq!(dfn_character_advance(p, 0.03, &mut n), dfn_status::DFN_OK);
            r.advance(0.03).unwrap();
            assert_eq!(c_state(c), rust_state(&r));
            assert_eq!(c_state(p), rust_state(&r));
        }
        dfn_character_free(c);
        dfn_character_free(p);
        dfn_model_free(m);
    }
}

#[test]
fn a_character_keeps_its_model_alive() {
    let m = load(&tiny_bytes());
    let c = character(m, 1);
    let before = c_state(c);
    // SAFETY: the model handle is freed once and not used again; the character stays live.
    unsafe {
        dfn_model_free(m);
        let mut n = 0;
        for _ in 0..40 {
            assert_eq!(dfn_character_advance(c, 0.05, &mut n), dfn_status::DFN_OK);
        }
        assert_ne!(c_state(c), before);
        dfn_character_free(c);
        // NULL is ignored by both free functions.
        dfn_character_free(ptr::null_mut());
        dfn_model_free(ptr::null_mut());
    }
}

/// A raw handle pointer moved to another thread (the test's promise: used by one thread at a
/// time, or only read for the model).
struct Send_<T>(*mut T);
// SAFETY: dfn_model is immutable and thread-safe; each character is used by one thread only.
unsafe impl<T> Send for Send_<T> {}
// SAFETY: as above (the model is only read).
unsafe impl<T> Sync for Send_<T> {}

#[test]
fn one_model_serves_characters_on_many_threads() {
    let m = Send_(load(&tiny_bytes()));
    let want = {
        let c = character(m.0, 77);
        let mut n = 0;
        for _ in 0..50 {
            // SAFETY: live character on this thread.
            unsafe { dfn_character_advance(c, 0.04, &mut n) };
        }
        let s = c_state(c);
        // SAFETY: freed once.
        unsafe { dfn_character_free(c) };
        s
    };
    std::thread::scope(|s| {
        for _ in 0..4 {
            s.spawn(|| {
                let m = &m;
                let c = character(m.0, 77);
                let mut n = 0;
                for _ in 0..50 {
                    // SAFETY: a character used by this thread only.
                    unsafe { dfn_character_advance(c, 0.04, &mut n) };
                }
                assert_eq!(c_state(c), want, "same seed, same stream on every thread");
                // SAFETY: freed once.
                unsafe { dfn_character_free(c) };
            });
        }
    });
    // SAFETY: every thread has finished; freed once.
    unsafe { dfn_model_free(m.0) };
}

#[test]
fn last_error_message_copy_rules() {
    let m = load(&tiny_bytes());
    let c = character(m, 1);
    let mut n = 0;
    // SAFETY: live character; NaN dt is rejected.
    let s = unsafe { dfn_character_advance(c, f64::NAN, &mut n) };
    assert_eq!(s, dfn_status::DFN_ERR_INVALID_ARG);
    let full = last_error();
    assert_eq!(
        full,
        "dfn_character_advance: invalid argument: dt must be finite and >= 0"
    );
    // SAFETY: for the whole block: buffers as sized; `written` is writable.
    unsafe {
        // A size query.
        let mut w = 0;
        assert_eq!(
            dfn_last_error_message(ptr::null_mut(), 0, &mut w),
            dfn_status::DFN_ERR_BUFFER_TOO_SMALL
        );
        assert_eq!(w, full.len() + 1);
        // Exactly enough.
        let mut buf = vec![0x55u8; full.len() + 1];
        assert_eq!(
            dfn_last_error_message(buf.as_mut_ptr().cast(), buf.len(), &mut w),
            dfn_status::DFN_OK
        );
        assert_eq!(w, full.len());
        assert_eq!(&buf[..w], full.as_bytes());
        assert_eq!(buf[w], 0);
        // One byte short: a truncated, NUL-terminated prefix and the needed size.
        let mut buf = vec![0x55u8; 10];
        assert_eq!(
            dfn_last_error_message(buf.as_mut_ptr().cast(), 10, &mut w),
            dfn_status::DFN_ERR_BUFFER_TOO_SMALL
        );
        assert_eq!(w, full.len() + 1);
        assert_eq!(&buf[..9], &full.as_bytes()[..9]);
        assert_eq!(buf[9], 0);
        // Reading it (even failing) does not change it; a success does not clear it.
        assert_eq!(dfn_character_tick(c), dfn_status::DFN_OK);
        assert_eq!(last_error(), full);
        // Messages are per thread.
        std::thread::spawn(|| assert_eq!(last_error(), ""))
            .join()
            .unwrap();
        // Joint names follow the same rules.
        let mut small = [0x55u8; 3];
        assert_eq!(
            dfn_model_joint_name(m, 1, small.as_mut_ptr().cast(), 3, &mut w),
            dfn_status::DFN_ERR_BUFFER_TOO_SMALL
        );
        assert_eq!(w, "LowerBack".len() + 1);
        assert_eq!(&small, b"Lo\0");
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

#[test]
fn control_layouts_match_the_header() {
    use std::mem::{align_of, offset_of, size_of};
    assert_eq!(size_of::<dfn_control>(), 24);
    assert_eq!(align_of::<dfn_control>(), 4);
    assert_eq!(offset_of!(dfn_control, style), 0);
    assert_eq!(offset_of!(dfn_control, has_velocity), 4);
    assert_eq!(offset_of!(dfn_control, velocity), 8);
    assert_eq!(offset_of!(dfn_control, has_turn), 16);
    assert_eq!(offset_of!(dfn_control, turn), 20);
    assert_eq!(size_of::<dfn_steering>(), 16);
    assert_eq!(offset_of!(dfn_steering, xz), 4);
    assert_eq!(offset_of!(dfn_steering, speed), 12);
    assert_eq!(define("DFN_STYLE_NONE"), "-1");
    assert_eq!(define("DFN_STEERING_OFF"), "0");
    assert_eq!(define("DFN_STEERING_TOWARD"), "1");
    assert_eq!(define("DFN_STEERING_ALONG"), "2");
    assert_eq!(define("DFN_STEERING_MAX_SPEED"), "20.0");
    assert_eq!(DFN_STEERING_MAX_SPEED, dfn_rt::Steering::MAX_SPEED);
    for line in [
        "typedef struct dfn_control {",
        "    int32_t style;",
        "    int32_t has_velocity;",
        "    float velocity[2];",
        "    int32_t has_turn;",
        "    float turn;\n} dfn_control;",
        "typedef struct dfn_steering {",
        "    uint32_t kind;",
        "    float xz[2];",
        "    float speed;\n} dfn_steering;",
        "    struct dfn_control control;",
        "    int32_t command_tracking;\n} dfn_character_options;",
    ] {
        assert!(HEADER.contains(line), "header lacks {line:?}");
    }
}

#[test]
fn style_queries_match_the_rust_model() {
    let bytes = control_bytes();
    let rust = Model::from_bytes(&bytes).unwrap();
    let m = load(&bytes);
    let plain = load(&tiny_bytes());
    // SAFETY: live models; valid out pointers and buffers; freed once.
    unsafe {
        let mut n = 99usize;
        assert_eq!(dfn_model_style_count(m, &mut n), dfn_status::DFN_OK);
        assert_eq!(n, 2);
        assert_eq!(name_of(dfn_model_style_name, m, 0), "idle");
        assert_eq!(name_of(dfn_model_style_name, m, 1), "walk");
        let walk = CString::new("walk").unwrap();
        assert_eq!(
            dfn_model_style_index(m, walk.as_ptr(), &mut n),
            dfn_status::DFN_OK
        );
        assert_eq!(n, 1);
        for (i, style) in rust.control().unwrap().styles.iter().enumerate() {
            let (mut speed, mut turn) = ([9.0f32; 3], [9.0f32; 3]);
            assert_eq!(
                dfn_model_style_ranges(m, i, speed.as_mut_ptr(), turn.as_mut_ptr()),
                dfn_status::DFN_OK
            );
            assert_eq!(&speed[..2], &style.speed);
            assert_eq!(&turn[..2], &style.turn);
            assert_eq!((speed[2], turn[2]), (9.0, 9.0), "two floats each");
        }
        let g_bytes = {
            let f = dfn_rt::model::ModelFile::from_bytes(&bytes).unwrap();
            let mut man = f.manifest.clone();
            man.control.as_mut().unwrap().style_guidance = 1.5;
            f.to_bytes_with(&man)
        };
        let gm = load(&g_bytes);
        for (model, want) in [(m, 0.0), (gm, 1.5), (plain, 0.0)] {
            let mut g = -1.0f32;
            assert_eq!(dfn_model_style_guidance(model, &mut g), dfn_status::DFN_OK);
            assert_eq!(g, want);
        }
        dfn_model_free(gm);
        assert_eq!(dfn_model_style_count(plain, &mut n), dfn_status::DFN_OK);
        assert_eq!(n, 0, "a model without control has no styles");
        dfn_model_free(m);
        dfn_model_free(plain);
    }
}

fn c_control(c: *const dfn_character) -> dfn_control {
    let mut k = dfn_control {
        style: 77,
        has_velocity: 77,
        velocity: [7.0; 2],
        has_turn: 77,
        turn: 7.0,
    };
    // SAFETY: live character, valid out pointer.
    assert_eq!(
        unsafe { dfn_character_control(c, &mut k) },
        dfn_status::DFN_OK
    );
    k
}

fn c_steering(c: *const dfn_character) -> dfn_steering {
    let mut s = dfn_steering {
        kind: 77,
        xz: [7.0; 2],
        speed: 7.0,
    };
    // SAFETY: live character, valid out pointer.
    assert_eq!(
        unsafe { dfn_character_steering(c, &mut s) },
        dfn_status::DFN_OK
    );
    s
}

#[test]
fn control_and_steering_match_the_rust_api_bit_for_bit() {
    use dfn_rt::{Control, Steering};
    let bytes = control_bytes();
    let model = Arc::new(Model::from_bytes(&bytes).unwrap());
    let m = load(&bytes);
    let walk = Control {
        style: Some(1),
        velocity: Some([0.2, 1.1]),
        turn: Some(-0.4),
    };
    let mut o = options(1, 21);
    o.control = walk.into();
    let c = character_with(m, &o);
    let mut r = Character::new(
        model.clone(),
        &dfn_rt::CharacterOptions {
            control: walk,
            ..seeded(1, 21)
        },
    )
    .unwrap();
    assert_eq!(c_snapshot(c), rust_snapshot(&r));
    let idle = CString::new("idle").unwrap();
    let mut n = 0u32;
    // SAFETY: for the whole block: live handles, valid pointers; freed once.
    unsafe {
        for t in 0..300 {
            match t {
                30 => {
                    let k = dfn_control {
                        style: 0,
                        has_velocity: 0,
                        velocity: [f32::NAN; 2], // ignored: no velocity command
                        has_turn: 1,
                        turn: 0.3,
                    };
                    assert_eq!(dfn_character_set_control(c, &k), dfn_status::DFN_OK);
                    r.set_control(Control {
                        style: Some(0),
                        velocity: None,
                        turn: Some(0.3),
                    })
                    .unwrap();
                }
                60 => {
                    assert_eq!(
                        dfn_character_steer_toward(c, 2.0, -3.0, 1.3),
                        dfn_status::DFN_OK
                    );
                    r.set_steering(Steering::Toward {
                        target: [2.0, -3.0],
                        speed: 1.3,
                    })
                    .unwrap();
                }
                90 => {
                    let walk = CString::new("walk").unwrap();
                    assert_eq!(
                        dfn_character_set_style_by_name(c, walk.as_ptr()),
                        dfn_status::DFN_OK
                    );
                    r.set_style_by_name("walk").unwrap();
                }
                150 => {
                    assert_eq!(
                        dfn_character_steer_along(c, -1.0, 0.25, 0.9),
                        dfn_status::DFN_OK
                    );
                    r.set_steering(Steering::Along {
                        direction: [-1.0, 0.25],
                        speed: 0.9,
                    })
                    .unwrap();
                }
                200 => {
                    assert_eq!(
                        dfn_character_set_style_by_name(c, idle.as_ptr()),
                        dfn_status::DFN_OK
                    );
                    r.set_style_by_name("idle").unwrap();
                }
                250 => {
                    assert_eq!(dfn_character_steer_off(c), dfn_status::DFN_OK);
                    r.set_steering(Steering::Off).unwrap();
                }
                _ => {}
            }
            assert_eq!(c_control(c), r.control().into(), "tick {t}");
            assert_eq!(c_steering(c), r.steering().into(), "tick {t}");
            assert_eq!(dfn_character_advance(c, 0.034, &mut n), dfn_status::DFN_OK);
            assert_eq!(n, r.advance(0.034).unwrap());
            assert_eq!(c_snapshot(c), rust_snapshot(&r), "tick {t}");
            assert_eq!(c_state(c), rust_state(&r), "tick {t}");
        }
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

#[test]
fn control_getters_report_what_was_set() {
    let m = load(&control_bytes());
    let c = character(m, 2);
    // SAFETY: live handles, valid pointers; freed once.
    unsafe {
        assert_eq!(c_control(c), dfn_control::default());
        assert_eq!(c_control(c).style, DFN_STYLE_NONE);
        assert_eq!(
            c_steering(c),
            dfn_steering {
                kind: DFN_STEERING_OFF,
                xz: [0.0; 2],
                speed: 0.0
            }
        );
        let k = dfn_control {
            style: 1,
            has_velocity: 5, // any non-zero value
            velocity: [0.5, -0.25],
            has_turn: 0,
            turn: 123.0, // ignored
        };
        assert_eq!(dfn_character_set_control(c, &k), dfn_status::DFN_OK);
        assert_eq!(
            c_control(c),
            dfn_control {
                style: 1,
                has_velocity: 1,
                velocity: [0.5, -0.25],
                has_turn: 0,
                turn: 0.0
            }
        );
        assert_eq!(
            dfn_character_steer_toward(c, 1.0, 2.0, 0.0),
            dfn_status::DFN_OK
        );
        assert_eq!(
            c_steering(c),
            dfn_steering {
                kind: DFN_STEERING_TOWARD,
                xz: [1.0, 2.0],
                speed: 0.0
            }
        );
        assert_eq!(
            dfn_character_steer_along(c, 0.0, -1.0, DFN_STEERING_MAX_SPEED),
            dfn_status::DFN_OK
        );
        assert_eq!(
            c_steering(c),
            dfn_steering {
                kind: DFN_STEERING_ALONG,
                xz: [0.0, -1.0],
                speed: 20.0
            }
        );
        // The snapshot carries both.
        let snap = c_snapshot(c);
        let other = character(m, 9);
        assert_eq!(
            dfn_character_restore(other, snap.as_ptr(), snap.len()),
            dfn_status::DFN_OK
        );
        assert_eq!(c_control(other), c_control(c));
        assert_eq!(c_steering(other), c_steering(c));
        let mut n = 0;
        for _ in 0..20 {
            assert_eq!(dfn_character_advance(c, 0.05, &mut n), dfn_status::DFN_OK);
            assert_eq!(
                dfn_character_advance(other, 0.05, &mut n),
                dfn_status::DFN_OK
            );
            assert_eq!(c_state(c), c_state(other));
        }
        dfn_character_free(other);
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

#[test]
fn sampling_by_mode_matches_the_rust_api() {
    use dfn_rt::model::Sampling;
    let free = Sampling {
        future: 0.5,
        current: 0.25,
    };
    let bytes = {
        let f = dfn_rt::model::ModelFile::from_bytes(&control_bytes()).unwrap();
        let mut man = f.manifest.clone();
        man.control.as_mut().unwrap().free_sampling = Some(free);
        f.to_bytes_with(&man)
    };
    let rust = Model::from_bytes(&bytes).unwrap();
    let m = load(&bytes);
    let plain = load(&tiny_bytes());
    let get = |f: unsafe extern "C" fn(*const dfn_model, *mut f32, *mut f32) -> dfn_status,
               m: *const dfn_model| {
        let (mut a, mut b) = (-1.0f32, -1.0f32);
        // SAFETY: live model, valid out pointers.
        assert_eq!(unsafe { f(m, &mut a, &mut b) }, dfn_status::DFN_OK);
        (a, b)
    };
    assert_eq!(get(dfn_model_free_sampling, m), (free.future, free.current));
    let s = rust.sampling();
    assert_eq!(get(dfn_model_sampling, m), (s.future, s.current));
    assert_eq!(
        get(dfn_model_free_sampling, plain),
        get(dfn_model_sampling, plain),
        "a model without control: one sampling"
    );
    let c = character_with(m, &options(1, 21));
    let of = |c: *const dfn_character| {
        let (mut a, mut b) = (-1.0f32, -1.0f32);
        // SAFETY: live character, valid out pointers.
        assert_eq!(
            unsafe { dfn_character_sampling(c, &mut a, &mut b) },
            dfn_status::DFN_OK
        );
        (a, b)
    };
    // SAFETY: live handles; freed once.
    unsafe {
        assert_eq!(of(c), (free.future, free.current), "undirected");
        assert_eq!(dfn_character_set_temperature(c, 2.0), dfn_status::DFN_OK);
        assert_eq!(of(c), (2.0 * free.future, 2.0 * free.current));
        assert_eq!(
            dfn_character_steer_along(c, 1.0, 0.0, 1.0),
            dfn_status::DFN_OK
        );
        assert_eq!(of(c), (2.0 * s.future, 2.0 * s.current), "steered");
        dfn_character_free(c);
        dfn_model_free(m);
        dfn_model_free(plain);
    }
}

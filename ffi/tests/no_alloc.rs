//! Proof that the C ABI's per-tick surface allocates nothing: a counting global allocator wraps
//! the system allocator; after `dfn_character_new`, the exported functions for advancing,
//! ticking, reading poses and world positions, priming, resetting, settings, snapshot/restore,
//! model queries and the last-error message, and (after `dfn_rig_load_*` and
//! `dfn_rig_scratch_new`) `dfn_rig_apply` and the rig queries, on their success *and* error
//! paths (NULL arguments, bad numbers, small buffers, bad snapshots, a scratch of another rig),
//! must allocate zero times; so must placing a character and reading its place
//! (`dfn_character_set_position`, `_root_position`, `_world_positions_from`), and the control
//! surface (styles, `dfn_character_set_control`, `_set_style_by_name`, steering, and ticking
//! while steering) on a controllable model.
//!
//! Allocations are counted per thread (the test harness's other threads do not count).

#[path = "../../tests/common/alloc.rs"]
mod alloc;
mod common;

use alloc::{Counting, counted};
use common::*;
use dfn::*;
use dfn_status::*;
use std::ptr::{null, null_mut};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn counting_allocator_counts() {
    let ((), n) = counted(|| drop(std::hint::black_box(vec![1u8; 10])));
    assert_eq!(n, 1);
}

#[test]
fn per_tick_surface_allocates_nothing() {
    // The real DFN sizes, so every buffer has its production size.
    let m = load(&dfn_sized_bytes());
    let c = character(m, 7);
    let j = 24;
    let mut pose = vec![ID; j];
    let mut root = ID;
    let mut xyz = vec![0.0f32; 3 * j];
    let mut parents = vec![0i32; j];
    let mut size = 0usize;
    // SAFETY: live character, valid out pointer.
    unsafe { dfn_character_snapshot_size(c, &mut size) };
    let mut snap = vec![0u8; size];
    let mut bad_snap = vec![0u8; size];
    let frames = 40;
    let rot = [0.0f32, 0.0, 0.0, 1.0].repeat(frames * j);
    let hips: Vec<f32> = (0..frames)
        .flat_map(|i| [0.0, 0.95, i as f32 * 0.04])
        .collect();
    let mut bad_rot = rot.clone();
    bad_rot[(5 * j + 3) * 4] = f32::NAN;
    let mut msg = [0u8; DFN_ERROR_MESSAGE_MAX];
    let mut name = [0u8; 64];
    let bad_name = b"jump\0";
    // A glTF rig (the project's mannequin) driven by the character.
    let glb = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/mannequin.glb"
    ))
    .expect("assets/mannequin.glb");
    let (mut rig, mut other_rig, mut rs, mut other_rs) =
        (null_mut(), null_mut(), null_mut(), null_mut());
    // SAFETY: a valid slice, a live model, valid out pointers.
    unsafe {
        for r in [&mut rig, &mut other_rig] {
            let s = dfn_rig_load_bytes(glb.as_ptr(), glb.len(), m, null(), null(), r);
            assert_eq!(s, DFN_OK, "{}", last_error());
        }
        assert_eq!(dfn_rig_scratch_new(rig, &mut rs), DFN_OK);
        assert_eq!(dfn_rig_scratch_new(other_rig, &mut other_rs), DFN_OK);
    }
    let mut rj = 0usize;
    // SAFETY: a live rig, a valid out pointer.
    unsafe { dfn_rig_joint_count(rig, &mut rj) };
    let trs0 = dfn_trs {
        translation: [0.0; 3],
        rotation: [0.0, 0.0, 0.0, 1.0],
        scale: [1.0; 3],
    };
    let mut trs = vec![trs0; rj];
    let mut skin = vec![0.0f32; 16 * rj];
    let mut rig_parents = vec![0i32; rj];

    // Warm up once outside the count: the first use of a thread-local on this thread.
    // SAFETY: live character; NaN is rejected.
    unsafe { dfn_character_advance(c, f64::NAN, null_mut()) };

    let (errors, n) = counted(|| {
        let mut errors = 0usize;
        let mut e = |s: dfn_status| {
            assert_ne!(s, DFN_OK);
            errors += 1;
        };
        // SAFETY: for the whole block: live handles; every buffer is as large as the length passed,
        // except where a call is meant to fail.
        unsafe {
            assert_eq!(
                dfn_character_prime(c, rot.as_ptr(), hips.as_ptr(), frames, 11),
                DFN_OK
            );
            let mut dt = 0.004;
            let mut total = 0u64;
            let mut k = 0;
            while total < 1_500 {
                dt = if dt > 0.05 { 0.003 } else { dt * 1.37 };
                let mut ran = 0u32;
                assert_eq!(dfn_character_advance(c, dt, &mut ran), DFN_OK);
                total += ran as u64;
                let mut a = 0.0f32;
                assert_eq!(dfn_character_alpha(c, &mut a), DFN_OK);
                assert_eq!(
                    dfn_character_interpolated_pose(c, a, pose.as_mut_ptr(), j, &mut root),
                    DFN_OK
                );
                assert_eq!(
                    dfn_character_pose(c, pose.as_mut_ptr(), j, &mut root),
                    DFN_OK
                );
                assert_eq!(
                    dfn_character_world_positions(c, xyz.as_mut_ptr(), j),
                    DFN_OK
                );
                let mut pinned = 0;
                assert_eq!(dfn_character_foot_pinned(c, 0, &mut pinned), DFN_OK);
                assert_eq!(
                    dfn_rig_apply(rig, rs, c, a, trs.as_mut_ptr(), rj, skin.as_mut_ptr(), rj),
                    DFN_OK
                );
                assert_eq!(
                    dfn_rig_apply(rig, rs, c, -1.0, trs.as_mut_ptr(), rj, null_mut(), 0),
                    DFN_OK
                );
                k += 1;
                if k % 97 == 0 {
                    let mut w = 0;
                    assert_eq!(
                        dfn_character_snapshot(c, snap.as_mut_ptr(), size, &mut w),
                        DFN_OK
                    );
                    let mut ran = 0;
                    assert_eq!(dfn_character_advance(c, 0.1, &mut ran), DFN_OK);
                    assert_eq!(dfn_character_restore(c, snap.as_ptr(), size), DFN_OK);
                    assert_eq!(dfn_character_tick(c), DFN_OK);
                }
            }
            let (mut u, mut f, mut d, mut z, mut q) = (0u64, 0f32, 0f64, 0usize, 0u32);
            assert_eq!(dfn_character_ticks(c, &mut u), DFN_OK);
            assert_eq!(dfn_character_fault_ticks(c, &mut u), DFN_OK);
            assert_eq!(dfn_character_tick_seconds(c, &mut d), DFN_OK);
            assert_eq!(dfn_character_joint_count(c, &mut z), DFN_OK);
            assert_eq!(dfn_character_temperature(c, &mut f), DFN_OK);
            assert_eq!(dfn_character_set_temperature(c, 0.5), DFN_OK);
            let mut lock = 0;
            assert_eq!(dfn_character_foot_lock(c, &mut lock), DFN_OK);
            assert_eq!(dfn_character_set_foot_lock(c, 0), DFN_OK);
            assert_eq!(dfn_character_set_foot_lock(c, 1), DFN_OK);
            assert_eq!(dfn_character_command_tracking(c, &mut lock), DFN_OK);
            assert_eq!(dfn_character_set_command_tracking(c, 0), DFN_OK);
            assert_eq!(dfn_character_set_command_tracking(c, 1), DFN_OK);
            assert_eq!(dfn_character_max_ticks_per_advance(c, &mut q), DFN_OK);
            assert_eq!(dfn_character_set_max_ticks_per_advance(c, 5), DFN_OK);
            assert_eq!(dfn_character_snapshot_size(c, &mut z), DFN_OK);
            assert_eq!(dfn_character_reset(c, 1, 99), DFN_OK);
            // Model queries used per frame by some hosts.
            assert_eq!(dfn_model_joint_count(m, &mut z), DFN_OK);
            assert_eq!(dfn_model_joint_parents(m, parents.as_mut_ptr(), j), DFN_OK);
            assert_eq!(dfn_model_rest_pose(m, pose.as_mut_ptr(), j), DFN_OK);
            assert_eq!(dfn_model_rate_hz(m, &mut f), DFN_OK);
            assert_eq!(
                dfn_model_joint_name(m, 3, name.as_mut_ptr().cast(), 64, &mut z),
                DFN_OK
            );
            assert_eq!(
                dfn_model_seed_state_name(m, 1, name.as_mut_ptr().cast(), 64, &mut z),
                DFN_OK
            );
            assert_eq!(
                dfn_model_seed_state_index(m, c"walk".as_ptr(), &mut z),
                DFN_OK
            );

            // Rig queries.
            assert_eq!(dfn_rig_joint_count(rig, &mut z), DFN_OK);
            assert_eq!(
                dfn_rig_joint_parents(rig, rig_parents.as_mut_ptr(), rj),
                DFN_OK
            );
            assert_eq!(dfn_rig_rest_pose(rig, trs.as_mut_ptr(), rj), DFN_OK);
            assert_eq!(dfn_rig_hips_joint(rig, &mut z), DFN_OK);
            assert_eq!(dfn_rig_root_scale(rig, &mut f), DFN_OK);
            assert_eq!(
                dfn_rig_joint_name(rig, 3, name.as_mut_ptr().cast(), 64, &mut z),
                DFN_OK
            );
            assert_eq!(
                dfn_rig_joint_bone(rig, 3, name.as_mut_ptr().cast(), 64, &mut z),
                DFN_OK
            );

            // Error paths, each recording its message, and reading the message.
            let (t, sk) = (trs.as_mut_ptr(), skin.as_mut_ptr());
            e(dfn_rig_apply(rig, rs, c, 0.5, t, rj - 1, sk, rj));
            e(dfn_rig_apply(rig, rs, c, 0.5, t, rj, sk, 1));
            e(dfn_rig_apply(rig, rs, c, f32::NAN, t, rj, sk, rj));
            e(dfn_rig_apply(rig, other_rs, c, 0.5, t, rj, sk, rj));
            e(dfn_rig_apply(rig, null_mut(), c, 0.5, t, rj, sk, rj));
            e(dfn_rig_apply(rig, rs, null(), 0.5, t, rj, sk, rj));
            e(dfn_rig_apply(null(), rs, c, 0.5, t, rj, sk, rj));
            e(dfn_rig_joint_name(
                rig,
                rj,
                name.as_mut_ptr().cast(),
                64,
                &mut z,
            ));
            e(dfn_rig_joint_parents(rig, rig_parents.as_mut_ptr(), 1));
            e(dfn_character_advance(c, f64::NAN, &mut q));
            e(dfn_character_advance(c, -1.0, &mut q));
            e(dfn_character_advance(c, f64::INFINITY, &mut q));
            e(dfn_character_advance(null_mut(), 0.1, &mut q));
            e(dfn_character_advance(c, 0.1, null_mut()));
            e(dfn_character_tick(null_mut()));
            e(dfn_character_pose(c, pose.as_mut_ptr(), 3, &mut root));
            e(dfn_character_pose(c, null_mut(), j, &mut root));
            e(dfn_character_interpolated_pose(
                c,
                0.5,
                pose.as_mut_ptr(),
                3,
                &mut root,
            ));
            e(dfn_character_interpolated_pose(
                c,
                f32::NAN,
                pose.as_mut_ptr(),
                j,
                &mut root,
            ));
            e(dfn_character_interpolated_pose(
                c,
                0.5,
                pose.as_mut_ptr(),
                j,
                null_mut(),
            ));
            e(dfn_character_world_positions(c, xyz.as_mut_ptr(), 1));
            e(dfn_character_alpha(null(), &mut f));
            let mut w = 0;
            e(dfn_character_snapshot(c, snap.as_mut_ptr(), 10, &mut w));
            e(dfn_character_restore(c, snap.as_ptr(), 10));
            bad_snap.copy_from_slice(&snap);
            bad_snap[size / 2] ^= 1;
            e(dfn_character_restore(c, bad_snap.as_ptr(), size));
            bad_snap[size / 2] ^= 1;
            bad_snap[0] ^= 1;
            e(dfn_character_restore(c, bad_snap.as_ptr(), size));
            e(dfn_character_prime(
                c,
                bad_rot.as_ptr(),
                hips.as_ptr(),
                frames,
                1,
            ));
            e(dfn_character_prime(c, rot.as_ptr(), hips.as_ptr(), 0, 1));
            e(dfn_character_prime(
                c,
                rot.as_ptr(),
                hips.as_ptr(),
                DFN_MAX_PREFIX_FRAMES + 1,
                1,
            ));
            e(dfn_character_restore(c, snap.as_ptr(), size - 1));
            e(dfn_character_reset(c, 99, 1));
            e(dfn_character_set_temperature(c, f32::NAN));
            e(dfn_character_set_max_ticks_per_advance(c, 0));
            e(dfn_model_joint_name(
                m,
                99,
                name.as_mut_ptr().cast(),
                64,
                &mut z,
            ));
            e(dfn_model_joint_name(
                m,
                3,
                name.as_mut_ptr().cast(),
                2,
                &mut z,
            ));
            e(dfn_model_seed_state_index(
                m,
                bad_name.as_ptr().cast(),
                &mut z,
            ));
            e(dfn_model_joint_parents(m, parents.as_mut_ptr(), 2));
            let mut n = 0;
            assert_eq!(
                dfn_last_error_message(msg.as_mut_ptr().cast(), msg.len(), &mut n),
                DFN_OK
            );
            assert!(n > 0);
            e(dfn_last_error_message(msg.as_mut_ptr().cast(), 4, &mut n));
            // After all that, the stream goes on.
            let mut ran = 0;
            assert_eq!(dfn_character_advance(c, 0.5, &mut ran), DFN_OK);
        }
        errors
    });
    assert_eq!(
        n, 0,
        "the C ABI's per-tick surface allocated {n} times ({errors} error paths)"
    );
    assert!(errors >= 34);
    // The last message is the one the error paths recorded (checked outside the count).
    assert!(last_error().starts_with("dfn_model_joint_parents: buffer too small"));
    // SAFETY: live handles, freed once.
    unsafe {
        dfn_rig_scratch_free(rs);
        dfn_rig_scratch_free(other_rs);
        dfn_rig_free(rig);
        dfn_rig_free(other_rig);
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

#[test]
fn control_surface_allocates_nothing() {
    // The controllable fixture at the real DFN sizes.
    let m = load(&dfn_sized_control_bytes());
    let plain = load(&dfn_sized_bytes());
    let mut o = options(1, 3);
    o.control = dfn_control {
        style: 1,
        has_velocity: 1,
        velocity: [0.0, 1.0],
        has_turn: 1,
        turn: 0.1,
    };
    let c = character_with(m, &o);
    let p = character(plain, 3);
    let j = 24;
    let mut pose = vec![ID; j];
    let mut root = ID;
    let mut size = 0usize;
    // SAFETY: live character, valid out pointer.
    unsafe { dfn_character_snapshot_size(c, &mut size) };
    let mut snap = vec![0u8; size];
    let mut name = [0u8; 64];
    // Warm up once outside the count: the first use of a thread-local on this thread.
    // SAFETY: live character; NaN is rejected.
    unsafe { dfn_character_advance(c, f64::NAN, null_mut()) };
    let waypoints = [(2.0f32, 0.0f32), (2.0, 2.0), (0.0, 2.0), (0.0, 0.0)];

    let (errors, n) = counted(|| {
        let mut errors = 0usize;
        let mut e = |s: dfn_status| {
            assert_ne!(s, DFN_OK);
            errors += 1;
        };
        // SAFETY: for the whole block: live handles; every buffer is as large as the length
        // passed, except where a call is meant to fail.
        unsafe {
            let mut z = 0usize;
            let (mut sp, mut tu) = ([0.0f32; 2], [0.0f32; 2]);
            assert_eq!(dfn_model_style_count(m, &mut z), DFN_OK);
            assert_eq!(
                dfn_model_style_name(m, 1, name.as_mut_ptr().cast(), 64, &mut z),
                DFN_OK
            );
            assert_eq!(dfn_model_style_index(m, c"walk".as_ptr(), &mut z), DFN_OK);
            assert_eq!(
                dfn_model_style_ranges(m, 1, sp.as_mut_ptr(), tu.as_mut_ptr()),
                DFN_OK
            );
            let mut k = dfn_control::default();
            let mut st = dfn_steering {
                kind: 0,
                xz: [0.0; 2],
                speed: 0.0,
            };
            for t in 0..1_500 {
                if t % 100 == 0 {
                    let (x, zz) = waypoints[(t / 100) % 4];
                    assert_eq!(dfn_character_steer_toward(c, x, zz, 1.2), DFN_OK);
                }
                if t % 300 == 150 {
                    assert_eq!(dfn_character_steer_along(c, -1.0, 0.5, 0.8), DFN_OK);
                }
                if t % 250 == 0 {
                    let style = if t % 500 == 0 { c"idle" } else { c"walk" };
                    assert_eq!(dfn_character_set_style_by_name(c, style.as_ptr()), DFN_OK);
                }
                if t % 350 == 0 {
                    assert_eq!(dfn_character_control(c, &mut k), DFN_OK);
                    k.velocity = [0.3, 0.5];
                    assert_eq!(dfn_character_set_control(c, &k), DFN_OK);
                }
                let mut ran = 0u32;
                assert_eq!(dfn_character_advance(c, 0.02, &mut ran), DFN_OK);
                let mut a = 0.0f32;
                assert_eq!(dfn_character_alpha(c, &mut a), DFN_OK);
                assert_eq!(
                    dfn_character_interpolated_pose(c, a, pose.as_mut_ptr(), j, &mut root),
                    DFN_OK
                );
                assert_eq!(dfn_character_steering(c, &mut st), DFN_OK);
                if t % 397 == 0 {
                    let mut w = 0;
                    assert_eq!(
                        dfn_character_snapshot(c, snap.as_mut_ptr(), size, &mut w),
                        DFN_OK
                    );
                    assert_eq!(dfn_character_advance(c, 0.1, &mut ran), DFN_OK);
                    assert_eq!(dfn_character_restore(c, snap.as_ptr(), size), DFN_OK);
                }
            }
            assert_eq!(dfn_character_steer_off(c), DFN_OK);
            assert_eq!(dfn_character_tick(c), DFN_OK);
            assert_eq!(dfn_character_reset(c, 0, 5), DFN_OK);
            assert_eq!(
                dfn_character_set_control(c, &dfn_control::default()),
                DFN_OK
            );
            // Error paths.
            let bad = |f: fn(&mut dfn_control)| {
                let mut k = dfn_control::default();
                f(&mut k);
                k
            };
            e(dfn_character_set_control(c, &bad(|k| k.style = 9)));
            e(dfn_character_set_control(c, &bad(|k| k.style = -5)));
            e(dfn_character_set_control(
                c,
                &bad(|k| {
                    k.has_velocity = 1;
                    k.velocity = [f32::NAN, 0.0];
                }),
            ));
            e(dfn_character_set_control(
                c,
                &bad(|k| {
                    k.has_turn = 1;
                    k.turn = f32::INFINITY;
                }),
            ));
            e(dfn_character_set_control(c, null()));
            e(dfn_character_set_style_by_name(c, c"jump".as_ptr()));
            e(dfn_character_steer_along(c, 0.0, 0.0, 1.0));
            e(dfn_character_steer_toward(c, f32::NAN, 0.0, 1.0));
            e(dfn_character_steer_toward(c, 0.0, 0.0, -1.0));
            e(dfn_character_steer_off(null_mut()));
            e(dfn_character_control(c, null_mut()));
            e(dfn_character_steering(null(), &mut st));
            e(dfn_model_style_index(m, c"jump".as_ptr(), &mut z));
            e(dfn_model_style_name(
                m,
                9,
                name.as_mut_ptr().cast(),
                64,
                &mut z,
            ));
            e(dfn_model_style_name(
                m,
                1,
                name.as_mut_ptr().cast(),
                2,
                &mut z,
            ));
            e(dfn_model_style_ranges(
                m,
                9,
                sp.as_mut_ptr(),
                tu.as_mut_ptr(),
            ));
            // A model without control.
            e(dfn_character_set_control(p, &bad(|k| k.style = 0)));
            e(dfn_character_set_style_by_name(p, c"walk".as_ptr()));
            e(dfn_character_steer_toward(p, 1.0, 0.0, 1.0));
            e(dfn_model_style_index(plain, c"walk".as_ptr(), &mut z));
            assert_eq!(dfn_character_steer_off(p), DFN_OK);
            assert_eq!(dfn_character_tick(p), DFN_OK);
        }
        errors
    });
    assert_eq!(
        n, 0,
        "the control surface allocated {n} times ({errors} error paths)"
    );
    assert_eq!(errors, 20);
    // SAFETY: live handles, freed once.
    unsafe {
        dfn_character_free(c);
        dfn_character_free(p);
        dfn_model_free(m);
        dfn_model_free(plain);
    }
}

/// A count of ticks left that loses one per call.
unsafe extern "C" fn one_less(user: *mut std::ffi::c_void) -> u32 {
    // SAFETY: the test passes a live `u32`.
    let left = unsafe { &mut *(user as *mut u32) };
    *left = left.saturating_sub(1);
    *left
}

#[test]
fn crowd_surface_allocates_nothing() {
    let m = load(&dfn_sized_control_bytes());
    let cs: Vec<*mut dfn_character> = (0..5).map(|i| character(m, i)).collect();
    let mut k = null_mut();
    // SAFETY: a live model and a valid out pointer.
    assert_eq!(unsafe { dfn_crowd_new(m, 5, &mut k) }, DFN_OK);
    let twice = [cs[0], cs[0]];
    let mut ran = 0u64;
    let ((), n) = counted(|| {
        // SAFETY: live handles; the arrays hold live characters (or the errors under test).
        unsafe {
            for i in 0..300 {
                assert_eq!(dfn_crowd_tick(k, cs.as_ptr(), cs.len()), DFN_OK);
                let dt = 0.004 + (i % 7) as f64 * 0.01;
                assert_eq!(dfn_crowd_advance(k, cs.as_ptr(), 3, dt, &mut ran), DFN_OK);
                let budget = dfn_budget_from_seconds(0.001, 0.0004);
                let p = [3.0, -1.0, f32::NAN, 0.5, 2.0];
                let mut r = dfn_budget_report::default();
                assert_eq!(
                    dfn_crowd_advance_within(k, cs.as_ptr(), 5, p.as_ptr(), dt, &budget, &mut r),
                    DFN_OK
                );
                assert_eq!(
                    dfn_crowd_advance_within(k, cs.as_ptr(), 5, null(), dt, &budget, &mut r),
                    DFN_ERR_NULL
                );
                let mut left = 3u32;
                let user = &mut left as *mut u32 as *mut std::ffi::c_void;
                assert_eq!(
                    dfn_crowd_advance_until(
                        k,
                        cs.as_ptr(),
                        5,
                        p.as_ptr(),
                        dt,
                        &budget,
                        Some(one_less),
                        user,
                        &mut r,
                    ),
                    DFN_OK
                );
                assert_eq!(
                    dfn_crowd_advance_until(
                        k,
                        cs.as_ptr(),
                        5,
                        p.as_ptr(),
                        dt,
                        &budget,
                        None,
                        user,
                        &mut r,
                    ),
                    DFN_ERR_NULL
                );
            }
            assert_eq!(dfn_crowd_tick(k, twice.as_ptr(), 2), DFN_ERR_INVALID_ARG);
            assert_eq!(dfn_crowd_tick(k, null(), 2), DFN_ERR_NULL);
            assert_eq!(
                dfn_crowd_advance(k, cs.as_ptr(), 2, f64::NAN, &mut ran),
                DFN_ERR_INVALID_ARG
            );
        }
    });
    assert_eq!(n, 0, "the crowd surface allocated {n} times");
    // SAFETY: live handles, each freed once.
    unsafe {
        dfn_crowd_free(k);
        for c in cs {
            dfn_character_free(c);
        }
        dfn_model_free(m);
    }
}

#[test]
fn placement_allocates_nothing() {
    let m = load(&dfn_sized_bytes());
    let c = character(m, 7);
    let mut xyz = vec![0.0f32; 3 * 24];
    let mut p = [0.0f64; 3];
    let ((), n) = counted(|| {
        // SAFETY: live handles, buffers of the sizes passed; the error paths get NULL, bad
        // numbers and a small buffer.
        unsafe {
            for i in 0..300 {
                let x = 10_000.0 + 300.0 * (i % 2) as f64;
                assert_eq!(dfn_character_set_position(c, x, -x), DFN_OK);
                assert_eq!(dfn_character_tick(c), DFN_OK);
                assert_eq!(dfn_character_root_position(c, p.as_mut_ptr()), DFN_OK);
                let s = dfn_character_world_positions_from(c, p.as_ptr(), xyz.as_mut_ptr(), 24);
                assert_eq!(s, DFN_OK);
            }
            let e = |s: dfn_status| assert_ne!(s, DFN_OK);
            e(dfn_character_set_position(c, f64::NAN, 0.0));
            e(dfn_character_set_position(c, 1e12, 0.0));
            e(dfn_character_set_position(null_mut(), 0.0, 0.0));
            e(dfn_character_root_position(null(), p.as_mut_ptr()));
            e(dfn_character_world_positions_from(
                c,
                null(),
                xyz.as_mut_ptr(),
                24,
            ));
            e(dfn_character_world_positions_from(
                c,
                p.as_ptr(),
                xyz.as_mut_ptr(),
                1,
            ));
            let bad = [f64::INFINITY; 3];
            e(dfn_character_world_positions_from(
                c,
                bad.as_ptr(),
                xyz.as_mut_ptr(),
                24,
            ));
        }
    });
    assert_eq!(n, 0, "placement allocated {n} times");
    // SAFETY: live handles, freed once.
    unsafe {
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

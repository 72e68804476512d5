//! `dfn_crowd_*`: characters ticked together through the C ABI equal the same characters
//! ticked alone (bit for bit, through `dfn_character_tick` / `_advance`), chunks on several
//! threads equal one thread, and bad calls (NULL, too many, a character twice, another model,
//! a bad dt) fail with a clear status and change nothing.

mod common;
use common::*;
use dfn::*;
use std::ptr::{null, null_mut};

/// The pose and root of character `c`, as bits.
fn pose_bits(c: *const dfn_character) -> Vec<u32> {
    let mut pose = vec![SENTINEL; 64];
    let mut root = SENTINEL;
    // SAFETY: a live character, a 64-transform buffer, a writable root.
    let s = unsafe { dfn_character_pose(c, pose.as_mut_ptr(), pose.len(), &mut root) };
    assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
    pose.iter()
        .chain(std::iter::once(&root))
        .flat_map(|t| t.rotation.iter().chain(&t.translation))
        .map(|v| v.to_bits())
        .collect()
}

/// `n` characters of `m`: seeds, seed states, and a walking style on every third.
fn characters(m: *const dfn_model, n: usize) -> Vec<*mut dfn_character> {
    (0..n)
        .map(|i| {
            let c = character_with(m, &options(i % 2, 40 + i as u64));
            if i % 3 == 1 {
                let walk = c"walk";
                // SAFETY: a live character and a NUL-terminated name.
                let s = unsafe { dfn_character_set_style_by_name(c, walk.as_ptr()) };
                assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
            }
            c
        })
        .collect()
}

fn free(cs: &[*mut dfn_character]) {
    for &c in cs {
        // SAFETY: live handles, each freed once.
        unsafe { dfn_character_free(c) };
    }
}

fn new_crowd(m: *const dfn_model, capacity: usize) -> *mut dfn_crowd {
    let mut k = null_mut();
    // SAFETY: a live model and a valid out pointer.
    let s = unsafe { dfn_crowd_new(m, capacity, &mut k) };
    assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
    k
}

#[test]
fn a_crowd_equals_each_character_alone() {
    let m = load(&dfn_sized_control_bytes());
    let crowd_chars = characters(m, 11);
    let alone = characters(m, 11);
    let k = new_crowd(m, 12);
    let mut dt = 0.004;
    // SAFETY: live handles; the arrays hold `len` live, distinct characters.
    unsafe {
        for t in 0..150 {
            if t % 2 == 0 {
                assert_eq!(
                    dfn_crowd_tick(k, crowd_chars.as_ptr(), crowd_chars.len()),
                    dfn_status::DFN_OK
                );
                for &c in &alone {
                    assert_eq!(dfn_character_tick(c), dfn_status::DFN_OK);
                }
            } else {
                dt = if dt > 0.06 { 0.003 } else { dt * 1.4 };
                let mut ran = 0u64;
                assert_eq!(
                    dfn_crowd_advance(k, crowd_chars.as_ptr(), crowd_chars.len(), dt, &mut ran),
                    dfn_status::DFN_OK
                );
                let mut want = 0u64;
                for &c in &alone {
                    let mut n = 0u32;
                    assert_eq!(dfn_character_advance(c, dt, &mut n), dfn_status::DFN_OK);
                    want += n as u64;
                }
                assert_eq!(ran, want, "step {t}");
            }
            for (i, (&a, &b)) in alone.iter().zip(&crowd_chars).enumerate() {
                assert_eq!(pose_bits(a), pose_bits(b), "step {t}, character {i}");
            }
        }
        dfn_crowd_free(k);
    }
    free(&crowd_chars);
    free(&alone);
    // SAFETY: a live model, freed once.
    unsafe { dfn_model_free(m) };
}

#[test]
fn chunks_on_threads_equal_one_thread() {
    let m = load(&dfn_sized_control_bytes());
    let single = characters(m, 12);
    let threaded = characters(m, 12);
    let k = new_crowd(m, 12);
    // SAFETY: live handles, distinct characters.
    unsafe {
        for _ in 0..40 {
            assert_eq!(dfn_crowd_tick(k, single.as_ptr(), 12), dfn_status::DFN_OK);
        }
        dfn_crowd_free(k);
    }
    // Each thread its own crowd and its own characters (handles passed as integers).
    let addr = m as usize;
    std::thread::scope(|s| {
        for chunk in threaded.chunks(4) {
            let handles: Vec<usize> = chunk.iter().map(|&c| c as usize).collect();
            s.spawn(move || {
                let m = addr as *const dfn_model;
                let hs: Vec<*mut dfn_character> =
                    handles.iter().map(|&h| h as *mut dfn_character).collect();
                let k = new_crowd(m, 4);
                // SAFETY: live handles used by this thread only; the crowd freed once.
                unsafe {
                    for _ in 0..40 {
                        assert_eq!(dfn_crowd_tick(k, hs.as_ptr(), hs.len()), dfn_status::DFN_OK);
                    }
                    dfn_crowd_free(k);
                }
            });
        }
    });
    for (i, (&a, &b)) in single.iter().zip(&threaded).enumerate() {
        assert_eq!(pose_bits(a), pose_bits(b), "character {i}");
    }
    free(&single);
    free(&threaded);
    // SAFETY: a live model, freed once.
    unsafe { dfn_model_free(m) };
}

#[test]
fn bad_calls_fail_clearly_and_change_nothing() {
    let m = load(&dfn_sized_control_bytes());
    let other = load(&dfn_sized_control_bytes());
    let cs = characters(m, 3);
    let stranger = characters(other, 1);
    let before: Vec<Vec<u32>> = cs.iter().map(|&c| pose_bits(c)).collect();
    let k = new_crowd(m, 2);
    let mut ran = 7u64;
    // SAFETY: every call gets live handles or the NULL it is tested with.
    unsafe {
        let mut k0 = null_mut();
        expect_err(
            dfn_crowd_new(m, 0, &mut k0),
            dfn_status::DFN_ERR_INVALID_ARG,
            &["capacity"],
        );
        assert!(k0.is_null());
        expect_err(
            dfn_crowd_new(null(), 4, &mut k0),
            dfn_status::DFN_ERR_NULL,
            &["model"],
        );
        expect_err(
            dfn_crowd_new(m, 4, null_mut()),
            dfn_status::DFN_ERR_NULL,
            &["out"],
        );
        expect_err(
            dfn_crowd_tick(null_mut(), cs.as_ptr(), 1),
            dfn_status::DFN_ERR_NULL,
            &["crowd"],
        );
        expect_err(
            dfn_crowd_tick(k, null(), 1),
            dfn_status::DFN_ERR_NULL,
            &["characters"],
        );
        expect_err(
            dfn_crowd_tick(k, cs.as_ptr(), 3),
            dfn_status::DFN_ERR_BUFFER_TOO_SMALL,
            &["capacity 2"],
        );
        let twice = [cs[0], cs[0]];
        expect_err(
            dfn_crowd_tick(k, twice.as_ptr(), 2),
            dfn_status::DFN_ERR_INVALID_ARG,
            &["twice"],
        );
        let with_null = [cs[0], null_mut()];
        expect_err(
            dfn_crowd_tick(k, with_null.as_ptr(), 2),
            dfn_status::DFN_ERR_NULL,
            &["characters[1]"],
        );
        let mixed = [cs[0], stranger[0]];
        expect_err(
            dfn_crowd_tick(k, mixed.as_ptr(), 2),
            dfn_status::DFN_ERR_INVALID_ARG,
            &["another model"],
        );
        expect_err(
            dfn_crowd_advance(k, cs.as_ptr(), 2, f64::NAN, &mut ran),
            dfn_status::DFN_ERR_INVALID_ARG,
            &["dt"],
        );
        expect_err(
            dfn_crowd_advance(k, cs.as_ptr(), 2, 0.1, null_mut()),
            dfn_status::DFN_ERR_NULL,
            &["ticks_run"],
        );
        assert_eq!(ran, 7, "nothing written on failure");
        // No characters is fine; NULL with a count of 0 too.
        assert_eq!(dfn_crowd_tick(k, null(), 0), dfn_status::DFN_OK);
        dfn_crowd_free(k);
        dfn_crowd_free(null_mut());
    }
    let after: Vec<Vec<u32>> = cs.iter().map(|&c| pose_bits(c)).collect();
    assert_eq!(before, after);
    free(&cs);
    free(&stranger);
    // SAFETY: live models, freed once.
    unsafe {
        dfn_model_free(m);
        dfn_model_free(other);
    }
}

#[test]
fn a_budget_ticks_the_highest_priorities_and_with_room_equals_advance() {
    let m = load(&dfn_sized_control_bytes());
    let (a, b) = (characters(m, 6), characters(m, 6));
    let k = new_crowd(m, 6);
    let p = [0.0f32, 5.0, 1.0, f32::NAN, 4.0, 2.0];
    let room = dfn_budget {
        ticks: 1000,
        rest_ticks: 250,
        max_lag_ticks: 2,
    };
    let tight = dfn_budget_from_seconds(2e-3, 1e-3);
    assert_eq!(
        tight,
        dfn_budget {
            ticks: 2,
            rest_ticks: 0,
            max_lag_ticks: 2
        }
    );
    // SAFETY: live handles; the arrays hold `len` live, distinct characters and priorities.
    unsafe {
        for f in 0..40 {
            let dt = [1.0 / 60.0, 1.0 / 30.0, 0.0][f % 3];
            let mut ran = 0u64;
            let mut r = dfn_budget_report::default();
            assert_eq!(
                dfn_crowd_advance(k, a.as_ptr(), 6, dt, &mut ran),
                dfn_status::DFN_OK
            );
            let s = dfn_crowd_advance_within(k, b.as_ptr(), 6, p.as_ptr(), dt, &room, &mut r);
            assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
            assert_eq!((r.ticks as u64, r.behind, r.dropped_ticks), (ran, 0, 0));
            for (&x, &y) in a.iter().zip(&b) {
                assert_eq!(pose_bits(x), pose_bits(y));
            }
        }
        // Two ticks a frame for six characters due every frame (30 Hz frames): characters 1
        // and 4, the highest priorities, tick every frame.
        let before: Vec<Vec<u32>> = b.iter().map(|&c| pose_bits(c)).collect();
        let mut r = dfn_budget_report::default();
        let s = dfn_crowd_advance_within(k, b.as_ptr(), 6, p.as_ptr(), 1.0 / 30.0, &tight, &mut r);
        assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
        assert_eq!((r.ticks, r.behind), (2, 4));
        for (i, (&c, old)) in b.iter().zip(&before).enumerate() {
            assert_eq!(pose_bits(c) != *old, i == 1 || i == 4, "character {i}");
        }
        // Bad calls: a clear status, nothing changed.
        let before: Vec<Vec<u32>> = b.iter().map(|&c| pose_bits(c)).collect();
        let bad = [
            dfn_crowd_advance_within(k, b.as_ptr(), 6, null(), 0.1, &room, &mut r),
            dfn_crowd_advance_within(k, b.as_ptr(), 6, p.as_ptr(), 0.1, null(), &mut r),
            dfn_crowd_advance_within(k, b.as_ptr(), 6, p.as_ptr(), 0.1, &room, null_mut()),
            dfn_crowd_advance_within(null_mut(), b.as_ptr(), 6, p.as_ptr(), 0.1, &room, &mut r),
            dfn_crowd_advance_within(k, b.as_ptr(), 6, p.as_ptr(), f64::NAN, &room, &mut r),
            dfn_crowd_advance_within(k, b.as_ptr(), 6, p.as_ptr(), -1.0, &room, &mut r),
        ];
        use dfn_status::*;
        assert_eq!(
            bad,
            [
                DFN_ERR_NULL,
                DFN_ERR_NULL,
                DFN_ERR_NULL,
                DFN_ERR_NULL,
                DFN_ERR_INVALID_ARG,
                DFN_ERR_INVALID_ARG
            ]
        );
        let after: Vec<Vec<u32>> = b.iter().map(|&c| pose_bits(c)).collect();
        assert_eq!(after, before);
        dfn_crowd_free(k);
    }
    free(&a);
    free(&b);
    // SAFETY: a live model, freed once.
    unsafe { dfn_model_free(m) };
}

/// The game's count for `dfn_crowd_advance_until`: `*user` ticks left, spent a batch at a time.
unsafe extern "C" fn batches_left(user: *mut std::ffi::c_void) -> u32 {
    // SAFETY: the tests pass a live `u32`.
    let left = unsafe { &mut *(user as *mut u32) };
    let now = *left;
    *left = left.saturating_sub(DFN_MAX_GATED_BATCH);
    now
}

#[test]
fn the_clock_cuts_a_frame_that_the_replay_budget_reproduces() {
    let m = load(&dfn_sized_control_bytes());
    let (a, b) = (characters(m, 6), characters(m, 6));
    let k = new_crowd(m, 6);
    let p = [0.0f32, 5.0, 1.0, f32::NAN, 4.0, 2.0];
    let budget = dfn_budget {
        ticks: 5,
        rest_ticks: 2,
        max_lag_ticks: 2,
    };
    // SAFETY: live handles; the arrays hold `len` live, distinct characters and priorities;
    // `left` outlives each call.
    unsafe {
        let mut cuts = 0;
        for f in 0..40u32 {
            let mut left = [0u32, 1, 2, 3, 4, 9][f as usize % 6];
            let allowed = left;
            let mut r = dfn_budget_report::default();
            let user = &mut left as *mut u32 as *mut std::ffi::c_void;
            let s = dfn_crowd_advance_until(
                k,
                a.as_ptr(),
                6,
                p.as_ptr(),
                1.0 / 30.0,
                &budget,
                Some(batches_left),
                user,
                &mut r,
            );
            assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
            assert!(r.ticks <= allowed.min(budget.ticks));
            cuts += r.cut;
            let replay = dfn_budget_replay(&r, &budget);
            let mut again = dfn_budget_report::default();
            let s = dfn_crowd_advance_within(
                k,
                b.as_ptr(),
                6,
                p.as_ptr(),
                1.0 / 30.0,
                &replay,
                &mut again,
            );
            assert_eq!(s, dfn_status::DFN_OK, "{}", last_error());
            assert_eq!((again.ticks, again.behind), (r.ticks, r.behind));
            for (&x, &y) in a.iter().zip(&b) {
                assert_eq!(pose_bits(x), pose_bits(y), "frame {f}");
            }
        }
        assert!(cuts > 10, "{cuts} cut frames");
        // Bad calls: a clear status, nothing changed, the count not asked.
        let before: Vec<Vec<u32>> = a.iter().map(|&c| pose_bits(c)).collect();
        let mut left = 100u32;
        let user = &mut left as *mut u32 as *mut std::ffi::c_void;
        let mut r = dfn_budget_report::default();
        use dfn_status::*;
        let bad = [
            dfn_crowd_advance_until(
                k,
                a.as_ptr(),
                6,
                p.as_ptr(),
                0.1,
                &budget,
                None,
                user,
                &mut r,
            ),
            dfn_crowd_advance_until(
                k,
                a.as_ptr(),
                6,
                null(),
                0.1,
                &budget,
                Some(batches_left),
                user,
                &mut r,
            ),
            dfn_crowd_advance_until(
                k,
                a.as_ptr(),
                6,
                p.as_ptr(),
                0.1,
                null(),
                Some(batches_left),
                user,
                &mut r,
            ),
            dfn_crowd_advance_until(
                k,
                a.as_ptr(),
                6,
                p.as_ptr(),
                f64::NAN,
                &budget,
                Some(batches_left),
                user,
                &mut r,
            ),
        ];
        assert_eq!(
            bad,
            [
                DFN_ERR_NULL,
                DFN_ERR_NULL,
                DFN_ERR_NULL,
                DFN_ERR_INVALID_ARG
            ]
        );
        assert_eq!(left, 100);
        let after: Vec<Vec<u32>> = a.iter().map(|&c| pose_bits(c)).collect();
        assert_eq!(after, before);
        assert_eq!(dfn_budget_replay(null(), &budget).ticks, 0);
        dfn_crowd_free(k);
    }
    free(&a);
    free(&b);
    // SAFETY: a live model, freed once.
    unsafe { dfn_model_free(m) };
}

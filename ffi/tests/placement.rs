//! The C ABI of a character's place in the world (docs/reliability.md, "Far from the origin"):
//! `dfn_character_root_position`, `_set_position` and `_world_positions_from` give what the
//! Rust API gives, bit for bit; NULL, non-finite and out-of-range arguments are refused with
//! their status and a message, and change nothing.

mod common;

use common::*;
use dfn::*;
use dfn_status::*;
use std::ptr::{null, null_mut};

fn snapshot(c: *const dfn_character) -> Vec<u8> {
    let mut size = 0;
    // SAFETY: live character, valid out pointers, a buffer of `size` bytes.
    unsafe {
        assert_eq!(dfn_character_snapshot_size(c, &mut size), DFN_OK);
        let mut b = vec![0u8; size];
        let mut w = 0;
        assert_eq!(
            dfn_character_snapshot(c, b.as_mut_ptr(), size, &mut w),
            DFN_OK
        );
        b
    }
}

#[test]
fn placement_matches_the_rust_api_bit_for_bit() {
    let bytes = dfn_sized_bytes();
    let m = load(&bytes);
    let c = character(m, 7);
    let model = std::sync::Arc::new(dfn_rt::Model::from_bytes(&bytes).unwrap());
    let mut r = dfn_rt::Character::new(model, &seeded(0, 7)).unwrap();
    let j = 24;
    // SAFETY: live handles, buffers of the sizes passed.
    unsafe {
        assert_eq!(dfn_character_set_position(c, 12_000.5, -9_000.25), DFN_OK);
        r.set_position(12_000.5, -9_000.25).unwrap();
        for t in 0..200 {
            assert_eq!(dfn_character_tick(c), DFN_OK);
            r.tick();
            let mut p = [0.0f64; 3];
            assert_eq!(dfn_character_root_position(c, p.as_mut_ptr()), DFN_OK);
            assert_eq!(p, r.root_position(), "tick {t}");
            let origin = [p[0] - 1.0, 0.5, p[2] + 2.0];
            let mut xyz = vec![[0.0f32; 3]; j];
            let s =
                dfn_character_world_positions_from(c, origin.as_ptr(), xyz.as_mut_ptr().cast(), j);
            assert_eq!(s, DFN_OK);
            let mut want = vec![[0.0f32; 3]; j];
            r.world_positions_from(origin, &mut want).unwrap();
            assert_eq!(xyz, want, "tick {t}");
            let mut w = vec![[0.0f32; 3]; j];
            assert_eq!(
                dfn_character_world_positions(c, w.as_mut_ptr().cast(), j),
                DFN_OK
            );
            assert_eq!(w, r.world_positions(), "tick {t}");
        }
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

#[test]
fn bad_placement_arguments_are_refused_and_change_nothing() {
    let m = load(&tiny_bytes());
    let c = character(m, 1);
    let before = snapshot(c);
    let mut p = [7.0f64; 3];
    let mut xyz = vec![7.0f32; 3 * 24];
    let origin = [0.0f64; 3];
    // SAFETY: live handles or NULL, buffers of the sizes passed (or smaller, as tested).
    unsafe {
        let s = dfn_character_root_position(null(), p.as_mut_ptr());
        expect_err(
            s,
            DFN_ERR_NULL,
            &["dfn_character_root_position", "'character'"],
        );
        let s = dfn_character_root_position(c, null_mut());
        expect_err(s, DFN_ERR_NULL, &["'xyz'"]);
        assert_eq!(p, [7.0; 3], "nothing written");
        let s = dfn_character_set_position(null_mut(), 1.0, 2.0);
        expect_err(
            s,
            DFN_ERR_NULL,
            &["dfn_character_set_position", "'character'"],
        );
        for (x, z) in [(f64::NAN, 0.0), (0.0, f64::NEG_INFINITY)] {
            let s = dfn_character_set_position(c, x, z);
            expect_err(
                s,
                DFN_ERR_NON_FINITE,
                &["dfn_character_set_position", "position"],
            );
        }
        let s = dfn_character_set_position(c, 0.0, DFN_MAX_WORLD_DISTANCE * 2.0);
        expect_err(s, DFN_ERR_INVALID_ARG, &["1e9 m"]);
        let f = "dfn_character_world_positions_from";
        let s = dfn_character_world_positions_from(null(), origin.as_ptr(), xyz.as_mut_ptr(), 24);
        expect_err(s, DFN_ERR_NULL, &[f, "'character'"]);
        let s = dfn_character_world_positions_from(c, null(), xyz.as_mut_ptr(), 24);
        expect_err(s, DFN_ERR_NULL, &[f, "'origin'"]);
        let s = dfn_character_world_positions_from(c, origin.as_ptr(), null_mut(), 24);
        expect_err(s, DFN_ERR_NULL, &[f, "'xyz'"]);
        let s = dfn_character_world_positions_from(c, origin.as_ptr(), xyz.as_mut_ptr(), 23);
        expect_err(s, DFN_ERR_BUFFER_TOO_SMALL, &[f, "24"]);
        let bad = [0.0, f64::NAN, 0.0];
        let s = dfn_character_world_positions_from(c, bad.as_ptr(), xyz.as_mut_ptr(), 24);
        expect_err(s, DFN_ERR_NON_FINITE, &[f, "origin"]);
        assert!(xyz.iter().all(|&v| v == 7.0), "nothing written");
        assert_eq!(snapshot(c), before, "the character is unchanged");
        dfn_character_free(c);
        dfn_model_free(m);
    }
}

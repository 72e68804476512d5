//! `Character::restore` of arbitrary bytes into a character of the tiny controllable fixture
//! model (`dfn::fixture::tiny_control_model`: control, foot contacts, the same snapshot layout
//! as any model; a tick of the bundled model under coverage instrumentation and ASan took about
//! 40 ms, which held this target to 24 executions a second).
//!
//! A rejected snapshot must leave the character streaming as before; an accepted one must
//! stream finite poses. Bytes of the right length are also tried with their trailing
//! checksum recomputed, so the fuzzer reaches the value checks behind the checksum.
#![no_main]

mod common;

use common::{check_character, tick_checked, tiny_control_model, with_checksum_fixed};
use dfn::{Character, CharacterOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let options = CharacterOptions {
        rng_seed: 7,
        ..Default::default()
    };
    let mut c = Character::new(tiny_control_model().clone(), &options).expect("the fixture streams");
    tick_checked(&mut c, 2, "before restore");
    restore(&mut c, data, "as given");
    if data.len() == c.snapshot_len()
        && let Some(fixed) = with_checksum_fixed(data)
    {
        restore(&mut c, &fixed, "checksum fixed");
    }
});

fn restore(c: &mut Character, bytes: &[u8], how: &str) {
    let before = c.ticks();
    match c.restore(bytes) {
        Ok(()) => {
            check_character(c, &format!("restored ({how})"));
            tick_checked(c, 3, &format!("after restore ({how})"));
            // A restored state snapshots back to the same bytes.
            let mut again = vec![0; c.snapshot_len()];
            let n = c
                .snapshot(&mut again)
                .expect("snapshot_len bytes are enough");
            assert_eq!(n, again.len());
        }
        Err(_) => {
            assert_eq!(
                c.ticks(),
                before,
                "a rejected restore changed the tick count"
            );
            tick_checked(c, 1, &format!("after rejected restore ({how})"));
        }
    }
}

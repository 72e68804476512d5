//! `dfn::Model::from_bytes` on arbitrary bytes; a model that loads is streamed for a few ticks
//! and every pose value it hands out must be finite.
//!
//! Mutated files almost never keep their trailing FNV-1a checksum, so bytes that fail to load
//! are tried a second time with the checksum recomputed: that lets the fuzzer past the
//! checksum into the header, manifest, tensor-table and network-shape checks.
#![no_main]

mod common;

use common::{check_character, tick_checked, with_checksum_fixed};
use dfn::{Character, CharacterOptions, Control, Model};
use libfuzzer_sys::fuzz_target;
use std::sync::Arc;

/// Models whose tick costs more than this are loaded but not streamed (a libFuzzer timeout
/// is not a finding; the shape checks cap a network at 16 layers of 4096).
const MAX_FLOPS_PER_TICK: u64 = 50_000_000;

fuzz_target!(|data: &[u8]| {
    if let Some(model) = load(data) {
        stream(Arc::new(model), data);
    }
});

fn load(data: &[u8]) -> Option<Model> {
    Model::from_bytes(data)
        .ok()
        .or_else(|| Model::from_bytes(&with_checksum_fixed(data)?).ok())
}

fn stream(model: Arc<Model>, data: &[u8]) {
    if model.flops_per_tick() > MAX_FLOPS_PER_TICK {
        return;
    }
    let options = CharacterOptions {
        rng_seed: data.len() as u64,
        ..Default::default()
    };
    let Ok(mut c) = Character::new(model.clone(), &options) else {
        return; // e.g. a model without seed states
    };
    check_character(&c, "after creation");
    tick_checked(&mut c, 3, "free");
    // A controllable model: ask for its first style, walking forward while turning.
    if model.style_count() > 0 {
        let control = Control {
            style: Some(0),
            velocity: Some([0.0, 1.0]),
            turn: Some(0.5),
        };
        c.set_control(control)
            .expect("style 0 of a controllable model is accepted");
        tick_checked(&mut c, 2, "controlled");
    }
    let ran = c
        .advance(2.5 * c.tick_seconds())
        .expect("a finite dt is accepted");
    check_character(&c, &format!("after advance ({ran} ticks)"));
}

//! Shared test support of the runtime's integration tests (each test uses what it needs).
#![allow(dead_code, unused_imports)]

use dfn::Character;

mod alloc;

pub use alloc::{Counting, counted};

/// Default options starting from seed state `seed_state` with RNG seed `rng_seed`.
pub fn seeded(seed_state: usize, rng_seed: u64) -> dfn::CharacterOptions<'static> {
    dfn::CharacterOptions {
        start: dfn::Start::SeedState(seed_state),
        rng_seed,
        ..Default::default()
    }
}

/// Every bit of a character's current pose, root translation and world positions.
pub fn bits(c: &Character) -> Vec<u32> {
    let mut v: Vec<u32> = c
        .pose()
        .iter()
        .flat_map(|t| t.rotation.iter().chain(&t.translation))
        .map(|x| x.to_bits())
        .collect();
    v.extend(c.root_transform().translation.iter().map(|x| x.to_bits()));
    v.extend(c.world_positions().iter().flatten().map(|x| x.to_bits()));
    v
}

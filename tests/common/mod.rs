//! Shared test support of the runtime's integration tests (each test uses what it needs).
#![allow(dead_code, unused_imports)]

use dfn::Character;

mod alloc;
pub mod stream_hash;

pub use alloc::{Counting, counted, counted_bytes};
pub use stream_hash::bits;

/// Default options starting from seed state `seed_state` with RNG seed `rng_seed`.
pub fn seeded(seed_state: usize, rng_seed: u64) -> dfn::CharacterOptions<'static> {
    dfn::CharacterOptions {
        start: dfn::Start::SeedState(seed_state),
        rng_seed,
        ..Default::default()
    }
}

/// The bundled model (`assets/models/dfn-control.dfn`, its real weights) with its weight
/// matrices stored as `dtype`.
pub fn bundled(dtype: dfn::model::Dtype) -> std::sync::Arc<dfn::Model> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/models/dfn-control.dfn");
    let file = dfn::model::ModelFile::load(std::path::Path::new(path)).expect("the bundled model");
    let bytes = file.to_bytes_with_weights(&file.manifest, dtype).unwrap();
    std::sync::Arc::new(dfn::Model::from_bytes(&bytes).unwrap())
}

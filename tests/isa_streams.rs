//! The same stream whichever instruction set the dense kernels run with (`dfn::nn::isa`): a
//! character ticked with the baseline kernels, with AVX2 and with AVX-512F (those this CPU has)
//! gives bit-identical poses, and a stream may switch between them mid-way. Its own test binary,
//! since the instruction set is process-wide.

use dfn::nn::isa::{self, Isa};
use dfn::{Character, fixture};
use std::sync::Arc;

mod common;
use common::{bits, seeded};

/// 600 ticks of seed state 1, RNG seed 99, switching the kernels every `switch` ticks through
/// `sets` (one set: no switching).
fn stream(model: &Arc<dfn::Model>, sets: &[Isa], switch: usize) -> Vec<Vec<u32>> {
    let mut c = Character::new(model.clone(), &seeded(1, 99)).unwrap();
    (0..600)
        .map(|t| {
            assert!(isa::set_active(sets[(t / switch) % sets.len()]));
            c.tick();
            bits(&c)
        })
        .collect()
}

#[test]
fn every_instruction_set_streams_the_same_bits() {
    let model = Arc::new(fixture::dfn_sized_model());
    let sets: Vec<Isa> = Isa::ALL.into_iter().filter(|i| i.is_supported()).collect();
    eprintln!(
        "instruction sets: {sets:?} (detected: {:?})",
        Isa::detected()
    );
    let base = stream(&model, &[Isa::Portable], 1);
    for &set in &sets {
        assert!(stream(&model, &[set], 1) == base, "{set:?} differs");
    }
    assert!(
        stream(&model, &sets, 7) == base,
        "switching mid-stream differs"
    );
    isa::set_active(Isa::detected());
}

//! Threads (docs/reliability.md, "Threads"): one `Arc<Model>` shared by every thread,
//! characters created on several threads at once and moved between threads every 25 ticks:
//! each character's stream is bit-identical to the same character ticked on one thread.
//! (`examples/c/threads.c` checks the same through the C ABI, also under sanitizers.)

use dfn::{Character, Model};
use std::sync::Arc;

mod common;
use common::{bits, bundled, seeded};

const CHARS: usize = 8;
const THREADS: usize = 4;
const ROUND: usize = 25;
const ROUNDS: usize = 12;

/// A character with the bits of its stream so far.
type Stream = (Character, Vec<u32>);
/// The streams one thread owns this round, with their indices.
type Owned = Vec<(usize, Stream)>;

fn create(model: &Arc<Model>, i: usize) -> Character {
    Character::new(model.clone(), &seeded(i % 2, 100 + i as u64)).unwrap()
}

/// Ticks `c` `n` times, appending every tick's bits to `out`.
fn run(c: &mut Character, n: usize, out: &mut Vec<u32>) {
    for _ in 0..n {
        c.tick();
        out.extend(bits(c));
    }
}

#[test]
fn characters_moved_between_threads_stream_as_on_one_thread() {
    let model = bundled(dfn::model::Dtype::F32);
    let alone: Vec<Vec<u32>> = (0..CHARS)
        .map(|i| {
            let mut out = Vec::new();
            run(&mut create(&model, i), ROUND * ROUNDS, &mut out);
            out
        })
        .collect();
    // Created on the threads at once, then handed on: thread k owns the characters i with
    // (i + round) % THREADS == k.
    let mut slots: Vec<Option<Stream>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..CHARS)
            .map(|i| {
                let model = model.clone();
                s.spawn(move || (create(&model, i), Vec::new()))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| Some(h.join().unwrap()))
            .collect()
    });
    for round in 0..ROUNDS {
        let mut owned: Vec<Owned> = (0..THREADS).map(|_| Vec::new()).collect();
        for (i, slot) in slots.iter_mut().enumerate() {
            owned[(i + round) % THREADS].push((i, slot.take().unwrap()));
        }
        let back: Vec<Owned> = std::thread::scope(|s| {
            let handles: Vec<_> = owned
                .into_iter()
                .map(|mut mine| {
                    s.spawn(move || {
                        for (_, (c, out)) in mine.iter_mut() {
                            run(c, ROUND, out);
                        }
                        mine
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for (i, v) in back.into_iter().flatten() {
            slots[i] = Some(v);
        }
    }
    for (i, slot) in slots.into_iter().enumerate() {
        let (_, out) = slot.unwrap();
        assert!(out == alone[i], "character {i}: another stream on threads");
    }
}

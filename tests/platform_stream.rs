//! The same stream on every platform: a hash of long streams of the bundled model (every seed
//! state, free and steered, foot lock on) against the hash recorded in
//! `tests/golden/platform_stream.txt`. The record was made on x86-64 Linux; the test runs
//! wherever the suite runs (`docs/performance.md`, "Other platforms": aarch64 under qemu), so a
//! platform whose kernels or maths give other bits fails it.
//!
//! A new bundled model changes the hash: `DFN_BLESS=1 cargo test --release --test
//! platform_stream` rewrites the record (the model's fingerprint is recorded with it, so a
//! stale record says so instead of failing on the hash).

use dfn::{Character, Control, Steering};

mod common;
use common::{bits, bundled, seeded};

const TICKS: usize = 1500;
const RECORD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/golden/platform_stream.txt"
);

/// FNV-1a over 32-bit words.
fn fnv(h: &mut u64, words: &[u32]) {
    for w in words {
        for b in w.to_le_bytes() {
            *h = (*h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }
}

#[test]
fn long_streams_hash_as_recorded() {
    let model = bundled(dfn::model::Dtype::F32);
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for s in 0..model.seed_state_count() {
        for steered in [false, true] {
            let mut c = Character::new(model.clone(), &seeded(s, 4000 + s as u64)).unwrap();
            if steered {
                c.set_control(Control {
                    style: model.style_index("walk"),
                    ..Control::NONE
                })
                .unwrap();
            }
            for t in 0..TICKS {
                if steered && t % 150 == 0 {
                    let a = t as f32 * 0.01;
                    c.set_steering(Steering::Along {
                        direction: [a.cos(), a.sin()],
                        speed: 1.2,
                    })
                    .unwrap();
                }
                c.tick();
                fnv(&mut h, &bits(&c));
            }
            assert_eq!(c.fault_ticks(), 0, "seed state {s}");
        }
    }
    let line = format!("model {:016x}\nhash {h:016x}\n", model.fingerprint());
    if std::env::var_os("DFN_BLESS").is_some() {
        std::fs::write(RECORD, &line).unwrap();
        return;
    }
    let record = std::fs::read_to_string(RECORD).expect("tests/golden/platform_stream.txt");
    let model_line = line.lines().next().unwrap();
    assert!(
        record.lines().next() == Some(model_line),
        "the record is of another model ({:?}, this one: {model_line:?}): rerun with DFN_BLESS=1 \
         on x86-64 Linux",
        record.lines().next()
    );
    assert_eq!(record, line, "this platform streams other bits");
}

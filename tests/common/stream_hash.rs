//! The long streams whose hash must be the same on every platform: every seed state of a
//! model, free and steered along changing directions, foot lock on, every pose bit, root and
//! world position hashed (`tests/platform_stream.rs`, and by `#[path]` the cross-platform
//! binary `platform-check/`; docs/reliability.md).

use dfn::{Character, CharacterOptions, Control, Model, Start, Steering};
use std::sync::Arc;

/// Ticks per stream.
pub const TICKS: usize = 1500;

/// The steered streams' directions, a new one every 150 ticks (unnormalised: the runtime
/// normalises them). Exact values, so the inputs need no libm either.
const DIRECTIONS: [[f32; 2]; 8] = [
    [1.0, 0.0],
    [3.0, 4.0],
    [0.0, 1.0],
    [-4.0, 3.0],
    [-5.0, -12.0],
    [1.0, -1.0],
    [12.0, 5.0],
    [-1.0, 0.0],
];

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

/// FNV-1a over 32-bit words.
fn fnv(h: &mut u64, words: &[u32]) {
    for w in words {
        for b in w.to_le_bytes() {
            *h = (*h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }
}

/// The record of `model`'s streams: `model <fingerprint>\nhash <hash>\n`. Errors if a stream
/// had a fault tick.
pub fn record(model: &Arc<Model>) -> Result<String, String> {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for s in 0..model.seed_state_count() {
        for steered in [false, true] {
            let options = CharacterOptions {
                start: Start::SeedState(s),
                rng_seed: 4000 + s as u64,
                ..Default::default()
            };
            let mut c = Character::new(model.clone(), &options).map_err(|e| e.to_string())?;
            if steered {
                let walk = Control {
                    style: model.style_index("walk"),
                    ..Control::NONE
                };
                c.set_control(walk).map_err(|e| e.to_string())?;
            }
            for t in 0..TICKS {
                if steered && t % 150 == 0 {
                    let along = Steering::Along {
                        direction: DIRECTIONS[t / 150 % DIRECTIONS.len()],
                        speed: 1.2,
                    };
                    c.set_steering(along).map_err(|e| e.to_string())?;
                }
                c.tick();
                fnv(&mut h, &bits(&c));
            }
            if c.fault_ticks() != 0 {
                return Err(format!("seed state {s}: {} fault ticks", c.fault_ticks()));
            }
        }
    }
    Ok(format!(
        "model {:016x}\nhash {h:016x}\n",
        model.fingerprint()
    ))
}

/// Compares `line` (from [`record`]) with the recorded `golden`: `Err` says how they differ.
pub fn compare(golden: &str, line: &str) -> Result<(), String> {
    let model_line = line.lines().next();
    if golden.lines().next() != model_line {
        return Err(format!(
            "the record is of another model ({:?}, this one: {model_line:?}): rerun with \
             DFN_BLESS=1 on x86-64 Linux",
            golden.lines().next()
        ));
    }
    if golden != line {
        return Err(format!(
            "this platform streams other bits: recorded {golden:?}, streamed {line:?}"
        ));
    }
    Ok(())
}

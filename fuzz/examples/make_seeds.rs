//! Writes the generated part of the seed corpus under `fuzz/seeds/` (run once, from `fuzz/`:
//! `cargo +nightly run --example make_seeds`; the hand-written seeds are committed as files).
//!
//! - `model_bytes/`: tiny fixture models (with and without control), a cut header and a
//!   file with a damaged header.
//! - `snapshot_bytes/`: snapshots of characters of the tiny controllable fixture model (the
//!   one the target restores into).
//! - `bvh_text/canonical.bvh`: two frames of the bundled model on its canonical skeleton.
//! - `ffi_calls/`: a few pseudo-random programs and one op sweep.
use dfn::fixture::{Hidden, control_model_bytes, model_bytes, tiny_dims};
use dfn::{Character, CharacterOptions, Control, Model, Steering};
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn seeds(target: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("seeds")
        .join(target);
    std::fs::create_dir_all(&dir).expect("create seed dir");
    dir
}

fn write(target: &str, name: &str, bytes: &[u8]) {
    let path = seeds(target).join(name);
    std::fs::write(&path, bytes).expect("write seed");
    println!("{} ({} bytes)", path.display(), bytes.len());
}

fn main() {
    // model_bytes
    let tiny = model_bytes(tiny_dims(), &Hidden::tiny(), &["idle", "walk"], 2);
    let tiny_control = control_model_bytes(tiny_dims(), &Hidden::tiny(), 1);
    Model::from_bytes(&tiny).expect("tiny fixture loads");
    Model::from_bytes(&tiny_control).expect("tiny control fixture loads");
    write("model_bytes", "tiny.dfn", &tiny);
    write("model_bytes", "tiny-control.dfn", &tiny_control);
    write("model_bytes", "cut-header.dfn", &tiny[..24]);
    let mut garbled = tiny.clone();
    garbled[8] = 99; // format version
    garbled[20] ^= 0x40; // manifest length
    write("model_bytes", "garbled-header.dfn", &garbled);

    // snapshot_bytes: the character the target makes (seed 7, two ticks), then one that is
    // controlled, steered and part-way between ticks, then one far from the origin.
    let model = Arc::new(dfn::fixture::tiny_control_model());
    let options = CharacterOptions {
        rng_seed: 7,
        ..Default::default()
    };
    let mut c = Character::new(model.clone(), &options).expect("character");
    c.tick();
    c.tick();
    let mut snap = vec![0; c.snapshot_len()];
    c.snapshot(&mut snap).expect("snapshot");
    write("snapshot_bytes", "two-ticks.snap", &snap);
    if model.style_count() > 0 {
        c.set_control(Control {
            style: Some(model.style_count() - 1),
            velocity: None,
            turn: None,
        })
        .expect("control");
        c.set_steering(Steering::Toward {
            target: [2.0, 3.0],
            speed: 1.2,
        })
        .expect("steering");
    }
    c.advance(10.5 * c.tick_seconds()).expect("advance");
    c.snapshot(&mut snap).expect("snapshot");
    write("snapshot_bytes", "steered.snap", &snap);
    write("snapshot_bytes", "cut.snap", &snap[..snap.len() / 2]);
    let mut far = c.clone();
    far.set_position(12_345.5, -6_789.25).expect("position");
    far.tick();
    far.snapshot(&mut snap).expect("snapshot");
    write("snapshot_bytes", "far.snap", &snap);

    // bvh_text: the bundled model's canonical skeleton, two frames.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/models/dfn-control.dfn");
    let model = Arc::new(Model::load(&path).expect("bundled model"));
    let mut c = Character::new(model.clone(), &options).expect("character");
    let mut frames = Vec::new();
    for _ in 0..2 {
        c.tick();
        frames.push(dfn_io::canonical::Frame {
            root: c.root_transform(),
            joints: c.pose().to_vec(),
        });
    }
    let bvh = dfn_io::canonical::to_bvh(model.skeleton(), model.rate_hz(), &frames);
    write("bvh_text", "canonical.bvh", bvh.to_string().as_bytes());

    // ffi_calls: pseudo-random programs (a fixed LCG), and every op once with middling
    // argument bytes.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    for (k, len) in [48, 96, 160, 256].into_iter().enumerate() {
        let bytes: Vec<u8> = (0..len)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (x >> 56) as u8
            })
            .collect();
        write("ffi_calls", &format!("random-{k}"), &bytes);
    }
    let sweep: Vec<u8> = [
        38u8, 0, 7, 12, 16, 15, 21, 22, 23, 27, 29, 31, 33, 26, 19, 11,
    ]
    .into_iter()
    .flat_map(|op| std::iter::once(op).chain([6u8; 12]))
    .collect();
    write("ffi_calls", "op-sweep", &sweep);
}

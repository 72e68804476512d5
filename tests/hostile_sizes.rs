//! Hostile sizes (docs/model-format.md, "Limits"): a model file that declares huge tensors,
//! joint counts, networks or a manifest or blob larger than the file is refused, and loading
//! any file allocates at most a small multiple of the file's own size: the declared sizes are
//! checked against the bytes present before anything is allocated from them.

use dfn::Model;

mod common;
use common::counted_bytes;

#[global_allocator]
static GLOBAL: common::Counting = common::Counting;

/// A model file from its parts: header, manifest text, padding, blob, checksum.
fn file(manifest: &str, blob: &[u8]) -> Vec<u8> {
    let offset = (40 + manifest.len()).div_ceil(64) * 64;
    let mut b = Vec::new();
    b.extend_from_slice(b"DFNMODEL");
    b.extend_from_slice(&1u32.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    b.extend_from_slice(&(manifest.len() as u64).to_le_bytes());
    b.extend_from_slice(&(offset as u64).to_le_bytes());
    b.extend_from_slice(&(blob.len() as u64).to_le_bytes());
    b.extend_from_slice(manifest.as_bytes());
    b.resize(offset, 0);
    b.extend_from_slice(blob);
    let sum = dfn::model::checksum(&b);
    b.extend_from_slice(&sum.to_le_bytes());
    b
}

/// The parts of the tiny fixture's file.
fn parts() -> (String, Vec<u8>) {
    let b = dfn::fixture::model_bytes(
        dfn::fixture::tiny_dims(),
        &dfn::fixture::Hidden::tiny(),
        &["idle", "walk"],
        1,
    );
    let u = |at: usize| u64::from_le_bytes(b[at..at + 8].try_into().unwrap()) as usize;
    let (len, offset, blob) = (u(16), u(24), u(32));
    let text = std::str::from_utf8(&b[40..40 + len]).unwrap().to_string();
    (text, b[offset..offset + blob].to_vec())
}

/// Loads `bytes`, returning whether it loaded and the bytes allocated meanwhile.
fn load(bytes: &[u8]) -> (bool, usize) {
    let (r, _, heap) = counted_bytes(|| Model::from_bytes(bytes).is_ok());
    (r, heap)
}

#[test]
fn a_sound_file_loads_within_a_few_times_its_size() {
    let (text, blob) = parts();
    let b = file(&text, &blob);
    let bundled = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/models/dfn-control.dfn"
    ))
    .unwrap();
    for b in [b, bundled] {
        let (ok, heap) = load(&b);
        assert!(ok);
        assert!(
            heap <= 4 * b.len() + (64 << 10),
            "{heap} B for a file of {} B",
            b.len()
        );
    }
}

#[test]
fn declared_sizes_beyond_the_file_are_refused_without_allocating_them() {
    let (text, blob) = parts();
    let first = |from: &str| text.find(from).unwrap();
    let mut cases: Vec<(&str, Vec<u8>)> = Vec::new();
    // A tensor of 10^12 values.
    let at = first("shape: [");
    let end = at + text[at..].find(']').unwrap() + 1;
    let huge = format!("{}shape: [1000000, 1000000]{}", &text[..at], &text[end..]);
    cases.push(("a huge tensor", file(&huge, &blob)));
    // A million joints, a hidden state of 2^30 and 2^30 layers.
    for (field, value) in [
        ("joints: ", "1000000"),
        ("h: ", "1073741824"),
        ("h_layers: ", "1073741824"),
    ] {
        let at = first(field) + field.len();
        let end = at + text[at..].find(',').unwrap();
        let t = format!("{}{value}{}", &text[..at], &text[end..]);
        cases.push((field, file(&t, &blob)));
    }
    // A header that declares a 60 MiB manifest and a 2 GiB blob in a small file.
    let mut b = file(&text, &blob);
    b[16..24].copy_from_slice(&(60u64 << 20).to_le_bytes());
    b[32..40].copy_from_slice(&(2u64 << 30).to_le_bytes());
    cases.push(("a header larger than the file", b));
    for (what, bytes) in &cases {
        let (ok, heap) = load(bytes);
        assert!(!ok, "{what}: loaded");
        assert!(
            heap <= 4 * bytes.len() + (64 << 10),
            "{what}: {heap} B allocated for a file of {} B",
            bytes.len()
        );
    }
}

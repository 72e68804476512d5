//! The same stream on every platform: a hash of long streams of the bundled model (every seed
//! state, free and steered, foot lock on; `tests/common/stream_hash.rs`) against the hash
//! recorded in `tests/golden/platform_stream.txt`. The record was made on x86-64 Linux; the
//! test runs wherever the suite runs, and `scripts/check-platforms.sh` runs the same streams on
//! aarch64 Linux (qemu) and x86-64 Windows (wine) (`docs/reliability.md`), so a platform whose
//! kernels or maths give other bits fails.
//!
//! A new bundled model changes the hash: `DFN_BLESS=1 cargo test --release --test
//! platform_stream` rewrites the record (the model's fingerprint is recorded with it, so a
//! stale record says so instead of failing on the hash).

mod common;
use common::{bundled, stream_hash};

const RECORD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/golden/platform_stream.txt"
);

#[test]
fn long_streams_hash_as_recorded() {
    let model = bundled(dfn::model::Dtype::F32);
    let line = stream_hash::record(&model).unwrap();
    if std::env::var_os("DFN_BLESS").is_some() {
        std::fs::write(RECORD, &line).unwrap();
        return;
    }
    let golden = std::fs::read_to_string(RECORD).expect("tests/golden/platform_stream.txt");
    stream_hash::compare(&golden, &line).unwrap();
}

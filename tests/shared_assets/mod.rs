//! Shared test support: where the third-party glTF test rigs are.

use std::path::PathBuf;

/// The shared assets directory (`$DFN_ASSETS_DIR`, default `../shared/assets` beside the
/// repository), or `None` with a SKIPPED message when its `gltf/` folder is absent.
pub fn assets_dir() -> Option<PathBuf> {
    let d = std::env::var_os("DFN_ASSETS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared/assets"));
    if d.join("gltf").is_dir() {
        Some(d)
    } else {
        eprintln!(
            "SKIPPED: shared test rigs not found at {} (set DFN_ASSETS_DIR)",
            d.display()
        );
        None
    }
}

/// The workspace root (the directory holding `Cargo.lock`), whichever crate's test this is.
pub fn repo_root() -> PathBuf {
    let mut d = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    while !d.join("Cargo.lock").is_file() && d.pop() {}
    d
}

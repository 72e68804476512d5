//! The bundled model, embedded in the binary: an installed `dfn` generates motion from any
//! directory without a model file beside it. `--model FILE.dfn` loads another.

use dfn::Model;
use std::path::Path;

/// Where the embedded bytes come from in the source tree (shown by `dfn inspect`).
pub const SOURCE: &str = "assets/models/dfn-control.dfn";

/// The embedded model file.
const BYTES: &[u8] = include_bytes!("../../assets/models/dfn-control.dfn");

/// Load `path`, or the embedded model when `path` is `None`; also returns how to name it.
pub fn load(path: Option<&Path>) -> Result<(Model, String), String> {
    match path {
        Some(p) => Model::load(p)
            .map(|m| (m, p.display().to_string()))
            .map_err(|e| match e {
                dfn::model::ModelError::Io(_) => e.to_string(),
                _ => format!("{}: {e}", p.display()),
            }),
        None => Model::from_bytes(BYTES)
            .map(|m| (m, format!("built in (from {SOURCE})")))
            .map_err(|e| format!("the built-in model: {e}")),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn embedded_model_loads_and_matches_the_source_file() {
        let (m, name) = super::load(None).unwrap();
        assert!(name.starts_with("built in"));
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let file = dfn::Model::load(root.join(super::SOURCE)).unwrap();
        assert_eq!(m.fingerprint(), file.fingerprint());
    }
}

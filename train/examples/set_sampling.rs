//! Set the sampling scales ([`dfn::model::Sampling`]) a model file states, leaving every
//! tensor and the rest of the manifest unchanged: how the bundled model got the scales its
//! evaluation chose (docs/models.md). New trainings write them from the config's `sampling`.
//!
//! `cargo run --release -p dfn-train --example set_sampling -- MODEL.dfn FUTURE CURRENT [OUT.dfn]`
//! (OUT defaults to MODEL, rewritten in place).

use dfn::model::{ModelFile, Sampling};
use std::path::PathBuf;

fn main() -> Result<(), String> {
    let usage = "usage: set_sampling MODEL.dfn FUTURE CURRENT [OUT.dfn]";
    let args: Vec<String> = std::env::args().skip(1).collect();
    if !(3..=4).contains(&args.len()) {
        return Err(usage.into());
    }
    let path = PathBuf::from(&args[0]);
    let scale = |s: &str| {
        s.parse::<f32>()
            .map_err(|_| format!("{s:?}: not a number; {usage}"))
    };
    let sampling = Sampling {
        future: scale(&args[1])?,
        current: scale(&args[2])?,
    };
    let out = args
        .get(3)
        .map(PathBuf::from)
        .unwrap_or_else(|| path.clone());
    let f = ModelFile::load(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut man = f.manifest.clone();
    let note = format!(
        "; sampling set afterwards to future {} current {} by `cargo run --release -p dfn-train \
         --example set_sampling`",
        sampling.future, sampling.current
    );
    man.sampling = Some(sampling);
    man.provenance.notes.push_str(&note);
    let bytes = f.to_bytes_with(&man);
    // The result must load as a model (which validates the scales) before it replaces anything.
    dfn::Model::from_bytes(&bytes).map_err(|e| format!("{sampling:?}: {e}"))?;
    std::fs::write(&out, bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote {} with {sampling:?}", out.display());
    Ok(())
}

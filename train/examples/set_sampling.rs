//! Set the sampling scales ([`dfn::model::Sampling`]) a model file states, leaving every
//! tensor and the rest of the manifest unchanged: how the bundled models got the scales their
//! evaluation chose (docs/models.md). New trainings write them from the config's `sampling`
//! and `control.free_sampling`.
//!
//! `cargo run --release -p dfn-train --example set_sampling -- [--free] MODEL.dfn FUTURE CURRENT [OUT.dfn]`
//! (OUT defaults to MODEL, rewritten in place). With `--free`, the scales of undirected
//! characters of a controllable model (`ControlSpec::free_sampling`, docs/control.md).

use dfn::model::{ModelFile, Sampling};
use std::path::PathBuf;

fn main() -> Result<(), String> {
    let usage = "usage: set_sampling [--free] MODEL.dfn FUTURE CURRENT [OUT.dfn]";
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let free = args.first().is_some_and(|a| a == "--free");
    if free {
        args.remove(0);
    }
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
    let what = if free { "free sampling" } else { "sampling" };
    let note = format!(
        "; {what} set afterwards to future {} current {} by `cargo run --release -p dfn-train \
         --example set_sampling`",
        sampling.future, sampling.current
    );
    if free {
        let Some(c) = man.control.as_mut() else {
            return Err(format!("{}: the model takes no control", path.display()));
        };
        c.free_sampling = Some(sampling);
    } else {
        man.sampling = Some(sampling);
    }
    man.provenance.notes.push_str(&note);
    let bytes = f.to_bytes_with(&man);
    // The result must load as a model (which validates the scales) before it replaces anything.
    dfn::Model::from_bytes(&bytes).map_err(|e| format!("{what} {sampling:?}: {e}"))?;
    std::fs::write(&out, bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote {} with {what} {sampling:?}", out.display());
    Ok(())
}

//! Set the style guidance (`ControlSpec::style_guidance`, docs/control.md) a controllable model
//! file states, leaving every tensor unchanged: how the bundled model got the value its
//! evaluation chose (docs/models.md). New trainings write it from the config's
//! `control.style_guidance`.
//!
//! `cargo run --release -p dfn-train --example set_style_guidance -- MODEL.dfn G [OUT.dfn]`
//! (OUT defaults to MODEL, rewritten in place).

use dfn::model::ModelFile;
use std::path::PathBuf;

fn main() -> Result<(), String> {
    let usage = "usage: set_style_guidance MODEL.dfn G [OUT.dfn]";
    let args: Vec<String> = std::env::args().skip(1).collect();
    if !(2..=3).contains(&args.len()) {
        return Err(usage.into());
    }
    let path = PathBuf::from(&args[0]);
    let g: f32 = args[1]
        .parse()
        .map_err(|_| format!("{:?}: not a number; {usage}", args[1]))?;
    let out = args
        .get(2)
        .map(PathBuf::from)
        .unwrap_or_else(|| path.clone());
    let f = ModelFile::load(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut man = f.manifest.clone();
    let Some(c) = man.control.as_mut() else {
        return Err(format!("{}: the model takes no control", path.display()));
    };
    c.style_guidance = g;
    man.provenance.notes.push_str(&format!(
        "; style guidance set afterwards to {g} by `cargo run --release -p dfn-train --example \
         set_style_guidance`"
    ));
    let bytes = f.to_bytes_with(&man);
    // The result must load as a model (which validates the value) before it replaces anything.
    dfn::Model::from_bytes(&bytes).map_err(|e| format!("style guidance {g}: {e}"))?;
    std::fs::write(&out, bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote {} with style guidance {g}", out.display());
    Ok(())
}

//! Add foot-contact information (the trainer's [`foot_contacts`] of the full dataset) to a
//! model file trained before the trainer wrote it, leaving every tensor and the rest of the
//! manifest unchanged. New trainings write it themselves.
//!
//! `cargo run --release -p dfn-train --example add_contacts -- MODEL.dfn [OUT.dfn]`
//! (OUT defaults to MODEL, rewritten in place).

use dfn::model::ModelFile;
use dfn_train::data::{DataOptions, data_dir, load};
use dfn_train::export::foot_contacts;
use std::path::PathBuf;

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let path = PathBuf::from(
        args.next()
            .ok_or("usage: add_contacts MODEL.dfn [OUT.dfn]")?,
    );
    let out = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| path.clone());
    let f = ModelFile::load(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let data = load(&data_dir(), &DataOptions::default())?;
    let contacts = foot_contacts(&data);
    println!("{contacts:?}");
    let mut man = f.manifest.clone();
    if man.contacts.is_none() {
        man.provenance.notes.push_str(
            "; foot contacts added afterwards by `cargo run --release -p dfn-train --example \
             add_contacts`",
        );
    }
    man.contacts = Some(contacts);
    let bytes = f.to_bytes_with(&man);
    // The result must load as a model before it replaces anything.
    dfn::Model::from_bytes(&bytes).map_err(|e| e.to_string())?;
    std::fs::write(&out, bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}

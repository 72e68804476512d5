//! Add foot-contact information (the trainer's [`foot_contacts`] of the full dataset) to a
//! model file trained before the trainer wrote it, leaving every tensor and the rest of the
//! manifest unchanged. New trainings write it themselves.
//!
//! `cargo run --release -p dfn-train --example add_contacts -- MODEL.dfn [OUT.dfn]`
//! (OUT defaults to MODEL, rewritten in place).

use dfn::model::{ModelFile, ModelWriter};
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
    let mut w = ModelWriter::new();
    for e in &f.manifest.tensors {
        let n: usize = e.shape.iter().product();
        w.add(&e.name, &e.shape, f.data[e.offset..e.offset + n].to_vec());
    }
    let tmp = out.with_extension("tmp");
    w.write(&man, &tmp)
        .map_err(|e| format!("{}: {e}", tmp.display()))?;
    // The result must load as a model before it replaces anything.
    dfn::Model::load(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, &out).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}

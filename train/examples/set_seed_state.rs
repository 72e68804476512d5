//! Replace one seed state of a model file by the state the runtime primes from another
//! training clip (its first `seed_prefix_frames` frames, as the trainer's export primes every
//! seed state), leaving every other tensor and the rest of the manifest unchanged.
//!
//! `DFN_DATA_DIR=... cargo run --release -p dfn-train --example set_seed_state -- CONFIG.ron MODEL.dfn NAME CLIP [OUT.dfn]`
//! (OUT defaults to MODEL, rewritten in place). CONFIG gives the data options and the prefix
//! length; CLIP must be a training clip (not held out) of the seed state's class; NAME is the
//! seed state (`dfn inspect` lists them).

use dfn::model::{Dtype, ModelFile, ModelWriter};
use dfn_train::config::TrainConfig;
use dfn_train::data;
use std::path::PathBuf;
use std::sync::Arc;

fn main() -> Result<(), String> {
    let usage = "usage: set_seed_state CONFIG.ron MODEL.dfn NAME CLIP [OUT.dfn]";
    let args: Vec<String> = std::env::args().skip(1).collect();
    if !(4..=5).contains(&args.len()) {
        return Err(usage.into());
    }
    let (config, path) = (PathBuf::from(&args[0]), PathBuf::from(&args[1]));
    let (name, clip_name) = (&args[2], &args[3]);
    let out = args.get(4).map_or_else(|| path.clone(), PathBuf::from);
    let c = TrainConfig::load(&config)?;
    let opt = c.data_options()?;
    let f = ModelFile::load(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut man = f.manifest.clone();
    let Some(at) = man.seed_states.iter().position(|s| &s.name == name) else {
        return Err(format!("{}: no seed state {name:?}", path.display()));
    };
    let entry = man.seed_states[at].clone();
    let ds = data::load(&data::data_dir(), &opt)?;
    let Some(clip) = ds
        .training_clips()
        .find(|k| &k.name == clip_name && k.class == entry.class)
    else {
        return Err(format!(
            "no training clip {clip_name:?} of class {:?} in the data (held-out clips cannot seed)",
            entry.class
        ));
    };
    let n = c.seed_prefix_frames.min(clip.frames());
    let j = ds.skeleton.len();
    let model =
        Arc::new(dfn::Model::from_bytes(&f.to_bytes_with(&man)).map_err(|e| e.to_string())?);
    let options = dfn::CharacterOptions {
        start: dfn::Start::Prefix {
            rotations: &clip.rotations[..n * j],
            hips: &clip.hips[..n],
        },
        ..Default::default()
    };
    let ch = dfn::Character::new(model, &options).map_err(|e| e.to_string())?;
    let mut w = ModelWriter::new();
    for e in &f.manifest.tensors {
        let shape = e.shape.clone();
        if e.name == entry.tensor {
            w.add(&e.name, &shape, ch.gru_state().to_vec());
            continue;
        }
        match e.dtype {
            Dtype::F32 => w.add(
                &e.name,
                &shape,
                f.tensor(&e.name).unwrap_or_default().to_vec(),
            ),
            Dtype::Bf16 => w.add_bf16_bits(
                &e.name,
                &shape,
                f.bf16_bits(&e.name).unwrap_or_default().to_vec(),
            ),
            Dtype::I8 => {
                let (scales, q) = f.i8_rows(&e.name).unwrap_or_default();
                w.add_i8(&e.name, &shape, scales.to_vec(), q.to_vec())
            }
        };
    }
    let before = entry.source.clone();
    let source = format!("{}/{} frames 0..{n}", clip.family, clip.name);
    man.seed_states[at].source = source.clone();
    man.provenance.notes.push_str(&format!(
        "; seed state {name} primed afterwards from {source} (was {before}) by `cargo run \
         --release -p dfn-train --example set_seed_state`"
    ));
    let bytes = w.to_bytes(&man);
    dfn::Model::from_bytes(&bytes).map_err(|e| format!("the rewritten model: {e}"))?;
    std::fs::write(&out, bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    println!(
        "wrote {}: seed state {name} from {source} (was {before})",
        out.display()
    );
    Ok(())
}

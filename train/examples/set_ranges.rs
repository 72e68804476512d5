//! Set the per-style speed and turn ranges a controllable model file states to those the
//! trainer computes for a training config (its data options, time-scale augmentation, horizon
//! and `control.range_window_s`; docs/training.md, "Control"), leaving every tensor and the
//! rest of the manifest unchanged. New trainings write them themselves.
//!
//! `DFN_DATA_DIR=... cargo run --release -p dfn-train --example set_ranges -- CONFIG.ron MODEL.dfn [OUT.dfn]`
//! (OUT defaults to MODEL, rewritten in place). The model's styles must be the config's
//! classes, in the same order.

use dfn::model::ModelFile;
use dfn_train::config::TrainConfig;
use dfn_train::data;
use dfn_train::trainer::{Prepared, control::ControlData};
use std::path::PathBuf;

fn main() -> Result<(), String> {
    let usage = "usage: set_ranges CONFIG.ron MODEL.dfn [OUT.dfn]";
    let args: Vec<String> = std::env::args().skip(1).collect();
    if !(2..=3).contains(&args.len()) {
        return Err(usage.into());
    }
    let config = PathBuf::from(&args[0]);
    let path = PathBuf::from(&args[1]);
    let out = args.get(2).map_or_else(|| path.clone(), PathBuf::from);
    let c = TrainConfig::load(&config)?;
    let Some(control) = &c.control else {
        return Err(format!(
            "{}: the config trains no control",
            config.display()
        ));
    };
    control.validate()?;
    let opt = c.data_options()?;
    let p = Prepared::new(data::load(&data::data_dir(), &opt)?, c.augment.as_ref());
    let ctl = ControlData::new(&p, c.dims.horizon, data::RATE_HZ as f32, control);
    let f = ModelFile::load(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut man = f.manifest.clone();
    let Some(spec) = man.control.as_mut() else {
        return Err(format!("{}: the model takes no control", path.display()));
    };
    let names = |s: &[dfn::model::StyleInfo]| s.iter().map(|s| s.name.clone()).collect::<Vec<_>>();
    if names(&spec.styles) != names(&ctl.spec.styles) {
        return Err(format!(
            "{}: styles {:?}, but the config's data has {:?}",
            path.display(),
            names(&spec.styles),
            names(&ctl.spec.styles)
        ));
    }
    for (s, n) in spec.styles.iter_mut().zip(&ctl.spec.styles) {
        println!(
            "{:>8}: speed {:.3}..{:.3} -> {:.3}..{:.3} m/s, turn {:+.3}..{:+.3} -> {:+.3}..{:+.3} rad/s",
            s.name,
            s.speed[0],
            s.speed[1],
            n.speed[0],
            n.speed[1],
            s.turn[0],
            s.turn[1],
            n.turn[0],
            n.turn[1]
        );
        s.speed = n.speed;
        s.turn = n.turn;
    }
    man.provenance.notes.push_str(&format!(
        "; style ranges set afterwards from {} by `cargo run --release -p dfn-train --example \
         set_ranges`",
        config.display()
    ));
    let bytes = f.to_bytes_with(&man);
    // The result must load as a model (which validates the ranges) before it replaces anything.
    dfn::Model::from_bytes(&bytes).map_err(|e| format!("the rewritten model: {e}"))?;
    std::fs::write(&out, bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}

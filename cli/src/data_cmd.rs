//! `dfn data check`: dataset summary per class and family, plus stick-figure PNGs of the
//! retargeted canonical skeleton.

use clap::{Args, Subcommand};
use dfn_train::data::{DataOptions, data_dir, load};
use dfn_train::eval::datacheck;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `dfn data`.
#[derive(Args, Debug)]
pub struct DataArgs {
    /// What to do.
    #[command(subcommand)]
    pub cmd: DataCmd,
}

/// `dfn data` subcommands.
#[derive(Subcommand, Debug)]
pub enum DataCmd {
    /// Load the dataset ($DFN_DATA_DIR, default ../shared/data), print per-class clips,
    /// minutes, frames (train/held-out) and trimmed T-pose frames, and render stick figures of
    /// the canonical skeleton per family.
    Check {
        /// Output directory for the PNGs.
        #[arg(long, default_value = "out/data-check")]
        out_dir: PathBuf,
    },
}

/// Run `dfn data ...`.
pub fn run(a: DataArgs) -> Result<(), String> {
    match a.cmd {
        DataCmd::Check { out_dir } => check(out_dir),
    }
}

fn check(out_dir: PathBuf) -> Result<(), String> {
    let t = Instant::now();
    let dir = data_dir();
    let ds = load(&dir, &DataOptions::default())
        .map_err(|e| format!("loading the data from {}: {e}", dir.display()))?;
    println!(
        "data {} : {} clips loaded in {:.1} s",
        dir.display(),
        ds.clips.len(),
        t.elapsed().as_secs_f64()
    );
    for o in &ds.off_floor {
        println!("{o}");
    }
    let (classes, families) = datacheck::summarize(&ds);
    print!("{}", datacheck::table(&classes, &families));
    for p in datacheck::render(&ds, &out_dir)? {
        println!("wrote {}", p.display());
    }
    Ok(())
}

//! `dfn train --config FILE.ron [--seed N] [--resume]`: run the three training stages and export
//! a model.

use std::path::PathBuf;

/// Arguments of `dfn train`.
#[derive(clap::Args)]
pub struct TrainArgs {
    /// Training configuration (RON), e.g. train/configs/cmu-mixed.ron.
    #[arg(long)]
    pub config: PathBuf,
    /// Continue from the checkpoints in the config's work_dir (finished stages are skipped; a
    /// stage in progress restarts at its last checkpoint with fresh optimiser state).
    #[arg(long)]
    pub resume: bool,
    /// Train with this RNG seed instead of the config's (weights, window draws, noise): the
    /// same recipe from another seed. The work directory and the model file get the suffix
    /// `-seedN` (`out/train/x-seed7`, `assets/models/x-seed7.dfn`), so runs do not mix.
    #[arg(long)]
    pub seed: Option<u64>,
}

/// Run `dfn train` (this binary was built without the trainer: say how to get it).
#[cfg(not(feature = "train"))]
pub fn run(a: TrainArgs) -> Result<(), String> {
    Err(format!(
        "this dfn was built without the trainer (it needs the burn stack); build it with the \
         feature `train`: cargo run --release -p dfn-cli --features train -- train --config {}",
        a.config.display()
    ))
}

/// Run `dfn train`.
#[cfg(feature = "train")]
pub fn run(a: TrainArgs) -> Result<(), String> {
    let mut c = dfn_train::config::TrainConfig::load(&a.config)?;
    if let Some(seed) = a.seed {
        c.seed = seed;
        c.work_dir = format!("{}-seed{seed}", c.work_dir);
        c.out = match c.out.strip_suffix(".dfn") {
            Some(stem) => format!("{stem}-seed{seed}.dfn"),
            None => format!("{}-seed{seed}", c.out),
        };
    }
    let command = format!(
        "dfn train --config {}{}{}",
        a.config.display(),
        a.seed.map_or(String::new(), |s| format!(" --seed {s}")),
        if a.resume { " --resume" } else { "" }
    );
    let out = dfn_train::trainer::train(&c, &command, a.resume)?;
    for stage in ["ae", "traj", "dyn"] {
        let p = PathBuf::from(&c.work_dir).join(format!("loss_{stage}.csv"));
        if let Some((first, last)) = dfn_train::trainer::loss_trend(&p) {
            println!("{stage:>4}: loss {first:.4} -> {last:.4} ({})", p.display());
        }
    }
    let png = dfn_train::losses::plot_losses(std::path::Path::new(&c.work_dir))?;
    println!("loss curves: {}", png.display());
    println!("wrote {}", out.display());
    Ok(())
}

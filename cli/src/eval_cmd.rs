//! `dfn eval MODEL`: stability, diversity, realism, foot skating and transitions of a model's
//! rollouts against the data, and for a controllable model how it follows commands (see
//! docs/evaluation.md); writes `eval.json` and PNG figures.

use clap::{Args, ValueEnum};
use dfn_train::data::{DataOptions, data_dir, load};
use dfn_train::eval::{EvalSizes, report::targets_table, run as run_eval};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// Arguments of `dfn eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Model file (.dfn). Default: the model built into this binary (a copy of
    /// assets/models/dfn-control.dfn made at compile time).
    pub model: Option<PathBuf>,
    /// Output directory for eval.json and the PNG figures.
    #[arg(long, default_value = "out/eval")]
    pub out_dir: PathBuf,
    /// Small counts for smoke tests (same JSON schema); the same as `--sizes quick`.
    #[arg(long, conflicts_with = "sizes")]
    pub quick: bool,
    /// How much to measure: full (the default), selection (quick, with the locomotion
    /// figures at full length: what training's selection can use) or quick.
    #[arg(long, value_enum)]
    pub sizes: Option<Sizes>,
    /// Also evaluate rollouts primed from this BVH (any family with a bundled joint map: cmu
    /// 31-joint, cmu_daz 43-joint, accad 22-joint; or the canonical skeleton).
    #[arg(long)]
    pub prefix: Option<PathBuf>,
    /// Worker threads (default: available cores, at most 8).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Sampling temperature of every rollout (1 = the model's own sampling scales; for
    /// diagnosis).
    #[arg(long, default_value_t = 1.0)]
    pub temperature: f32,
    /// Replace the model's sampling scales: FUTURE,CURRENT noise scales of the two latents at
    /// temperature 1 (e.g. `1,1`: the plain prior; default: the model's own, `dfn inspect`).
    #[arg(long, value_parser = crate::parse_sampling)]
    pub sampling: Option<dfn::model::Sampling>,
    /// Replace the model's sampling of undirected characters (no velocity or turn command;
    /// docs/control.md), as FUTURE,CURRENT (default: the model's own, `dfn inspect`).
    /// Controllable models only.
    #[arg(long, value_parser = crate::parse_sampling)]
    pub free_sampling: Option<dfn::model::Sampling>,
    /// Replace the model's style guidance (docs/control.md; `0..=10`, 0 = off; default: the
    /// model's own, `dfn inspect`). Controllable models only.
    #[arg(long)]
    pub style_guidance: Option<f32>,
    /// Measure the model's raw output: turn off the runtime's foot lock (on by default for a
    /// model with foot contacts).
    #[arg(long)]
    pub no_foot_lock: bool,
    /// Measure how the model alone follows commands: turn off the runtime's command tracking
    /// (on by default, `docs/control.md`).
    #[arg(long)]
    pub no_tracking: bool,
    /// Another set of RNG seeds for every rollout (0, the default: the standard set). Runs
    /// under different offsets measure the run-to-run spread of the figures.
    #[arg(long, default_value_t = 0)]
    pub seed_offset: u64,
    /// Exit with an error when any target fails.
    #[arg(long)]
    pub strict: bool,
}

/// `dfn eval --sizes`.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Sizes {
    /// The full evaluation.
    Full,
    /// Quick, with the locomotion figures at full length.
    Selection,
    /// Small counts for smoke tests.
    Quick,
}

/// Run `dfn eval`.
pub fn run(a: EvalArgs) -> Result<(), String> {
    let t = Instant::now();
    let (model, model_name) = crate::bundled::load(a.model.as_deref())?;
    let model = Arc::new(model);
    let dir = data_dir();
    let data = load(&dir, &DataOptions::default())
        .map_err(|e| format!("loading the data from {}: {e}", dir.display()))?;
    eprintln!(
        "eval: loaded {} clips from {} in {:.1} s",
        data.clips.len(),
        dir.display(),
        t.elapsed().as_secs_f64()
    );
    let sizes = match (a.quick, a.sizes) {
        (true, _) | (_, Some(Sizes::Quick)) => EvalSizes::Quick,
        (_, Some(Sizes::Selection)) => EvalSizes::Selection,
        _ => EvalSizes::Full,
    };
    let mut opts = sizes.options(&a.out_dir);
    opts.prefix = a.prefix;
    if !(a.temperature.is_finite() && (0.0..=10.0).contains(&a.temperature)) {
        return Err(format!(
            "--temperature {} must be finite and within 0..=10",
            a.temperature
        ));
    }
    opts.temperature = a.temperature;
    opts.sampling = a.sampling;
    opts.free_sampling = a.free_sampling;
    opts.style_guidance = a.style_guidance;
    opts.foot_lock = !a.no_foot_lock;
    opts.command_tracking = !a.no_tracking;
    opts.seed_offset = a.seed_offset;
    if let Some(n) = a.threads {
        opts.threads = n.clamp(1, 64);
    }
    let rep = run_eval(model, std::path::Path::new(&model_name), &data, &dir, &opts)?;
    crate::emit(&format!(
        "{}wrote eval.json and {} figure(s) to {} in {:.1} s\n",
        targets_table(&rep),
        rep.plots.len(),
        a.out_dir.display(),
        t.elapsed().as_secs_f64()
    ))?;
    if a.strict && !rep.all_pass {
        return Err("some targets failed".into());
    }
    Ok(())
}

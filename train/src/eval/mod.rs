//! Evaluation of a frozen DFN model: stability, diversity, realism, foot skating and action
//! transitions of generated motion, measured against the data, with PNG figures; for a model
//! with control also how well it follows commands (speed, turning, direction changes, paths,
//! styles).
//!
//! Generation uses only the runtime (`dfn::Model`, `dfn::Character`); the dataset supplies
//! the data-side statistics ([`datastats`]). Every distance is in metres on *root-relative*
//! joint positions of the canonical skeleton (the first `3 J` values of the frame features:
//! world positions minus the hips' ground projection, rotated into the facing frame). The
//! figures and their definitions are documented in `docs/evaluation.md`; [`run`] computes them
//! all and writes `eval.json` plus the plots into the output directory.
//!
//! One module per part: `start` (where rollouts start), `rollouts` (what each kind of rollout
//! records), `pool` (the worker threads), `aggregate` (a start's rollouts into its report
//! section), [`report`] (the JSON schema and the targets), `figures` (the PNGs), the control
//! evaluation ([`control`]: its rollouts and figures, [`control_report`]: its schema and
//! targets, `control_figures`: its PNGs, [`paths`]: paths and the follower), and the data
//! side: [`datastats`], [`metrics`], [`linalg`], [`prefix`], [`datacheck`].

mod aggregate;
pub mod control;
mod control_figures;
pub mod control_report;
pub mod datacheck;
pub mod datastats;
mod figures;
pub mod linalg;
pub mod metrics;
pub mod paths;
mod pool;
pub mod prefix;
pub mod report;
mod rollouts;
mod start;

pub use pool::{default_threads, par_map};
pub use start::{Start, StartKind, starts};

use crate::data::Dataset;
use aggregate::{FigureInput, start_report};
use datastats::DataStats;
use dfn::Model;
use dfn::model::Sampling;
use report::*;
use rollouts::{
    Ctx, DIV_SEED, LAT_SEED, LatentOut, STAB_SEED, StabOut, diversity_rollout, latent_rollout,
    stability_rollout,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Frozen-window length (s).
pub const FROZEN_WINDOW_S: f64 = 2.0;
/// A window is frozen below this fraction of the class's data mean pose speed.
pub const FROZEN_FRACTION: f64 = 0.25;
/// Nearest-class labels per second.
pub const LABEL_HZ: f64 = 5.0;
/// A transition's new label must persist this long (s).
pub const MIN_RUN_S: f64 = 1.0;
/// The times (s) at which APD is reported.
pub const APD_TIMES: [f64; 3] = [1.0, 4.0, 10.0];
/// The ticks at which latents are recorded for the Fig. 8-style scatter.
pub const LATENT_TICKS: [u64; 2] = [32, 128];
/// The early-window Fréchet reference covers the first this many seconds of every stability
/// rollout (every frame).
pub const EARLY_S: f64 = 10.0;
/// Target: normalised Fréchet distance at most this.
pub const TARGET_FD: f64 = 0.3;
/// Target: APD at 4 s at least this fraction of the data APD.
pub const TARGET_APD_FRACTION: f64 = 0.5;
/// Target: generated foot skating at most this multiple of the data's.
pub const TARGET_FOOT_RATIO: f64 = 2.0;
/// Target: the median height of the lowest foot joint within this distance of the data's (m):
/// the character stands on the floor, neither floating nor sunk.
pub const TARGET_FOOT_HEIGHT_M: f64 = 0.03;

/// What to run.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Output directory (created).
    pub out_dir: PathBuf,
    /// Smoke-test sizes (the JSON schema is the same).
    pub quick: bool,
    /// Also evaluate rollouts primed from this BVH.
    pub prefix: Option<PathBuf>,
    /// Worker threads.
    pub threads: usize,
    /// Stability rollouts per start.
    pub stability_rollouts: usize,
    /// Ticks per stability rollout.
    pub stability_ticks: usize,
    /// Every n-th stability tick enters the Fréchet fit.
    pub fd_stride: usize,
    /// Diversity rollouts per start.
    pub diversity_rollouts: usize,
    /// Ticks per diversity rollout (at least 10 s).
    pub diversity_ticks: usize,
    /// Rollouts of the latent scatter (from seed state 0).
    pub latent_rollouts: usize,
    /// Write PNG figures.
    pub plots: bool,
    /// Sampling temperature of every rollout (1 = the model's own sampling scales).
    pub temperature: f32,
    /// Replace the model's sampling scales (`None`: the model's own, as a game gets them).
    pub sampling: Option<Sampling>,
    /// Replace the model's sampling of undirected characters (`ControlSpec::free_sampling`;
    /// `None`: the model's own). Controllable models only.
    pub free_sampling: Option<Sampling>,
    /// Replace the model's style guidance (`ControlSpec::style_guidance`; `None`: the model's
    /// own).
    pub style_guidance: Option<f32>,
    /// Run the characters' foot lock (when the model has foot contacts; the runtime default).
    /// Off measures the model's raw output.
    pub foot_lock: bool,
    /// Run the characters' command tracking (the runtime default; `docs/control.md`). Off
    /// measures how the model alone follows commands.
    pub command_tracking: bool,
    /// Sizes of the control evaluation (run when the model has control).
    pub control: control::ControlSizes,
    /// Another set of RNG seeds for every rollout (0: the standard set): evaluations of the
    /// same model under different offsets measure the run-to-run spread of its figures.
    pub seed_offset: u64,
}

impl EvalOptions {
    /// The full evaluation: 4 x 30,000-tick stability rollouts, 64 x 30 s diversity rollouts,
    /// 1024 latent rollouts, the control evaluation's [`ControlSizes::full`](control::ControlSizes::full).
    pub fn full(out_dir: impl Into<PathBuf>) -> EvalOptions {
        EvalOptions {
            out_dir: out_dir.into(),
            quick: false,
            prefix: None,
            threads: default_threads(),
            stability_rollouts: 4,
            stability_ticks: 30_000,
            fd_stride: 5,
            diversity_rollouts: 64,
            diversity_ticks: 900,
            latent_rollouts: 1024,
            plots: true,
            temperature: 1.0,
            sampling: None,
            free_sampling: None,
            style_guidance: None,
            seed_offset: 0,
            foot_lock: true,
            command_tracking: true,
            control: control::ControlSizes::full(),
        }
    }

    /// Smoke-test sizes: 2 x 600 stability ticks, 8 x 10 s diversity rollouts, 64 latent
    /// rollouts, the control evaluation's [`ControlSizes::quick`](control::ControlSizes::quick).
    pub fn quick(out_dir: impl Into<PathBuf>) -> EvalOptions {
        EvalOptions {
            quick: true,
            stability_rollouts: 2,
            stability_ticks: 600,
            fd_stride: 1,
            diversity_rollouts: 8,
            diversity_ticks: 300,
            latent_rollouts: 64,
            control: control::ControlSizes::quick(),
            ..Self::full(out_dir)
        }
    }

    /// [`quick`](Self::quick) with the control evaluation's
    /// [`ControlSizes::selection`](control::ControlSizes::selection): the locomotion figures at
    /// full length.
    pub fn selection(out_dir: impl Into<PathBuf>) -> EvalOptions {
        EvalOptions {
            control: control::ControlSizes::selection(),
            ..Self::quick(out_dir)
        }
    }
}

/// How much a `dfn eval` measures.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum EvalSizes {
    /// [`EvalOptions::full`].
    #[default]
    Full,
    /// [`EvalOptions::selection`].
    Selection,
    /// [`EvalOptions::quick`].
    Quick,
}

impl EvalSizes {
    /// The options of these sizes, writing into `out_dir`.
    pub fn options(self, out_dir: impl Into<PathBuf>) -> EvalOptions {
        match self {
            EvalSizes::Full => EvalOptions::full(out_dir),
            EvalSizes::Selection => EvalOptions::selection(out_dir),
            EvalSizes::Quick => EvalOptions::quick(out_dir),
        }
    }
}

/// Evaluate `model` (loaded from `model_path`, for the report) against `data`, writing
/// `eval.json` and the figures into `opts.out_dir`. Progress goes to stderr.
pub fn run(
    model: Arc<Model>,
    model_path: &Path,
    data: &Dataset,
    data_dir: &Path,
    opts: &EvalOptions,
) -> Result<EvalReport, String> {
    same_skeleton(&model, data)?;
    let t = Instant::now();
    let stats = datastats::compute(data, model.manifest().facing, crate::data::RATE_HZ)?;
    let seconds = t.elapsed().as_secs_f64();
    eprintln!(
        "eval: data statistics of {} clips in {seconds:.1} s",
        data.clips.len()
    );
    evaluate(
        model,
        model_path,
        data,
        data_dir,
        &stats,
        Some(seconds),
        opts,
    )
}

/// [`run`] on data statistics computed before ([`datastats::compute`] of `data` with the
/// model's facing joints), for evaluating many models on the same data.
pub fn run_with_stats(
    model: Arc<Model>,
    model_path: &Path,
    data: &Dataset,
    data_dir: &Path,
    stats: &DataStats,
    opts: &EvalOptions,
) -> Result<EvalReport, String> {
    same_skeleton(&model, data)?;
    evaluate(model, model_path, data, data_dir, stats, None, opts)
}

/// The model streams the data's canonical skeleton.
fn same_skeleton(model: &Model, data: &Dataset) -> Result<(), String> {
    if model.skeleton().names != data.skeleton.names {
        return Err(format!(
            "the model's skeleton ({} joints) is not the data's canonical skeleton",
            model.joint_count()
        ));
    }
    Ok(())
}

/// [`run`] on `stats` (computed in `stats_s` seconds, when this evaluation computed them).
fn evaluate(
    model: Arc<Model>,
    model_path: &Path,
    data: &Dataset,
    data_dir: &Path,
    stats: &DataStats,
    stats_s: Option<f64>,
    opts: &EvalOptions,
) -> Result<EvalReport, String> {
    let t_all = Instant::now();
    let mut timing = std::collections::BTreeMap::new();
    if let Some(s) = stats_s {
        timing.insert("data_stats".to_string(), s);
    }
    let file_model = model.clone();
    let model = match opts.sampling {
        Some(s) => Arc::new(
            model
                .with_sampling(s)
                .map_err(|e| format!("sampling {s:?}: {e}"))?,
        ),
        None => model,
    };
    let model = match opts.free_sampling {
        Some(s) => Arc::new(
            model
                .with_free_sampling(Some(s))
                .map_err(|e| format!("free sampling {s:?}: {e}"))?,
        ),
        None => model,
    };
    let model = match opts.style_guidance {
        Some(g) => Arc::new(
            model
                .with_style_guidance(g)
                .map_err(|e| format!("style guidance {g}: {e}"))?,
        ),
        None => model,
    };
    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|e| format!("{}: {e}", opts.out_dir.display()))?;
    let rate = model.rate_hz() as f64;
    let prefix = match &opts.prefix {
        Some(p) => Some(Arc::new(prefix::load_prefix(p, model.skeleton(), rate)?)),
        None => None,
    };
    let starts = starts(&model, stats, prefix.clone());
    let cx = Ctx {
        model: &model,
        stats,
        rate,
        opts,
    };
    // Stability (and the long-rollout figures: realism, foot skating, transitions, Fig. 9).
    let t = Instant::now();
    let jobs: Vec<(usize, usize)> = (0..starts.len())
        .flat_map(|s| (0..opts.stability_rollouts).map(move |r| (s, r)))
        .collect();
    let stab: Vec<Result<StabOut, String>> = par_map(opts.threads, &jobs, |&(s, r)| {
        stability_rollout(&cx, &starts[s], STAB_SEED + r as u64)
    });
    let stab: Vec<StabOut> = stab.into_iter().collect::<Result<_, _>>()?;
    let ticks_total = jobs.len() * opts.stability_ticks;
    let dt = t.elapsed().as_secs_f64();
    timing.insert("stability".to_string(), dt);
    eprintln!(
        "eval: stability {} rollouts x {} ticks in {:.1} s ({:.1} us/tick/thread)",
        jobs.len(),
        opts.stability_ticks,
        dt,
        dt * 1e6 * opts.threads.min(jobs.len()).max(1) as f64 / ticks_total.max(1) as f64
    );
    // Diversity.
    let t = Instant::now();
    let jobs: Vec<(usize, usize)> = (0..starts.len())
        .flat_map(|s| (0..opts.diversity_rollouts).map(move |r| (s, r)))
        .collect();
    let div: Vec<Result<Vec<f32>, String>> = par_map(opts.threads, &jobs, |&(s, r)| {
        diversity_rollout(&cx, &starts[s], DIV_SEED + r as u64)
    });
    let div: Vec<Vec<f32>> = div.into_iter().collect::<Result<_, _>>()?;
    timing.insert("diversity".to_string(), t.elapsed().as_secs_f64());
    eprintln!(
        "eval: diversity {} rollouts x {} ticks in {:.1} s",
        jobs.len(),
        opts.diversity_ticks,
        t.elapsed().as_secs_f64()
    );
    // Latent scatter from the first start.
    let t = Instant::now();
    let lat_jobs: Vec<usize> = (0..opts.latent_rollouts).collect();
    let lat: Vec<Result<LatentOut, String>> = par_map(opts.threads, &lat_jobs, |&r| {
        latent_rollout(&cx, &starts[0], LAT_SEED + r as u64)
    });
    let lat: Vec<LatentOut> = lat.into_iter().collect::<Result<_, _>>()?;
    timing.insert("latent".to_string(), t.elapsed().as_secs_f64());
    // Control, for a model that takes it.
    let control = match model.control() {
        Some(spec) => {
            let t = Instant::now();
            let r = control::evaluate(&cx, spec, &starts, data, &opts.control)?;
            timing.insert("control".to_string(), t.elapsed().as_secs_f64());
            Some(r)
        }
        None => None,
    };
    // Per-start figures.
    let t = Instant::now();
    let mut start_reports = Vec::new();
    let mut figure_inputs = Vec::new();
    for (si, st) in starts.iter().enumerate() {
        let so = &stab[si * opts.stability_rollouts..(si + 1) * opts.stability_rollouts];
        let dv = &div[si * opts.diversity_rollouts..(si + 1) * opts.diversity_rollouts];
        let (rep, fig) = start_report(&cx, st, so, dv);
        start_reports.push(rep);
        figure_inputs.push(fig);
    }
    let latent = report::latent_report(&starts[0].name, &lat);
    timing.insert("figures".to_string(), t.elapsed().as_secs_f64());
    let man = file_model.manifest();
    let mut rep = EvalReport {
        schema: SCHEMA.to_string(),
        model: ModelInfo {
            path: model_path.display().to_string(),
            name: man.name.clone(),
            fixture: man.name.contains("FIXTURE") || man.provenance.notes.contains("FIXTURE"),
            fingerprint: format!("{:016x}", file_model.fingerprint()),
            foot_contacts: man.contacts.is_some(),
            sampling: file_model.sampling(),
            free_sampling: file_model.free_sampling(),
            rate_hz: rate,
            parameters: model.parameter_count(),
            seed_states: man
                .seed_states
                .iter()
                .map(|s| SeedInfo {
                    name: s.name.clone(),
                    class: s.class.clone(),
                })
                .collect(),
        },
        options: OptionsInfo::from(opts),
        prefix: prefix.as_ref().map(|p| PrefixInfo {
            path: opts
                .prefix
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
            family: p.family.clone(),
            source_frames: p.source_frames,
            frames: p.frames(),
            trimmed: p.trimmed,
        }),
        data: DataInfo::new(data, data_dir, stats),
        starts: start_reports,
        latent_pca: latent,
        control: control.as_ref().map(|c| c.0.clone()),
        targets: Vec::new(),
        all_pass: false,
        plots: Vec::new(),
        timing_s: Default::default(),
    };
    rep.targets = report::targets(&rep);
    rep.all_pass = rep.targets.iter().all(|t| t.pass);
    if opts.plots {
        let t = Instant::now();
        rep.plots = figures::write_all(
            &opts.out_dir,
            &model,
            stats,
            &starts,
            &figure_inputs,
            &lat,
            &rep,
        )?;
        if let (Some((_, figs)), Some(cr)) = (&control, &rep.control) {
            let files = control_figures::write_all(&opts.out_dir, cr, figs)?;
            rep.plots.extend(files);
        }
        timing.insert("plots".to_string(), t.elapsed().as_secs_f64());
    }
    timing.insert("total".to_string(), t_all.elapsed().as_secs_f64());
    rep.timing_s = timing;
    let json = serde_json::to_string_pretty(&rep).map_err(|e| e.to_string())?;
    let path = opts.out_dir.join("eval.json");
    std::fs::write(&path, json).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(rep)
}

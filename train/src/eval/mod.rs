//! Evaluation of a frozen DFN model (issue #3): stability, diversity, realism, foot skating and
//! action transitions of generated motion, measured against the data, with PNG figures.
//!
//! Generation uses only the runtime (`dfn::Model`, `dfn::Character`); the dataset supplies
//! the data-side statistics ([`datastats`]). Every distance is in metres on *root-relative*
//! joint positions of the canonical skeleton (the first `3 J` values of the frame features:
//! world positions minus the hips' ground projection, rotated into the facing frame). The
//! figures and their definitions are documented in `docs/evaluation.md`; [`run`] computes them
//! all and writes `eval.json` plus the plots into the output directory.

pub mod datacheck;
pub mod datastats;
mod figures;
pub mod linalg;
pub mod metrics;
pub mod prefix;
pub mod report;

use crate::data::Dataset;
use datastats::{ALL, DataStats, FdSpace, FrameFeat, facing_velocity};
use dfn::model::Sampling;
use dfn::{Character, Model};
use linalg::{GaussAcc, frechet_distance};
use metrics::{FootSkate, StabilityCounts, StabilityMonitor, apd, count_transitions};
use prefix::LoadedPrefix;
use report::*;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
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
    /// Run the characters' foot lock (when the model has foot contacts; the runtime default).
    /// Off measures the model's raw output.
    pub foot_lock: bool,
}

impl EvalOptions {
    /// The full evaluation: 4 x 30,000-tick stability rollouts, 64 x 30 s diversity rollouts,
    /// 1024 latent rollouts.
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
            foot_lock: true,
        }
    }

    /// Smoke-test sizes: 2 x 600 stability ticks, 8 x 10 s diversity rollouts, 64 latent
    /// rollouts.
    pub fn quick(out_dir: impl Into<PathBuf>) -> EvalOptions {
        EvalOptions {
            quick: true,
            stability_rollouts: 2,
            stability_ticks: 600,
            fd_stride: 1,
            diversity_rollouts: 8,
            diversity_ticks: 300,
            latent_rollouts: 64,
            ..Self::full(out_dir)
        }
    }
}

/// Worker threads: the available parallelism, at most 8.
pub fn default_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(2)
        .clamp(1, 8)
}

/// Run `f` over `jobs` on `threads` scoped threads; results in job order.
pub fn par_map<T: Sync, R: Send>(threads: usize, jobs: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let mut out: Vec<(usize, R)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads.clamp(1, jobs.len().max(1)))
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= jobs.len() {
                            break;
                        }
                        mine.push((i, f(&jobs[i])));
                    }
                    mine
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("evaluation worker panicked"))
            .collect()
    });
    out.sort_by_key(|p| p.0);
    out.into_iter().map(|p| p.1).collect()
}

/// Where a rollout starts.
#[derive(Clone, Debug)]
pub enum StartKind {
    /// A named seed state of the model (index).
    SeedState(usize),
    /// A prefix primed with `dfn::Start::Prefix`.
    Prefix(Arc<LoadedPrefix>),
}

/// One starting point of rollouts.
#[derive(Clone, Debug)]
pub struct Start {
    /// Name (seed-state name, or `prefix`).
    pub name: String,
    /// How to start.
    pub kind: StartKind,
    /// The class the model's manifest gives (`seed_states[i].class`; `-` for a prefix).
    pub model_class: String,
    /// The data class compared against (the model class when the data has it, else `all`).
    pub data_class: String,
}

impl Start {
    /// A character at this start with `rng_seed`, the options' temperature and foot lock
    /// (the lock only when the model has foot contacts), having generated at least one tick
    /// (the first tick after the start runs with these settings).
    pub fn character(
        &self,
        model: &Arc<Model>,
        rng_seed: u64,
        opts: &EvalOptions,
    ) -> Result<Character, String> {
        let start = match &self.kind {
            StartKind::SeedState(i) => dfn::Start::SeedState(*i),
            StartKind::Prefix(p) => dfn::Start::Prefix {
                rotations: &p.rotations,
                hips: &p.hips,
            },
        };
        let options = dfn::CharacterOptions {
            start,
            rng_seed,
            temperature: opts.temperature,
            foot_lock: opts.foot_lock,
            ..Default::default()
        };
        let mut c = Character::new(model.clone(), &options)
            .map_err(|e| format!("start {}: {e}", self.name))?;
        if c.ticks() == 0 {
            c.tick();
        }
        Ok(c)
    }
}

/// Fraction of `values` below `limit` (NaN when empty).
fn below(values: &[f64], limit: f64) -> f64 {
    values.iter().filter(|&&v| v < limit).count() as f64 / values.len() as f64
}

/// The starts of a model: every seed state, plus the prefix when given.
pub fn starts(model: &Model, stats: &DataStats, prefix: Option<Arc<LoadedPrefix>>) -> Vec<Start> {
    let mut v: Vec<Start> = model
        .manifest()
        .seed_states
        .iter()
        .enumerate()
        .map(|(i, s)| Start {
            name: s.name.clone(),
            kind: StartKind::SeedState(i),
            model_class: s.class.clone(),
            data_class: if stats.classes.contains_key(&s.class) {
                s.class.clone()
            } else {
                ALL.to_string()
            },
        })
        .collect();
    if let Some(p) = prefix {
        v.push(Start {
            name: "prefix".into(),
            kind: StartKind::Prefix(p),
            model_class: "-".into(),
            data_class: ALL.into(),
        });
    }
    v
}

/// Output of one stability rollout.
struct StabOut {
    counts: StabilityCounts,
    fd: GaussAcc,
    /// Every frame of the first [`EARLY_S`] seconds.
    fd_early: GaussAcc,
    foot: FootSkate,
    labels: Vec<u16>,
    /// Mean distance to the class mean pose per whole second.
    dist_per_s: Vec<f64>,
}

struct Ctx<'a> {
    model: &'a Arc<Model>,
    stats: &'a DataStats,
    rate: f64,
    opts: &'a EvalOptions,
}

fn stability_rollout(cx: &Ctx, st: &Start, rng_seed: u64) -> Result<StabOut, String> {
    let stats = cx.stats;
    let cls = stats.class_or_all(&st.data_class);
    let window = (FROZEN_WINDOW_S * cx.rate).round() as usize;
    let mut mon = StabilityMonitor::new(
        stats.limits,
        FROZEN_FRACTION * cls.mean_pose_speed,
        window,
        cx.rate,
    );
    let mut foot = FootSkate::new(
        stats.foot_joints.clone(),
        stats.foot_ground.clone(),
        datastats::CONTACT_THRESHOLD,
        cx.rate,
    );
    let fd: &FdSpace = &stats.fd;
    let mut acc = GaussAcc::new(fd.dim());
    let mut acc_early = GaussAcc::new(fd.dim());
    let early_ticks = (EARLY_S * cx.rate).round() as usize;
    let j = stats.joints;
    let mut ff = FrameFeat::new(cx.model.manifest().facing, j);
    let mut prev = vec![[0.0f32; 3]; j];
    let mut vel = vec![0.0f32; 3 * j];
    let (mut x, mut y) = (Vec::new(), vec![0.0f64; fd.dim()]);
    let label_every = (cx.rate / LABEL_HZ).round().max(1.0) as usize;
    let per_s = cx.rate.round().max(1.0) as usize;
    let mut labels = Vec::new();
    let mut dist_per_s = Vec::new();
    let (mut dsum, mut dn) = (0.0, 0usize);
    let mut c = st.character(cx.model, rng_seed, cx.opts)?;
    let mut faults = c.fault_ticks();
    for k in 0..cx.opts.stability_ticks {
        if k > 0 {
            c.tick();
        }
        let fault = c.fault_ticks() != faults;
        faults = c.fault_ticks();
        let world = c.world_positions();
        let (yaw, rel) = ff.rel(world);
        mon.push(world, rel, fault);
        foot.push(world);
        let sampled = k % cx.opts.fd_stride.max(1) == 0;
        if k > 0 && (sampled || k <= early_ticks) {
            facing_velocity(&prev, world, yaw, cx.rate, &mut vel);
            fd.project(rel, &vel, &mut x, &mut y);
            if sampled {
                acc.push(&y);
            }
            if k <= early_ticks {
                acc_early.push(&y);
            }
        }
        if k % label_every == 0 {
            labels.push(stats.nn.label(rel).unwrap_or(u16::MAX));
        }
        let d = metrics::pose_distance(rel, &cls.mean_pose);
        if d.is_finite() {
            dsum += d;
            dn += 1;
        }
        if (k + 1) % per_s == 0 {
            dist_per_s.push(if dn > 0 { dsum / dn as f64 } else { f64::NAN });
            (dsum, dn) = (0.0, 0);
        }
        prev.copy_from_slice(world);
    }
    Ok(StabOut {
        counts: mon.counts().clone(),
        fd: acc,
        fd_early: acc_early,
        foot,
        labels,
        dist_per_s,
    })
}

/// Root-relative poses of one diversity rollout, `ticks x 3 J`.
fn diversity_rollout(cx: &Ctx, st: &Start, rng_seed: u64) -> Result<Vec<f32>, String> {
    let j = cx.stats.joints;
    let mut ff = FrameFeat::new(cx.model.manifest().facing, j);
    let mut out = Vec::with_capacity(cx.opts.diversity_ticks * 3 * j);
    let mut c = st.character(cx.model, rng_seed, cx.opts)?;
    for k in 0..cx.opts.diversity_ticks {
        if k > 0 {
            c.tick();
        }
        out.extend_from_slice(ff.rel(c.world_positions()).1);
    }
    Ok(out)
}

/// Latents `(z, s)` at [`LATENT_TICKS`] of one rollout.
type LatentOut = [(Vec<f32>, Vec<f32>); 2];

fn latent_rollout(cx: &Ctx, st: &Start, rng_seed: u64) -> Result<LatentOut, String> {
    let mut c = st.character(cx.model, rng_seed, cx.opts)?;
    let mut out: LatentOut = Default::default();
    for (slot, &t) in LATENT_TICKS.iter().enumerate() {
        while c.ticks() < t {
            c.tick();
        }
        out[slot] = (c.latent_z().to_vec(), c.latent_s().to_vec());
    }
    Ok(out)
}

/// Seeds: stability rollouts use `1000 + r`, diversity `10_000 + r`, latents `100_000 + r`.
const STAB_SEED: u64 = 1000;
const DIV_SEED: u64 = 10_000;
const LAT_SEED: u64 = 100_000;

/// Evaluate `model` (loaded from `model_path`, for the report) against `data`, writing
/// `eval.json` and the figures into `opts.out_dir`. Progress goes to stderr.
pub fn run(
    model: Arc<Model>,
    model_path: &Path,
    data: &Dataset,
    data_dir: &Path,
    opts: &EvalOptions,
) -> Result<EvalReport, String> {
    let t_all = Instant::now();
    let mut timing = std::collections::BTreeMap::new();
    let file_model = model.clone();
    let model = match opts.sampling {
        Some(s) => Arc::new(
            model
                .with_sampling(s)
                .map_err(|e| format!("sampling {s:?}: {e}"))?,
        ),
        None => model,
    };
    if model.skeleton().names != data.skeleton.names {
        return Err(format!(
            "the model's skeleton ({} joints) is not the data's canonical skeleton",
            model.joint_count()
        ));
    }
    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|e| format!("{}: {e}", opts.out_dir.display()))?;
    let rate = model.rate_hz() as f64;
    let t = Instant::now();
    let stats = datastats::compute(data, model.manifest().facing, crate::data::RATE_HZ)?;
    timing.insert("data_stats".to_string(), t.elapsed().as_secs_f64());
    eprintln!(
        "eval: data statistics of {} clips in {:.1} s",
        data.clips.len(),
        t.elapsed().as_secs_f64()
    );
    let prefix = match &opts.prefix {
        Some(p) => Some(Arc::new(prefix::load_prefix(p, model.skeleton(), rate)?)),
        None => None,
    };
    let starts = starts(&model, &stats, prefix.clone());
    let cx = Ctx {
        model: &model,
        stats: &stats,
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
        data: DataInfo::new(data, data_dir, &stats),
        starts: start_reports,
        latent_pca: latent,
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
            &stats,
            &starts,
            &figure_inputs,
            &lat,
            &rep,
        )?;
        timing.insert("plots".to_string(), t.elapsed().as_secs_f64());
    }
    timing.insert("total".to_string(), t_all.elapsed().as_secs_f64());
    rep.timing_s = timing;
    let json = serde_json::to_string_pretty(&rep).map_err(|e| e.to_string())?;
    let path = opts.out_dir.join("eval.json");
    std::fs::write(&path, json).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(rep)
}

/// Inputs of one start's figures kept for plotting.
struct FigureInput {
    /// Diversity rollouts (ticks x 3J each).
    div: Vec<Vec<f32>>,
    /// APD per tick.
    apd_curve: Vec<f64>,
    /// Per-second mean distance to the mean pose of each stability rollout.
    dist_per_s: Vec<Vec<f64>>,
}

fn start_report(
    cx: &Ctx,
    st: &Start,
    so: &[StabOut],
    dv: &[Vec<f32>],
) -> (StartReport, FigureInput) {
    let stats = cx.stats;
    let opts = cx.opts;
    let rate = cx.rate;
    let r = 3 * stats.joints;
    let cls = stats.class_or_all(&st.data_class);
    // Stability.
    let mut total = StabilityCounts::default();
    for o in so {
        total.add(&o.counts);
    }
    let stability = StabilityReport {
        rollouts: so.len(),
        ticks_per_rollout: opts.stability_ticks,
        frozen_window_s: FROZEN_WINDOW_S,
        frozen_speed_threshold: FROZEN_FRACTION * cls.mean_pose_speed,
        data_frozen_fraction: below(&cls.window_speeds, FROZEN_FRACTION * cls.mean_pose_speed),
        data_mixture_frozen_fraction: below(
            &stats.classes[ALL].window_speeds,
            FROZEN_FRACTION * cls.mean_pose_speed,
        ),
        total,
        per_rollout: so.iter().map(|o| o.counts.clone()).collect(),
    };
    // Diversity: APD per tick over rollouts.
    let ticks = opts.diversity_ticks;
    let apd_curve: Vec<f64> = (0..ticks)
        .map(|k| {
            let poses: Vec<&[f32]> = dv.iter().map(|v| &v[k * r..(k + 1) * r]).collect();
            apd(&poses)
        })
        .collect();
    let at = |s: f64| {
        let k = ((s * rate).round() as usize).clamp(1, ticks.max(1)) - 1;
        apd_curve.get(k).copied().unwrap_or(f64::NAN)
    };
    let step = ((rate / 2.0).round() as usize).max(1);
    let diversity = DiversityReport {
        rollouts: dv.len(),
        apd_1s: at(APD_TIMES[0]),
        apd_4s: at(APD_TIMES[1]),
        apd_10s: at(APD_TIMES[2]),
        data_apd: cls.apd,
        apd_curve: (0..ticks)
            .step_by(step)
            .map(|k| [(k + 1) as f64 / rate, apd_curve[k]])
            .collect(),
    };
    // Realism.
    let mut acc = GaussAcc::new(stats.fd.dim());
    for o in so {
        acc.merge(&o.fd);
    }
    let gen_g = acc.finish();
    let refc = stats.fd_reference(&st.data_class);
    let fd_gen = if gen_g.count >= 2 {
        frechet_distance(&gen_g, &refc.fd_held_out)
    } else {
        f64::NAN
    };
    let fd_floor = frechet_distance(&refc.fd_train, &refc.fd_held_out);
    let fd_ceiling = frechet_distance(
        &linalg::Gaussian::point(refc.fd_static.clone()),
        &refc.fd_held_out,
    );
    let fd_mix = frechet_distance(&stats.classes[ALL].fd_train, &refc.fd_held_out);
    let mut acc = GaussAcc::new(stats.fd.dim());
    for o in so {
        acc.merge(&o.fd_early);
    }
    let early = acc.finish();
    let fd_early = if early.count >= 2 {
        frechet_distance(&early, &refc.fd_held_out)
    } else {
        f64::NAN
    };
    let realism = RealismReport {
        reference: refc.class.clone(),
        generated_frames: gen_g.count,
        reference_frames: refc.fd_held_out.count,
        fd_generated: fd_gen,
        fd_floor,
        fd_ceiling,
        normalised: (fd_gen - fd_floor) / (fd_ceiling - fd_floor),
        data_mixture_normalised: (fd_mix - fd_floor) / (fd_ceiling - fd_floor),
        early_seconds: EARLY_S,
        early_frames: early.count,
        early_normalised: (fd_early - fd_floor) / (fd_ceiling - fd_floor),
    };
    // Foot skating.
    let mut foot = FootSkate::new(vec![], vec![], 0.0, rate);
    for o in so {
        foot.merge(&o.foot);
    }
    let g = foot.result();
    let foot_skating = FootReport {
        generated: g,
        data: cls.foot,
        ratio: g.mean_contact_speed / cls.foot.mean_contact_speed,
    };
    // Transitions.
    let label_every = (rate / LABEL_HZ).round().max(1.0) as usize;
    let label_hz = rate / label_every as f64;
    let min_run = (MIN_RUN_S * label_hz).round() as usize;
    let names = &stats.label_names;
    let mut trans = 0usize;
    let mut occ = vec![0usize; names.len()];
    let mut n_lab = 0usize;
    let n_bins = 20usize;
    let per_roll = so.first().map(|o| o.labels.len()).unwrap_or(0);
    let bin_len = per_roll.div_ceil(n_bins).max(1);
    let mut bins = vec![vec![0usize; names.len()]; per_roll.div_ceil(bin_len)];
    for o in so {
        trans += count_transitions(&o.labels, min_run);
        for (i, &l) in o.labels.iter().enumerate() {
            if (l as usize) < names.len() {
                occ[l as usize] += 1;
                bins[i / bin_len][l as usize] += 1;
                n_lab += 1;
            }
        }
    }
    let minutes = so.len() as f64 * opts.stability_ticks as f64 / rate / 60.0;
    let frac = |v: &[usize]| -> Vec<f64> {
        let s: usize = v.iter().sum();
        v.iter().map(|&x| x as f64 / s.max(1) as f64).collect()
    };
    let transitions = TransitionReport {
        label_hz,
        min_run_s: MIN_RUN_S,
        minutes,
        transitions: trans,
        per_minute: trans as f64 / minutes.max(1e-9),
        classes: names.clone(),
        occupancy: frac(&occ),
        labelled: n_lab,
        bin_s: bin_len as f64 / label_hz,
        occupancy_over_time: bins.iter().map(|b| frac(b)).collect(),
    };
    // Fig. 9.
    let dists: Vec<Vec<f64>> = dv
        .iter()
        .map(|v| {
            v.chunks_exact(r)
                .map(|p| metrics::pose_distance(p, &cls.mean_pose))
                .collect()
        })
        .collect();
    let series = (0..ticks)
        .step_by(((rate / 10.0).round() as usize).max(1))
        .map(|k| {
            let col: Vec<f64> = dists.iter().map(|d| d[k]).collect();
            let mean = col.iter().filter(|v| v.is_finite()).sum::<f64>()
                / col.iter().filter(|v| v.is_finite()).count().max(1) as f64;
            [
                (k + 1) as f64 / rate,
                mean,
                metrics::quantile(&col, 0.05),
                metrics::quantile(&col, 0.95),
            ]
        })
        .collect();
    let fig9 = Fig9Report {
        data_class: cls.class.clone(),
        data_p5: cls.dist_to_mean[0],
        data_p50: cls.dist_to_mean[1],
        data_p95: cls.dist_to_mean[2],
        series,
        long_mean_per_s: so.iter().map(|o| o.dist_per_s.clone()).collect(),
    };
    (
        StartReport {
            name: st.name.clone(),
            kind: match st.kind {
                StartKind::SeedState(_) => "seed_state".into(),
                StartKind::Prefix(_) => "prefix".into(),
            },
            model_class: st.model_class.clone(),
            data_class: st.data_class.clone(),
            stability,
            diversity,
            realism,
            foot_skating,
            transitions,
            fig9,
        },
        FigureInput {
            div: dv.to_vec(),
            apd_curve,
            dist_per_s: so.iter().map(|o| o.dist_per_s.clone()).collect(),
        },
    )
}

//! The training run: load and lay out the data, train the three stages in order (each on the
//! frozen output of the previous ones), export the model (`docs/training.md`).
//!
//! One module per part: `prepared` lays out the data and samples windows; `ae`, `traj` and
//! `dynamics` are the stage loops (the models are in [`crate::stages`]); `checkpoint` writes and
//! resumes checkpoints; `log` writes the loss CSVs; `optim` is the optimiser and its schedule;
//! `stats` the latent statistics that scale the losses.

mod ae;
mod checkpoint;
pub mod control;
mod dynamics;
mod ema;
mod log;
pub mod monitor;
mod optim;
mod prepared;
mod select;
mod stats;
mod traj;

pub use checkpoint::Run;
pub use log::loss_trend;
pub use prepared::Prepared;
pub use stats::{delta_std, moments};

use crate::config::TrainConfig;
use crate::data;
use crate::export;
use crate::nets::{Tensors, tensor2};
use crate::stages::{DataConsts, PoseAe, Traj};
use burn::prelude::*;
use rand_pcg::Pcg32;
use std::path::PathBuf;
use std::time::Instant;

/// What every stage reads: the config, the data, the run's paths, the autodiff device, and
/// where it may start from (`--resume`, the config's `init` model).
struct Ctx<'a> {
    c: &'a TrainConfig,
    p: &'a Prepared,
    run: &'a Run,
    ad: &'a Device,
    resume: bool,
    init: Option<&'a Tensors>,
    /// Control targets (`None`: an unconditioned model).
    control: Option<&'a control::ControlData>,
}

/// The dynamics stage: one run, or with selection (`docs/training.md`) every candidate side by
/// side, one thread each, and the best-scored one's tensors.
fn dynamics_stage(
    cx: &Ctx,
    device: &Device,
    z_all: &[f32],
    m_all: &[f32],
    rng: &mut Pcg32,
    monitor: &(dyn Fn(&str, usize, &Tensors) + Sync),
    with_dynamics: &(dyn Fn(&Tensors) -> Tensors + Sync),
) -> Result<Chosen, String> {
    let c = cx.c;
    let spec = cx.control.map(|k| &k.spec);
    let Some(sel) = &c.dynamics.select else {
        let watch = dynamics::Watch {
            monitor,
            score: None,
        };
        let model = dynamics::new_model(cx);
        let t = dynamics::stage(cx, "dyn", model, z_all, m_all, rng, &watch)?.0;
        return Ok(Chosen::Tensors(t));
    };
    let n = sel.candidates.max(1);
    // Weights drawn in candidate order on this thread (burn draws a parameter's initial value
    // when it is first read: reading them all here keeps the threads' timing out of it):
    // candidate 0 from the generator as it stands, k > 0 from seed + k.
    let mut models = Vec::with_capacity(n);
    let mut rngs = Vec::with_capacity(n);
    for k in 0..n {
        if k > 0 {
            device.seed(c.seed.wrapping_add(k as u64));
            rngs.push(Pcg32::new(c.seed.wrapping_add(k as u64), 0xd1a0));
        }
        let model = dynamics::new_model(cx);
        model.export(&mut Tensors::new());
        models.push(model);
    }
    let names: Vec<String> = (0..n)
        .map(|k| match k {
            0 => "dyn".to_string(),
            _ => format!("dyn{k}"),
        })
        .collect();
    // A candidate that starts afresh drops the kept files of an earlier run in this work dir,
    // which the finalists would otherwise take.
    for name in &names {
        let dir = cx.run.dir.join("select").join(name);
        if !cx.run.continues(name, cx.resume) && dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
    }
    let stats = select::data_stats(cx.p)?;
    let score_of = |name: &str| {
        let dir = cx.run.dir.join("select").join(name);
        let stats = &stats;
        move |step: usize, dy: &Tensors| -> Result<f64, String> {
            select::score(step, c, cx.p, spec, &with_dynamics(dy), sel, stats, &dir)
        }
    };
    let scorers: Vec<_> = names.iter().map(|k| score_of(k)).collect();
    let results: Vec<Result<(Tensors, Option<select::Scored>), String>> =
        std::thread::scope(|scope| {
            let mut rng0 = Some(rng);
            let handles: Vec<_> = models
                .into_iter()
                .zip(&names)
                .zip(&scorers)
                .enumerate()
                .map(|(k, ((model, name), scorer))| {
                    let mut own = (k > 0).then(|| rngs[k - 1].clone());
                    let first = if k == 0 { rng0.take() } else { None };
                    scope.spawn(move || {
                        let rng = match first {
                            Some(r) => r,
                            None => own.as_mut().expect("candidate rng"),
                        };
                        let watch = dynamics::Watch {
                            monitor,
                            score: Some((sel.from_step, scorer)),
                        };
                        dynamics::stage(cx, name, model, z_all, m_all, rng, &watch)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join()
                        .unwrap_or_else(|_| Err("a candidate panicked".into()))
                })
                .collect()
        });
    let mut tensors = Vec::with_capacity(n);
    let mut scores = Vec::with_capacity(n);
    for (k, r) in results.into_iter().enumerate() {
        let (t, s) = r?;
        match s {
            Some(s) => eprintln!(
                "[select] candidate {k} (seed {}): step {} scored {:.2}",
                c.seed.wrapping_add(k as u64),
                s.step,
                s.score
            ),
            None => eprintln!("[select] candidate {k}: not scored"),
        }
        tensors.push(t);
        scores.push(s);
    }
    if sel.finalists > 0 {
        let root = cx.run.dir.join("select");
        let kept = select::kept(&root, &names);
        let (finals, best) = select::finalists(cx.p, &stats, sel, &kept, &root, n)?;
        let f = &finals[best];
        eprintln!(
            "[select] exporting finalist {} step {}",
            f.kept.candidate, f.kept.scored.step
        );
        return Ok(Chosen::Kept(f.clone()));
    }
    let k = select::best_candidate(&scores).unwrap_or(0);
    eprintln!("[select] exporting candidate {k}");
    Ok(Chosen::Tensors(tensors.swap_remove(k)))
}

/// What the dynamics stage gives the export.
enum Chosen {
    /// The dynamics networks' tensors.
    Tensors(Tensors),
    /// A kept checkpoint's model file, chosen by the finalists' evaluations.
    Kept(select::Final),
}

/// Train all stages (resuming from checkpoints in the work dir when `resume`) and export.
pub fn train(c: &TrainConfig, command: &str, resume: bool) -> Result<PathBuf, String> {
    let t_all = Instant::now();
    let run = Run {
        dir: PathBuf::from(&c.work_dir),
    };
    std::fs::create_dir_all(&run.dir).map_err(|e| format!("{}: {e}", run.dir.display()))?;
    let opt = c.data_options()?;
    if let Some(a) = &c.augment {
        a.validate()?;
    }
    if let Some(sel) = &c.dynamics.select {
        sel.validate()?;
    }
    if let Some(k) = &c.control {
        k.validate()?;
    }
    let data_dir = data::data_dir();
    let t0 = Instant::now();
    let ds = data::load(&data_dir, &opt)?;
    for o in &ds.off_floor {
        eprintln!("data: {o}");
    }
    let mut p = Prepared::new(ds, c.augment.as_ref());
    if let Some(e) = c.class_balance {
        if !(0.0..=1.0).contains(&e) {
            return Err(format!("class_balance {e} must be within 0..=1"));
        }
        p.set_class_balance(e);
    }
    eprintln!(
        "data: {} training clips, {} frames ({:.1} min; of them {} time-scaled copies, {:.1} min), \
         classes {:?}, loaded in {:.1}s",
        p.clips.len(),
        p.frames(),
        p.frames() as f64 / 30.0 / 60.0,
        p.augmented.len(),
        (p.frames() - p.recorded_frames) as f64 / 30.0 / 60.0,
        p.classes,
        t0.elapsed().as_secs_f64()
    );
    let device = Device::flex();
    // Weight initialisation draws from burn's generator: seed it for reproducible runs.
    device.seed(c.seed);
    let ad = device.clone().autodiff();
    let j = p.data.skeleton.len();
    let consts = |dev: &Device| DataConsts {
        fk: crate::nets::Fk::new(&p.data.skeleton),
        mean: tensor2(p.data.mean.clone(), [1, 3 * j + 4], dev),
        std: tensor2(p.data.std.clone(), [1, 3 * j + 4], dev),
        joints: j,
    };
    let mut rng = Pcg32::new(c.seed, 0xda7a);
    let init = checkpoint::init_tensors(c)?;
    let ctl = c
        .control
        .as_ref()
        .map(|k| control::ControlData::new(&p, c.dims.horizon, data::RATE_HZ as f32, k));
    if let Some(k) = &ctl {
        for s in &k.spec.styles {
            eprintln!(
                "control: style {:>8} {:5.2} min, speed {:.2}..{:.2} m/s, turn {:+.2}..{:+.2} rad/s",
                s.name, s.minutes, s.speed[0], s.speed[1], s.turn[0], s.turn[1]
            );
        }
    }
    let cx = Ctx {
        c,
        p: &p,
        run: &run,
        ad: &ad,
        resume,
        init: init.as_ref(),
        control: ctl.as_ref(),
    };

    // ---- Stage 1: pose auto-encoder.
    let ae_t = ae::stage(&cx, &consts(&ad), &mut rng)?;
    let mut ae = PoseAe::new(c, j, &device);
    ae.import(&ae_t, &device)?;
    // ---- Latent frames of every training frame (frozen encoder).
    let z_all = ae::encode_all(&ae, &p, &device, c);
    // ---- Stage 2: trajectory seq2seq.
    let tr_t = traj::stage(&cx, &consts(&ad), &ae_t, &z_all, &mut rng)?;
    let mut traj = Traj::new(c, &device);
    traj.enc.import("traj_enc", &tr_t, &device)?;
    let m_all = traj::future_all(&traj, &p, &z_all, &device, c);
    // ---- Stage 3: dynamics.
    // Rollout health at every checkpoint: warn when the run heads for a frozen or exploding
    // model (docs/training.md).
    let spec = ctl.as_ref().map(|k| &k.spec);
    let with_dynamics = |dy: &Tensors| -> Tensors {
        let mut t = ae_t.clone();
        t.extend(
            tr_t.iter()
                .filter(|t| t.0.starts_with("traj_enc."))
                .cloned(),
        );
        t.extend(dy.iter().cloned());
        t
    };
    let monitor = |name: &str, step: usize, dy: &Tensors| match export::unseeded_model(
        c,
        &p,
        spec,
        &with_dynamics(dy),
    ) {
        Ok(m) => {
            for h in monitor::check(std::sync::Arc::new(m), &p, c.seed_prefix_frames) {
                if let Some(w) = h.warning() {
                    eprintln!("\nwarning: [{name}] step {step}: {w}");
                }
            }
        }
        Err(e) => eprintln!("\nwarning: [{name}] step {step}: the networks make no model: {e}"),
    };
    let dy_t = dynamics_stage(
        &cx,
        &device,
        &z_all,
        &m_all,
        &mut rng,
        &monitor,
        &with_dynamics,
    )?;
    let out = PathBuf::from(&c.out);
    let wall = t_all.elapsed().as_secs_f64();
    match dy_t {
        Chosen::Tensors(dy_t) => {
            let mut all = ae_t.clone();
            all.extend(tr_t.into_iter().filter(|t| t.0.starts_with("traj_enc.")));
            all.extend(dy_t);
            export::export(c, &p, spec, &all, command, wall, &out)?;
        }
        Chosen::Kept(f) => {
            let note = format!(
                "; the finalist {} step {} (selection score {:.2}; {} targets met, credit {:.2}, \
                 at seed offset {})",
                f.kept.candidate,
                f.kept.scored.step,
                f.kept.scored.score,
                f.passed,
                f.credit,
                crate::config::FINAL_SEED_OFFSET
            );
            export::export_kept(c, &p, spec, &f.kept.path, command, wall, &note, &out)?;
        }
    }
    eprintln!("exported {} after {:.1} min", out.display(), wall / 60.0);
    Ok(out)
}

//! The training loop of stage 3, the dynamics model (`docs/dfn-model.md` §5.3-§5.5), on the
//! frozen z and m of every training frame: per window of `window` frames, the posterior-driven
//! step of every frame (likelihoods of z and m, the two KL terms with free bits and warm-up,
//! optionally the latent velocity and prior-path terms), optionally the prior rollout, and the
//! TD term; windows walk through the clips carrying the GRU state (stateful truncated BPTT).

use super::checkpoint::{Resumed, exported};
use super::ema::Ema;
use super::log::Log;
use super::optim::{adam, cosine_lr, descend};
use super::prepared::WindowWalk;
use super::select::Scored;
use super::{Ctx, delta_std, moments};
use crate::config::DynamicsConfig;
use crate::nets::{Tensors, tensor2, values};
use crate::stages::{Dynamics, gaussian, kl};
use burn::prelude::*;
use rand_core::Rng;
use rand_pcg::Pcg32;
use std::time::Instant;

/// `n` standard normals from `rng` (the runtime's Box–Muller sampler).
fn normals(rng: &mut Pcg32, n: usize) -> Vec<f32> {
    let mut v = vec![0.0; n];
    dfn::generator::fill_normal(rng, &mut v);
    v
}

/// `mean_b |e_b * w|²`: the squared error `e` `[B, D]` weighted per dimension by `w` `[1, D]`,
/// summed over dimensions and averaged over the batch.
fn weighted_sq(e: Tensor<2>, w: &Tensor<2>) -> Tensor<1> {
    (e * w.clone()).powi_scalar(2).sum_dim(1).mean()
}

/// What the TD term reads of every frame of a window.
struct Trace {
    /// The top GRU layer h_t.
    hs: Vec<Tensor<2>>,
    /// The posterior sample s_t.
    ss: Vec<Tensor<2>>,
    /// Mean and log-sigma of q(s_t | h, z, m).
    qs: Vec<(Tensor<2>, Tensor<2>)>,
}

/// A new dynamics model, its weights drawn from the device's generator.
pub(super) fn new_model(cx: &Ctx) -> Dynamics {
    Dynamics::new(cx.c, cx.control.map_or(0, |k| k.len()), cx.ad)
}

/// What the stage reports at its checkpoints.
pub(super) struct Watch<'a> {
    /// Rollout health of the networks of the run named so at a step (warnings on stderr).
    pub monitor: &'a (dyn Fn(&str, usize, &Tensors) + Sync),
    /// With selection (`docs/training.md`): from this step on, the score of the networks.
    pub score: Option<(usize, Scorer<'a>)>,
}

/// The score of a checkpoint's networks (`docs/training.md`, "Selection").
/// Its arguments: the step and the networks.
pub(super) type Scorer<'a> = &'a (dyn Fn(usize, &Tensors) -> Result<f64, String> + Sync);

/// Train (or resume, or take from the init model) the dynamics `model` on the latent frames
/// `z_all` and future summaries `m_all` of every training frame, its checkpoints and log
/// named `name`; its tensors (with selection, those of the best-scored checkpoint) and their
/// score.
pub(super) fn stage(
    cx: &Ctx,
    name: &str,
    mut model: Dynamics,
    z_all: &[f32],
    m_all: &[f32],
    rng: &mut Pcg32,
    watch: &Watch,
) -> Result<(Tensors, Option<Scored>), String> {
    let (c, p, ad) = (cx.c, cx.p, cx.ad);
    let d = &c.dims;
    let dc = &c.dynamics;
    let ctl = cx.control;
    let mut ema = dc.ema.map(Ema::new).transpose()?;
    let best_name = format!("{name}-best");
    let start = match cx.run.resume(name, cx.resume, |t| {
        if let Some(e) = &mut ema {
            e.restore(t);
        }
        model.import(t, ad)
    })? {
        Some(Resumed::Finished(t)) => {
            return Ok((t, cx.run.scored(&best_name).map(|(s, _)| s)));
        }
        Some(Resumed::At(step)) => step,
        None => {
            if let Some(t) = cx.init {
                model.import(t, ad)?;
                if dc.stage.steps == 0 {
                    eprintln!("[{name}] 0 steps: the init model's dynamics");
                    return Ok((exported(|o| model.export(o)), None));
                }
                eprintln!("[{name}] fine-tuning the init model's dynamics");
            }
            0
        }
    };
    // The best-scored checkpoint so far (kept on disk for a resumed run).
    let mut best: Option<(Scored, Tensors)> = match start {
        0 => {
            cx.run.remove(&best_name);
            None
        }
        _ => cx.run.scored(&best_name),
    };
    let mut consider = |step: usize, t: &Tensors| {
        let Some((from, score)) = watch.score else {
            return;
        };
        if step < from {
            return;
        }
        let s = match score(step, t) {
            Ok(v) => Scored { step, score: v },
            Err(e) => {
                eprintln!("\nwarning: [{name}] step {step}: not scored: {e}");
                return;
            }
        };
        eprintln!("\n[{name}] step {step}: selection score {:.2}", s.score);
        if s.beats(best.as_ref().map(|b| &b.0)) {
            cx.run.save_scored(&best_name, c, t, s);
            best = Some((s, t.clone()));
        }
    };
    let zd = d.z_pose + d.z_vel;
    let (_, zstd) = moments(z_all, zd);
    let (_, mstd) = moments(m_all, d.m);
    let zw = tensor2(
        zstd.iter().map(|s| 1.0 / (s * dc.z_sigma)).collect(),
        [1, zd],
        ad,
    );
    let mw = tensor2(
        mstd.iter().map(|s| 1.0 / (s * dc.m_sigma)).collect(),
        [1, d.m],
        ad,
    );
    let dzw = dc.dz_sigma.map(|sig| {
        let dstd = delta_std(z_all, zd, &p.clips);
        tensor2(dstd.iter().map(|s| 1.0 / (s * sig)).collect(), [1, zd], ad)
    });
    let mut optim = adam(c);
    let mut log = Log::new(
        &cx.run.dir.join(format!("loss_{name}.csv")),
        "step,loss,nll_z,nll_m,kl_s,kl_f,td,beta,nll_dz,nll_prior,nll_rollout",
        start > 0,
    )?;
    let t0 = Instant::now();
    let steps = dc.stage.steps;
    let stop = dc.stop_after.unwrap_or(steps).min(steps);
    let b = dc.stage.batch;
    let tw = dc.window;
    let clamp = c.log_sigma_clamp;
    let fb_s = dc.free_bits * d.s as f32;
    let fb_f = dc.free_bits * d.f as f32;
    let mut walk = WindowWalk::new(p, rng, b, tw);
    // The GRU state each row carries (detached) into its next window, per layer `[b * h]`.
    let mut carry: Vec<Vec<f32>> = vec![vec![0.0; b * d.h]; d.h_layers];
    for step in start..stop {
        let starts = walk.starts();
        // Per row, the control groups it keeps for this window (docs/control.md: dropout).
        let keeps: Vec<[bool; 3]> = match ctl {
            Some(k) => (0..b).map(|_| k.keep(rng)).collect(),
            None => Vec::new(),
        };
        let control_at = |t: usize| -> Option<Tensor<2>> {
            let k = ctl?;
            let n = k.len();
            let mut v = vec![0.0f32; b * n];
            for (row, (&s, keep)) in starts.iter().zip(&keeps).enumerate() {
                k.encode(s + t, *keep, &mut v[row * n..(row + 1) * n]);
            }
            Some(tensor2(v, [b, n], ad))
        };
        let gather = |src: &[f32], w: usize, t: usize| -> Tensor<2> {
            let v: Vec<f32> = starts
                .iter()
                .flat_map(|&s| src[(s + t) * w..(s + t + 1) * w].iter().copied())
                .collect();
            tensor2(v, [b, w], ad)
        };
        let mut h: Vec<Tensor<2>> = carry
            .iter()
            .map(|v| tensor2(v.clone(), [b, d.h], ad))
            .collect();
        let mut nll_z = Tensor::<1>::zeros([1], ad);
        let mut nll_m = Tensor::<1>::zeros([1], ad);
        let mut nll_dz = Tensor::<1>::zeros([1], ad);
        let mut nll_p = Tensor::<1>::zeros([1], ad);
        let mut prev_z: Option<(Tensor<2>, Tensor<2>)> = None;
        let mut kl_s_sum = Tensor::<1>::zeros([1], ad);
        let mut kl_f_sum = Tensor::<1>::zeros([1], ad);
        let mut kl_s_raw = 0.0f64;
        let mut kl_f_raw = 0.0f64;
        let mut trace = Trace {
            hs: Vec::with_capacity(tw),
            ss: Vec::with_capacity(tw),
            qs: Vec::with_capacity(tw),
        };
        let rollout = dc
            .prior_rollout
            .filter(|&(_, k)| k > 0 && k <= tw)
            .map(|(w, k)| (w, k, (rng.next_u32() as usize) % (tw - k + 1)));
        let mut h_t0: Option<Vec<Tensor<2>>> = None;
        for t in 0..tw {
            if rollout.is_some_and(|r| r.2 == t) {
                h_t0 = Some(h.clone());
            }
            let z = gather(z_all, zd, t);
            let m = gather(m_all, d.m, t);
            let ht = h[d.h_layers - 1].clone();
            let ct = control_at(t);
            let (mpf, lpf) = gaussian(model.prior_f_stats(ht.clone(), ct.as_ref()), clamp);
            let (mqf, lqf) = gaussian(
                model.post_f_stats(ht.clone(), m.clone(), ct.as_ref()),
                clamp,
            );
            let ef = tensor2(normals(rng, b * d.f), [b, d.f], ad);
            let f = mqf.clone() + lqf.clone().exp() * ef;
            let mh = model
                .m_net
                .forward(Tensor::cat(vec![f.clone(), ht.clone()], 1));
            nll_m = nll_m + weighted_sq(mh - m.clone(), &mw) * 0.5;
            if dc.prior_path.is_some() {
                // The runtime's generation path from the same h, on the priors' own samples.
                let ef = tensor2(normals(rng, b * d.f), [b, d.f], ad);
                let fp = mpf.clone() + lpf.clone().exp() * ef;
                let mp = model.m_net.forward(Tensor::cat(vec![fp, ht.clone()], 1));
                let (mps, lps) = gaussian(
                    model
                        .prior_s
                        .forward(Tensor::cat(vec![ht.clone(), mp.clone()], 1)),
                    clamp,
                );
                let es = tensor2(normals(rng, b * d.s), [b, d.s], ad);
                let sp = mps + lps.exp() * es;
                let zp = model.z_net.forward(Tensor::cat(vec![sp, ht.clone()], 1));
                nll_p = nll_p
                    + weighted_sq(mp - m.clone(), &mw) * 0.5
                    + weighted_sq(zp - z.clone(), &zw) * 0.5;
            }
            let (mps, lps) = gaussian(
                model
                    .prior_s
                    .forward(Tensor::cat(vec![ht.clone(), m.clone()], 1)),
                clamp,
            );
            let (mqs, lqs) = gaussian(
                model
                    .post_s
                    .forward(Tensor::cat(vec![ht.clone(), z.clone(), m], 1)),
                clamp,
            );
            let es = tensor2(normals(rng, b * d.s), [b, d.s], ad);
            let s = mqs.clone() + lqs.clone().exp() * es;
            let zh = model
                .z_net
                .forward(Tensor::cat(vec![s.clone(), ht.clone()], 1));
            nll_z = nll_z + weighted_sq(zh.clone() - z.clone(), &zw) * 0.5;
            if let Some(w) = &dzw {
                if let Some((zh0, z0)) = prev_z.take() {
                    let e = (zh.clone() - zh0) - (z.clone() - z0);
                    nll_dz = nll_dz + weighted_sq(e, w) * 0.5;
                }
                prev_z = Some((zh, z));
            }
            let ks = kl(mqs.clone(), lqs.clone(), mps, lps).mean();
            let kf = kl(mqf, lqf, mpf, lpf).mean();
            kl_s_raw += values(ks.clone())[0] as f64;
            kl_f_raw += values(kf.clone())[0] as f64;
            kl_s_sum = kl_s_sum + ks.clamp_min(fb_s);
            kl_f_sum = kl_f_sum + kf.clamp_min(fb_f);
            trace.hs.push(ht);
            trace.ss.push(s.clone());
            trace.qs.push((mqs, lqs));
            h = model.step_gru(&h, Tensor::cat(vec![s, f], 1));
        }
        for (l, hl) in h.iter().enumerate() {
            carry[l] = values(hl.clone());
        }
        // Prior rollout from the state at t0: the generation path on its own samples.
        let mut nll_r = Tensor::<1>::zeros([1], ad);
        if let (Some((_, k, t0)), Some(mut hr)) = (rollout, h_t0) {
            // At the noise scales the model will stream with (the plain prior if none is set).
            let sm = c.sampling.unwrap_or(dfn::model::Sampling::PRIOR);
            let free = c.control.as_ref().and_then(|k| k.free_sampling);
            let by_mode = match free {
                Some(fs) if dc.rollout_by_mode && !keeps.is_empty() => {
                    Some(row_scales(&keeps, sm, fs))
                }
                _ => None,
            };
            let scale = [sm.future, sm.current];
            for step_k in 0..k {
                let (ef, es, scale) = match &by_mode {
                    // Each row's noise pre-scaled by its mode's scales.
                    Some((rf, rs)) => (
                        tensor2(scaled_normals(rng, rf, d.f), [b, d.f], ad),
                        tensor2(scaled_normals(rng, rs, d.s), [b, d.s], ad),
                        [1.0, 1.0],
                    ),
                    None => (
                        tensor2(normals(rng, b * d.f), [b, d.f], ad),
                        tensor2(normals(rng, b * d.s), [b, d.s], ad),
                        scale,
                    ),
                };
                let cr = control_at(t0 + step_k);
                let (h2, _, _, zr) = model.generate_step(&hr, ef, es, scale, clamp, cr.as_ref());
                nll_r = nll_r
                    + weighted_sq(zr - gather(z_all, zd, t0 + step_k), &zw) * (0.5 / k as f32);
                hr = h2;
            }
        }
        walk.advance(p, rng, |i| {
            for l in carry.iter_mut() {
                l[i * d.h..(i + 1) * d.h].fill(0.0);
            }
        });
        let td = td_term(&model, &trace, dc, clamp, rng, ad);
        let beta = ((step + 1) as f32 / dc.kl_warmup.max(1) as f32).min(1.0);
        let tf = tw as f32;
        let loss = (nll_z.clone() + nll_m.clone() + nll_dz.clone()) / tf
            + (kl_s_sum + kl_f_sum) * (beta / tf)
            + td.clone() * dc.td_weight
            + nll_p.clone() * (dc.prior_path.unwrap_or(0.0) / tf)
            + nll_r.clone() * rollout.map_or(0.0, |r| r.0);
        let lv;
        (model, lv) = descend(&mut optim, model, loss, cosine_lr(dc.stage.lr, step, steps));
        if let Some(e) = &mut ema {
            e.update(step, exported(|o| model.export(o)));
        }
        log.report(name, step, steps, t0, || {
            vec![
                step as f64,
                lv,
                values(nll_z)[0] as f64 / tf as f64,
                values(nll_m)[0] as f64 / tf as f64,
                kl_s_raw / tf as f64,
                kl_f_raw / tf as f64,
                values(td)[0] as f64,
                beta as f64,
                values(nll_dz)[0] as f64 / tf as f64,
                values(nll_p)[0] as f64 / tf as f64,
                values(nll_r)[0] as f64,
            ]
        });
        cx.run.checkpoint_after(name, c, step, stop, || {
            let t = exported(|o| model.export(o));
            // The average, when there is one, is what the stage will export: monitor it.
            let watched = ema.as_ref().and_then(Ema::average).unwrap_or(&t);
            (watch.monitor)(name, step + 1, watched);
            consider(step + 1, watched);
            match &ema {
                Some(e) => e.checkpoint(t),
                None => t,
            }
        });
    }
    let live = exported(|o| model.export(o));
    let mut out = match ema.as_ref().and_then(Ema::average) {
        Some(avg) => avg.clone(),
        None => live.clone(),
    };
    if stop == steps {
        consider(steps, &out);
    }
    let mut scored = None;
    if let Some((s, t)) = best.filter(|_| stop == steps) {
        if s.step != steps {
            eprintln!(
                "[{name}] exporting step {} (score {:.2}), not the last",
                s.step, s.score
            );
        }
        out = t;
        scored = Some(s);
    }
    // A finished stage keeps what it exports; one stopped early keeps the live weights (and
    // the average) to resume from.
    let ck = match &ema {
        _ if stop == steps => out.clone(),
        Some(e) => e.checkpoint(live),
        None => live,
    };
    cx.run.save(name, c, &ck, stop, stop == steps);
    Ok((out, scored))
}

/// The TD term (TD-VAE style, `docs/dfn-model.md` §5.4) of one window, on the pairs
/// `(t1, t1 + dt)` for a random skip `dt` in `1..=td_max_skip`, all t1 batched together: the
/// KL of the smoothing posterior q(s_t1 | s_t2, h_t1, h_t2) to the filtering posterior
/// q(s_t1 | h, z, m), plus the NLL of s_t2 under the skip predictor p(s_t2 | s_t1, dt) at a
/// sample of the smoothing posterior.
fn td_term(
    model: &Dynamics,
    trace: &Trace,
    dc: &DynamicsConfig,
    clamp: [f32; 2],
    rng: &mut Pcg32,
    ad: &Device,
) -> Tensor<1> {
    let (hs, ss, qs) = (&trace.hs, &trace.ss, &trace.qs);
    let tw = hs.len();
    let [b, s_dim] = ss[0].dims();
    let dt = 1 + (rng.next_u32() as usize) % dc.td_max_skip.max(1);
    let n = tw - dt;
    let cat_t = |v: &[Tensor<2>], off: usize| -> Tensor<2> {
        Tensor::cat((0..n).map(|t| v[t + off].clone()).collect(), 0)
    };
    let s2 = cat_t(ss, dt);
    let (h1, h2) = (cat_t(hs, 0), cat_t(hs, dt));
    let (mq1, lq1) = (
        Tensor::cat((0..n).map(|t| qs[t].0.clone()).collect(), 0),
        Tensor::cat((0..n).map(|t| qs[t].1.clone()).collect(), 0),
    );
    let (mtd, ltd) = gaussian(
        model.td_q.forward(Tensor::cat(vec![s2.clone(), h1, h2], 1)),
        clamp,
    );
    let e = tensor2(normals(rng, n * b * s_dim), [n * b, s_dim], ad);
    let s1 = mtd.clone() + ltd.clone().exp() * e;
    let td_kl = kl(mtd, ltd, mq1, lq1).mean();
    let dtt = Tensor::<2>::ones([n * b, 1], ad) * (dt as f32 / dc.td_max_skip.max(1) as f32);
    let (mk, lk) = gaussian(model.td_skip.forward(Tensor::cat(vec![s1, dtt], 1)), clamp);
    let td_nll = (((s2 - mk) / lk.clone().exp()).powi_scalar(2) * 0.5 + lk)
        .sum_dim(1)
        .mean();
    td_kl + td_nll
}

/// Per-row noise scales `(future, current)` of a rollout by mode: rows that keep the velocity
/// or turn group (directed) at `directed`, the others at `free`.
fn row_scales(
    keeps: &[[bool; 3]],
    directed: dfn::model::Sampling,
    free: dfn::model::Sampling,
) -> (Vec<f32>, Vec<f32>) {
    keeps
        .iter()
        .map(|k| {
            let sm = if k[1] || k[2] { directed } else { free };
            (sm.future, sm.current)
        })
        .unzip()
}

/// `rows.len() * w` standard normals, row `i` multiplied by `rows[i]`.
fn scaled_normals(rng: &mut Pcg32, rows: &[f32], w: usize) -> Vec<f32> {
    let mut v = normals(rng, rows.len() * w);
    for (chunk, &k) in v.chunks_mut(w).zip(rows) {
        chunk.iter_mut().for_each(|x| *x *= k);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use dfn::model::Sampling;

    #[test]
    fn rows_roll_at_their_mode_scales() {
        let directed = Sampling {
            future: 0.8,
            current: 0.0,
        };
        let keeps = [
            [true, true, false],
            [true, false, false],
            [false, false, true],
            [false; 3],
        ];
        let (f, c) = row_scales(&keeps, directed, Sampling::PRIOR);
        assert_eq!(f, [0.8, 1.0, 0.8, 1.0]);
        assert_eq!(c, [0.0, 1.0, 0.0, 1.0]);
        let mut a = Pcg32::new(1, 2);
        let mut b = a.clone();
        let v = scaled_normals(&mut a, &[2.0, 0.0], 3);
        let n = normals(&mut b, 6);
        assert_eq!(&v[..3], &[n[0] * 2.0, n[1] * 2.0, n[2] * 2.0]);
        assert_eq!(&v[3..], &[0.0; 3]);
    }
}

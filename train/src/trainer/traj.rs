//! The training loop of stage 2, the trajectory seq2seq (`docs/dfn-model.md` §5.2), on the
//! frozen auto-encoder: latent MSE of the unrolled z' (in units of z's std) + `smooth_weight` ×
//! the joint-velocity error of the decoded poses; then the future summary m of every training
//! frame through the frozen encoder.

use super::checkpoint::{Resumed, exported};
use super::log::Log;
use super::optim::{adam, cosine_lr, descend};
use super::{Ctx, Prepared, moments};
use crate::config::TrainConfig;
use crate::nets::{Tensors, tensor2, values};
use crate::stages::{DataConsts, PoseAe, Traj};
use burn::module::Module;
use burn::prelude::*;
use rand_pcg::Pcg32;
use std::time::Instant;

/// Train (or resume, or take from the init model) the seq2seq on the latent frames `z_all`
/// of the auto-encoder `ae_t`; its tensors (only the encoder's when taken unchanged from an
/// init model, which holds no decoder).
pub(super) fn stage(
    cx: &Ctx,
    k: &DataConsts,
    ae_t: &Tensors,
    z_all: &[f32],
    rng: &mut Pcg32,
) -> Result<Tensors, String> {
    let (c, p, ad) = (cx.c, cx.p, cx.ad);
    let mut model = Traj::new(c, ad);
    let mut ae = PoseAe::new(c, k.joints, ad);
    ae.import(ae_t, ad)?;
    let ae = ae.no_grad();
    let load = |m: &mut Traj, t: &Tensors| -> Result<(), String> {
        m.enc.import("traj_enc", t, ad)?;
        m.import_decoder(t, ad)
    };
    let start = match cx.run.resume("traj", cx.resume, |t| load(&mut model, t))? {
        Some(Resumed::Finished(t)) => return Ok(t),
        Some(Resumed::At(step)) => step,
        None => {
            if let Some(t) = cx.init {
                model.enc.import("traj_enc", t, ad)?;
                if c.traj.steps == 0 {
                    // An exported model holds only the encoder, the one part used downstream.
                    eprintln!("[traj] 0 steps: the init model's trajectory encoder");
                    return Ok(exported(|o| model.enc.export("traj_enc", o)));
                }
                model.import_decoder(t, ad)?;
            }
            0
        }
    };
    let zd = c.dims.z_pose + c.dims.z_vel;
    let (_, zstd) = moments(z_all, zd);
    let zstd_t = tensor2(zstd.clone(), [1, zd], ad);
    let hz = c.dims.horizon;
    let j = k.joints;
    let fd = 3 * j + 4;
    let mut optim = adam(c);
    let mut log = Log::new(
        &cx.run.dir.join("loss_traj.csv"),
        "step,loss,latent,smooth",
        start > 0,
    )?;
    let t0 = Instant::now();
    let steps = c.traj.steps;
    let b = c.traj.batch;
    for step in start..steps {
        let starts: Vec<usize> = (0..b).map(|_| p.sample(rng, hz + 1)).collect();
        let zs: Vec<Tensor<2>> = (0..=hz)
            .map(|kk| {
                let v: Vec<f32> = starts
                    .iter()
                    .flat_map(|&s| z_all[(s + kk) * zd..(s + kk + 1) * zd].iter().copied())
                    .collect();
                tensor2(v, [b, zd], ad)
            })
            .collect();
        // Data positions (normalised feature units) of frames t .. t+H.
        let pos: Vec<Tensor<2>> = (0..=hz)
            .map(|kk| {
                let v: Vec<f32> = starts
                    .iter()
                    .flat_map(|&s| {
                        p.feats[(s + kk) * fd..(s + kk) * fd + 3 * j]
                            .iter()
                            .copied()
                    })
                    .collect();
                tensor2(v, [b, 3 * j], ad)
            })
            .collect();
        let m = model.encode(&zs, None);
        let dec = model.decode(zs[0].clone(), m, hz);
        let mut latent = Tensor::<1>::zeros([1], ad);
        let mut smooth = Tensor::<1>::zeros([1], ad);
        let (_, x0) = ae.decode(zs[0].clone(), c.dims.z_pose, k);
        let mut prev = x0.narrow(1, 0, 3 * j);
        for (kk, zh) in dec.iter().enumerate() {
            latent = latent
                + ((zh.clone() - zs[kk + 1].clone()) / zstd_t.clone())
                    .powi_scalar(2)
                    .mean();
            let (_, xh) = ae.decode(zh.clone(), c.dims.z_pose, k);
            let ph = xh.narrow(1, 0, 3 * j);
            let vh = ph.clone() - prev;
            let vd = pos[kk + 1].clone() - pos[kk].clone();
            smooth = smooth + (vh - vd).powi_scalar(2).mean();
            prev = ph;
        }
        let latent = latent / hz as f32;
        let smooth = smooth / hz as f32;
        let loss = latent.clone() + smooth.clone() * c.smooth_weight;
        let lv;
        (model, lv) = descend(&mut optim, model, loss, cosine_lr(c.traj.lr, step, steps));
        log.report("traj", step, steps, t0, || {
            vec![
                step as f64,
                lv,
                values(latent)[0] as f64,
                values(smooth)[0] as f64,
            ]
        });
        cx.run
            .checkpoint_after("traj", c, step, steps, || exported(|o| model.export(o)));
    }
    let t = exported(|o| model.export(o));
    cx.run.save("traj", c, &t, steps, true);
    Ok(t)
}

/// m_t of every training frame: the frozen trajectory encoder over z_t .. z_{min(t+H, end)},
/// exactly as the runtime's priming computes it.
pub(super) fn future_all(
    traj: &Traj,
    p: &Prepared,
    z: &[f32],
    dev: &Device,
    c: &TrainConfig,
) -> Vec<f32> {
    let zd = c.dims.z_pose + c.dims.z_vel;
    let hz = c.dims.horizon;
    let mut out = vec![0.0; p.frames() * c.dims.m];
    for &(start, len, _) in &p.clips {
        let mut zs = Vec::with_capacity(hz + 1);
        let mut masks = Vec::with_capacity(hz + 1);
        for k in 0..=hz {
            let mut v = Vec::with_capacity(len * zd);
            let mut m = Vec::with_capacity(len);
            for t in 0..len {
                let f = start + (t + k).min(len - 1);
                v.extend_from_slice(&z[f * zd..(f + 1) * zd]);
                m.push(if t + k < len { 1.0 } else { 0.0 });
            }
            zs.push(tensor2(v, [len, zd], dev));
            masks.push(tensor2(m, [len, 1], dev));
        }
        let m = values(traj.encode(&zs, Some(&masks)));
        out[start * c.dims.m..(start + len) * c.dims.m].copy_from_slice(&m);
    }
    out
}

//! The training loop of stage 1, the pose auto-encoder (`docs/dfn-model.md` §5.1): batches of
//! single frames, loss = feature MSE after FK + `quat_weight` × quaternion loss; then the
//! latent frames z of every training frame through the frozen encoder.

use super::checkpoint::{Resumed, exported};
use super::log::Log;
use super::optim::{adam, cosine_lr, descend};
use super::{Ctx, Prepared};
use crate::config::TrainConfig;
use crate::nets::{Tensors, tensor2, values};
use crate::stages::{DataConsts, PoseAe};
use burn::prelude::*;
use rand_pcg::Pcg32;
use std::time::Instant;

/// A batch of `b` class-balanced random frames: normalised features `[b, F]` and quaternion
/// targets `[b, J, 4]`.
fn batch(
    p: &Prepared,
    rng: &mut Pcg32,
    b: usize,
    j: usize,
    dev: &Device,
) -> (Tensor<2>, Tensor<3>) {
    let fd = 3 * j + 4;
    let mut x = Vec::with_capacity(b * fd);
    let mut q = Vec::with_capacity(b * 4 * j);
    for _ in 0..b {
        let f = p.sample(rng, 1);
        x.extend_from_slice(&p.feats[f * fd..(f + 1) * fd]);
        q.extend_from_slice(&p.quats[f * 4 * j..(f + 1) * 4 * j]);
    }
    (
        tensor2(x, [b, fd], dev),
        Tensor::from_data(TensorData::new(q, [b, j, 4]), dev),
    )
}

/// Train (or resume, or take from the init model) the auto-encoder; its tensors.
pub(super) fn stage(cx: &Ctx, k: &DataConsts, rng: &mut Pcg32) -> Result<Tensors, String> {
    let (c, ad) = (cx.c, cx.ad);
    let j = k.joints;
    let mut model = PoseAe::new(c, j, ad);
    let start = match cx.run.resume("ae", cx.resume, |t| model.import(t, ad))? {
        Some(Resumed::Finished(t)) => return Ok(t),
        Some(Resumed::At(step)) => step,
        None => {
            if let Some(t) = cx.init {
                model.import(t, ad)?;
                if c.ae.steps == 0 {
                    eprintln!("[ae] 0 steps: the init model's auto-encoder");
                    return Ok(exported(|o| model.export(o)));
                }
            }
            0
        }
    };
    let mut optim = adam(c);
    let mut log = Log::new(
        &cx.run.dir.join("loss_ae.csv"),
        "step,loss,recon,quat",
        start > 0,
    )?;
    let t0 = Instant::now();
    let zp = c.dims.z_pose;
    let steps = c.ae.steps;
    for step in start..steps {
        let (x, q) = batch(cx.p, rng, c.ae.batch, j, ad);
        let z = model.enc.forward(x.clone());
        let (qh, xh) = model.decode(z, zp, k);
        let recon = (xh - x).powi_scalar(2).mean();
        let dot = (qh * q).sum_dim(2);
        let quat = (dot.powi_scalar(2).neg() + 1.0).mean();
        let loss = recon.clone() + quat.clone() * c.quat_weight;
        let lv;
        (model, lv) = descend(&mut optim, model, loss, cosine_lr(c.ae.lr, step, steps));
        log.report("ae", step, steps, t0, || {
            vec![
                step as f64,
                lv,
                values(recon)[0] as f64,
                values(quat)[0] as f64,
            ]
        });
        cx.run
            .checkpoint_after("ae", c, step, steps, || exported(|o| model.export(o)));
    }
    let t = exported(|o| model.export(o));
    cx.run.save("ae", c, &t, steps, true);
    Ok(t)
}

/// z of every training frame (frozen encoder, inference).
pub(super) fn encode_all(ae: &PoseAe, p: &Prepared, dev: &Device, c: &TrainConfig) -> Vec<f32> {
    let fd = p.feats.len() / p.frames().max(1);
    let n = p.frames();
    let zd = c.dims.z_pose + c.dims.z_vel;
    let mut out = Vec::with_capacity(n * zd);
    for chunk in p.feats.chunks(4096 * fd) {
        let b = chunk.len() / fd;
        out.extend(values(ae.enc.forward(tensor2(
            chunk.to_vec(),
            [b, fd],
            dev,
        ))));
    }
    out
}

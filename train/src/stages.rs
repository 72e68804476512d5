//! The three trainable models of the DFN (dfn-model.md §2-§4) and their losses.

use crate::config::TrainConfig;
use crate::nets::{Fk, Gru, Mlp, Tensors};
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

/// Stage 1: the pose auto-encoder.
#[derive(Module, Debug)]
pub struct PoseAe {
    /// PoseEnc: feature -> z.
    pub enc: Mlp,
    /// Quaternion head: z_pose -> 4J.
    pub dec_quat: Mlp,
    /// Velocity head: z_vel -> 4 (normalised root values).
    pub dec_vel: Mlp,
}

/// Constants of the data: normalisation and the FK skeleton.
#[derive(Clone, Debug)]
pub struct DataConsts {
    /// FK on the canonical skeleton.
    pub fk: Fk,
    /// Feature mean `[1, F]`.
    pub mean: Tensor<2>,
    /// Feature std `[1, F]`.
    pub std: Tensor<2>,
    /// Joints.
    pub joints: usize,
}

impl PoseAe {
    /// A new auto-encoder.
    pub fn new(c: &TrainConfig, joints: usize, device: &Device) -> PoseAe {
        let d = &c.dims;
        let h = &c.hidden;
        let feature = 3 * joints + 4;
        PoseAe {
            enc: Mlp::new(feature, &h.pose_enc, d.z_pose + d.z_vel, device),
            dec_quat: Mlp::new(d.z_pose, &h.dec_quat, 4 * joints, device),
            dec_vel: Mlp::new(d.z_vel, &h.dec_vel, 4, device),
        }
    }

    /// Decode z `[B, Z]` into unit quaternions `[B, J, 4]` and normalised features `[B, F]`
    /// (positions by FK, root values from the velocity head).
    pub fn decode(&self, z: Tensor<2>, zp: usize, k: &DataConsts) -> (Tensor<3>, Tensor<2>) {
        let [b, zd] = z.dims();
        let j = k.joints;
        let q = Fk::normalise(self.dec_quat.forward(z.clone().narrow(1, 0, zp)), j);
        let root = self.dec_vel.forward(z.narrow(1, zp, zd - zp)); // normalised
        let hs = k.std.clone().narrow(1, 3 * j + 3, 1);
        let hm = k.mean.clone().narrow(1, 3 * j + 3, 1);
        let height = root.clone().narrow(1, 3, 1) * hs + hm;
        let pos = k.fk.positions(q.clone(), height);
        let pos_n = (pos - k.mean.clone().narrow(1, 0, 3 * j)) / k.std.clone().narrow(1, 0, 3 * j);
        let _ = b;
        (q, Tensor::cat(vec![pos_n, root], 1))
    }

    /// Export as `pose_enc`, `dec_quat`, `dec_vel`.
    pub fn export(&self, out: &mut Tensors) {
        self.enc.export("pose_enc", out);
        self.dec_quat.export("dec_quat", out);
        self.dec_vel.export("dec_vel", out);
    }

    /// Import.
    pub fn import(&mut self, t: &Tensors, device: &Device) -> Result<(), String> {
        self.enc.import("pose_enc", t, device)?;
        self.dec_quat.import("dec_quat", t, device)?;
        self.dec_vel.import("dec_vel", t, device)
    }
}

/// Stage 2: the trajectory seq2seq.
#[derive(Module, Debug)]
pub struct Traj {
    /// Encoder GRU: z -> m.
    pub enc: Gru,
    /// Decoder GRU: [z_prev, m] with state initialised to m.
    pub dec: Gru,
    /// Decoder readout: hidden -> z.
    pub out: Linear,
}

impl Traj {
    /// A new seq2seq.
    pub fn new(c: &TrainConfig, device: &Device) -> Traj {
        let d = &c.dims;
        let z = d.z_pose + d.z_vel;
        Traj {
            enc: Gru::new(z, d.m, device),
            dec: Gru::new(z + d.m, d.m, device),
            out: LinearConfig::new(d.m, z).init(device),
        }
    }

    /// Import the decoder GRU (`traj_dec`) and its readout (`traj_out`), the training-only half
    /// that exported models do not hold.
    pub fn import_decoder(&mut self, t: &Tensors, device: &Device) -> Result<(), String> {
        self.dec.import("traj_dec", t, device)?;
        let mut o = Mlp {
            layers: vec![self.out.clone()],
        };
        o.import("traj_out", t, device)?;
        self.out = o.layers.remove(0);
        Ok(())
    }

    /// m from latent frames `zs` (time order), zero initial state; `mask[k]` (`[B, 1]`, 0/1)
    /// stops the update for sequences shorter than `zs`.
    pub fn encode(&self, zs: &[Tensor<2>], mask: Option<&[Tensor<2>]>) -> Tensor<2> {
        let [b, _] = zs[0].dims();
        let device = zs[0].device();
        let mut h = Tensor::<2>::zeros([b, self.enc.hidden()], &device);
        for (k, z) in zs.iter().enumerate() {
            let n = self.enc.forward(z.clone(), h.clone());
            h = match mask {
                Some(m) => h.clone() + (n - h) * m[k].clone(),
                None => n,
            };
        }
        h
    }

    /// Decode `steps` latent frames from z_t and m (feeding back its own predictions).
    pub fn decode(&self, z0: Tensor<2>, m: Tensor<2>, steps: usize) -> Vec<Tensor<2>> {
        let mut h = m.clone();
        let mut prev = z0;
        let mut out = Vec::with_capacity(steps);
        for _ in 0..steps {
            h = self.dec.forward(Tensor::cat(vec![prev, m.clone()], 1), h);
            prev = self.out.forward(h.clone());
            out.push(prev.clone());
        }
        out
    }
}

/// Stage 3: the dynamics model (stochastic latent RNN) with the TD networks.
#[derive(Module, Debug)]
pub struct Dynamics {
    /// GRU layers.
    pub gru: Vec<Gru>,
    /// p(f | h).
    pub prior_f: Mlp,
    /// m = M(f, h).
    pub m_net: Mlp,
    /// p(s | h, m).
    pub prior_s: Mlp,
    /// z = Z(s, h).
    pub z_net: Mlp,
    /// q(s | h, z, m).
    pub post_s: Mlp,
    /// q(f | h, m).
    pub post_f: Mlp,
    /// TD smoothing posterior q(s_t1 | s_t2, h_t1, h_t2).
    pub td_q: Mlp,
    /// TD skip predictor p(s_t2 | s_t1, dt).
    pub td_skip: Mlp,
}

impl Dynamics {
    /// A new dynamics model.
    pub fn new(c: &TrainConfig, device: &Device) -> Dynamics {
        let d = &c.dims;
        let h = &c.hidden;
        let z = d.z_pose + d.z_vel;
        Dynamics {
            gru: (0..d.h_layers)
                .map(|l| Gru::new(if l == 0 { d.s + d.f } else { d.h }, d.h, device))
                .collect(),
            prior_f: Mlp::new(d.h, &h.prior_f, 2 * d.f, device),
            m_net: Mlp::new(d.f + d.h, &h.m_net, d.m, device),
            prior_s: Mlp::new(d.h + d.m, &h.prior_s, 2 * d.s, device),
            z_net: Mlp::new(d.s + d.h, &h.z_net, z, device),
            post_s: Mlp::new(d.h + z + d.m, &h.post_s, 2 * d.s, device),
            post_f: Mlp::new(d.h + d.m, &h.post_f, 2 * d.f, device),
            td_q: Mlp::new(d.s + 2 * d.h, &h.td_q, 2 * d.s, device),
            td_skip: Mlp::new(d.s + 1, &h.td_skip, 2 * d.s, device),
        }
    }

    /// Export the runtime networks (the TD networks are training-only but exported too, as
    /// `td_q` and `td_skip`, for resuming; the runtime ignores them).
    pub fn export(&self, out: &mut Tensors) {
        for (l, g) in self.gru.iter().enumerate() {
            g.export(&format!("dyn_gru.{l}"), out);
        }
        self.prior_f.export("prior_f", out);
        self.m_net.export("m_net", out);
        self.prior_s.export("prior_s", out);
        self.z_net.export("z_net", out);
        self.post_s.export("post_s", out);
        self.post_f.export("post_f", out);
        self.td_q.export("td_q", out);
        self.td_skip.export("td_skip", out);
    }

    /// Import.
    pub fn import(&mut self, t: &Tensors, device: &Device) -> Result<(), String> {
        for (l, g) in self.gru.iter_mut().enumerate() {
            g.import(&format!("dyn_gru.{l}"), t, device)?;
        }
        self.prior_f.import("prior_f", t, device)?;
        self.m_net.import("m_net", t, device)?;
        self.prior_s.import("prior_s", t, device)?;
        self.z_net.import("z_net", t, device)?;
        self.post_s.import("post_s", t, device)?;
        self.post_f.import("post_f", t, device)?;
        self.td_q.import("td_q", t, device)?;
        self.td_skip.import("td_skip", t, device)
    }

    /// Advance the GRU stack with input `x`.
    pub fn step_gru(&self, h: &[Tensor<2>], x: Tensor<2>) -> Vec<Tensor<2>> {
        let mut out: Vec<Tensor<2>> = Vec::with_capacity(h.len());
        for (l, g) in self.gru.iter().enumerate() {
            let input = if l == 0 {
                x.clone()
            } else {
                out[l - 1].clone()
            };
            out.push(g.forward(input, h[l].clone()));
        }
        out
    }
}

/// Split `[B, 2n]` into mean and clamped log-sigma.
pub fn gaussian(stats: Tensor<2>, clamp: [f32; 2]) -> (Tensor<2>, Tensor<2>) {
    let [_, w] = stats.dims();
    let n = w / 2;
    (
        stats.clone().narrow(1, 0, n),
        stats.narrow(1, n, n).clamp(clamp[0], clamp[1]),
    )
}

/// KL(q || p) of diagonal Gaussians given means and log-sigmas, summed over dims -> `[B, 1]`.
pub fn kl(mq: Tensor<2>, lq: Tensor<2>, mp: Tensor<2>, lp: Tensor<2>) -> Tensor<2> {
    let vq = (lq.clone() * 2.0).exp();
    let vp = (lp.clone() * 2.0).exp();
    (lp - lq + (vq + (mq - mp).powi_scalar(2)) / (vp * 2.0) - 0.5).sum_dim(1)
}

impl Dynamics {
    /// One generation step exactly as the runtime runs it (dfn-model.md §4): returns the new GRU
    /// state, f, s and z. `eps_f`, `eps_s` are the standard normals; `temperature` scales them.
    pub fn generate_step(
        &self,
        h: &[Tensor<2>],
        eps_f: Tensor<2>,
        eps_s: Tensor<2>,
        temperature: f32,
        clamp: [f32; 2],
    ) -> (Vec<Tensor<2>>, Tensor<2>, Tensor<2>, Tensor<2>) {
        let ht = h[h.len() - 1].clone();
        let (mf, lf) = gaussian(self.prior_f.forward(ht.clone()), clamp);
        let f = mf + lf.exp() * eps_f * temperature;
        let m = self
            .m_net
            .forward(Tensor::cat(vec![f.clone(), ht.clone()], 1));
        let (ms, ls) = gaussian(
            self.prior_s.forward(Tensor::cat(vec![ht.clone(), m], 1)),
            clamp,
        );
        let s = ms + ls.exp() * eps_s * temperature;
        let z = self.z_net.forward(Tensor::cat(vec![s.clone(), ht], 1));
        let h2 = self.step_gru(h, Tensor::cat(vec![s.clone(), f.clone()], 1));
        (h2, f, s, z)
    }
}

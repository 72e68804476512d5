//! Stage 2, the trajectory seq2seq (docs/dfn-model.md §3): a GRU encoder summarises the latent
//! frames z_t..z_{t+H} into the future code m_t; a GRU decoder unrolls them back from z_t and
//! m_t (training only: the runtime keeps the encoder).

use crate::config::TrainConfig;
use crate::nets::{Gru, Mlp, Tensors};
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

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

    /// Export everything a checkpoint holds: the encoder (`traj_enc`), the decoder GRU
    /// (`traj_dec`) and its readout (`traj_out`).
    pub fn export(&self, out: &mut Tensors) {
        self.enc.export("traj_enc", out);
        self.dec.export("traj_dec", out);
        Mlp {
            layers: vec![self.out.clone()],
        }
        .export("traj_out", out);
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

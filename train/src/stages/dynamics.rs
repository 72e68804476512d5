//! Stage 3, the dynamics model (docs/dfn-model.md §4): the stochastic latent RNN (priors,
//! posteriors, the m and z networks, the GRU stack) and the TD networks of its training-only
//! temporal-difference term.

use super::gaussian::gaussian;
use crate::config::TrainConfig;
use crate::nets::{Gru, Mlp, Tensors};
use burn::module::Module;
use burn::prelude::*;

/// Stage 3: the dynamics model (stochastic latent RNN) with the TD networks.
#[derive(Module, Debug)]
pub struct Dynamics {
    /// GRU layers.
    pub gru: Vec<Gru>,
    /// p(f | h, c) (c: the control vector, absent for a model without control).
    pub prior_f: Mlp,
    /// m = M(f, h).
    pub m_net: Mlp,
    /// p(s | h, m).
    pub prior_s: Mlp,
    /// z = Z(s, h).
    pub z_net: Mlp,
    /// q(s | h, z, m).
    pub post_s: Mlp,
    /// q(f | h, m, c).
    pub post_f: Mlp,
    /// TD smoothing posterior q(s_t1 | s_t2, h_t1, h_t2).
    pub td_q: Mlp,
    /// TD skip predictor p(s_t2 | s_t1, dt).
    pub td_skip: Mlp,
}

impl Dynamics {
    /// A new dynamics model whose future prior and posterior take a control vector of
    /// `control` values (0: no control; `docs/control.md`).
    pub fn new(c: &TrainConfig, control: usize, device: &Device) -> Dynamics {
        let d = &c.dims;
        let h = &c.hidden;
        let z = d.z_pose + d.z_vel;
        Dynamics {
            gru: (0..d.h_layers)
                .map(|l| Gru::new(if l == 0 { d.s + d.f } else { d.h }, d.h, device))
                .collect(),
            prior_f: Mlp::new(d.h + control, &h.prior_f, 2 * d.f, device),
            m_net: Mlp::new(d.f + d.h, &h.m_net, d.m, device),
            prior_s: Mlp::new(d.h + d.m, &h.prior_s, 2 * d.s, device),
            z_net: Mlp::new(d.s + d.h, &h.z_net, z, device),
            post_s: Mlp::new(d.h + z + d.m, &h.post_s, 2 * d.s, device),
            post_f: Mlp::new(d.h + d.m + control, &h.post_f, 2 * d.f, device),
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

    /// The future prior's statistics `[mu, log sigma]` (unclamped) from the top GRU layer `ht`
    /// and the control `c` `[B, control]` (`None` for a model without control).
    pub fn prior_f_stats(&self, ht: Tensor<2>, c: Option<&Tensor<2>>) -> Tensor<2> {
        match c {
            Some(c) => self.prior_f.forward(Tensor::cat(vec![ht, c.clone()], 1)),
            None => self.prior_f.forward(ht),
        }
    }

    /// The future posterior's statistics from `ht`, the future summary `m` and the control.
    pub fn post_f_stats(&self, ht: Tensor<2>, m: Tensor<2>, c: Option<&Tensor<2>>) -> Tensor<2> {
        let mut x = vec![ht, m];
        x.extend(c.cloned());
        self.post_f.forward(Tensor::cat(x, 1))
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

impl Dynamics {
    /// One generation step exactly as the runtime runs it (docs/dfn-model.md §4.1): returns the
    /// new GRU state, f, s and z. `eps_f`, `eps_s` are the standard normals; `scale` =
    /// `[future, current]` scales them (the runtime's `Sampling` times its temperature);
    /// `control` is the control vector (`None` for a model without control).
    pub fn generate_step(
        &self,
        h: &[Tensor<2>],
        eps_f: Tensor<2>,
        eps_s: Tensor<2>,
        scale: [f32; 2],
        clamp: [f32; 2],
        control: Option<&Tensor<2>>,
    ) -> (Vec<Tensor<2>>, Tensor<2>, Tensor<2>, Tensor<2>) {
        let ht = h[h.len() - 1].clone();
        let (mf, lf) = gaussian(self.prior_f_stats(ht.clone(), control), clamp);
        let f = mf + lf.exp() * eps_f * scale[0];
        let m = self
            .m_net
            .forward(Tensor::cat(vec![f.clone(), ht.clone()], 1));
        let (ms, ls) = gaussian(
            self.prior_s.forward(Tensor::cat(vec![ht.clone(), m], 1)),
            clamp,
        );
        let s = ms + ls.exp() * eps_s * scale[1];
        let z = self.z_net.forward(Tensor::cat(vec![s.clone(), ht], 1));
        let h2 = self.step_gru(h, Tensor::cat(vec![s.clone(), f.clone()], 1));
        (h2, f, s, z)
    }
}

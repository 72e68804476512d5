//! One DFN step: the generation path (per tick) and the inference path (priming).
//!
//! Generation, docs/dfn-model.md §4.1, with `h` the top layer of the dynamics GRU:
//! 1. `[mu_f, log_sigma_f] = prior_f(h)`, `f = mu_f + T_f * exp(clamp(log_sigma_f)) * eps`
//! 2. `m = m_net([f, h])`
//! 3. `[mu_s, log_sigma_s] = prior_s([h, m])`, `s = mu_s + T_s * exp(clamp(log_sigma_s)) * eps`
//! 4. `z = z_net([s, h])`
//! 5. `quats = normalise(dec_quat(z_pose))`, `root = dec_vel(z_vel) * std + mean`
//! 6. `h' = GRU_stack(h, [s, f])`
//!
//! `T_f`, `T_s` are the noise scales ([`Sampling`]: the model's sampling times the character's
//! temperature); eps are standard normals drawn f first, then s, every tick whatever the
//! scales (so the noise sequence does not depend on them). The mean of
//! p(m | f, h) and p(z | s, h) is used (their networks output the mean directly).
//!
//! Priming (inference, docs/dfn-model.md §4.2): per prefix frame t,
//! `z_t = pose_enc(normalised X_t)`, `m_t = traj_enc(z_t, ..., z_{min(t + H, T - 1)})` (GRU
//! from a zero state, final hidden), `f_t = mean q(f | h, m_t)`, `s_t = mean q(s | h, z_t, m_t)`,
//! `h' = GRU_stack(h, [s_t, f_t])`.
//! Priming starts from a zero GRU state; the posterior means (not samples) are used, so priming
//! consumes no randomness.

use super::gaussian::fill_normal;
use super::model::Model;
use crate::model::Sampling;
use rand_pcg::Pcg32;

/// Scratch buffers for stepping one character, sized for one model at creation.
#[derive(Clone, Debug)]
pub struct StepScratch {
    eps: Vec<f32>,
    /// `[h, c]` (prior) or `[h, m, c]` (posterior) for a model with control.
    in_f: Vec<f32>,
    stats_f: Vec<f32>,
    /// Style guidance: the future prior's input and statistics without the style group.
    in_g: Vec<f32>,
    stats_g: Vec<f32>,
    f: Vec<f32>,
    in_m: Vec<f32>,
    m: Vec<f32>,
    in_s: Vec<f32>,
    stats_s: Vec<f32>,
    s: Vec<f32>,
    in_z: Vec<f32>,
    z: Vec<f32>,
    in_post_s: Vec<f32>,
    gru_in: Vec<f32>,
    h_new: Vec<f32>,
    mlp: Vec<f32>,
    gru: Vec<f32>,
    traj_a: Vec<f32>,
    traj_b: Vec<f32>,
    /// Decoded raw quaternions (4 per joint), normalised in [`decode`](Self) order.
    pub quat: Vec<f32>,
    /// Decoded root values (vx, vz, yaw rate, height), de-normalised.
    pub root: [f32; 4],
}

impl StepScratch {
    /// Buffers for `model`.
    pub fn new(model: &Model) -> StepScratch {
        let d = *model.dims();
        let net = &model.net;
        let z = d.z();
        let mlp = net
            .all_mlps()
            .iter()
            .map(|m| m.scratch_len(1))
            .max()
            .unwrap_or(0);
        let gru = net
            .dyn_gru
            .iter()
            .chain(std::iter::once(&net.traj_enc))
            .map(|g| g.scratch_len(1))
            .max()
            .unwrap_or(0);
        StepScratch {
            eps: vec![0.0; d.f + d.s],
            in_f: vec![0.0; d.h + d.m + d.control],
            stats_f: vec![0.0; 2 * d.f],
            in_g: vec![0.0; if d.control > 0 { d.h + d.control } else { 0 }],
            stats_g: vec![0.0; if d.control > 0 { 2 * d.f } else { 0 }],
            f: vec![0.0; d.f],
            in_m: vec![0.0; d.f + d.h],
            m: vec![0.0; d.m],
            in_s: vec![0.0; d.h + d.m],
            stats_s: vec![0.0; 2 * d.s],
            s: vec![0.0; d.s],
            in_z: vec![0.0; d.s + d.h],
            z: vec![0.0; z],
            in_post_s: vec![0.0; d.h + z + d.m],
            gru_in: vec![0.0; d.s + d.f],
            h_new: vec![0.0; d.h_layers * d.h],
            mlp: vec![0.0; mlp],
            gru: vec![0.0; gru],
            traj_a: vec![0.0; d.m],
            traj_b: vec![0.0; d.m],
            quat: vec![0.0; 4 * d.joints],
            root: [0.0; 4],
        }
    }

    /// The latent pose feature z of the last step.
    pub fn z(&self) -> &[f32] {
        &self.z
    }

    /// The current latent s of the last step.
    pub fn s(&self) -> &[f32] {
        &self.s
    }

    /// The future latent f of the last step.
    pub fn f(&self) -> &[f32] {
        &self.f
    }

    /// The noise of a step (f's normals, then s's).
    pub(super) fn eps_mut(&mut self) -> &mut [f32] {
        &mut self.eps
    }

    /// Set the latent pose feature z (the batched step's result).
    pub(super) fn set_z(&mut self, z: &[f32]) {
        self.z.copy_from_slice(z);
    }
}

fn cat(out: &mut [f32], a: &[f32], b: &[f32]) {
    out[..a.len()].copy_from_slice(a);
    out[a.len()..a.len() + b.len()].copy_from_slice(b);
}

fn sample(stats: &[f32], eps: &[f32], temperature: f32, clamp: [f32; 2], out: &mut [f32]) {
    let n = out.len();
    for i in 0..n {
        let ls = stats[n + i].clamp(clamp[0], clamp[1]);
        out[i] = stats[i] + temperature * ls.exp() * eps[i];
    }
}

/// Run the dynamics GRU stack on input `sc.gru_in`, updating `h` (layer-major) in place.
fn gru_update(model: &Model, h: &mut [f32], sc: &mut StepScratch) {
    let p = &model.file.data[..];
    let net = &model.net;
    let hs = model.dims().h;
    for (l, cell) in net.dyn_gru.iter().enumerate() {
        let (done, rest) = sc.h_new.split_at_mut(l * hs);
        let x: &[f32] = if l == 0 {
            &sc.gru_in
        } else {
            &done[(l - 1) * hs..]
        };
        cell.forward(p, x, &h[l * hs..(l + 1) * hs], &mut rest[..hs], &mut sc.gru);
    }
    h.copy_from_slice(&sc.h_new);
}

/// Decode `sc.z` into `sc.quat` (unit quaternions, `[x, y, z, w]` per joint) and `sc.root`.
/// A quaternion whose raw norm is not finite or below 1e-12 is written as NaN so the caller
/// can substitute a fallback.
pub fn decode(model: &Model, sc: &mut StepScratch) {
    let p = &model.file.data[..];
    let net = &model.net;
    let d = model.dims();
    net.dec_quat
        .forward(p, &sc.z[..d.z_pose], &mut sc.quat, &mut sc.mlp);
    net.dec_vel
        .forward(p, &sc.z[d.z_pose..], &mut sc.root, &mut sc.mlp);
    finish_decode(model, sc);
}

/// The decoders' raw outputs in `sc.quat` and `sc.root` made a pose: quaternions normalised
/// (NaN for a degenerate one), the root values de-normalised.
pub(super) fn finish_decode(model: &Model, sc: &mut StepScratch) {
    let p = &model.file.data[..];
    let net = &model.net;
    let d = model.dims();
    for q in sc.quat.chunks_exact_mut(4) {
        let n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
        let inv = if n2.is_finite() && n2 > 1e-12 {
            1.0 / n2.sqrt()
        } else {
            f32::NAN
        };
        q.iter_mut().for_each(|v| *v *= inv);
    }
    let base = 3 * d.joints;
    let mean = &p[net.norm_mean.clone()];
    let std = &p[net.norm_std.clone()];
    for i in 0..4 {
        sc.root[i] = sc.root[i] * std[base + i] + mean[base + i];
    }
}

/// Decode a given latent pose feature `z` (length `z_pose + z_vel`) like [`decode`]: into
/// `sc.quat` and `sc.root`. For tools that inspect the pose auto-encoder (encode with
/// [`encode_pose`], decode here). Allocation-free.
pub fn decode_latent(model: &Model, z: &[f32], sc: &mut StepScratch) {
    sc.z.copy_from_slice(z);
    decode(model, sc);
}

/// One generation tick: sample f and s, compute z, decode it into `sc.quat`/`sc.root`, and
/// advance the GRU state `h`. `control` is the control vector (length `dims.control`, see
/// [`control::encode`](super::control::encode); empty for a model without control).
/// Allocation-free.
pub fn generate(
    model: &Model,
    h: &mut [f32],
    sc: &mut StepScratch,
    rng: &mut Pcg32,
    scale: Sampling,
    control: &[f32],
) {
    let p = &model.file.data[..];
    let net = &model.net;
    let d = *model.dims();
    let clamp = model.manifest().log_sigma_clamp;
    let top = (d.h_layers - 1) * d.h;
    fill_normal(rng, &mut sc.eps);
    {
        let ht = &h[top..];
        if d.control == 0 {
            net.prior_f.forward(p, ht, &mut sc.stats_f, &mut sc.mlp);
        } else {
            let n = d.h + d.control;
            cat(&mut sc.in_f[..n], ht, control);
            net.prior_f
                .forward(p, &sc.in_f[..n], &mut sc.stats_f, &mut sc.mlp);
            guide_style(model, sc, control);
        }
        let stats = std::mem::take(&mut sc.stats_f);
        sample_f(sc, &stats, scale.future, clamp);
        sc.stats_f = stats;
        cat(&mut sc.in_m, &sc.f, ht);
        net.m_net.forward(p, &sc.in_m, &mut sc.m, &mut sc.mlp);
        cat(&mut sc.in_s, ht, &sc.m);
        net.prior_s
            .forward(p, &sc.in_s, &mut sc.stats_s, &mut sc.mlp);
        let stats = std::mem::take(&mut sc.stats_s);
        sample_s(sc, &stats, scale.current, clamp, d.f);
        sc.stats_s = stats;
        cat(&mut sc.in_z, &sc.s, ht);
        net.z_net.forward(p, &sc.in_z, &mut sc.z, &mut sc.mlp);
    }
    decode(model, sc);
    cat(&mut sc.gru_in, &sc.s, &sc.f);
    gru_update(model, h, sc);
}

/// f from the future prior's statistics `stats` and the step's first `f` normals.
pub(super) fn sample_f(sc: &mut StepScratch, stats: &[f32], scale: f32, clamp: [f32; 2]) {
    let nf = sc.f.len();
    sample(stats, &sc.eps[..nf], scale, clamp, &mut sc.f);
}

/// s from the current prior's statistics `stats` and the step's normals after the first `nf`.
pub(super) fn sample_s(
    sc: &mut StepScratch,
    stats: &[f32],
    scale: f32,
    clamp: [f32; 2],
    nf: usize,
) {
    sample(stats, &sc.eps[nf..], scale, clamp, &mut sc.s);
}

/// Style guidance (`docs/control.md`): when the control gives a style and the model states a
/// guidance `g`, move the future prior's mean (in `sc.stats_f`, computed from
/// `sc.in_f = [h, c]`) to `mu(h, c) + g (mu(h, c) - mu(h, c'))`, `c'` being `c` with its style
/// group zeroed. The log-sigma half is the conditioned prior's. Allocation-free.
fn guide_style(model: &Model, sc: &mut StepScratch, control: &[f32]) {
    let d = *model.dims();
    let n = d.h + d.control;
    let (in_f, mut stats) = (
        std::mem::take(&mut sc.in_f),
        std::mem::take(&mut sc.stats_f),
    );
    guide_style_row(model, sc, &in_f[..n], &mut stats, control);
    (sc.in_f, sc.stats_f) = (in_f, stats);
}

/// [`guide_style`] on explicit buffers: `in_f = [h, c]` and its prior statistics `stats`
/// (`2 f` values, the mean half moved in place); `sc` lends its guidance buffers.
pub(super) fn guide_style_row(
    model: &Model,
    sc: &mut StepScratch,
    in_f: &[f32],
    stats: &mut [f32],
    control: &[f32],
) {
    let Some(spec) = model.control() else {
        return;
    };
    let (g, k) = (spec.style_guidance, spec.styles.len());
    let d = *model.dims();
    if g == 0.0 || control.get(k) != Some(&1.0) {
        return;
    }
    sc.in_g.copy_from_slice(in_f);
    sc.in_g[d.h..d.h + k + 1].fill(0.0);
    model
        .net
        .prior_f
        .forward(&model.file.data, &sc.in_g, &mut sc.stats_g, &mut sc.mlp);
    for (mu, free) in stats[..d.f].iter_mut().zip(&sc.stats_g[..d.f]) {
        *mu += g * (*mu - free);
    }
}

/// Encode one normalised frame feature vector into `z_out` with PoseEnc.
pub fn encode_pose(model: &Model, feature_norm: &[f32], z_out: &mut [f32], sc: &mut StepScratch) {
    model
        .net
        .pose_enc
        .forward(&model.file.data, feature_norm, z_out, &mut sc.mlp);
}

/// Normalise a raw feature vector in place with the model's statistics.
pub fn normalise(model: &Model, feature: &mut [f32]) {
    let p = &model.file.data[..];
    let net = &model.net;
    let mean = &p[net.norm_mean.clone()];
    let std = &p[net.norm_std.clone()];
    for ((x, m), s) in feature.iter_mut().zip(mean).zip(std) {
        *x = (*x - m) / s;
    }
}

/// The trajectory encoder: `m_out` = final hidden state of `traj_enc` over the latent frames
/// yielded by `zs` (in time order), from a zero state.
pub fn encode_future<'a>(
    model: &Model,
    zs: impl Iterator<Item = &'a [f32]>,
    m_out: &mut [f32],
    sc: &mut StepScratch,
) {
    let p = &model.file.data[..];
    let cell = &model.net.traj_enc;
    sc.traj_a.fill(0.0);
    for z in zs {
        cell.forward(p, z, &sc.traj_a, &mut sc.traj_b, &mut sc.gru);
        std::mem::swap(&mut sc.traj_a, &mut sc.traj_b);
    }
    m_out.copy_from_slice(&sc.traj_a);
}

/// One inference (posterior-mean) step during priming: given the frame's latent `z`, future
/// summary `m` and control vector `control` (as in [`generate`]), set f and s to their
/// posterior means and advance `h`. Allocation-free.
pub fn posterior_step(
    model: &Model,
    h: &mut [f32],
    z: &[f32],
    m: &[f32],
    control: &[f32],
    sc: &mut StepScratch,
) {
    let p = &model.file.data[..];
    let net = &model.net;
    let d = *model.dims();
    let top = (d.h_layers - 1) * d.h;
    {
        let ht = &h[top..];
        if d.control == 0 {
            cat(&mut sc.in_s, ht, m);
            net.post_f
                .forward(p, &sc.in_s, &mut sc.stats_f, &mut sc.mlp);
        } else {
            let n = d.h + d.m;
            sc.in_f[..d.h].copy_from_slice(ht);
            sc.in_f[d.h..n].copy_from_slice(m);
            sc.in_f[n..].copy_from_slice(control);
            net.post_f
                .forward(p, &sc.in_f, &mut sc.stats_f, &mut sc.mlp);
        }
        sc.f.copy_from_slice(&sc.stats_f[..d.f]);
        let n = ht.len() + z.len();
        sc.in_post_s[..ht.len()].copy_from_slice(ht);
        sc.in_post_s[ht.len()..n].copy_from_slice(z);
        sc.in_post_s[n..].copy_from_slice(m);
        net.post_s
            .forward(p, &sc.in_post_s, &mut sc.stats_s, &mut sc.mlp);
        sc.s.copy_from_slice(&sc.stats_s[..d.s]);
        sc.z.copy_from_slice(z);
        sc.m.copy_from_slice(m);
    }
    cat(&mut sc.gru_in, &sc.s, &sc.f);
    gru_update(model, h, sc);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;

    #[test]
    fn decode_latent_reproduces_the_generated_decode() {
        let model = crate::fixture::tiny_model();
        let mut sc = StepScratch::new(&model);
        let mut h = model.seed_state(0).unwrap().to_vec();
        let mut rng = Pcg32::seed_from_u64(3);
        generate(&model, &mut h, &mut sc, &mut rng, Sampling::PRIOR, &[]);
        let (z, quat, root) = (sc.z().to_vec(), sc.quat.clone(), sc.root);
        let mut other = StepScratch::new(&model);
        decode_latent(&model, &z, &mut other);
        assert_eq!(other.quat, quat);
        assert_eq!(other.root, root);
    }
}

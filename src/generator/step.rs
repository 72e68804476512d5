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
///
/// Buffers that are never live at the same time are one buffer, which keeps a character's
/// memory small (docs/performance.md, "Memory per character"): `input` holds the input of
/// whichever network runs (each is built just before its call and dead after it), and `work`
/// the scratch of whichever MLP or GRU runs (none calls another).
#[derive(Clone, Debug)]
pub struct StepScratch {
    eps: Vec<f32>,
    /// The concatenated input of the network that runs next: `[h, c]` for the future prior
    /// (`[h]` without control; `[h, m, c]` for the posterior), `[f, h]`, `[h, m]`, `[s, h]`,
    /// `[h, z, m]` or `[s, f]` (the GRU's).
    input: Vec<f32>,
    stats_f: Vec<f32>,
    /// Style guidance: the future prior's statistics without the style group.
    stats_g: Vec<f32>,
    f: Vec<f32>,
    m: Vec<f32>,
    stats_s: Vec<f32>,
    s: Vec<f32>,
    z: Vec<f32>,
    /// The scratch of one MLP or GRU call.
    work: Vec<f32>,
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
        let mlp = net.all_mlps().iter().map(|m| m.scratch_len(1)).max();
        let gru = net
            .dyn_gru
            .iter()
            .chain(std::iter::once(&net.traj_enc))
            .map(|g| g.scratch_len(1))
            .max();
        let input = [
            d.h + d.m + d.control,
            d.f + d.h,
            d.h + d.m,
            d.s + d.h,
            d.h + z + d.m,
            d.s + d.f,
        ];
        StepScratch {
            eps: vec![0.0; d.f + d.s],
            input: vec![0.0; input.into_iter().max().unwrap_or(0)],
            stats_f: vec![0.0; 2 * d.f],
            stats_g: vec![0.0; if d.control > 0 { 2 * d.f } else { 0 }],
            f: vec![0.0; d.f],
            m: vec![0.0; d.m],
            stats_s: vec![0.0; 2 * d.s],
            s: vec![0.0; d.s],
            z: vec![0.0; z],
            work: vec![0.0; mlp.max(gru).unwrap_or(0)],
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

/// `[a, b]` written at the start of `out`; returns that prefix.
fn cat<'a>(out: &'a mut [f32], a: &[f32], b: &[f32]) -> &'a [f32] {
    let n = a.len() + b.len();
    out[..a.len()].copy_from_slice(a);
    out[a.len()..n].copy_from_slice(b);
    &out[..n]
}

fn sample(stats: &[f32], eps: &[f32], temperature: f32, clamp: [f32; 2], out: &mut [f32]) {
    let n = out.len();
    for i in 0..n {
        let ls = stats[n + i].clamp(clamp[0], clamp[1]);
        out[i] = stats[i] + temperature * crate::math::exp(ls) * eps[i];
    }
}

/// Run the dynamics GRU stack on `[s, f]` (the step's latents), updating `h` (layer-major)
/// in place: layer `l` takes the new state of layer `l - 1` (layer 0 takes `[s, f]`).
fn gru_update(model: &Model, h: &mut [f32], sc: &mut StepScratch) {
    let p = &model.file.data[..];
    let hs = model.dims().h;
    let x0 = cat(&mut sc.input, &sc.s, &sc.f);
    for (l, cell) in model.net.dyn_gru.iter().enumerate() {
        let (done, rest) = h.split_at_mut(l * hs);
        let x = if l == 0 { x0 } else { &done[(l - 1) * hs..] };
        cell.forward_in_place(p, x, &mut rest[..hs], &mut sc.work);
    }
}

/// Decode `sc.z` into `sc.quat` (unit quaternions, `[x, y, z, w]` per joint) and `sc.root`.
/// A quaternion whose raw norm is not finite or below 1e-12 is written as NaN so the caller
/// can substitute a fallback.
pub fn decode(model: &Model, sc: &mut StepScratch) {
    let p = &model.file.data[..];
    let net = &model.net;
    let d = model.dims();
    net.dec_quat
        .forward(p, &sc.z[..d.z_pose], &mut sc.quat, &mut sc.work);
    net.dec_vel
        .forward(p, &sc.z[d.z_pose..], &mut sc.root, &mut sc.work);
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
        let x = cat(&mut sc.input, ht, control);
        net.prior_f.forward(p, x, &mut sc.stats_f, &mut sc.work);
        if d.control > 0 {
            let mut stats = std::mem::take(&mut sc.stats_f);
            guide_style_row(model, sc, &mut stats, control);
            sc.stats_f = stats;
        }
        let stats = std::mem::take(&mut sc.stats_f);
        sample_f(sc, &stats, scale.future, clamp);
        sc.stats_f = stats;
        let x = cat(&mut sc.input, &sc.f, ht);
        net.m_net.forward(p, x, &mut sc.m, &mut sc.work);
        let x = cat(&mut sc.input, ht, &sc.m);
        net.prior_s.forward(p, x, &mut sc.stats_s, &mut sc.work);
        let stats = std::mem::take(&mut sc.stats_s);
        sample_s(sc, &stats, scale.current, clamp, d.f);
        sc.stats_s = stats;
        let x = cat(&mut sc.input, &sc.s, ht);
        net.z_net.forward(p, x, &mut sc.z, &mut sc.work);
    }
    decode(model, sc);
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
/// guidance `g`, move the future prior's mean (in `stats`, `2 f` values, computed from `[h,
/// c]`) in place to `mu(h, c) + g (mu(h, c) - mu(h, c'))`, `c'` being `c` with its style group
/// zeroed. The log-sigma half is the conditioned prior's.
///
/// Precondition: `sc.input` starts with `[h, c]` (its style group is zeroed here).
/// Allocation-free.
pub(super) fn guide_style_row(
    model: &Model,
    sc: &mut StepScratch,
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
    let x = &mut sc.input[..d.h + d.control];
    x[d.h..d.h + k + 1].fill(0.0);
    model
        .net
        .prior_f
        .forward(&model.file.data, x, &mut sc.stats_g, &mut sc.work);
    for (mu, free) in stats[..d.f].iter_mut().zip(&sc.stats_g[..d.f]) {
        *mu += g * (*mu - free);
    }
}

/// Lends `[h, c]` to [`guide_style_row`] for a row whose prior input was built elsewhere.
pub(super) fn set_prior_input(sc: &mut StepScratch, x: &[f32]) {
    sc.input[..x.len()].copy_from_slice(x);
}

/// Encode one normalised frame feature vector into `z_out` with PoseEnc.
pub fn encode_pose(model: &Model, feature_norm: &[f32], z_out: &mut [f32], sc: &mut StepScratch) {
    model
        .net
        .pose_enc
        .forward(&model.file.data, feature_norm, z_out, &mut sc.work);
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
        cell.forward(p, z, &sc.traj_a, &mut sc.traj_b, &mut sc.work);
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
        let n = d.h + d.m;
        sc.input[..d.h].copy_from_slice(ht);
        sc.input[d.h..n].copy_from_slice(m);
        sc.input[n..n + d.control].copy_from_slice(control);
        let x = &sc.input[..n + d.control];
        net.post_f.forward(p, x, &mut sc.stats_f, &mut sc.work);
        sc.f.copy_from_slice(&sc.stats_f[..d.f]);
        let n = ht.len() + z.len();
        sc.input[..ht.len()].copy_from_slice(ht);
        sc.input[ht.len()..n].copy_from_slice(z);
        sc.input[n..n + d.m].copy_from_slice(m);
        let x = &sc.input[..n + d.m];
        net.post_s.forward(p, x, &mut sc.stats_s, &mut sc.work);
        sc.s.copy_from_slice(&sc.stats_s[..d.s]);
        sc.z.copy_from_slice(z);
        sc.m.copy_from_slice(m);
    }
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

//! The generation step of several characters of one model at once: every network runs once
//! per layer for the whole batch (`Linear::forward_batch` reads each weight row once for all
//! rows), and each row's result is bit-identical to [`step::generate`] on that row alone (the
//! batched kernels give every row the bits of the single-row kernel; sampling, style guidance
//! and decoding run per row with the same code).

use super::gaussian::fill_normal;
use super::model::Model;
use super::step::{self, StepScratch};
use crate::model::Sampling;
use rand_pcg::Pcg32;

/// What the batched step reads and writes of one row (a character): the same arguments as
/// [`step::generate`].
pub struct StepRow<'a> {
    /// The dynamics GRU state (layer-major), advanced in place.
    pub h: &'a mut [f32],
    /// The row's RNG (f's normals, then s's, as in the single step).
    pub rng: &'a mut Pcg32,
    /// Noise scales.
    pub scale: Sampling,
    /// Control vector (empty for a model without control).
    pub control: &'a [f32],
    /// The row's own scratch: receives z, s, f, the decoded quaternions and root.
    pub sc: &'a mut StepScratch,
}

/// Something that can lend its step arguments (a [`Character`](crate::Character)).
pub trait AsStepRow {
    /// The row's arguments for this tick.
    fn step_row(&mut self) -> StepRow<'_>;
}

/// Batched working memory for up to `capacity` rows of one model (made once; the step
/// allocates nothing).
#[derive(Clone, Debug)]
pub struct BatchScratch {
    capacity: usize,
    in_f: Vec<f32>,
    stats_f: Vec<f32>,
    in_m: Vec<f32>,
    m: Vec<f32>,
    in_s: Vec<f32>,
    stats_s: Vec<f32>,
    in_z: Vec<f32>,
    z: Vec<f32>,
    z_pose: Vec<f32>,
    z_vel: Vec<f32>,
    quat: Vec<f32>,
    root: Vec<f32>,
    gru_in: Vec<f32>,
    h: Vec<f32>,
    h_out: Vec<f32>,
    x_l: Vec<f32>,
    h_new: Vec<f32>,
    mlp: Vec<f32>,
    gru: Vec<f32>,
}

impl BatchScratch {
    /// Buffers for up to `capacity` rows of `model`.
    pub fn new(model: &Model, capacity: usize) -> BatchScratch {
        let d = *model.dims();
        let net = &model.net;
        let n = capacity;
        let mlp = net
            .all_mlps()
            .iter()
            .map(|m| m.scratch_len(n))
            .max()
            .unwrap_or(0);
        let gru = net
            .dyn_gru
            .iter()
            .map(|g| g.scratch_len(n))
            .max()
            .unwrap_or(0);
        BatchScratch {
            capacity,
            in_f: vec![0.0; n * (d.h + d.control)],
            stats_f: vec![0.0; n * 2 * d.f],
            in_m: vec![0.0; n * (d.f + d.h)],
            m: vec![0.0; n * d.m],
            in_s: vec![0.0; n * (d.h + d.m)],
            stats_s: vec![0.0; n * 2 * d.s],
            in_z: vec![0.0; n * (d.s + d.h)],
            z: vec![0.0; n * d.z()],
            z_pose: vec![0.0; n * d.z_pose],
            z_vel: vec![0.0; n * d.z_vel],
            quat: vec![0.0; n * 4 * d.joints],
            root: vec![0.0; n * 4],
            gru_in: vec![0.0; n * (d.s + d.f)],
            h: vec![0.0; n * d.h],
            h_out: vec![0.0; n * d.h],
            x_l: vec![0.0; n * d.h],
            h_new: vec![0.0; n * d.h_layers * d.h],
            mlp: vec![0.0; mlp],
            gru: vec![0.0; gru],
        }
    }

    /// The most rows one call takes.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
}

/// Copy `src` into row `r` of a buffer of `width`-wide rows.
fn put(buf: &mut [f32], width: usize, r: usize, at: usize, src: &[f32]) {
    buf[r * width + at..r * width + at + src.len()].copy_from_slice(src);
}

/// One generation tick of the rows `rows[pick[0]]`, `rows[pick[1]]`, ... (distinct indices, at
/// most [`BatchScratch::capacity`] of them), each exactly as [`step::generate`] would do it.
/// Returns `false` and does nothing when there are too many or an index is out of range.
/// Allocation-free.
pub fn generate_batch<R: AsStepRow>(
    model: &Model,
    rows: &mut [R],
    pick: &[usize],
    bs: &mut BatchScratch,
) -> bool {
    let n = pick.len();
    if n > bs.capacity || pick.iter().any(|&i| i >= rows.len()) {
        return false;
    }
    if n == 0 {
        return true;
    }
    let p = &model.file.data[..];
    let net = &model.net;
    let d = *model.dims();
    let clamp = model.manifest().log_sigma_clamp;
    let top = (d.h_layers - 1) * d.h;
    let wf = d.h + d.control;
    // 1. Each row's noise (f's then s's, as the single step) and the future prior's input.
    for (r, &i) in pick.iter().enumerate() {
        let a = rows[i].step_row();
        fill_normal(a.rng, a.sc.eps_mut());
        put(&mut bs.in_f, wf, r, 0, &a.h[top..]);
        put(&mut bs.in_f, wf, r, d.h, a.control);
    }
    net.prior_f.forward_batch(
        p,
        &bs.in_f[..n * wf],
        &mut bs.stats_f[..n * 2 * d.f],
        n,
        &mut bs.mlp,
    );
    // 2. Per row: style guidance and f; the inputs of m.
    for (r, &i) in pick.iter().enumerate() {
        let a = rows[i].step_row();
        let stats = &mut bs.stats_f[r * 2 * d.f..(r + 1) * 2 * d.f];
        if d.control > 0 {
            step::set_prior_input(a.sc, &bs.in_f[r * wf..(r + 1) * wf]);
            step::guide_style_row(model, a.sc, stats, a.control);
        }
        step::sample_f(a.sc, stats, a.scale.future, clamp);
        put(&mut bs.in_m, d.f + d.h, r, 0, a.sc.f());
        put(&mut bs.in_m, d.f + d.h, r, d.f, &a.h[top..]);
    }
    net.m_net.forward_batch(
        p,
        &bs.in_m[..n * (d.f + d.h)],
        &mut bs.m[..n * d.m],
        n,
        &mut bs.mlp,
    );
    for (r, &i) in pick.iter().enumerate() {
        let a = rows[i].step_row();
        put(&mut bs.in_s, d.h + d.m, r, 0, &a.h[top..]);
        put(
            &mut bs.in_s,
            d.h + d.m,
            r,
            d.h,
            &bs.m[r * d.m..(r + 1) * d.m],
        );
    }
    net.prior_s.forward_batch(
        p,
        &bs.in_s[..n * (d.h + d.m)],
        &mut bs.stats_s[..n * 2 * d.s],
        n,
        &mut bs.mlp,
    );
    // 3. Per row: s; the inputs of z.
    for (r, &i) in pick.iter().enumerate() {
        let a = rows[i].step_row();
        let stats = &bs.stats_s[r * 2 * d.s..(r + 1) * 2 * d.s];
        step::sample_s(a.sc, stats, a.scale.current, clamp, d.f);
        put(&mut bs.in_z, d.s + d.h, r, 0, a.sc.s());
        put(&mut bs.in_z, d.s + d.h, r, d.s, &a.h[top..]);
    }
    let zw = d.z();
    net.z_net.forward_batch(
        p,
        &bs.in_z[..n * (d.s + d.h)],
        &mut bs.z[..n * zw],
        n,
        &mut bs.mlp,
    );
    // 4. Decode: the pose and velocity codes of every row.
    for r in 0..n {
        let z = &bs.z[r * zw..(r + 1) * zw];
        put(&mut bs.z_pose, d.z_pose, r, 0, &z[..d.z_pose]);
        put(&mut bs.z_vel, d.z_vel, r, 0, &z[d.z_pose..]);
    }
    let qw = 4 * d.joints;
    net.dec_quat.forward_batch(
        p,
        &bs.z_pose[..n * d.z_pose],
        &mut bs.quat[..n * qw],
        n,
        &mut bs.mlp,
    );
    net.dec_vel.forward_batch(
        p,
        &bs.z_vel[..n * d.z_vel],
        &mut bs.root[..n * 4],
        n,
        &mut bs.mlp,
    );
    for (r, &i) in pick.iter().enumerate() {
        let a = rows[i].step_row();
        a.sc.set_z(&bs.z[r * zw..(r + 1) * zw]);
        a.sc.quat.copy_from_slice(&bs.quat[r * qw..(r + 1) * qw]);
        a.sc.root.copy_from_slice(&bs.root[r * 4..(r + 1) * 4]);
        step::finish_decode(model, a.sc);
        put(&mut bs.gru_in, d.s + d.f, r, 0, a.sc.s());
        put(&mut bs.gru_in, d.s + d.f, r, d.s, a.sc.f());
    }
    // 5. The dynamics GRU stack, layer by layer for the whole batch: layer l's input is
    // [s, f] for the first layer, layer l - 1's new state otherwise.
    let (hs, wl) = (d.h, d.h_layers * d.h);
    for (l, cell) in net.dyn_gru.iter().enumerate() {
        for (r, &i) in pick.iter().enumerate() {
            let a = rows[i].step_row();
            put(&mut bs.h, hs, r, 0, &a.h[l * hs..(l + 1) * hs]);
        }
        let x = if l == 0 {
            &bs.gru_in[..n * (d.s + d.f)]
        } else {
            &bs.x_l[..n * hs]
        };
        cell.forward_batch(
            p,
            x,
            &bs.h[..n * hs],
            &mut bs.h_out[..n * hs],
            n,
            &mut bs.gru,
        );
        for r in 0..n {
            let out = &bs.h_out[r * hs..(r + 1) * hs];
            bs.h_new[r * wl + l * hs..r * wl + (l + 1) * hs].copy_from_slice(out);
            bs.x_l[r * hs..(r + 1) * hs].copy_from_slice(out);
        }
    }
    for (r, &i) in pick.iter().enumerate() {
        rows[i]
            .step_row()
            .h
            .copy_from_slice(&bs.h_new[r * wl..(r + 1) * wl]);
    }
    true
}

//! The three kinds of rollout and what each records: stability (long streams: limits,
//! frozen windows, the Fréchet statistics, foot skating, class labels, distance to the mean
//! pose), diversity (root-relative poses for APD and Fig. 9), latents (for the scatter).

use super::datastats::{self, DataStats, FdSpace, FrameFeat, facing_velocity};
use super::linalg::GaussAcc;
use super::metrics::{self, FootSkate, StabilityCounts, StabilityMonitor};
use super::{
    EARLY_S, EvalOptions, FROZEN_FRACTION, FROZEN_WINDOW_S, LABEL_HZ, LATENT_TICKS, Start,
};
use dfn::Model;
use std::sync::Arc;

/// Output of one stability rollout.
pub(super) struct StabOut {
    /// NaN ticks, frozen windows, explosions.
    pub(super) counts: StabilityCounts,
    /// Every `fd_stride`-th frame in the Fréchet space.
    pub(super) fd: GaussAcc,
    /// Every frame of the first [`EARLY_S`] seconds.
    pub(super) fd_early: GaussAcc,
    /// Foot skating.
    pub(super) foot: FootSkate,
    /// Nearest-class labels at [`LABEL_HZ`].
    pub(super) labels: Vec<u16>,
    /// Mean distance to the class mean pose per whole second.
    pub(super) dist_per_s: Vec<f64>,
}

/// What every rollout reads.
pub(super) struct Ctx<'a> {
    pub(super) model: &'a Arc<Model>,
    pub(super) stats: &'a DataStats,
    pub(super) rate: f64,
    pub(super) opts: &'a EvalOptions,
}

/// One stability rollout of `opts.stability_ticks` ticks.
pub(super) fn stability_rollout(cx: &Ctx, st: &Start, rng_seed: u64) -> Result<StabOut, String> {
    let stats = cx.stats;
    let cls = stats.class_or_all(&st.data_class);
    let window = (FROZEN_WINDOW_S * cx.rate).round() as usize;
    let mut mon = StabilityMonitor::new(
        stats.limits,
        FROZEN_FRACTION * cls.mean_pose_speed,
        window,
        cx.rate,
    );
    let mut foot = FootSkate::new(
        stats.foot_joints.clone(),
        stats.foot_ground.clone(),
        datastats::CONTACT_THRESHOLD,
        cx.rate,
    );
    let fd: &FdSpace = &stats.fd;
    let mut acc = GaussAcc::new(fd.dim());
    let mut acc_early = GaussAcc::new(fd.dim());
    let early_ticks = (EARLY_S * cx.rate).round() as usize;
    let j = stats.joints;
    let mut ff = FrameFeat::new(cx.model.manifest().facing, j);
    let mut prev = vec![[0.0f32; 3]; j];
    let mut vel = vec![0.0f32; 3 * j];
    let (mut x, mut y) = (Vec::new(), vec![0.0f64; fd.dim()]);
    let label_every = (cx.rate / LABEL_HZ).round().max(1.0) as usize;
    let per_s = cx.rate.round().max(1.0) as usize;
    let mut labels = Vec::new();
    let mut dist_per_s = Vec::new();
    let (mut dsum, mut dn) = (0.0, 0usize);
    let mut c = st.character(cx.model, rng_seed, cx.opts)?;
    let mut faults = c.fault_ticks();
    for k in 0..cx.opts.stability_ticks {
        if k > 0 {
            c.tick();
        }
        let fault = c.fault_ticks() != faults;
        faults = c.fault_ticks();
        let world = c.world_positions();
        let (yaw, rel) = ff.rel(world);
        mon.push(world, rel, fault);
        foot.push(world);
        let sampled = k % cx.opts.fd_stride.max(1) == 0;
        if k > 0 && (sampled || k <= early_ticks) {
            facing_velocity(&prev, world, yaw, cx.rate, &mut vel);
            fd.project(rel, &vel, &mut x, &mut y);
            if sampled {
                acc.push(&y);
            }
            if k <= early_ticks {
                acc_early.push(&y);
            }
        }
        if k % label_every == 0 {
            labels.push(stats.nn.label(rel).unwrap_or(u16::MAX));
        }
        let d = metrics::pose_distance(rel, &cls.mean_pose);
        if d.is_finite() {
            dsum += d;
            dn += 1;
        }
        if (k + 1) % per_s == 0 {
            dist_per_s.push(if dn > 0 { dsum / dn as f64 } else { f64::NAN });
            (dsum, dn) = (0.0, 0);
        }
        prev.copy_from_slice(world);
    }
    Ok(StabOut {
        counts: mon.counts().clone(),
        fd: acc,
        fd_early: acc_early,
        foot,
        labels,
        dist_per_s,
    })
}

/// Root-relative poses of one diversity rollout, `ticks x 3 J`.
pub(super) fn diversity_rollout(cx: &Ctx, st: &Start, rng_seed: u64) -> Result<Vec<f32>, String> {
    let j = cx.stats.joints;
    let mut ff = FrameFeat::new(cx.model.manifest().facing, j);
    let mut out = Vec::with_capacity(cx.opts.diversity_ticks * 3 * j);
    let mut c = st.character(cx.model, rng_seed, cx.opts)?;
    for k in 0..cx.opts.diversity_ticks {
        if k > 0 {
            c.tick();
        }
        out.extend_from_slice(ff.rel(c.world_positions()).1);
    }
    Ok(out)
}

/// Latents `(z, s)` at [`LATENT_TICKS`] of one rollout.
pub(super) type LatentOut = [(Vec<f32>, Vec<f32>); 2];

pub(super) fn latent_rollout(cx: &Ctx, st: &Start, rng_seed: u64) -> Result<LatentOut, String> {
    let mut c = st.character(cx.model, rng_seed, cx.opts)?;
    let mut out: LatentOut = Default::default();
    for (slot, &t) in LATENT_TICKS.iter().enumerate() {
        while c.ticks() < t {
            c.tick();
        }
        out[slot] = (c.latent_z().to_vec(), c.latent_s().to_vec());
    }
    Ok(out)
}

/// Seeds: stability rollouts use `1000 + r`, diversity `10_000 + r`, latents `100_000 + r`.
pub(super) const STAB_SEED: u64 = 1000;
pub(super) const DIV_SEED: u64 = 10_000;
pub(super) const LAT_SEED: u64 = 100_000;

//! One start's rollouts summed up: its section of the report (stability, diversity, realism,
//! foot skating, transitions, Fig. 9) and the series its figures plot.

use super::datastats::ALL;
use super::linalg::{self, GaussAcc, frechet_distance};
use super::metrics::{self, FootSkate, StabilityCounts, apd, count_transitions};
use super::report::*;
use super::rollouts::{Ctx, StabOut};
use super::{APD_TIMES, EARLY_S, FROZEN_FRACTION, FROZEN_WINDOW_S, LABEL_HZ, MIN_RUN_S};
use super::{Start, StartKind};

/// Fraction of `values` below `limit` (NaN when empty).
fn below(values: &[f64], limit: f64) -> f64 {
    values.iter().filter(|&&v| v < limit).count() as f64 / values.len() as f64
}

/// Inputs of one start's figures kept for plotting.
pub(super) struct FigureInput {
    /// Diversity rollouts (ticks x 3J each).
    pub(super) div: Vec<Vec<f32>>,
    /// APD per tick.
    pub(super) apd_curve: Vec<f64>,
    /// Per-second mean distance to the mean pose of each stability rollout.
    pub(super) dist_per_s: Vec<Vec<f64>>,
}

/// Sum up the stability rollouts `so` and diversity rollouts `dv` of start `st`.
pub(super) fn start_report(
    cx: &Ctx,
    st: &Start,
    so: &[StabOut],
    dv: &[Vec<f32>],
) -> (StartReport, FigureInput) {
    let stats = cx.stats;
    let opts = cx.opts;
    let rate = cx.rate;
    let r = 3 * stats.joints;
    let cls = stats.class_or_all(&st.data_class);
    // Stability.
    let mut total = StabilityCounts::default();
    for o in so {
        total.add(&o.counts);
    }
    let stability = StabilityReport {
        rollouts: so.len(),
        ticks_per_rollout: opts.stability_ticks,
        frozen_window_s: FROZEN_WINDOW_S,
        frozen_speed_threshold: FROZEN_FRACTION * cls.mean_pose_speed,
        data_frozen_fraction: below(&cls.window_speeds, FROZEN_FRACTION * cls.mean_pose_speed),
        data_mixture_frozen_fraction: below(
            &stats.classes[ALL].window_speeds,
            FROZEN_FRACTION * cls.mean_pose_speed,
        ),
        total,
        per_rollout: so.iter().map(|o| o.counts.clone()).collect(),
    };
    // Diversity: APD per tick over rollouts.
    let ticks = opts.diversity_ticks;
    let apd_curve: Vec<f64> = (0..ticks)
        .map(|k| {
            let poses: Vec<&[f32]> = dv.iter().map(|v| &v[k * r..(k + 1) * r]).collect();
            apd(&poses)
        })
        .collect();
    let at = |s: f64| {
        let k = ((s * rate).round() as usize).clamp(1, ticks.max(1)) - 1;
        apd_curve.get(k).copied().unwrap_or(f64::NAN)
    };
    let step = ((rate / 2.0).round() as usize).max(1);
    let diversity = DiversityReport {
        rollouts: dv.len(),
        apd_1s: at(APD_TIMES[0]),
        apd_4s: at(APD_TIMES[1]),
        apd_10s: at(APD_TIMES[2]),
        data_apd: cls.apd,
        apd_curve: (0..ticks)
            .step_by(step)
            .map(|k| [(k + 1) as f64 / rate, apd_curve[k]])
            .collect(),
    };
    // Realism.
    let mut acc = GaussAcc::new(stats.fd.dim());
    for o in so {
        acc.merge(&o.fd);
    }
    let gen_g = acc.finish();
    let refc = stats.fd_reference(&st.data_class);
    let fd_gen = if gen_g.count >= 2 {
        frechet_distance(&gen_g, &refc.fd_held_out)
    } else {
        f64::NAN
    };
    let fd_floor = frechet_distance(&refc.fd_train, &refc.fd_held_out);
    let fd_ceiling = frechet_distance(
        &linalg::Gaussian::point(refc.fd_static.clone()),
        &refc.fd_held_out,
    );
    let fd_mix = frechet_distance(&stats.classes[ALL].fd_train, &refc.fd_held_out);
    let mut acc = GaussAcc::new(stats.fd.dim());
    for o in so {
        acc.merge(&o.fd_early);
    }
    let early = acc.finish();
    let fd_early = if early.count >= 2 {
        frechet_distance(&early, &refc.fd_held_out)
    } else {
        f64::NAN
    };
    let realism = RealismReport {
        reference: refc.class.clone(),
        generated_frames: gen_g.count,
        reference_frames: refc.fd_held_out.count,
        fd_generated: fd_gen,
        fd_floor,
        fd_ceiling,
        normalised: (fd_gen - fd_floor) / (fd_ceiling - fd_floor),
        data_mixture_normalised: (fd_mix - fd_floor) / (fd_ceiling - fd_floor),
        early_seconds: EARLY_S,
        early_frames: early.count,
        early_normalised: (fd_early - fd_floor) / (fd_ceiling - fd_floor),
    };
    // Foot skating.
    let mut foot = FootSkate::new(vec![], vec![], 0.0, rate);
    for o in so {
        foot.merge(&o.foot);
    }
    let g = foot.result();
    let foot_skating = FootReport {
        generated: g,
        data: cls.foot,
        ratio: g.mean_contact_speed / cls.foot.mean_contact_speed,
    };
    // Transitions.
    let label_every = (rate / LABEL_HZ).round().max(1.0) as usize;
    let label_hz = rate / label_every as f64;
    let min_run = (MIN_RUN_S * label_hz).round() as usize;
    let names = &stats.label_names;
    let mut trans = 0usize;
    let mut occ = vec![0usize; names.len()];
    let mut n_lab = 0usize;
    let n_bins = 20usize;
    let per_roll = so.first().map(|o| o.labels.len()).unwrap_or(0);
    let bin_len = per_roll.div_ceil(n_bins).max(1);
    let mut bins = vec![vec![0usize; names.len()]; per_roll.div_ceil(bin_len)];
    for o in so {
        trans += count_transitions(&o.labels, min_run);
        for (i, &l) in o.labels.iter().enumerate() {
            if (l as usize) < names.len() {
                occ[l as usize] += 1;
                bins[i / bin_len][l as usize] += 1;
                n_lab += 1;
            }
        }
    }
    let minutes = so.len() as f64 * opts.stability_ticks as f64 / rate / 60.0;
    let frac = |v: &[usize]| -> Vec<f64> {
        let s: usize = v.iter().sum();
        v.iter().map(|&x| x as f64 / s.max(1) as f64).collect()
    };
    let transitions = TransitionReport {
        label_hz,
        min_run_s: MIN_RUN_S,
        minutes,
        transitions: trans,
        per_minute: trans as f64 / minutes.max(1e-9),
        classes: names.clone(),
        occupancy: frac(&occ),
        labelled: n_lab,
        bin_s: bin_len as f64 / label_hz,
        occupancy_over_time: bins.iter().map(|b| frac(b)).collect(),
    };
    // Fig. 9.
    let dists: Vec<Vec<f64>> = dv
        .iter()
        .map(|v| {
            v.chunks_exact(r)
                .map(|p| metrics::pose_distance(p, &cls.mean_pose))
                .collect()
        })
        .collect();
    let series = (0..ticks)
        .step_by(((rate / 10.0).round() as usize).max(1))
        .map(|k| {
            let col: Vec<f64> = dists.iter().map(|d| d[k]).collect();
            let mean = col.iter().filter(|v| v.is_finite()).sum::<f64>()
                / col.iter().filter(|v| v.is_finite()).count().max(1) as f64;
            [
                (k + 1) as f64 / rate,
                mean,
                metrics::quantile(&col, 0.05),
                metrics::quantile(&col, 0.95),
            ]
        })
        .collect();
    let fig9 = Fig9Report {
        data_class: cls.class.clone(),
        data_p5: cls.dist_to_mean[0],
        data_p50: cls.dist_to_mean[1],
        data_p95: cls.dist_to_mean[2],
        series,
        long_mean_per_s: so.iter().map(|o| o.dist_per_s.clone()).collect(),
    };
    (
        StartReport {
            name: st.name.clone(),
            kind: match st.kind {
                StartKind::SeedState(_) => "seed_state".into(),
                StartKind::Prefix(_) => "prefix".into(),
            },
            model_class: st.model_class.clone(),
            data_class: st.data_class.clone(),
            stability,
            diversity,
            realism,
            foot_skating,
            transitions,
            fig9,
        },
        FigureInput {
            div: dv.to_vec(),
            apd_curve,
            dist_per_s: so.iter().map(|o| o.dist_per_s.clone()).collect(),
        },
    )
}

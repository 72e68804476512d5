//! The `eval.json` schema ([`EvalReport`]), the targets and the PASS/FAIL table.

use super::datastats::{DataStats, FD_COMPONENTS, FOOT_JOINTS};
use super::linalg::{GaussAcc, Pca};
use super::metrics::{ExplosionLimits, FootSkateResult, StabilityCounts};
use super::{
    EvalOptions, LATENT_TICKS, TARGET_APD_FRACTION, TARGET_FD, TARGET_FOOT_HEIGHT_M,
    TARGET_FOOT_RATIO,
};
use crate::data::Dataset;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Schema identifier written into `eval.json`.
pub const SCHEMA: &str = "dfn-eval/1";

/// The whole evaluation (`eval.json`). Non-finite numbers are written as `null`.
#[derive(Clone, Debug, Serialize)]
pub struct EvalReport {
    /// [`SCHEMA`].
    pub schema: String,
    /// The model evaluated.
    pub model: ModelInfo,
    /// Sizes used.
    pub options: OptionsInfo,
    /// The prefix start, when `--prefix` was given.
    pub prefix: Option<PrefixInfo>,
    /// Data-side statistics.
    pub data: DataInfo,
    /// Figures per start (seed states, then the prefix).
    pub starts: Vec<StartReport>,
    /// Fig. 8-style latent spreads (first seed state).
    pub latent_pca: Option<LatentReport>,
    /// Control figures (`None`: the model takes no control).
    pub control: Option<super::control_report::ControlReport>,
    /// Targets, one row per start and figure.
    pub targets: Vec<TargetRow>,
    /// Every target passed.
    pub all_pass: bool,
    /// PNG files written (relative to the output directory).
    pub plots: Vec<String>,
    /// Wall time per phase (s).
    pub timing_s: BTreeMap<String, f64>,
}

/// The model evaluated.
#[derive(Clone, Debug, Serialize)]
pub struct ModelInfo {
    /// File path.
    pub path: String,
    /// Manifest name.
    pub name: String,
    /// A test fixture (random weights): its figures are expected to fail.
    pub fixture: bool,
    /// File checksum, hex.
    pub fingerprint: String,
    /// Whether the model has foot contacts (so the foot lock can run).
    pub foot_contacts: bool,
    /// The file's sampling scales at temperature 1.
    pub sampling: dfn::model::Sampling,
    /// The file's sampling of undirected characters (`ControlSpec::free_sampling`; the
    /// `sampling` when it states none).
    pub free_sampling: dfn::model::Sampling,
    /// Ticks per second.
    pub rate_hz: f64,
    /// Parameters.
    pub parameters: usize,
    /// Seed states with their manifest classes.
    pub seed_states: Vec<SeedInfo>,
}

/// A seed state of the manifest.
#[derive(Clone, Debug, Serialize)]
pub struct SeedInfo {
    /// Name.
    pub name: String,
    /// Class.
    pub class: String,
}

/// Sizes used.
#[derive(Clone, Debug, Serialize)]
pub struct OptionsInfo {
    /// `--quick`.
    pub quick: bool,
    /// Worker threads.
    pub threads: usize,
    /// Stability rollouts per start.
    pub stability_rollouts: usize,
    /// Ticks per stability rollout.
    pub stability_ticks: usize,
    /// Every n-th stability tick enters the Fréchet fit.
    pub fd_stride: usize,
    /// Diversity rollouts per start.
    pub diversity_rollouts: usize,
    /// Ticks per diversity rollout.
    pub diversity_ticks: usize,
    /// Rollouts of the latent scatter.
    pub latent_rollouts: usize,
    /// Sampling temperature of the rollouts.
    pub temperature: f32,
    /// Sampling scales that replaced the model's (`None`: the model's own, `model.sampling`).
    pub sampling: Option<dfn::model::Sampling>,
    /// Undirected characters' sampling that replaced the model's (`None`: the model's own).
    pub free_sampling: Option<dfn::model::Sampling>,
    /// Style guidance that replaced the model's (`None`: the model's own).
    pub style_guidance: Option<f32>,
    /// Whether the characters' foot lock was asked for (it runs when the model has contacts).
    pub foot_lock: bool,
    /// Whether the characters' command tracking ran (`docs/control.md`).
    pub command_tracking: bool,
    /// The RNG seed set (0: the standard one; `--seed-offset`).
    pub seed_offset: u64,
}

impl From<&EvalOptions> for OptionsInfo {
    fn from(o: &EvalOptions) -> Self {
        OptionsInfo {
            quick: o.quick,
            threads: o.threads,
            stability_rollouts: o.stability_rollouts,
            stability_ticks: o.stability_ticks,
            fd_stride: o.fd_stride,
            diversity_rollouts: o.diversity_rollouts,
            diversity_ticks: o.diversity_ticks,
            latent_rollouts: o.latent_rollouts,
            temperature: o.temperature,
            sampling: o.sampling,
            free_sampling: o.free_sampling,
            style_guidance: o.style_guidance,
            foot_lock: o.foot_lock,
            command_tracking: o.command_tracking,
            seed_offset: o.seed_offset,
        }
    }
}

/// The `--prefix` start.
#[derive(Clone, Debug, Serialize)]
pub struct PrefixInfo {
    /// BVH path.
    pub path: String,
    /// Detected skeleton family.
    pub family: String,
    /// Frames in the file.
    pub source_frames: usize,
    /// Frames primed (model rate, after trimming).
    pub frames: usize,
    /// Leading T-pose frames removed.
    pub trimmed: usize,
}

/// Data-side statistics.
#[derive(Clone, Debug, Serialize)]
pub struct DataInfo {
    /// Data directory.
    pub dir: String,
    /// Clips.
    pub clips: usize,
    /// Frames.
    pub frames: usize,
    /// Minutes at the data rate.
    pub minutes: f64,
    /// Per class (and `all`).
    pub classes: BTreeMap<String, DataClassInfo>,
    /// Largest world joint speed (m/s), raw.
    pub max_joint_speed: f64,
    /// Robust data maximum joint speed (m/s) the explosion limit is 2x of.
    pub robust_max_joint_speed: f64,
    /// Hips height range (m).
    pub hips_range: [f64; 2],
    /// Explosion limits derived from the data.
    pub explosion_limits: ExplosionLimits,
    /// Foot joints of the skating measure.
    pub foot_joints: Vec<String>,
    /// Ground height per foot joint (m).
    pub foot_ground: Vec<f64>,
    /// Principal components of the Fréchet space.
    pub fd_components: usize,
    /// Variance of the standardised features those components explain.
    pub fd_explained_variance: f64,
    /// Nearest-neighbour reference frames.
    pub nn_references: usize,
    /// Labeller accuracy on held-out frames.
    pub nn_held_out_accuracy: f64,
    /// Per class, `[windows, of the class]` of the held-out clips' own 2-s windows
    /// labelled like a stream's style (`DataStats::nn_held_out_windows`).
    pub nn_held_out_windows: BTreeMap<String, [usize; 2]>,
}

/// One class of the data.
#[derive(Clone, Debug, Serialize)]
pub struct DataClassInfo {
    /// Clips.
    pub clips: usize,
    /// Frames.
    pub frames: usize,
    /// Training frames.
    pub train_frames: usize,
    /// Held-out frames.
    pub held_out_frames: usize,
    /// Mean root-relative joint speed (m/s).
    pub mean_pose_speed: f64,
    /// Mean root-relative joint acceleration (m/s²): the jitter reference.
    pub mean_pose_accel: f64,
    /// Random-frame APD (m).
    pub apd: f64,
    /// 5/50/95th percentiles of the distance to the class mean pose (m).
    pub dist_to_mean: [f64; 3],
    /// Foot skating of the data.
    pub foot: FootSkateResult,
}

impl DataInfo {
    /// From the dataset and its statistics.
    pub fn new(data: &Dataset, dir: &Path, s: &DataStats) -> DataInfo {
        let frames: usize = data.clips.iter().map(|c| c.frames()).sum();
        DataInfo {
            dir: dir.display().to_string(),
            clips: data.clips.len(),
            frames,
            minutes: frames as f64 / s.rate_hz / 60.0,
            classes: s
                .classes
                .iter()
                .map(|(k, c)| {
                    (
                        k.clone(),
                        DataClassInfo {
                            clips: c.clips,
                            frames: c.frames,
                            train_frames: c.train_frames,
                            held_out_frames: c.held_out_frames,
                            mean_pose_speed: c.mean_pose_speed,
                            mean_pose_accel: c.mean_pose_accel,
                            apd: c.apd,
                            dist_to_mean: c.dist_to_mean,
                            foot: c.foot,
                        },
                    )
                })
                .collect(),
            max_joint_speed: s.max_joint_speed,
            robust_max_joint_speed: s.robust_max_joint_speed,
            hips_range: s.hips_range,
            explosion_limits: s.limits,
            foot_joints: FOOT_JOINTS.iter().map(|n| n.to_string()).collect(),
            foot_ground: s.foot_ground.clone(),
            fd_components: FD_COMPONENTS.min(s.fd.dim()),
            fd_explained_variance: s.fd.pca.explained,
            nn_references: s.nn.len(),
            nn_held_out_accuracy: s.nn_held_out_accuracy,
            nn_held_out_windows: s.nn_held_out_windows.clone(),
        }
    }
}

/// All figures of one start.
#[derive(Clone, Debug, Serialize)]
pub struct StartReport {
    /// Start name.
    pub name: String,
    /// `seed_state` or `prefix`.
    pub kind: String,
    /// Manifest class.
    pub model_class: String,
    /// Data class compared against.
    pub data_class: String,
    /// Stability.
    pub stability: StabilityReport,
    /// Diversity.
    pub diversity: DiversityReport,
    /// Realism.
    pub realism: RealismReport,
    /// Foot skating.
    pub foot_skating: FootReport,
    /// Transitions.
    pub transitions: TransitionReport,
    /// Fig. 9 (distance to the mean pose over time).
    pub fig9: Fig9Report,
}

/// Stability of the long rollouts.
#[derive(Clone, Debug, Serialize)]
pub struct StabilityReport {
    /// Rollouts.
    pub rollouts: usize,
    /// Ticks each.
    pub ticks_per_rollout: usize,
    /// Frozen-window length (s).
    pub frozen_window_s: f64,
    /// Frozen threshold on the window's mean root-relative joint speed (m/s).
    pub frozen_speed_threshold: f64,
    /// Reference (not a target): fraction of the data class's own 2-s windows (real motion)
    /// below that threshold.
    pub data_frozen_fraction: f64,
    /// Reference (not a target): the same fraction over the windows of every class's clips,
    /// i.e. of real motion that moves between all the classes, as a mixed model's long
    /// rollouts do.
    pub data_mixture_frozen_fraction: f64,
    /// Summed counts.
    pub total: StabilityCounts,
    /// Counts per rollout.
    pub per_rollout: Vec<StabilityCounts>,
}

/// Diversity.
#[derive(Clone, Debug, Serialize)]
pub struct DiversityReport {
    /// Rollouts.
    pub rollouts: usize,
    /// APD (m) at 1 s.
    pub apd_1s: f64,
    /// APD at 4 s.
    pub apd_4s: f64,
    /// APD at 10 s.
    pub apd_10s: f64,
    /// APD between random frames of the data class.
    pub data_apd: f64,
    /// `[t (s), APD]` every half second.
    pub apd_curve: Vec<[f64; 2]>,
}

/// Realism: Fréchet distances in the standardised, PCA-reduced feature space.
#[derive(Clone, Debug, Serialize)]
pub struct RealismReport {
    /// Reference class (held-out frames of it).
    pub reference: String,
    /// Generated frames fitted.
    pub generated_frames: usize,
    /// Held-out reference frames.
    pub reference_frames: usize,
    /// FD(generated, held-out).
    pub fd_generated: f64,
    /// FD(training data, held-out).
    pub fd_floor: f64,
    /// FD(static mean pose, held-out).
    pub fd_ceiling: f64,
    /// `(fd_generated - fd_floor) / (fd_ceiling - fd_floor)`.
    pub normalised: f64,
    /// Reference (not a target): the normalised FD of every class's training frames against
    /// the same held-out frames, i.e. what real motion in the data's mix of classes (the
    /// long-run mix of a mixed model that transitions) scores against this reference.
    pub data_mixture_normalised: f64,
    /// Length (s) of the early window.
    pub early_seconds: f64,
    /// Generated frames in the early window (every frame of the first `early_seconds` of
    /// each stability rollout).
    pub early_frames: usize,
    /// Reference (not a target): the normalised FD of those early frames alone, i.e. how
    /// close the motion right after the start is to the start class, before the rollouts
    /// have moved on to other classes.
    pub early_normalised: f64,
}

/// Foot skating, generated vs data.
#[derive(Clone, Debug, Serialize)]
pub struct FootReport {
    /// Generated.
    pub generated: FootSkateResult,
    /// Data of the class.
    pub data: FootSkateResult,
    /// Generated / data mean contact speed.
    pub ratio: f64,
}

impl FootReport {
    /// The "feet on the floor" row's value: generated / data median lowest-foot height.
    pub fn floor_value(&self) -> String {
        format!(
            "{:.3} / {:.3} m",
            self.generated.lowest_median, self.data.lowest_median
        )
    }

    /// The "feet on the floor" row's target.
    pub fn floor_target(&self) -> String {
        format!("within {TARGET_FOOT_HEIGHT_M} m")
    }

    /// The "feet on the floor" check: the medians within [`TARGET_FOOT_HEIGHT_M`].
    pub fn floor_check(&self) -> Check {
        Check::AtMost(
            (self.generated.lowest_median - self.data.lowest_median).abs(),
            TARGET_FOOT_HEIGHT_M,
        )
    }
}

/// Action transitions by nearest-training-frame class.
#[derive(Clone, Debug, Serialize)]
pub struct TransitionReport {
    /// Labels per second.
    pub label_hz: f64,
    /// Minimum persistence of a new label (s).
    pub min_run_s: f64,
    /// Generated minutes labelled.
    pub minutes: f64,
    /// Transitions counted.
    pub transitions: usize,
    /// Transitions per minute.
    pub per_minute: f64,
    /// Class names (index order of the occupancies).
    pub classes: Vec<String>,
    /// Fraction of labels per class.
    pub occupancy: Vec<f64>,
    /// Labels counted.
    pub labelled: usize,
    /// Length of one occupancy bin (s).
    pub bin_s: f64,
    /// Occupancy per time bin (bins x classes).
    pub occupancy_over_time: Vec<Vec<f64>>,
}

/// Fig. 9: distance (m) of the root-relative pose to the data class's mean pose.
#[derive(Clone, Debug, Serialize)]
pub struct Fig9Report {
    /// Data class of the mean pose and band.
    pub data_class: String,
    /// Data 5th percentile.
    pub data_p5: f64,
    /// Data median.
    pub data_p50: f64,
    /// Data 95th percentile.
    pub data_p95: f64,
    /// Diversity rollouts: `[t (s), mean, p5, p95]` over rollouts, every 0.1 s.
    pub series: Vec<[f64; 4]>,
    /// Stability rollouts: per-second mean distance, one list per rollout.
    pub long_mean_per_s: Vec<Vec<f64>>,
}

/// Fig. 8-style latent spread.
#[derive(Clone, Debug, Serialize)]
pub struct LatentReport {
    /// Start the rollouts came from.
    pub start: String,
    /// Rollouts.
    pub rollouts: usize,
    /// Ticks of the two snapshots.
    pub ticks: [u64; 2],
    /// Total standard deviation `sqrt(tr cov)` of z at the two ticks.
    pub z_spread: [f64; 2],
    /// Same for s.
    pub s_spread: [f64; 2],
    /// Variance fraction of the 2-D PCA of z (both ticks pooled).
    pub z_pca_explained: f64,
    /// Same for s.
    pub s_pca_explained: f64,
}

/// Spread and 2-D PCA of the latents of `lat` (per rollout: `(z, s)` at both ticks).
pub fn latent_report(start: &str, lat: &[[(Vec<f32>, Vec<f32>); 2]]) -> Option<LatentReport> {
    if lat.len() < 2 {
        return None;
    }
    let spread = |slot: usize, z: bool| -> f64 {
        let pick = |l: &(Vec<f32>, Vec<f32>)| if z { l.0.clone() } else { l.1.clone() };
        let d = pick(&lat[0][slot]).len();
        let mut a = GaussAcc::new(d);
        for l in lat {
            let v: Vec<f64> = pick(&l[slot]).iter().map(|&x| x as f64).collect();
            a.push(&v);
        }
        let g = a.finish();
        (0..d).map(|i| g.cov[i * d + i]).sum::<f64>().sqrt()
    };
    Some(LatentReport {
        start: start.to_string(),
        rollouts: lat.len(),
        ticks: LATENT_TICKS,
        z_spread: [spread(0, true), spread(1, true)],
        s_spread: [spread(0, false), spread(1, false)],
        z_pca_explained: latent_pca(lat, true).explained,
        s_pca_explained: latent_pca(lat, false).explained,
    })
}

/// The 2-D PCA of z (`z = true`) or s over both ticks pooled.
pub fn latent_pca(lat: &[[(Vec<f32>, Vec<f32>); 2]], z: bool) -> Pca {
    let pick = |l: &(Vec<f32>, Vec<f32>)| if z { l.0.clone() } else { l.1.clone() };
    let d = pick(&lat[0][0]).len();
    let mut a = GaussAcc::new(d);
    for l in lat {
        for t in l {
            let v: Vec<f64> = pick(t).iter().map(|&x| x as f64).collect();
            a.push(&v);
        }
    }
    Pca::from_gaussian(&a.finish(), 2)
}

/// One target check.
#[derive(Clone, Debug, Serialize)]
pub struct TargetRow {
    /// Start name.
    pub start: String,
    /// Figure.
    pub figure: String,
    /// Measured value (shown as text).
    pub value: String,
    /// The target.
    pub target: String,
    /// Passed.
    pub pass: bool,
    /// How near the target the value is: 1 when met, else the target's share of the value
    /// ([`Check::credit`]). Selection sums it (docs/training.md, "Selection").
    pub credit: f64,
}

/// A figure measured against its target.
#[derive(Clone, Copy, Debug)]
pub enum Check {
    /// `value <= target`.
    AtMost(f64, f64),
    /// `value >= target`.
    AtLeast(f64, f64),
    /// A condition that holds or does not (no measure of nearness).
    Holds(bool),
}

impl Check {
    /// Whether the target is met.
    pub fn pass(self) -> bool {
        match self {
            Check::AtMost(v, t) => v <= t,
            Check::AtLeast(v, t) => v >= t,
            Check::Holds(b) => b,
        }
    }

    /// 1 when met; else `target / value` for [`Check::AtMost`] and `value / target` for
    /// [`Check::AtLeast`], in [0, 1]; 0 for a condition that fails, a zero target or a
    /// non-finite value.
    pub fn credit(self) -> f64 {
        if self.pass() {
            return 1.0;
        }
        let share = match self {
            Check::AtMost(v, t) => t / v,
            Check::AtLeast(v, t) => v / t,
            Check::Holds(_) => 0.0,
        };
        if share.is_finite() {
            share.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
}

/// The targets of `docs/evaluation.md`, per start: 0 NaN ticks, 0 frozen windows, 0 explosions; APD
/// rising from 1 s (APD(1 s) < APD(4 s) and APD(10 s) >= 0.95 APD(4 s)) and APD(4 s) >= 0.5x the
/// data APD; normalised Fréchet <= 0.3; foot skating <= 2x the data's; the lowest foot's median
/// height within 0.03 m of the data's. Then, for a model with
/// control, the control rows ([`control_targets`](super::control_report::control_targets)).
pub fn targets(rep: &EvalReport) -> Vec<TargetRow> {
    let mut v = Vec::new();
    for s in &rep.starts {
        let mut row = |figure: &str, value: String, target: String, check: Check| {
            v.push(TargetRow {
                start: s.name.clone(),
                figure: figure.into(),
                value,
                target,
                pass: check.pass(),
                credit: check.credit(),
            })
        };
        let t = &s.stability.total;
        row(
            "nan ticks",
            t.nan_ticks.to_string(),
            "0".into(),
            Check::AtMost(t.nan_ticks as f64, 0.0),
        );
        row(
            "frozen windows",
            format!("{} / {}", t.frozen_windows, t.windows),
            "0".into(),
            Check::AtMost(t.frozen_windows as f64, 0.0),
        );
        row(
            "explosion ticks",
            t.explosion_ticks.to_string(),
            "0".into(),
            Check::AtMost(t.explosion_ticks as f64, 0.0),
        );
        let d = &s.diversity;
        row(
            "APD rises 1s->4s->10s",
            format!("{:.3} {:.3} {:.3}", d.apd_1s, d.apd_4s, d.apd_10s),
            "a1 < a4, a10 >= 0.95 a4".into(),
            Check::Holds(d.apd_1s < d.apd_4s && d.apd_10s >= 0.95 * d.apd_4s),
        );
        row(
            "APD(4s) / data APD",
            format!("{:.3} / {:.3}", d.apd_4s, d.data_apd),
            format!(">= {TARGET_APD_FRACTION}"),
            Check::AtLeast(d.apd_4s, TARGET_APD_FRACTION * d.data_apd),
        );
        row(
            "normalised FD",
            format!("{:.3}", s.realism.normalised),
            format!("<= {TARGET_FD}"),
            Check::AtMost(s.realism.normalised, TARGET_FD),
        );
        let f = &s.foot_skating;
        row(
            "foot skating gen/data",
            if f.generated.contacts == 0 {
                format!("no contact / {:.3} m/s", f.data.mean_contact_speed)
            } else {
                format!(
                    "{:.3} / {:.3} m/s",
                    f.generated.mean_contact_speed, f.data.mean_contact_speed
                )
            },
            format!("<= {TARGET_FOOT_RATIO}x"),
            Check::AtMost(f.ratio, TARGET_FOOT_RATIO),
        );
        row(
            "feet on the floor",
            f.floor_value(),
            f.floor_target(),
            f.floor_check(),
        );
    }
    if let Some(c) = &rep.control {
        v.extend(super::control_report::control_targets(c));
    }
    v
}

/// The PASS/FAIL table as text.
pub fn targets_table(rep: &EvalReport) -> String {
    // Column width: the longest entry, at least `floor`; `empty` without rows.
    let width = |len: fn(&TargetRow) -> usize, empty: usize, floor: usize| {
        rep.targets
            .iter()
            .map(len)
            .max()
            .unwrap_or(empty)
            .max(floor)
    };
    let w0 = width(|t| t.start.len(), 5, 5);
    let w1 = width(|t| t.figure.len(), 6, 0);
    let w2 = width(|t| t.value.len(), 5, 5);
    let mut s = format!(
        "{:<w0$}  {:<w1$}  {:<w2$}  {:<24}  result\n",
        "start", "figure", "value", "target"
    );
    for t in &rep.targets {
        s.push_str(&format!(
            "{:<w0$}  {:<w1$}  {:<w2$}  {:<24}  {}\n",
            t.start,
            t.figure,
            t.value,
            t.target,
            if t.pass { "PASS" } else { "FAIL" }
        ));
    }
    let passed = rep.targets.iter().filter(|t| t.pass).count();
    s.push_str(&format!(
        "{passed}/{} targets passed{}\n",
        rep.targets.len(),
        if rep.model.fixture {
            " (FIXTURE model with random weights: failures are expected)"
        } else {
            ""
        }
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::Check;

    #[test]
    fn credit_is_one_when_met_and_the_share_of_the_target_otherwise() {
        assert_eq!(Check::AtMost(0.1, 0.15).credit(), 1.0);
        assert_eq!(Check::AtMost(0.3, 0.15).credit(), 0.5);
        assert_eq!(Check::AtLeast(0.4, 0.8).credit(), 0.5);
        assert_eq!(Check::AtLeast(0.9, 0.8).credit(), 1.0);
        assert_eq!(Check::AtMost(3.0, 0.0).credit(), 0.0);
        assert_eq!(Check::AtMost(f64::NAN, 0.15).credit(), 0.0);
        assert!(!Check::AtMost(f64::NAN, 0.15).pass());
        assert_eq!(Check::AtLeast(-1.0, 0.8).credit(), 0.0);
        assert_eq!(Check::Holds(false).credit(), 0.0);
        assert_eq!(Check::Holds(true).credit(), 1.0);
    }
}

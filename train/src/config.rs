//! Training configuration (RON).

use crate::data::{DataOptions, OffFloorPolicy};
use crate::eval::EvalSizes;
use serde::{Deserialize, Serialize};

/// One optimisation stage.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StageConfig {
    /// Optimiser steps.
    pub steps: usize,
    /// Batch size (frames for the auto-encoder, windows otherwise).
    pub batch: usize,
    /// Adam learning rate.
    pub lr: f64,
}

/// The dynamics stage.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DynamicsConfig {
    /// Optimiser steps, batch, learning rate.
    pub stage: StageConfig,
    /// Window length in frames.
    pub window: usize,
    /// KL weight ramps linearly from 0 to 1 over this many steps (KL warm-up).
    pub kl_warmup: usize,
    /// Free bits: the KL of each latent (s, f) per step is clamped below at
    /// `free_bits * dims` nats.
    pub free_bits: f32,
    /// Likelihood scale of z (in units of z's per-dimension std): weight `1 / (2 sigma^2)`.
    pub z_sigma: f32,
    /// Likelihood scale of m.
    pub m_sigma: f32,
    /// Likelihood scale of the frame-to-frame change of z (in units of the per-dimension std
    /// of `z_t - z_{t-1}` over the training clips): the term
    /// `|((z'_t - z'_{t-1}) - (z_t - z_{t-1})) / (sigma std_dz)|^2 / 2` on the reconstructed z'
    /// of consecutive frames of a window. It makes reconstruction errors smooth in time
    /// instead of white, so the prior does not learn frame-to-frame jitter. `None`: off.
    #[serde(default)]
    pub dz_sigma: Option<f32>,
    /// Weight of the prior-path term: each step also runs the generation path of the runtime
    /// from the same state h (f sampled from p(f|h), m' = M(f, h), s sampled from p(s|h, m'),
    /// z' = Z(s, h)) and adds `prior_path * (-log p(m_t | f, h) - log p(z_t | s, h))` with the
    /// same likelihood scales. The posterior path alone never runs the priors' own samples
    /// through the networks; this term trains the sampled path the runtime streams. `None`: off.
    #[serde(default)]
    pub prior_path: Option<f32>,
    /// Prior rollout `(weight, steps)`: once per window, from the (posterior-driven) state at a
    /// random frame t0, the runtime's generation path runs `steps` ticks on its own samples
    /// (f, s from the priors, the GRU fed with them) and
    /// `weight * sum_k -log p(z_{t0+k} | rollout)` (z likelihood scale) is added, averaged over
    /// the steps. The rollout draws its noise at the config's `sampling` scales (the plain
    /// prior when absent): the path the exported model streams. It trains the priors to continue a state primed on data the way the data
    /// continues. `None`: off.
    #[serde(default)]
    pub prior_rollout: Option<(f32, usize)>,
    /// Draw each row's prior rollout at the noise scales of its mode, as the runtime streams
    /// (docs/control.md, "Sampling by mode"): a row whose window keeps the velocity or turn
    /// group is *directed* and rolls at `sampling`; every other row (all groups dropped, or
    /// the style alone) rolls at `control.free_sampling`. Needs both set; `false` (the
    /// default) rolls every row at `sampling`.
    #[serde(default)]
    pub rollout_by_mode: bool,
    /// Exponential moving average of the weights: after every step the average moves toward
    /// the live weights by `1 - min(decay, (1 + step) / (10 + step))`, and the average (not
    /// the last step's weights) is what checkpoints monitor and the stage exports. `None`
    /// (the default) exports the last step's weights.
    #[serde(default)]
    pub ema: Option<f32>,
    /// Weight of the TD (temporal-difference) terms.
    pub td_weight: f32,
    /// Largest TD skip in frames.
    pub td_max_skip: usize,
    /// Stop after this many steps of the `stage.steps` schedule (the learning-rate schedule
    /// still spans `stage.steps`); `None` runs them all.
    #[serde(default)]
    pub stop_after: Option<usize>,
    /// Choose the exported dynamics by evaluation (docs/training.md, "Selection"): several
    /// candidates trained side by side, their late checkpoints scored by quick evaluations.
    /// `None` (the default) exports the one run's last weights.
    #[serde(default)]
    pub select: Option<SelectConfig>,
}

/// How the dynamics stage chooses what it exports (docs/training.md, "Selection").
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SelectConfig {
    /// Dynamics runs trained side by side, one thread each: candidate 0 continues the run's
    /// random streams, candidate k > 0 starts from seed `seed + k`.
    pub candidates: usize,
    /// Every checkpoint from this step on, and the stage's end, is scored.
    pub from_step: usize,
    /// Quick evaluations per score, each under its own set of RNG seeds
    /// ([`SELECT_SEED_OFFSET`] + i, apart from the sets `dfn eval` uses by default); the score
    /// is their mean sum of the targets' credits (1 for a target met, less the further off).
    pub evaluations: usize,
    /// Targets whose credit counts more in the score. `None`: every target counts once.
    #[serde(default)]
    pub favour: Option<Favour>,
    /// How much each evaluation measures (absent: `Quick`; `Selection` runs the locomotion
    /// figures at full length).
    #[serde(default = "quick_sizes")]
    pub sizes: EvalSizes,
    /// Write the model of every scored checkpoint to `select/<candidate>/step<N>.dfn` in the
    /// work directory, so that other scores can be tried on them without training again.
    #[serde(default)]
    pub keep: bool,
    /// With `keep`: after the stage, this many of the best-scored kept checkpoints (over every
    /// candidate) are evaluated once more at `dfn eval`'s full sizes under the seed set
    /// [`FINAL_SEED_OFFSET`], and the one that meets the most targets (ties: the higher
    /// weighted credit) is exported (docs/training.md, "Selection"). 0: the best score is.
    #[serde(default)]
    pub finalists: usize,
}

impl SelectConfig {
    /// Refuse finalists without kept checkpoints to take them from.
    pub fn validate(&self) -> Result<(), String> {
        if self.finalists > 0 && !self.keep {
            return Err(format!(
                "dynamics.select.finalists: {} needs keep: true (the finalists are the kept \
                 checkpoints' files)",
                self.finalists
            ));
        }
        Ok(())
    }
}

fn quick_sizes() -> EvalSizes {
    EvalSizes::Quick
}

/// Targets a selection weighs more: what a game needs most (docs/training.md, "Selection").
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Favour {
    /// A target whose figure starts with one of these (e.g. `"walk: "`, `"circle:"`)...
    pub figures: Vec<String>,
    /// ...counts this many times.
    pub weight: f64,
}

impl Favour {
    /// The weight of the target with figure `figure`.
    pub fn weight_of(&self, figure: &str) -> f64 {
        if self.figures.iter().any(|f| figure.starts_with(f.as_str())) {
            self.weight
        } else {
            1.0
        }
    }
}

/// The first `dfn eval --seed-offset` of the selection's evaluations.
pub const SELECT_SEED_OFFSET: u64 = 1000;

/// The `dfn eval --seed-offset` of the finalists' evaluations ([`SelectConfig::finalists`]):
/// apart from the selection's sets and from the sets `dfn eval` reports by default.
pub const FINAL_SEED_OFFSET: u64 = 2000;

/// Sizes of the latent variables and the GRU.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DimsConfig {
    /// Pose code.
    pub z_pose: usize,
    /// Velocity code.
    pub z_vel: usize,
    /// Future summary.
    pub m: usize,
    /// Dynamics GRU hidden size.
    pub h: usize,
    /// Dynamics GRU layers.
    pub h_layers: usize,
    /// Current latent.
    pub s: usize,
    /// Future latent.
    pub f: usize,
    /// Trajectory horizon (frames).
    pub horizon: usize,
}

impl DimsConfig {
    /// The model-file dims for a skeleton of `joints` joints and a control vector of
    /// `control` values (0: no control).
    pub fn dims(&self, joints: usize, control: usize) -> dfn::model::Dims {
        dfn::model::Dims {
            joints,
            feature: 3 * joints + 4,
            z_pose: self.z_pose,
            z_vel: self.z_vel,
            m: self.m,
            h: self.h,
            h_layers: self.h_layers,
            s: self.s,
            f: self.f,
            horizon: self.horizon,
            control,
        }
    }
}

/// Hidden widths of every network.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct HiddenConfig {
    /// PoseEnc.
    pub pose_enc: Vec<usize>,
    /// Quaternion decoder.
    pub dec_quat: Vec<usize>,
    /// Velocity decoder.
    pub dec_vel: Vec<usize>,
    /// Future prior.
    pub prior_f: Vec<usize>,
    /// Future summary MLP.
    pub m_net: Vec<usize>,
    /// Current prior.
    pub prior_s: Vec<usize>,
    /// Pose feature MLP.
    pub z_net: Vec<usize>,
    /// Posterior of s.
    pub post_s: Vec<usize>,
    /// Posterior of f.
    pub post_f: Vec<usize>,
    /// TD smoothing posterior q(s_t1 | s_t2, h_t1, h_t2).
    pub td_q: Vec<usize>,
    /// TD skip predictor s_t2 ~ p(s_t1, dt).
    pub td_skip: Vec<usize>,
}

/// Control (`docs/control.md`): the future prior and posterior take a control vector computed
/// from the data, each group dropped with probability `dropout` per row and window.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ControlConfig {
    /// Probability of dropping each group (style, velocity, turn) independently.
    pub dropout: f32,
    /// Probability of dropping all groups at once (the unconditioned DFN), before the
    /// per-group dropout (absent: 0).
    #[serde(default)]
    pub dropout_all: f32,
    /// Velocities enter the control vector divided by this (m/s).
    pub velocity_scale: f32,
    /// Turn rates enter the control vector divided by this (rad/s).
    pub turn_scale: f32,
    /// Style guidance written into the model (`ControlSpec::style_guidance`, inference only;
    /// chosen by `dfn eval --style-guidance`; absent: 0, off).
    #[serde(default)]
    pub style_guidance: Option<f32>,
    /// Noise scales of undirected characters written into the model
    /// (`ControlSpec::free_sampling`, inference only; chosen by `dfn eval --free-sampling`;
    /// absent: the model's `sampling` in every case).
    #[serde(default)]
    pub free_sampling: Option<dfn::model::Sampling>,
    /// Seconds of the windows the per-style speed and turn ranges of the model file are
    /// measured over (2nd and 98th percentiles of each window's mean): what a style sustains
    /// for that long (absent: the horizon). The runtime clamps commands to them; training
    /// targets stay clamped to the horizon's ranges (docs/training.md, "Control").
    #[serde(default)]
    pub range_window_s: Option<f32>,
}

impl ControlConfig {
    /// The bundled recipe's dropout and scales, nothing written for inference, ranges over
    /// `range_window_s` (tests).
    #[cfg(test)]
    pub(crate) fn for_tests(range_window_s: Option<f32>) -> ControlConfig {
        ControlConfig {
            dropout: 0.25,
            dropout_all: 0.2,
            velocity_scale: 2.0,
            turn_scale: 1.5,
            style_guidance: None,
            free_sampling: None,
            range_window_s,
        }
    }

    /// Refuse a range window outside 0.1..=10 s.
    pub fn validate(&self) -> Result<(), String> {
        match self.range_window_s {
            Some(s) if !(0.1..=10.0).contains(&s) => Err(format!(
                "control.range_window_s: {s} must be within 0.1..=10 seconds"
            )),
            _ => Ok(()),
        }
    }
}

/// Time-scale augmentation: every training clip of the listed classes is also trained on
/// played `k` times as fast, for every `k` of `time_scales`. The held-out clips, the data
/// statistics and the per-style ranges the model file records stay those of the recorded data.
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct AugmentConfig {
    /// Playback speed factors (each within 0.5..=2, not 1).
    pub time_scales: Vec<f64>,
    /// Classes to augment (empty: all).
    pub classes: Vec<String>,
}

impl AugmentConfig {
    /// Refuse factors outside 0.5..=2 or equal to 1.
    pub fn validate(&self) -> Result<(), String> {
        for &k in &self.time_scales {
            if !(0.5..=2.0).contains(&k) || k == 1.0 {
                return Err(format!(
                    "augment.time_scales: {k} must be within 0.5..=2 and not 1"
                ));
            }
        }
        Ok(())
    }
}

/// A training run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Model name.
    pub name: String,
    /// RNG seed (weights init order, sampling, noise).
    pub seed: u64,
    /// Data families (`cmu`, `cmu_daz`).
    pub families: Vec<String>,
    /// Classes to keep (empty: all).
    pub classes: Vec<String>,
    /// At most this many clips per family (0: all) — for smoke runs.
    pub max_clips: usize,
    /// Hold out every n-th clip of classes with >= 3 clips.
    pub hold_out_every: usize,
    /// Keep the clips whose performer is off the floor (`docs/training.md`, data pipeline
    /// step 5), which are left out by default.
    #[serde(default)]
    pub keep_off_floor: bool,
    /// Keep the clips whose performer is off the floor, with their ground brought to the
    /// floor frame by frame (`docs/training.md`, data pipeline step 5). Not with
    /// `keep_off_floor`.
    #[serde(default)]
    pub flatten_off_floor: bool,
    /// Class sampling exponent: windows are drawn by class with probability proportional to
    /// (frames of the class)^exponent, then uniformly inside the class. `None`: 0.5 (sqrt);
    /// 0 draws every class equally often.
    #[serde(default)]
    pub class_balance: Option<f64>,
    /// Time-scaled copies of training clips added to the training windows (`None`: none;
    /// `docs/training.md`, "Time-scale augmentation").
    #[serde(default)]
    pub augment: Option<AugmentConfig>,
    /// Sizes.
    pub dims: DimsConfig,
    /// Hidden widths.
    pub hidden: HiddenConfig,
    /// Clamp of every log standard deviation (stored in the model; the runtime applies it).
    pub log_sigma_clamp: [f32; 2],
    /// Weight of the auxiliary quaternion loss of the auto-encoder.
    pub quat_weight: f32,
    /// Weight of the seq2seq smoothness term.
    pub smooth_weight: f32,
    /// Gradient clipping (L2 norm per parameter tensor).
    pub grad_clip: f32,
    /// Stage 1: pose auto-encoder.
    pub ae: StageConfig,
    /// Stage 2: trajectory seq2seq.
    pub traj: StageConfig,
    /// Stage 3: dynamics.
    pub dynamics: DynamicsConfig,
    /// Start from the tensors of this model file (a `.dfn` exported by this trainer) instead of
    /// a random initialisation: a stage with `steps: 0` keeps that model's networks unchanged
    /// (the trajectory stage then needs only its encoder, which every export holds), a stage
    /// with steps fine-tunes them on its own schedule. `None`: train from scratch.
    #[serde(default)]
    pub init: Option<String>,
    /// Sampling scales written into the exported model ([`dfn::model::Sampling`]; absent: the
    /// plain prior). Chosen by evaluating the trained model (`dfn eval --sampling`).
    #[serde(default)]
    pub sampling: Option<dfn::model::Sampling>,
    /// Control (`None`: an unconditioned model, as the paper's).
    #[serde(default)]
    pub control: Option<ControlConfig>,
    /// Frames of a training clip used to prime each seed state.
    pub seed_prefix_frames: usize,
    /// Checkpoint every this many steps.
    pub checkpoint_every: usize,
    /// Where checkpoints, logs and plots go.
    pub work_dir: String,
    /// The exported model file.
    pub out: String,
}

impl TrainConfig {
    /// Parse RON.
    pub fn from_ron(text: &str) -> Result<TrainConfig, String> {
        ron::from_str(text).map_err(|e| e.to_string())
    }

    /// Read a RON file.
    pub fn load(path: &std::path::Path) -> Result<TrainConfig, String> {
        let t = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::from_ron(&t).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The data options of the run (families, classes, held-out split, clips off the floor);
    /// refuses `keep_off_floor` together with `flatten_off_floor`.
    pub fn data_options(&self) -> Result<DataOptions, String> {
        Ok(DataOptions {
            families: self.families.clone(),
            classes: self.classes.clone(),
            hold_out_every: self.hold_out_every,
            max_clips: self.max_clips,
            off_floor: match (self.keep_off_floor, self.flatten_off_floor) {
                (false, false) => OffFloorPolicy::Leave,
                (true, false) => OffFloorPolicy::Keep,
                (false, true) => OffFloorPolicy::Flatten,
                (true, true) => {
                    return Err("keep_off_floor and flatten_off_floor exclude each other".into());
                }
            },
        })
    }
}

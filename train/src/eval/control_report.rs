//! The `control` section of `eval.json` ([`ControlReport`], present for a model with control)
//! and its rows of the PASS/FAIL table (`docs/evaluation.md`, "Control").

use super::report::{Check, FootReport, TargetRow};
use serde::Serialize;

/// Target: mean speed-tracking error per style at most this (m/s).
pub const TARGET_SPEED_ERROR: f64 = 0.15;
/// Target: mean turn-rate error per style and mode at most this (deg/s).
pub const TARGET_TURN_ERROR_DEG: f64 = 15.0;
/// Target: mean ticks until the achieved direction follows a 90° change at most this.
pub const TARGET_REDIRECT_90_TICKS: f64 = 15.0;
/// Target: mean ticks until the achieved direction follows a 180° change at most this.
pub const TARGET_REDIRECT_180_TICKS: f64 = 30.0;
/// Target: mean distance (m) of the root to a followed path at most this.
pub const TARGET_PATH_MEAN: f64 = 0.25;
/// Target: largest distance (m) of the root to a followed path at most this.
pub const TARGET_PATH_MAX: f64 = 0.6;
/// Target: path length covered at least this fraction of the commanded distance (speed times
/// duration): a character that stands on the start point is not following the path.
pub const TARGET_PATH_PROGRESS: f64 = 0.8;
/// Target: share of 2-s windows classified as the commanded style at least this.
pub const TARGET_STYLE_SHARE: f64 = 0.9;
/// Target: mean seconds until the classifier agrees with a new style at most this.
pub const TARGET_STYLE_LATENCY_S: f64 = 2.0;
/// Target: foot skating and mean joint acceleration with control on at most this multiple of
/// the data's.
pub const TARGET_CONTROL_RATIO: f64 = 1.5;

/// Everything measured with control on.
#[derive(Clone, Debug, Serialize)]
pub struct ControlReport {
    /// RNG seeds per figure (rollout r uses `200000 + r`).
    pub seeds: usize,
    /// Seconds after the start (and after a command change where stated) that no figure
    /// measures.
    pub settle_s: f64,
    /// The model's styles and what the data supports for them.
    pub styles: Vec<StyleEntry>,
    /// The style and speed of the responsiveness and path runs (`walk` when it has locomotion).
    pub walk_style: Option<String>,
    /// Speed tracking per locomotion style.
    pub speed_tracking: Vec<SpeedTracking>,
    /// Turning per style: moving (locomotion styles) and in place.
    pub turning: Vec<Turning>,
    /// Responsiveness to changes of direction (absent without a locomotion style).
    pub responsiveness: Option<Responsiveness>,
    /// Path following (circle and figure-eight).
    pub paths: Vec<PathFollowing>,
    /// Style adherence, style changes and held-out priming.
    pub style_adherence: StyleAdherence,
    /// Foot skating and joint acceleration with control on, per locomotion style.
    pub quality: Vec<ControlQuality>,
}

/// One style of the model's control spec.
#[derive(Clone, Debug, Serialize)]
pub struct StyleEntry {
    /// Name.
    pub name: String,
    /// Speed range `[lo, hi]` (m/s).
    pub speed: [f32; 2],
    /// Turn-rate range `[lo, hi]` (deg/s, + = left).
    pub turn_deg_s: [f64; 2],
    /// Minutes of training data.
    pub minutes: f32,
    /// Has locomotion (speed `hi` at least 0.3 m/s): velocity commands apply.
    pub locomotion: bool,
    /// The data class of the same name the classifier knows (`None`: the data has none).
    pub data_class: Option<String>,
    /// The seed state the style's runs start from (the first whose class is the style, else
    /// the model's first).
    pub start: String,
}

/// Speed tracking of one style: straight-line commands (`Steering::Along` the start facing).
#[derive(Clone, Debug, Serialize)]
pub struct SpeedTracking {
    /// Style.
    pub style: String,
    /// The style's speed range (m/s).
    pub range: [f32; 2],
    /// Seconds measured per run (after the settle).
    pub seconds: f64,
    /// Window (ticks) of the achieved speed: the model's horizon, as the control is defined.
    pub window_ticks: usize,
    /// One entry per commanded speed.
    pub commands: Vec<SpeedCommand>,
    /// Mean over commands of their error (m/s).
    pub mean_error: f64,
    /// The largest of the commands' errors (m/s): the speed a game would see tracked worst.
    pub worst_error: f64,
}

/// One commanded speed.
#[derive(Clone, Debug, Serialize)]
pub struct SpeedCommand {
    /// Commanded speed (m/s).
    pub commanded: f64,
    /// Achieved mean horizontal root speed per seed (m/s).
    pub achieved: Vec<f64>,
    /// Mean of `achieved`.
    pub mean_achieved: f64,
    /// Mean over seeds of `|achieved - commanded|` (m/s).
    pub error: f64,
}

/// Turning of one style in one mode.
#[derive(Clone, Debug, Serialize)]
pub struct Turning {
    /// Style.
    pub style: String,
    /// `moving` (forward velocity at `speed`) or `in_place` (velocity 0, or none for a style
    /// without locomotion).
    pub mode: String,
    /// Forward speed commanded with the turn (m/s).
    pub speed: f64,
    /// Seconds measured per run.
    pub seconds: f64,
    /// One entry per commanded turn rate.
    pub commands: Vec<TurnCommand>,
    /// Mean over commands of their error (deg/s).
    pub mean_error_deg_s: f64,
}

/// One commanded turn rate.
#[derive(Clone, Debug, Serialize)]
pub struct TurnCommand {
    /// Commanded rate (deg/s, + = left).
    pub commanded_deg_s: f64,
    /// Achieved mean heading rate per seed (deg/s).
    pub achieved_deg_s: Vec<f64>,
    /// Mean of `achieved_deg_s`.
    pub mean_achieved_deg_s: f64,
    /// Mean over seeds of `|achieved - commanded|` (deg/s).
    pub error_deg_s: f64,
}

/// Responsiveness: ticks until the achieved direction of travel follows a new direction.
#[derive(Clone, Debug, Serialize)]
pub struct Responsiveness {
    /// Style.
    pub style: String,
    /// Speed (m/s).
    pub speed: f64,
    /// Seconds walking along the first direction before the change.
    pub lead_s: f64,
    /// The achieved direction is the root displacement over this many ticks.
    pub window_ticks: usize,
    /// Within this angle (deg) of the commanded direction counts as following it.
    pub tolerance_deg: f64,
    /// Ticks observed after the change (a change not followed by then counts as this).
    pub max_ticks: usize,
    /// One entry per change: +90 (left), -90 (right), 180.
    pub changes: Vec<Redirect>,
    /// Mean ticks over the 90° changes (left and right) and seeds.
    pub mean_ticks_90: f64,
    /// Mean ticks over the 180° changes and seeds.
    pub mean_ticks_180: f64,
}

/// One change of direction.
#[derive(Clone, Debug, Serialize)]
pub struct Redirect {
    /// Angle of the change (deg, + = left).
    pub angle_deg: f64,
    /// Ticks until followed, per seed.
    pub ticks: Vec<usize>,
    /// Whether it was followed within `max_ticks`, per seed.
    pub reached: Vec<bool>,
}

/// One path followed with pure pursuit (`eval::paths`).
#[derive(Clone, Debug, Serialize)]
pub struct PathFollowing {
    /// Path (`circle:3`, `eight:3`).
    pub path: String,
    /// Style.
    pub style: String,
    /// Speed (m/s).
    pub speed: f64,
    /// Seconds per run.
    pub seconds: f64,
    /// Look-ahead of the follower (m).
    pub lookahead_m: f64,
    /// Path length (m, one lap).
    pub length_m: f64,
    /// Mean distance (m) of the root to the path after the settle, over ticks and seeds.
    pub mean_distance: f64,
    /// Largest distance (m) after the settle.
    pub max_distance: f64,
    /// Mean distance per seed.
    pub per_seed_mean: Vec<f64>,
    /// Largest distance per seed.
    pub per_seed_max: Vec<f64>,
    /// Path length covered (m) per seed.
    pub progress_m: Vec<f64>,
    /// Distance commanded: speed times seconds (m).
    pub commanded_m: f64,
    /// Mean of `progress_m` over `commanded_m`.
    pub progress_ratio: f64,
}

/// Style adherence by the nearest-neighbour classifier of `data.nn_*` (per-pose labels at
/// 5 Hz, a window's label is its most frequent one).
#[derive(Clone, Debug, Serialize)]
pub struct StyleAdherence {
    /// Window length (s).
    pub window_s: f64,
    /// Labels per second.
    pub label_hz: f64,
    /// Seconds of each style-only run after the settle.
    pub seconds: f64,
    /// With only the style given, per style.
    pub styles: Vec<StyleShare>,
    /// Seconds before and after each style change.
    pub change_at_s: f64,
    /// Seconds observed after each change.
    pub change_observed_s: f64,
    /// A new style's labels must persist this long (s) to count as agreement.
    pub min_run_s: f64,
    /// Every style change measured.
    pub changes: Vec<StyleChange>,
    /// Per new style, over its changes and seeds.
    pub latency: Vec<StyleLatency>,
    /// Primed on held-out clips, no control (report only).
    pub held_out: Vec<HeldOutShare>,
}

/// Share of windows in the commanded style.
#[derive(Clone, Debug, Serialize)]
pub struct StyleShare {
    /// Style.
    pub style: String,
    /// Its data class (`None`: the classifier cannot recognise it).
    pub data_class: Option<String>,
    /// Windows classified.
    pub windows: usize,
    /// Of those, windows of the style.
    pub in_style: usize,
    /// `in_style / windows`.
    pub share: f64,
    /// Share of the windows per class (`data.nn` class order, `classes`).
    pub occupancy: Vec<f64>,
    /// Class names of `occupancy`.
    pub classes: Vec<String>,
    /// The same share of the held-out data's own windows of the style's class (what the
    /// classifier grants real motion of the style; `None` without held-out data of it).
    pub data_share: Option<f64>,
}

/// One style change.
#[derive(Clone, Debug, Serialize)]
pub struct StyleChange {
    /// Style before.
    pub from: String,
    /// Style after.
    pub to: String,
    /// Seconds until the classifier agrees, per seed (`change_observed_s` when it did not).
    pub seconds: Vec<f64>,
    /// Whether it agreed within the observed time, per seed.
    pub reached: Vec<bool>,
}

/// Latency of one new style over its changes.
#[derive(Clone, Debug, Serialize)]
pub struct StyleLatency {
    /// New style.
    pub style: String,
    /// Changes into it (times seeds).
    pub runs: usize,
    /// Mean seconds.
    pub mean_s: f64,
    /// Largest seconds.
    pub max_s: f64,
    /// Runs that agreed within the observed time.
    pub reached: usize,
}

/// A rollout primed on a held-out clip, without control.
#[derive(Clone, Debug, Serialize)]
pub struct HeldOutShare {
    /// Clip name.
    pub clip: String,
    /// Its class.
    pub class: String,
    /// Frames primed.
    pub primed_frames: usize,
    /// Windows classified (over the seeds).
    pub windows: usize,
    /// Windows of the clip's class.
    pub in_class: usize,
    /// `in_class / windows`.
    pub share: f64,
}

/// Mean joint acceleration, generated against the data.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct AccelReport {
    /// Generated (m/s², root-relative poses).
    pub generated: f64,
    /// The data class's `mean_pose_accel`.
    pub data: f64,
    /// `generated / data`.
    pub ratio: f64,
}

/// Motion quality with control on, for one style.
#[derive(Clone, Debug, Serialize)]
pub struct ControlQuality {
    /// Style.
    pub style: String,
    /// Data class compared against (the style's, else `all`).
    pub data_class: String,
    /// Seconds measured (after the settle, over every run).
    pub seconds: f64,
    /// Foot skating.
    pub skating: FootReport,
    /// Mean joint acceleration.
    pub accel: AccelReport,
}

/// The control rows of the PASS/FAIL table (start `control`).
pub fn control_targets(c: &ControlReport) -> Vec<TargetRow> {
    let mut v = Vec::new();
    let mut row = |figure: String, value: String, target: String, check: Check| {
        v.push(TargetRow {
            start: "control".into(),
            figure,
            value,
            target,
            pass: check.pass(),
            credit: check.credit(),
        })
    };
    for s in &c.speed_tracking {
        row(
            format!("{}: speed error", s.style),
            format!("{:.3} m/s", s.mean_error),
            format!("<= {TARGET_SPEED_ERROR} m/s"),
            Check::AtMost(s.mean_error, TARGET_SPEED_ERROR),
        );
        row(
            format!("{}: worst speed error", s.style),
            format!("{:.3} m/s", s.worst_error),
            format!("<= {TARGET_SPEED_ERROR} m/s"),
            Check::AtMost(s.worst_error, TARGET_SPEED_ERROR),
        );
    }
    for t in &c.turning {
        row(
            format!("{}: turn error {}", t.style, t.mode.replace('_', " ")),
            format!("{:.1} deg/s", t.mean_error_deg_s),
            format!("<= {TARGET_TURN_ERROR_DEG} deg/s"),
            Check::AtMost(t.mean_error_deg_s, TARGET_TURN_ERROR_DEG),
        );
    }
    if let Some(r) = &c.responsiveness {
        row(
            format!("{}: 90 deg redirect", r.style),
            format!("{:.1} ticks", r.mean_ticks_90),
            format!("<= {TARGET_REDIRECT_90_TICKS} ticks"),
            Check::AtMost(r.mean_ticks_90, TARGET_REDIRECT_90_TICKS),
        );
        row(
            format!("{}: 180 deg redirect", r.style),
            format!("{:.1} ticks", r.mean_ticks_180),
            format!("<= {TARGET_REDIRECT_180_TICKS} ticks"),
            Check::AtMost(r.mean_ticks_180, TARGET_REDIRECT_180_TICKS),
        );
    }
    for p in &c.paths {
        row(
            format!("{}: mean path distance", p.path),
            format!("{:.3} m", p.mean_distance),
            format!("<= {TARGET_PATH_MEAN} m"),
            Check::AtMost(p.mean_distance, TARGET_PATH_MEAN),
        );
        row(
            format!("{}: max path distance", p.path),
            format!("{:.3} m", p.max_distance),
            format!("<= {TARGET_PATH_MAX} m"),
            Check::AtMost(p.max_distance, TARGET_PATH_MAX),
        );
        row(
            format!("{}: progress", p.path),
            format!(
                "{:.0} % of {:.1} m",
                100.0 * p.progress_ratio,
                p.commanded_m
            ),
            format!(">= {:.0} %", 100.0 * TARGET_PATH_PROGRESS),
            Check::AtLeast(p.progress_ratio, TARGET_PATH_PROGRESS),
        );
    }
    let sa = &c.style_adherence;
    for s in &sa.styles {
        row(
            format!("{}: style share", s.style),
            match s.data_class {
                Some(_) => format!(
                    "{:.0} % of {}{}",
                    100.0 * s.share,
                    s.windows,
                    s.data_share.map_or(String::new(), |d| format!(
                        " (held-out data: {:.0} %)",
                        100.0 * d
                    ))
                ),
                None => "no data class".into(),
            },
            format!(">= {:.0} %", 100.0 * TARGET_STYLE_SHARE),
            match s.data_class {
                Some(_) => Check::AtLeast(s.share, TARGET_STYLE_SHARE),
                None => Check::Holds(false),
            },
        );
    }
    for l in &sa.latency {
        row(
            format!("{}: style change latency", l.style),
            format!("{:.2} s ({}/{} agreed)", l.mean_s, l.reached, l.runs),
            format!("<= {TARGET_STYLE_LATENCY_S} s"),
            Check::AtMost(l.mean_s, TARGET_STYLE_LATENCY_S),
        );
    }
    for q in &c.quality {
        row(
            format!("{}: skating with control", q.style),
            if q.skating.generated.contacts == 0 {
                format!("no contact / {:.3} m/s", q.skating.data.mean_contact_speed)
            } else {
                format!(
                    "{:.3} / {:.3} m/s",
                    q.skating.generated.mean_contact_speed, q.skating.data.mean_contact_speed
                )
            },
            format!("<= {TARGET_CONTROL_RATIO}x"),
            Check::AtMost(q.skating.ratio, TARGET_CONTROL_RATIO),
        );
        row(
            format!("{}: feet on the floor with control", q.style),
            q.skating.floor_value(),
            q.skating.floor_target(),
            q.skating.floor_check(),
        );
        row(
            format!("{}: accel with control", q.style),
            format!("{:.1} / {:.1} m/s2", q.accel.generated, q.accel.data),
            format!("<= {TARGET_CONTROL_RATIO}x"),
            Check::AtMost(q.accel.ratio, TARGET_CONTROL_RATIO),
        );
    }
    v
}

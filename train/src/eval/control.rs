//! The control evaluation of a model with control (`docs/evaluation.md`, "Control"): runtime
//! rollouts (`dfn::Character` with a `Control` or a `Steering`, the options' temperature and
//! foot lock) over several RNG seeds, and the figures they give: speed tracking, turning,
//! responsiveness to changes of direction, path following ([`paths`](super::paths)), style
//! adherence (the data's nearest-neighbour classifier over 2-s windows), and foot skating and
//! joint acceleration with control on. The schema and targets are in
//! [`control_report`](super::control_report).

use super::control_report::*;
use super::datastats::{self, DataStats, FrameFeat};
use super::metrics::{FootSkate, first_run, mean_joint_accel, window_labels};
use super::paths::{Follower, GroundPath, LOOKAHEAD, PathSpec, walk_style, walking_speed};
use super::prefix::LoadedPrefix;
use super::report::FootReport;
use super::rollouts::Ctx;
use super::{LABEL_HZ, MIN_RUN_S, Start, StartKind, par_map};
use dfn::generator::control::MIN_LOCOMOTION_SPEED;
use dfn::model::ControlSpec;
use dfn::skeleton::wrap_angle;
use dfn::{Control, Steering};
use std::sync::Arc;

/// Seconds after a start that no figure measures.
pub const SETTLE_S: f64 = 1.0;
/// Style windows (s).
pub const STYLE_WINDOW_S: f64 = 2.0;
/// The achieved direction of travel is the root displacement over this many ticks.
pub const REDIRECT_WINDOW: usize = 5;
/// Within this angle (deg) of the command the direction counts as followed.
pub const REDIRECT_TOLERANCE_DEG: f64 = 20.0;
/// A direction counts only while the root moves at least this fraction of the commanded
/// speed (a character turning on the spot has no direction of travel).
pub const REDIRECT_MIN_SPEED_FRACTION: f64 = 0.25;
/// Radius (m) of the circle and of the figure-eight's two circles.
pub const PATH_RADIUS: f64 = 3.0;
/// RNG seed of control rollout r: `CONTROL_SEED + r`.
pub const CONTROL_SEED: u64 = 200_000;

/// Sizes of the control evaluation.
#[derive(Clone, Debug)]
pub struct ControlSizes {
    /// RNG seeds per figure.
    pub seeds: usize,
    /// Seconds measured per speed and turn run, after [`SETTLE_S`].
    pub measure_s: f64,
    /// Commanded speeds: these fractions of the style's `[lo, hi]`.
    pub speed_fractions: Vec<f64>,
    /// Commanded turn rates: these fractions of the style's turn range, on each side.
    pub turn_fractions: Vec<f64>,
    /// Seconds walking before a change of direction.
    pub redirect_lead_s: f64,
    /// Seconds observed after it.
    pub redirect_observe_s: f64,
    /// Seconds per path run.
    pub path_s: f64,
    /// Seconds per style-only run, after the settle.
    pub style_s: f64,
    /// Seconds in the first style before a change.
    pub change_at_s: f64,
    /// Seconds observed after a change.
    pub change_observe_s: f64,
    /// Every ordered pair of styles (else each style to the next one).
    pub all_pairs: bool,
    /// Held-out clips primed per class.
    pub held_out_clips: usize,
    /// Seconds of a held-out clip primed (at most).
    pub prime_s: f64,
    /// Seconds generated after priming.
    pub held_out_s: f64,
}

impl ControlSizes {
    /// The full sizes: 4 seeds, 5 speeds and 4 turn rates per style, 8 s each, 60-s paths.
    pub fn full() -> ControlSizes {
        ControlSizes {
            seeds: 4,
            measure_s: 8.0,
            speed_fractions: vec![0.1, 0.3, 0.5, 0.7, 0.9],
            turn_fractions: vec![0.4, 0.8],
            redirect_lead_s: 2.0,
            redirect_observe_s: 4.0,
            path_s: 60.0,
            style_s: 20.0,
            change_at_s: 3.0,
            change_observe_s: 6.0,
            all_pairs: true,
            held_out_clips: 2,
            prime_s: 3.0,
            held_out_s: 20.0,
        }
    }

    /// The sizes of selection (`--sizes selection`): the locomotion figures as long as the
    /// full evaluation's (8-s speed and turn commands, 60-s paths, the full redirects; 3
    /// speeds and 2 turn rates per style, 2 seeds), the style figures as short as
    /// [`quick`](Self::quick)'s. A walk that drifts off a path or slows down shows only over
    /// the full lengths (docs/training.md, "Selection").
    pub fn selection() -> ControlSizes {
        ControlSizes {
            seeds: 2,
            measure_s: 8.0,
            speed_fractions: vec![0.1, 0.5, 0.9],
            turn_fractions: vec![0.4, 0.8],
            redirect_lead_s: 2.0,
            redirect_observe_s: 4.0,
            path_s: 60.0,
            ..ControlSizes::quick()
        }
    }

    /// Smoke-test sizes (`--quick`): 2 seeds, 2 speeds and 2 turn rates per style, 3 s each,
    /// 8-s paths, each style changed into once.
    pub fn quick() -> ControlSizes {
        ControlSizes {
            seeds: 2,
            measure_s: 3.0,
            speed_fractions: vec![0.25, 0.75],
            turn_fractions: vec![0.6],
            redirect_lead_s: 1.5,
            redirect_observe_s: 2.0,
            path_s: 8.0,
            style_s: 4.0,
            change_at_s: 2.0,
            change_observe_s: 3.0,
            all_pairs: false,
            held_out_clips: 1,
            prime_s: 2.0,
            held_out_s: 4.0,
        }
    }
}

/// What a control rollout commands.
#[derive(Clone, Debug)]
enum Plan {
    /// The initial control throughout.
    Fixed,
    /// `Steering::Along` the start facing at `speed`.
    Straight { speed: f32 },
    /// Along the start facing, then from tick `at` along it turned by `angle` (rad, + = left).
    Redirect { speed: f32, angle: f64, at: usize },
    /// Pure pursuit of `path`, placed at the start root.
    Path { speed: f32, path: PathSpec },
    /// From tick `at` on, style `to` (the rest of the control kept).
    StyleChange { to: usize, at: usize },
}

/// Which figure a rollout belongs to (indices into the figure's command lists).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Figure {
    Speed { style: usize, cmd: usize },
    Turn { row: usize, cmd: usize },
    Redirect { change: usize },
    Path { path: usize },
    Style { style: usize },
    Change { change: usize },
    HeldOut { clip: usize },
}

/// One control rollout.
#[derive(Clone, Debug)]
struct Job {
    figure: Figure,
    /// Index into the rollout starts.
    start: usize,
    /// Control from the first tick on.
    control: Control,
    plan: Plan,
    seed: u64,
    ticks: usize,
    /// Record nearest-class labels.
    labels: bool,
    /// Record foot skating and joint acceleration after the settle.
    quality: bool,
}

/// What a control rollout records.
pub(super) struct ControlTrack {
    /// Root ground position `[x, z]` per tick.
    pub(super) root: Vec<[f64; 2]>,
    /// Unwrapped root yaw per tick (rad).
    pub(super) yaw: Vec<f64>,
    /// Nearest-class labels at [`LABEL_HZ`] (tick `i * label_every`), when asked for.
    labels: Vec<u16>,
    foot: FootSkate,
    accel_sum: f64,
    accel_n: u64,
    /// The path followed, if any.
    pub(super) path: Option<GroundPath>,
    /// Path length covered (m; NaN without a path).
    progress: f64,
}

/// One turning row being built.
struct TurnRow {
    style: usize,
    in_place: bool,
    speed: f64,
    rates: Vec<f64>,
}

/// What the control figures plot.
pub(super) struct ControlFigures {
    /// Per path: its name and the tracks of every seed.
    pub(super) paths: Vec<(String, Vec<ControlTrack>)>,
    /// Redirect runs of the first seed: angle (deg), tick of the change and track.
    pub(super) redirects: Vec<(f64, usize, ControlTrack)>,
}

/// Ticks in `s` seconds at `rate`.
fn ticks(s: f64, rate: f64) -> usize {
    (s * rate).round().max(1.0) as usize
}

/// The seed-state start for a style: the first seed state whose class is the style's name,
/// else the first.
fn start_for(starts: &[Start], name: &str) -> usize {
    starts
        .iter()
        .position(|s| matches!(s.kind, StartKind::SeedState(_)) && s.model_class == name)
        .unwrap_or(0)
}

/// The turn rates for a style: `fractions` of its range's ends, left and right (a side whose
/// end is within 0.05 rad/s of zero is left out).
fn turn_rates(turn: [f32; 2], fractions: &[f64]) -> Vec<f64> {
    let mut v = Vec::new();
    for &end in &[turn[1] as f64, turn[0] as f64] {
        if end.abs() >= 0.05 {
            v.extend(fractions.iter().map(|f| f * end));
        }
    }
    v
}

fn run_job(cx: &Ctx, starts: &[Start], job: &Job) -> Result<ControlTrack, String> {
    let stats = cx.stats;
    let st = &starts[job.start];
    let mut c = st.character_with(cx.model, job.seed, cx.opts, job.control)?;
    let r0 = c.current_root();
    let p0 = [r0.position[0] as f64, r0.position[2] as f64];
    let yaw0 = r0.yaw as f64;
    let along = |angle: f64| {
        let (s, c) = (yaw0 + angle).sin_cos();
        [s as f32, c as f32]
    };
    let err = |e: dfn::Error| format!("start {}: {e}", st.name);
    let mut follower = None;
    match &job.plan {
        Plan::Straight { speed } | Plan::Redirect { speed, .. } => c
            .set_steering(Steering::Along {
                direction: along(0.0),
                speed: *speed,
            })
            .map_err(err)?,
        Plan::Path { speed, path } => {
            follower = Some(Follower::new(path.build(p0, yaw0), *speed));
        }
        Plan::Fixed | Plan::StyleChange { .. } => {}
    }
    let settle = ticks(SETTLE_S, cx.rate);
    let label_every = (cx.rate / LABEL_HZ).round().max(1.0) as usize;
    let j = stats.joints;
    let mut ff = FrameFeat::new(cx.model.manifest().facing, j);
    let mut foot = FootSkate::new(
        stats.foot_joints.clone(),
        stats.foot_ground.clone(),
        datastats::CONTACT_THRESHOLD,
        cx.rate,
    );
    let (mut prev, mut prev2) = (Vec::new(), Vec::new());
    let (mut accel_sum, mut accel_n) = (0.0, 0u64);
    let mut root = Vec::with_capacity(job.ticks);
    let mut yaw = Vec::with_capacity(job.ticks);
    let mut labels = Vec::new();
    let mut y = yaw0;
    let mut last = r0.yaw;
    for k in 0..job.ticks {
        if k > 0 {
            match &job.plan {
                Plan::Redirect { speed, angle, at } if k == *at => c
                    .set_steering(Steering::Along {
                        direction: along(*angle),
                        speed: *speed,
                    })
                    .map_err(err)?,
                Plan::StyleChange { to, at } if k == *at => c
                    .set_control(Control {
                        style: Some(*to),
                        ..job.control
                    })
                    .map_err(err)?,
                Plan::Path { .. } => {
                    let r = c.current_root().position;
                    let s = follower
                        .as_mut()
                        .map(|f| f.steer([r[0] as f64, r[2] as f64]))
                        .unwrap_or_default();
                    c.set_steering(s).map_err(err)?;
                }
                _ => {}
            }
            c.tick();
        }
        let r = c.current_root();
        root.push([r.position[0] as f64, r.position[2] as f64]);
        y += wrap_angle(r.yaw - last) as f64;
        last = r.yaw;
        yaw.push(y);
        let want_label = job.labels && k % label_every == 0;
        let want_quality = job.quality && k >= settle;
        if want_label || want_quality {
            let world = c.world_positions();
            let (_, rel) = ff.rel(world);
            if want_label {
                labels.push(stats.nn.label(rel).unwrap_or(u16::MAX));
            }
            if want_quality {
                if !prev2.is_empty() {
                    let a = mean_joint_accel(&prev2, &prev, rel, cx.rate);
                    if a.is_finite() {
                        accel_sum += a;
                        accel_n += 1;
                    }
                }
                std::mem::swap(&mut prev2, &mut prev);
                prev.clear();
                prev.extend_from_slice(rel);
                foot.push(world);
            }
        }
    }
    Ok(ControlTrack {
        root,
        yaw,
        labels,
        foot,
        accel_sum,
        accel_n,
        progress: follower.as_ref().map_or(f64::NAN, |f| f.progress()),
        path: follower.map(|f| f.path().clone()),
    })
}

/// Mean horizontal root speed (m/s) over windows of `w` ticks that start at or after `from`.
fn window_speed(root: &[[f64; 2]], from: usize, w: usize, rate: f64) -> f64 {
    let w = w.max(1);
    let v: Vec<f64> = (from + w..root.len())
        .map(|k| {
            let (a, b) = (root[k - w], root[k]);
            ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt() * rate / w as f64
        })
        .collect();
    mean(&v)
}

/// Mean heading rate (rad/s) from tick `from` to the end.
fn heading_rate(yaw: &[f64], from: usize, rate: f64) -> f64 {
    if yaw.len() < from + 2 {
        return f64::NAN;
    }
    (yaw[yaw.len() - 1] - yaw[from]) / ((yaw.len() - 1 - from) as f64 / rate)
}

/// Ticks after `at` until the root's direction of travel over [`REDIRECT_WINDOW`] ticks is
/// within [`REDIRECT_TOLERANCE_DEG`] of `dir` while moving at least
/// [`REDIRECT_MIN_SPEED_FRACTION`] of `speed`; `None` when it never is.
fn redirect_ticks(
    root: &[[f64; 2]],
    at: usize,
    dir: [f64; 2],
    speed: f64,
    rate: f64,
) -> Option<usize> {
    let w = REDIRECT_WINDOW;
    let cos_tol = REDIRECT_TOLERANCE_DEG.to_radians().cos();
    (at + 1..root.len()).filter(|&k| k >= w).find_map(|k| {
        let d = [root[k][0] - root[k - w][0], root[k][1] - root[k - w][1]];
        let n = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let moving = n * rate / w as f64 >= REDIRECT_MIN_SPEED_FRACTION * speed;
        (moving && (d[0] * dir[0] + d[1] * dir[1]) / n >= cos_tol).then_some(k - at)
    })
}

/// The label index of a class name in the classifier.
fn label_of(stats: &DataStats, name: &str) -> Option<u16> {
    stats
        .label_names
        .iter()
        .position(|n| n == name)
        .map(|i| i as u16)
}

/// Run the control evaluation of a model with control `spec` from the seed-state `starts`
/// (held-out clips of `data` are primed for the held-out figure). Returns the report section
/// and what its figures plot.
pub(super) fn evaluate(
    cx: &Ctx,
    spec: &ControlSpec,
    starts: &[Start],
    data: &crate::data::Dataset,
    sizes: &ControlSizes,
) -> Result<(ControlReport, ControlFigures), String> {
    let stats = cx.stats;
    let rate = cx.rate;
    let horizon = cx.model.dims().horizon.max(1);
    let settle = ticks(SETTLE_S, rate);
    let label_every = (rate / LABEL_HZ).round().max(1.0) as usize;
    let label_hz = rate / label_every as f64;
    let locomotion = |i: usize| spec.styles[i].speed[1] >= MIN_LOCOMOTION_SPEED;
    let names: Vec<&str> = spec.styles.iter().map(|s| s.name.as_str()).collect();
    let seeds: Vec<u64> = (0..sizes.seeds.max(1) as u64)
        .map(|r| CONTROL_SEED + r)
        .collect();
    // Starts: the seed states, then one per primed held-out clip.
    let mut all_starts: Vec<Start> = starts.to_vec();
    let mut held_out = Vec::new();
    let prime = ticks(sizes.prime_s, rate);
    for class in &stats.label_names {
        let clips = data
            .clips
            .iter()
            .filter(|c| c.held_out && &c.class == class && c.frames() >= 8)
            .take(sizes.held_out_clips);
        for clip in clips {
            let j = data.skeleton.len();
            let (rot, hips) =
                crate::data::resample(&clip.rotations, &clip.hips, j, crate::data::RATE_HZ, rate);
            let n = hips.len().min(prime).max(1);
            let p = LoadedPrefix {
                rotations: rot[..n * j].to_vec(),
                hips: hips[..n].to_vec(),
                family: clip.family.clone(),
                source_frames: clip.frames(),
                trimmed: 0,
            };
            held_out.push((clip.name.clone(), clip.class.clone(), n, all_starts.len()));
            all_starts.push(Start {
                name: format!("held-out {}", clip.name),
                kind: StartKind::Prefix(Arc::new(p)),
                model_class: "-".into(),
                data_class: clip.class.clone(),
            });
        }
    }
    let mut jobs = Vec::new();
    let mut push = |figure, start, control, plan: Plan, n: usize, labels, quality| {
        for &seed in &seeds {
            jobs.push(Job {
                figure,
                start,
                control,
                plan: plan.clone(),
                seed,
                ticks: n,
                labels,
                quality,
            });
        }
    };
    let style_control = |i: usize| Control {
        style: Some(i),
        ..Control::NONE
    };
    let measure = settle + ticks(sizes.measure_s, rate);
    // Speed tracking.
    let mut speed_rows: Vec<(usize, Vec<f64>)> = Vec::new();
    for (i, s) in spec
        .styles
        .iter()
        .enumerate()
        .filter(|(i, _)| locomotion(*i))
    {
        let [lo, hi] = s.speed;
        let speeds: Vec<f64> = sizes
            .speed_fractions
            .iter()
            .map(|f| lo as f64 + f * (hi - lo) as f64)
            .collect();
        for (k, &v) in speeds.iter().enumerate() {
            push(
                Figure::Speed {
                    style: speed_rows.len(),
                    cmd: k,
                },
                start_for(starts, &s.name),
                style_control(i),
                Plan::Straight { speed: v as f32 },
                measure,
                false,
                true,
            );
        }
        speed_rows.push((i, speeds));
    }
    // Turning: moving (locomotion styles, forward at the middle of the range) and in place
    // (styles whose data includes standing, speed lo below the locomotion threshold).
    let mut turn_rows: Vec<TurnRow> = Vec::new();
    for (i, s) in spec.styles.iter().enumerate() {
        let rates = turn_rates(s.turn, &sizes.turn_fractions);
        if rates.is_empty() {
            continue;
        }
        let mut modes = Vec::new();
        if locomotion(i) {
            modes.push((false, 0.5 * (s.speed[0] + s.speed[1]) as f64));
        }
        if s.speed[0] < MIN_LOCOMOTION_SPEED {
            modes.push((true, 0.0));
        }
        for (in_place, speed) in modes {
            for (k, &w) in rates.iter().enumerate() {
                let control = Control {
                    style: Some(i),
                    velocity: locomotion(i).then_some([0.0, speed as f32]),
                    turn: Some(w as f32),
                };
                push(
                    Figure::Turn {
                        row: turn_rows.len(),
                        cmd: k,
                    },
                    start_for(starts, &s.name),
                    control,
                    Plan::Fixed,
                    measure,
                    false,
                    false,
                );
            }
            turn_rows.push(TurnRow {
                style: i,
                in_place,
                speed,
                rates: rates.clone(),
            });
        }
    }
    // Responsiveness and paths, in the walking style.
    let walk = walk_style(spec);
    let redirect_angles = [90f64, -90.0, 180.0];
    let redirect_at = ticks(sizes.redirect_lead_s, rate);
    let redirect_ticks_n = redirect_at + ticks(sizes.redirect_observe_s, rate);
    let path_specs = [PathSpec::Circle(PATH_RADIUS), PathSpec::Eight(PATH_RADIUS)];
    let path_ticks = ticks(sizes.path_s, rate);
    if let Some(w) = walk {
        let speed = walking_speed(&spec.styles[w]);
        let st = start_for(starts, &spec.styles[w].name);
        for (k, a) in redirect_angles.iter().enumerate() {
            push(
                Figure::Redirect { change: k },
                st,
                style_control(w),
                Plan::Redirect {
                    speed,
                    angle: a.to_radians(),
                    at: redirect_at,
                },
                redirect_ticks_n,
                false,
                false,
            );
        }
        for (k, p) in path_specs.iter().enumerate() {
            push(
                Figure::Path { path: k },
                st,
                style_control(w),
                Plan::Path {
                    speed,
                    path: p.clone(),
                },
                path_ticks,
                false,
                true,
            );
        }
    }
    // Style adherence, style changes, held-out priming.
    let style_ticks = settle + ticks(sizes.style_s, rate);
    for (i, s) in spec.styles.iter().enumerate() {
        push(
            Figure::Style { style: i },
            start_for(starts, &s.name),
            style_control(i),
            Plan::Fixed,
            style_ticks,
            true,
            false,
        );
    }
    let k = spec.styles.len();
    let pairs: Vec<(usize, usize)> = if sizes.all_pairs {
        (0..k)
            .flat_map(|a| (0..k).filter(move |&b| b != a).map(move |b| (a, b)))
            .collect()
    } else if k >= 2 {
        (0..k).map(|a| (a, (a + 1) % k)).collect()
    } else {
        Vec::new()
    };
    let change_at = ticks(sizes.change_at_s, rate);
    let change_ticks = change_at + ticks(sizes.change_observe_s, rate);
    for (n, &(a, b)) in pairs.iter().enumerate() {
        push(
            Figure::Change { change: n },
            start_for(starts, &spec.styles[a].name),
            style_control(a),
            Plan::StyleChange {
                to: b,
                at: change_at,
            },
            change_ticks,
            true,
            false,
        );
    }
    let held_ticks = ticks(sizes.held_out_s, rate);
    for (n, h) in held_out.iter().enumerate() {
        push(
            Figure::HeldOut { clip: n },
            h.3,
            Control::NONE,
            Plan::Fixed,
            held_ticks,
            true,
            false,
        );
    }
    // Run everything.
    let t = std::time::Instant::now();
    let out: Vec<Result<ControlTrack, String>> =
        par_map(cx.opts.threads, &jobs, |j| run_job(cx, &all_starts, j));
    let out: Vec<ControlTrack> = out.into_iter().collect::<Result<_, _>>()?;
    let total_ticks: usize = jobs.iter().map(|j| j.ticks).sum();
    eprintln!(
        "eval: control {} rollouts, {} ticks in {:.1} s",
        jobs.len(),
        total_ticks,
        t.elapsed().as_secs_f64()
    );
    let runs = |f: Figure| -> Vec<&ControlTrack> {
        jobs.iter()
            .zip(&out)
            .filter(|(j, _)| j.figure == f)
            .map(|(_, o)| o)
            .collect()
    };
    // Speed tracking.
    let speed_tracking: Vec<SpeedTracking> = speed_rows
        .iter()
        .enumerate()
        .map(|(row, (i, speeds))| {
            let commands: Vec<SpeedCommand> = speeds
                .iter()
                .enumerate()
                .map(|(cmd, &v)| {
                    let achieved: Vec<f64> = runs(Figure::Speed { style: row, cmd })
                        .iter()
                        .map(|o| window_speed(&o.root, settle, horizon, rate))
                        .collect();
                    let errs: Vec<f64> = achieved.iter().map(|a| (a - v).abs()).collect();
                    SpeedCommand {
                        commanded: v,
                        mean_achieved: mean(&achieved),
                        error: mean(&errs),
                        achieved,
                    }
                })
                .collect();
            let errs: Vec<f64> = commands.iter().map(|c| c.error).collect();
            SpeedTracking {
                style: names[*i].into(),
                range: spec.styles[*i].speed,
                seconds: sizes.measure_s,
                window_ticks: horizon,
                mean_error: mean(&errs),
                worst_error: worst(&errs),
                commands,
            }
        })
        .collect();
    // Turning.
    let turning: Vec<Turning> = turn_rows
        .iter()
        .enumerate()
        .map(|(row, tr)| {
            let commands: Vec<TurnCommand> = tr
                .rates
                .iter()
                .enumerate()
                .map(|(cmd, &w)| {
                    let achieved: Vec<f64> = runs(Figure::Turn { row, cmd })
                        .iter()
                        .map(|o| heading_rate(&o.yaw, settle, rate).to_degrees())
                        .collect();
                    let wd = w.to_degrees();
                    let errs: Vec<f64> = achieved.iter().map(|a| (a - wd).abs()).collect();
                    TurnCommand {
                        commanded_deg_s: wd,
                        mean_achieved_deg_s: mean(&achieved),
                        error_deg_s: mean(&errs),
                        achieved_deg_s: achieved,
                    }
                })
                .collect();
            let errs: Vec<f64> = commands.iter().map(|c| c.error_deg_s).collect();
            Turning {
                style: names[tr.style].into(),
                mode: if tr.in_place { "in_place" } else { "moving" }.into(),
                speed: tr.speed,
                seconds: sizes.measure_s,
                mean_error_deg_s: mean(&errs),
                commands,
            }
        })
        .collect();
    // Responsiveness.
    let observe = redirect_ticks_n - redirect_at;
    let mut redirect_tracks = Vec::new();
    let responsiveness = walk.map(|w| {
        let speed = walking_speed(&spec.styles[w]) as f64;
        let changes: Vec<Redirect> = redirect_angles
            .iter()
            .enumerate()
            .map(|(k, &a)| {
                let rs = runs(Figure::Redirect { change: k });
                let res: Vec<Option<usize>> = rs
                    .iter()
                    .map(|o| {
                        // The new direction, from the start facing (the root's yaw at tick 0).
                        let h = o.yaw[0] + a.to_radians();
                        redirect_ticks(&o.root, redirect_at, [h.sin(), h.cos()], speed, rate)
                    })
                    .collect();
                Redirect {
                    angle_deg: a,
                    ticks: res.iter().map(|r| r.unwrap_or(observe)).collect(),
                    reached: res.iter().map(|r| r.is_some()).collect(),
                }
            })
            .collect();
        let pooled = |sel: &dyn Fn(f64) -> bool| -> f64 {
            let v: Vec<f64> = changes
                .iter()
                .filter(|c| sel(c.angle_deg))
                .flat_map(|c| c.ticks.iter().map(|&t| t as f64))
                .collect();
            mean(&v)
        };
        Responsiveness {
            style: names[w].into(),
            speed,
            lead_s: sizes.redirect_lead_s,
            window_ticks: REDIRECT_WINDOW,
            tolerance_deg: REDIRECT_TOLERANCE_DEG,
            max_ticks: observe,
            mean_ticks_90: pooled(&|a| a.abs() == 90.0),
            mean_ticks_180: pooled(&|a| a.abs() == 180.0),
            changes,
        }
    });
    // Paths.
    let mut paths = Vec::new();
    let mut path_tracks = Vec::new();
    if let Some(w) = walk {
        let speed = walking_speed(&spec.styles[w]) as f64;
        for (k, p) in path_specs.iter().enumerate() {
            let rs = runs(Figure::Path { path: k });
            let (mut means, mut maxes, mut progress) = (Vec::new(), Vec::new(), Vec::new());
            let mut length = f64::NAN;
            for o in &rs {
                let Some(path) = &o.path else { continue };
                length = path.length();
                let d: Vec<f64> = o.root[settle.min(o.root.len())..]
                    .iter()
                    .map(|&q| path.distance(q))
                    .collect();
                means.push(mean(&d));
                maxes.push(d.iter().copied().fold(f64::NAN, f64::max));
                progress.push(o.progress);
            }
            paths.push(PathFollowing {
                path: p.name(),
                style: names[w].into(),
                speed,
                seconds: sizes.path_s,
                lookahead_m: LOOKAHEAD,
                length_m: length,
                mean_distance: mean(&means),
                max_distance: maxes.iter().copied().fold(f64::NAN, f64::max),
                per_seed_mean: means,
                per_seed_max: maxes,
                commanded_m: speed * sizes.path_s,
                progress_ratio: mean(&progress) / (speed * sizes.path_s),
                progress_m: progress,
            });
        }
    }
    // Style adherence.
    let window = ((STYLE_WINDOW_S * label_hz).round() as usize).max(1);
    let settle_label = settle.div_ceil(label_every);
    let classes = stats.label_names.clone();
    let styles_share: Vec<StyleShare> = spec
        .styles
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let lab = label_of(stats, &s.name);
            let mut occ = vec![0usize; classes.len()];
            let (mut windows, mut hit) = (0usize, 0usize);
            for o in runs(Figure::Style { style: i }) {
                let from = settle_label.min(o.labels.len());
                for l in window_labels(&o.labels[from..], window) {
                    windows += 1;
                    if let Some(c) = occ.get_mut(l as usize) {
                        *c += 1;
                    }
                    hit += (Some(l) == lab) as usize;
                }
            }
            StyleShare {
                style: s.name.clone(),
                data_class: lab.map(|_| s.name.clone()),
                windows,
                in_style: hit,
                share: hit as f64 / windows.max(1) as f64,
                occupancy: occ
                    .iter()
                    .map(|&c| c as f64 / windows.max(1) as f64)
                    .collect(),
                classes: classes.clone(),
                data_share: stats
                    .nn_held_out_windows
                    .get(&s.name)
                    .filter(|w| w[0] > 0)
                    .map(|w| w[1] as f64 / w[0] as f64),
            }
        })
        .collect();
    let min_run = ((MIN_RUN_S * label_hz).round() as usize).max(1);
    let observed_s = (change_ticks - change_at) as f64 / rate;
    let changes: Vec<StyleChange> = pairs
        .iter()
        .enumerate()
        .map(|(n, &(a, b))| {
            let lab = label_of(stats, names[b]);
            let res: Vec<Option<f64>> = runs(Figure::Change { change: n })
                .iter()
                .map(|o| {
                    let from = change_at.div_ceil(label_every);
                    lab.and_then(|l| first_run(&o.labels, l, min_run, from))
                        .map(|i| (i * label_every - change_at) as f64 / rate)
                })
                .collect();
            StyleChange {
                from: names[a].into(),
                to: names[b].into(),
                seconds: res.iter().map(|r| r.unwrap_or(observed_s)).collect(),
                reached: res.iter().map(|r| r.is_some()).collect(),
            }
        })
        .collect();
    let latency: Vec<StyleLatency> = names
        .iter()
        .filter_map(|&name| {
            let into: Vec<&StyleChange> = changes.iter().filter(|c| c.to == name).collect();
            if into.is_empty() {
                return None;
            }
            let secs: Vec<f64> = into.iter().flat_map(|c| c.seconds.clone()).collect();
            Some(StyleLatency {
                style: name.into(),
                runs: secs.len(),
                mean_s: mean(&secs),
                max_s: secs.iter().copied().fold(f64::NAN, f64::max),
                reached: into
                    .iter()
                    .flat_map(|c| c.reached.iter())
                    .filter(|&&r| r)
                    .count(),
            })
        })
        .collect();
    let held: Vec<HeldOutShare> = held_out
        .iter()
        .enumerate()
        .map(|(n, (clip, class, frames, _))| {
            let lab = label_of(stats, class);
            let (mut windows, mut hit) = (0usize, 0usize);
            for o in runs(Figure::HeldOut { clip: n }) {
                for l in window_labels(&o.labels, window) {
                    windows += 1;
                    hit += (Some(l) == lab) as usize;
                }
            }
            HeldOutShare {
                clip: clip.clone(),
                class: class.clone(),
                primed_frames: *frames,
                windows,
                in_class: hit,
                share: hit as f64 / windows.max(1) as f64,
            }
        })
        .collect();
    // Quality with control on: the speed runs of each style, plus the path runs for the
    // walking style.
    let quality: Vec<ControlQuality> = speed_rows
        .iter()
        .enumerate()
        .map(|(row, (i, speeds))| {
            let mut foot = FootSkate::new(vec![], vec![], 0.0, rate);
            let (mut a_sum, mut a_n) = (0.0, 0u64);
            let mut tracks: Vec<&ControlTrack> = (0..speeds.len())
                .flat_map(|cmd| runs(Figure::Speed { style: row, cmd }))
                .collect();
            if walk == Some(*i) {
                for k in 0..path_specs.len() {
                    tracks.extend(runs(Figure::Path { path: k }));
                }
            }
            for o in &tracks {
                foot.merge(&o.foot);
                a_sum += o.accel_sum;
                a_n += o.accel_n;
            }
            let cls = stats.class_or_all(names[*i]);
            let g = foot.result();
            let accel = a_sum / a_n.max(1) as f64;
            ControlQuality {
                style: names[*i].into(),
                data_class: cls.class.clone(),
                seconds: a_n as f64 / rate,
                skating: FootReport {
                    generated: g,
                    data: cls.foot,
                    ratio: g.mean_contact_speed / cls.foot.mean_contact_speed,
                },
                accel: AccelReport {
                    generated: accel,
                    data: cls.mean_pose_accel,
                    ratio: accel / cls.mean_pose_accel,
                },
            }
        })
        .collect();
    let styles = spec
        .styles
        .iter()
        .enumerate()
        .map(|(i, s)| StyleEntry {
            name: s.name.clone(),
            speed: s.speed,
            turn_deg_s: [
                (s.turn[0] as f64).to_degrees(),
                (s.turn[1] as f64).to_degrees(),
            ],
            minutes: s.minutes,
            locomotion: locomotion(i),
            data_class: label_of(stats, &s.name).map(|_| s.name.clone()),
            start: starts[start_for(starts, &s.name)].name.clone(),
        })
        .collect();
    // Tracks for the figures: every path run, the first seed's redirect runs.
    let mut out: Vec<Option<ControlTrack>> = out.into_iter().map(Some).collect();
    for (k, p) in path_specs.iter().enumerate() {
        let v: Vec<ControlTrack> = jobs
            .iter()
            .zip(out.iter_mut())
            .filter(|(j, _)| j.figure == Figure::Path { path: k })
            .filter_map(|(_, o)| o.take())
            .collect();
        if !v.is_empty() {
            path_tracks.push((p.name(), v));
        }
    }
    for (k, &a) in redirect_angles.iter().enumerate() {
        if let Some(o) = jobs
            .iter()
            .zip(out.iter_mut())
            .find(|(j, _)| j.figure == Figure::Redirect { change: k })
            .and_then(|(_, o)| o.take())
        {
            redirect_tracks.push((a, redirect_at, o));
        }
    }
    Ok((
        ControlReport {
            seeds: seeds.len(),
            settle_s: SETTLE_S,
            styles,
            walk_style: walk.map(|w| names[w].to_string()),
            speed_tracking,
            turning,
            responsiveness,
            paths,
            style_adherence: StyleAdherence {
                window_s: STYLE_WINDOW_S,
                label_hz,
                seconds: sizes.style_s,
                styles: styles_share,
                change_at_s: sizes.change_at_s,
                change_observed_s: observed_s,
                min_run_s: MIN_RUN_S,
                changes,
                latency,
                held_out: held,
            },
            quality,
        },
        ControlFigures {
            paths: path_tracks,
            redirects: redirect_tracks,
        },
    ))
}

/// The mean; NaN when empty or as soon as one value is NaN (a figure that could not be
/// measured fails its target).
fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.iter().sum::<f64>() / v.len() as f64
}

/// The largest value, with [`mean`]'s rule: NaN when empty or as soon as one value is NaN
/// (`f64::max` would skip a NaN, and a command that could not be measured would pass).
fn worst(v: &[f64]) -> f64 {
    v.iter()
        .copied()
        .reduce(|w, e| {
            if w.is_nan() || e.is_nan() {
                f64::NAN
            } else {
                w.max(e)
            }
        })
        .unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_worst_of_figures_is_nan_when_one_could_not_be_measured() {
        assert_eq!(worst(&[0.1, 0.3, 0.2]), 0.3);
        assert!(worst(&[0.1, f64::NAN, 0.2]).is_nan());
        assert!(worst(&[f64::NAN, 0.1]).is_nan());
        assert!(worst(&[]).is_nan());
    }

    #[test]
    fn selection_sizes_measure_locomotion_at_full_length_and_styles_quickly() {
        let (f, q, s) = (
            ControlSizes::full(),
            ControlSizes::quick(),
            ControlSizes::selection(),
        );
        assert_eq!(
            (s.measure_s, s.path_s, s.redirect_observe_s),
            (f.measure_s, f.path_s, f.redirect_observe_s)
        );
        assert_eq!(s.turn_fractions, f.turn_fractions);
        assert_eq!(
            (s.style_s, s.all_pairs, s.seeds),
            (q.style_s, q.all_pairs, q.seeds)
        );
    }

    #[test]
    fn redirect_and_rates_on_synthetic_tracks() {
        // Walk +z at 1 m/s for 10 ticks, then +x.
        let rate = 30.0;
        let mut root = vec![[0.0, 0.0]];
        for k in 1..40 {
            let p: [f64; 2] = root[k - 1];
            root.push(if k <= 10 {
                [p[0], p[1] + 1.0 / rate]
            } else {
                [p[0] + 1.0 / rate, p[1]]
            });
        }
        // Window 5 ticks: the displacement is within 20 deg of +x once at most one of its
        // five steps is still along +z (atan(1/4) = 14 deg).
        assert_eq!(redirect_ticks(&root, 10, [1.0, 0.0], 1.0, rate), Some(4));
        assert_eq!(redirect_ticks(&root, 10, [-1.0, 0.0], 1.0, rate), None);
        // Standing still never follows.
        let still = vec![[0.0, 0.0]; 40];
        assert_eq!(redirect_ticks(&still, 10, [1.0, 0.0], 1.0, rate), None);
        assert!((window_speed(&root, 0, 5, rate) - 0.95).abs() < 0.06);
        let yaw: Vec<f64> = (0..31).map(|k| 0.5 * k as f64 / rate).collect();
        assert!((heading_rate(&yaw, 0, rate) - 0.5).abs() < 1e-9);
        assert_eq!(turn_rates([-1.0, 0.5], &[0.5]), vec![0.25, -0.5]);
        assert_eq!(turn_rates([0.0, 0.5], &[0.5]), vec![0.25]);
    }
}

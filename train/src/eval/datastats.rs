//! Data-side statistics the evaluation compares generated motion against: per-class pose
//! speed, random-frame APD, mean pose and distance-to-mean percentiles, foot ground heights and
//! skating, explosion limits, the Fréchet feature space and per-class Gaussians, and the
//! nearest-neighbour class labeller.

use super::LABEL_HZ;
use super::control::STYLE_WINDOW_S;
use super::linalg::{GaussAcc, Gaussian, Pca};
use super::metrics::{
    ExplosionLimits, FootSkate, FootSkateResult, NearestClass, max_joint_speed, mean_joint_accel,
    mean_joint_speed, pose_distance, quantile, window_labels,
};
use crate::data::Dataset;
use dfn::generator::features::{facing_yaw, frame_features};
use dfn::model::FacingJoints;
use glam::{Quat, Vec3};
use std::collections::BTreeMap;

/// The foot joints of the foot-skating measure (canonical names).
pub const FOOT_JOINTS: [&str; 4] = ["LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"];
/// A foot joint is in contact when within this height (m) of its ground height.
pub const CONTACT_THRESHOLD: f64 = 0.05;
/// A foot joint's ground height is this quantile of its height over all data frames.
pub const GROUND_QUANTILE: f64 = 0.05;
/// The explosion detector's "data maximum" joint speed is this quantile of the per-frame largest
/// joint speed (frames 2.. of every clip), robust to mocap glitches and clip-start pops.
pub const SPEED_QUANTILE: f64 = 0.999;
/// Tolerance (m) on the data's hips height range for the explosion detector.
pub const HIPS_TOLERANCE: f64 = 0.05;
/// Principal components kept for the Fréchet distance.
pub const FD_COMPONENTS: usize = 32;
/// Fewest held-out frames of a class for it to be its own Fréchet reference.
pub const MIN_HELD_OUT_FRAMES: usize = 300;
/// Training frames kept (evenly strided) as nearest-neighbour references.
pub const NN_REFERENCES: usize = 20_000;
/// Random frame pairs for the data APD.
pub const APD_PAIRS: usize = 4000;
/// Key of the pooled statistics over all classes.
pub const ALL: &str = "all";

/// Root-relative pose of one frame of world positions.
#[derive(Clone, Debug)]
pub struct FrameFeat {
    facing: FacingJoints,
    buf: Vec<f32>,
    joints: usize,
}

impl FrameFeat {
    /// Scratch for skeletons of `joints` joints with facing joints `facing`.
    pub fn new(facing: FacingJoints, joints: usize) -> FrameFeat {
        FrameFeat {
            facing,
            buf: vec![0.0; 3 * joints + 4],
            joints,
        }
    }

    /// `(yaw, root-relative pose)` of `world` (J positions): the first `3 J` values of the
    /// frame features (dfn::generator::features).
    pub fn rel(&mut self, world: &[[f32; 3]]) -> (f32, &[f32]) {
        let yaw = facing_yaw(world, &self.facing);
        frame_features(world, yaw, (world, yaw), (world, yaw), &mut self.buf);
        (yaw, &self.buf[..3 * self.joints])
    }
}

/// Per-frame joint velocities (m/s) in the facing frame of the current frame:
/// `Ry(-yaw) (cur - prev) * rate`, `3 J` values into `out`.
pub fn facing_velocity(
    prev: &[[f32; 3]],
    cur: &[[f32; 3]],
    yaw: f32,
    rate_hz: f64,
    out: &mut [f32],
) {
    let inv = Quat::from_rotation_y(-yaw);
    for (k, (a, b)) in prev.iter().zip(cur).enumerate() {
        let v = inv * (Vec3::from_array(*b) - Vec3::from_array(*a)) * rate_hz as f32;
        out[3 * k..3 * k + 3].copy_from_slice(&v.to_array());
    }
}

/// The Fréchet feature space: `[root-relative positions (3 J, m), facing-frame joint velocities
/// (3 J, m/s)]`, each channel z-scored with the training frames' mean and std (floored at
/// 1e-3), then projected on the top [`FD_COMPONENTS`] principal components of the standardised
/// training frames.
#[derive(Clone, Debug)]
pub struct FdSpace {
    /// Raw channel means.
    pub mean: Vec<f64>,
    /// Raw channel stds.
    pub std: Vec<f64>,
    /// PCA of the standardised training frames.
    pub pca: Pca,
}

impl FdSpace {
    /// Input dimension (`6 J`).
    pub fn dim_in(&self) -> usize {
        self.mean.len()
    }

    /// Output dimension.
    pub fn dim(&self) -> usize {
        self.pca.k()
    }

    /// Project one frame (`rel`, `vel`: `3 J` values each) into `out` (`dim()` values), using
    /// `x` as scratch.
    pub fn project(&self, rel: &[f32], vel: &[f32], x: &mut Vec<f64>, out: &mut [f64]) {
        x.clear();
        x.extend(rel.iter().chain(vel).map(|&v| v as f64));
        for ((v, m), s) in x.iter_mut().zip(&self.mean).zip(&self.std) {
            *v = (*v - m) / s;
        }
        self.pca.project(x, out);
    }
}

/// Statistics of one class (or of all data, [`ALL`]).
#[derive(Clone, Debug)]
pub struct ClassStats {
    /// Class label.
    pub class: String,
    /// Clips.
    pub clips: usize,
    /// Frames (train + held-out).
    pub frames: usize,
    /// Training frames.
    pub train_frames: usize,
    /// Held-out frames.
    pub held_out_frames: usize,
    /// Mean root-relative joint speed (m/s) over all frames.
    pub mean_pose_speed: f64,
    /// Mean root-relative joint acceleration (m/s², [`mean_joint_accel`]) over all frames.
    pub mean_pose_accel: f64,
    /// APD (m) between random frame pairs.
    pub apd: f64,
    /// Mean root-relative pose over the class's training frames (`3 J`).
    pub mean_pose: Vec<f32>,
    /// 5th, 50th and 95th percentiles of the distance (m) of a frame's pose to `mean_pose`.
    pub dist_to_mean: [f64; 3],
    /// Foot skating of the data.
    pub foot: FootSkateResult,
    /// Mean pose speed (m/s) of every consecutive, non-overlapping
    /// [`FROZEN_WINDOW_S`](super::FROZEN_WINDOW_S) window of the class's clips (train and
    /// held-out; a clip's last partial window is dropped): what the frozen-window detector
    /// measures, on real motion.
    pub window_speeds: Vec<f64>,
    /// Gaussian of the training frames in the Fréchet space.
    pub fd_train: Gaussian,
    /// Gaussian of the held-out frames in the Fréchet space.
    pub fd_held_out: Gaussian,
    /// Fréchet-space point of the static mean pose with zero velocity.
    pub fd_static: Vec<f64>,
}

/// Everything the evaluation needs from the data.
#[derive(Clone, Debug)]
pub struct DataStats {
    /// Joint count.
    pub joints: usize,
    /// Model rate of the data.
    pub rate_hz: f64,
    /// Per class, plus [`ALL`].
    pub classes: BTreeMap<String, ClassStats>,
    /// Largest world joint speed (m/s) in the data (raw maximum over all frames).
    pub max_joint_speed: f64,
    /// The robust data maximum: [`SPEED_QUANTILE`] of the per-frame largest joint speed.
    pub robust_max_joint_speed: f64,
    /// Hips height range (m) of the data.
    pub hips_range: [f64; 2],
    /// The explosion limits derived from the data.
    pub limits: ExplosionLimits,
    /// Foot joint indices ([`FOOT_JOINTS`]).
    pub foot_joints: Vec<usize>,
    /// Ground height (m) per foot joint.
    pub foot_ground: Vec<f64>,
    /// The Fréchet feature space.
    pub fd: FdSpace,
    /// Class names indexed by the labeller's labels.
    pub label_names: Vec<String>,
    /// Nearest-neighbour labeller over training poses.
    pub nn: NearestClass,
    /// Fraction of held-out frames (sampled) the labeller assigns their own class.
    pub nn_held_out_accuracy: f64,
    /// Per class: `[windows, windows of the class]` of the held-out clips' own motion,
    /// labelled as the evaluation labels a stream's style (at [`LABEL_HZ`], windows of
    /// [`STYLE_WINDOW_S`], the majority label): what the style-share target can reach.
    pub nn_held_out_windows: BTreeMap<String, [usize; 2]>,
}

impl DataStats {
    /// The statistics of `class`, or of all data when the class has none.
    pub fn class_or_all(&self, class: &str) -> &ClassStats {
        self.classes
            .get(class)
            .unwrap_or_else(|| &self.classes[ALL])
    }

    /// The Fréchet reference of `class`: its own statistics when it has at least
    /// [`MIN_HELD_OUT_FRAMES`] held-out frames, else all data's.
    pub fn fd_reference(&self, class: &str) -> &ClassStats {
        match self.classes.get(class) {
            Some(c) if c.fd_held_out.count >= MIN_HELD_OUT_FRAMES => c,
            _ => &self.classes[ALL],
        }
    }
}

/// A small deterministic generator (SplitMix64) for sampling.
#[derive(Clone, Debug)]
pub struct SplitMix(pub u64);

impl SplitMix {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// Per-frame data views of one clip.
struct ClipView {
    class: String,
    held_out: bool,
    /// Root-relative poses, frames x 3J.
    rel: Vec<f32>,
    /// Facing-frame velocities (m/s), frames x 3J (frame 0 repeats frame 1's).
    vel: Vec<f32>,
}

/// The ground height of joint `joint`: the [`GROUND_QUANTILE`] of its world height over every
/// frame of `data` (NaN for no frames).
pub fn ground_height(data: &Dataset, joint: usize) -> f64 {
    let j = data.skeleton.len();
    let h: Vec<f64> = data
        .clips
        .iter()
        .flat_map(|c| c.world.iter().skip(joint).step_by(j.max(1)))
        .map(|p| p[1] as f64)
        .collect();
    quantile(&h, GROUND_QUANTILE)
}

/// Compute all data statistics of `data` at `rate_hz` (the data's rate).
pub fn compute(data: &Dataset, facing: FacingJoints, rate_hz: f64) -> Result<DataStats, String> {
    let j = data.skeleton.len();
    let r = 3 * j;
    if data.clips.is_empty() {
        return Err("the dataset has no clips".into());
    }
    let foot_joints: Vec<usize> = FOOT_JOINTS
        .iter()
        .map(|n| {
            data.skeleton
                .joint_index(n)
                .ok_or_else(|| format!("the data skeleton has no joint {n}"))
        })
        .collect::<Result<_, _>>()?;
    // Pass 1: per-frame views, speeds, heights.
    let mut ff = FrameFeat::new(facing, j);
    let mut views = Vec::with_capacity(data.clips.len());
    let mut max_speed = 0.0f64;
    let mut frame_speeds = Vec::new();
    let (mut hips_lo, mut hips_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for c in &data.clips {
        let n = c.frames();
        let w = |f: usize| &c.world[f * j..(f + 1) * j];
        let mut rel = Vec::with_capacity(n * r);
        let mut vel = vec![0.0f32; n * r];
        for f in 0..n {
            let (yaw, p) = ff.rel(w(f));
            rel.extend_from_slice(p);
            if f > 0 {
                facing_velocity(w(f - 1), w(f), yaw, rate_hz, &mut vel[f * r..(f + 1) * r]);
                let v = max_joint_speed(w(f - 1), w(f), rate_hz);
                max_speed = max_speed.max(v);
                if f > 1 {
                    frame_speeds.push(v);
                }
            }
            let h = c.world[f * j][1] as f64;
            hips_lo = hips_lo.min(h);
            hips_hi = hips_hi.max(h);
        }
        if n > 1 {
            let (a, b) = vel.split_at_mut(r);
            a.copy_from_slice(&b[..r]);
        }
        views.push(ClipView {
            class: c.class.clone(),
            held_out: c.held_out,
            rel,
            vel,
        });
    }
    let foot_ground: Vec<f64> = foot_joints
        .iter()
        .map(|&fj| ground_height(data, fj))
        .collect();
    let robust_speed = quantile(&frame_speeds, SPEED_QUANTILE);
    drop(frame_speeds);
    // Fréchet space from the training frames.
    let dim_in = 2 * r;
    let mut raw = GaussAcc::new(dim_in);
    let mut x = vec![0.0f64; dim_in];
    for v in views.iter().filter(|v| !v.held_out) {
        let n = v.rel.len() / r;
        for f in 1..n {
            for (o, s) in x.iter_mut().zip(
                v.rel[f * r..(f + 1) * r]
                    .iter()
                    .chain(&v.vel[f * r..(f + 1) * r]),
            ) {
                *o = *s as f64;
            }
            raw.push(&x);
        }
    }
    if raw.count() < 2 {
        return Err("the dataset has fewer than two training frames".into());
    }
    let g = raw.finish();
    let std: Vec<f64> = (0..dim_in)
        .map(|i| g.cov[i * dim_in + i].max(0.0).sqrt().max(1e-3))
        .collect();
    let mut corr = g.cov.clone();
    for i in 0..dim_in {
        for k in 0..dim_in {
            corr[i * dim_in + k] /= std[i] * std[k];
        }
    }
    let gstd = Gaussian {
        dim: dim_in,
        mean: vec![0.0; dim_in],
        cov: corr,
        count: g.count,
    };
    let fd = FdSpace {
        mean: g.mean.clone(),
        std,
        pca: Pca::from_gaussian(&gstd, FD_COMPONENTS),
    };
    // Pass 2: per-class statistics.
    let mut names: Vec<String> = views.iter().map(|v| v.class.clone()).collect();
    names.sort();
    names.dedup();
    let mut classes = BTreeMap::new();
    let mut all_names = names.clone();
    all_names.push(ALL.to_string());
    for name in &all_names {
        let sel: Vec<(usize, &ClipView)> = views
            .iter()
            .enumerate()
            .filter(|(_, v)| name == ALL || &v.class == name)
            .collect();
        classes.insert(
            name.clone(),
            class_stats(name, &sel, data, &fd, &foot_joints, &foot_ground, rate_hz),
        );
    }
    // Nearest-neighbour references: evenly strided training frames.
    let train_total: usize = views
        .iter()
        .filter(|v| !v.held_out)
        .map(|v| v.rel.len() / r)
        .sum();
    let stride = train_total.div_ceil(NN_REFERENCES).max(1);
    let mut refs = Vec::new();
    let mut labels = Vec::new();
    let mut k = 0usize;
    for v in views.iter().filter(|v| !v.held_out) {
        let lab = names.iter().position(|n| *n == v.class).unwrap_or(0) as u16;
        for f in 0..v.rel.len() / r {
            if k.is_multiple_of(stride) {
                refs.extend_from_slice(&v.rel[f * r..(f + 1) * r]);
                labels.push(lab);
            }
            k += 1;
        }
    }
    let nn = NearestClass::new(r, refs, labels);
    // Labeller accuracy on (strided) held-out frames.
    let (mut hit, mut tot) = (0usize, 0usize);
    for v in views.iter().filter(|v| v.held_out) {
        let lab = names.iter().position(|n| *n == v.class).unwrap_or(0) as u16;
        for f in (0..v.rel.len() / r).step_by(15) {
            if let Some(l) = nn.label(&v.rel[f * r..(f + 1) * r]) {
                hit += (l == lab) as usize;
                tot += 1;
            }
        }
    }
    // The same on 2-s windows of labels at the evaluation's label rate.
    let label_every = (rate_hz / LABEL_HZ).round().max(1.0) as usize;
    let window = ((STYLE_WINDOW_S * rate_hz / label_every as f64).round() as usize).max(1);
    let mut nn_held_out_windows: BTreeMap<String, [usize; 2]> = BTreeMap::new();
    for v in views.iter().filter(|v| v.held_out) {
        let lab = names.iter().position(|n| *n == v.class).unwrap_or(0) as u16;
        let labels: Vec<u16> = (0..v.rel.len() / r)
            .step_by(label_every)
            .map(|f| nn.label(&v.rel[f * r..(f + 1) * r]).unwrap_or(u16::MAX))
            .collect();
        let e = nn_held_out_windows.entry(v.class.clone()).or_default();
        for l in window_labels(&labels, window) {
            e[0] += 1;
            e[1] += (l == lab) as usize;
        }
    }
    Ok(DataStats {
        joints: j,
        rate_hz,
        classes,
        max_joint_speed: max_speed,
        robust_max_joint_speed: robust_speed,
        hips_range: [hips_lo, hips_hi],
        limits: ExplosionLimits::from_data(robust_speed, hips_lo, hips_hi, HIPS_TOLERANCE),
        foot_joints,
        foot_ground,
        fd,
        label_names: names,
        nn,
        nn_held_out_accuracy: if tot > 0 {
            hit as f64 / tot as f64
        } else {
            f64::NAN
        },
        nn_held_out_windows,
    })
}

fn class_stats(
    name: &str,
    sel: &[(usize, &ClipView)],
    data: &Dataset,
    fd: &FdSpace,
    foot_joints: &[usize],
    foot_ground: &[f64],
    rate_hz: f64,
) -> ClassStats {
    let j = data.skeleton.len();
    let r = 3 * j;
    let frames_of = |v: &ClipView| v.rel.len() / r;
    let frames: usize = sel.iter().map(|(_, v)| frames_of(v)).sum();
    let train_frames: usize = sel
        .iter()
        .filter(|(_, v)| !v.held_out)
        .map(|(_, v)| frames_of(v))
        .sum();
    // Mean pose (training frames; all frames if the class has no training frames).
    let mut mean = vec![0.0f64; r];
    let mut n = 0usize;
    let use_train = train_frames > 0;
    for (_, v) in sel.iter().filter(|(_, v)| !use_train || !v.held_out) {
        for row in v.rel.chunks_exact(r) {
            for (m, x) in mean.iter_mut().zip(row) {
                *m += *x as f64;
            }
            n += 1;
        }
    }
    let mean_pose: Vec<f32> = mean.iter().map(|m| (m / n.max(1) as f64) as f32).collect();
    // Speeds, distances to the mean pose, foot skating, Fréchet Gaussians.
    let (mut speed_sum, mut speed_n) = (0.0f64, 0usize);
    let (mut accel_sum, mut accel_n) = (0.0f64, 0usize);
    let mut dists = Vec::with_capacity(frames);
    let mut foot = FootSkate::new(
        foot_joints.to_vec(),
        foot_ground.to_vec(),
        CONTACT_THRESHOLD,
        rate_hz,
    );
    let mut acc_train = GaussAcc::new(fd.dim());
    let mut acc_held = GaussAcc::new(fd.dim());
    let mut x = Vec::new();
    let mut y = vec![0.0f64; fd.dim()];
    let window = ((super::FROZEN_WINDOW_S * rate_hz).round() as usize).max(1);
    let mut window_speeds = Vec::new();
    for (ci, v) in sel {
        let clip = &data.clips[*ci];
        foot.restart();
        let nf = frames_of(v);
        let (mut w_sum, mut w_n) = (0.0f64, 0usize);
        for f in 0..nf {
            let p = &v.rel[f * r..(f + 1) * r];
            dists.push(pose_distance(p, &mean_pose));
            foot.push(&clip.world[f * j..(f + 1) * j]);
            if f > 0 {
                let speed = mean_joint_speed(&v.rel[(f - 1) * r..f * r], p, rate_hz);
                speed_sum += speed;
                speed_n += 1;
                w_sum += speed;
                w_n += 1;
                if w_n == window {
                    window_speeds.push(w_sum / window as f64);
                    (w_sum, w_n) = (0.0, 0);
                }
                if f > 1 {
                    accel_sum += mean_joint_accel(
                        &v.rel[(f - 2) * r..(f - 1) * r],
                        &v.rel[(f - 1) * r..f * r],
                        p,
                        rate_hz,
                    );
                    accel_n += 1;
                }
                fd.project(p, &v.vel[f * r..(f + 1) * r], &mut x, &mut y);
                if v.held_out {
                    acc_held.push(&y);
                } else {
                    acc_train.push(&y);
                }
            }
        }
    }
    // Random-frame APD.
    let index: Vec<(usize, usize)> = sel
        .iter()
        .flat_map(|(k, v)| (0..frames_of(v)).map(move |f| (*k, f)))
        .collect();
    let mut rng = SplitMix(0xA9D0_5EED ^ name.len() as u64);
    let mut apd_sum = 0.0;
    let pos = |(k, f): (usize, usize)| {
        let v = sel.iter().find(|(i, _)| *i == k).map(|(_, v)| *v).unwrap();
        &v.rel[f * r..(f + 1) * r]
    };
    let pairs = if index.len() >= 2 { APD_PAIRS } else { 0 };
    for _ in 0..pairs {
        let a = index[rng.below(index.len())];
        let b = index[rng.below(index.len())];
        apd_sum += pose_distance(pos(a), pos(b));
    }
    let mut stat = vec![0.0f32; 2 * r];
    stat[..r].copy_from_slice(&mean_pose);
    let mut fd_static = vec![0.0f64; fd.dim()];
    fd.project(&stat[..r], &stat[r..], &mut x, &mut fd_static);
    ClassStats {
        class: name.to_string(),
        clips: sel.len(),
        frames,
        train_frames,
        held_out_frames: frames - train_frames,
        mean_pose_speed: speed_sum / speed_n.max(1) as f64,
        mean_pose_accel: accel_sum / accel_n.max(1) as f64,
        apd: if pairs > 0 {
            apd_sum / pairs as f64
        } else {
            f64::NAN
        },
        mean_pose,
        dist_to_mean: [
            quantile(&dists, 0.05),
            quantile(&dists, 0.5),
            quantile(&dists, 0.95),
        ],
        foot: foot.result(),
        window_speeds,
        fd_train: acc_train.finish(),
        fd_held_out: acc_held.finish(),
        fd_static,
    }
}

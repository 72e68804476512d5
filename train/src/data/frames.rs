//! Frame-level operations on canonical clips: resampling, forward kinematics, calibration-pose
//! trimming, ground statistics and the model's features and targets.

use super::{RATE_HZ, facing};
use dfn::generator::features::{facing_relative, facing_yaw, frame_features};
use dfn::skeleton::{Skeleton, forward_kinematics};
use glam::{Quat, Vec3};

/// Resample (rotations, hips) frames of `j` joints from `fps` to `rate` (slerp / lerp).
pub fn resample(
    rot: &[[f32; 4]],
    hips: &[[f32; 3]],
    j: usize,
    fps: f64,
    rate: f64,
) -> (Vec<[f32; 4]>, Vec<[f32; 3]>) {
    let n = hips.len();
    if (fps - rate).abs() < 1e-6 || n < 2 || fps.is_nan() || fps <= 0.0 {
        return (rot.to_vec(), hips.to_vec());
    }
    // The small epsilon keeps the last frame when `fps` is a rounded rate (30.00003).
    let m = ((n - 1) as f64 / fps * rate + 1e-3).floor() as usize + 1;
    let mut r = Vec::with_capacity(m * j);
    let mut h = Vec::with_capacity(m);
    for k in 0..m {
        let t = k as f64 / rate * fps;
        let i = (t.floor() as usize).min(n - 2);
        let a = ((t - i as f64) as f32).clamp(0.0, 1.0);
        for q in 0..j {
            let qa = Quat::from_array(rot[i * j + q]);
            let qb = Quat::from_array(rot[(i + 1) * j + q]);
            r.push(qa.slerp(qb, a).to_array());
        }
        h.push(
            Vec3::from_array(hips[i])
                .lerp(Vec3::from_array(hips[i + 1]), a)
                .to_array(),
        );
    }
    (r, h)
}

/// World positions of canonical frames.
pub fn world_positions(skel: &Skeleton, rot: &[[f32; 4]], hips: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let j = skel.len();
    let mut out = Vec::with_capacity(hips.len() * j);
    let mut local = vec![Quat::IDENTITY; j];
    let mut p = vec![Vec3::ZERO; j];
    let mut r = vec![Quat::IDENTITY; j];
    for (f, h) in hips.iter().enumerate() {
        for (l, q) in local.iter_mut().zip(&rot[f * j..(f + 1) * j]) {
            *l = Quat::from_array(*q);
        }
        forward_kinematics(skel, &local, Vec3::from_array(*h), &mut p, &mut r);
        out.extend(p.iter().map(|v| v.to_array()));
    }
    out
}

/// Leading frames in the calibration T-pose: both arms (shoulder to hand) within 20 degrees of
/// horizontal and straight (elbow angle under 20 degrees).
pub fn tpose_lead(world: &[[f32; 3]], j: usize) -> usize {
    let frames = world.len() / j;
    let arm_t = |f: usize, a: usize, b: usize, c: usize| {
        let p = |k: usize| Vec3::from_array(world[f * j + k]);
        let (u, l) = (p(b) - p(a), p(c) - p(b));
        let elev = (u + l).normalize_or_zero().y.abs().asin().to_degrees();
        elev < 20.0 && u.angle_between(l).to_degrees() < 20.0
    };
    (0..frames)
        .take_while(|&f| arm_t(f, 9, 10, 11) && arm_t(f, 13, 14, 15))
        .count()
}

/// 5th percentile over frames of the lowest joint's height.
pub fn lowest_joint_p5(world: &[[f32; 3]], j: usize) -> f32 {
    lowest_joint_percentile(world, j, 5)
}

/// Median over frames of the lowest joint's height (0 for no frames).
pub fn lowest_joint_median(world: &[[f32; 3]], j: usize) -> f32 {
    lowest_joint_percentile(world, j, 50)
}

/// The `q`-th percentile (0..100, the frame at index `frames * q / 100` in sorted order) over
/// frames of the lowest joint's height (0 for no frames).
pub fn lowest_joint_percentile(world: &[[f32; 3]], j: usize, q: usize) -> f32 {
    let low = lowest_joint_sorted(world, j);
    low.get(low.len() * q.min(99) / 100).copied().unwrap_or(0.0)
}

/// Frames either side of a frame in [`ground_track`]'s windows: a sixth of a second at the
/// model rate, so that a window of 0.37 s holds a stance foot of a walk (single support lasts
/// about 0.4 s) and the track still follows a step onto a block within a stance.
pub const GROUND_TRACK_HALF: usize = 5;

/// The height of the ground under the performer at every frame, estimated from the motion:
/// the lowest joint's lowest height over a window of [`GROUND_TRACK_HALF`] frames either side
/// (a stance foot stands on the ground), then averaged over the same window so that the
/// estimate moves smoothly. On a flat floor it stays within a few centimetres of the floor
/// (the heel-to-toe roll); on stairs, blocks or uneven terrain it follows them.
pub fn ground_track(world: &[[f32; 3]], j: usize) -> Vec<f32> {
    let low: Vec<f32> = world
        .chunks_exact(j)
        .map(|f| f.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min))
        .collect();
    let n = low.len();
    let window = |f: usize| f.saturating_sub(GROUND_TRACK_HALF)..(f + GROUND_TRACK_HALF + 1).min(n);
    let floor: Vec<f32> = (0..n)
        .map(|f| low[window(f)].iter().copied().fold(f32::INFINITY, f32::min))
        .collect();
    (0..n)
        .map(|f| {
            let w = &floor[window(f)];
            w.iter().sum::<f32>() / w.len() as f32
        })
        .collect()
}

/// The lowest joint's height of every frame, sorted.
fn lowest_joint_sorted(world: &[[f32; 3]], j: usize) -> Vec<f32> {
    let mut low: Vec<f32> = world
        .chunks_exact(j)
        .map(|f| f.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min))
        .collect();
    low.sort_by(f32::total_cmp);
    low
}

/// Leading frames (at most 10) whose step to the next frame moves some joint faster than
/// 9 m/s (above the data's 99th percentile of about 7 m/s): calibration poses that jump into
/// the motion (the first frame of every Daz clip).
pub fn leading_jumps(world: &[[f32; 3]], j: usize) -> usize {
    let frames = world.len() / j;
    let speed = |f: usize| {
        (0..j)
            .map(|k| {
                (Vec3::from_array(world[(f + 1) * j + k]) - Vec3::from_array(world[f * j + k]))
                    .length()
            })
            .fold(0.0, f32::max)
            * RATE_HZ as f32
    };
    (0..frames.saturating_sub(1).min(10))
        .take_while(|&f| speed(f) > 9.0)
        .count()
}

/// Features, quaternion targets and world positions of a canonical clip.
pub fn clip_features(
    skel: &Skeleton,
    rot: &[[f32; 4]],
    hips: &[[f32; 3]],
) -> (Vec<f32>, Vec<[f32; 4]>, Vec<[f32; 3]>) {
    let j = skel.len();
    let n = hips.len();
    let fd = 3 * j + 4;
    let world = world_positions(skel, rot, hips);
    let fj = facing();
    let yaw: Vec<f32> = (0..n)
        .map(|f| facing_yaw(&world[f * j..(f + 1) * j], &fj))
        .collect();
    let mut feats = vec![0.0; n * fd];
    let mut quats = rot.to_vec();
    for f in 0..n {
        let (a, b) = if f + 1 < n {
            (f, f + 1)
        } else {
            (f.saturating_sub(1), f)
        };
        let w = |k: usize| &world[k * j..(k + 1) * j];
        frame_features(
            w(f),
            yaw[f],
            (w(a), yaw[a]),
            (w(b), yaw[b]),
            &mut feats[f * fd..(f + 1) * fd],
        );
        quats[f * j] = facing_relative(rot[f * j], yaw[f]);
    }
    (feats, quats, world)
}

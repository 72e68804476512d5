//! Control targets from the data (`docs/control.md`): per training frame the style (the clip's
//! class), the mean facing-frame root velocity and the mean turn rate over the next H frames,
//! measured the way the runtime moves its root; the per-style ranges the model file records;
//! the per-row, per-window group dropout of the dynamics stage.

use super::Prepared;
use crate::config::ControlConfig;
use dfn::generator::control::encode;
use dfn::model::{ControlSpec, StyleInfo};
use dfn::skeleton::RootMotion;
use glam::{Quat, Vec3};
use rand_core::Rng;
use rand_pcg::Pcg32;

/// Control of every training frame (in [`Prepared`] frame order) and the spec it encodes with.
pub struct ControlData {
    /// Styles and ranges (written into the model file).
    pub spec: ControlSpec,
    /// The spec the training targets are encoded with: [`spec`](Self::spec) with the ranges
    /// of the horizon's motion, whatever window the file's ranges are measured over (a
    /// target is clamped only to what the data does over the horizon; every command the
    /// runtime clamps to the file's narrower ranges encodes the same under both).
    encode_spec: ControlSpec,
    /// Style (class index) per frame.
    pub style: Vec<usize>,
    /// Mean velocity over the next H frames in the frame's facing frame (m/s), or `None` near
    /// a clip's end (fewer than H / 4 frames left).
    pub future: Vec<Option<([f32; 2], f32)>>,
    dropout_all: f32,
}

/// The mean facing-frame velocity (m/s) and turn rate (rad/s) over the next `horizon` frames
/// of every frame of one clip, from its raw root values (`vx, vz, yaw rate` per frame at
/// `rate` Hz, in `root[k]`), integrated with the runtime's [`RootMotion`].
pub fn future_motion(root: &[[f32; 3]], horizon: usize, rate: f32) -> Vec<Option<([f32; 2], f32)>> {
    let n = root.len();
    let mut at = Vec::with_capacity(n);
    let mut r = RootMotion::default();
    let mut unwrapped = 0.0f32;
    for v in root {
        r.integrate(v[0], v[1], v[2]);
        unwrapped += if v[2].is_finite() { v[2] } else { 0.0 };
        at.push((r, unwrapped));
    }
    let min = (horizon / 4).max(1);
    (0..n)
        .map(|t| {
            let k = horizon.min(n - 1 - t);
            if k < min {
                return None;
            }
            let (a, ya) = at[t];
            let (b, yb) = at[t + k];
            let secs = k as f32 / rate;
            let d = Vec3::new(
                b.position[0] - a.position[0],
                0.0,
                b.position[2] - a.position[2],
            );
            let local = Quat::from_rotation_y(-a.yaw) * d;
            Some(([local.x / secs, local.z / secs], (yb - ya) / secs))
        })
        .collect()
}

/// The mean facing-frame velocity (m/s) and turn rate (rad/s) of every window of
/// [`future_motion`] over `window` frames; with `full`, only of the windows of all `window`
/// frames (what the clip sustains for that long).
pub fn window_motion(
    root: &[[f32; 3]],
    window: usize,
    rate: f32,
    full: bool,
) -> Vec<([f32; 2], f32)> {
    let window = window.max(1);
    let full_windows = root.len().saturating_sub(window);
    future_motion(root, window, rate)
        .into_iter()
        .enumerate()
        .filter(|&(t, _)| !full || t < full_windows)
        .filter_map(|(_, f)| f)
        .collect()
}

/// The length of a facing-frame velocity (m/s).
pub fn speed(v: [f32; 2]) -> f32 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// The root values (`vx, vz, yaw rate` per frame) of a clip's features for `j` joints.
pub fn root_values(features: &[f32], j: usize) -> Vec<[f32; 3]> {
    features
        .chunks_exact(3 * j + 4)
        .map(|x| [x[3 * j], x[3 * j + 1], x[3 * j + 2]])
        .collect()
}

/// The `q`-quantile of `v` (sorted copy, nearest rank; 0 for an empty slice).
fn quantile(v: &[f32], q: f64) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f32::total_cmp);
    s[((s.len() - 1) as f64 * q).round() as usize]
}

/// Every style's ranges and minutes: the 2nd and 98th percentiles over the recorded training
/// clips of `p` (not their time-scaled copies) of every frame's future motion over the
/// `horizon`, or, with `window`, of what the style sustains over every full window of that
/// many frames. The minutes count the recorded frames.
fn style_ranges(p: &Prepared, horizon: usize, window: Option<usize>, rate: f32) -> Vec<StyleInfo> {
    let j = p.data.skeleton.len();
    let classes = p.classes.len();
    let mut frames = vec![0usize; classes];
    let mut speeds = vec![Vec::new(); classes];
    let mut turns = vec![Vec::new(); classes];
    for (clip, &(_, len, class)) in p.data.training_clips().zip(&p.clips) {
        let root = root_values(&clip.features, j);
        frames[class] += len;
        let motion = match window {
            Some(w) => window_motion(&root, w, rate, true),
            None => window_motion(&root, horizon, rate, false),
        };
        for (v, w) in motion {
            speeds[class].push(speed(v));
            turns[class].push(w);
        }
    }
    p.classes
        .iter()
        .enumerate()
        .map(|(ci, name)| StyleInfo {
            name: name.clone(),
            speed: [quantile(&speeds[ci], 0.02), quantile(&speeds[ci], 0.98)],
            turn: [quantile(&turns[ci], 0.02), quantile(&turns[ci], 0.98)],
            minutes: frames[ci] as f32 / rate / 60.0,
        })
        .collect()
}

impl ControlData {
    /// Control targets of every training frame of `p`, with the model's horizon and rate.
    pub fn new(p: &Prepared, horizon: usize, rate: f32, cfg: &ControlConfig) -> ControlData {
        let j = p.data.skeleton.len();
        let mut style = vec![0; p.frames()];
        let mut future = vec![None; p.frames()];
        for (clip, &(start, len, class)) in p.laid_out().zip(&p.clips) {
            let root = root_values(&clip.features, j);
            for (t, fm) in future_motion(&root, horizon, rate).into_iter().enumerate() {
                style[start + t] = class;
                future[start + t] = fm;
            }
            debug_assert_eq!(root.len(), len);
        }
        let window = cfg.range_window_s.map(|s| (s * rate).round() as usize);
        let styles = |window| style_ranges(p, horizon, window, rate);
        let spec = ControlSpec {
            styles: styles(window),
            velocity_scale: cfg.velocity_scale,
            turn_scale: cfg.turn_scale,
            dropout: cfg.dropout,
            style_guidance: cfg.style_guidance.unwrap_or(0.0),
            free_sampling: cfg.free_sampling,
        };
        let encode_spec = match window {
            Some(_) => ControlSpec {
                styles: styles(None),
                ..spec.clone()
            },
            None => spec.clone(),
        };
        ControlData {
            spec,
            encode_spec,
            style,
            future,
            dropout_all: cfg.dropout_all,
        }
    }

    /// Probability of dropping every group of a row's window at once.
    pub fn dropout_all(&self) -> f32 {
        self.dropout_all
    }

    /// Length of a control vector.
    pub fn len(&self) -> usize {
        self.spec.len()
    }

    /// Whether there are no styles.
    pub fn is_empty(&self) -> bool {
        self.spec.is_empty()
    }

    /// Which groups (style, velocity, turn) a batch row keeps for one window: all are dropped
    /// with probability `dropout_all`, else each with the spec's dropout probability.
    pub fn keep(&self, rng: &mut Pcg32) -> [bool; 3] {
        let mut u = || (rng.next_u32() >> 8) as f32 / 16_777_216.0;
        if u() < self.dropout_all {
            return [false; 3];
        }
        let p = self.spec.dropout;
        [u() >= p, u() >= p, u() >= p]
    }

    /// Write the control vector of `frame` with the groups `keep` into `out`, exactly as the
    /// runtime encodes a command (same clamping to the style's ranges).
    pub fn encode(&self, frame: usize, keep: [bool; 3], out: &mut [f32]) {
        let style = keep[0].then_some(self.style[frame]);
        let fut = self.future[frame];
        let velocity = fut.filter(|_| keep[1]).map(|f| f.0);
        let turn = fut.filter(|_| keep[2]).map(|f| f.1);
        encode(&self.encode_spec, style, velocity, turn, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn future_motion_of_a_straight_walk_and_a_turn() {
        // 1 m/s forward at 30 Hz, no turn.
        let root = vec![[0.0, 1.0 / 30.0, 0.0]; 40];
        let f = future_motion(&root, 16, 30.0);
        let (v, w) = f[0].unwrap();
        assert!((v[1] - 1.0).abs() < 1e-4 && v[0].abs() < 1e-4 && w.abs() < 1e-6);
        // The last frames have no future.
        assert!(f[39].is_none() && f[36].is_none() && f[35].is_some());
        // Turning in place at 0.5 rad/s.
        let root = vec![[0.0, 0.0, 0.5 / 30.0]; 40];
        let (_, w) = future_motion(&root, 16, 30.0)[3].unwrap();
        assert!((w - 0.5).abs() < 1e-4);
        // Walking forward while turning: the velocity is in the start frame's facing frame,
        // so it swings to the turn's side (+x is the left for a yaw increase).
        let root = vec![[0.0, 1.0 / 30.0, 1.0 / 30.0]; 40];
        let (v, _) = future_motion(&root, 16, 30.0)[0].unwrap();
        assert!(v[1] > 0.8, "{v:?}");
        assert!(v[0].abs() > 0.1, "{v:?}");
    }

    #[test]
    fn window_motion_keeps_only_full_windows_when_asked() {
        // 1 m/s forward for 30 frames, then standing for 30.
        let mut root = vec![[0.0, 1.0 / 30.0, 0.0]; 30];
        root.extend(vec![[0.0; 3]; 30]);
        let full = window_motion(&root, 30, 30.0, true);
        // Windows starting at frames 0..30 have 30 frames after them.
        assert_eq!(full.len(), 30);
        // The first is all walk (the motion of frames 1..=30: 29 steps of the walk, 1 stand).
        assert!(
            (speed(full[0].0) - 29.0 / 30.0).abs() < 1e-4,
            "{:?}",
            full[0]
        );
        // The last sustains no speed.
        assert!(speed(full[29].0).abs() < 1e-6, "{:?}", full[29]);
        // Without `full`, the shorter windows near the end count too (at least a quarter of
        // the window left: frames 0..=52).
        let all = window_motion(&root, 30, 30.0, false);
        assert_eq!(all.len(), 53);
        assert!(all[30..].iter().all(|m| speed(m.0).abs() < 1e-6));
    }

    #[test]
    fn range_windows_beyond_ten_seconds_are_refused() {
        let cfg = ControlConfig::for_tests;
        assert!(cfg(None).validate().is_ok());
        assert!(cfg(Some(2.0)).validate().is_ok());
        for w in [0.0, 0.05, 10.5, f32::NAN, f32::INFINITY] {
            assert!(cfg(Some(w)).validate().is_err(), "{w}");
        }
    }
}

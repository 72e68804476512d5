//! The training data laid out for sampling: normalised features and quaternion targets of
//! every training clip (and of its time-scaled copies) in flat arrays, the class-balanced
//! window sampler (`docs/training.md`, data pipeline step 9), and the stateful window walk of
//! the dynamics stage.

use crate::config::AugmentConfig;
use crate::data::{Clip, Dataset, RATE_HZ, clip_features, resample};
use rand_core::Rng;
use rand_pcg::Pcg32;

/// Training data laid out for sampling.
pub struct Prepared {
    /// The dataset.
    pub data: Dataset,
    /// Normalised features of every frame, `[N * F]`.
    pub feats: Vec<f32>,
    /// Quaternion targets, `[N * 4J]`.
    pub quats: Vec<f32>,
    /// `(start, len, class index)` of every training clip in the frame arrays.
    pub clips: Vec<(usize, usize, usize)>,
    /// Class names.
    pub classes: Vec<String>,
    /// Class sampling weights (sqrt of frames, normalised).
    pub class_weight: Vec<f64>,
    /// Time-scaled copies of training clips, laid out after the recorded ones.
    pub augmented: Vec<Clip>,
    /// Frames of the recorded training clips (the first `recorded_frames` of the arrays).
    pub recorded_frames: usize,
}

impl Prepared {
    /// Lay out the training clips, then their time-scaled copies (`augment`).
    pub fn new(data: Dataset, augment: Option<&AugmentConfig>) -> Prepared {
        let j = data.skeleton.len();
        let fd = 3 * j + 4;
        let mut feats = Vec::new();
        let mut quats = Vec::new();
        let mut clips = Vec::new();
        let mut classes: Vec<String> = Vec::new();
        let mut frames_per_class: Vec<usize> = Vec::new();
        let augmented = match augment {
            Some(a) => time_scaled(&data, a),
            None => Vec::new(),
        };
        let recorded_frames = data.training_clips().map(|c| c.frames()).sum();
        for c in data.training_clips().chain(&augmented) {
            let ci = match classes.iter().position(|k| k == &c.class) {
                Some(i) => i,
                None => {
                    classes.push(c.class.clone());
                    frames_per_class.push(0);
                    classes.len() - 1
                }
            };
            frames_per_class[ci] += c.frames();
            let start = feats.len() / fd;
            for row in c.features.chunks_exact(fd) {
                for (i, v) in row.iter().enumerate() {
                    feats.push((v - data.mean[i]) / data.std[i]);
                }
            }
            quats.extend(c.quats.iter().flatten());
            clips.push((start, c.frames(), ci));
        }
        let w: Vec<f64> = frames_per_class
            .iter()
            .map(|&n| (n as f64).sqrt())
            .collect();
        let tot: f64 = w.iter().sum();
        Prepared {
            data,
            feats,
            quats,
            clips,
            classes,
            class_weight: w.iter().map(|x| x / tot).collect(),
            augmented,
            recorded_frames,
        }
    }

    /// Every clip laid out, in the order of [`clips`](Self::clips): the recorded training
    /// clips, then the time-scaled copies.
    pub fn laid_out(&self) -> impl Iterator<Item = &Clip> {
        self.data.training_clips().chain(&self.augmented)
    }

    /// Draw classes with probability proportional to (frames of the class)^`exponent`:
    /// 0.5 is the default of [`new`](Self::new), 0 draws every class equally often, 1 draws
    /// windows uniformly over frames.
    pub fn set_class_balance(&mut self, exponent: f64) {
        let mut frames = vec![0usize; self.classes.len()];
        for c in &self.clips {
            frames[c.2] += c.1;
        }
        let w: Vec<f64> = frames.iter().map(|&n| (n as f64).powf(exponent)).collect();
        let tot: f64 = w.iter().sum();
        self.class_weight = w.iter().map(|x| x / tot).collect();
    }

    /// The longest training clip of every class, classes in name order: where the seed
    /// states (and the training monitor's rollouts) start.
    pub fn seed_clips(&self) -> Vec<(&str, &crate::data::Clip)> {
        let mut classes: Vec<&str> = self.classes.iter().map(|s| s.as_str()).collect();
        classes.sort_unstable();
        classes
            .into_iter()
            .filter_map(|class| {
                self.data
                    .training_clips()
                    .filter(|k| k.class == class)
                    .max_by_key(|k| k.frames())
                    .map(|clip| (class, clip))
            })
            .collect()
    }

    /// Frames in all training clips.
    pub fn frames(&self) -> usize {
        self.clips.iter().map(|c| c.1).sum()
    }

    /// A class-balanced random window start of length `len` (clips shorter are skipped).
    pub fn sample(&self, rng: &mut Pcg32, len: usize) -> usize {
        self.sample_with_end(rng, len).0
    }

    /// Like [`sample`](Self::sample), also returning the end (exclusive) of the clip.
    pub fn sample_with_end(&self, rng: &mut Pcg32, len: usize) -> (usize, usize) {
        loop {
            let u = uniform(rng);
            let mut acc = 0.0;
            let mut ci = self.classes.len() - 1;
            for (i, w) in self.class_weight.iter().enumerate() {
                acc += w;
                if u < acc {
                    ci = i;
                    break;
                }
            }
            let cands: Vec<&(usize, usize, usize)> = self
                .clips
                .iter()
                .filter(|c| c.2 == ci && c.1 >= len)
                .collect();
            let total: usize = cands.iter().map(|c| c.1 - len + 1).sum();
            if total == 0 {
                continue;
            }
            let mut k = (rng.next_u64() % total as u64) as usize;
            for c in cands {
                let n = c.1 - len + 1;
                if k < n {
                    return (c.0 + k, c.0 + c.1);
                }
                k -= n;
            }
        }
    }
}

/// The time-scaled copies `augment` asks for of every training clip of `data` (named
/// `clip@k`), resampled from the model rate played `k` times as fast; copies shorter than 8
/// frames are skipped.
fn time_scaled(data: &Dataset, augment: &AugmentConfig) -> Vec<Clip> {
    let j = data.skeleton.len();
    let mut out = Vec::new();
    for c in data.training_clips() {
        if !augment.classes.is_empty() && !augment.classes.contains(&c.class) {
            continue;
        }
        for &k in &augment.time_scales {
            let (rotations, hips) = resample(&c.rotations, &c.hips, j, RATE_HZ * k, RATE_HZ);
            if hips.len() < 8 {
                continue;
            }
            let (features, quats, world) = clip_features(&data.skeleton, &rotations, &hips);
            out.push(Clip {
                family: c.family.clone(),
                class: c.class.clone(),
                name: format!("{}@{k}", c.name),
                subject: c.subject.clone(),
                rotations,
                hips,
                features,
                quats,
                world,
                trimmed: c.trimmed,
                held_out: false,
                source_hip_height: c.source_hip_height,
                root_scale: c.root_scale,
                ground_shift: c.ground_shift,
            });
        }
    }
    out
}

/// A uniform draw in [0, 1) from 24 bits.
fn uniform(rng: &mut Pcg32) -> f64 {
    (rng.next_u32() >> 8) as f64 / 16_777_216.0
}

/// Stateful truncated BPTT windows of the dynamics stage: each batch row walks through its clip
/// window after window (the caller carries the row's detached GRU state across windows, so the
/// model sees the long-run state distribution it meets when streaming); a row whose clip runs
/// out, or that has walked [`MAX_WINDOWS`](Self::MAX_WINDOWS) windows (so long clips do not hold
/// rows against the class balance), restarts at a random window from a zero state (the priming
/// regime).
pub(crate) struct WindowWalk {
    /// Per row: `(window start, clip end (exclusive), windows walked before this one)`.
    rows: Vec<(usize, usize, usize)>,
    /// Window length in frames.
    window: usize,
}

impl WindowWalk {
    /// Windows a row walks through before it restarts.
    pub(crate) const MAX_WINDOWS: usize = 8;

    /// `rows` rows, each at a class-balanced random window of `window` frames.
    pub(crate) fn new(p: &Prepared, rng: &mut Pcg32, rows: usize, window: usize) -> WindowWalk {
        WindowWalk {
            rows: (0..rows)
                .map(|_| {
                    let (s0, e) = p.sample_with_end(rng, window);
                    (s0, e, 0)
                })
                .collect(),
            window,
        }
    }

    /// The current window start (frame index) of every row.
    pub(crate) fn starts(&self) -> Vec<usize> {
        self.rows.iter().map(|r| r.0).collect()
    }

    /// Move every row on to its next window, or restart it at a random one; `restarted(i)` is
    /// called for every restarted row `i` (whose carried state must be zeroed).
    pub(crate) fn advance(
        &mut self,
        p: &Prepared,
        rng: &mut Pcg32,
        mut restarted: impl FnMut(usize),
    ) {
        let tw = self.window;
        for (i, r) in self.rows.iter_mut().enumerate() {
            if r.0 + 2 * tw <= r.1 && r.2 + 1 < Self::MAX_WINDOWS {
                r.0 += tw;
                r.2 += 1;
            } else {
                let (s0, e) = p.sample_with_end(rng, tw);
                *r = (s0, e, 0);
                restarted(i);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ControlConfig;
    use crate::trainer::control::ControlData;
    use std::collections::BTreeMap;

    /// A clip of `n` frames walking forward (+z) at `speed` m/s at the model rate.
    fn walk(name: &str, n: usize, speed: f32, held_out: bool) -> Clip {
        let z = (0..n).map(|f| f as f32 * speed / RATE_HZ as f32).collect();
        clip_along(name, z, held_out)
    }

    /// A clip whose hips move along +z through `z` (one value per frame).
    fn clip_along(name: &str, z: Vec<f32>, held_out: bool) -> Clip {
        let skel = dfn::skeleton::canonical::skeleton();
        let j = skel.len();
        let n = z.len();
        let rotations = vec![[0.0, 0.0, 0.0, 1.0]; n * j];
        let hips: Vec<[f32; 3]> = z.iter().map(|&z| [0.0, 0.95, z]).collect();
        let (features, quats, world) = clip_features(&skel, &rotations, &hips);
        Clip {
            family: "test".into(),
            class: "walk".into(),
            name: name.into(),
            subject: String::new(),
            rotations,
            hips,
            features,
            quats,
            world,
            trimmed: 0,
            held_out,
            source_hip_height: 0.95,
            root_scale: 1.0,
            ground_shift: 0.0,
        }
    }

    fn dataset(clips: Vec<Clip>) -> Dataset {
        let skeleton = dfn::skeleton::canonical::skeleton();
        let fd = 3 * skeleton.len() + 4;
        Dataset {
            skeleton,
            clips,
            mean: vec![0.0; fd],
            std: vec![1.0; fd],
            maps: BTreeMap::new(),
            unmapped: vec![],
            rests: vec![],
            off_floor: vec![],
        }
    }

    #[test]
    fn sustained_ranges_go_into_the_file_and_targets_keep_the_horizon_ranges() {
        // Walking 1.5 m/s for 2 s, then standing for 2 s.
        let z = (0..121)
            .map(|f| (f.min(60) as f32) * 1.5 / RATE_HZ as f32)
            .collect();
        let p = Prepared::new(dataset(vec![clip_along("a", z, false)]), None);
        let cfg = ControlConfig::for_tests;
        let horizon = ControlData::new(&p, 16, RATE_HZ as f32, &cfg(None));
        let sustained = ControlData::new(&p, 16, RATE_HZ as f32, &cfg(Some(2.0)));
        // Over the horizon the walk reaches its speed; over 2-s windows (61 of them, from the
        // walk's start to its stop) only the first sustains it.
        let (h, s) = (horizon.spec.styles[0].speed, sustained.spec.styles[0].speed);
        assert!((h[1] - 1.5).abs() < 1e-3, "{h:?}");
        assert!(s[1] < 1.47 && s[1] > 1.3, "{s:?}");
        assert!(s[0] < 0.05, "{s:?}");
        // The training targets are encoded alike: clamped to the horizon's ranges only.
        let (mut a, mut b) = (vec![0.0; horizon.len()], vec![0.0; sustained.len()]);
        horizon.encode(0, [true; 3], &mut a);
        sustained.encode(0, [true; 3], &mut b);
        assert_eq!(a, b);
        assert!((a[3] - 1.5 / 2.0).abs() < 1e-3, "{a:?}");
    }

    #[test]
    fn time_scaled_copies_move_faster_and_leave_the_recorded_ranges_alone() {
        let data = dataset(vec![walk("a", 121, 1.0, false), walk("b", 61, 1.0, true)]);
        let augment = AugmentConfig {
            time_scales: vec![1.25],
            classes: vec![],
        };
        let p = Prepared::new(data, Some(&augment));
        // The held-out clip is neither laid out nor copied.
        assert_eq!(p.augmented.len(), 1);
        assert_eq!(p.augmented[0].name, "a@1.25");
        assert_eq!(p.recorded_frames, 121);
        // 120 frame intervals played 1.25 times as fast: 96 intervals.
        assert_eq!(p.clips, vec![(0, 121, 0), (121, 97, 0)]);
        let cfg = ControlConfig::for_tests(None);
        let ctl = ControlData::new(&p, 16, RATE_HZ as f32, &cfg);
        let (v, _) = ctl.future[0].unwrap();
        assert!((v[1] - 1.0).abs() < 1e-3, "{v:?}");
        let (v, _) = ctl.future[121].unwrap();
        assert!((v[1] - 1.25).abs() < 1e-3, "{v:?}");
        // The recorded range and minutes: the copies do not widen or lengthen them.
        let style = &ctl.spec.styles[0];
        assert!((style.speed[1] - 1.0).abs() < 1e-3, "{:?}", style.speed);
        assert!((style.minutes - 121.0 / RATE_HZ as f32 / 60.0).abs() < 1e-6);
        // Classes not listed are not copied.
        let data = dataset(vec![walk("a", 121, 1.0, false)]);
        let only_run = AugmentConfig {
            time_scales: vec![1.25],
            classes: vec!["run".into()],
        };
        assert!(Prepared::new(data, Some(&only_run)).augmented.is_empty());
    }

    #[test]
    fn augment_factors_are_validated() {
        let a = |k: f64| AugmentConfig {
            time_scales: vec![k],
            classes: vec![],
        };
        assert!(a(1.25).validate().is_ok());
        for k in [1.0, 0.4, 2.5, f64::NAN] {
            assert!(a(k).validate().is_err(), "{k}");
        }
    }
}

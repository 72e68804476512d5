//! The training data laid out for sampling: normalised features and quaternion targets of
//! every training clip in flat arrays, the class-balanced window sampler (`docs/training.md`,
//! data pipeline step 9), and the stateful window walk of the dynamics stage.

use crate::data::Dataset;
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
}

impl Prepared {
    /// Lay out the training clips.
    pub fn new(data: Dataset) -> Prepared {
        let j = data.skeleton.len();
        let fd = 3 * j + 4;
        let mut feats = Vec::new();
        let mut quats = Vec::new();
        let mut clips = Vec::new();
        let mut classes: Vec<String> = Vec::new();
        let mut frames_per_class: Vec<usize> = Vec::new();
        for c in data.clips.iter().filter(|c| !c.held_out) {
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
        }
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
                    .clips
                    .iter()
                    .filter(|k| !k.held_out && k.class == class)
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

//! The per-frame and per-sequence measures of the evaluation, independent of where the frames
//! come from (generated rollouts or data clips): APD, frozen-window and explosion detection,
//! foot skating, nearest-class labelling, transition counting, window labels and the first
//! run of a label.
//!
//! Positions are metres. *Root-relative* poses are the first `3 J` values of the frame
//! features: joint positions minus the hips' ground projection, rotated into the facing frame.

/// Mean over joints of the Euclidean distance between two root-relative poses (`3 J` values).
pub fn pose_distance(a: &[f32], b: &[f32]) -> f64 {
    let j = a.len() / 3;
    let mut s = 0.0f64;
    for k in 0..j {
        let dx = (a[3 * k] - b[3 * k]) as f64;
        let dy = (a[3 * k + 1] - b[3 * k + 1]) as f64;
        let dz = (a[3 * k + 2] - b[3 * k + 2]) as f64;
        s += (dx * dx + dy * dy + dz * dz).sqrt();
    }
    s / j.max(1) as f64
}

/// Average pairwise distance (APD) between poses: the mean of [`pose_distance`] over all
/// unordered pairs. 0 for fewer than two poses.
pub fn apd(poses: &[&[f32]]) -> f64 {
    let n = poses.len();
    if n < 2 {
        return 0.0;
    }
    let mut s = 0.0;
    for i in 0..n {
        for k in i + 1..n {
            s += pose_distance(poses[i], poses[k]);
        }
    }
    s / (n * (n - 1) / 2) as f64
}

/// Mean joint speed (m/s) between two consecutive frames of `J` positions (`3 J` flat values)
/// at `rate_hz`.
pub fn mean_joint_speed(prev: &[f32], cur: &[f32], rate_hz: f64) -> f64 {
    pose_distance(prev, cur) * rate_hz
}

/// Mean joint acceleration magnitude (m/s²) over three consecutive root-relative poses
/// (`3 J` flat values each) at `rate_hz`: the mean over joints of the second difference's norm.
/// It measures frame-to-frame jitter, which a mean speed does not separate from motion.
pub fn mean_joint_accel(a: &[f32], b: &[f32], c: &[f32], rate_hz: f64) -> f64 {
    let j = a.len() / 3;
    let mut s = 0.0f64;
    for k in 0..j {
        let d: f64 = (0..3)
            .map(|i| {
                let x = c[3 * k + i] as f64 - 2.0 * b[3 * k + i] as f64 + a[3 * k + i] as f64;
                x * x
            })
            .sum();
        s += d.sqrt();
    }
    s / j.max(1) as f64 * rate_hz * rate_hz
}

/// Largest joint speed (m/s) between two consecutive frames of world positions.
pub fn max_joint_speed(prev: &[[f32; 3]], cur: &[[f32; 3]], rate_hz: f64) -> f64 {
    prev.iter()
        .zip(cur)
        .map(|(a, b)| {
            let d: f64 = (0..3).map(|i| ((b[i] - a[i]) as f64).powi(2)).sum();
            d.sqrt() * rate_hz
        })
        .fold(0.0, f64::max)
}

/// Limits of the explosion detector, from the data.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ExplosionLimits {
    /// Largest allowed joint speed (m/s): 2x the data maximum.
    pub max_joint_speed: f64,
    /// Lowest allowed hips height (m): data minimum minus the tolerance.
    pub hips_min: f64,
    /// Highest allowed hips height (m): data maximum plus the tolerance.
    pub hips_max: f64,
}

impl ExplosionLimits {
    /// Limits from data statistics: `2 x max_speed`, `[hips_lo - tol, hips_hi + tol]`.
    pub fn from_data(max_speed: f64, hips_lo: f64, hips_hi: f64, tol: f64) -> ExplosionLimits {
        ExplosionLimits {
            max_joint_speed: 2.0 * max_speed,
            hips_min: hips_lo - tol,
            hips_max: hips_hi + tol,
        }
    }
}

/// Counts of one or more monitored sequences.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct StabilityCounts {
    /// Ticks monitored.
    pub ticks: u64,
    /// Ticks with a non-finite output (decoder fault or non-finite position).
    pub nan_ticks: u64,
    /// Complete frozen-test windows monitored.
    pub windows: u64,
    /// Windows whose mean root-relative joint speed was below the frozen threshold.
    pub frozen_windows: u64,
    /// Ticks with an explosion (a joint too fast, or the hips height out of range).
    pub explosion_ticks: u64,
    /// Of those, ticks with a joint speed over the limit.
    pub speed_explosions: u64,
    /// Of those, ticks with the hips height out of range.
    pub height_explosions: u64,
    /// First tick (1-based within its sequence) with an explosion, if any.
    pub first_explosion_tick: Option<u64>,
    /// First tick with a non-finite output, if any.
    pub first_nan_tick: Option<u64>,
    /// Sum over ticks of the mean root-relative joint speed (m/s), finite ticks only.
    pub speed_sum: f64,
    /// Ticks in `speed_sum`.
    pub speed_ticks: u64,
    /// Sum over ticks of [`mean_joint_accel`] (m/s²), finite ticks only.
    pub accel_sum: f64,
    /// Ticks in `accel_sum`.
    pub accel_ticks: u64,
}

impl StabilityCounts {
    /// Add another sequence's counts (keeps the earliest first ticks).
    pub fn add(&mut self, o: &StabilityCounts) {
        self.ticks += o.ticks;
        self.nan_ticks += o.nan_ticks;
        self.windows += o.windows;
        self.frozen_windows += o.frozen_windows;
        self.explosion_ticks += o.explosion_ticks;
        self.speed_explosions += o.speed_explosions;
        self.height_explosions += o.height_explosions;
        let min = |a: Option<u64>, b: Option<u64>| match (a, b) {
            (Some(x), Some(y)) => Some(x.min(y)),
            (x, y) => x.or(y),
        };
        self.first_explosion_tick = min(self.first_explosion_tick, o.first_explosion_tick);
        self.first_nan_tick = min(self.first_nan_tick, o.first_nan_tick);
        self.speed_sum += o.speed_sum;
        self.speed_ticks += o.speed_ticks;
        self.accel_sum += o.accel_sum;
        self.accel_ticks += o.accel_ticks;
    }

    /// Mean root-relative joint speed (m/s) over the monitored ticks.
    pub fn mean_speed(&self) -> f64 {
        self.speed_sum / self.speed_ticks.max(1) as f64
    }

    /// Mean root-relative joint acceleration (m/s²) over the monitored ticks.
    pub fn mean_accel(&self) -> f64 {
        self.accel_sum / self.accel_ticks.max(1) as f64
    }
}

/// Streaming stability monitor of one sequence: NaN ticks, frozen windows, explosions.
///
/// - NaN tick: the caller's fault flag, or any non-finite world position.
/// - Frozen window: consecutive non-overlapping windows of `window` ticks; a window is frozen
///   when its mean root-relative joint speed (mean over joints and ticks) is below
///   `frozen_speed` (m/s).
/// - Explosion: any joint's world speed above `limits.max_joint_speed` or the hips (joint 0)
///   height outside `[limits.hips_min, limits.hips_max]`.
#[derive(Clone, Debug)]
pub struct StabilityMonitor {
    limits: ExplosionLimits,
    frozen_speed: f64,
    window: usize,
    rate_hz: f64,
    prev_world: Vec<[f32; 3]>,
    prev_rel: Vec<f32>,
    prev2_rel: Vec<f32>,
    have_prev: bool,
    have_prev2: bool,
    win_sum: f64,
    win_n: usize,
    counts: StabilityCounts,
}

impl StabilityMonitor {
    /// A monitor with explosion `limits`, frozen threshold `frozen_speed` (m/s), frozen window
    /// length `window` ticks, at `rate_hz`.
    pub fn new(
        limits: ExplosionLimits,
        frozen_speed: f64,
        window: usize,
        rate_hz: f64,
    ) -> StabilityMonitor {
        StabilityMonitor {
            limits,
            frozen_speed,
            window: window.max(1),
            rate_hz,
            prev_world: Vec::new(),
            prev_rel: Vec::new(),
            prev2_rel: Vec::new(),
            have_prev: false,
            have_prev2: false,
            win_sum: 0.0,
            win_n: 0,
            counts: StabilityCounts::default(),
        }
    }

    /// Feed one tick: world positions, root-relative pose (`3 J` values) and whether the
    /// runtime reported a fault on this tick.
    pub fn push(&mut self, world: &[[f32; 3]], rel: &[f32], fault: bool) {
        let c = &mut self.counts;
        c.ticks += 1;
        let t = c.ticks;
        let finite = world.iter().all(|p| p.iter().all(|v| v.is_finite()))
            && rel.iter().all(|v| v.is_finite());
        if fault || !finite {
            c.nan_ticks += 1;
            c.first_nan_tick.get_or_insert(t);
        }
        let hips = world.first().map(|p| p[1] as f64).unwrap_or(0.0);
        let height_bad = !(self.limits.hips_min..=self.limits.hips_max).contains(&hips);
        let mut speed_bad = false;
        if self.have_prev {
            let v = max_joint_speed(&self.prev_world, world, self.rate_hz);
            // NaN speeds count as too fast.
            speed_bad = v.is_nan() || v > self.limits.max_joint_speed;
            let s = mean_joint_speed(&self.prev_rel, rel, self.rate_hz);
            self.win_sum += if s.is_finite() { s } else { 0.0 };
            if s.is_finite() {
                c.speed_sum += s;
                c.speed_ticks += 1;
            }
            if self.have_prev2 {
                let a = mean_joint_accel(&self.prev2_rel, &self.prev_rel, rel, self.rate_hz);
                if a.is_finite() {
                    c.accel_sum += a;
                    c.accel_ticks += 1;
                }
            }
            self.win_n += 1;
            if self.win_n == self.window {
                c.windows += 1;
                if self.win_sum / (self.window as f64) < self.frozen_speed {
                    c.frozen_windows += 1;
                }
                self.win_sum = 0.0;
                self.win_n = 0;
            }
        }
        if speed_bad || height_bad {
            c.explosion_ticks += 1;
            c.speed_explosions += speed_bad as u64;
            c.height_explosions += height_bad as u64;
            c.first_explosion_tick.get_or_insert(t);
        }
        self.prev_world.clear();
        self.prev_world.extend_from_slice(world);
        std::mem::swap(&mut self.prev2_rel, &mut self.prev_rel);
        self.have_prev2 = self.have_prev;
        self.prev_rel.clear();
        self.prev_rel.extend_from_slice(rel);
        self.have_prev = true;
    }

    /// The counts so far (an incomplete last window is not counted).
    pub fn counts(&self) -> &StabilityCounts {
        &self.counts
    }
}

/// Frozen windows of a whole sequence of root-relative poses (each `3 J` values): see
/// [`StabilityMonitor`]. Returns `(frozen, windows)`.
pub fn frozen_windows(
    rel: &[Vec<f32>],
    window: usize,
    frozen_speed: f64,
    rate_hz: f64,
) -> (u64, u64) {
    let limits = ExplosionLimits {
        max_joint_speed: f64::INFINITY,
        hips_min: f64::NEG_INFINITY,
        hips_max: f64::INFINITY,
    };
    let mut m = StabilityMonitor::new(limits, frozen_speed, window, rate_hz);
    for r in rel {
        let world: Vec<[f32; 3]> = r.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
        m.push(&world, r, false);
    }
    (m.counts.frozen_windows, m.counts.windows)
}

/// Explosion ticks of a sequence of world-position frames under `limits`.
pub fn explosion_ticks(world: &[Vec<[f32; 3]>], limits: ExplosionLimits, rate_hz: f64) -> u64 {
    let mut m = StabilityMonitor::new(limits, 0.0, usize::MAX, rate_hz);
    for w in world {
        let rel: Vec<f32> = w.iter().flatten().copied().collect();
        m.push(w, &rel, false);
    }
    m.counts.explosion_ticks
}

/// Foot-skating accumulator: mean horizontal speed of foot joints while in ground contact,
/// and the distribution of the lowest foot joint's height.
///
/// Joint `feet[i]` is in contact on a frame when its height is below `ground[i] + threshold`
/// on both that frame and the previous one; its horizontal (x, z) world speed then counts.
#[derive(Clone, Debug)]
pub struct FootSkate {
    feet: Vec<usize>,
    ground: Vec<f64>,
    threshold: f64,
    rate_hz: f64,
    prev: Vec<[f32; 3]>,
    sum: f64,
    contacts: u64,
    samples: u64,
    /// Frames per [`LOW_BIN`] of the lowest foot joint's height from [`LOW_MIN`] (the ends
    /// collect what lies beyond); empty until a frame is pushed or merged.
    lows: Vec<u64>,
}

/// Bin width of the lowest-foot-height histogram of a [`FootSkate`] (m).
const LOW_BIN: f64 = 0.001;
/// Lower end of the lowest-foot-height histogram (m).
const LOW_MIN: f64 = -0.5;
/// Bins of the lowest-foot-height histogram (up to 2.5 m).
const LOW_BINS: usize = 3000;

/// Result of a [`FootSkate`].
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct FootSkateResult {
    /// Mean horizontal speed (m/s) of feet in contact; NaN when there was no contact.
    pub mean_contact_speed: f64,
    /// Fraction of foot-frames in contact.
    pub contact_fraction: f64,
    /// Foot-frames in contact.
    pub contacts: u64,
    /// Median over frames of the lowest foot joint's height (m, to 1 mm); NaN without frames.
    pub lowest_median: f64,
}

impl FootSkate {
    /// Accumulator for joints `feet` with ground heights `ground` (same length).
    pub fn new(feet: Vec<usize>, ground: Vec<f64>, threshold: f64, rate_hz: f64) -> FootSkate {
        FootSkate {
            feet,
            ground,
            threshold,
            rate_hz,
            prev: Vec::new(),
            sum: 0.0,
            contacts: 0,
            samples: 0,
            lows: Vec::new(),
        }
    }

    /// Forget the previous frame (start of a new sequence).
    pub fn restart(&mut self) {
        self.prev.clear();
    }

    /// Feed one frame of world positions.
    pub fn push(&mut self, world: &[[f32; 3]]) {
        let low = self
            .feet
            .iter()
            .map(|&j| world[j][1] as f64)
            .fold(f64::INFINITY, f64::min);
        if low.is_finite() {
            if self.lows.is_empty() {
                self.lows = vec![0; LOW_BINS];
            }
            let b = ((low - LOW_MIN) / LOW_BIN)
                .floor()
                .clamp(0.0, (LOW_BINS - 1) as f64);
            self.lows[b as usize] += 1;
        }
        if !self.prev.is_empty() {
            for (i, &j) in self.feet.iter().enumerate() {
                let (a, b) = (self.prev[j], world[j]);
                let lim = self.ground[i] + self.threshold;
                self.samples += 1;
                if (a[1] as f64) < lim && (b[1] as f64) < lim {
                    let v = (((b[0] - a[0]) as f64).powi(2) + ((b[2] - a[2]) as f64).powi(2))
                        .sqrt()
                        * self.rate_hz;
                    if v.is_finite() {
                        self.sum += v;
                        self.contacts += 1;
                    }
                }
            }
        }
        self.prev.clear();
        self.prev.extend_from_slice(world);
    }

    /// Merge another accumulator's sums.
    pub fn merge(&mut self, o: &FootSkate) {
        self.sum += o.sum;
        self.contacts += o.contacts;
        self.samples += o.samples;
        if !o.lows.is_empty() {
            if self.lows.is_empty() {
                self.lows = vec![0; LOW_BINS];
            }
            for (a, b) in self.lows.iter_mut().zip(&o.lows) {
                *a += b;
            }
        }
    }

    /// Median of the lowest foot joint's height over the frames pushed (bin centre).
    fn lowest_median(&self) -> f64 {
        let n: u64 = self.lows.iter().sum();
        let mut seen = 0;
        for (b, &k) in self.lows.iter().enumerate() {
            seen += k;
            if 2 * seen >= n && n > 0 {
                return LOW_MIN + (b as f64 + 0.5) * LOW_BIN;
            }
        }
        f64::NAN
    }

    /// The result so far.
    pub fn result(&self) -> FootSkateResult {
        FootSkateResult {
            mean_contact_speed: if self.contacts > 0 {
                self.sum / self.contacts as f64
            } else {
                f64::NAN
            },
            contact_fraction: self.contacts as f64 / self.samples.max(1) as f64,
            contacts: self.contacts,
            lowest_median: self.lowest_median(),
        }
    }
}

/// Nearest-neighbour class labeller over root-relative poses.
#[derive(Clone, Debug)]
pub struct NearestClass {
    dim: usize,
    refs: Vec<f32>,
    labels: Vec<u16>,
}

impl NearestClass {
    /// Reference poses (`n x dim`, flat) with one class label each.
    pub fn new(dim: usize, refs: Vec<f32>, labels: Vec<u16>) -> NearestClass {
        assert_eq!(refs.len(), dim * labels.len(), "NearestClass: sizes differ");
        NearestClass { dim, refs, labels }
    }

    /// Number of reference poses.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// True without references.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// Label of the nearest reference (squared Euclidean distance over all values); `None`
    /// without references or for a non-finite query.
    pub fn label(&self, q: &[f32]) -> Option<u16> {
        if self.labels.is_empty() || q.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let mut best = (f32::INFINITY, 0usize);
        let split = self.dim - self.dim % 8;
        for (i, r) in self.refs.chunks_exact(self.dim).enumerate() {
            // Eight independent lanes so the compiler vectorises the reduction.
            let mut lanes = [0.0f32; 8];
            for (ra, qa) in r[..split].chunks_exact(8).zip(q[..split].chunks_exact(8)) {
                for l in 0..8 {
                    let e = ra[l] - qa[l];
                    lanes[l] += e * e;
                }
            }
            let mut d: f32 = lanes.iter().sum();
            for (a, b) in r[split..].iter().zip(&q[split..]) {
                d += (a - b) * (a - b);
            }
            if d < best.0 {
                best = (d, i);
            }
        }
        Some(self.labels[best.1])
    }
}

/// Transitions in a label sequence: runs shorter than `min_run` samples are ignored; a
/// transition is a change of label between consecutive kept runs.
pub fn count_transitions(labels: &[u16], min_run: usize) -> usize {
    let mut kept: Vec<u16> = Vec::new();
    let mut i = 0;
    while i < labels.len() {
        let mut k = i;
        while k < labels.len() && labels[k] == labels[i] {
            k += 1;
        }
        if k - i >= min_run.max(1) && kept.last() != Some(&labels[i]) {
            kept.push(labels[i]);
        }
        i = k;
    }
    kept.len().saturating_sub(1)
}

/// The label of every consecutive, non-overlapping window of `window` labels (an incomplete
/// last window is dropped): the label most frequent in the window (ties: the one that occurs
/// first). `u16::MAX` (unlabelled) does not vote; a window without votes is `u16::MAX`.
pub fn window_labels(labels: &[u16], window: usize) -> Vec<u16> {
    labels
        .chunks_exact(window.max(1))
        .map(|w| {
            let mut best = (0usize, u16::MAX);
            for &l in w.iter().filter(|&&l| l != u16::MAX) {
                let n = w.iter().filter(|&&x| x == l).count();
                if n > best.0 {
                    best = (n, l);
                }
            }
            best.1
        })
        .collect()
}

/// The index of the first label at or after `from` that starts a run of at least `min_run`
/// consecutive `target` labels (the run must fit in `labels`); `None` when there is none.
pub fn first_run(labels: &[u16], target: u16, min_run: usize, from: usize) -> Option<usize> {
    let n = min_run.max(1);
    (from..labels.len().saturating_sub(n - 1))
        .find(|&i| labels[i..i + n].iter().all(|&l| l == target))
}

/// The `q`-quantile (0..=1) of the finite values of `v` by linear interpolation of the sorted
/// values; NaN if there are none.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(|a, b| a.total_cmp(b));
    let pos = q.clamp(0.0, 1.0) * (s.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    s[lo] + (s[hi] - s[lo]) * (pos - lo as f64)
}

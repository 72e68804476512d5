//! The evaluation's sequence measures: APD, frozen windows, explosions, transitions, foot
//! skating, smoothness (speed and acceleration).

use dfn_train::eval::metrics::{
    ExplosionLimits, FootSkate, StabilityMonitor, apd, count_transitions, explosion_ticks,
    first_run, frozen_windows, mean_joint_accel, pose_distance, window_labels,
};

const J: usize = 24;
const RATE: f64 = 30.0;

/// A standing figure: joint k at height k * 0.07, spread in x.
fn pose(t: f64, amplitude: f32) -> Vec<f32> {
    (0..J)
        .flat_map(|k| {
            let w = (t as f32 * 2.0 + k as f32 * 0.3).sin() * amplitude;
            [0.05 * (k % 5) as f32 + w, 0.07 * k as f32, w * 0.5]
        })
        .collect()
}

fn world(p: &[f32]) -> Vec<[f32; 3]> {
    p.chunks_exact(3)
        .map(|c| [c[0], c[1] + 0.9, c[2]])
        .collect()
}

#[test]
fn apd_of_identical_rollouts_is_zero() {
    let p = pose(0.3, 0.2);
    let poses: Vec<&[f32]> = (0..8).map(|_| p.as_slice()).collect();
    assert_eq!(apd(&poses), 0.0);
    assert_eq!(apd(&poses[..1]), 0.0);
    let q: Vec<f32> = p
        .iter()
        .enumerate()
        .map(|(i, v)| v + if i % 3 == 0 { 0.1 } else { 0.0 })
        .collect();
    // Two poses 0.1 m apart in x at every joint: APD = 0.1.
    assert!((apd(&[&p, &q]) - 0.1).abs() < 1e-6);
    assert!((pose_distance(&p, &q) - 0.1).abs() < 1e-6);
}

#[test]
fn frozen_detector_flags_a_constant_sequence_only() {
    let still: Vec<Vec<f32>> = (0..300).map(|_| pose(0.0, 0.2)).collect();
    let moving: Vec<Vec<f32>> = (0..300).map(|i| pose(i as f64 / RATE, 0.2)).collect();
    let window = 60;
    let threshold = 0.05; // m/s
    let (f, w) = frozen_windows(&still, window, threshold, RATE);
    assert_eq!(
        (f, w),
        (4, 4),
        "the first tick has no speed, so 299 speeds make 4 windows"
    );
    let (f, w) = frozen_windows(&moving, window, threshold, RATE);
    assert_eq!((f, w), (0, 4));
    // Moving for 2 s then stopping: only the still windows are frozen.
    let mixed: Vec<Vec<f32>> = (0..300)
        .map(|i| pose((i.min(120)) as f64 / RATE, 0.2))
        .collect();
    let (f, _) = frozen_windows(&mixed, window, threshold, RATE);
    assert_eq!(f, 2);
}

#[test]
fn explosion_detector_flags_a_jump() {
    let limits = ExplosionLimits::from_data(5.0, 0.5, 1.2, 0.05);
    assert_eq!(limits.max_joint_speed, 10.0);
    let smooth: Vec<Vec<[f32; 3]>> = (0..200)
        .map(|i| world(&pose(i as f64 / RATE, 0.2)))
        .collect();
    assert_eq!(explosion_ticks(&smooth, limits, RATE), 0);
    // One joint jumps 1 m in one tick (30 m/s) and back.
    let mut jump = smooth.clone();
    jump[100][11][0] += 1.0;
    assert_eq!(explosion_ticks(&jump, limits, RATE), 2);
    // The hips leave the data's height range.
    let mut high = smooth.clone();
    for f in &mut high[150..] {
        for p in f.iter_mut() {
            p[1] += 1.0;
        }
    }
    assert!(explosion_ticks(&high, limits, RATE) >= 50);
    // A non-finite position is a NaN tick (counted apart from explosions).
    let mut m = StabilityMonitor::new(limits, 0.0, 60, RATE);
    for (i, w) in smooth.iter().enumerate() {
        let mut w = w.clone();
        if i == 10 {
            w[3][1] = f32::NAN;
        }
        let rel: Vec<f32> = w.iter().flatten().copied().collect();
        m.push(&w, &rel, i == 20);
    }
    let c = m.counts();
    assert_eq!((c.nan_ticks, c.first_nan_tick), (2, Some(11)));
    assert_eq!(c.ticks, 200);
}

#[test]
fn transitions_need_persistent_labels() {
    assert_eq!(count_transitions(&[0, 0, 0, 0, 0, 0], 5), 0);
    assert_eq!(count_transitions(&[0, 0, 0, 0, 0, 1, 1, 1, 1, 1], 5), 1);
    // A short blip of another class is ignored and does not split the run.
    assert_eq!(count_transitions(&[0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0], 5), 0);
    assert_eq!(
        count_transitions(&[0, 0, 0, 0, 0, 2, 2, 2, 2, 2, 0, 0, 0, 0, 0], 5),
        2
    );
}

#[test]
fn foot_skating_counts_sliding_feet_on_the_ground() {
    let mut fs = FootSkate::new(vec![0], vec![0.02], 0.05, RATE);
    for i in 0..31 {
        // On the ground (3 cm), sliding 1 m/s along x.
        fs.push(&[[i as f32 / 30.0, 0.03, 0.0]]);
    }
    let r = fs.result();
    assert_eq!(r.contacts, 30);
    assert!((r.mean_contact_speed - 1.0).abs() < 1e-4, "{r:?}");
    let mut air = FootSkate::new(vec![0], vec![0.02], 0.05, RATE);
    for i in 0..31 {
        air.push(&[[i as f32 / 30.0, 0.5, 0.0]]);
    }
    assert_eq!(air.result().contacts, 0);
    assert!(air.result().mean_contact_speed.is_nan());
}

#[test]
fn the_lowest_foot_height_is_the_median_over_frames_and_merges() {
    // Two feet; the lower one counts: 0.03 m on 20 frames, 0.25 m (both up) on 11.
    let mut a = FootSkate::new(vec![0, 1], vec![0.02, 0.02], 0.05, RATE);
    for i in 0..31 {
        let low = if i < 20 { 0.03 } else { 0.25 };
        a.push(&[[0.0, low, 0.0], [0.0, low + 0.1, 0.0]]);
    }
    assert!(
        (a.result().lowest_median - 0.03).abs() <= 0.001,
        "{:?}",
        a.result()
    );
    // Merged with 40 frames at 0.25 m, the median moves up; an empty accumulator has none.
    let mut b = FootSkate::new(vec![0, 1], vec![0.02, 0.02], 0.05, RATE);
    for _ in 0..40 {
        b.push(&[[0.0, 0.25, 0.0], [0.0, 0.3, 0.0]]);
    }
    let mut all = FootSkate::new(vec![], vec![], 0.0, RATE);
    assert!(all.result().lowest_median.is_nan());
    all.merge(&a);
    all.merge(&b);
    assert!((all.result().lowest_median - 0.25).abs() <= 0.001);
}

#[test]
fn acceleration_separates_jitter_from_motion() {
    // Constant velocity: zero acceleration; a 1 cm alternating jitter: 2 cm second differences.
    let at = |x: f32| -> Vec<f32> { (0..J).flat_map(|k| [x, 0.07 * k as f32, 0.0]).collect() };
    let (a, b, c) = (at(0.0), at(0.01), at(0.02));
    assert!(mean_joint_accel(&a, &b, &c, RATE).abs() < 1e-4);
    let jitter = mean_joint_accel(&a, &b, &a, RATE);
    assert!((jitter - 0.02 * RATE * RATE).abs() < 1e-3, "{jitter}");
    // The monitor sums speed and acceleration over finite ticks; a jittering stream has the
    // speed of the smooth one at the same step size but a far larger acceleration.
    let limits = ExplosionLimits::from_data(50.0, 0.0, 5.0, 0.05);
    let run = |frames: &[Vec<f32>]| {
        let mut m = StabilityMonitor::new(limits, 0.0, 60, RATE);
        for f in frames {
            m.push(&world(f), f, false);
        }
        m.counts().clone()
    };
    let smooth: Vec<Vec<f32>> = (0..100).map(|i| at(0.01 * i as f32)).collect();
    let shaky: Vec<Vec<f32>> = (0..100).map(|i| at(0.01 * (i % 2) as f32)).collect();
    let (s, k) = (run(&smooth), run(&shaky));
    assert_eq!((s.speed_ticks, s.accel_ticks), (99, 98));
    assert!((s.mean_speed() - 0.3).abs() < 1e-3 && (k.mean_speed() - 0.3).abs() < 1e-3);
    assert!(s.mean_accel() < 0.01, "{}", s.mean_accel());
    assert!((k.mean_accel() - 18.0).abs() < 0.01, "{}", k.mean_accel());
}

#[test]
fn window_labels_vote_and_first_run_finds_a_persisting_label() {
    const U: u16 = u16::MAX;
    // Windows of 4: majority, tie (the earlier label), unlabelled samples do not vote, an
    // all-unlabelled window, and the incomplete last window is dropped.
    let l = [1, 1, 2, 1, 2, 3, 3, 2, U, U, 4, U, U, U, U, U, 5, 5];
    assert_eq!(window_labels(&l, 4), vec![1, 2, 4, U]);
    assert!(window_labels(&l[..3], 4).is_empty());
    // The first run of at least 3 labels 7 at or after index 2.
    let l = [7, 7, 7, 1, 7, 7, 1, 7, 7, 7, 7];
    assert_eq!(first_run(&l, 7, 3, 0), Some(0));
    assert_eq!(first_run(&l, 7, 3, 1), Some(7));
    assert_eq!(first_run(&l, 7, 5, 0), None);
    assert_eq!(first_run(&l, 7, 4, 0), Some(7));
    assert_eq!(first_run(&l, 9, 1, 0), None);
    assert_eq!(first_run(&[], 7, 1, 0), None);
    assert_eq!(first_run(&l, 7, 1, 20), None);
}

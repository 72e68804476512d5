//! Normalisation statistics of the features.

use super::Clip;

/// Per-channel mean and std over training frames; std floored at 1e-3 (and at 1e-2 of the
/// largest position std for position channels, so near-constant channels do not dominate).
pub fn stats(clips: &[Clip], fd: usize) -> (Vec<f32>, Vec<f32>) {
    let mut sum = vec![0f64; fd];
    let mut sq = vec![0f64; fd];
    let mut n = 0f64;
    for c in clips.iter().filter(|c| !c.held_out) {
        for row in c.features.chunks_exact(fd) {
            for (i, &v) in row.iter().enumerate() {
                sum[i] += v as f64;
                sq[i] += (v as f64) * (v as f64);
            }
            n += 1.0;
        }
    }
    let n = n.max(1.0);
    let mean: Vec<f32> = sum.iter().map(|s| (s / n) as f32).collect();
    let mut std: Vec<f32> = sq
        .iter()
        .zip(&sum)
        .map(|(q, s)| ((q / n - (s / n).powi(2)).max(0.0)).sqrt() as f32)
        .collect();
    let pos = fd - 4;
    let max_pos = std[..pos].iter().cloned().fold(0.0, f32::max);
    for (i, s) in std.iter_mut().enumerate() {
        let floor = if i < pos {
            (max_pos * 0.01).max(1e-3)
        } else {
            1e-3
        };
        *s = s.max(floor);
    }
    (mean, std)
}

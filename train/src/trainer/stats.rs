//! Per-dimension statistics of the latent frames that scale the trainer's losses: the std of
//! z and m (latent MSE and the dynamics likelihoods) and of z's frame-to-frame change (the
//! latent velocity term, `docs/training.md`).

/// Per-dimension mean and std (floored at 1e-3) of row-major data.
pub fn moments(v: &[f32], d: usize) -> (Vec<f32>, Vec<f32>) {
    let n = (v.len() / d).max(1) as f64;
    let mut s = vec![0f64; d];
    let mut q = vec![0f64; d];
    for row in v.chunks_exact(d) {
        for i in 0..d {
            s[i] += row[i] as f64;
            q[i] += (row[i] as f64).powi(2);
        }
    }
    let mean: Vec<f32> = s.iter().map(|x| (x / n) as f32).collect();
    (mean, std_of_sums(&s, &q, n, 1e-3))
}

/// Per-dimension std from sums `s` and sums of squares `q` over `n` samples, floored at `floor`.
fn std_of_sums(s: &[f64], q: &[f64], n: f64, floor: f32) -> Vec<f32> {
    q.iter()
        .zip(s)
        .map(|(q, s)| ((q / n - (s / n).powi(2)).max(0.0).sqrt() as f32).max(floor))
        .collect()
}

/// Per-dimension std of `z_t - z_{t-1}` within the training clips (`clips` as in
/// [`Prepared::clips`](super::Prepared::clips)), floored at 1e-4.
pub fn delta_std(z_all: &[f32], d: usize, clips: &[(usize, usize, usize)]) -> Vec<f32> {
    let mut s = vec![0.0f64; d];
    let mut q = vec![0.0f64; d];
    let mut n = 0.0f64;
    for &(start, len, _) in clips {
        for t in start + 1..start + len {
            for i in 0..d {
                let v = (z_all[t * d + i] - z_all[(t - 1) * d + i]) as f64;
                s[i] += v;
                q[i] += v * v;
            }
            n += 1.0;
        }
    }
    std_of_sums(&s, &q, n.max(1.0), 1e-4)
}

#[cfg(test)]
mod tests {
    use super::delta_std;

    #[test]
    fn delta_std_stays_within_clips() {
        // Two clips of a 1-d latent: 0,1,2 (steps of 1) and 10,10,10 (no steps). The jump from
        // 2 to 10 across the clip boundary must not count.
        let z = [0.0, 1.0, 2.0, 10.0, 10.0, 10.0];
        let clips = [(0, 3, 0), (3, 3, 0)];
        // Differences 1, 1, 0, 0: mean 0.5, std 0.5.
        let s = delta_std(&z, 1, &clips);
        assert!((s[0] - 0.5).abs() < 1e-6, "{s:?}");
        // A constant latent has its std floored instead of 0 (it divides a loss weight).
        assert_eq!(delta_std(&[3.0; 4], 1, &[(0, 4, 0)]), vec![1e-4]);
    }
}

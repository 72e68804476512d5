//! Fréchet distance and its linear algebra: self-distance, the diagonal closed form, rotation
//! invariance, PSD square roots.

use dfn_train::eval::linalg::{Gaussian, frechet_distance, matmul, sqrtm_psd, sym_eig};

fn diag(v: &[f64]) -> Vec<f64> {
    let n = v.len();
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        m[i * n + i] = v[i];
    }
    m
}

fn gaussian(mean: Vec<f64>, cov: Vec<f64>) -> Gaussian {
    Gaussian {
        dim: mean.len(),
        mean,
        cov,
        count: 100,
    }
}

/// A fixed, well-conditioned, non-diagonal SPD matrix `A A^T + n I`.
fn spd(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 33) as f64 / (1u64 << 31) as f64) - 0.5
    };
    let a: Vec<f64> = (0..n * n).map(|_| next()).collect();
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            m[i * n + j] = (0..n).map(|k| a[i * n + k] * a[j * n + k]).sum::<f64>();
        }
        m[i * n + i] += 0.1 * n as f64;
    }
    m
}

#[test]
fn distance_of_a_gaussian_to_itself_is_zero() {
    for n in [1, 3, 12, 32] {
        let g = gaussian(
            (0..n).map(|i| i as f64 * 0.3 - 1.0).collect(),
            spd(n, n as u64),
        );
        let d = frechet_distance(&g, &g);
        let scale: f64 = (0..n).map(|i| g.cov[i * n + i]).sum();
        assert!(d.abs() < 1e-9 * scale.max(1.0), "n {n}: FD(g, g) = {d}");
    }
}

#[test]
fn diagonal_covariances_match_the_closed_form() {
    let (a, b) = ([1.0, 4.0, 0.25, 9.0], [2.0, 1.0, 0.25, 0.5]);
    let (ma, mb) = (vec![0.0, 1.0, -2.0, 0.5], vec![1.0, 1.0, 0.0, 0.0]);
    let expect: f64 = ma
        .iter()
        .zip(&mb)
        .map(|(x, y): (&f64, &f64)| (x - y).powi(2))
        .sum::<f64>()
        + a.iter()
            .zip(&b)
            .map(|(x, y): (&f64, &f64)| (x.sqrt() - y.sqrt()).powi(2))
            .sum::<f64>();
    let d = frechet_distance(&gaussian(ma, diag(&a)), &gaussian(mb, diag(&b)));
    assert!((d - expect).abs() < 1e-10, "{d} vs {expect}");
    // Symmetric in its arguments.
    let d2 = frechet_distance(
        &gaussian(vec![1.0, 1.0, 0.0, 0.0], diag(&b)),
        &gaussian(vec![0.0, 1.0, -2.0, 0.5], diag(&a)),
    );
    assert!((d2 - expect).abs() < 1e-10);
}

#[test]
fn a_point_mass_gives_mean_distance_plus_trace() {
    let n = 5;
    let c = spd(n, 7);
    let tr: f64 = (0..n).map(|i| c[i * n + i]).sum();
    let g = gaussian(vec![0.5; n], c);
    let p = Gaussian::point(vec![0.0; n]);
    let d = frechet_distance(&p, &g);
    assert!((d - (tr + 0.25 * n as f64)).abs() < 1e-9, "{d}");
}

#[test]
fn distance_is_invariant_under_a_common_rotation() {
    // Rotate two diagonal Gaussians by the same orthogonal matrix (eigenvectors of an SPD
    // matrix): the distance must not change.
    let n = 6;
    let q = sym_eig(&spd(n, 3), n).vectors;
    let qt: Vec<f64> = (0..n * n).map(|i| q[(i % n) * n + i / n]).collect();
    let rot = |c: &[f64]| matmul(&matmul(&qt, c, n), &q, n);
    let (a, b) = (
        diag(&[1.0, 2.0, 3.0, 0.5, 0.1, 4.0]),
        diag(&[2.0, 2.0, 1.0, 0.4, 0.3, 1.0]),
    );
    let d0 = frechet_distance(
        &gaussian(vec![0.0; n], a.clone()),
        &gaussian(vec![0.0; n], b.clone()),
    );
    let d1 = frechet_distance(
        &gaussian(vec![0.0; n], rot(&a)),
        &gaussian(vec![0.0; n], rot(&b)),
    );
    assert!((d0 - d1).abs() < 1e-9, "{d0} vs {d1}");
}

#[test]
fn psd_square_root_squares_back() {
    let n = 10;
    let a = spd(n, 11);
    let r = sqrtm_psd(&a, n);
    let back = matmul(&r, &r, n);
    for (x, y) in a.iter().zip(&back) {
        assert!((x - y).abs() < 1e-9, "{x} vs {y}");
    }
}

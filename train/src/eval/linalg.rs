//! Small dense linear algebra in f64 for the evaluation: symmetric eigendecomposition (cyclic
//! Jacobi), PSD matrix square roots, Gaussian fits, PCA and the Fréchet distance between
//! Gaussians. Matrices are row-major `n x n` slices.

/// Eigen-decomposition of a symmetric matrix: `A = V diag(values) V^T`.
#[derive(Clone, Debug)]
pub struct SymEig {
    /// Size n.
    pub n: usize,
    /// Eigenvalues, sorted descending.
    pub values: Vec<f64>,
    /// Eigenvectors as rows: `vectors[k * n .. (k + 1) * n]` is the unit eigenvector of
    /// `values[k]`.
    pub vectors: Vec<f64>,
}

/// Symmetric eigendecomposition by cyclic Jacobi rotations (the matrix is symmetrised first).
/// Converges to machine precision for the sizes used here (n <= a few hundred).
pub fn sym_eig(a: &[f64], n: usize) -> SymEig {
    assert_eq!(a.len(), n * n, "sym_eig: matrix is not n x n");
    let mut m: Vec<f64> = (0..n * n)
        .map(|i| {
            let (r, c) = (i / n, i % n);
            0.5 * (a[r * n + c] + a[c * n + r])
        })
        .collect();
    // v: columns are eigenvectors.
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let total: f64 = m.iter().map(|x| x * x).sum::<f64>().max(f64::MIN_POSITIVE);
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|p| (0..n).filter(move |&q| q != p).map(move |q| (p, q)))
            .map(|(p, q)| m[p * n + q] * m[p * n + q])
            .sum();
        if off <= 1e-30 * total {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = m[p * n + q];
                if apq.abs() <= 1e-300 {
                    continue;
                }
                let (app, aqq) = (m[p * n + p], m[q * n + q]);
                let theta = (aqq - app) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                // Rotate rows/columns p and q of m.
                for k in 0..n {
                    let (mkp, mkq) = (m[k * n + p], m[k * n + q]);
                    m[k * n + p] = c * mkp - s * mkq;
                    m[k * n + q] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let (mpk, mqk) = (m[p * n + k], m[q * n + k]);
                    m[p * n + k] = c * mpk - s * mqk;
                    m[q * n + k] = s * mpk + c * mqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| m[b * n + b].total_cmp(&m[a * n + a]));
    let values = order.iter().map(|&k| m[k * n + k]).collect();
    let mut vectors = vec![0.0; n * n];
    for (r, &k) in order.iter().enumerate() {
        for i in 0..n {
            vectors[r * n + i] = v[i * n + k];
        }
    }
    SymEig { n, values, vectors }
}

/// `A = V f(values) V^T` for a function of the eigenvalues.
fn recompose(e: &SymEig, f: impl Fn(f64) -> f64) -> Vec<f64> {
    let n = e.n;
    let mut out = vec![0.0; n * n];
    for k in 0..n {
        let w = f(e.values[k]);
        if w == 0.0 {
            continue;
        }
        let vk = &e.vectors[k * n..(k + 1) * n];
        for i in 0..n {
            let a = w * vk[i];
            for j in 0..n {
                out[i * n + j] += a * vk[j];
            }
        }
    }
    out
}

/// The PSD square root of a symmetric matrix (negative eigenvalues, numerical noise of a PSD
/// matrix, are clamped to 0).
pub fn sqrtm_psd(a: &[f64], n: usize) -> Vec<f64> {
    recompose(&sym_eig(a, n), |l| l.max(0.0).sqrt())
}

/// `A B` for `n x n` matrices.
pub fn matmul(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for k in 0..n {
            let aik = a[i * n + k];
            if aik == 0.0 {
                continue;
            }
            for j in 0..n {
                out[i * n + j] += aik * b[k * n + j];
            }
        }
    }
    out
}

/// Trace of an `n x n` matrix.
pub fn trace(a: &[f64], n: usize) -> f64 {
    (0..n).map(|i| a[i * n + i]).sum()
}

/// A Gaussian fit: mean and full covariance (population, divided by the count).
#[derive(Clone, Debug, PartialEq)]
pub struct Gaussian {
    /// Dimension.
    pub dim: usize,
    /// Mean.
    pub mean: Vec<f64>,
    /// Covariance, row-major `dim x dim`.
    pub cov: Vec<f64>,
    /// Number of samples fitted.
    pub count: usize,
}

/// Streaming accumulator of a [`Gaussian`] fit (sums in f64, shifted by the first sample for
/// numerical stability).
#[derive(Clone, Debug)]
pub struct GaussAcc {
    dim: usize,
    shift: Option<Vec<f64>>,
    sum: Vec<f64>,
    outer: Vec<f64>,
    count: usize,
}

impl GaussAcc {
    /// An empty accumulator of dimension `dim`.
    pub fn new(dim: usize) -> GaussAcc {
        GaussAcc {
            dim,
            shift: None,
            sum: vec![0.0; dim],
            outer: vec![0.0; dim * dim],
            count: 0,
        }
    }

    /// Add one sample (`dim` values). Samples with a non-finite value are skipped.
    pub fn push(&mut self, x: &[f64]) {
        if x.len() != self.dim || x.iter().any(|v| !v.is_finite()) {
            return;
        }
        let shift = self.shift.get_or_insert_with(|| x.to_vec());
        let d = self.dim;
        let y: Vec<f64> = x.iter().zip(shift.iter()).map(|(a, b)| a - b).collect();
        for i in 0..d {
            self.sum[i] += y[i];
            let yi = y[i];
            let row = &mut self.outer[i * d..(i + 1) * d];
            for (o, yj) in row.iter_mut().zip(&y) {
                *o += yi * yj;
            }
        }
        self.count += 1;
    }

    /// Merge another accumulator of the same dimension.
    pub fn merge(&mut self, other: &GaussAcc) {
        if other.count == 0 {
            return;
        }
        if self.count == 0 {
            *self = other.clone();
            return;
        }
        // Re-express other's sums around self's shift: y' = y + (s_o - s_s).
        let d = self.dim;
        let (ss, so) = (self.shift.clone().unwrap(), other.shift.clone().unwrap());
        let delta: Vec<f64> = so.iter().zip(&ss).map(|(a, b)| a - b).collect();
        let n = other.count as f64;
        for i in 0..d {
            for j in 0..d {
                self.outer[i * d + j] += other.outer[i * d + j]
                    + other.sum[i] * delta[j]
                    + delta[i] * other.sum[j]
                    + n * delta[i] * delta[j];
            }
        }
        for ((s, o), dl) in self.sum.iter_mut().zip(&other.sum).zip(&delta) {
            *s += o + n * dl;
        }
        self.count += other.count;
    }

    /// Samples so far.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The fit (zero mean and covariance when empty).
    pub fn finish(&self) -> Gaussian {
        let d = self.dim;
        let n = self.count.max(1) as f64;
        let shift = self.shift.clone().unwrap_or_else(|| vec![0.0; d]);
        let mu_y: Vec<f64> = self.sum.iter().map(|s| s / n).collect();
        let mut cov = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..d {
                cov[i * d + j] = self.outer[i * d + j] / n - mu_y[i] * mu_y[j];
            }
        }
        Gaussian {
            dim: d,
            mean: mu_y.iter().zip(&shift).map(|(a, b)| a + b).collect(),
            cov,
            count: self.count,
        }
    }
}

impl Gaussian {
    /// Fit to rows of `dim` values.
    pub fn fit<'a>(dim: usize, rows: impl IntoIterator<Item = &'a [f64]>) -> Gaussian {
        let mut acc = GaussAcc::new(dim);
        for r in rows {
            acc.push(r);
        }
        acc.finish()
    }

    /// A degenerate Gaussian: a point mass at `mean` (zero covariance).
    pub fn point(mean: Vec<f64>) -> Gaussian {
        let d = mean.len();
        Gaussian {
            dim: d,
            mean,
            cov: vec![0.0; d * d],
            count: 1,
        }
    }
}

/// The Fréchet (2-Wasserstein) distance between two Gaussians, *squared* as in FID:
/// `|mu1 - mu2|^2 + tr(S1 + S2 - 2 (S1^1/2 S2 S1^1/2)^1/2)`, clamped at 0.
pub fn frechet_distance(a: &Gaussian, b: &Gaussian) -> f64 {
    assert_eq!(a.dim, b.dim, "frechet_distance: dimensions differ");
    let n = a.dim;
    let dm: f64 = a
        .mean
        .iter()
        .zip(&b.mean)
        .map(|(x, y)| (x - y) * (x - y))
        .sum();
    let r1 = sqrtm_psd(&a.cov, n);
    let inner = matmul(&matmul(&r1, &b.cov, n), &r1, n);
    let cross: f64 = sym_eig(&inner, n)
        .values
        .iter()
        .map(|l| l.max(0.0).sqrt())
        .sum();
    (dm + trace(&a.cov, n) + trace(&b.cov, n) - 2.0 * cross).max(0.0)
}

/// A principal component basis.
#[derive(Clone, Debug)]
pub struct Pca {
    /// Input dimension.
    pub dim: usize,
    /// Mean subtracted before projecting.
    pub mean: Vec<f64>,
    /// Components as rows, `k x dim`, by decreasing variance.
    pub components: Vec<f64>,
    /// Variance along each kept component.
    pub variances: Vec<f64>,
    /// Fraction of the total variance the kept components explain.
    pub explained: f64,
}

impl Pca {
    /// The top `k` components of a Gaussian fit.
    pub fn from_gaussian(g: &Gaussian, k: usize) -> Pca {
        let e = sym_eig(&g.cov, g.dim);
        let k = k.min(g.dim);
        let total: f64 = e.values.iter().map(|v| v.max(0.0)).sum();
        let kept: f64 = e.values[..k].iter().map(|v| v.max(0.0)).sum();
        Pca {
            dim: g.dim,
            mean: g.mean.clone(),
            components: e.vectors[..k * g.dim].to_vec(),
            variances: e.values[..k].to_vec(),
            explained: if total > 0.0 { kept / total } else { 1.0 },
        }
    }

    /// Number of kept components.
    pub fn k(&self) -> usize {
        self.variances.len()
    }

    /// Project `x` (dim values) into `out` (k values).
    pub fn project(&self, x: &[f64], out: &mut [f64]) {
        for (c, o) in out.iter_mut().enumerate().take(self.k()) {
            let row = &self.components[c * self.dim..(c + 1) * self.dim];
            *o = row
                .iter()
                .zip(x)
                .zip(&self.mean)
                .map(|((r, v), m)| r * (v - m))
                .sum();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_reconstructs() {
        let a = [4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 1.0];
        let e = sym_eig(&a, 3);
        let back = recompose(&e, |l| l);
        for (x, y) in a.iter().zip(&back) {
            assert!((x - y).abs() < 1e-12);
        }
        assert!(e.values[0] >= e.values[1] && e.values[1] >= e.values[2]);
        let r = sqrtm_psd(&a, 3);
        let sq = matmul(&r, &r, 3);
        for (x, y) in a.iter().zip(&sq) {
            assert!((x - y).abs() < 1e-10);
        }
    }

    #[test]
    fn streaming_merge_matches_batch() {
        let rows: Vec<Vec<f64>> = (0..50)
            .map(|i| vec![i as f64 * 0.1 + 100.0, ((i * 7) % 11) as f64])
            .collect();
        let all = Gaussian::fit(2, rows.iter().map(|r| r.as_slice()));
        let mut a = GaussAcc::new(2);
        let mut b = GaussAcc::new(2);
        for (i, r) in rows.iter().enumerate() {
            if i < 20 { a.push(r) } else { b.push(r) }
        }
        a.merge(&b);
        let m = a.finish();
        for (x, y) in all.mean.iter().zip(&m.mean) {
            assert!((x - y).abs() < 1e-9);
        }
        for (x, y) in all.cov.iter().zip(&m.cov) {
            assert!((x - y).abs() < 1e-9);
        }
    }
}

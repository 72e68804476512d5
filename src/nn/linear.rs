//! Dense layers `y = W x + b` over a shared parameter slice.

use super::dot::dot;

/// A dense layer y = W x + b, W row-major `[output][input]` (PyTorch layout), stored in a shared
/// parameter slice.
///
/// The layer owns no numbers: `weight` and `bias` are offsets (in floats) into the model's
/// parameter slice, which every method takes as `params`. `W[o][i]` is
/// `params[weight + o * input + i]` and `b[o]` is `params[bias + o]`; offsets need no alignment.
///
/// Preconditions of every method (validated once by the model loader, see [`Linear::fits_in`];
/// re-checked only with `debug_assert!`): the layer fits in `params`, and the buffers have the
/// documented lengths. Under them no method panics or allocates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Linear {
    /// Number of input features.
    pub input: usize,
    /// Number of output features.
    pub output: usize,
    /// Offset of W (output*input floats, row-major `[output][input]`).
    pub weight: usize,
    /// Offset of b (output floats).
    pub bias: usize,
}

impl Linear {
    /// Whether the layer's weight and bias ranges lie inside a parameter slice of `params_len`
    /// floats (no arithmetic overflow either). The loader should check this once per layer.
    pub fn fits_in(&self, params_len: usize) -> bool {
        let w_end = self
            .output
            .checked_mul(self.input)
            .and_then(|n| n.checked_add(self.weight));
        let b_end = self.bias.checked_add(self.output);
        matches!((w_end, b_end), (Some(w), Some(b)) if w <= params_len && b <= params_len)
    }

    /// The weight matrix `W` as a row-major slice of `output * input` floats.
    ///
    /// Precondition: `self.fits_in(params.len())`.
    #[inline]
    pub fn weights<'p>(&self, params: &'p [f32]) -> &'p [f32] {
        debug_assert!(self.fits_in(params.len()), "Linear out of parameter range");
        &params[self.weight..][..self.output * self.input]
    }

    /// The bias vector `b` (`output` floats).
    ///
    /// Precondition: `self.fits_in(params.len())`.
    #[inline]
    pub fn biases<'p>(&self, params: &'p [f32]) -> &'p [f32] {
        debug_assert!(self.fits_in(params.len()), "Linear out of parameter range");
        &params[self.bias..][..self.output]
    }

    /// `y = W x + b` for one input vector: one [`dot`] per output row.
    ///
    /// Preconditions: `x.len() == input`, `y.len() == output`, `self.fits_in(params.len())`.
    /// Deterministic; `y[o]` is bit-identical to the corresponding row of
    /// [`forward_batch`](Self::forward_batch).
    pub fn forward(&self, params: &[f32], x: &[f32], y: &mut [f32]) {
        debug_assert_eq!(x.len(), self.input, "Linear::forward: x length");
        debug_assert_eq!(y.len(), self.output, "Linear::forward: y length");
        let w = self.weights(params);
        let b = self.biases(params);
        let n = self.input;
        let x = &x[..n];
        for (o, (yo, &bo)) in y.iter_mut().zip(b).enumerate() {
            *yo = dot(&w[o * n..][..n], x) + bo;
        }
    }

    /// `y[r] = W x[r] + b` for `batch` input rows.
    ///
    /// `x` is `batch * input` floats and `y` is `batch * output` floats, both row-major
    /// (`x[r * input + i]`, `y[r * output + o]`). Preconditions: those lengths, and
    /// `self.fits_in(params.len())`.
    ///
    /// Genuinely batched: the loop runs over output rows outermost and over batch rows inside
    /// it, so each weight row is fetched from memory once per call and then re-read from L1 for
    /// every batch row. At batch 8 that measured 1.2x faster than one `forward` per row for a
    /// 256x256 layer and 1.9x for a 1024x1024 one (weights beyond L2). Each row uses the same
    /// [`dot`] as [`forward`](Self::forward), so row `r` of the result is bit-identical to
    /// `forward(x[r])` — independent of `batch` and of the row's position in the batch. (A kernel
    /// sharing each weight load between two batch rows was tried: at most 10 % faster, slower
    /// for short rows, and its vectorisation was fragile.)
    pub fn forward_batch(&self, params: &[f32], x: &[f32], y: &mut [f32], batch: usize) {
        debug_assert_eq!(
            x.len(),
            batch * self.input,
            "Linear::forward_batch: x length"
        );
        debug_assert_eq!(
            y.len(),
            batch * self.output,
            "Linear::forward_batch: y length"
        );
        if batch == 1 {
            return self.forward(params, x, y);
        }
        let w = self.weights(params);
        let b = self.biases(params);
        let (n, m) = (self.input, self.output);
        let x = &x[..batch * n];
        let y = &mut y[..batch * m];
        for (o, &bo) in b.iter().enumerate() {
            let row = &w[o * n..][..n];
            for r in 0..batch {
                y[r * m + o] = dot(row, &x[r * n..][..n]) + bo;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::reference::{Rng, assert_close, linear_f64, random_linear};

    #[test]
    fn forward_matches_f64_reference_random_shapes() {
        let mut rng = Rng::new(10);
        for case in 0..200 {
            let input = rng.range(1, 300);
            let output = rng.range(1, 130);
            let mut params = Vec::new();
            let layer = random_linear(&mut rng, &mut params, input, output);
            let x = rng.vec(input);
            let mut y = vec![f32::NAN; output];
            layer.forward(&params, &x, &mut y);
            let want = linear_f64(&layer, &params, &x);
            assert_close(&y, &want, &format!("case {case} ({output}x{input})"));
        }
    }

    #[test]
    fn forward_batch_matches_reference_and_is_bitwise_forward() {
        let mut rng = Rng::new(11);
        for case in 0..120 {
            let input = rng.range(1, 300);
            let output = rng.range(1, 130);
            let batch = rng.range(1, 9);
            let mut params = Vec::new();
            let layer = random_linear(&mut rng, &mut params, input, output);
            let x = rng.vec(batch * input);
            let mut y = vec![f32::NAN; batch * output];
            layer.forward_batch(&params, &x, &mut y, batch);
            let mut single = vec![f32::NAN; output];
            for r in 0..batch {
                let xr = &x[r * input..][..input];
                let yr = &y[r * output..][..output];
                assert_close(
                    yr,
                    &linear_f64(&layer, &params, xr),
                    &format!("case {case} row {r}"),
                );
                layer.forward(&params, xr, &mut single);
                let same = yr
                    .iter()
                    .zip(&single)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "case {case} row {r}: batched differs from single");
            }
        }
    }

    #[test]
    fn forward_is_deterministic_across_calls() {
        let mut rng = Rng::new(12);
        let mut params = Vec::new();
        let layer = random_linear(&mut rng, &mut params, 177, 65);
        let x = rng.vec(3 * 177);
        let mut a = vec![0.0; 3 * 65];
        let mut b = vec![0.0; 3 * 65];
        layer.forward_batch(&params, &x, &mut a, 3);
        layer.forward_batch(&params, &x, &mut b, 3);
        assert!(a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()));
    }

    #[test]
    fn zero_batch_and_zero_input_are_harmless() {
        let params = [1.0f32, 2.0, 3.0];
        let layer = Linear {
            input: 0,
            output: 2,
            weight: 0,
            bias: 1,
        };
        let mut y = [0.0f32; 2];
        layer.forward(&params, &[], &mut y);
        assert_eq!(y, [2.0, 3.0]);
        let mut yb = [0.0f32; 4];
        layer.forward_batch(&params, &[], &mut yb, 2);
        assert_eq!(yb, [2.0, 3.0, 2.0, 3.0]);
        layer.forward_batch(&params, &[], &mut [], 0);
    }

    #[test]
    fn fits_in_checks_ranges_and_overflow() {
        let l = Linear {
            input: 3,
            output: 2,
            weight: 0,
            bias: 6,
        };
        assert!(l.fits_in(8));
        assert!(!l.fits_in(7));
        assert!(
            !Linear {
                bias: usize::MAX,
                ..l
            }
            .fits_in(8)
        );
        assert!(
            !Linear {
                input: usize::MAX,
                ..l
            }
            .fits_in(usize::MAX)
        );
    }
}

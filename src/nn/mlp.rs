//! Multi-layer perceptrons: `Linear -> LeakyReLU -> ... -> Linear`.

use super::activation::leaky_relu;
use super::linear::Linear;

/// MLP: Linear -> LeakyReLU -> ... -> Linear (no activation after the last layer).
///
/// The layer list is built once at model load; the forward passes allocate nothing and
/// ping-pong hidden activations between the two halves of a caller-provided scratch buffer.
///
/// Preconditions of the forward passes (validated once by the loader, see [`Mlp::fits_in`];
/// re-checked only with `debug_assert!`): at least one layer, consecutive layers chain
/// (`layers[i].output == layers[i + 1].input`), every layer fits in `params`, and the buffers
/// have the documented lengths. With no layers the forward passes do nothing.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    /// The layers, input first.
    pub layers: Vec<Linear>,
    /// Negative slope of the LeakyReLU after every layer but the last (usually
    /// [`LEAKY_SLOPE`](super::LEAKY_SLOPE)).
    pub slope: f32,
}

impl Mlp {
    /// Input width (that of the first layer; 0 without layers).
    pub fn input(&self) -> usize {
        self.layers.first().map_or(0, |l| l.input)
    }

    /// Output width (that of the last layer; 0 without layers).
    pub fn output(&self) -> usize {
        self.layers.last().map_or(0, |l| l.output)
    }

    /// The widest hidden layer (scratch needs 2 * max_hidden floats per batch row for
    /// ping-pong). 0 for a single-layer MLP, which needs no scratch.
    pub fn max_hidden(&self) -> usize {
        let hidden = self.layers.len().saturating_sub(1);
        self.layers[..hidden]
            .iter()
            .map(|l| l.output)
            .max()
            .unwrap_or(0)
    }

    /// Scratch floats needed by [`forward_batch`](Self::forward_batch) for `batch` rows:
    /// `2 * max_hidden() * batch` (use `batch = 1` for [`forward`](Self::forward)).
    pub fn scratch_len(&self, batch: usize) -> usize {
        2 * self.max_hidden() * batch
    }

    /// Whether the MLP is well formed for a parameter slice of `params_len` floats: at least one
    /// layer, consecutive widths chain, and every layer [fits](Linear::fits_in).
    pub fn fits_in(&self, params_len: usize) -> bool {
        !self.layers.is_empty()
            && self.layers.iter().all(|l| l.fits_in(params_len))
            && self.layers.windows(2).all(|p| p[0].output == p[1].input)
    }

    /// Runs the MLP on one input vector.
    ///
    /// Preconditions: `x.len() == input()`, `y.len() == output()`,
    /// `scratch.len() >= scratch_len(1)`, and the type-level ones. Bit-identical to the same row
    /// of [`forward_batch`](Self::forward_batch).
    pub fn forward(&self, params: &[f32], x: &[f32], y: &mut [f32], scratch: &mut [f32]) {
        self.run(params, x, y, 1, scratch, |l, p, x, y| l.forward(p, x, y));
    }

    /// Runs the MLP on `batch` row-major input rows.
    ///
    /// Preconditions: `x.len() == batch * input()`, `y.len() == batch * output()`,
    /// `scratch.len() >= scratch_len(batch)`, and the type-level ones. Every layer runs as one
    /// [`Linear::forward_batch`], so row `r` is bit-identical to `forward(x[r])`.
    pub fn forward_batch(
        &self,
        params: &[f32],
        x: &[f32],
        y: &mut [f32],
        batch: usize,
        scratch: &mut [f32],
    ) {
        self.run(params, x, y, batch, scratch, |l, p, x, y| {
            l.forward_batch(p, x, y, batch)
        });
    }

    /// The shared layer loop; `layer` evaluates one `Linear` on `batch` rows.
    #[inline(always)]
    fn run(
        &self,
        params: &[f32],
        x: &[f32],
        y: &mut [f32],
        batch: usize,
        scratch: &mut [f32],
        layer: impl Fn(&Linear, &[f32], &[f32], &mut [f32]),
    ) {
        debug_assert!(
            self.layers.iter().all(|l| l.fits_in(params.len()))
                && self.layers.windows(2).all(|p| p[0].output == p[1].input),
            "Mlp: layers do not chain or lie outside the parameters"
        );
        debug_assert_eq!(x.len(), batch * self.input(), "Mlp: x length");
        debug_assert_eq!(y.len(), batch * self.output(), "Mlp: y length");
        debug_assert!(
            scratch.len() >= self.scratch_len(batch),
            "Mlp: scratch too short"
        );
        let Some((last, hidden)) = self.layers.split_last() else {
            return;
        };
        // Hidden layer i reads x (i == 0) or the buffer layer i - 1 wrote, and writes `a` for
        // even i, `b` for odd i.
        let half = self.max_hidden() * batch;
        let (a, rest) = scratch.split_at_mut(half);
        let b = &mut rest[..half];
        for (i, l) in hidden.iter().enumerate() {
            let (src, dst): (&[f32], &mut [f32]) = match i {
                0 => (x, &mut *a),
                _ if i % 2 == 1 => (&*a, &mut *b),
                _ => (&*b, &mut *a),
            };
            let dst = &mut dst[..batch * l.output];
            layer(l, params, &src[..batch * l.input], dst);
            leaky_relu(dst, self.slope);
        }
        let src: &[f32] = match hidden.len() {
            0 => x,
            n if n % 2 == 1 => a,
            _ => b,
        };
        layer(last, params, &src[..batch * last.input], y);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::reference::{Rng, assert_close, mlp_f64, random_linear};
    use crate::nn::{LEAKY_SLOPE, Precision};

    fn random_mlp(rng: &mut Rng, params: &mut Vec<f32>, depth: usize) -> Mlp {
        let mut width = rng.range(1, 300);
        let layers = (0..depth)
            .map(|_| {
                let out = rng.range(1, 130);
                let l = random_linear(rng, params, width, out);
                width = out;
                l
            })
            .collect();
        Mlp {
            layers,
            slope: LEAKY_SLOPE,
        }
    }

    #[test]
    fn forward_and_batch_match_reference_for_2_to_4_layers() {
        let mut rng = Rng::new(20);
        for case in 0..90 {
            let depth = 2 + case % 3;
            let mut params = Vec::new();
            let mlp = random_mlp(&mut rng, &mut params, depth);
            assert!(mlp.fits_in(params.len()));
            let batch = rng.range(1, 9);
            let (ni, no) = (mlp.input(), mlp.output());
            let x = rng.vec(batch * ni);
            let mut y = vec![f32::NAN; batch * no];
            let mut scratch = vec![f32::NAN; mlp.scratch_len(batch)];
            mlp.forward_batch(&params, &x, &mut y, batch, &mut scratch);
            let mut single = vec![f32::NAN; no];
            let mut scratch1 = vec![f32::NAN; mlp.scratch_len(1)];
            for r in 0..batch {
                let xr = &x[r * ni..][..ni];
                let yr = &y[r * no..][..no];
                let what = format!("case {case} depth {depth} row {r}");
                assert_close(yr, &mlp_f64(&mlp, &params, xr), &what);
                mlp.forward(&params, xr, &mut single, &mut scratch1);
                assert_close(&single, &mlp_f64(&mlp, &params, xr), &what);
                let same = yr
                    .iter()
                    .zip(&single)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "{what}: batched differs from single");
            }
        }
    }

    #[test]
    fn single_layer_has_no_activation_and_no_scratch() {
        let mut rng = Rng::new(21);
        let mut params = Vec::new();
        let mlp = random_mlp(&mut rng, &mut params, 1);
        assert_eq!((mlp.max_hidden(), mlp.scratch_len(4)), (0, 0));
        let x = rng.vec(mlp.input() * 2);
        let mut y = vec![0.0; mlp.output() * 2];
        mlp.forward_batch(&params, &x, &mut y, 2, &mut []);
        let mut want = vec![0.0; mlp.output() * 2];
        mlp.layers[0].forward_batch(&params, &x, &mut want, 2);
        assert_eq!(y, want);
    }

    #[test]
    fn shape_queries() {
        let l = |input, output| Linear {
            input,
            output,
            weight: 0,
            bias: 0,
            precision: Precision::F32,
        };
        let mlp = Mlp {
            layers: vec![l(7, 30), l(30, 90), l(90, 12), l(12, 5)],
            slope: 0.1,
        };
        assert_eq!((mlp.input(), mlp.output(), mlp.max_hidden()), (7, 5, 90));
        assert_eq!(mlp.scratch_len(3), 2 * 90 * 3);
        let empty = Mlp {
            layers: vec![],
            slope: 0.1,
        };
        assert_eq!(
            (empty.input(), empty.output(), empty.scratch_len(5)),
            (0, 0, 0)
        );
        assert!(!empty.fits_in(100));
        let broken = Mlp {
            layers: vec![l(7, 30), l(31, 5)],
            slope: 0.1,
        };
        assert!(!broken.fits_in(1 << 20));
        empty.forward(&[], &[], &mut [], &mut []);
    }
}

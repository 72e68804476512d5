//! GRU cell (PyTorch `nn.GRUCell` semantics).

use super::activation::{sigmoid, tanh};
use super::linear::{Linear, Precision};

/// GRU cell with PyTorch gate order (r, z, n) and formulas:
///
/// ```text
/// r = sigmoid(W_ir x + b_ir + W_hr h + b_hr)
/// z = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
/// n = tanh(W_in x + b_in + r * (W_hn h + b_hn))
/// h' = (1 - z) * n + z * h
/// ```
///
/// `weight_ih: [3*hidden][input]`, `weight_hh: [3*hidden][hidden]`,
/// `bias_ih, bias_hh: [3*hidden]`, rows ordered r, z, n — exactly PyTorch's `weight_ih`,
/// `weight_hh`, `bias_ih`, `bias_hh` tensors flattened row-major. All four fields are float
/// offsets into the shared parameter slice.
///
/// Preconditions of the forward passes (validated once by the loader, see
/// [`GruCell::fits_in`]; re-checked only with `debug_assert!`): the cell fits in `params` and
/// the buffers have the documented lengths. `h` and `h_out` are distinct buffers (the borrow
/// checker enforces it); to run several steps, ping-pong two state buffers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GruCell {
    /// Number of input features.
    pub input: usize,
    /// Number of hidden features.
    pub hidden: usize,
    /// Offset of `weight_ih`, `3 * hidden * input` floats, row-major `[3 * hidden][input]`.
    pub weight_ih: usize,
    /// Offset of `weight_hh`, `3 * hidden * hidden` floats, row-major `[3 * hidden][hidden]`.
    pub weight_hh: usize,
    /// Offset of `bias_ih`, `3 * hidden` floats.
    pub bias_ih: usize,
    /// Offset of `bias_hh`, `3 * hidden` floats.
    pub bias_hh: usize,
    /// How `weight_ih` is stored.
    pub precision_ih: Precision,
    /// How `weight_hh` is stored.
    pub precision_hh: Precision,
}

impl GruCell {
    /// The input projection `[r; z; n] = W_i* x + b_i*` as a [`Linear`] of `3 * hidden` outputs.
    pub fn input_linear(&self) -> Linear {
        Linear {
            input: self.input,
            output: 3 * self.hidden,
            weight: self.weight_ih,
            bias: self.bias_ih,
            precision: self.precision_ih,
        }
    }

    /// The recurrent projection `W_h* h + b_h*` as a [`Linear`] of `3 * hidden` outputs.
    pub fn hidden_linear(&self) -> Linear {
        Linear {
            input: self.hidden,
            output: 3 * self.hidden,
            weight: self.weight_hh,
            bias: self.bias_hh,
            precision: self.precision_hh,
        }
    }

    /// Whether all four parameter tensors lie inside a parameter slice of `params_len` floats.
    pub fn fits_in(&self, params_len: usize) -> bool {
        self.hidden.checked_mul(3).is_some()
            && self.input_linear().fits_in(params_len)
            && self.hidden_linear().fits_in(params_len)
    }

    /// Scratch floats needed for `batch` rows: `6 * hidden` per row (the input and recurrent
    /// gate pre-activations).
    pub fn scratch_len(&self, batch: usize) -> usize {
        6 * self.hidden * batch
    }

    /// One GRU step for one sequence: `h_out = GRU(x, h)`.
    ///
    /// Preconditions: `x.len() == input`, `h.len() == h_out.len() == hidden`,
    /// `scratch.len() >= scratch_len(1)`, `self.fits_in(params.len())`. Bit-identical to the same
    /// row of [`forward_batch`](Self::forward_batch).
    pub fn forward(
        &self,
        params: &[f32],
        x: &[f32],
        h: &[f32],
        h_out: &mut [f32],
        scratch: &mut [f32],
    ) {
        debug_assert_eq!(h.len(), self.hidden, "GruCell::forward: h length");
        debug_assert_eq!(h_out.len(), self.hidden, "GruCell::forward: h_out length");
        let n = self.hidden;
        h_out[..n].copy_from_slice(&h[..n]);
        self.forward_in_place(params, x, &mut h_out[..n], scratch);
    }

    /// [`forward`](Self::forward) with `h_out` in place of `h`: `h` becomes the new state.
    ///
    /// Preconditions: as `forward`'s.
    pub fn forward_in_place(&self, params: &[f32], x: &[f32], h: &mut [f32], scratch: &mut [f32]) {
        debug_assert_eq!(x.len(), self.input, "GruCell::forward_in_place: x length");
        debug_assert_eq!(h.len(), self.hidden, "GruCell::forward_in_place: h length");
        debug_assert!(
            scratch.len() >= self.scratch_len(1),
            "GruCell::forward_in_place: scratch"
        );
        let g = 3 * self.hidden;
        let (gi, rest) = scratch.split_at_mut(g);
        let gh = &mut rest[..g];
        self.input_linear().forward(params, x, gi);
        self.hidden_linear().forward(params, h, gh);
        gates_in_place(self.hidden, gi, gh, h);
    }

    /// One GRU step for `batch` independent sequences, rows row-major: `x` is `batch * input`
    /// floats, `h` and `h_out` are `batch * hidden`.
    ///
    /// Preconditions: those lengths, `scratch.len() >= scratch_len(batch)`,
    /// `self.fits_in(params.len())`. Both projections run as one batched [`Linear`] each; row `r`
    /// is bit-identical to `forward(x[r], h[r])`.
    pub fn forward_batch(
        &self,
        params: &[f32],
        x: &[f32],
        h: &[f32],
        h_out: &mut [f32],
        batch: usize,
        scratch: &mut [f32],
    ) {
        debug_assert_eq!(
            x.len(),
            batch * self.input,
            "GruCell::forward_batch: x length"
        );
        debug_assert_eq!(
            h.len(),
            batch * self.hidden,
            "GruCell::forward_batch: h length"
        );
        debug_assert_eq!(
            h_out.len(),
            batch * self.hidden,
            "GruCell::forward_batch: h_out"
        );
        debug_assert!(scratch.len() >= self.scratch_len(batch), "GruCell: scratch");
        let (hd, g) = (self.hidden, 3 * self.hidden);
        let (gi, rest) = scratch.split_at_mut(batch * g);
        let gh = &mut rest[..batch * g];
        self.input_linear().forward_batch(params, x, gi, batch);
        self.hidden_linear()
            .forward_batch(params, &h[..batch * hd], gh, batch);
        for r in 0..batch {
            let (gi, gh) = (&gi[r * g..][..g], &gh[r * g..][..g]);
            gates(hd, gi, gh, &h[r * hd..][..hd], &mut h_out[r * hd..][..hd]);
        }
    }
}

/// [`gates_in_place`] from the old state `h` into `h_out`.
#[inline]
fn gates(hidden: usize, gi: &[f32], gh: &[f32], h: &[f32], h_out: &mut [f32]) {
    h_out[..hidden].copy_from_slice(&h[..hidden]);
    gates_in_place(hidden, gi, gh, h_out);
}

/// The element-wise part of the cell, from the pre-activations `gi = W_i* x + b_i*` and
/// `gh = W_h* h + b_h*` (each `[r; z; n]`, `3 * hidden` floats): the new state is written over
/// the old state `h` (element `j` of `h` is read only to compute element `j`).
#[inline]
fn gates_in_place(hidden: usize, gi: &[f32], gh: &[f32], h: &mut [f32]) {
    // Equal-length re-slices let LLVM drop the bounds checks and vectorise the loop.
    let (ir, iz, in_) = (
        &gi[..hidden],
        &gi[hidden..][..hidden],
        &gi[2 * hidden..][..hidden],
    );
    let (hr, hz, hn) = (
        &gh[..hidden],
        &gh[hidden..][..hidden],
        &gh[2 * hidden..][..hidden],
    );
    let h = &mut h[..hidden];
    for j in 0..hidden {
        let r = sigmoid(ir[j] + hr[j]);
        let z = sigmoid(iz[j] + hz[j]);
        let n = tanh(in_[j] + r * hn[j]);
        h[j] = (1.0 - z) * n + z * h[j];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::reference::{Rng, assert_close, gru_f64, push_block};

    fn random_cell(rng: &mut Rng, params: &mut Vec<f32>, input: usize, hidden: usize) -> GruCell {
        let k = 1.0 / (hidden as f32).sqrt(); // PyTorch's init range.
        let weight_ih = push_block(rng, params, 3 * hidden * input, k);
        let weight_hh = push_block(rng, params, 3 * hidden * hidden, k);
        let bias_ih = push_block(rng, params, 3 * hidden, k);
        let bias_hh = push_block(rng, params, 3 * hidden, k);
        GruCell {
            input,
            hidden,
            weight_ih,
            weight_hh,
            bias_ih,
            bias_hh,
            precision_ih: Precision::F32,
            precision_hh: Precision::F32,
        }
    }

    #[test]
    fn single_steps_chained_match_reference() {
        let mut rng = Rng::new(30);
        for case in 0..40 {
            let (input, hidden) = (rng.range(1, 300), rng.range(1, 130));
            let mut params = Vec::new();
            let cell = random_cell(&mut rng, &mut params, input, hidden);
            assert!(cell.fits_in(params.len()));
            let mut scratch = vec![f32::NAN; cell.scratch_len(1)];
            let mut h = rng.vec(hidden);
            let mut h_next = vec![f32::NAN; hidden];
            let mut want: Vec<f64> = h.iter().map(|&v| v as f64).collect();
            for step in 0..6 {
                let x: Vec<f32> = rng.vec(input).iter().map(|v| 3.0 * v).collect();
                cell.forward(&params, &x, &h, &mut h_next, &mut scratch);
                want = gru_f64(&cell, &params, &x, &want);
                assert_close(
                    &h_next,
                    &want,
                    &format!("case {case} ({input}->{hidden}) step {step}"),
                );
                core::mem::swap(&mut h, &mut h_next);
            }
        }
    }

    #[test]
    fn in_place_steps_give_the_bits_of_forward() {
        let mut rng = Rng::new(31);
        for _ in 0..20 {
            let (input, hidden) = (rng.range(1, 200), rng.range(1, 130));
            let mut params = Vec::new();
            let cell = random_cell(&mut rng, &mut params, input, hidden);
            let mut scratch = vec![f32::NAN; cell.scratch_len(1)];
            let mut h = rng.vec(hidden);
            let mut h_next = vec![f32::NAN; hidden];
            let mut in_place = h.clone();
            for _ in 0..6 {
                let x: Vec<f32> = rng.vec(input).iter().map(|v| 3.0 * v).collect();
                cell.forward(&params, &x, &h, &mut h_next, &mut scratch);
                cell.forward_in_place(&params, &x, &mut in_place, &mut scratch);
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&in_place), bits(&h_next));
                core::mem::swap(&mut h, &mut h_next);
            }
        }
    }

    #[test]
    fn batched_steps_chained_match_reference_and_single_bitwise() {
        let mut rng = Rng::new(31);
        for case in 0..40 {
            let (input, hidden, batch) = (rng.range(1, 300), rng.range(1, 130), rng.range(1, 9));
            let mut params = Vec::new();
            let cell = random_cell(&mut rng, &mut params, input, hidden);
            let mut scratch = vec![f32::NAN; cell.scratch_len(batch)];
            let mut scratch1 = vec![f32::NAN; cell.scratch_len(1)];
            let mut h = rng.vec(batch * hidden);
            let mut h_next = vec![f32::NAN; batch * hidden];
            let mut single = vec![f32::NAN; hidden];
            let mut want: Vec<Vec<f64>> = h
                .chunks(hidden)
                .map(|r| r.iter().map(|&v| v as f64).collect())
                .collect();
            for step in 0..5 {
                let x = rng.vec(batch * input);
                cell.forward_batch(&params, &x, &h, &mut h_next, batch, &mut scratch);
                for r in 0..batch {
                    let (xr, hr) = (&x[r * input..][..input], &h[r * hidden..][..hidden]);
                    let got = &h_next[r * hidden..][..hidden];
                    want[r] = gru_f64(&cell, &params, xr, &want[r]);
                    let what = format!("case {case} batch {batch} row {r} step {step}");
                    assert_close(got, &want[r], &what);
                    cell.forward(&params, xr, hr, &mut single, &mut scratch1);
                    let same = got
                        .iter()
                        .zip(&single)
                        .all(|(a, b)| a.to_bits() == b.to_bits());
                    assert!(same, "{what}: batched differs from single");
                }
                core::mem::swap(&mut h, &mut h_next);
            }
        }
    }

    #[test]
    fn saturated_gates_stay_finite() {
        // Huge weights drive every gate into saturation: z = 1 keeps h, z = 0 gives n = ±1.
        let mut rng = Rng::new(32);
        let mut params = Vec::new();
        let cell = random_cell(&mut rng, &mut params, 5, 4);
        for p in &mut params {
            *p *= 1.0e4;
        }
        let mut scratch = vec![0.0; cell.scratch_len(1)];
        let mut h_out = [0.0f32; 4];
        cell.forward(
            &params,
            &[1.0, -1.0, 0.5, 2.0, -3.0],
            &[0.3, -0.2, 0.9, -0.9],
            &mut h_out,
            &mut scratch,
        );
        assert!(
            h_out.iter().all(|v| v.is_finite() && v.abs() <= 1.0),
            "{h_out:?}"
        );
    }

    #[test]
    fn shape_queries() {
        let cell = GruCell {
            input: 48,
            hidden: 128,
            weight_ih: 0,
            weight_hh: 0,
            bias_ih: 0,
            bias_hh: 0,
            precision_ih: Precision::F32,
            precision_hh: Precision::F32,
        };
        assert_eq!(cell.scratch_len(1), 6 * 128);
        assert_eq!(cell.scratch_len(3), 3 * 6 * 128);
        assert_eq!(cell.input_linear().output, 384);
        assert_eq!(cell.hidden_linear().input, 128);
        assert!(!cell.fits_in(100));
    }
}

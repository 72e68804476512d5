//! Dense layers `y = W x + b` over a shared parameter slice.

use super::dot::Weight;
use super::isa::{self, Isa};

/// How a layer's weight matrix is stored in the parameter slice.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Precision {
    /// One f32 a weight.
    #[default]
    F32,
    /// One bf16 a weight (the upper half of an f32), two a parameter word, the first in its
    /// low half (in memory order: the slice's words reinterpreted as `u16`). Widened exactly to
    /// f32 in the kernel, which then sums in [`dot`](super::dot)'s order: the result equals the
    /// f32 layer of the widened weights bit for bit. Half the bytes to stream per tick.
    Bf16,
    /// One i8 a weight with one f32 scale per output row: the `output` scales first, then the
    /// weights, four a parameter word (in memory order: the words after the scales
    /// reinterpreted as `i8`). Row `o` gives `y[o] = scale[o] * dot(q[o], x) + b[o]`, the dot
    /// in [`dot`](super::dot)'s order on the weights widened exactly to f32. A quarter of
    /// f32's bytes, plus the scales.
    I8,
}

impl Precision {
    /// Parameter words (f32 slots) that the weights of an `output x input` matrix take
    /// (`None` on overflow).
    pub fn words(self, output: usize, input: usize) -> Option<usize> {
        let n = output.checked_mul(input)?;
        match self {
            Precision::F32 => Some(n),
            Precision::Bf16 => Some(n.div_ceil(2)),
            Precision::I8 => output.checked_add(n.div_ceil(4)),
        }
    }
}

/// A dense layer y = W x + b, W row-major `[output][input]` (PyTorch layout), stored in a shared
/// parameter slice.
///
/// The layer owns no numbers: `weight` and `bias` are offsets (in floats) into the model's
/// parameter slice, which every method takes as `params`. With f32 weights `W[o][i]` is
/// `params[weight + o * input + i]`; with bf16 weights ([`Precision::Bf16`]) it is the bf16 at
/// index `o * input + i` of the words from `params[weight]` on; with int8 weights
/// ([`Precision::I8`]) the row scales are `params[weight..weight + output]` and `W[o][i]` is
/// their scale times the i8 at index `o * input + i` of the words after them. `b[o]` is
/// `params[bias + o]` (always f32); offsets need no alignment.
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
    /// How W is stored.
    pub precision: Precision,
}

impl Linear {
    /// Whether the layer's weight and bias ranges lie inside a parameter slice of `params_len`
    /// floats (no arithmetic overflow either). The loader should check this once per layer.
    pub fn fits_in(&self, params_len: usize) -> bool {
        let w_end = self
            .precision
            .words(self.output, self.input)
            .and_then(|n| self.weight.checked_add(n));
        let b_end = self.bias.checked_add(self.output);
        matches!((w_end, b_end), (Some(w), Some(b)) if w <= params_len && b <= params_len)
    }

    /// The weight matrix `W` as a row-major slice of `output * input` floats (for f32
    /// weights; bf16 weights: [`weights_bf16`](Self::weights_bf16), int8:
    /// [`weights_i8`](Self::weights_i8)).
    ///
    /// Precondition: `self.fits_in(params.len())`.
    #[inline]
    pub fn weights<'p>(&self, params: &'p [f32]) -> &'p [f32] {
        debug_assert!(self.fits_in(params.len()), "Linear out of parameter range");
        &params[self.weight..][..self.output * self.input]
    }

    /// The weight matrix `W` as a row-major slice of `output * input` bf16 bit patterns (for
    /// bf16 weights).
    ///
    /// Precondition: `self.fits_in(params.len())`.
    #[inline]
    pub fn weights_bf16<'p>(&self, params: &'p [f32]) -> &'p [u16] {
        debug_assert!(self.fits_in(params.len()), "Linear out of parameter range");
        let n = self.output * self.input;
        let words = &params[self.weight..][..n.div_ceil(2)];
        &bytemuck::cast_slice::<f32, u16>(words)[..n]
    }

    /// The row scales (`output` floats) and the weight matrix as a row-major slice of
    /// `output * input` i8 (for int8 weights).
    ///
    /// Precondition: `self.fits_in(params.len())`.
    #[inline]
    pub fn weights_i8<'p>(&self, params: &'p [f32]) -> (&'p [f32], &'p [i8]) {
        debug_assert!(self.fits_in(params.len()), "Linear out of parameter range");
        let n = self.output * self.input;
        let (scales, rest) = params[self.weight..].split_at(self.output);
        let q = &bytemuck::cast_slice::<f32, i8>(&rest[..n.div_ceil(4)])[..n];
        (scales, q)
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
        self.forward_on(isa::active(), params, x, y)
    }

    /// [`forward`](Self::forward) with the kernel compiled for `isa` (the baseline's when the
    /// CPU does not support it). Every instruction set gives the same bits (`nn::isa`).
    pub fn forward_on(&self, isa: Isa, params: &[f32], x: &[f32], y: &mut [f32]) {
        debug_assert_eq!(x.len(), self.input, "Linear::forward: x length");
        debug_assert_eq!(y.len(), self.output, "Linear::forward: y length");
        let b = self.biases(params);
        let x = &x[..self.input];
        match self.precision {
            Precision::F32 => kernels::rows_on(isa, self.weights(params), &[], b, x, y),
            Precision::Bf16 => kernels::rows_on(isa, self.weights_bf16(params), &[], b, x, y),
            Precision::I8 => {
                let (s, w) = self.weights_i8(params);
                kernels::rows_on(isa, w, s, b, x, y)
            }
        }
    }

    /// `y[r] = W x[r] + b` for `batch` input rows.
    ///
    /// `x` is `batch * input` floats and `y` is `batch * output` floats, both row-major
    /// (`x[r * input + i]`, `y[r * output + o]`). Preconditions: those lengths, and
    /// `self.fits_in(params.len())`.
    ///
    /// Genuinely batched: per block of 8 batch rows (their inputs stay in L1) the loop runs
    /// over output rows outermost and over the block's rows inside it, so each weight row is
    /// fetched from memory once per block and then re-read from L1 for every row. With AVX2,
    /// two weight rows meet two batch rows at a time in registers (`nn::tile`: each chunk of
    /// weights and inputs loaded once for four dot products). Each row gets the bits of the
    /// same [`dot`](super::dot()) as [`forward`](Self::forward), so row `r` of the result is
    /// bit-identical to `forward(x[r])`, independent of `batch` and of the row's position in
    /// the batch. docs/performance.md measures it.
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
        self.forward_batch_on(isa::active(), params, x, y, batch)
    }

    /// [`forward_batch`](Self::forward_batch) with the kernel compiled for `isa` (the
    /// baseline's when the CPU does not support it).
    pub fn forward_batch_on(
        &self,
        isa: Isa,
        params: &[f32],
        x: &[f32],
        y: &mut [f32],
        batch: usize,
    ) {
        if batch == 1 {
            return self.forward_on(isa, params, x, y);
        }
        let b = self.biases(params);
        let x = &x[..batch * self.input];
        let y = &mut y[..batch * self.output];
        match self.precision {
            Precision::F32 => {
                kernels::rows_batch_on(isa, self.weights(params), &[], b, x, y, batch)
            }
            Precision::Bf16 => {
                kernels::rows_batch_on(isa, self.weights_bf16(params), &[], b, x, y, batch)
            }
            Precision::I8 => {
                let (s, w) = self.weights_i8(params);
                kernels::rows_batch_on(isa, w, s, b, x, y, batch)
            }
        }
    }
}

/// The layer loops, written once (generic over the stored weight type) and compiled for each
/// instruction set (`nn::isa`); on AVX2 the batched loops run the register tile of `nn::tile`
/// (two rows of two inputs). (The same tile of four rows and one input for the single-input
/// loops, and an earlier four-row kernel, made the whole tick slower; docs/performance.md.)
#[allow(unsafe_code)]
mod kernels {
    use super::{Isa, Weight};
    use crate::nn::dot::dot_weights;

    /// Row `o`'s dot product `d` scaled by `s[o]` when there are row scales (int8 weights;
    /// `s` is empty otherwise).
    #[inline(always)]
    fn scaled(s: &[f32], o: usize, d: f32) -> f32 {
        match s.get(o) {
            Some(&k) => k * d,
            None => d,
        }
    }

    /// `y[o] = s[o] * dot(W[o], x) + b[o]` (without `s[o]` when `s` is empty); `n = x.len()`.
    #[inline(always)]
    pub(super) fn rows<W: Weight>(w: &[W], s: &[f32], b: &[f32], x: &[f32], y: &mut [f32]) {
        let n = x.len();
        for (o, (yo, &bo)) in y.iter_mut().zip(b).enumerate() {
            *yo = scaled(s, o, dot_weights(&w[o * n..][..n], x)) + bo;
        }
    }

    /// Batch rows per pass of [`rows_batch`]: their inputs stay in L1 beside the weight rows.
    const BLOCK: usize = 8;

    /// A stored weight type every instruction set's kernels take: on x86-64 also one the
    /// AVX2 tile can load (`nn::tile`).
    #[cfg(target_arch = "x86_64")]
    pub(super) trait Stored: Weight + crate::nn::tile::Load8 {}
    #[cfg(target_arch = "x86_64")]
    impl<T: Weight + crate::nn::tile::Load8> Stored for T {}
    /// A stored weight type every instruction set's kernels take.
    #[cfg(not(target_arch = "x86_64"))]
    pub(super) trait Stored: Weight {}
    #[cfg(not(target_arch = "x86_64"))]
    impl<T: Weight> Stored for T {}

    /// Four dot products at once, `[[w0·x0, w0·x1], [w1·x0, w1·x1]]`.
    type Tile<W> = fn(&[W], &[W], &[f32], &[f32]) -> [[f32; 2]; 2];
    /// The single-input layer ([`rows`]), beside a [`Tile`].
    type One<W> = fn(&[W], &[f32], &[f32], &[f32], &mut [f32]);

    /// No tile, for [`rows_batch`].
    #[inline(always)]
    fn no_tile<W>() -> Option<(Tile<W>, One<W>)> {
        None
    }

    /// `y[r][o] = s[o] * dot(W[o], x[r]) + b[o]` for `batch` rows (as [`rows`]): per block of
    /// [`BLOCK`] rows, the weight rows are fetched once for the block. With a `tile`, two
    /// weight rows meet two inputs at a time, and a block's odd input row is one call of
    /// `tile.1`, the single-input layer (inlined here, LLVM compiled the odd row's dots into
    /// scalar loads and shuffles: a batch of 3 cost more per character than a lone tick);
    /// without, each weight row meets the block's rows one by one. Every result has the bits
    /// of [`rows`].
    #[inline(always)]
    pub(super) fn rows_batch<W: Weight>(
        w: &[W],
        s: &[f32],
        b: &[f32],
        x: &[f32],
        y: &mut [f32],
        batch: usize,
        tile: Option<(
            impl Fn(&[W], &[W], &[f32], &[f32]) -> [[f32; 2]; 2],
            impl Fn(&[W], &[f32], &[f32], &[f32], &mut [f32]),
        )>,
    ) {
        let (n, m) = (x.len() / batch.max(1), b.len());
        let put = |y: &mut [f32], r: usize, o: usize, d: f32| {
            y[r * m + o] = scaled(s, o, d) + b[o];
        };
        for r0 in (0..batch).step_by(BLOCK) {
            let mut r1 = (r0 + BLOCK).min(batch);
            let mut o = 0;
            if let Some((tile, one)) = &tile {
                if (r1 - r0) % 2 == 1 {
                    r1 -= 1;
                    one(w, s, b, &x[r1 * n..][..n], &mut y[r1 * m..][..m]);
                }
                while o + 2 <= m {
                    let (w0, w1) = (&w[o * n..][..n], &w[(o + 1) * n..][..n]);
                    for r in (r0..r1).step_by(2) {
                        let (x0, x1) = (&x[r * n..][..n], &x[(r + 1) * n..][..n]);
                        let [[a, b], [c, d]] = tile(w0, w1, x0, x1);
                        put(y, r, o, a);
                        put(y, r + 1, o, b);
                        put(y, r, o + 1, c);
                        put(y, r + 1, o + 1, d);
                    }
                    o += 2;
                }
            }
            for o in o..m {
                let row = &w[o * n..][..n];
                for r in r0..r1 {
                    put(y, r, o, dot_weights(row, &x[r * n..][..n]));
                }
            }
        }
    }

    /// The same loops with AVX2 and AVX-512F enabled.
    #[cfg(target_arch = "x86_64")]
    pub(super) mod x86 {
        use super::{Stored, Weight};
        use crate::nn::tile::dot_tile;

        /// Not inlined: inlined into [`rows_batch_avx2`] (its odd input row), LLVM compiled
        /// its dots into scalar loads and shuffles.
        ///
        /// # Safety
        /// The CPU must support AVX2.
        #[target_feature(enable = "avx2")]
        #[inline(never)]
        pub(in super::super) unsafe fn rows_avx2<W: Weight>(
            w: &[W],
            s: &[f32],
            b: &[f32],
            x: &[f32],
            y: &mut [f32],
        ) {
            super::rows(w, s, b, x, y)
        }

        /// # Safety
        /// The CPU must support AVX2.
        #[target_feature(enable = "avx2")]
        pub(in super::super) unsafe fn rows_batch_avx2<W: Stored>(
            w: &[W],
            s: &[f32],
            b: &[f32],
            x: &[f32],
            y: &mut [f32],
            batch: usize,
        ) {
            let tile = |w0: &[W], w1: &[W], x0: &[f32], x1: &[f32]| {
                // SAFETY: this closure runs only inside `rows_batch_avx2`, whose caller
                // promises AVX2.
                unsafe { dot_tile([w0, w1], [x0, x1]) }
            };
            let one = |w: &[W], s: &[f32], b: &[f32], x: &[f32], y: &mut [f32]| {
                // SAFETY: as above.
                unsafe { rows_avx2(w, s, b, x, y) }
            };
            super::rows_batch(w, s, b, x, y, batch, Some((tile, one)))
        }

        /// # Safety
        /// The CPU must support AVX-512F.
        #[target_feature(enable = "avx512f")]
        pub(in super::super) unsafe fn rows_avx512<W: Weight>(
            w: &[W],
            s: &[f32],
            b: &[f32],
            x: &[f32],
            y: &mut [f32],
        ) {
            super::rows(w, s, b, x, y)
        }

        /// # Safety
        /// The CPU must support AVX-512F.
        #[target_feature(enable = "avx512f")]
        pub(in super::super) unsafe fn rows_batch_avx512<W: Weight>(
            w: &[W],
            s: &[f32],
            b: &[f32],
            x: &[f32],
            y: &mut [f32],
            batch: usize,
        ) {
            super::rows_batch(w, s, b, x, y, batch, super::no_tile())
        }
    }

    /// [`rows`] compiled for `isa` when the CPU supports it, else the baseline's.
    pub(super) fn rows_on<W: Weight>(
        isa: Isa,
        w: &[W],
        s: &[f32],
        b: &[f32],
        x: &[f32],
        y: &mut [f32],
    ) {
        #[cfg(target_arch = "x86_64")]
        match isa {
            Isa::Avx512 if isa.is_supported() => {
                // SAFETY: the CPU supports AVX-512F (checked in the guard).
                return unsafe { x86::rows_avx512(w, s, b, x, y) };
            }
            Isa::Avx2 if isa.is_supported() => {
                // SAFETY: the CPU supports AVX2 (checked in the guard).
                return unsafe { x86::rows_avx2(w, s, b, x, y) };
            }
            _ => {}
        }
        let _ = isa;
        rows(w, s, b, x, y)
    }

    /// [`rows_batch`] compiled for `isa` when the CPU supports it, else the baseline's.
    pub(super) fn rows_batch_on<W: Stored>(
        isa: Isa,
        w: &[W],
        s: &[f32],
        b: &[f32],
        x: &[f32],
        y: &mut [f32],
        batch: usize,
    ) {
        #[cfg(target_arch = "x86_64")]
        match isa {
            Isa::Avx512 if isa.is_supported() => {
                // SAFETY: the CPU supports AVX-512F (checked in the guard).
                return unsafe { x86::rows_batch_avx512(w, s, b, x, y, batch) };
            }
            Isa::Avx2 if isa.is_supported() => {
                // SAFETY: the CPU supports AVX2 (checked in the guard).
                return unsafe { x86::rows_batch_avx2(w, s, b, x, y, batch) };
            }
            _ => {}
        }
        let _ = isa;
        rows_batch(w, s, b, x, y, batch, no_tile())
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
            let batch = rng.range(1, 21);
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
    fn every_instruction_set_gives_the_same_bits() {
        let mut rng = Rng::new(13);
        let supported: Vec<Isa> = Isa::ALL.into_iter().filter(|i| i.is_supported()).collect();
        eprintln!("instruction sets tested: {supported:?}");
        for case in 0..150 {
            let input = rng.range(1, 600);
            let output = rng.range(1, 70);
            let batch = rng.range(1, 12);
            let mut params = Vec::new();
            let layer = random_linear(&mut rng, &mut params, input, output);
            // Mixed magnitudes, so that any other summation order changes the bits.
            let x: Vec<f32> = (0..batch * input)
                .map(|i| rng.f32() * 10f32.powi((i % 7) as i32 - 3))
                .collect();
            // The batch, and every row alone.
            let run = |isa: Isa| {
                let mut y = vec![f32::NAN; batch * output];
                layer.forward_batch_on(isa, &params, &x, &mut y, batch);
                let mut y1 = vec![f32::NAN; batch * output];
                for (xr, yr) in x.chunks_exact(input).zip(y1.chunks_exact_mut(output)) {
                    layer.forward_on(isa, &params, xr, yr);
                }
                (bits(&y), bits(&y1))
            };
            let base = run(Isa::Portable);
            assert_eq!(base.1, base.0, "case {case}: single vs batch");
            for &isa in &supported {
                assert_eq!(
                    run(isa),
                    base,
                    "case {case} ({output}x{input}, batch {batch}): {isa:?}"
                );
            }
            // Unsupported sets fall back to the baseline.
            for isa in Isa::ALL {
                assert_eq!(run(isa), base, "case {case}: {isa:?}");
            }
        }
    }

    /// The layer with its weights rounded to bf16, stored twice in one parameter slice: as
    /// bf16 (two a word) and as the f32 values they widen to.
    fn bf16_twin(rng: &mut Rng, input: usize, output: usize) -> (Vec<f32>, Linear, Linear) {
        let mut params = Vec::new();
        let f = random_linear(rng, &mut params, input, output);
        let n = input * output;
        let bits: Vec<u16> = params[f.weight..][..n]
            .iter()
            .map(|&w| crate::model::f32_to_bf16(w))
            .collect();
        for (w, &b) in params[f.weight..][..n].iter_mut().zip(&bits) {
            *w = crate::model::bf16_to_f32(b);
        }
        // One stray word before, so that the bf16 matrix starts at an odd word.
        params.push(f32::NAN);
        let weight = params.len();
        let mut words = bits.clone();
        words.resize(n.div_ceil(2) * 2, 0);
        params.extend(bytemuck::pod_collect_to_vec::<u16, f32>(&words));
        let h = Linear {
            weight,
            precision: Precision::Bf16,
            ..f
        };
        assert!(h.fits_in(params.len()) && !h.fits_in(params.len() - 1));
        assert_eq!(h.weights_bf16(&params), &bits[..]);
        (params, f, h)
    }

    #[test]
    fn bf16_weights_give_the_bits_of_their_f32_values_on_every_instruction_set() {
        let mut rng = Rng::new(14);
        for case in 0..120 {
            let input = rng.range(1, 400);
            let output = rng.range(1, 70);
            let batch = rng.range(1, 11);
            let (params, f, h) = bf16_twin(&mut rng, input, output);
            let x: Vec<f32> = (0..batch * input)
                .map(|i| rng.f32() * 10f32.powi((i % 7) as i32 - 3))
                .collect();
            let mut want = vec![f32::NAN; batch * output];
            f.forward_batch_on(Isa::Portable, &params, &x, &mut want, batch);
            assert_close(
                &want[..output],
                &linear_f64(&f, &params, &x[..input]),
                &format!("case {case}"),
            );
            gives_on_every_set(&h, &params, &x, batch, &want, case);
        }
    }

    #[test]
    fn int8_weights_scale_each_row_after_the_dot_on_every_instruction_set() {
        let mut rng = Rng::new(15);
        for case in 0..120 {
            let input = rng.range(1, 400);
            let output = rng.range(1, 70);
            let batch = rng.range(1, 11);
            let mut params = Vec::new();
            let f = random_linear(&mut rng, &mut params, input, output);
            let (scales, q) = crate::model::quantise_i8(f.weights(&params), input);
            // One stray word before, so that the int8 matrix starts at an odd word.
            params.push(f32::NAN);
            let weight = params.len();
            params.extend_from_slice(&scales);
            let mut bytes = q.clone();
            bytes.resize(q.len().div_ceil(4) * 4, 0);
            params.extend(bytemuck::pod_collect_to_vec::<i8, f32>(&bytes));
            let h = Linear {
                weight,
                precision: Precision::I8,
                ..f
            };
            assert!(h.fits_in(params.len()) && !h.fits_in(params.len() - 1));
            assert_eq!(h.weights_i8(&params), (&scales[..], &q[..]));
            let x: Vec<f32> = (0..batch * input)
                .map(|i| rng.f32() * 10f32.powi((i % 7) as i32 - 3))
                .collect();
            // The documented formula: scale * dot(q, x) + b, the dot in `dot`'s order.
            let want: Vec<f32> = (0..batch * output)
                .map(|k| {
                    let (r, o) = (k / output, k % output);
                    let row: Vec<f32> = q[o * input..][..input].iter().map(|&v| v as f32).collect();
                    let d = crate::nn::dot::dot(&row, &x[r * input..][..input]);
                    scales[o] * d + f.biases(&params)[o]
                })
                .collect();
            // And near the f64 layer of the values the int8 weights stand for.
            let mut deq = params.clone();
            for (o, row) in q.chunks(input).enumerate() {
                for (i, &v) in row.iter().enumerate() {
                    deq[f.weight + o * input + i] = scales[o] * v as f32;
                }
            }
            assert_close(
                &want[..output],
                &linear_f64(&f, &deq, &x[..input]),
                &format!("case {case}"),
            );
            gives_on_every_set(&h, &params, &x, batch, &want, case);
        }
    }

    /// `layer` gives `want` bit for bit on `batch` rows of `x`, batched and (the first row)
    /// single, with every instruction set.
    fn gives_on_every_set(
        layer: &Linear,
        params: &[f32],
        x: &[f32],
        batch: usize,
        want: &[f32],
        case: usize,
    ) {
        let (input, output) = (layer.input, layer.output);
        for isa in Isa::ALL {
            let mut y = vec![f32::NAN; batch * output];
            layer.forward_batch_on(isa, params, x, &mut y, batch);
            assert_eq!(bits(&y), bits(want), "case {case} {isa:?} batch {batch}");
            let mut y1 = vec![f32::NAN; output];
            layer.forward_on(isa, params, &x[..input], &mut y1);
            assert_eq!(bits(&y1), bits(&want[..output]), "case {case} {isa:?}");
        }
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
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
            precision: Precision::F32,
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
            precision: Precision::F32,
        };
        assert!(l.fits_in(8));
        assert!(!l.fits_in(7));
        assert!(
            !Linear {
                bias: usize::MAX,
                precision: Precision::F32,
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

//! The dense-layer loops written with AVX2 intrinsics, four output rows at a time.
//!
//! One [`dot`](super::dot) is bound by the latency of its additions: its 16 lanes are two
//! 8-wide registers, so each register takes one dependent addition per 16 inputs and the
//! adders wait on the previous result. These loops run four output rows together: eight
//! independent accumulator registers, and each 16-input chunk of `x` loaded once for the four.
//! Every row still sums in `dot`'s order (lane `i` accumulates the products `k % 16 == i`, chunk
//! by chunk; then `dot`'s tail and tree, in scalar code shared with it), with separate multiply
//! and add (no FMA), so the results are `dot`'s bits: the tests compare them bit for bit.
//! LLVM's auto-vectoriser did not find this shape from plain Rust (tried: 3-4x slower code).
#![allow(unsafe_code)]

use super::dot::{LANES, finish};
use core::arch::x86_64::*;

/// Loads 8 stored weights as f32 lanes.
macro_rules! load8 {
    (f32, $p:expr) => {
        _mm256_loadu_ps($p)
    };
    (u16, $p:expr) => {
        // bf16: the 16 bits become the upper half of an f32 (exact).
        _mm256_castsi256_ps(_mm256_slli_epi32::<16>(_mm256_cvtepu16_epi32(
            _mm_loadu_si128($p as *const __m128i),
        )))
    };
}

/// The 16 lanes of a row's accumulators `lo` (lanes 0..8) and `hi` (8..16).
#[target_feature(enable = "avx2")]
#[inline]
fn lanes(lo: __m256, hi: __m256) -> [f32; LANES] {
    let mut l = [0.0f32; LANES];
    // SAFETY: `l` holds 16 floats: 8 from 0 and 8 from 8.
    unsafe {
        _mm256_storeu_ps(l.as_mut_ptr(), lo);
        _mm256_storeu_ps(l.as_mut_ptr().add(8), hi);
    }
    l
}

/// Defines `$rows(w, b, x, y)` and `$batch(w, b, x, y, batch)` for weights of type `$w`.
macro_rules! kernels {
    ($w:tt, $rows:ident, $batch:ident, $dot4:ident) => {
        /// Four rows of `w` (each `x.len()` long, starting at `o0 * n`) dotted with `x`.
        ///
        /// # Safety
        /// The CPU must support AVX2; `w` must hold rows `o0..o0 + 4` of `x.len()` values.
        #[target_feature(enable = "avx2")]
        #[inline]
        unsafe fn $dot4(w: &[$w], o0: usize, x: &[f32]) -> [f32; 4] {
            let n = x.len();
            let chunks = n / LANES;
            debug_assert!(w.len() >= (o0 + 4) * n);
            // SAFETY: the caller guarantees AVX2 and that rows o0..o0 + 4 of `n` values lie in
            // `w`; every load reads 8 values at `k * 16 (+ 8)` with `k < n / 16` of a row or of
            // `x`, so inside them.
            let acc = unsafe {
                let wp = w.as_ptr().add(o0 * n);
                let (r0, r1, r2, r3) = (wp, wp.add(n), wp.add(2 * n), wp.add(3 * n));
                let xp = x.as_ptr();
                let z = _mm256_setzero_ps();
                let (mut a0, mut b0, mut a1, mut b1) = (z, z, z, z);
                let (mut a2, mut b2, mut a3, mut b3) = (z, z, z, z);
                for k in 0..chunks {
                    let at = k * LANES;
                    let x0 = _mm256_loadu_ps(xp.add(at));
                    let x1 = _mm256_loadu_ps(xp.add(at + 8));
                    a0 = _mm256_add_ps(a0, _mm256_mul_ps(load8!($w, r0.add(at)), x0));
                    b0 = _mm256_add_ps(b0, _mm256_mul_ps(load8!($w, r0.add(at + 8)), x1));
                    a1 = _mm256_add_ps(a1, _mm256_mul_ps(load8!($w, r1.add(at)), x0));
                    b1 = _mm256_add_ps(b1, _mm256_mul_ps(load8!($w, r1.add(at + 8)), x1));
                    a2 = _mm256_add_ps(a2, _mm256_mul_ps(load8!($w, r2.add(at)), x0));
                    b2 = _mm256_add_ps(b2, _mm256_mul_ps(load8!($w, r2.add(at + 8)), x1));
                    a3 = _mm256_add_ps(a3, _mm256_mul_ps(load8!($w, r3.add(at)), x0));
                    b3 = _mm256_add_ps(b3, _mm256_mul_ps(load8!($w, r3.add(at + 8)), x1));
                }
                [lanes(a0, b0), lanes(a1, b1), lanes(a2, b2), lanes(a3, b3)]
            };
            let full = chunks * LANES;
            let tail_x = &x[full..];
            let row = |g: usize| &w[(o0 + g) * n + full..(o0 + g + 1) * n];
            let [l0, l1, l2, l3] = acc;
            [
                finish(l0, row(0), tail_x),
                finish(l1, row(1), tail_x),
                finish(l2, row(2), tail_x),
                finish(l3, row(3), tail_x),
            ]
        }

        /// `y[o] = dot(W[o], x) + b[o]` for every output row (`W` is `b.len() x x.len()`).
        ///
        /// # Safety
        /// The CPU must support AVX2; `w.len() >= b.len() * x.len()` and `y.len() >= b.len()`.
        #[target_feature(enable = "avx2")]
        unsafe fn $rows(w: &[$w], b: &[f32], x: &[f32], y: &mut [f32]) {
            let n = x.len();
            // Only rows that lie in `w` and `y` (all of them under the preconditions).
            let m = match n {
                0 => b.len().min(y.len()),
                _ => b.len().min(y.len()).min(w.len() / n),
            };
            let full = m / 4 * 4;
            for o0 in (0..full).step_by(4) {
                // SAFETY: AVX2 is enabled here; rows o0..o0 + 4 < m lie in `w`.
                let d = unsafe { $dot4(w, o0, x) };
                for g in 0..4 {
                    y[o0 + g] = d[g] + b[o0 + g];
                }
            }
            for o in full..m {
                y[o] = super::dot::dot_weights(&w[o * n..][..n], x) + b[o];
            }
        }

        /// `y[r][o] = dot(W[o], x[r]) + b[o]` for `batch` rows, per block of 8 batch rows each
        /// group of four weight rows read once for the block.
        ///
        /// # Safety
        /// The CPU must support AVX2; `x` is `batch` rows, `y` `batch * b.len()` values, `w` as
        /// for the single form.
        #[target_feature(enable = "avx2")]
        unsafe fn $batch(w: &[$w], b: &[f32], x: &[f32], y: &mut [f32], batch: usize) {
            let n = x.len() / batch.max(1);
            // Only rows that lie in `w` and `y` (all of them under the preconditions).
            let m = match n {
                0 => b.len(),
                _ => b.len().min(w.len() / n),
            };
            let batch = batch.min(y.len() / m.max(1));
            let full = m / 4 * 4;
            for r0 in (0..batch).step_by(8) {
                let r1 = (r0 + 8).min(batch);
                for o0 in (0..full).step_by(4) {
                    for r in r0..r1 {
                        // SAFETY: AVX2 is enabled here; rows o0..o0 + 4 < m lie in `w`.
                        let d = unsafe { $dot4(w, o0, &x[r * n..][..n]) };
                        for g in 0..4 {
                            y[r * m + o0 + g] = d[g] + b[o0 + g];
                        }
                    }
                }
                for o in full..m {
                    let row = &w[o * n..][..n];
                    for r in r0..r1 {
                        y[r * m + o] = super::dot::dot_weights(row, &x[r * n..][..n]) + b[o];
                    }
                }
            }
        }
    };
}

kernels!(f32, rows_f32, rows_batch_f32, dot4_f32);
kernels!(u16, rows_bf16, rows_batch_bf16, dot4_bf16);

/// The AVX2 loops of a stored weight type.
pub(crate) trait Rows: Sized {
    /// `y[o] = dot(W[o], x) + b[o]` (`W` is `b.len() x x.len()`).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    unsafe fn rows_avx2(w: &[Self], b: &[f32], x: &[f32], y: &mut [f32]);

    /// The batched form: `y[r][o] = dot(W[o], x[r]) + b[o]` for `batch` rows.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    unsafe fn rows_batch_avx2(w: &[Self], b: &[f32], x: &[f32], y: &mut [f32], batch: usize);
}

impl Rows for f32 {
    unsafe fn rows_avx2(w: &[f32], b: &[f32], x: &[f32], y: &mut [f32]) {
        // SAFETY: the caller guarantees AVX2.
        unsafe { rows_f32(w, b, x, y) }
    }

    unsafe fn rows_batch_avx2(w: &[f32], b: &[f32], x: &[f32], y: &mut [f32], batch: usize) {
        // SAFETY: the caller guarantees AVX2.
        unsafe { rows_batch_f32(w, b, x, y, batch) }
    }
}

impl Rows for u16 {
    unsafe fn rows_avx2(w: &[u16], b: &[f32], x: &[f32], y: &mut [f32]) {
        // SAFETY: the caller guarantees AVX2.
        unsafe { rows_bf16(w, b, x, y) }
    }

    unsafe fn rows_batch_avx2(w: &[u16], b: &[f32], x: &[f32], y: &mut [f32], batch: usize) {
        // SAFETY: the caller guarantees AVX2.
        unsafe { rows_batch_bf16(w, b, x, y, batch) }
    }
}

//! Register tiles of the dense layers on AVX2 ([`dot_tile`]): the dot products of `R` weight
//! rows with `C` inputs in one pass, written with `std::arch` intrinsics. The batched layers
//! use 2 rows x 2 inputs (`nn::linear`).
//!
//! Each pair keeps the 16 lane accumulators of [`dot`](super::dot) (two 8-wide registers) and
//! its order: products `w[k] * x[k]` added to lane `k % 16` chunk by chunk, the tail summed
//! sequentially into lane 0, then the tree `lane[i] += lane[i + w]`, `w = 8, 4, 2, 1`
//! ([`reduce4`]; [`tree4`] runs the last two steps of the four pairs together, so a tile has
//! four pairs: 2 x 2 or 4 x 1). A multiply and an add are each correctly rounded (no FMA), so
//! every result has the bits of `dot_weights` on that pair. What changes is the loads and the
//! waiting: each chunk of a weight row is loaded (and widened) once for the `C` inputs, each
//! chunk of an input once for the `R` rows, and the `2 R C` accumulators are independent, so
//! the adds do not wait on each other. (Written as portable Rust, the same loops lost their
//! vectorisation and ran 2-3x slower than one dot at a time; docs/performance.md.)

#![allow(unsafe_code)]

use super::dot::{LANES, Weight, tail_sum};
use std::arch::x86_64::{
    __m128, __m128i, __m256, _mm_add_ps, _mm_loadl_epi64, _mm_loadu_si128, _mm_movehl_ps,
    _mm_movelh_ps, _mm_setzero_ps, _mm_shuffle_ps, _mm_storeu_ps, _mm256_add_ps,
    _mm256_castps256_ps128, _mm256_castsi256_ps, _mm256_cvtepi8_epi32, _mm256_cvtepi32_ps,
    _mm256_cvtepu16_epi32, _mm256_extractf128_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_set_ps,
    _mm256_setzero_ps, _mm256_slli_epi32,
};

/// A stored weight type that AVX2 can load eight of and widen to f32, exactly as
/// [`Weight::widen`] does.
pub(crate) trait Load8: Weight {
    /// The eight weights from `p` on, widened.
    ///
    /// # Safety
    /// The CPU must support AVX2, and `p` must point to eight readable values.
    unsafe fn load8(p: *const Self) -> __m256;
}

impl Load8 for f32 {
    #[inline(always)]
    unsafe fn load8(p: *const f32) -> __m256 {
        // SAFETY: `p` points to eight readable f32 and AVX2 is present (the caller's
        // promises); unaligned loads are allowed.
        unsafe { _mm256_loadu_ps(p) }
    }
}

impl Load8 for u16 {
    #[inline(always)]
    unsafe fn load8(p: *const u16) -> __m256 {
        // SAFETY: `p` points to 16 readable bytes and AVX2 is present (the caller's
        // promises); unaligned loads are allowed. Zero-extending to 32 bits and shifting left
        // by 16 is `Weight::widen`.
        unsafe {
            let h = _mm_loadu_si128(p.cast::<__m128i>());
            _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_cvtepu16_epi32(h), 16))
        }
    }
}

impl Load8 for i8 {
    #[inline(always)]
    unsafe fn load8(p: *const i8) -> __m256 {
        // SAFETY: `p` points to 8 readable bytes, `_mm_loadl_epi64` reads exactly 8 (unaligned
        // allowed), and AVX2 is present (the caller's promises). Sign extension then
        // conversion is exact (|w| <= 128), as `Weight::widen`.
        unsafe {
            let b = _mm_loadl_epi64(p.cast::<__m128i>());
            _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(b))
        }
    }
}

/// Both halves (lanes 0-7, 8-15) of a chunk, widened.
///
/// # Safety
/// The CPU must support AVX2.
#[inline(always)]
unsafe fn load16<W: Load8>(c: &[W; LANES]) -> [__m256; 2] {
    let p = c.as_ptr();
    // SAFETY: the chunk holds 16 values, so `p` and `p + 8` each point to eight; AVX2 is the
    // caller's promise.
    unsafe { [W::load8(p), W::load8(p.add(8))] }
}

/// `dot`'s steps 2 and 3 (the module docs of `nn::dot`) on the lanes `lo` (0-7) and `hi`
/// (8-15), up to the last two steps: the tail's products summed sequentially into `t` and
/// added to lane 0, then `lane[i] += lane[i + w]` for `w = 8, 4`. Each step's adds are
/// lane-wise the scalar ones (IEEE addition is commutative), and adding `-0.0` leaves the
/// other lanes unchanged.
///
/// # Safety
/// The CPU must support AVX2.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn reduce4<W: Weight>(lo: __m256, hi: __m256, w_tail: &[W], x_tail: &[f32]) -> __m128 {
    let t = tail_sum(w_tail, x_tail);
    let lo = _mm256_add_ps(
        lo,
        _mm256_set_ps(-0.0, -0.0, -0.0, -0.0, -0.0, -0.0, -0.0, t),
    );
    let v8 = _mm256_add_ps(lo, hi);
    _mm_add_ps(_mm256_castps256_ps128(v8), _mm256_extractf128_ps(v8, 1))
}

/// The last two tree steps (`w = 2, 1`) of four pairs' lanes at once: `[l0, l1, l2, l3]` of
/// pair `p` in `v[p]` becomes `(l0 + l2) + (l1 + l3)` in lane `p` of the result.
///
/// # Safety
/// The CPU must support AVX2.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn tree4(v: [__m128; 4]) -> [f32; 4] {
    // w = 2: [a0 + a2, a1 + a3, b0 + b2, b1 + b3] for the pairs (0, 1) and (2, 3).
    let s01 = _mm_add_ps(_mm_movelh_ps(v[0], v[1]), _mm_movehl_ps(v[1], v[0]));
    let s23 = _mm_add_ps(_mm_movelh_ps(v[2], v[3]), _mm_movehl_ps(v[3], v[2]));
    // w = 1: lanes 0 and 2 of each plus lanes 1 and 3.
    let even = _mm_shuffle_ps::<0b10_00_10_00>(s01, s23);
    let odd = _mm_shuffle_ps::<0b11_01_11_01>(s01, s23);
    let mut out = [0.0f32; 4];
    // SAFETY: `out` is four writable f32 (unaligned stores allowed).
    unsafe { _mm_storeu_ps(out.as_mut_ptr(), _mm_add_ps(even, odd)) };
    out
}

/// `out[i][c] = w[i]·x[c]` for `R` weight rows and `C` inputs, four pairs in all (`R * C ==
/// 4`, checked at compile time), each with the bits of `dot_weights` of that pair. All slices have the length of `w[0]` (checked with
/// `debug_assert!`; in release builds longer slices' extra elements are ignored, shorter ones
/// end the products early, as `zip`).
///
/// # Safety
/// The CPU must support AVX2.
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn dot_tile<W: Load8, const R: usize, const C: usize>(
    w: [&[W]; R],
    x: [&[f32]; C],
) -> [[f32; C]; R] {
    const { assert!(R * C == 4, "dot_tile: four pairs") };
    // Plain loops over the small arrays, no closures: a closure would be compiled without
    // AVX2 and called, not inlined.
    let mut n = usize::MAX;
    for r in &w {
        n = n.min(r.len());
    }
    for v in &x {
        n = n.min(v.len());
    }
    debug_assert!(
        w.iter().all(|r| r.len() == n) && x.iter().all(|v| v.len() == n),
        "dot_tile: lengths"
    );
    let full = n / LANES;
    let mut wc: [&[[W; LANES]]; R] = [&[]; R];
    for i in 0..R {
        wc[i] = &w[i][..n].as_chunks().0[..full];
    }
    let mut xc: [&[[f32; LANES]]; C] = [&[]; C];
    for c in 0..C {
        xc[c] = &x[c][..n].as_chunks().0[..full];
    }
    // SAFETY (every intrinsic below): AVX2 is this function's precondition; the loads read
    // whole chunks borrowed above.
    unsafe {
        let z = _mm256_setzero_ps();
        // a[i][c][half]: halves lanes 0-7 and 8-15 of pair (w[i], x[c]).
        let mut a = [[[z; 2]; C]; R];
        for k in 0..full {
            let mut xv = [[z; 2]; C];
            for c in 0..C {
                xv[c] = load16(&xc[c][k]);
            }
            for i in 0..R {
                let wv = load16(&wc[i][k]);
                for c in 0..C {
                    for h in 0..2 {
                        a[i][c][h] = _mm256_add_ps(a[i][c][h], _mm256_mul_ps(wv[h], xv[c][h]));
                    }
                }
            }
        }
        let tail = full * LANES;
        let mut v = [[_mm_setzero_ps(); C]; R];
        for i in 0..R {
            for c in 0..C {
                v[i][c] = reduce4(a[i][c][0], a[i][c][1], &w[i][tail..n], &x[c][tail..n]);
            }
        }
        // The last two steps of the four pairs together.
        let mut q = [_mm_setzero_ps(); 4];
        for (p, qp) in q.iter_mut().enumerate() {
            *qp = v[p / C][p % C];
        }
        let d = tree4(q);
        let mut out = [[0.0f32; C]; R];
        for (p, dp) in d.into_iter().enumerate() {
            out[p / C][p % C] = dp;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::dot::dot_weights;
    use crate::nn::reference::Rng;

    #[test]
    fn the_tile_gives_the_bits_of_each_dot_for_every_weight_type() {
        if !std::is_x86_feature_detected!("avx2") {
            eprintln!("skipped: this CPU has no AVX2");
            return;
        }
        let mut rng = Rng::new(3);
        for len in [0usize, 1, 8, 15, 16, 17, 40, 128, 257] {
            let mut row = || -> Vec<f32> {
                (0..len)
                    .map(|i| rng.f32() * 10f32.powi((i % 7) as i32 - 3))
                    .collect()
            };
            let (w0, w1, x0, x1) = (row(), row(), row(), row());
            check(&w0, &w1, &x0, &x1);
            let bf =
                |w: &[f32]| -> Vec<u16> { w.iter().map(|v| (v.to_bits() >> 16) as u16).collect() };
            check(&bf(&w0), &bf(&w1), &x0, &x1);
            let q = |w: &[f32]| -> Vec<i8> {
                w.iter()
                    .map(|v| (v * 1e3).clamp(-127.0, 127.0) as i8)
                    .collect()
            };
            check(&q(&w0), &q(&w1), &x0, &x1);
        }
    }

    fn check<W: Load8>(w0: &[W], w1: &[W], x0: &[f32], x1: &[f32]) {
        let d = |w: &[W], x: &[f32]| dot_weights(w, x).to_bits();
        // SAFETY: the CPU supports AVX2 (checked by the caller).
        let got = unsafe { dot_tile([w0, w1], [x0, x1]) }.map(|r| r.map(f32::to_bits));
        let want = [[d(w0, x0), d(w0, x1)], [d(w1, x0), d(w1, x1)]];
        assert_eq!(got, want, "2x2, len {}", w0.len());
        // SAFETY: as above.
        let got = unsafe { dot_tile([w0, w1, w1, w0], [x1]) }.map(|r| r.map(f32::to_bits));
        let want = [[d(w0, x1)], [d(w1, x1)], [d(w1, x1)], [d(w0, x1)]];
        assert_eq!(got, want, "4x1, len {}", w0.len());
    }
}

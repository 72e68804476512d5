//! The dot-product kernel every dense layer is built on.
//!
//! [`dot`] sums in one fixed order, which every layer relies on for determinism (and for single
//! and batched forward passes to agree bit for bit):
//!
//! 1. the first `len / LANES * LANES` products are accumulated into [`LANES`] independent lane
//!    accumulators (`lane[i] += a[k] * b[k]` for `k % LANES == i`), chunk by chunk in order;
//! 2. the remaining `len % LANES` products are summed sequentially into a scalar `t`, which is
//!    then added to lane 0;
//! 3. the lanes are combined by a pairwise tree: `lane[i] += lane[i + 8]`, then `+ 4`, `+ 2`,
//!    `+ 1` — for the last eight lanes that is `((l0 + l4) + (l2 + l6)) + ((l1 + l5) + (l3 + l7))`.
//!
//! Because Rust never reassociates or contracts floating-point operations, that order is fixed
//! by the source, and the result depends neither on the target's vector width nor on libm. The
//! lane loop is written so that LLVM's SLP vectoriser turns it into packed multiplies and adds
//! (four 4-wide accumulators with the baseline x86-64 SSE2). The tree matters: a sequential sum
//! of the lanes was measured 20–35 % slower in an earlier experiment.
//!
//! Codegen note: this shape is fragile. Adding the tail *after* the tree instead of into lane 0
//! made LLVM pick 2-wide vectors and halved throughput in an experiment, so keep the structure.

/// Number of independent accumulator lanes of [`dot`].
pub const LANES: usize = 16;

/// A stored weight: an f32, or a bf16 or an int8 widened exactly to f32 (`model::Dtype`).
pub(crate) trait Weight: Copy {
    /// The weight's f32 value.
    fn widen(self) -> f32;
}

impl Weight for f32 {
    #[inline(always)]
    fn widen(self) -> f32 {
        self
    }
}

/// bf16 bits: the upper half of an f32, so widening is a shift and exact.
impl Weight for u16 {
    #[inline(always)]
    fn widen(self) -> f32 {
        f32::from_bits((self as u32) << 16)
    }
}

/// An int8 weight (its row scale is applied after the dot, `nn::linear`): exact in f32.
impl Weight for i8 {
    #[inline(always)]
    fn widen(self) -> f32 {
        self as f32
    }
}

/// Accumulates one chunk of `LANES` products into the lanes.
#[inline(always)]
fn mac<W: Weight>(acc: &mut [f32; LANES], a: &[W; LANES], b: &[f32; LANES]) {
    for i in 0..LANES {
        acc[i] += a[i].widen() * b[i];
    }
}

/// Step 2 of the module-level order: the tail's products summed sequentially (the value
/// added to lane 0).
#[inline(always)]
pub(crate) fn tail_sum<W: Weight>(a_tail: &[W], b_tail: &[f32]) -> f32 {
    let mut t = 0.0f32;
    for (x, y) in a_tail.iter().zip(b_tail) {
        t += x.widen() * y;
    }
    t
}

/// Step 2 and 3 of the module-level order: sequential tail into lane 0, then the lane tree.
#[inline(always)]
fn finish<W: Weight>(mut acc: [f32; LANES], a_tail: &[W], b_tail: &[f32]) -> f32 {
    acc[0] += tail_sum(a_tail, b_tail);
    let mut width = LANES;
    while width > 1 {
        width /= 2;
        for i in 0..width {
            acc[i] += acc[i + width];
        }
    }
    acc[0]
}

/// Dot product `Σ a[i] * b[i]` with [`LANES`] lane accumulators and a tree reduction.
///
/// The summation order is fixed — lanes over `chunks_exact`-style full chunks (via
/// `as_chunks`), sequential tail into lane 0, then the tree `lane[i] += lane[i + w]` for
/// `w = 8, 4, 2, 1` — so the result is bit-identical across calls and targets.
///
/// Precondition: `a.len() == b.len()` (checked with `debug_assert!`); in release builds the extra
/// elements of the longer slice are ignored. Never panics, never allocates. Always inlined, so
/// that the layer loops compiled for wider instruction sets (`nn::isa`) vectorise it with
/// their registers.
#[inline(always)]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    dot_weights(a, b)
}

/// [`dot`] of stored weights `a` (f32, or bf16 widened exactly) with `b`: the same order, so
/// bf16 weights give the bits of `dot` on their widened values.
#[inline(always)]
pub(crate) fn dot_weights<W: Weight>(a: &[W], b: &[f32]) -> f32 {
    debug_assert_eq!(a.len(), b.len(), "dot: length mismatch");
    let (ca, ta) = a.as_chunks::<LANES>();
    let (cb, tb) = b.as_chunks::<LANES>();
    let mut acc = [0.0f32; LANES];
    for (x, y) in ca.iter().zip(cb) {
        mac(&mut acc, x, y);
    }
    finish(acc, ta, tb)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::reference::{Rng, dot_f64};

    /// Scalar model of the documented order, used to check the kernels bit for bit.
    fn dot_model(a: &[f32], b: &[f32]) -> f32 {
        let full = a.len() / LANES * LANES;
        let mut lanes = [0.0f32; LANES];
        for k in 0..full {
            lanes[k % LANES] += a[k] * b[k];
        }
        let mut t = 0.0f32;
        for k in full..a.len() {
            t += a[k] * b[k];
        }
        lanes[0] += t;
        let m: [f32; 8] = std::array::from_fn(|i| lanes[i] + lanes[i + 8]);
        ((m[0] + m[4]) + (m[2] + m[6])) + ((m[1] + m[5]) + (m[3] + m[7]))
    }

    #[test]
    fn dot_matches_f64_reference_for_lengths_0_to_300() {
        let mut rng = Rng::new(1);
        for len in 0..=300 {
            let a = rng.vec(len);
            let b = rng.vec(len);
            let got = dot(&a, &b) as f64;
            let want = dot_f64(&a, &b);
            let scale: f64 = a.iter().zip(&b).map(|(x, y)| (x * y).abs() as f64).sum();
            assert!(
                (got - want).abs() <= 1e-6 * (1.0 + scale),
                "len {len}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn dot_follows_documented_order_bitwise() {
        let mut rng = Rng::new(2);
        for len in [
            1, 7, 8, 15, 16, 17, 31, 32, 33, 48, 100, 176, 255, 256, 257, 300,
        ] {
            // Mixed magnitudes so that any other summation order changes the bits.
            let a: Vec<f32> = (0..len)
                .map(|i| rng.f32() * 10f32.powi((i % 7) as i32 - 3))
                .collect();
            let b = rng.vec(len);
            assert_eq!(
                dot(&a, &b).to_bits(),
                dot_model(&a, &b).to_bits(),
                "len {len}"
            );
        }
    }

    #[test]
    fn dot_tree_is_not_a_sequential_lane_sum() {
        // Lanes l0 = 1e8, l1 = 1, l4 = -1e8: the tree computes (l0 + l4) + l1 = 1, whereas a
        // sequential lane sum computes ((l0 + l1) + ...) + l4 = 0 in f32.
        let mut a = [0.0f32; 16];
        a[0] = 1.0e8;
        a[1] = 1.0;
        a[4] = -1.0e8;
        let b = [1.0f32; 16];
        assert_eq!(dot(&a, &b), 1.0);
    }

    #[test]
    fn dot_empty_is_zero() {
        assert_eq!(dot(&[], &[]), 0.0);
    }
}

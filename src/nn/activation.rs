//! Element-wise activations: LeakyReLU, and the libm-free sigmoid and tanh used by the GRU.

/// Leaky ReLU slope used by every MLP hidden layer unless stated otherwise.
pub const LEAKY_SLOPE: f32 = 0.2;

/// In-place LeakyReLU: `x = if x < 0 { slope * x } else { x }` (PyTorch semantics: `-0.0` and NaN
/// pass through unchanged).
#[inline]
pub fn leaky_relu(x: &mut [f32], slope: f32) {
    for v in x {
        *v = if *v < 0.0 { *v * slope } else { *v };
    }
}

/// Inputs are clamped to `±TANH_CLAMP`; beyond it the rational approximation is `±1` in f32.
const TANH_CLAMP: f32 = 9.0;

/// Odd numerator coefficients `α13, α11, …, α1` (Horner order) of the rational tanh approximation.
const TANH_NUM: [f32; 7] = [
    -2.7607684e-16,
    2.000188e-13,
    -8.604672e-11,
    5.1222973e-8,
    1.48572235e-5,
    0.00063726195,
    0.0048935246,
];

/// Even denominator coefficients `β6, β4, β2, β0` (Horner order).
const TANH_DEN: [f32; 4] = [1.1982584e-6, 0.00011853471, 0.0022684347, 0.004893525];

/// Hyperbolic tangent, computed without libm.
///
/// Uses the 13/6-degree rational approximation also found in Eigen and ONNX Runtime's MLAS on
/// the input clamped to `[-9, 9]`: absolute error below `4e-7` everywhere, exactly `±1` for
/// `|x| ≥ 9` (including `±∞`), exactly odd (`tanh(-x) == -tanh(x)`), never outside `[-1, 1]`,
/// and NaN only for a NaN input. (Just below 9 it may wobble by one ulp under 1, i.e. it is not
/// monotone at the ulp level.) Built from `+ - * /` only, so the bits are the same on every
/// IEEE-754 target and the GRU's gate loop vectorises.
#[inline]
pub fn tanh(x: f32) -> f32 {
    let x = x.clamp(-TANH_CLAMP, TANH_CLAMP);
    let x2 = x * x;
    let mut p = TANH_NUM[0];
    for c in &TANH_NUM[1..] {
        p = p * x2 + c;
    }
    let mut q = TANH_DEN[0];
    for c in &TANH_DEN[1..] {
        q = q * x2 + c;
    }
    (x * p / q).clamp(-1.0, 1.0)
}

/// Logistic sigmoid `1 / (1 + e^-x)`, computed as `0.5 + 0.5 * tanh(x / 2)` with [`tanh`].
///
/// Absolute error below `2.5e-7`; exactly `0` / `1` for `x ≤ -18` / `x ≥ 18` (including `±∞`),
/// never outside `[0, 1]`, NaN only for a NaN input.
#[inline]
pub fn sigmoid(x: f32) -> f32 {
    0.5 * tanh(0.5 * x) + 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(lo: f32, hi: f32, step: f32) -> impl Iterator<Item = f32> {
        (0..)
            .map(move |i| lo + step * i as f32)
            .take_while(move |&x| x <= hi)
    }

    #[test]
    fn tanh_matches_f64_within_4e7() {
        for x in sweep(-12.0, 12.0, 1.0e-3) {
            let err = (tanh(x) as f64 - (x as f64).tanh()).abs();
            assert!(err < 4e-7, "tanh({x}): err {err:e}");
        }
    }

    #[test]
    fn sigmoid_matches_f64_within_2_5e7() {
        for x in sweep(-40.0, 40.0, 1.0e-3) {
            let want = 1.0 / (1.0 + (-(x as f64)).exp());
            let err = (sigmoid(x) as f64 - want).abs();
            assert!(err < 2.5e-7, "sigmoid({x}): err {err:e}");
        }
    }

    #[test]
    fn saturate_finite_at_large_magnitudes() {
        for x in [1.0e4f32, 1.0e30, f32::MAX, f32::INFINITY] {
            assert_eq!(tanh(x), 1.0);
            assert_eq!(tanh(-x), -1.0);
            assert_eq!(sigmoid(x), 1.0);
            assert_eq!(sigmoid(-x), 0.0);
        }
        for x in sweep(9.0, 10.0, 1.0e-4) {
            assert_eq!(tanh(x), 1.0, "tanh({x})");
            assert_eq!(tanh(-x), -1.0, "tanh(-{x})");
        }
        for x in sweep(18.0, 20.0, 1.0e-4) {
            assert_eq!(sigmoid(x), 1.0, "sigmoid({x})");
            assert_eq!(sigmoid(-x), 0.0, "sigmoid(-{x})");
        }
    }

    #[test]
    fn ranges_symmetry_and_nan() {
        for x in sweep(-20.0, 20.0, 1.0e-3) {
            let t = tanh(x);
            assert!((-1.0..=1.0).contains(&t), "tanh({x}) = {t}");
            assert_eq!(tanh(-x).to_bits(), (-t).to_bits(), "tanh not odd at {x}");
            assert!((0.0..=1.0).contains(&sigmoid(x)), "sigmoid({x})");
        }
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(sigmoid(0.0), 0.5);
        assert!(tanh(f32::NAN).is_nan());
        assert!(sigmoid(f32::NAN).is_nan());
    }

    #[test]
    fn leaky_relu_pytorch_semantics() {
        let mut x = [-2.0f32, -0.0, 0.0, 3.0, f32::NEG_INFINITY, f32::NAN];
        leaky_relu(&mut x, LEAKY_SLOPE);
        assert_eq!(x[0], -2.0 * LEAKY_SLOPE);
        assert_eq!(x[1].to_bits(), (-0.0f32).to_bits());
        assert_eq!(x[2].to_bits(), 0.0f32.to_bits());
        assert_eq!(x[3], 3.0);
        assert_eq!(x[4], f32::NEG_INFINITY);
        assert!(x[5].is_nan());
    }
}

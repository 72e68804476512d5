//! Standard-normal sampling from a per-character PCG stream (Box-Muller, in pairs).

use rand_core::Rng;
use rand_pcg::Pcg32;

use crate::math;

/// A uniform sample in `(0, 1]` with 24 bits of resolution.
#[inline]
fn uniform_open0(rng: &mut Pcg32) -> f32 {
    ((rng.next_u32() >> 8) + 1) as f32 * (1.0 / 16_777_216.0)
}

/// Fill `out` with independent standard-normal samples. Two 32-bit draws make two samples; an
/// odd tail consumes a full pair and uses one. Deterministic for a given RNG state;
/// allocation-free. Samples are bounded by about 5.8 in magnitude (24-bit uniforms).
pub fn fill_normal(rng: &mut Pcg32, out: &mut [f32]) {
    let mut chunks = out.chunks_exact_mut(2);
    for pair in &mut chunks {
        let (a, b) = box_muller(rng);
        pair[0] = a;
        pair[1] = b;
    }
    if let [last] = chunks.into_remainder() {
        *last = box_muller(rng).0;
    }
}

#[inline]
fn box_muller(rng: &mut Pcg32) -> (f32, f32) {
    let u1 = uniform_open0(rng);
    let u2 = uniform_open0(rng);
    let r = (-2.0 * math::ln(u1)).sqrt();
    let (s, c) = math::sin_cos(std::f32::consts::TAU * u2);
    (r * c, r * s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_are_standard_normal() {
        let mut rng = Pcg32::new(42, 7);
        let mut v = vec![0.0f32; 200_001];
        fill_normal(&mut rng, &mut v);
        let n = v.len() as f64;
        let mean: f64 = v.iter().map(|&x| x as f64).sum::<f64>() / n;
        let var: f64 = v.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / n;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
        assert!(v.iter().all(|x| x.is_finite() && x.abs() < 6.0));
    }

    #[test]
    fn deterministic_per_seed() {
        let mut a = [0.0f32; 9];
        let mut b = [0.0f32; 9];
        fill_normal(&mut Pcg32::new(1, 2), &mut a);
        fill_normal(&mut Pcg32::new(1, 2), &mut b);
        assert_eq!(a, b);
        fill_normal(&mut Pcg32::new(3, 2), &mut b);
        assert_ne!(a, b);
    }
}

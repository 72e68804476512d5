//! Test-only naive f64 reference implementations and a tiny deterministic generator.

use super::{GruCell, Linear, Mlp, Precision};

/// xorshift64* generator: deterministic, dependency-free test data.
pub struct Rng(u64);

impl Rng {
    /// A generator from a non-zero-ised seed.
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Next raw 64-bit value.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `[-1, 1)`.
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }

    /// Uniform integer in `lo..=hi`.
    pub fn range(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }

    /// `len` values uniform in `[-1, 1)`.
    pub fn vec(&mut self, len: usize) -> Vec<f32> {
        (0..len).map(|_| self.f32()).collect()
    }
}

/// Appends `len` random floats scaled by `scale` after a random 0..=3 float gap (so offsets are
/// unaligned) and returns their offset.
pub fn push_block(rng: &mut Rng, params: &mut Vec<f32>, len: usize, scale: f32) -> usize {
    for _ in 0..rng.range(0, 3) {
        params.push(f32::NAN); // Never read: a stray read poisons the result.
    }
    let at = params.len();
    params.extend((0..len).map(|_| rng.f32() * scale));
    at
}

/// A random `output x input` layer appended to `params`, with `1/sqrt(input)` weight scaling so
/// activations stay O(1) through deep stacks.
pub fn random_linear(rng: &mut Rng, params: &mut Vec<f32>, input: usize, output: usize) -> Linear {
    let scale = 1.5 / (input.max(1) as f32).sqrt();
    let weight = push_block(rng, params, output * input, scale);
    let bias = push_block(rng, params, output, 0.5);
    Linear {
        input,
        output,
        weight,
        bias,
        precision: Precision::F32,
    }
}

/// `Σ a[i] b[i]` in f64.
pub fn dot_f64(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(&x, &y)| x as f64 * y as f64).sum()
}

/// `W x + b` in f64, straight from the documented layout.
pub fn linear_f64(l: &Linear, params: &[f32], x: &[f32]) -> Vec<f64> {
    (0..l.output)
        .map(|o| {
            let mut s = params[l.bias + o] as f64;
            for i in 0..l.input {
                s += params[l.weight + o * l.input + i] as f64 * x[i] as f64;
            }
            s
        })
        .collect()
}

fn to_f32(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

/// The MLP in f64: LeakyReLU after every layer but the last.
pub fn mlp_f64(mlp: &Mlp, params: &[f32], x: &[f32]) -> Vec<f64> {
    let mut v: Vec<f64> = x.iter().map(|&x| x as f64).collect();
    for (i, l) in mlp.layers.iter().enumerate() {
        v = linear_f64(l, params, &to_f32(&v));
        if i + 1 < mlp.layers.len() {
            for a in &mut v {
                if *a < 0.0 {
                    *a *= mlp.slope as f64;
                }
            }
        }
    }
    v
}

/// One GRU step in f64 with exact `tanh`/sigmoid, literally the PyTorch formulas.
pub fn gru_f64(c: &GruCell, params: &[f32], x: &[f32], h: &[f64]) -> Vec<f64> {
    let hd = c.hidden;
    let g = |w: usize, b: usize, k: usize, row: usize, v: &[f64]| {
        let mut s = params[b + row] as f64;
        for (i, &vi) in v.iter().enumerate() {
            s += params[w + row * k + i] as f64 * vi;
        }
        s
    };
    let xf: Vec<f64> = x.iter().map(|&v| v as f64).collect();
    let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
    (0..hd)
        .map(|j| {
            let gi = |gate: usize| g(c.weight_ih, c.bias_ih, c.input, gate * hd + j, &xf);
            let gh = |gate: usize| g(c.weight_hh, c.bias_hh, hd, gate * hd + j, h);
            let r = sig(gi(0) + gh(0));
            let z = sig(gi(1) + gh(1));
            let n = (gi(2) + r * gh(2)).tanh();
            (1.0 - z) * n + z * h[j]
        })
        .collect()
}

/// Asserts `|got - want| <= 1e-4 * max(1, |want|)` element-wise.
#[track_caller]
pub fn assert_close(got: &[f32], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
        let err = (g as f64 - w).abs();
        assert!(
            err <= 1e-4 * w.abs().max(1.0),
            "{what}[{i}]: got {g}, want {w} (err {err:e})"
        );
    }
}

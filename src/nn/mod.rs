//! Dense neural-network kernels: [`dot`], [`Linear`], [`Mlp`], [`GruCell`] and activations.
//!
//! # Parameters and layouts
//!
//! A model owns one flat `&[f32]` of parameters; layers own no numbers and are described by float
//! offsets into it (no alignment required). Every forward function takes that slice as `params`.
//! A weight matrix may instead hold bf16 values, two a word ([`Precision`]); biases are f32.
//!
//! * [`Linear`] `y = W x + b`: `W` is row-major `[output][input]` (PyTorch `nn.Linear.weight`),
//!   so `W[o][i] = params[weight + o * input + i]`; `b[o] = params[bias + o]`.
//! * [`Mlp`]: `Linear -> LeakyReLU(slope) -> … -> Linear`, no activation after the last layer;
//!   the slope is usually [`LEAKY_SLOPE`].
//! * [`GruCell`]: PyTorch `nn.GRUCell`. `weight_ih` is `[3 * hidden][input]`, `weight_hh` is
//!   `[3 * hidden][hidden]`, `bias_ih` and `bias_hh` are `[3 * hidden]`, each with its rows in
//!   gate order r, z, n:
//!
//!   ```text
//!   r  = sigmoid(W_ir x + b_ir + W_hr h + b_hr)
//!   z  = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
//!   n  = tanh(W_in x + b_in + r * (W_hn h + b_hn))
//!   h' = (1 - z) * n + z * h
//!   ```
//!
//! Batched forms take `batch` rows row-major: row `r` of an `n`-wide buffer is
//! `buf[r * n..(r + 1) * n]`.
//!
//! # Contracts
//!
//! * **No allocation** in any forward call: callers pass outputs and scratch
//!   ([`Mlp::scratch_len`], [`GruCell::scratch_len`]). No threads, no locks; `unsafe` only to
//!   call the AVX2 / AVX-512 builds of the [`Linear`] loops after checking the CPU
//!   ([`isa`]) and for the AVX2 intrinsics of the register tiles (`nn::tile`).
//! * **Shapes are validated once** by the model loader (`fits_in` on each type, plus buffer
//!   lengths); the kernels re-check them only with `debug_assert!`. With valid shapes nothing
//!   panics.
//! * **Deterministic**: every reduction has a fixed order (see [`dot`]), so the same inputs give
//!   the same bits on every call. [`tanh`] and [`sigmoid`] use only `+ - * /` (no libm), so the
//!   bits do not depend on the platform's math library either.
//! * **Single and batched forms agree bit for bit**: `forward_batch` evaluates each row with the
//!   same [`dot`] as `forward` (it only changes the loop order to reuse weight rows), so a row's
//!   result does not depend on the batch size or on its position in the batch. The tests
//!   enforce this; both forms are also checked against a naive f64 reference within `1e-4`.
//!   The results differ from an f64 (or differently ordered f32) computation by normal rounding.
//! * [`tanh`] and [`sigmoid`] are rational approximations (absolute error < 4e-7), saturating to
//!   exactly `±1` / `0`, `1` for large `|x|` and never NaN for non-NaN input.

mod activation;
mod dot;
mod gru;
pub mod isa;
mod linear;
mod mlp;
#[cfg(test)]
mod reference;
#[cfg(target_arch = "x86_64")]
mod tile;

#[cfg_attr(not(feature = "internals"), allow(unused_imports))]
pub use activation::{LEAKY_SLOPE, leaky_relu, sigmoid, tanh};
#[cfg_attr(not(feature = "internals"), allow(unused_imports))]
pub use dot::{LANES, dot};
pub use gru::GruCell;
pub use linear::{Linear, Precision};
pub use mlp::Mlp;

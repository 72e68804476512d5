//! Diagonal Gaussians as the dynamics model's heads output them: `[mean, log-sigma]` halves,
//! and the KL divergence between two of them (docs/dfn-model.md §5.3).

use burn::prelude::*;

/// Split `[B, 2n]` into mean and clamped log-sigma.
pub fn gaussian(stats: Tensor<2>, clamp: [f32; 2]) -> (Tensor<2>, Tensor<2>) {
    let [_, w] = stats.dims();
    let n = w / 2;
    (
        stats.clone().narrow(1, 0, n),
        stats.narrow(1, n, n).clamp(clamp[0], clamp[1]),
    )
}

/// KL(q || p) of diagonal Gaussians given means and log-sigmas, summed over dims -> `[B, 1]`.
pub fn kl(mq: Tensor<2>, lq: Tensor<2>, mp: Tensor<2>, lp: Tensor<2>) -> Tensor<2> {
    let vq = (lq.clone() * 2.0).exp();
    let vp = (lp.clone() * 2.0).exp();
    (lp - lq + (vq + (mq - mp).powi_scalar(2)) / (vp * 2.0) - 0.5).sum_dim(1)
}

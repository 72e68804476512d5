//! The optimiser of every stage (`docs/training.md`, stabilisers): Adam with the gradient
//! clipped to L2 norm `grad_clip` per parameter tensor, and the learning-rate schedule.

use crate::config::TrainConfig;
use crate::nets::values;
use burn::grad_clipping::GradientClippingConfig;
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;

/// Adam with fresh moments and the config's gradient clipping.
pub(super) fn adam(c: &TrainConfig) -> ModuleOptimizer {
    AdamConfig::new()
        .with_grad_clipping(Some(GradientClippingConfig::Norm(c.grad_clip)))
        .init()
}

/// One optimiser step down the gradient of `loss` at learning rate `lr`: the updated model
/// and the loss value.
pub(super) fn descend<M: Module>(
    optim: &mut ModuleOptimizer,
    model: M,
    loss: Tensor<1>,
    lr: f64,
) -> (M, f64) {
    let value = values(loss.clone())[0] as f64;
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    (optim.step(lr, model, grads), value)
}

/// The learning rate at `step` of `steps`: linear warm-up over the first 2 % of the steps,
/// then cosine decay from `base` to 10 % of it.
pub(super) fn cosine_lr(base: f64, step: usize, steps: usize) -> f64 {
    let warm = (steps / 50).max(1);
    if step < warm {
        return base * (step + 1) as f64 / warm as f64;
    }
    let t = (step - warm) as f64 / (steps - warm).max(1) as f64;
    base * (0.1 + 0.9 * 0.5 * (1.0 + (std::f64::consts::PI * t).cos()))
}

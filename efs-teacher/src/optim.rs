//! The optimiser steps both training algorithms use: Adam with PyTorch's defaults, a step
//! with global gradient-norm clipping, and the Huber loss.

use candle_core::Tensor;
use candle_nn::{AdamW, Optimizer as _, ParamsAdamW};

/// Mean Huber loss (δ = 1) of `diff`: 0.5·min(|d|, 1)² + (|d| − min(|d|, 1)).
pub(crate) fn huber(diff: &Tensor) -> candle_core::Result<Tensor> {
    let a = diff.abs()?;
    let m = a.clamp(0f32, 1f32)?;
    ((m.sqr()? * 0.5)? + (a - m)?)?.mean_all()
}

/// Computes gradients of `loss`, clips their global norm to `max_norm` and applies `opt`.
/// Returns the norm before clipping.
pub(crate) fn clipped_step(
    loss: &Tensor,
    vars: &[candle_core::Var],
    opt: &mut AdamW,
    max_norm: f64,
) -> candle_core::Result<f64> {
    let mut grads = loss.backward()?;
    let mut sq = 0f64;
    for v in vars {
        if let Some(g) = grads.get(v.as_tensor()) {
            sq += f64::from(g.sqr()?.sum_all()?.to_scalar::<f32>()?);
        }
    }
    let norm = sq.sqrt();
    if max_norm > 0.0 && norm > max_norm {
        let s = max_norm / (norm + 1e-6);
        for v in vars {
            if let Some(g) = grads.remove(v.as_tensor()) {
                grads.insert(v.as_tensor(), (g * s)?);
            }
        }
    }
    opt.step(&grads)?;
    Ok(norm)
}

/// Adam with PyTorch's defaults (β = (0.9, 0.999), ε = 1e-8, no weight decay).
pub(crate) fn adam(vars: Vec<candle_core::Var>, lr: f64) -> candle_core::Result<AdamW> {
    AdamW::new(
        vars,
        ParamsAdamW {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        },
    )
}

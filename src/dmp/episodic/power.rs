//! PoWER-style reward-weighted averaging (Kober & Peters 2009; PI^BB, Stulp & Sigaud 2012): a
//! black-box reference. Parameter perturbations are rolled out without noise and averaged with
//! weights `exp(h (R − R_max) / (R_max − R_min))`, h the temperature.

use super::{EpisodicTask, perturbed_returns};
use crate::dmp::DmpError;

/// The reward-weighted average of `perturbations` (each a Δθ added to `theta`, rolled out
/// without noise, in parallel) at temperature `temperature` (larger: greedier). Returns the
/// step Δθ.
///
/// Errors: the task's.
pub fn power_step(
    task: &dyn EpisodicTask,
    theta: &[f64],
    perturbations: &[Vec<f64>],
    temperature: f64,
) -> Result<Vec<f64>, DmpError> {
    let n = theta.len();
    let returns = perturbed_returns(task, theta, perturbations)?;
    let (lo, hi) = returns
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
            (a.min(*r), b.max(*r))
        });
    let span = (hi - lo).max(1e-300);
    let weights: Vec<f64> = returns
        .iter()
        .map(|r| (temperature * (r - hi) / span).exp())
        .collect();
    let total: f64 = weights.iter().sum();
    Ok((0..n)
        .map(|i| {
            perturbations
                .iter()
                .zip(&weights)
                .map(|(d, w)| d[i] * w)
                .sum::<f64>()
                / total
        })
        .collect())
}

//! Finite-difference policy gradients (Peters & Schaal 2008 §3.1): noiseless rollouts at
//! perturbed parameters, the gradient by least squares on the perturbations.

use super::enac::regression_with_offset;
use super::{EpisodicTask, perturbed_returns};
use crate::dmp::DmpError;

/// The finite-difference gradient of the noiseless return at `theta` from the rollouts at
/// `theta + Δθ_i` (one per perturbation, in parallel): least squares
/// `[ΔΘ 1] [g; J_ref] ≈ J` (the offset column estimates the return at θ; ridge
/// `ridge × trace / n` on the g block).
///
/// Errors: the task's; [`DmpError::Invalid`] if the regression is singular (fewer than n + 1
/// independent perturbations).
pub fn fd_gradient(
    task: &dyn EpisodicTask,
    theta: &[f64],
    perturbations: &[Vec<f64>],
    ridge: f64,
) -> Result<Vec<f64>, DmpError> {
    let returns = perturbed_returns(task, theta, perturbations)?;
    regression_with_offset(perturbations, &returns, ridge)
        .map(|(g, _)| g)
        .ok_or_else(|| DmpError::Invalid("FD regression is singular".into()))
}

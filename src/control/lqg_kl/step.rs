//! [`step`]: the dual search over η for the KL bound, and the step-size rule
//! ([`step_multiplier`]).

use super::affine::Affine;
use super::backward::{Relative, backward_relative, check};
use super::forward::kl_affine;
use super::{LqgKlError, LqgKlOutcome, LqgKlSettings, LqgKlStatus, QuadraticCost};
use crate::control::dynamics::LinearGaussianDynamics;
use crate::control::tvlg::LinearGaussianController;

/// The KL-constrained step: the dual search on η for a controller within `kl_target` of
/// `reference` that minimizes the expected cost.
///
/// Errors: [`LqgKlError::Settings`], [`LqgKlError::Dimension`], [`LqgKlError::Diverged`].
pub fn step(
    dynamics: &LinearGaussianDynamics,
    cost: &QuadraticCost,
    reference: &LinearGaussianController,
    settings: &LqgKlSettings,
) -> Result<LqgKlOutcome, LqgKlError> {
    settings.validate()?;
    let shape = reference.shape();
    let reference = &Affine::of(reference)?;
    check(dynamics, cost, reference)?;
    let target = settings.kl_target;
    let problem = Relative::new(dynamics, cost, Some(reference));
    let (mut eta_min, mut eta_max) = (1e-8_f64, 1e16_f64);
    let mut eta = settings.eta_initial.clamp(eta_min, eta_max);
    let mut last = None;
    for iteration in 1..=settings.max_iterations {
        let (controller, used) = backward_relative(&problem, reference, eta)?;
        eta = used;
        let kl = kl_affine(&controller, reference, dynamics);
        let con = kl - target;
        if con.abs() < settings.tolerance * target {
            return Ok(LqgKlOutcome {
                controller: controller.to_controller(&shape)?,
                eta,
                kl,
                iterations: iteration,
                status: LqgKlStatus::Converged,
            });
        }
        if con < 0.0 {
            eta_max = eta;
            eta = (eta_min * eta_max).sqrt().max(0.1 * eta_max);
        } else {
            eta_min = eta;
            eta = (eta_min * eta_max).sqrt().min(10.0 * eta_min);
        }
        last = Some((controller, used, kl, iteration));
    }
    let (controller, eta, kl, iterations) = last.expect("at least one iteration");
    Ok(LqgKlOutcome {
        controller: controller.to_controller(&shape)?,
        eta,
        kl,
        iterations,
        status: if kl > target {
            LqgKlStatus::KlTooHigh
        } else {
            LqgKlStatus::KlTooLow
        },
    })
}

/// The step-size rule: from the predicted and the actual improvement of the last step (both
/// under the previous fit, Laplace estimates), the new multiplier of the KL step,
/// `clip(mult · clip(I_pred / (2 max(1e-4, I_pred − I_act)), 0.1, 5), min, max)`.
pub fn step_multiplier(
    multiplier: f64,
    predicted: f64,
    actual: f64,
    min_multiplier: f64,
    max_multiplier: f64,
) -> f64 {
    let ratio = predicted / (2.0 * (predicted - actual).max(1e-4));
    let ratio = if ratio.is_finite() {
        ratio.clamp(0.1, 5.0)
    } else {
        1.0
    };
    (multiplier * ratio).clamp(min_multiplier, max_multiplier)
}

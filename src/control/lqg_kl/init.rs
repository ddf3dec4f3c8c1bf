//! [`lqr`]: the finite-horizon maximum-entropy LQR of linear-Gaussian dynamics and a quadratic
//! cost (the LQG-KL backward pass without a reference), over which guided policy search builds
//! its starting controllers (`learn::gps::init`).

use super::affine::Affine;
use super::backward::{Relative, backward_once, check};
use super::{LqgKlError, QuadraticCost};
use crate::control::dynamics::LinearGaussianDynamics;
use crate::control::tvlg::{LinearGaussianController, Shape};

/// The finite-horizon maximum-entropy LQR of `dynamics` and `cost`: the backward pass without
/// a reference (Σ_t = Q_uu⁻¹), in the affine form of `shape`.
///
/// Errors: [`LqgKlError::Dimension`] (also for a `shape` of other sizes than the dynamics');
/// [`LqgKlError::Diverged`] if a Q_uu is not positive definite.
pub fn lqr(
    dynamics: &LinearGaussianDynamics,
    cost: &QuadraticCost,
    shape: &Shape,
) -> Result<LinearGaussianController, LqgKlError> {
    let (dx, du) = (dynamics.dx, dynamics.du);
    let steps = cost.hessian.len();
    check(dynamics, cost, &Affine::initial(dx, du, steps, 1.0))?;
    backward_once(&Relative::new(dynamics, cost, None), 1.0)
        .map_err(|step| LqgKlError::Diverged { step })?
        .to_controller(shape)
}

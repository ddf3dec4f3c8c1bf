//! The forward pass of the LQG-KL step under fitted dynamics: the state marginals
//! ([`forward`]), the expected cost ([`expected_cost`]) and the KL divergence to the reference
//! ([`kl_divergence`]).

use nalgebra::{DMatrix, DVector};

use super::affine::Affine;
use super::{LqgKlError, QuadraticCost};
use crate::control::dynamics::LinearGaussianDynamics;
use crate::control::tvlg::LinearGaussianController;

/// Per step, the mean μ_z and the covariance Σ_z of z = [x; u].
pub type Marginals = Vec<(DVector<f64>, DMatrix<f64>)>;

/// State–action marginals of a controller under the dynamics: per step, μ_z and Σ_z (on
/// z = [x; u], x = [qpos; qvel; act]).
///
/// Errors: [`LqgKlError::Dimension`] for a controller without an absolute linear form (nq ≠
/// nv).
pub fn forward(
    controller: &LinearGaussianController,
    dynamics: &LinearGaussianDynamics,
) -> Result<Marginals, LqgKlError> {
    Ok(forward_affine(&Affine::of(controller)?, dynamics))
}

pub(super) fn forward_affine(controller: &Affine, dynamics: &LinearGaussianDynamics) -> Marginals {
    let (dx, du) = (dynamics.dx, dynamics.du);
    let mut mu_x = dynamics.x0_mean.clone();
    let mut sigma_x = dynamics.x0_cov.clone();
    let mut out = Vec::with_capacity(controller.steps());
    for t in 0..controller.steps() {
        let k = &controller.gain[t];
        let mut mu = DVector::zeros(dx + du);
        mu.rows_mut(0, dx).copy_from(&mu_x);
        mu.rows_mut(dx, du)
            .copy_from(&(k * &mu_x + &controller.bias[t]));
        let mut sigma = DMatrix::zeros(dx + du, dx + du);
        let sx_kt = &sigma_x * k.transpose();
        sigma.view_mut((0, 0), (dx, dx)).copy_from(&sigma_x);
        sigma.view_mut((0, dx), (dx, du)).copy_from(&sx_kt);
        sigma
            .view_mut((dx, 0), (du, dx))
            .copy_from(&sx_kt.transpose());
        sigma
            .view_mut((dx, dx), (du, du))
            .copy_from(&(k * &sx_kt + &controller.cov[t]));
        if t + 1 < controller.steps() {
            let f = &dynamics.fm[t];
            mu_x = f * &mu + &dynamics.fv[t];
            sigma_x = f * &sigma * f.transpose() + &dynamics.cov[t];
            sigma_x = (&sigma_x + sigma_x.transpose()) * 0.5;
        }
        out.push((mu, sigma));
    }
    out
}

/// The Laplace estimate of a controller's expected cost: Σ_t c0 + ½ tr(C Σ_z) + ½ μ_zᵀ C μ_z
/// + cᵀ μ_z under the forward pass.
///
/// Errors: as [`forward`].
pub fn expected_cost(
    controller: &LinearGaussianController,
    dynamics: &LinearGaussianDynamics,
    cost: &QuadraticCost,
) -> Result<f64, LqgKlError> {
    Ok(expected_cost_affine(
        &Affine::of(controller)?,
        dynamics,
        cost,
    ))
}

pub(super) fn expected_cost_affine(
    controller: &Affine,
    dynamics: &LinearGaussianDynamics,
    cost: &QuadraticCost,
) -> f64 {
    forward_affine(controller, dynamics)
        .iter()
        .enumerate()
        .map(|(t, (mu, sigma))| {
            let c = &cost.hessian[t];
            cost.constant[t]
                + 0.5 * (c * sigma).trace()
                + 0.5 * mu.dot(&(c * mu))
                + cost.gradient[t].dot(mu)
        })
        .sum()
}

/// KL(p ‖ p̄) summed over steps under p's state marginals (each step clamped at 0; infinite
/// where a Σ is not positive definite).
///
/// Errors: as [`forward`].
pub fn kl_divergence(
    new: &LinearGaussianController,
    old: &LinearGaussianController,
    dynamics: &LinearGaussianDynamics,
) -> Result<f64, LqgKlError> {
    Ok(kl_affine(&Affine::of(new)?, &Affine::of(old)?, dynamics))
}

pub(super) fn kl_affine(new: &Affine, old: &Affine, dynamics: &LinearGaussianDynamics) -> f64 {
    let dx = dynamics.dx;
    let du = dynamics.du;
    forward_affine(new, dynamics)
        .iter()
        .enumerate()
        .map(|(t, (mu, sigma))| {
            let mu_x = mu.rows(0, dx);
            let sigma_x = sigma.view((0, 0), (dx, dx));
            let old_chol = old.cov[t].clone().cholesky();
            let new_chol = new.cov[t].clone().cholesky();
            let (Some(oc), Some(nc)) = (old_chol, new_chol) else {
                return f64::INFINITY;
            };
            let p_old = oc.inverse();
            let log_det = |l: &DMatrix<f64>| 2.0 * l.diagonal().iter().map(|d| d.ln()).sum::<f64>();
            let dk = &new.gain[t] - &old.gain[t];
            let db = &new.bias[t] - &old.bias[t];
            let mean_diff = &dk * mu_x + db;
            let kl = 0.5
                * ((&p_old * &new.cov[t]).trace() - du as f64 + log_det(&oc.l())
                    - log_det(&nc.l())
                    + mean_diff.dot(&(&p_old * &mean_diff))
                    + (dk.transpose() * &p_old * &dk * sigma_x).trace());
            kl.max(0.0)
        })
        .sum()
}

/// The spectral radius of the closed loop of `controller` under `dynamics` at each step but
/// the last (which has no successor): the largest |λ| of A_t = F_x,t + F_u,t K_t. Above 1 at
/// many steps, the Laplace estimates (which propagate the state's mean and covariance through
/// these matrices) grow geometrically along the horizon.
///
/// Errors: as [`forward`].
pub fn closed_loop_radius(
    controller: &LinearGaussianController,
    dynamics: &LinearGaussianDynamics,
) -> Result<Vec<f64>, LqgKlError> {
    let affine = Affine::of(controller)?;
    let (dx, du) = (dynamics.dx, dynamics.du);
    Ok((0..affine.steps().saturating_sub(1).min(dynamics.fm.len()))
        .map(|t| {
            let f = &dynamics.fm[t];
            let a = f.view((0, 0), (dx, dx)) + f.view((0, dx), (dx, du)) * &affine.gain[t];
            a.complex_eigenvalues()
                .iter()
                .map(|l| l.norm())
                .fold(0.0, f64::max)
        })
        .collect())
}

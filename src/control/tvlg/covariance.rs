//! [`Covariance`]: the two forms of a controller's Σ_t, and the [`NoiseFactors`] that sample
//! from it.

use super::ControllerError;
use super::controller::solve_lower_transposed;

/// The action covariance Σ_t of every knot, in one of two forms (both T × nu × nu row-major).
/// In a controller file the form shows by its fields: `quu_cholesky` and `covariance_scale`,
/// or `covariance`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(untagged)]
pub enum Covariance {
    /// iLQG's: Σ_t = covariance_scale · Quu_t⁻¹, from the lower Cholesky factors L_t of the
    /// regularized control Hessian (Quu = L Lᵀ). Sampling adds `√scale · L⁻ᵀ ε`.
    Precision {
        /// Lower Cholesky factors of the regularized Quu (T × nu × nu).
        quu_cholesky: Vec<f64>,
        /// The scale s ≥ 0 of Σ = s · Quu⁻¹.
        covariance_scale: f64,
    },
    /// Σ_t itself (guided policy search's controllers), symmetric positive definite.
    /// Sampling adds `L ε` with L the lower Cholesky factor of Σ_t.
    Full {
        /// Σ_t (T × nu × nu).
        covariance: Vec<f64>,
    },
}

impl Covariance {
    /// The stored values (for the length and finiteness checks).
    pub(super) fn values(&self) -> &[f64] {
        match self {
            Covariance::Precision { quu_cholesky, .. } => quu_cholesky,
            Covariance::Full { covariance } => covariance,
        }
    }

    /// Σ_t (nu × nu row-major) at knot `t` of controls of dimension `nu` (`t` in range).
    pub fn at(&self, t: usize, nu: usize) -> Vec<f64> {
        let block = t * nu * nu..(t + 1) * nu * nu;
        match self {
            Covariance::Full { covariance } => covariance[block].to_vec(),
            Covariance::Precision {
                quu_cholesky,
                covariance_scale,
            } => {
                let l = &quu_cholesky[block];
                // Σ = s · L⁻ᵀ L⁻¹: columns of L⁻ᵀ by back substitution of unit vectors.
                let mut inv_t = vec![0.0; nu * nu]; // column j holds L⁻ᵀ e_j
                for j in 0..nu {
                    let mut y = vec![0.0; nu];
                    y[j] = 1.0;
                    solve_lower_transposed(l, nu, &mut y);
                    for i in 0..nu {
                        inv_t[i * nu + j] = y[i];
                    }
                }
                let mut cov = vec![0.0; nu * nu];
                for a in 0..nu {
                    for b in 0..nu {
                        cov[a * nu + b] = covariance_scale
                            * (0..nu)
                                .map(|k| inv_t[a * nu + k] * inv_t[b * nu + k])
                                .sum::<f64>();
                    }
                }
                cov
            }
        }
    }

    /// The factors [`super::LinearGaussianController::sample_with`] draws with, made once
    /// for many samples (nothing to make for the precision form).
    ///
    /// Errors: [`ControllerError::NotPositiveDefinite`] for a Σ_t without a Cholesky factor.
    pub fn noise_factors(&self, nu: usize) -> Result<NoiseFactors, ControllerError> {
        match self {
            Covariance::Precision { .. } => Ok(NoiseFactors(Vec::new())),
            Covariance::Full { covariance } => {
                let mut out = Vec::with_capacity(covariance.len());
                for (t, block) in covariance.chunks(nu * nu.max(1)).enumerate() {
                    let l = nalgebra::DMatrix::from_row_slice(nu, nu, block)
                        .cholesky()
                        .ok_or(ControllerError::NotPositiveDefinite {
                            what: "Σ", knot: t
                        })?
                        .l();
                    for i in 0..nu {
                        out.extend(l.row(i).iter().copied());
                    }
                }
                Ok(NoiseFactors(out))
            }
        }
    }
}

/// What [`super::LinearGaussianController::sample_with`] needs beside the controller: for
/// the full form the lower Cholesky factors of every Σ_t (T × nu × nu row-major), for the
/// precision form nothing (it solves with Quu's own factors).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NoiseFactors(pub(super) Vec<f64>);

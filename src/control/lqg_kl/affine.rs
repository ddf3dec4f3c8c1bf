//! [`Affine`]: the working form of the LQG-KL step's controllers (K_t, k_t, Σ_t as
//! matrices, absolute coordinates), converted from and to the one controller type
//! [`LinearGaussianController`] at the step's boundary, exactly (the affine form stores
//! x̄ = 0 and ū = k).

use nalgebra::{DMatrix, DVector};

use super::LqgKlError;
use crate::control::tvlg::{LinearGaussianController, Shape};

/// A time-varying linear-Gaussian controller in absolute form: u_t ~ N(K_t x_t + k_t, Σ_t).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Affine {
    /// K_t (du × dx).
    pub(super) gain: Vec<DMatrix<f64>>,
    /// k_t (du).
    pub(super) bias: Vec<DVector<f64>>,
    /// Σ_t (du × du), positive definite.
    pub(super) cov: Vec<DMatrix<f64>>,
}

impl Affine {
    /// Zero gains, zero bias and covariance `variance`·I over `steps` steps.
    pub(super) fn initial(dx: usize, du: usize, steps: usize, variance: f64) -> Affine {
        Affine {
            gain: vec![DMatrix::zeros(du, dx); steps],
            bias: vec![DVector::zeros(du); steps],
            cov: vec![DMatrix::identity(du, du) * variance; steps],
        }
    }

    /// Time steps.
    pub(super) fn steps(&self) -> usize {
        self.gain.len()
    }

    /// The affine form of `c` (an exact copy for a controller in the affine form).
    ///
    /// Errors: [`LqgKlError::Dimension`] for nq ≠ nv (no absolute linear form).
    pub(super) fn of(c: &LinearGaussianController) -> Result<Affine, LqgKlError> {
        let t = c.horizon;
        Ok(Affine {
            bias: (0..t)
                .map(|t| c.affine_bias(t))
                .collect::<Result<_, _>>()
                .map_err(|e| LqgKlError::Dimension(e.to_string()))?,
            gain: (0..t).map(|t| c.gain_matrix(t)).collect(),
            cov: (0..t).map(|t| c.covariance_matrix(t)).collect(),
        })
    }

    /// The controller of `shape` in the affine form with these knots.
    ///
    /// Errors: [`LqgKlError::Dimension`] for knots that do not fit `shape`.
    pub(super) fn to_controller(
        &self,
        shape: &Shape,
    ) -> Result<LinearGaussianController, LqgKlError> {
        LinearGaussianController::affine(shape, &self.gain, &self.bias, &self.cov)
            .map_err(|e| LqgKlError::Dimension(e.to_string()))
    }
}

//! [`GaussianController`]: the time-varying linear-Gaussian controller of the LQG-KL step, in
//! absolute form.

use nalgebra::{DMatrix, DVector};

use super::LqgKlError;

/// A time-varying linear-Gaussian controller in absolute form: u_t ~ N(K_t x_t + k_t, Σ_t).
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianController {
    /// K_t (du × dx).
    pub gain: Vec<DMatrix<f64>>,
    /// k_t (du).
    pub bias: Vec<DVector<f64>>,
    /// Σ_t (du × du), positive definite.
    pub cov: Vec<DMatrix<f64>>,
}

impl GaussianController {
    /// Zero gains, zero bias and covariance `variance`·I over `steps` steps.
    pub fn initial(dx: usize, du: usize, steps: usize, variance: f64) -> GaussianController {
        GaussianController {
            gain: vec![DMatrix::zeros(du, dx); steps],
            bias: vec![DVector::zeros(du); steps],
            cov: vec![DMatrix::identity(du, du) * variance; steps],
        }
    }

    /// Time steps.
    pub fn steps(&self) -> usize {
        self.gain.len()
    }

    /// The lower Cholesky factors L_t of the covariances (Σ_t = L_t L_tᵀ), for
    /// [`GaussianController::act_with`] over many samples.
    ///
    /// Errors: [`LqgKlError::NotPositiveDefinite`] for a Σ_t that is not positive definite.
    pub fn noise_factors(&self) -> Result<Vec<DMatrix<f64>>, LqgKlError> {
        self.cov
            .iter()
            .enumerate()
            .map(|(t, c)| {
                c.clone()
                    .cholesky()
                    .map(|l| l.l())
                    .ok_or(LqgKlError::NotPositiveDefinite {
                        what: "the controller's Σ",
                        step: t,
                    })
            })
            .collect()
    }

    /// The action at step `t` (clamped to the last step) for state `x` (dx) and
    /// standard-normal `noise` (du; zeros for the mean, or time-smoothed with
    /// [`crate::control::tvlg::smooth_noise`]): `K x + k + L ε`, with `factors` from
    /// [`GaussianController::noise_factors`].
    ///
    /// Errors: [`LqgKlError::Dimension`] for wrong lengths or an empty controller.
    pub fn act_with(
        &self,
        t: usize,
        x: &[f64],
        noise: &[f64],
        factors: &[DMatrix<f64>],
    ) -> Result<Vec<f64>, LqgKlError> {
        if self.steps() == 0 || factors.len() != self.steps() {
            return Err(LqgKlError::Dimension(format!(
                "a controller of {} steps with {} noise factors",
                self.steps(),
                factors.len()
            )));
        }
        let t = t.min(self.steps() - 1);
        let (du, dx) = self.gain[t].shape();
        if x.len() != dx || noise.len() != du {
            return Err(LqgKlError::Dimension(format!(
                "a state of {} and noise of {} values; the controller takes {dx} and {du}",
                x.len(),
                noise.len()
            )));
        }
        let u = &self.gain[t] * DVector::from_column_slice(x)
            + &self.bias[t]
            + &factors[t] * DVector::from_column_slice(noise);
        Ok(u.iter().copied().collect())
    }

    /// [`GaussianController::act_with`] for one call (factors Σ_t itself).
    ///
    /// Errors: as [`GaussianController::act_with`] and [`GaussianController::noise_factors`].
    pub fn act(&self, t: usize, x: &[f64], noise: &[f64]) -> Result<Vec<f64>, LqgKlError> {
        self.act_with(t, x, noise, &self.noise_factors()?)
    }

    /// The absolute form of an iLQG plan's controller (`ū + K (x − x̄)`, Σ its covariance),
    /// on the state x = [qpos; qvel; act]: valid for models whose positions are their own
    /// tangent (no free or ball joints: nq = nv).
    ///
    /// Errors: [`LqgKlError::Dimension`] for nq ≠ nv.
    pub fn from_tvlg(
        c: &crate::control::tvlg::LinearGaussianController,
    ) -> Result<GaussianController, LqgKlError> {
        if c.nq != c.nv {
            return Err(LqgKlError::Dimension(format!(
                "nq {} ≠ nv {}: quaternion joints have no absolute linear form",
                c.nq, c.nv
            )));
        }
        let (nq, nv, na, nu) = (c.nq, c.nv, c.na, c.nu);
        let nx = 2 * nv + na;
        let mut out = GaussianController::initial(nx, nu, c.horizon, 1.0);
        for t in 0..c.horizon {
            let k = DMatrix::from_row_slice(nu, nx, &c.gains[t * nu * nx..(t + 1) * nu * nx]);
            let nominal = DVector::from_iterator(
                nx,
                c.qpos[t * nq..(t + 1) * nq]
                    .iter()
                    .chain(&c.qvel[t * nv..(t + 1) * nv])
                    .chain(&c.act[t * na..(t + 1) * na])
                    .copied(),
            );
            let ubar = DVector::from_column_slice(&c.ctrl[t * nu..(t + 1) * nu]);
            out.bias[t] = ubar - &k * nominal;
            out.gain[t] = k;
            out.cov[t] = DMatrix::from_row_slice(nu, nu, &c.covariance(t));
        }
        Ok(out)
    }
}

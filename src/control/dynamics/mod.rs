//! Fitted dynamics for guided policy search with unknown dynamics: a time-varying
//! linear-Gaussian model `x_{t+1} ~ N(F_t [x_t; u_t] + f_t, W_t)` regressed per time step from
//! sampled trajectories, optionally under a normal-inverse-Wishart prior from a Gaussian
//! mixture over recent transitions ([`prior`]), and the initial-state distribution.
//!
//! Levine & Abbeel, "Learning Neural Network Policies with Guided Policy Search under Unknown
//! Dynamics" (NIPS 2014); Levine, Finn et al., "End-to-End Training of Deep Visuomotor
//! Policies" (JMLR 2016, appendix A.3).
//!
//! ```text
//! per step t, samples i = 1..N:  y_i = [x_t; u_t; x_{t+1}],  μ̂ = mean y_i,  S = (1/N) Σ (y_i − μ̂)(y_i − μ̂)ᵀ
//! with a prior (μ0, Φ, m, n0):   Σ = [N S + Φ + (N m / (N + m)) (μ̂ − μ0)(μ̂ − μ0)ᵀ] / (N + n0)
//! without:                       Σ = S
//! ridge:                         Σ_xu,xu += λ I             (a proper diagonal ridge; cbfinn/gps adds
//!                                                            λ to every entry of that block)
//! conditioning:                  F_t = Σ_x',xu Σ_xu,xu⁻¹,  f_t = μ̂_x' − F_t μ̂_xu,
//!                                W_t = Σ_x'x' − F_t Σ_xu,xu F_tᵀ   (symmetrized)
//! initial state:                 x0 ~ N(mean x_0, diag(max(var x_0, initial_state_var)))
//! ```
//! The mean is the empirical one (as the reference code: the prior shapes the covariance).

pub mod prior;

use nalgebra::{DMatrix, DVector};

pub use prior::{DynamicsPrior, GmmSettings, MixturePrior, NiwPrior};

/// What can go wrong when fitting dynamics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// Fewer than two trajectories (no covariance from one sample).
    #[error("dynamics fitting needs at least 2 trajectories, got {got}")]
    TooFewSamples {
        /// Trajectories given.
        got: usize,
    },
    /// The arrays do not fit the dimensions.
    #[error("samples: {what} has {got} values, expected {expected}")]
    Dimension {
        /// Which array.
        what: &'static str,
        /// Values expected.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// A state or action entry is NaN or infinite.
    #[error("samples: {what} holds a non-finite value at index {index}")]
    NonFinite {
        /// Which array.
        what: &'static str,
        /// The flat index.
        index: usize,
    },
    /// The regression's [x, u] covariance is not positive definite even with the ridge
    /// (a ridge of 0 and degenerate samples).
    #[error("time step {step}: the [x, u] covariance is not positive definite (ridge {ridge})")]
    NotPositiveDefinite {
        /// The time step.
        step: usize,
        /// The ridge used.
        ridge: f64,
    },
    /// A setting out of range.
    #[error("dynamics settings: {0}")]
    Settings(String),
}

/// Sampled trajectories: `n` trajectories of `steps` time steps, states of `dx` and actions of
/// `du` entries, row-major (trajectory, step, entry).
#[derive(Debug, Clone, Copy)]
pub struct Samples<'a> {
    /// State dimension.
    pub dx: usize,
    /// Action dimension.
    pub du: usize,
    /// Time steps per trajectory (states x_0..x_{T−1}, actions u_0..u_{T−1}).
    pub steps: usize,
    /// n × steps × dx states.
    pub x: &'a [f64],
    /// n × steps × du actions.
    pub u: &'a [f64],
}

impl Samples<'_> {
    /// Trajectories held.
    pub fn count(&self) -> usize {
        self.x.len() / (self.steps * self.dx).max(1)
    }

    /// Checks lengths and finiteness.
    ///
    /// Errors: [`DynamicsError::Dimension`], [`DynamicsError::NonFinite`].
    pub fn check(&self) -> Result<(), DynamicsError> {
        let n = self.count();
        let checks = [
            ("x", n * self.steps * self.dx, self.x),
            ("u", n * self.steps * self.du, self.u),
        ];
        for (what, expected, values) in checks {
            if values.len() != expected || self.dx == 0 || self.steps < 2 {
                return Err(DynamicsError::Dimension {
                    what,
                    expected: expected.max(1),
                    got: values.len(),
                });
            }
            if let Some(index) = values.iter().position(|v| !v.is_finite()) {
                return Err(DynamicsError::NonFinite { what, index });
            }
        }
        Ok(())
    }

    /// The transition point y = [x_t; u_t; x_{t+1}] of trajectory `i` at step `t` (< steps − 1).
    pub fn transition(&self, i: usize, t: usize) -> DVector<f64> {
        let (dx, du, s) = (self.dx, self.du, self.steps);
        let x = &self.x[(i * s + t) * dx..(i * s + t + 1) * dx];
        let u = &self.u[(i * s + t) * du..(i * s + t + 1) * du];
        let next = &self.x[(i * s + t + 1) * dx..(i * s + t + 2) * dx];
        DVector::from_iterator(2 * dx + du, x.iter().chain(u).chain(next).copied())
    }

    /// Every transition point of step `t`, one per trajectory.
    pub fn transitions_at(&self, t: usize) -> Vec<DVector<f64>> {
        (0..self.count()).map(|i| self.transition(i, t)).collect()
    }
}

/// Settings of [`fit`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FitSettings {
    /// Ridge λ added to the diagonal of the [x, u] covariance (default 1e-6; ≥ 0).
    pub ridge: f64,
    /// Floor of the initial state's variance per entry (default 1e-6; > 0).
    pub initial_state_var: f64,
}

impl Default for FitSettings {
    fn default() -> Self {
        FitSettings {
            ridge: 1e-6,
            initial_state_var: 1e-6,
        }
    }
}

impl FitSettings {
    /// Errors: [`DynamicsError::Settings`] for a negative or non-finite ridge or a
    /// non-positive variance floor.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(DynamicsError::Settings(format!(
                "ridge {} (expected a finite value ≥ 0)",
                self.ridge
            )));
        }
        if !(self.initial_state_var.is_finite() && self.initial_state_var > 0.0) {
            return Err(DynamicsError::Settings(format!(
                "initial_state_var {} (expected a finite value > 0)",
                self.initial_state_var
            )));
        }
        Ok(())
    }
}

/// A time-varying linear-Gaussian dynamics model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LinearGaussianDynamics {
    /// State dimension.
    pub dx: usize,
    /// Action dimension.
    pub du: usize,
    /// F_t (dx × (dx + du)) for t = 0..steps − 2 (the last step has no successor: zero).
    pub fm: Vec<DMatrix<f64>>,
    /// f_t (dx).
    pub fv: Vec<DVector<f64>>,
    /// W_t (dx × dx), the noise covariance.
    pub cov: Vec<DMatrix<f64>>,
    /// Mean of x_0.
    pub x0_mean: DVector<f64>,
    /// Covariance of x_0 (diagonal).
    pub x0_cov: DMatrix<f64>,
}

impl LinearGaussianDynamics {
    /// The same step `f` (dx × (dx + du)) and noise covariance `noise` (dx × dx) at every one
    /// of `steps` time steps (the last step's F is zero: it has no successor; f_t = 0), from
    /// x_0 ~ N(`x0_mean`, `x0_cov`). Panics if `f` has fewer columns than rows (du < 0).
    pub fn time_invariant(
        f: &DMatrix<f64>,
        noise: &DMatrix<f64>,
        x0_mean: DVector<f64>,
        x0_cov: DMatrix<f64>,
        steps: usize,
    ) -> LinearGaussianDynamics {
        let (dx, dz) = f.shape();
        assert!(dz >= dx, "F of {dx} × {dz}: it needs dx + du ≥ dx columns");
        let mut fm = vec![f.clone(); steps];
        if let Some(last) = fm.last_mut() {
            *last = DMatrix::zeros(dx, dz);
        }
        LinearGaussianDynamics {
            dx,
            du: dz - dx,
            fm,
            fv: vec![DVector::zeros(dx); steps],
            cov: vec![noise.clone(); steps],
            x0_mean,
            x0_cov,
        }
    }

    /// The predicted mean of x_{t+1} from (x_t, u_t).
    pub fn predict(&self, t: usize, x: &[f64], u: &[f64]) -> DVector<f64> {
        let xu = DVector::from_iterator(self.dx + self.du, x.iter().chain(u).copied());
        &self.fm[t] * xu + &self.fv[t]
    }
}

/// One step's (F_t, f_t, W_t).
type StepFit = (DMatrix<f64>, DVector<f64>, DMatrix<f64>);

/// The linear-Gaussian regression of the last `d_out` entries of `points` on their first
/// `d_in` (y = [a; b], b ~ N(F a + f, W)): the empirical moments, the prior's covariance if
/// any (the module's formula), `ridge` on the diagonal of the a-block, the conditioning. One
/// time step of [`fit`] (a = [x_t; u_t], b = x_{t+1}), and of a policy's linearization
/// (a = x_t, b = the policy's mean action).
///
/// Errors: [`DynamicsError::Dimension`] for no points or points of another length than
/// `d_in + d_out`; [`DynamicsError::NotPositiveDefinite`] (naming `step`) when the a-block is
/// not positive definite even with the ridge.
pub fn regress(
    points: &[DVector<f64>],
    d_in: usize,
    d_out: usize,
    prior: Option<&NiwPrior>,
    ridge: f64,
    step: usize,
) -> Result<StepFit, DynamicsError> {
    let d = d_in + d_out;
    if let Some(bad) = points.iter().find(|p| p.len() != d) {
        return Err(DynamicsError::Dimension {
            what: "regression points",
            expected: d,
            got: bad.len(),
        });
    }
    if points.is_empty() {
        return Err(DynamicsError::TooFewSamples { got: 0 });
    }
    let n = points.len() as f64;
    let mean = points.iter().fold(DVector::zeros(d), |acc, p| acc + p) / n;
    let mut sigma = points.iter().fold(DMatrix::zeros(d, d), |acc, p| {
        let c = p - &mean;
        acc + &c * c.transpose()
    }) / n;
    if let Some(p) = prior {
        let diff = &mean - &p.mean;
        sigma =
            (&sigma * n + &p.phi + (&diff * diff.transpose()) * (n * p.m / (n + p.m))) / (n + p.n0);
    }
    sigma = (&sigma + sigma.transpose()) * 0.5;
    let xu = d_in;
    for i in 0..xu {
        sigma[(i, i)] += ridge;
    }
    let s_xuxu = sigma.view((0, 0), (xu, xu)).into_owned();
    let s_nxu = sigma.view((xu, 0), (d_out, xu)).into_owned();
    let s_nn = sigma.view((xu, xu), (d_out, d_out)).into_owned();
    let chol = s_xuxu
        .clone()
        .cholesky()
        .ok_or(DynamicsError::NotPositiveDefinite { step, ridge })?;
    // F = Σ_ba Σ_aa⁻¹  ⇔  Σ_aa Fᵀ = Σ_ab.
    let fm = chol.solve(&s_nxu.transpose()).transpose();
    let fv = mean.rows(xu, d_out) - &fm * mean.rows(0, xu);
    let w = &s_nn - &fm * &s_xuxu * fm.transpose();
    let w = (&w + w.transpose()) * 0.5;
    Ok((fm, fv, w))
}

/// Fits the dynamics of `samples` (at least 2 trajectories) per time step, under `prior` if
/// given (evaluated at each step's transitions), and the initial-state distribution.
///
/// Errors: [`DynamicsError::TooFewSamples`], the checks of [`Samples::check`] and
/// [`FitSettings::validate`], [`DynamicsError::NotPositiveDefinite`].
pub fn fit(
    samples: &Samples<'_>,
    prior: Option<&DynamicsPrior>,
    settings: &FitSettings,
) -> Result<LinearGaussianDynamics, DynamicsError> {
    settings.validate()?;
    samples.check()?;
    let n = samples.count();
    if n < 2 {
        return Err(DynamicsError::TooFewSamples { got: n });
    }
    let (dx, du, steps) = (samples.dx, samples.du, samples.steps);
    let mut out = LinearGaussianDynamics {
        dx,
        du,
        fm: Vec::with_capacity(steps),
        fv: Vec::with_capacity(steps),
        cov: Vec::with_capacity(steps),
        x0_mean: DVector::zeros(dx),
        x0_cov: DMatrix::zeros(dx, dx),
    };
    // One time step per task on the rayon pool (each fitted as alone: the same numbers on any
    // thread count), in order.
    use rayon::prelude::*;
    let fitted = (0..steps - 1)
        .into_par_iter()
        .map(|t| {
            let points = samples.transitions_at(t);
            let niw = prior.and_then(|p| p.evaluate(&points));
            regress(&points, dx + du, dx, niw.as_ref(), settings.ridge, t)
        })
        .collect::<Result<Vec<_>, _>>()?;
    for (fm, fv, w) in fitted {
        out.fm.push(fm);
        out.fv.push(fv);
        out.cov.push(w);
    }
    out.fm.push(DMatrix::zeros(dx, dx + du));
    out.fv.push(DVector::zeros(dx));
    out.cov.push(DMatrix::zeros(dx, dx));
    for i in 0..n {
        let x0 = &samples.x[i * steps * dx..(i * steps + 1) * dx];
        out.x0_mean += DVector::from_column_slice(x0);
    }
    out.x0_mean /= n as f64;
    for j in 0..dx {
        let var = (0..n)
            .map(|i| (samples.x[i * steps * dx + j] - out.x0_mean[j]).powi(2))
            .sum::<f64>()
            / n as f64;
        out.x0_cov[(j, j)] = var.max(settings.initial_state_var);
    }
    Ok(out)
}

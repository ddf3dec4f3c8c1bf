//! Time-varying linear-Gaussian controllers: what the optimal-control expert hands to learners.
//!
//! At knot t, `u ~ N(ū_t + K_t (x ⊖ x̄_t), Σ_t)` with `Σ_t = scale · Q̃uu,t⁻¹` (the regularized
//! control Hessian of the last backward pass), clamped to the control bounds. The state
//! difference is taken in tangent space (`dq` by `mj_differentiatePos`, then `qvel`, `act`).

use std::path::{Path, PathBuf};

use super::cost::Residual;
use super::ilqg::Ilqg;
use super::linalg::cholesky_in_place;
use crate::sim::{Model, SimError};

/// Errors of [`LinearGaussianController`].
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// Reading or writing the file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a controller (corrupt, truncated, another format).
    #[error("{path} is not a valid controller file: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// Inconsistent dimensions (in a file, or against a model or state).
    #[error("controller dimensions: {0}")]
    Dimension(String),
    /// A knot's Quu is not positive definite (no covariance).
    #[error("Quu at knot {0} is not positive definite")]
    NotPositiveDefinite(usize),
    /// The simulation layer rejected an input.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// A time-varying linear-Gaussian controller over T knots (row-major arrays, knot-major).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LinearGaussianController {
    /// Configuration dimension.
    pub nq: usize,
    /// Velocity dimension.
    pub nv: usize,
    /// Activation dimension.
    pub na: usize,
    /// Control dimension.
    pub nu: usize,
    /// Number of knots T.
    pub horizon: usize,
    /// Nominal configurations x̄ (T × nq).
    pub qpos: Vec<f64>,
    /// Nominal velocities (T × nv).
    pub qvel: Vec<f64>,
    /// Nominal activations (T × na).
    pub act: Vec<f64>,
    /// Nominal controls ū (T × nu).
    pub ctrl: Vec<f64>,
    /// Feedback gains K (T × nu × nx), on the tangent state (nx = 2·nv + na).
    pub gains: Vec<f64>,
    /// The last backward pass's feedforward step k (T × nu), for diagnostics: the nominal
    /// controls already include the accepted fraction of it.
    pub feedforward: Vec<f64>,
    /// Lower Cholesky factors of the regularized Quu (T × nu × nu).
    pub quu_cholesky: Vec<f64>,
    /// Σ = covariance_scale · Quu⁻¹.
    pub covariance_scale: f64,
    /// Control lower bounds (nu; −∞ for none, written as null in JSON).
    pub lower: Vec<Option<f64>>,
    /// Control upper bounds (nu).
    pub upper: Vec<Option<f64>>,
    /// Physics steps per control step the controller was planned for.
    pub substeps: usize,
}

impl LinearGaussianController {
    /// The controller of an iLQG solver's current nominal trajectory and last backward pass.
    ///
    /// Errors: [`ControllerError::NotPositiveDefinite`] if a knot's Quu has no Cholesky factor
    /// (cannot happen after a successful backward pass); [`ControllerError::Dimension`] for a
    /// negative or non-finite scale.
    pub fn from_ilqg<R: Residual, RT: Residual>(
        solver: &Ilqg<'_, R, RT>,
        covariance_scale: f64,
    ) -> Result<Self, ControllerError> {
        if !(covariance_scale.is_finite() && covariance_scale >= 0.0) {
            return Err(ControllerError::Dimension(format!(
                "covariance scale {covariance_scale}"
            )));
        }
        let problem = solver.problem();
        let s = problem.model.sizes();
        let (nq, nv, na, nu) = (s.nq, s.nv, s.na, s.nu);
        let horizon = problem.horizon;
        let nominal = solver.nominal();
        let mut quu_cholesky = solver.quu().to_vec();
        for t in 0..horizon {
            if !cholesky_in_place(&mut quu_cholesky[t * nu * nu..(t + 1) * nu * nu], nu) {
                return Err(ControllerError::NotPositiveDefinite(t));
            }
        }
        let (lower, upper) = super::problem::ctrl_bounds(problem.model);
        let finite = |v: f64| v.is_finite().then_some(v);
        Ok(LinearGaussianController {
            nq,
            nv,
            na,
            nu,
            horizon,
            qpos: nominal.states[..horizon]
                .iter()
                .flat_map(|x| x.qpos.iter().copied())
                .collect(),
            qvel: nominal.states[..horizon]
                .iter()
                .flat_map(|x| x.qvel.iter().copied())
                .collect(),
            act: nominal.states[..horizon]
                .iter()
                .flat_map(|x| x.act.iter().copied())
                .collect(),
            ctrl: nominal.ctrls.clone(),
            gains: solver.gains().to_vec(),
            feedforward: solver.feedforward().to_vec(),
            quu_cholesky,
            covariance_scale,
            lower: lower.into_iter().map(finite).collect(),
            upper: upper.into_iter().map(finite).collect(),
            substeps: problem.substeps,
        })
    }

    /// Tangent-state dimension.
    pub fn nx(&self) -> usize {
        2 * self.nv + self.na
    }

    fn check(&self) -> Result<(), ControllerError> {
        let (t, nu, nx) = (self.horizon, self.nu, self.nx());
        let lens = [
            ("qpos", self.qpos.len(), t * self.nq),
            ("qvel", self.qvel.len(), t * self.nv),
            ("act", self.act.len(), t * self.na),
            ("ctrl", self.ctrl.len(), t * nu),
            ("gains", self.gains.len(), t * nu * nx),
            ("feedforward", self.feedforward.len(), t * nu),
            ("quu_cholesky", self.quu_cholesky.len(), t * nu * nu),
            ("lower", self.lower.len(), nu),
            ("upper", self.upper.len(), nu),
        ];
        for (name, got, want) in lens {
            if got != want {
                return Err(ControllerError::Dimension(format!(
                    "{name} has {got} values, expected {want}"
                )));
            }
        }
        let all = self
            .qpos
            .iter()
            .chain(&self.qvel)
            .chain(&self.act)
            .chain(&self.ctrl)
            .chain(&self.gains)
            .chain(&self.quu_cholesky);
        if all.clone().any(|v| !v.is_finite()) || !self.covariance_scale.is_finite() {
            return Err(ControllerError::Dimension("non-finite values".to_string()));
        }
        Ok(())
    }

    /// Checks that the controller fits `model` (nq, nv, na, nu).
    pub fn check_model(&self, model: &Model) -> Result<(), ControllerError> {
        let s = model.sizes();
        if (s.nq, s.nv, s.na, s.nu) != (self.nq, self.nv, self.na, self.nu) {
            return Err(ControllerError::Dimension(format!(
                "controller is for nq={} nv={} na={} nu={}, the model has nq={} nv={} na={} nu={}",
                self.nq, self.nv, self.na, self.nu, s.nq, s.nv, s.na, s.nu
            )));
        }
        Ok(())
    }

    /// The deterministic action at knot `t` (clamped to `horizon − 1`) for the state
    /// `(qpos, qvel, act)`, written to `ctrl`: `clamp(ū + K (x ⊖ x̄))`.
    ///
    /// Errors: [`ControllerError::Dimension`] for slices of the wrong length.
    pub fn act(
        &self,
        model: &Model,
        t: usize,
        qpos: &[f64],
        qvel: &[f64],
        act: &[f64],
        ctrl: &mut [f64],
    ) -> Result<(), ControllerError> {
        self.mean(model, t, qpos, qvel, act, ctrl)?;
        self.clamp(ctrl);
        Ok(())
    }

    /// `ū + K (x ⊖ x̄)` without clamping (the mean of [`LinearGaussianController::sample`]).
    fn mean(
        &self,
        model: &Model,
        t: usize,
        qpos: &[f64],
        qvel: &[f64],
        act: &[f64],
        ctrl: &mut [f64],
    ) -> Result<(), ControllerError> {
        let (nq, nv, na, nu, nx) = (self.nq, self.nv, self.na, self.nu, self.nx());
        if qpos.len() != nq || qvel.len() != nv || act.len() != na || ctrl.len() != nu {
            return Err(ControllerError::Dimension(format!(
                "state/control lengths {}/{}/{}/{} for nq={nq} nv={nv} na={na} nu={nu}",
                qpos.len(),
                qvel.len(),
                act.len(),
                ctrl.len()
            )));
        }
        let t = t.min(self.horizon.saturating_sub(1));
        let mut dx = vec![0.0; nx];
        model.differentiate_pos(&mut dx[..nv], 1.0, &self.qpos[t * nq..(t + 1) * nq], qpos)?;
        for i in 0..nv {
            dx[nv + i] = qvel[i] - self.qvel[t * nv + i];
        }
        for i in 0..na {
            dx[2 * nv + i] = act[i] - self.act[t * na + i];
        }
        let gains = &self.gains[t * nu * nx..(t + 1) * nu * nx];
        for j in 0..nu {
            let fb: f64 = gains[j * nx..(j + 1) * nx]
                .iter()
                .zip(&dx)
                .map(|(k, d)| k * d)
                .sum();
            ctrl[j] = self.ctrl[t * nu + j] + fb;
        }
        Ok(())
    }

    fn clamp(&self, ctrl: &mut [f64]) {
        for (j, u) in ctrl.iter_mut().enumerate() {
            if let Some(lo) = self.lower[j] {
                *u = u.max(lo);
            }
            if let Some(hi) = self.upper[j] {
                *u = u.min(hi);
            }
        }
    }

    /// Like [`LinearGaussianController::act`] plus noise: `ū + K dx + √scale · L⁻ᵀ ε`, where
    /// `Quu = L Lᵀ` and `noise` holds nu standard-normal draws ε (white, or time-smoothed with
    /// [`smooth_noise`]); then clamped.
    #[allow(clippy::too_many_arguments)]
    pub fn sample(
        &self,
        model: &Model,
        t: usize,
        qpos: &[f64],
        qvel: &[f64],
        act: &[f64],
        noise: &[f64],
        ctrl: &mut [f64],
    ) -> Result<(), ControllerError> {
        let nu = self.nu;
        if noise.len() != nu {
            return Err(ControllerError::Dimension(format!(
                "noise has {} values, expected {nu}",
                noise.len()
            )));
        }
        self.mean(model, t, qpos, qvel, act, ctrl)?;
        let t = t.min(self.horizon.saturating_sub(1));
        let l = &self.quu_cholesky[t * nu * nu..(t + 1) * nu * nu];
        let mut y = noise.to_vec();
        solve_lower_transposed(l, nu, &mut y);
        let scale = self.covariance_scale.sqrt();
        for j in 0..nu {
            ctrl[j] += scale * y[j];
        }
        self.clamp(ctrl);
        Ok(())
    }

    /// The covariance Σ_t (nu × nu row-major) at knot `t`.
    pub fn covariance(&self, t: usize) -> Vec<f64> {
        let nu = self.nu;
        let t = t.min(self.horizon.saturating_sub(1));
        let l = &self.quu_cholesky[t * nu * nu..(t + 1) * nu * nu];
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
                cov[a * nu + b] = self.covariance_scale
                    * (0..nu)
                        .map(|k| inv_t[a * nu + k] * inv_t[b * nu + k])
                        .sum::<f64>();
            }
        }
        cov
    }

    /// Writes the controller as JSON, atomically (a temporary file, then a rename).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), ControllerError> {
        let path = path.as_ref();
        let io = |source| ControllerError::Io {
            path: path.to_path_buf(),
            source,
        };
        let text = serde_json::to_string(self).map_err(|e| ControllerError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let tmp = crate::io::run_dir::temp_path(path);
        let written = std::fs::File::create(&tmp).and_then(|mut f| {
            std::io::Write::write_all(&mut f, text.as_bytes())?;
            f.sync_all()
        });
        if let Err(e) = written {
            let _ = std::fs::remove_file(&tmp);
            return Err(io(e));
        }
        crate::io::run_dir::commit_temp(&tmp, path).map_err(io)
    }

    /// Reads a controller written by [`LinearGaussianController::save`].
    ///
    /// Errors: [`ControllerError::Io`], [`ControllerError::Parse`] for a corrupt or truncated
    /// file, [`ControllerError::Dimension`] for inconsistent arrays.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ControllerError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ControllerError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let controller: LinearGaussianController =
            serde_json::from_str(&text).map_err(|e| ControllerError::Parse {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        controller.check()?;
        Ok(controller)
    }
}

/// Solves `Lᵀ y = b` in place (`b` becomes `y`) for a lower-triangular row-major `L`.
fn solve_lower_transposed(l: &[f64], n: usize, b: &mut [f64]) {
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// Smooths white noise along time in place (GPS's time-correlated exploration): each of the
/// `width` columns of the `steps × width` row-major array is convolved with a Gaussian of
/// standard deviation `sigma` steps (truncated at 4σ, edges clamped) and rescaled so that each
/// sample keeps unit variance. `sigma <= 0` leaves the noise white.
pub fn smooth_noise(noise: &mut [f64], steps: usize, width: usize, sigma: f64) {
    if sigma <= 0.0 || steps == 0 || noise.len() != steps * width {
        return;
    }
    let radius = (4.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-radius..=radius)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let norm = kernel.iter().map(|w| w * w).sum::<f64>().sqrt();
    let mut column = vec![0.0; steps];
    for j in 0..width {
        for t in 0..steps {
            column[t] = noise[t * width + j];
        }
        for t in 0..steps {
            let mut s = 0.0;
            for (i, w) in kernel.iter().enumerate() {
                let tt = (t as isize + i as isize - radius).clamp(0, steps as isize - 1) as usize;
                s += w * column[tt];
            }
            noise[t * width + j] = s / norm;
        }
    }
}

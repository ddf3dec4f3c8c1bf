//! [`LinearGaussianController`]: act, sample, and the affine form guided policy search
//! works in; [`Shape`]: its dimensions, bounds and control period.

use nalgebra::{DMatrix, DVector};

use super::{ControllerError, Covariance, NoiseFactors};
use crate::control::cost::Residual;
use crate::control::ilqg::Ilqg;
use crate::control::linalg::cholesky_in_place;
use crate::sim::Model;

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
    /// Nominal configurations x̄ (T × nq; zeros in the affine form).
    pub qpos: Vec<f64>,
    /// Nominal velocities (T × nv).
    pub qvel: Vec<f64>,
    /// Nominal activations (T × na).
    pub act: Vec<f64>,
    /// Nominal controls ū (T × nu; the affine form's k).
    pub ctrl: Vec<f64>,
    /// Feedback gains K (T × nu × nx), on the tangent state (nx = 2·nv + na).
    pub gains: Vec<f64>,
    /// The last backward pass's feedforward step k (T × nu), for diagnostics: the nominal
    /// controls already include the accepted fraction of it (zeros in the affine form).
    pub feedforward: Vec<f64>,
    /// Σ_t, in iLQG's precision form or in full.
    #[serde(flatten)]
    pub covariance: Covariance,
    /// Control lower bounds (nu; −∞ for none, written as null in JSON).
    pub lower: Vec<Option<f64>>,
    /// Control upper bounds (nu).
    pub upper: Vec<Option<f64>>,
    /// Physics steps per control step the controller was planned for.
    pub substeps: usize,
}

/// A controller's dimensions, control bounds and control period: everything but its knots.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    /// Configuration dimension.
    pub nq: usize,
    /// Velocity dimension.
    pub nv: usize,
    /// Activation dimension.
    pub na: usize,
    /// Control dimension.
    pub nu: usize,
    /// Control lower bounds (nu; `None` for none).
    pub lower: Vec<Option<f64>>,
    /// Control upper bounds (nu).
    pub upper: Vec<Option<f64>>,
    /// Physics steps per control step.
    pub substeps: usize,
}

impl Shape {
    /// The shape of `model`'s controllers (its sizes, its actuators' control ranges) at
    /// `substeps` physics steps per control step.
    pub fn of(model: &Model, substeps: usize) -> Shape {
        let s = model.sizes();
        let (lower, upper) = model
            .ctrl_ranges()
            .into_iter()
            .map(|r| r.map_or((None, None), |(lo, hi)| (Some(lo), Some(hi))))
            .unzip();
        Shape {
            nq: s.nq,
            nv: s.nv,
            na: s.na,
            nu: s.nu,
            lower,
            upper,
            substeps,
        }
    }

    /// The shape of an abstract linear system without a model: a state of `dx` values taken
    /// as they are (no positions: nq = nv = 0, na = dx), `du` unbounded controls, one physics
    /// step per control step (the LQG-KL step's tests, synthetic problems).
    pub fn unbounded(dx: usize, du: usize) -> Shape {
        Shape {
            nq: 0,
            nv: 0,
            na: dx,
            nu: du,
            lower: vec![None; du],
            upper: vec![None; du],
            substeps: 1,
        }
    }

    /// Tangent-state dimension (2·nv + na).
    pub fn nx(&self) -> usize {
        2 * self.nv + self.na
    }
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
                return Err(ControllerError::NotPositiveDefinite {
                    what: "Quu",
                    knot: t,
                });
            }
        }
        let (lower, upper) = crate::control::problem::ctrl_bounds(problem.model);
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
            covariance: Covariance::Precision {
                quu_cholesky,
                covariance_scale,
            },
            lower: lower.into_iter().map(finite).collect(),
            upper: upper.into_iter().map(finite).collect(),
            substeps: problem.substeps,
        })
    }

    /// The affine controller `u_t ~ N(K_t x + k_t, Σ_t)` of `shape` (nominal x̄ = 0, ū = k,
    /// Σ in full): `gain` K_t (nu × nx), `bias` k_t (nu), `cov` Σ_t (nu × nu), one each per
    /// knot. The action acts on the tangent deviation from x̄ = 0, which is x itself where
    /// positions are their own tangent (nq = nv, or no positions).
    ///
    /// Errors: [`ControllerError::Dimension`] for knots of other sizes or counts.
    pub fn affine(
        shape: &Shape,
        gain: &[DMatrix<f64>],
        bias: &[DVector<f64>],
        cov: &[DMatrix<f64>],
    ) -> Result<LinearGaussianController, ControllerError> {
        let (nu, nx, horizon) = (shape.nu, shape.nx(), gain.len());
        let fits = bias.len() == horizon
            && cov.len() == horizon
            && gain.iter().all(|k| k.shape() == (nu, nx))
            && bias.iter().all(|k| k.len() == nu)
            && cov.iter().all(|c| c.shape() == (nu, nu))
            && shape.lower.len() == nu
            && shape.upper.len() == nu;
        if !fits {
            return Err(ControllerError::Dimension(format!(
                "an affine controller of {horizon} gains, {} biases and {} covariances for \
                 nx {nx} and nu {nu}",
                bias.len(),
                cov.len()
            )));
        }
        let rows = |m: &DMatrix<f64>| {
            (0..m.nrows())
                .flat_map(|i| m.row(i).iter().copied().collect::<Vec<_>>())
                .collect::<Vec<f64>>()
        };
        Ok(LinearGaussianController {
            nq: shape.nq,
            nv: shape.nv,
            na: shape.na,
            nu,
            horizon,
            qpos: vec![0.0; horizon * shape.nq],
            qvel: vec![0.0; horizon * shape.nv],
            act: vec![0.0; horizon * shape.na],
            ctrl: bias.iter().flat_map(|b| b.iter().copied()).collect(),
            gains: gain.iter().flat_map(rows).collect(),
            feedforward: vec![0.0; horizon * nu],
            covariance: Covariance::Full {
                covariance: cov.iter().flat_map(rows).collect(),
            },
            lower: shape.lower.clone(),
            upper: shape.upper.clone(),
            substeps: shape.substeps,
        })
    }

    /// Zero gains, zero bias and Σ = `variance`·I over `steps` knots, in the affine form.
    pub fn zero(shape: &Shape, steps: usize, variance: f64) -> LinearGaussianController {
        let (nu, nx) = (shape.nu, shape.nx());
        LinearGaussianController::affine(
            shape,
            &vec![DMatrix::zeros(nu, nx); steps],
            &vec![DVector::zeros(nu); steps],
            &vec![DMatrix::identity(nu, nu) * variance; steps],
        )
        .expect("the sizes are the shape's")
    }

    /// The controller's shape (dimensions, bounds, control period).
    pub fn shape(&self) -> Shape {
        Shape {
            nq: self.nq,
            nv: self.nv,
            na: self.na,
            nu: self.nu,
            lower: self.lower.clone(),
            upper: self.upper.clone(),
            substeps: self.substeps,
        }
    }

    /// Tangent-state dimension.
    pub fn nx(&self) -> usize {
        2 * self.nv + self.na
    }

    /// K_t (nu × nx) at knot `t` (in range).
    pub fn gain_matrix(&self, t: usize) -> DMatrix<f64> {
        let (nu, nx) = (self.nu, self.nx());
        DMatrix::from_row_slice(nu, nx, &self.gains[t * nu * nx..(t + 1) * nu * nx])
    }

    /// Σ_t (nu × nu) at knot `t` (in range).
    pub fn covariance_matrix(&self, t: usize) -> DMatrix<f64> {
        DMatrix::from_row_slice(self.nu, self.nu, &self.covariance.at(t, self.nu))
    }

    /// The covariance Σ_t (nu × nu row-major) at knot `t` (clamped to the last knot).
    pub fn covariance(&self, t: usize) -> Vec<f64> {
        let t = t.min(self.horizon.saturating_sub(1));
        self.covariance.at(t, self.nu)
    }

    /// The affine bias k_t = ū_t − K_t x̄_t at knot `t` (in range): the controller as
    /// `K_t x + k_t` on x = [qpos; qvel; act], valid where positions are their own tangent.
    ///
    /// Errors: [`ControllerError::Dimension`] for nq ≠ nv (quaternion joints have no absolute
    /// linear form).
    pub fn affine_bias(&self, t: usize) -> Result<DVector<f64>, ControllerError> {
        if self.nq != self.nv {
            return Err(ControllerError::Dimension(format!(
                "nq {} ≠ nv {}: quaternion joints have no absolute linear form",
                self.nq, self.nv
            )));
        }
        let (nq, nv, na, nu, nx) = (self.nq, self.nv, self.na, self.nu, self.nx());
        let nominal = DVector::from_iterator(
            nx,
            self.qpos[t * nq..(t + 1) * nq]
                .iter()
                .chain(&self.qvel[t * nv..(t + 1) * nv])
                .chain(&self.act[t * na..(t + 1) * na])
                .copied(),
        );
        let ubar = DVector::from_column_slice(&self.ctrl[t * nu..(t + 1) * nu]);
        Ok(ubar - self.gain_matrix(t) * nominal)
    }

    /// The same controller in the affine form ([`LinearGaussianController::affine`]: x̄ = 0,
    /// Σ in full), acting identically up to rounding.
    ///
    /// Errors: as [`LinearGaussianController::affine_bias`].
    pub fn to_affine(&self) -> Result<LinearGaussianController, ControllerError> {
        let t = self.horizon;
        let bias = (0..t)
            .map(|t| self.affine_bias(t))
            .collect::<Result<Vec<_>, _>>()?;
        let gain: Vec<_> = (0..t).map(|t| self.gain_matrix(t)).collect();
        let cov: Vec<_> = (0..t).map(|t| self.covariance_matrix(t)).collect();
        LinearGaussianController::affine(&self.shape(), &gain, &bias, &cov)
    }

    pub(super) fn check(&self) -> Result<(), ControllerError> {
        let (t, nu, nx) = (self.horizon, self.nu, self.nx());
        let lens = [
            ("qpos", self.qpos.len(), t * self.nq),
            ("qvel", self.qvel.len(), t * self.nv),
            ("act", self.act.len(), t * self.na),
            ("ctrl", self.ctrl.len(), t * nu),
            ("gains", self.gains.len(), t * nu * nx),
            ("feedforward", self.feedforward.len(), t * nu),
            ("covariance", self.covariance.values().len(), t * nu * nu),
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
            .chain(self.covariance.values());
        let scale_ok = match &self.covariance {
            Covariance::Precision {
                covariance_scale, ..
            } => covariance_scale.is_finite() && *covariance_scale >= 0.0,
            Covariance::Full { .. } => true,
        };
        if all.clone().any(|v| !v.is_finite()) || !scale_ok {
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
        if self.horizon == 0 {
            return Err(ControllerError::Dimension("a controller of 0 knots".into()));
        }
        let t = t.min(self.horizon - 1);
        let mut dx = [0.0; 64];
        let mut heap = Vec::new();
        let dx: &mut [f64] = if nx <= dx.len() {
            &mut dx[..nx]
        } else {
            heap.resize(nx, 0.0);
            &mut heap
        };
        if nq > 0 {
            model.differentiate_pos(&mut dx[..nv], 1.0, &self.qpos[t * nq..(t + 1) * nq], qpos)?;
        }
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
                .zip(dx.iter())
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

    /// The factors [`LinearGaussianController::sample_with`] draws with (make them once for
    /// many samples). Errors: [`ControllerError::NotPositiveDefinite`] for a Σ_t without a
    /// Cholesky factor.
    pub fn noise_factors(&self) -> Result<NoiseFactors, ControllerError> {
        self.covariance.noise_factors(self.nu)
    }

    /// Like [`LinearGaussianController::act`] plus noise, then clamped: `ū + K dx + F ε`
    /// where `noise` holds nu standard-normal draws ε (white, or time-smoothed with
    /// [`super::smooth_noise`]) and F F ᵀ = Σ_t (`√scale · L⁻ᵀ` with Quu = L Lᵀ in the precision
    /// form, Σ's lower Cholesky factor in full).
    ///
    /// Errors: [`ControllerError::Dimension`] for slices of the wrong length; as
    /// [`LinearGaussianController::noise_factors`] (made here for the full form: call
    /// [`LinearGaussianController::sample_with`] to make them once).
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
        let factors = match self.covariance {
            Covariance::Precision { .. } => NoiseFactors::default(),
            Covariance::Full { .. } => self.noise_factors()?,
        };
        self.sample_with(&factors, model, t, qpos, qvel, act, noise, ctrl)
    }

    /// [`LinearGaussianController::sample`] with the factors made beforehand by
    /// [`LinearGaussianController::noise_factors`] (no allocation).
    ///
    /// Errors: [`ControllerError::Dimension`] for slices of the wrong length or factors of
    /// another controller.
    #[allow(clippy::too_many_arguments)]
    pub fn sample_with(
        &self,
        factors: &NoiseFactors,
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
        let t = t.min(self.horizon - 1);
        let block = t * nu * nu..(t + 1) * nu * nu;
        match &self.covariance {
            Covariance::Precision {
                quu_cholesky,
                covariance_scale,
            } => {
                let l = &quu_cholesky[block];
                let mut buf = [0.0; 64];
                let mut heap = Vec::new();
                let y: &mut [f64] = if nu <= buf.len() {
                    &mut buf[..nu]
                } else {
                    heap.resize(nu, 0.0);
                    &mut heap
                };
                y.copy_from_slice(noise);
                solve_lower_transposed(l, nu, y);
                let scale = covariance_scale.sqrt();
                for j in 0..nu {
                    ctrl[j] += scale * y[j];
                }
            }
            Covariance::Full { .. } => {
                if factors.0.len() != self.horizon * nu * nu {
                    return Err(ControllerError::Dimension(format!(
                        "{} noise-factor values for {} knots of {nu} controls",
                        factors.0.len(),
                        self.horizon
                    )));
                }
                let l = &factors.0[block];
                for j in 0..nu {
                    let e: f64 = l[j * nu..(j + 1) * nu]
                        .iter()
                        .zip(noise)
                        .map(|(a, b)| a * b)
                        .sum();
                    ctrl[j] += e;
                }
            }
        }
        self.clamp(ctrl);
        Ok(())
    }
}

/// Solves `Lᵀ y = b` in place (`b` becomes `y`) for a lower-triangular row-major `L`.
pub(super) fn solve_lower_transposed(l: &[f64], n: usize, b: &mut [f64]) {
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

//! The KL-constrained LQG step of guided policy search: under fitted linear-Gaussian dynamics
//! and a quadratic cost, the linear-Gaussian controller p that minimizes the expected cost
//! while staying within a KL divergence ε of a reference controller p̄ (the previous one, or
//! a policy's linearization).
//!
//! Levine & Abbeel, NIPS 2014, §3; the dual search and the surrogate as in cbfinn/gps's
//! `traj_opt_lqr_python` (facts: ../shared/specs/gps_plato.md §3).
//!
//! ```text
//! min_p E_p[Σ ℓ(x_t, u_t)]   s.t.  Σ_t E_p(x_t)[ KL(p(u_t|x_t) ‖ p̄(u_t|x_t)) ] ≤ ε
//! for a fixed η the Lagrangian is max-entropy LQG with the surrogate cost ℓ/η − log p̄(u|x):
//!   P̄ = Σ̄⁻¹,  M̄ = [[K̄ᵀP̄K̄, −K̄ᵀP̄], [−P̄K̄, P̄]],  v̄ = [K̄ᵀP̄k̄; −P̄k̄]
//!   C̃_t = C_t/η + M̄_t,  c̃_t = c_t/η + v̄_t
//! computed relative to p̄: u = K̄x + k̄ + v, w = [x; v], z = T w + s with T = [[I, 0], [K̄, I]],
//!   s = [0; k̄]; then −log p̄ = ½ vᵀP̄v + const and, per step,
//!   C_w = TᵀC T/η + [[0, 0], [0, P̄]],  c_w = Tᵀ(C s + c)/η,  G = F T,  g = F s + f
//!   (the same Lagrangian; at η → ∞ every V is exactly 0, where the absolute form above leaves
//!   the rounding of K̄ᵀP̄K̄ − K̄ᵀP̄K̄ to grow through an unstable closed loop)
//! backward (V_T = 0):  Q_ww = C_w + Gᵀ V_xx G,  q_w = c_w + Gᵀ (V_x + V_xx g)
//!   K_v = −Q_vv⁻¹ Q_vx,  k_v = −Q_vv⁻¹ q_v,  Σ = Q_vv⁻¹,  V_xx = Q_xx + Q_xv K_v,
//!   V_x = q_x + Q_xv k_v;  K = K̄ + K_v,  k = k̄ + k_v
//!   (Q_vv not positive definite: the pass restarts with η + δ, δ = 1e-4 doubling; an error
//!   at η ≥ 1e16)
//! forward:  μ_z = [μ_x; K μ_x + k],  Σ_z = [[Σ_x, Σ_x Kᵀ], [K Σ_x, K Σ_x Kᵀ + Σ]],
//!   μ_x' = F μ_z + f,  Σ_x' = F Σ_z Fᵀ + W
//! KL_t = ½ [tr(P̄Σ) − du + log|Σ̄| − log|Σ| + (ΔK μ_x + Δk)ᵀ P̄ (ΔK μ_x + Δk) + tr(ΔKᵀ P̄ ΔK Σ_x)]
//!   (ΔK = K − K̄, Δk = k − k̄; clamped at 0), summed over t
//! dual: η in [1e-8, 1e16]; KL < ε·0.9: η_max = η, η = max(√(η_min η_max), η_max / 10);
//!   KL > ε·1.1: η_min = η, η = min(√(η_min η_max), 10 η_min); at most 50 passes
//! ```

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::dynamics::LinearGaussianDynamics;

/// What can go wrong in the LQG-KL step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LqgKlError {
    /// The backward pass found no positive-definite Q_uu for any η up to 1e16.
    #[error(
        "the backward pass failed at every η up to 1e16 (time step {step}): check that the \
         dynamics and the cost are finite and reasonably well conditioned"
    )]
    Diverged {
        /// The step whose Q_uu failed last.
        step: usize,
    },
    /// Sizes that do not fit (dynamics, cost and controller of different dimensions or
    /// horizons).
    #[error("LQG-KL step: {0}")]
    Dimension(String),
    /// A matrix that must be positive definite is not (`what` names it, at time step `step`).
    #[error("{what} at time step {step} is not positive definite")]
    NotPositiveDefinite {
        /// The matrix (a controller's Σ, a covariance of demonstrations).
        what: &'static str,
        /// The time step.
        step: usize,
    },
    /// A NaN or an infinity in an input (`0` names it).
    #[error("a non-finite value in {0}")]
    NonFinite(String),
    /// The simulation failed while the cost was quadratized at the samples.
    #[error("quadratizing the cost: {0}")]
    Sim(#[from] crate::sim::SimError),
    /// A setting out of range.
    #[error("LQG-KL settings: {0}")]
    Settings(String),
}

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

/// A quadratic cost per step in absolute form: ℓ_t(z) = c0_t + c_tᵀ z + ½ zᵀ C_t z, z = [x; u].
#[derive(Debug, Clone, PartialEq)]
pub struct QuadraticCost {
    /// C_t ((dx + du)²).
    pub hessian: Vec<DMatrix<f64>>,
    /// c_t (dx + du).
    pub gradient: Vec<DVector<f64>>,
    /// c0_t.
    pub constant: Vec<f64>,
}

/// Settings of [`step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqgKlSettings {
    /// The KL bound ε summed over the steps (nats; > 0).
    pub kl_target: f64,
    /// η to start the dual search from (the last iteration's; default 1).
    pub eta_initial: f64,
    /// Dual iterations at most (default 50).
    pub max_iterations: usize,
    /// The KL is accepted within this fraction of the target (default 0.1).
    pub tolerance: f64,
}

impl Default for LqgKlSettings {
    fn default() -> Self {
        LqgKlSettings {
            kl_target: 1.0,
            eta_initial: 1.0,
            max_iterations: 50,
            tolerance: 0.1,
        }
    }
}

impl LqgKlSettings {
    /// Errors: [`LqgKlError::Settings`] naming a non-positive or non-finite value.
    pub fn validate(&self) -> Result<(), LqgKlError> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(LqgKlError::Settings(format!(
                    "{name} {v} (expected a finite value > 0)"
                )))
            }
        };
        positive("kl_target", self.kl_target)?;
        positive("eta_initial", self.eta_initial)?;
        positive("tolerance", self.tolerance)?;
        if self.max_iterations == 0 {
            return Err(LqgKlError::Settings(
                "max_iterations 0 (expected at least 1)".into(),
            ));
        }
        Ok(())
    }
}

/// How the dual search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LqgKlStatus {
    /// The KL is within the tolerance of the target.
    Converged,
    /// The iterations ran out with the KL above the bound (cbfinn/gps's "final KL divergence
    /// after DGD convergence is too high").
    KlTooHigh,
    /// The iterations ran out with the KL below the bound (a smaller step than allowed).
    KlTooLow,
}

impl LqgKlStatus {
    /// Whether the KL ended within the tolerance.
    pub fn is_converged(self) -> bool {
        self == LqgKlStatus::Converged
    }
}

/// The result of [`step`].
#[derive(Debug, Clone, PartialEq)]
pub struct LqgKlOutcome {
    /// The new controller.
    pub controller: GaussianController,
    /// The final η (start the next iteration's search from it).
    pub eta: f64,
    /// Its KL from the reference, summed over steps (nats).
    pub kl: f64,
    /// Backward passes run.
    pub iterations: usize,
    /// How the search ended.
    pub status: LqgKlStatus,
}

/// State–action marginals of a controller under the dynamics: per step, μ_z and Σ_z.
pub fn forward(
    controller: &GaussianController,
    dynamics: &LinearGaussianDynamics,
) -> Vec<(DVector<f64>, DMatrix<f64>)> {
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
pub fn expected_cost(
    controller: &GaussianController,
    dynamics: &LinearGaussianDynamics,
    cost: &QuadraticCost,
) -> f64 {
    forward(controller, dynamics)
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

/// Adds an actuator-limit penalty to `cost` where `controller`'s mean action under
/// `dynamics` leaves its range, and returns how many (step, actuator) pairs it penalized.
///
/// The LQG step knows nothing of the actuator ranges, while the simulator clamps every
/// control: a mean action beyond a bound acts as the bound does, but the fitted linear
/// dynamics extrapolate it, so the step predicts improvements the samples never show. For
/// each step t and bounded actuator j whose forward-pass mean ū_tj lies outside [lo_j, hi_j],
/// the cost gains `½ weight (u_j − b)²` with b the violated bound (the clamped action costs
/// nothing more, an action beyond it is pulled back). The active set is the reference
/// controller's, so the next step keeps its means near the ranges; `weight` is in cost per
/// control unit² (0 adds nothing). `ranges[j]` is `None` for an unbounded actuator.
///
/// Errors: [`LqgKlError::Dimension`] when `ranges` or the cost does not fit the dynamics;
/// [`LqgKlError::NonFinite`] for a non-finite weight, [`LqgKlError::Settings`] for a
/// negative one.
pub fn add_limit_penalty(
    cost: &mut QuadraticCost,
    controller: &GaussianController,
    dynamics: &LinearGaussianDynamics,
    ranges: &[Option<(f64, f64)>],
    weight: f64,
) -> Result<usize, LqgKlError> {
    let (dx, du) = (dynamics.dx, dynamics.du);
    if !weight.is_finite() {
        return Err(LqgKlError::NonFinite(format!(
            "the actuator-limit penalty weight ({weight})"
        )));
    }
    if weight < 0.0 {
        return Err(LqgKlError::Settings(format!(
            "actuator-limit penalty weight {weight} (expected ≥ 0)"
        )));
    }
    if ranges.len() != du || cost.hessian.len() != controller.steps() {
        return Err(LqgKlError::Dimension(format!(
            "{} actuator ranges and {} cost steps for du {du} and {} controller steps",
            ranges.len(),
            cost.hessian.len(),
            controller.steps()
        )));
    }
    if weight == 0.0 {
        return Ok(0);
    }
    let mut penalized = 0;
    for (t, (mu, _)) in forward(controller, dynamics).iter().enumerate() {
        for (j, range) in ranges.iter().enumerate() {
            let Some((lo, hi)) = *range else { continue };
            let u = mu[dx + j];
            let bound = if u > hi {
                hi
            } else if u < lo {
                lo
            } else {
                continue;
            };
            let i = dx + j;
            cost.hessian[t][(i, i)] += weight;
            cost.gradient[t][i] -= weight * bound;
            cost.constant[t] += 0.5 * weight * bound * bound;
            penalized += 1;
        }
    }
    Ok(penalized)
}

/// KL(p ‖ p̄) summed over steps under p's state marginals (each step clamped at 0).
pub fn kl_divergence(
    new: &GaussianController,
    old: &GaussianController,
    dynamics: &LinearGaussianDynamics,
) -> f64 {
    let dx = dynamics.dx;
    let du = dynamics.du;
    forward(new, dynamics)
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

/// The step's problem in coordinates relative to the reference controller, prepared once for
/// every η: with u = K̄x + k̄ + v and w = [x; v] (z = T w + s, T = [[I, 0], [K̄, I]],
/// s = [0; k̄]) the penalty −log p̄(u|x) is ½ vᵀP̄v, free of x, the cost is
/// ½ wᵀ(TᵀCT)w + (Tᵀ(Cs + c))ᵀw + const, and the dynamics x' = G w + g with G = F T (the
/// reference's closed loop) and g = F s + f. In absolute coordinates the penalty's
/// K̄ᵀP̄K̄ (large where Σ̄ is small and K̄ large) enters Q_xx and cancels against Q_xu K in V_xx,
/// and the rounding left over grows through unstable fitted dynamics until no η repairs it;
/// here at η → ∞ every Q is exactly the penalty and V stays 0.
struct Relative {
    /// Per step: TᵀCT, Tᵀ(Cs + c), P̄.
    cost: Vec<(DMatrix<f64>, DVector<f64>, DMatrix<f64>)>,
    /// Per step but the last: G, g.
    dynamics: Vec<(DMatrix<f64>, DVector<f64>)>,
}

impl Relative {
    fn new(
        dynamics: &LinearGaussianDynamics,
        cost: &QuadraticCost,
        reference: Option<&GaussianController>,
    ) -> Relative {
        let (dx, du) = (dynamics.dx, dynamics.du);
        let steps = cost.hessian.len();
        let transform = |t: usize| {
            let mut tm = DMatrix::identity(dx + du, dx + du);
            let mut s = DVector::zeros(dx + du);
            if let Some(r) = reference {
                tm.view_mut((dx, 0), (du, dx)).copy_from(&r.gain[t]);
                s.rows_mut(dx, du).copy_from(&r.bias[t]);
            }
            (tm, s)
        };
        let mut out = Relative {
            cost: Vec::with_capacity(steps),
            dynamics: Vec::with_capacity(steps.saturating_sub(1)),
        };
        for t in 0..steps {
            let (tm, s) = transform(t);
            let c = &cost.hessian[t];
            let cw = tm.transpose() * c * &tm;
            let cw = (&cw + cw.transpose()) * 0.5;
            let lw = tm.transpose() * (c * &s + &cost.gradient[t]);
            let p = match reference {
                Some(r) => r.cov[t]
                    .clone()
                    .cholesky()
                    .map_or_else(|| DMatrix::identity(du, du) * 1e12, |c| c.inverse()),
                None => DMatrix::zeros(du, du),
            };
            out.cost.push((cw, lw, p));
            if t + 1 < steps {
                let f = &dynamics.fm[t];
                out.dynamics.push((f * &tm, f * &s + &dynamics.fv[t]));
            }
        }
        out
    }
}

/// One backward pass at a fixed η (raised while Q_uu is not positive definite); returns the
/// controller and the η used.
///
/// Errors: [`LqgKlError::Diverged`].
pub fn backward(
    dynamics: &LinearGaussianDynamics,
    cost: &QuadraticCost,
    reference: &GaussianController,
    eta: f64,
) -> Result<(GaussianController, f64), LqgKlError> {
    backward_relative(
        &Relative::new(dynamics, cost, Some(reference)),
        reference,
        eta,
    )
}

fn backward_relative(
    problem: &Relative,
    reference: &GaussianController,
    eta: f64,
) -> Result<(GaussianController, f64), LqgKlError> {
    let (eta0, mut delta, mut eta) = (eta, 1e-4, eta);
    loop {
        match backward_once(problem, eta) {
            Ok(mut c) => {
                for t in 0..c.steps() {
                    c.gain[t] += &reference.gain[t];
                    c.bias[t] += &reference.bias[t];
                }
                return Ok((c, eta));
            }
            Err(step) => {
                eta = eta0 + delta;
                delta *= 2.0;
                if eta >= 1e16 || !eta.is_finite() {
                    return Err(LqgKlError::Diverged { step });
                }
            }
        }
    }
}

/// The backward pass in the coordinates of [`Relative`]: the gains and biases returned are
/// those of v (add the reference's for the absolute controller).
fn backward_once(problem: &Relative, eta: f64) -> Result<GaussianController, usize> {
    let steps = problem.cost.len();
    let du = problem.cost[0].2.nrows();
    let dx = problem.cost[0].0.nrows() - du;
    let mut out = GaussianController::initial(dx, du, steps, 1.0);
    let mut v_xx = DMatrix::zeros(dx, dx);
    let mut v_x = DVector::zeros(dx);
    for t in (0..steps).rev() {
        let (cw, lw, p) = &problem.cost[t];
        let mut q_zz = cw / eta;
        let mut q_z = lw / eta;
        {
            let mut q_uu = q_zz.view_mut((dx, dx), (du, du));
            q_uu += p;
        }
        if t + 1 < steps {
            let (g, gv) = &problem.dynamics[t];
            q_zz += g.transpose() * &v_xx * g;
            q_z += g.transpose() * (&v_x + &v_xx * gv);
        }
        q_zz = (&q_zz + q_zz.transpose()) * 0.5;
        let q_uu = q_zz.view((dx, dx), (du, du)).into_owned();
        let q_ux = q_zz.view((dx, 0), (du, dx)).into_owned();
        let q_xx = q_zz.view((0, 0), (dx, dx)).into_owned();
        let q_u = q_z.rows(dx, du).into_owned();
        let q_x = q_z.rows(0, dx).into_owned();
        if q_uu.iter().any(|v| !v.is_finite()) {
            return Err(t);
        }
        let chol = q_uu.clone().cholesky().ok_or(t)?;
        let gain = -chol.solve(&q_ux);
        let bias = -chol.solve(&q_u);
        let cov = chol.inverse();
        v_xx = &q_xx + q_ux.transpose() * &gain;
        v_xx = (&v_xx + v_xx.transpose()) * 0.5;
        v_x = &q_x + q_ux.transpose() * &bias;
        out.gain[t] = gain;
        out.bias[t] = bias;
        out.cov[t] = (&cov + cov.transpose()) * 0.5;
    }
    Ok(out)
}

fn check(
    dynamics: &LinearGaussianDynamics,
    cost: &QuadraticCost,
    reference: &GaussianController,
) -> Result<(), LqgKlError> {
    let steps = reference.steps();
    let (dx, du) = (dynamics.dx, dynamics.du);
    let fits = dynamics.fm.len() == steps
        && cost.hessian.len() == steps
        && cost.gradient.len() == steps
        && cost.constant.len() == steps
        && reference.bias.len() == steps
        && reference.cov.len() == steps
        && reference.gain.iter().all(|k| k.shape() == (du, dx))
        && cost.hessian.iter().all(|c| c.shape() == (dx + du, dx + du));
    if fits && steps > 0 {
        Ok(())
    } else {
        Err(LqgKlError::Dimension(format!(
            "dynamics of {} steps (dx {dx}, du {du}), a cost of {} steps, a reference controller \
             of {steps} steps: they must agree",
            dynamics.fm.len(),
            cost.hessian.len()
        )))
    }
}

/// The KL-constrained step: the dual search on η for a controller within `kl_target` of
/// `reference` that minimizes the expected cost.
///
/// Errors: [`LqgKlError::Settings`], [`LqgKlError::Dimension`], [`LqgKlError::Diverged`].
pub fn step(
    dynamics: &LinearGaussianDynamics,
    cost: &QuadraticCost,
    reference: &GaussianController,
    settings: &LqgKlSettings,
) -> Result<LqgKlOutcome, LqgKlError> {
    settings.validate()?;
    check(dynamics, cost, reference)?;
    let target = settings.kl_target;
    let problem = Relative::new(dynamics, cost, Some(reference));
    let (mut eta_min, mut eta_max) = (1e-8_f64, 1e16_f64);
    let mut eta = settings.eta_initial.clamp(eta_min, eta_max);
    let mut last = None;
    for iteration in 1..=settings.max_iterations {
        let (controller, used) = backward_relative(&problem, reference, eta)?;
        eta = used;
        let kl = kl_divergence(&controller, reference, dynamics);
        let con = kl - target;
        if con.abs() < settings.tolerance * target {
            return Ok(LqgKlOutcome {
                controller,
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
        controller,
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

/// The finite-horizon maximum-entropy LQR of `dynamics` and `cost`: the backward pass without
/// a reference (Σ_t = Q_uu⁻¹).
///
/// Errors: [`LqgKlError::Dimension`]; [`LqgKlError::Diverged`] if a Q_uu is not positive
/// definite.
pub fn lqr(
    dynamics: &LinearGaussianDynamics,
    cost: &QuadraticCost,
) -> Result<GaussianController, LqgKlError> {
    let (dx, du) = (dynamics.dx, dynamics.du);
    let steps = cost.hessian.len();
    check(
        dynamics,
        cost,
        &GaussianController::initial(dx, du, steps, 1.0),
    )?;
    backward_once(&Relative::new(dynamics, cost, None), 1.0)
        .map_err(|step| LqgKlError::Diverged { step })
}

/// Settings of [`init_lqr`] (cbfinn/gps's `INIT_LG_LQR` defaults).
#[derive(Debug, Clone, PartialEq)]
pub struct InitLqrSettings {
    /// The controller's variance scale: the cost is divided by it (default 1).
    pub init_var: f64,
    /// Weight on the joint positions (default 1).
    pub stiffness: f64,
    /// Weight on the velocities relative to the positions (default 0.5).
    pub stiffness_vel: f64,
    /// Weight of the last step's cost (default 1; the peg examples 50).
    pub final_weight: f64,
    /// Per-joint gain of the guessed double integrator (default: ones).
    pub gains: Option<Vec<f64>>,
    /// Control period of the guessed dynamics (seconds).
    pub dt: f64,
}

impl InitLqrSettings {
    /// The defaults at control period `dt`.
    pub fn new(dt: f64) -> InitLqrSettings {
        InitLqrSettings {
            init_var: 1.0,
            stiffness: 1.0,
            stiffness_vel: 0.5,
            final_weight: 1.0,
            gains: None,
            dt,
        }
    }
}

/// `init_lqr`: a controller that holds `x0` with about `init_var` of action variance, from
/// the LQR of a guessed double integrator (the first du state entries are joint positions, the
/// next du their velocities; other entries map to zero) and a cost centred at x0.
///
/// Errors: [`LqgKlError::Settings`] for dx < 2 du, a non-positive dt or variance, gains of the
/// wrong length; as [`lqr`].
pub fn init_lqr(
    x0: &[f64],
    du: usize,
    steps: usize,
    settings: &InitLqrSettings,
) -> Result<GaussianController, LqgKlError> {
    let dx = x0.len();
    let s = settings;
    if dx < 2 * du || du == 0 || steps == 0 {
        return Err(LqgKlError::Settings(format!(
            "init_lqr needs a state of positions then velocities for each of the {du} actions \
             (dx {dx} ≥ 2·du) and at least one step ({steps})"
        )));
    }
    if !(s.dt.is_finite() && s.dt > 0.0 && s.init_var.is_finite() && s.init_var > 0.0) {
        return Err(LqgKlError::Settings(format!(
            "dt {} and init_var {} must be finite and > 0",
            s.dt, s.init_var
        )));
    }
    let gains = s.gains.clone().unwrap_or_else(|| vec![1.0; du]);
    if gains.len() != du {
        return Err(LqgKlError::Settings(format!(
            "{} gains for {du} actions",
            gains.len()
        )));
    }
    let dt = s.dt;
    let mut f = DMatrix::zeros(dx, dx + du);
    for j in 0..du {
        f[(j, j)] = 1.0;
        f[(j, du + j)] = dt;
        f[(j, dx + j)] = dt * dt * gains[j];
        f[(du + j, du + j)] = 1.0;
        f[(du + j, dx + j)] = dt * gains[j];
    }
    let dynamics = LinearGaussianDynamics::time_invariant(
        &f,
        &DMatrix::zeros(dx, dx),
        DVector::from_column_slice(x0),
        DMatrix::zeros(dx, dx),
        steps,
    );
    let mut diag = DVector::zeros(dx + du);
    for j in 0..du {
        diag[j] = s.stiffness;
        diag[du + j] = s.stiffness * s.stiffness_vel;
        diag[dx + j] = 1.0;
    }
    let h = DMatrix::from_diagonal(&diag) / s.init_var;
    let mut centre = DVector::zeros(dx + du);
    centre.rows_mut(0, dx).copy_from_slice(x0);
    let cost = QuadraticCost {
        hessian: (0..steps)
            .map(|t| {
                if t + 1 == steps {
                    &h * s.final_weight
                } else {
                    h.clone()
                }
            })
            .collect(),
        gradient: (0..steps)
            .map(|t| {
                let w = if t + 1 == steps { s.final_weight } else { 1.0 };
                -(&h * &centre) * w
            })
            .collect(),
        constant: vec![0.0; steps],
    };
    lqr(&dynamics, &cost)
}

/// `init_pd`: K_t = −pos_gain [I, vel_mult I, 0] on the first du positions and velocities,
/// k_t = −K_t x0 (it servoes to x0), Σ_t = init_var I (cbfinn/gps defaults: pos_gain 10,
/// vel_mult 0.01, init_var 10).
///
/// Errors: [`LqgKlError::Settings`] for dx < 2 du or a non-positive variance.
pub fn init_pd(
    x0: &[f64],
    du: usize,
    steps: usize,
    pos_gain: f64,
    vel_mult: f64,
    init_var: f64,
) -> Result<GaussianController, LqgKlError> {
    let dx = x0.len();
    if dx < 2 * du || du == 0 || !(init_var.is_finite() && init_var > 0.0) {
        return Err(LqgKlError::Settings(format!(
            "init_pd needs dx {dx} ≥ 2·du {du} > 0 and init_var {init_var} > 0"
        )));
    }
    let mut k = DMatrix::zeros(du, dx);
    for j in 0..du {
        k[(j, j)] = -pos_gain;
        k[(j, du + j)] = -pos_gain * vel_mult;
    }
    let bias = -(&k * DVector::from_column_slice(x0));
    Ok(GaussianController {
        gain: vec![k; steps],
        bias: vec![bias; steps],
        cov: vec![DMatrix::identity(du, du) * init_var; steps],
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

/// The quadratic cost of a [`crate::control::problem::Problem`] around sampled trajectories,
/// in absolute form and averaged over the samples: at each sample's (x̂, û) the Gauss-Newton
/// quadratization ℓ, ℓ_z, ℓ_zz (residual Jacobians by finite differences) becomes
/// `C = ℓ_zz, c = ℓ_z − ℓ_zz ẑ, c0 = ℓ − ℓ_zᵀ ẑ + ½ ẑᵀ ℓ_zz ẑ`. Step t < T − 1 carries the
/// running cost; the last step the running cost plus the terminal cost of its state (the
/// samples hold no state after it). The state is z's x = [qpos; qvel; act], which is the
/// linearization's tangent state only without free or ball joints (nq = nv).
///
/// `states[i][t]` and `ctrls[i]` (T × nu) are sample i's states and controls.
///
/// Errors: [`LqgKlError::Dimension`] for nq ≠ nv, no samples or ragged samples; the
/// simulation's errors as [`LqgKlError::Sim`].
pub fn quadratize_samples<
    R: crate::sim::linearize::Residual,
    RT: crate::sim::linearize::Residual,
>(
    problem: &crate::control::problem::Problem<'_, R, RT>,
    fd: crate::sim::linearize::FdSettings,
    states: &[Vec<crate::sim::State>],
    ctrls: &[Vec<f64>],
) -> Result<QuadraticCost, LqgKlError> {
    let model = problem.model;
    let s = model.sizes();
    if s.nq != s.nv {
        return Err(LqgKlError::Dimension(format!(
            "nq {} ≠ nv {}: quaternion joints have no absolute linear form",
            s.nq, s.nv
        )));
    }
    let (nx, nu) = (s.nx(), s.nu);
    let steps = states.first().map_or(0, Vec::len);
    if steps == 0
        || states.len() != ctrls.len()
        || states.iter().any(|x| x.len() != steps)
        || ctrls.iter().any(|u| u.len() != steps * nu)
    {
        return Err(LqgKlError::Dimension(format!(
            "{} state trajectories and {} control trajectories of unequal lengths (or none)",
            states.len(),
            ctrls.len()
        )));
    }
    let nz = nx + nu;
    let weight = 1.0 / states.len() as f64;
    let mut out = QuadraticCost {
        hessian: vec![DMatrix::zeros(nz, nz); steps],
        gradient: vec![DVector::zeros(nz); steps],
        constant: vec![0.0; steps],
    };
    // The time steps on whichever worker is free (each worker with its own linearizer and
    // buffers), each summing its samples' weighted terms in sample order: the same numbers on
    // any thread count.
    out.hessian
        .par_iter_mut()
        .zip(out.gradient.par_iter_mut())
        .zip(out.constant.par_iter_mut())
        .enumerate()
        .try_for_each_init(
            || KnotWorkspace::new(problem, fd),
            |workspace, (t, ((hessian, gradient), constant))| {
                let workspace = workspace.as_mut().map_err(|e| LqgKlError::Sim(e.clone()))?;
                for (xs, us) in states.iter().zip(ctrls) {
                    workspace.add_terms(problem, xs, us, t, weight, hessian, gradient, constant)?;
                }
                Ok::<(), LqgKlError>(())
            },
        )?;
    Ok(out)
}

/// A worker's buffers for [`quadratize_samples`].
struct KnotWorkspace {
    linearizer: crate::sim::linearize::Linearizer,
    running: crate::sim::linearize::Linearization,
    terminal: crate::sim::linearize::Linearization,
    running_terms: crate::control::cost::Terms,
    terminal_terms: crate::control::cost::Terms,
    lx: Vec<f64>,
    lu: Vec<f64>,
    lxx: Vec<f64>,
    luu: Vec<f64>,
    lux: Vec<f64>,
    /// One knot's ℓ_zz and ℓ_z before the weighting.
    h: DMatrix<f64>,
    g: DVector<f64>,
}

impl KnotWorkspace {
    fn new<R: crate::sim::linearize::Residual, RT: crate::sim::linearize::Residual>(
        problem: &crate::control::problem::Problem<'_, R, RT>,
        fd: crate::sim::linearize::FdSettings,
    ) -> Result<KnotWorkspace, crate::sim::SimError> {
        use crate::sim::linearize::{Linearization, Linearizer};
        let model = problem.model;
        let s = model.sizes();
        let (nx, nu) = (s.nx(), s.nu);
        Ok(KnotWorkspace {
            linearizer: Linearizer::new(model, fd)?,
            running: Linearization::new(model, problem.running_residual.dim()),
            terminal: Linearization::new(model, problem.terminal_residual.dim()),
            running_terms: problem.running.clone(),
            terminal_terms: problem.terminal.clone(),
            lx: vec![0.0; nx],
            lu: vec![0.0; nu],
            lxx: vec![0.0; nx * nx],
            luu: vec![0.0; nu * nu],
            lux: vec![0.0; nu * nx],
            h: DMatrix::zeros(nx + nu, nx + nu),
            g: DVector::zeros(nx + nu),
        })
    }

    /// The residual's value and Jacobians at (`x`, `u`) into `self.terminal` (`terminal`) or
    /// `self.running`: from kinematics-only passes for a kinematic residual (the same numbers
    /// as a step's linearization without its A and B), else from the linearized step.
    fn residual_jacobians<R: crate::sim::linearize::Residual>(
        &mut self,
        model: &crate::sim::Model,
        x: &crate::sim::State,
        u: &[f64],
        residual: &R,
        terminal: bool,
    ) -> Result<(), crate::sim::SimError> {
        let out = if terminal {
            &mut self.terminal
        } else {
            &mut self.running
        };
        if residual.kinematic() {
            self.linearizer.kinematic_residual_jacobians(
                model,
                x,
                u,
                residual,
                &mut out.rx,
                &mut out.ru,
                &mut out.residual,
            )
        } else {
            self.linearizer.linearize(model, x, u, residual, out)
        }
    }

    /// Adds step `t` of one sample (`xs`, `us`: its states and T × nu controls), weighted, to
    /// the step's sums: `weight·C` to `hessian`, `weight·c` to `gradient`, `weight·c0` to
    /// `constant`; the last step adds the terminal cost.
    #[allow(clippy::too_many_arguments)]
    fn add_terms<R: crate::sim::linearize::Residual, RT: crate::sim::linearize::Residual>(
        &mut self,
        problem: &crate::control::problem::Problem<'_, R, RT>,
        xs: &[crate::sim::State],
        us: &[f64],
        t: usize,
        weight: f64,
        hessian: &mut DMatrix<f64>,
        gradient: &mut DVector<f64>,
        constant: &mut f64,
    ) -> Result<(), LqgKlError> {
        let model = problem.model;
        let s = model.sizes();
        let (nx, nu) = (s.nx(), s.nu);
        let u = &us[t * nu..(t + 1) * nu];
        self.residual_jacobians(model, &xs[t], u, &problem.running_residual, false)?;
        let mut value = self.running_terms.quadratize(
            &self.running.residual,
            &self.running.rx,
            &self.running.ru,
            nx,
            nu,
            &mut self.lx,
            &mut self.lu,
            &mut self.lxx,
            &mut self.luu,
            &mut self.lux,
        );
        let (h, g) = (&mut self.h, &mut self.g);
        for i in 0..nx {
            g[i] = self.lx[i];
            for j in 0..nx {
                h[(i, j)] = self.lxx[i * nx + j];
            }
        }
        for a in 0..nu {
            g[nx + a] = self.lu[a];
            for b in 0..nu {
                h[(nx + a, nx + b)] = self.luu[a * nu + b];
            }
            for j in 0..nx {
                h[(nx + a, j)] = self.lux[a * nx + j];
                h[(j, nx + a)] = self.lux[a * nx + j];
            }
        }
        if t + 1 == xs.len() {
            self.residual_jacobians(model, &xs[t], u, &problem.terminal_residual, true)?;
            value += self.terminal_terms.quadratize(
                &self.terminal.residual,
                &self.terminal.rx,
                &[],
                nx,
                0,
                &mut self.lx,
                &mut [],
                &mut self.lxx,
                &mut [],
                &mut [],
            );
            let (h, g) = (&mut self.h, &mut self.g);
            for i in 0..nx {
                g[i] += self.lx[i];
                for j in 0..nx {
                    h[(i, j)] += self.lxx[i * nx + j];
                }
            }
        }
        let (h, g) = (&self.h, &self.g);
        let x = &xs[t];
        let z = DVector::from_iterator(
            h.nrows(),
            x.qpos.iter().chain(&x.qvel).chain(&x.act).chain(u).copied(),
        );
        let hz = h * &z;
        *constant += weight * (value - g.dot(&z) + 0.5 * z.dot(&hz));
        *gradient += (g - &hz) * weight;
        *hessian += h * weight;
        Ok(())
    }
}

//! A trajectory-optimization problem on a MuJoCo model: dynamics from the simulator, costs
//! from residuals, a horizon of control steps.

use super::cost::{CostError, Residual, Term, Terms};
use crate::sim::{Model, SimError, State};

/// Errors building a [`Problem`].
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum ProblemError {
    /// A cost definition does not fit its residual.
    #[error("{which} cost: {source}")]
    Cost {
        /// `running` or `terminal`.
        which: &'static str,
        /// What is wrong.
        source: CostError,
    },
    /// The initial state or controls do not fit the model.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Horizon or substeps of 0.
    #[error("invalid problem: {0}")]
    Invalid(String),
}

/// The problem iLQG solves: minimize `Σₜ l(xₜ, uₜ) + l_T(x_T)` over the controls `u₀ … u_{T−1}`
/// subject to the simulator's dynamics `xₜ₊₁ = f(xₜ, uₜ)` (one control step = `substeps`
/// physics steps with the control held) and the actuators' control ranges.
///
/// The running cost reads `running_residual` at each knot (after the forward dynamics of
/// `(xₜ, uₜ)`, see `Data::control_step_observed`), the terminal cost reads
/// `terminal_residual` at `x_T` (after a forward pass).
pub struct Problem<'m, R: Residual, RT: Residual> {
    /// The model (dynamics and control ranges).
    pub model: &'m Model,
    /// Running cost terms, over `running_residual`'s components in order.
    pub running: Terms,
    /// The running residual `r(x, u)`.
    pub running_residual: R,
    /// Terminal cost terms, over `terminal_residual`'s components in order.
    pub terminal: Terms,
    /// The terminal residual `r_T(x)`.
    pub terminal_residual: RT,
    /// Number of control steps T.
    pub horizon: usize,
    /// Physics steps per control step.
    pub substeps: usize,
    /// The start state x₀.
    pub initial_state: State,
    /// Initial guess of the controls, T × nu row-major.
    pub initial_ctrls: Vec<f64>,
    /// General linear constraints `C u ≤ d` on every knot's controls (besides the actuator
    /// ranges); `None` by default. Set with [`Problem::with_ctrl_constraints`].
    pub ctrl_constraints: Option<CtrlConstraints>,
}

/// Linear inequality constraints `C u ≤ d` on a knot's controls.
#[derive(Debug, Clone, PartialEq)]
pub struct CtrlConstraints {
    /// `m × nu`, row-major.
    pub c: Vec<f64>,
    /// `m`.
    pub d: Vec<f64>,
}

impl CtrlConstraints {
    /// Number of constraints m.
    pub fn len(&self) -> usize {
        self.d.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.d.is_empty()
    }

    /// The largest violation `max_r (C u − d)_r` (≤ 0 when feasible).
    pub fn violation(&self, u: &[f64]) -> f64 {
        let nu = u.len();
        (0..self.len())
            .map(|r| {
                self.c[r * nu..(r + 1) * nu]
                    .iter()
                    .zip(u)
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
                    - self.d[r]
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

impl<'m, R: Residual, RT: Residual> Problem<'m, R, RT> {
    /// Checks and assembles a problem. `initial_ctrls` may be empty (zeros, clamped into the
    /// control ranges).
    ///
    /// Errors: [`ProblemError`] naming what does not fit.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        model: &'m Model,
        running: Vec<Term>,
        running_residual: R,
        terminal: Vec<Term>,
        terminal_residual: RT,
        horizon: usize,
        substeps: usize,
        initial_state: State,
        initial_ctrls: Vec<f64>,
    ) -> Result<Self, ProblemError> {
        if horizon == 0 || substeps == 0 {
            return Err(ProblemError::Invalid(format!(
                "horizon {horizon} and substeps {substeps} must be at least 1"
            )));
        }
        let running =
            Terms::new(running, running_residual.dim()).map_err(|source| ProblemError::Cost {
                which: "running",
                source,
            })?;
        let terminal =
            Terms::new(terminal, terminal_residual.dim()).map_err(|source| ProblemError::Cost {
                which: "terminal",
                source,
            })?;
        initial_state.check_sizes(&model.sizes())?;
        initial_state.check_finite()?;
        let nu = model.nu();
        let initial_ctrls = if initial_ctrls.is_empty() {
            let (lower, upper) = ctrl_bounds(model);
            (0..horizon * nu)
                .map(|i| 0.0f64.clamp(lower[i % nu], upper[i % nu]))
                .collect()
        } else {
            initial_ctrls
        };
        if initial_ctrls.len() != horizon * nu {
            return Err(SimError::Dimension {
                what: "initial_ctrls (T·nu)",
                expected: horizon * nu,
                got: initial_ctrls.len(),
            }
            .into());
        }
        if let Some(i) = initial_ctrls.iter().position(|v| !v.is_finite()) {
            return Err(SimError::NonFinite {
                what: "initial_ctrls",
                index: i,
                value: initial_ctrls[i],
            }
            .into());
        }
        Ok(Problem {
            model,
            running,
            running_residual,
            terminal,
            terminal_residual,
            horizon,
            substeps,
            initial_state,
            initial_ctrls,
            ctrl_constraints: None,
        })
    }

    /// Adds the constraints `C u ≤ d` on every knot's controls (`c` is m × nu row-major). The
    /// backward pass then solves each knot's QP with the general QP backend (Clarabel) instead
    /// of the box QP, and rollouts fall back to the feedforward step where the feedback would
    /// leave the feasible set.
    ///
    /// Errors: [`ProblemError::Invalid`] for inconsistent lengths, non-finite values, or
    /// initial controls that violate the constraints (the nominal must be feasible).
    pub fn with_ctrl_constraints(mut self, c: Vec<f64>, d: Vec<f64>) -> Result<Self, ProblemError> {
        let nu = self.model.nu();
        if c.len() != d.len() * nu || c.iter().chain(&d).any(|v| !v.is_finite()) {
            return Err(ProblemError::Invalid(format!(
                "constraints: C has {} values for {} rows of {nu} controls, or non-finite values",
                c.len(),
                d.len()
            )));
        }
        let constraints = CtrlConstraints { c, d };
        for t in 0..self.horizon {
            let v = constraints.violation(&self.initial_ctrls[t * nu..(t + 1) * nu]);
            if v > 1e-9 {
                return Err(ProblemError::Invalid(format!(
                    "the initial controls of knot {t} violate the constraints by {v}"
                )));
            }
        }
        self.ctrl_constraints = Some(constraints);
        Ok(self)
    }
}

/// Lower and upper control bounds of the model's actuators (±∞ where not `ctrllimited`).
pub fn ctrl_bounds(model: &Model) -> (Vec<f64>, Vec<f64>) {
    model
        .ctrl_ranges()
        .into_iter()
        .map(|r| r.unwrap_or((f64::NEG_INFINITY, f64::INFINITY)))
        .unzip()
}

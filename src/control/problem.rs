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
        })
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

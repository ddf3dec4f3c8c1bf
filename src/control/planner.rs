//! One interface for every planner, in the manner of MJPC's `planners/planner.h`: set the
//! state, improve the plan within a budget, read the action at a time, shift the horizon.
//! Implemented by iLQG ([`super::ilqg::IlqgPlanner`]) and predictive sampling
//! ([`super::sampling::SamplingPlanner`]); MPC and the experts are built on it
//! ([`crate::learn::mpc::MpcPolicy`]).
//!
//! A receding-horizon loop: [`Planner::reset`] at an episode's start, [`Planner::improve`];
//! then at every control step [`Planner::shift`]`(1)`, [`Planner::set_state`] with the
//! measured state, [`Planner::improve`], and [`Planner::action`]`(0)` to apply.

use serde::{Deserialize, Serialize};

use crate::sim::{SimError, State};

/// How much work one [`Planner::improve`] may do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// Iterations at most (iLQG iterations; sampling replans). 0 does nothing.
    pub iterations: usize,
    /// Wall-clock seconds after which no further iteration starts (None: no limit).
    pub seconds: Option<f64>,
}

impl Budget {
    /// `iterations` iterations, no time limit.
    pub fn iterations(iterations: usize) -> Budget {
        Budget {
            iterations,
            seconds: None,
        }
    }
}

/// What one [`Planner::improve`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Improvement {
    /// Iterations run.
    pub iterations: usize,
    /// The plan's cost after them.
    pub cost: f64,
    /// Whether the planner considers the plan converged (iLQG's tolerances; never for
    /// sampling).
    pub converged: bool,
}

/// Which planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PlannerKind {
    /// iLQG (derivatives by finite differences, box-constrained controls). The default.
    #[default]
    Ilqg,
    /// Predictive sampling (derivative-free: Gaussian perturbations of a control spline).
    Sampling,
}

impl PlannerKind {
    /// The name used on the command line and in configs.
    pub fn name(self) -> &'static str {
        match self {
            PlannerKind::Ilqg => "ilqg",
            PlannerKind::Sampling => "sampling",
        }
    }
}

/// Errors of a planner.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    /// The simulator failed in a rollout, or a state does not fit the model.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// iLQG could not start or continue (a bad setting, a simulator failure).
    #[error(transparent)]
    Ilqg(#[from] super::ilqg::IlqgError),
    /// The sampling planner failed (every candidate's rollout failed, a bad setting).
    #[error(transparent)]
    Sampling(#[from] super::sampling::SamplingError),
    /// The controls given do not fit the plan.
    #[error("{what}: {got} values, {expected} expected")]
    Dimension {
        /// Which vector.
        what: &'static str,
        /// The length needed.
        expected: usize,
        /// The length given.
        got: usize,
    },
}

/// A receding-horizon planner.
pub trait Planner: Send {
    /// A one-line description for reports.
    fn name(&self) -> String;
    /// Controls per action.
    fn nu(&self) -> usize;
    /// Control steps the plan spans.
    fn horizon(&self) -> usize;
    /// Starts over (a new episode) from `state` with the nominal controls `ctrls` (horizon ×
    /// nu; `None`: the planner's own initial guess); `seed` seeds every random draw of the
    /// plans that follow, so an episode plans the same on any thread count.
    ///
    /// Errors: a state of another model, NaN entries, controls of the wrong length, a failed
    /// rollout.
    fn reset(
        &mut self,
        state: &State,
        ctrls: Option<&[f64]>,
        seed: u64,
    ) -> Result<(), PlannerError>;
    /// Shifts the plan `steps` control steps forward in time (after that many of its actions
    /// were applied); the end of the plan holds its last control.
    fn shift(&mut self, steps: usize);
    /// Makes `state` the state the plan starts from (re-rolling the plan from it).
    ///
    /// Errors: as [`Planner::reset`].
    fn set_state(&mut self, state: &State) -> Result<(), PlannerError>;
    /// Improves the plan within `budget`.
    ///
    /// Errors: a failed rollout or linearization (the plan is left as it was before the
    /// failing iteration).
    fn improve(&mut self, budget: Budget) -> Result<Improvement, PlannerError>;
    /// The plan's controls at `t` control steps from its start (0: the action to apply now;
    /// beyond the horizon the last), written to `ctrl` (nu).
    fn action(&mut self, t: usize, ctrl: &mut [f64]);
    /// The plan's cost as last evaluated.
    fn cost(&self) -> f64;
}

impl<P: Planner + ?Sized> Planner for Box<P> {
    fn name(&self) -> String {
        (**self).name()
    }
    fn nu(&self) -> usize {
        (**self).nu()
    }
    fn horizon(&self) -> usize {
        (**self).horizon()
    }
    fn reset(
        &mut self,
        state: &State,
        ctrls: Option<&[f64]>,
        seed: u64,
    ) -> Result<(), PlannerError> {
        (**self).reset(state, ctrls, seed)
    }
    fn shift(&mut self, steps: usize) {
        (**self).shift(steps)
    }
    fn set_state(&mut self, state: &State) -> Result<(), PlannerError> {
        (**self).set_state(state)
    }
    fn improve(&mut self, budget: Budget) -> Result<Improvement, PlannerError> {
        (**self).improve(budget)
    }
    fn action(&mut self, t: usize, ctrl: &mut [f64]) {
        (**self).action(t, ctrl)
    }
    fn cost(&self) -> f64 {
        (**self).cost()
    }
}

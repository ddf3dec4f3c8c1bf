//! iLQG as a [`Planner`]: the receding-horizon warm start shifts the plan (states, controls,
//! gains, feedforward) and re-rolls its feedback policy from the measured state; `improve`
//! runs iLQG iterations.

use std::time::Instant;

use super::Ilqg;
use crate::control::cost::Residual;
use crate::control::planner::{Budget, Improvement, Planner, PlannerError};
use crate::sim::State;

/// iLQG behind the [`Planner`] interface.
pub struct IlqgPlanner<'m, R: Residual, RT: Residual> {
    solver: Ilqg<'m, R, RT>,
    /// The problem's own initial controls, the guess of a reset without controls.
    initial_ctrls: Vec<f64>,
    pending_shift: usize,
}

impl<'m, R: Residual, RT: Residual> IlqgPlanner<'m, R, RT> {
    /// The planner around `solver` (its problem's initial controls are the default guess).
    pub fn new(solver: Ilqg<'m, R, RT>) -> Self {
        IlqgPlanner {
            initial_ctrls: solver.problem().initial_ctrls.clone(),
            solver,
            pending_shift: 0,
        }
    }

    /// The solver (plan, gains, statistics).
    pub fn solver(&self) -> &Ilqg<'m, R, RT> {
        &self.solver
    }
}

impl<R: Residual + Send, RT: Residual + Send> Planner for IlqgPlanner<'_, R, RT> {
    fn name(&self) -> String {
        let s = &self.solver.settings;
        format!(
            "iLQG over {} steps ({} differences)",
            self.solver.problem().horizon,
            if s.fd_centered {
                "centered"
            } else {
                "one-sided"
            }
        )
    }

    fn nu(&self) -> usize {
        self.solver.problem().model.nu()
    }

    fn horizon(&self) -> usize {
        self.solver.problem().horizon
    }

    fn reset(
        &mut self,
        state: &State,
        ctrls: Option<&[f64]>,
        _seed: u64,
    ) -> Result<(), PlannerError> {
        let ctrls = ctrls.unwrap_or(&self.initial_ctrls);
        let expected = self.solver.nominal().ctrls.len();
        if ctrls.len() != expected {
            return Err(PlannerError::Dimension {
                what: "iLQG nominal controls",
                expected,
                got: ctrls.len(),
            });
        }
        let ctrls = ctrls.to_vec();
        self.solver.reset_start(state, &ctrls)?;
        self.pending_shift = 0;
        Ok(())
    }

    fn shift(&mut self, steps: usize) {
        self.pending_shift += steps;
    }

    fn set_state(&mut self, state: &State) -> Result<(), PlannerError> {
        let horizon = self.solver.problem().horizon;
        for _ in 0..self.pending_shift.min(horizon) {
            self.solver.shift_plan();
        }
        self.pending_shift = 0;
        Ok(self.solver.reroll(state)?)
    }

    fn improve(&mut self, budget: Budget) -> Result<Improvement, PlannerError> {
        let start = Instant::now();
        let mut iterations = 0;
        let mut converged = false;
        while iterations < budget.iterations {
            if budget
                .seconds
                .is_some_and(|s| start.elapsed().as_secs_f64() >= s)
            {
                break;
            }
            let status = self.solver.iterate()?;
            iterations += 1;
            if status.is_some() {
                converged = true;
                break;
            }
        }
        Ok(Improvement {
            iterations,
            cost: self.solver.nominal().cost,
            converged,
        })
    }

    fn action(&mut self, t: usize, ctrl: &mut [f64]) {
        let nu = self.nu();
        let horizon = self.solver.problem().horizon;
        let t = t.min(horizon.saturating_sub(1));
        ctrl.copy_from_slice(&self.solver.nominal().ctrls[t * nu..(t + 1) * nu]);
    }

    fn cost(&self) -> f64 {
        self.solver.nominal().cost
    }
}

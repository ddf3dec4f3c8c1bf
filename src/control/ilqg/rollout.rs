//! Rollouts of the feedback policy `u = clamp(ū + α k + K (x ⊖ x̄))` from x₀: the line search
//! and the nominal trajectory.

use crate::control::cost::Residual;
use crate::control::problem::Problem;
use crate::sim::{Data, Model, SimResult, State};

/// A trajectory: T + 1 states (x₀ first), T controls (row-major), and its cost.
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// States at the knots, T + 1.
    pub states: Vec<State>,
    /// Controls, T × nu.
    pub ctrls: Vec<f64>,
    /// Running cost per knot (T).
    pub running_costs: Vec<f64>,
    /// Terminal cost.
    pub terminal_cost: f64,
    /// Total cost (+∞ if the rollout failed).
    pub cost: f64,
}

impl Trajectory {
    pub(crate) fn new(x0: &State, horizon: usize, nu: usize) -> Trajectory {
        Trajectory {
            states: vec![x0.clone(); horizon + 1],
            ctrls: vec![0.0; horizon * nu],
            running_costs: vec![0.0; horizon],
            terminal_cost: 0.0,
            cost: f64::INFINITY,
        }
    }

    /// Copies `other` into `self` without allocating.
    pub(crate) fn copy_from(&mut self, other: &Trajectory) {
        for (a, b) in self.states.iter_mut().zip(&other.states) {
            a.copy_from(b);
        }
        self.ctrls.copy_from_slice(&other.ctrls);
        self.running_costs.copy_from_slice(&other.running_costs);
        self.terminal_cost = other.terminal_cost;
        self.cost = other.cost;
    }
}

/// The time-varying feedback policy a rollout follows.
pub(crate) struct Policy<'a> {
    pub nominal: &'a Trajectory,
    /// T × nu × nx, row-major per knot.
    pub gains: &'a [f64],
    /// T × nu.
    pub feedforward: &'a [f64],
    pub alpha: f64,
    pub lower: &'a [f64],
    pub upper: &'a [f64],
    /// General constraints `C u ≤ d`: where the feedback would violate them the control falls
    /// back to `ū + α k`, feasible as a convex combination of the feasible ū and ū + k.
    pub constraints: Option<&'a crate::control::problem::CtrlConstraints>,
}

/// A rollout workspace: its own Data and buffers.
pub(crate) struct Rollout {
    pub data: Data,
    pub trajectory: Trajectory,
    dx: Vec<f64>,
    u: Vec<f64>,
    residual: Vec<f64>,
    terminal_residual: Vec<f64>,
    pub error: Option<crate::sim::SimError>,
}

impl Rollout {
    pub fn new(
        model: &Model,
        x0: &State,
        horizon: usize,
        nr: usize,
        nrt: usize,
    ) -> SimResult<Rollout> {
        let s = model.sizes();
        Ok(Rollout {
            data: Data::new(model)?,
            trajectory: Trajectory::new(x0, horizon, s.nu),
            dx: vec![0.0; s.nx()],
            u: vec![0.0; s.nu],
            residual: vec![0.0; nr],
            terminal_residual: vec![0.0; nrt],
            error: None,
        })
    }

    /// Rolls out `policy` from the problem's initial state on its model, costs and substeps;
    /// sets `trajectory.cost` (+∞ and `error` on failure).
    pub fn run<R: Residual, RT: Residual>(
        &mut self,
        problem: &Problem<'_, R, RT>,
        policy: &Policy<'_>,
    ) {
        self.error = None;
        if let Err(e) = self.try_run(problem, policy) {
            self.trajectory.cost = f64::INFINITY;
            self.error = Some(e);
        }
    }

    fn try_run<R: Residual, RT: Residual>(
        &mut self,
        problem: &Problem<'_, R, RT>,
        policy: &Policy<'_>,
    ) -> SimResult<()> {
        let Problem {
            model,
            running,
            running_residual,
            terminal,
            terminal_residual,
            substeps,
            initial_state: x0,
            ..
        } = problem;
        let (model, substeps) = (*model, *substeps);
        let s = model.sizes();
        let (nv, na, nu, nx) = (s.nv, s.na, s.nu, s.nx());
        let horizon = self.trajectory.running_costs.len();
        self.data.reset(model)?;
        self.data.restore_state(model, x0)?;
        let mut total = 0.0;
        for t in 0..horizon {
            let bar = &policy.nominal.states[t];
            model.differentiate_pos(&mut self.dx[..nv], 1.0, &bar.qpos, self.data.qpos())?;
            for i in 0..nv {
                self.dx[nv + i] = self.data.qvel()[i] - bar.qvel[i];
            }
            for i in 0..na {
                self.dx[2 * nv + i] = self.data.act()[i] - bar.act[i];
            }
            let gains = &policy.gains[t * nu * nx..(t + 1) * nu * nx];
            for j in 0..nu {
                let feedback: f64 = gains[j * nx..(j + 1) * nx]
                    .iter()
                    .zip(&self.dx)
                    .map(|(k, d)| k * d)
                    .sum();
                let u = policy.nominal.ctrls[t * nu + j]
                    + policy.alpha * policy.feedforward[t * nu + j]
                    + feedback;
                self.u[j] = u.clamp(policy.lower[j], policy.upper[j]);
            }
            if let Some(cons) = policy.constraints
                && cons.violation(&self.u) > 1e-9
            {
                for j in 0..nu {
                    let u = policy.nominal.ctrls[t * nu + j]
                        + policy.alpha * policy.feedforward[t * nu + j];
                    self.u[j] = u.clamp(policy.lower[j], policy.upper[j]);
                }
            }
            self.data.set_ctrl(&self.u)?;
            self.data.save_state(&mut self.trajectory.states[t]);
            self.trajectory.ctrls[t * nu..(t + 1) * nu].copy_from_slice(&self.u);
            let residual = &mut self.residual;
            let u = &self.u;
            self.data
                .control_step_observed(model, u, substeps, |m, d| {
                    running_residual.eval(m, d, residual)
                })?;
            let cost = running.value(&self.residual);
            self.trajectory.running_costs[t] = cost;
            total += cost;
        }
        self.data.save_state(&mut self.trajectory.states[horizon]);
        self.data.forward(model)?;
        terminal_residual.eval(model, &self.data, &mut self.terminal_residual);
        let terminal_cost = terminal.value(&self.terminal_residual);
        self.trajectory.terminal_cost = terminal_cost;
        total += terminal_cost;
        if !total.is_finite() {
            return Err(crate::sim::SimError::NonFinite {
                what: "rollout cost",
                index: 0,
                value: total,
            });
        }
        self.trajectory.cost = total;
        Ok(())
    }
}

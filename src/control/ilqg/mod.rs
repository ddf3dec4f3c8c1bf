//! iLQG (Gauss-Newton DDP) with box-constrained controls: Tassa, Mansard & Todorov 2014, with
//! MJPC's parallel line search.
//!
//! One iteration: linearize the nominal trajectory (finite differences, parallel over knots,
//! residual Jacobians in the same sweep) → backward pass (a box QP per knot; clamped rows of K
//! are zero) → line search over step sizes α, evaluated as parallel rollouts of
//! `u = clamp(ū + α k + K (x ⊖ x̄))` (or sequential Armijo backtracking) → regularization
//! update from the ratio of actual to expected improvement.
//!
//! All buffers are allocated by [`Ilqg::new`]; iterations reuse them.
//!
//! Files: `settings` (the settings and their validation), `sweep` (linearization with the
//! backward pass alongside), `backward` (the per-knot box QP), `line_search`, `rollout`
//! (the nominal trajectory and the rollouts), `planner` (the [`crate::control::planner`]
//! interface), `error`.

mod backward;
mod error;
mod line_search;
mod planner;
mod rollout;
mod settings;
mod sweep;

use std::sync::Mutex;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

pub use backward::Regularization;
pub use error::IlqgError;
pub use planner::IlqgPlanner;
pub use rollout::Trajectory;
pub use settings::{IlqgSettings, LineSearch};

use backward::Backward;
use rollout::Rollout;

use super::cost::Residual;
use super::problem::{Problem, ctrl_bounds};
use crate::settings::Validate;
use crate::sim::SimResult;
use crate::sim::linearize::{FdSettings, Linearization, Linearizer, TrajectoryLinearizer};

/// How a solve ended (a status, not an error).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IlqgStatus {
    /// The cost or gradient tolerance was met.
    Converged,
    /// `max_iterations` reached.
    MaxIterations,
    /// No step improved the cost even at the largest regularization.
    NoImprovement,
    /// The backward pass failed even at the largest regularization.
    BackwardFailed,
    /// The caller's progress callback stopped the solve (Ctrl-C); the nominal is the best
    /// plan so far.
    Stopped,
}

/// Statistics of one iteration.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IterationStats {
    /// Iteration number, from 1.
    pub iteration: usize,
    /// Cost after the iteration.
    pub cost: f64,
    /// Expected reduction at the chosen step, −ΔJ(α).
    pub expected_reduction: f64,
    /// Actual reduction.
    pub actual_reduction: f64,
    /// Chosen step size (0 if none was accepted).
    pub step: f64,
    /// Regularization μ used by the accepted backward pass.
    pub regularization: f64,
    /// Controls at an active bound, summed over knots.
    pub active_constraints: usize,
    /// The gradient measure (see [`IlqgSettings::tolerance_gradient`]).
    pub gradient: f64,
    /// Seconds in finite differences, with the first backward pass of the iteration, which
    /// runs alongside them (each knot enters it as soon as it and the later ones are done).
    pub time_fd: f64,
    /// Seconds in backward passes after the finite differences: the knots of the first pass
    /// that no worker reached during them, and every pass repeated at a larger μ.
    pub time_backward: f64,
    /// Thread-seconds of the first backward pass spent while the finite differences ran
    /// (inside `time_fd`'s wall time).
    pub time_backward_overlapped: f64,
    /// Seconds in the line search.
    pub time_line_search: f64,
}

/// The result of [`Ilqg::solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct IlqgOutcome {
    /// How it ended.
    pub status: IlqgStatus,
    /// Iterations run.
    pub iterations: usize,
    /// Final cost.
    pub cost: f64,
}

/// The iLQG solver with all its workspaces.
pub struct Ilqg<'m, R: Residual, RT: Residual> {
    problem: Problem<'m, R, RT>,
    /// Settings; may be changed between calls.
    pub settings: IlqgSettings,
    nu: usize,
    lower: Vec<f64>,
    upper: Vec<f64>,
    linearizer: TrajectoryLinearizer,
    terminal_linearizer: Linearizer,
    /// One linearization per knot, each behind its own lock: the backward pass reads knot t
    /// while the finite differences of earlier knots are still being written.
    lin: Vec<Mutex<Linearization>>,
    /// Which knots the current finite differences have finished.
    ready: Vec<AtomicBool>,
    /// `IterationStats::time_backward_overlapped` of the current iteration.
    time_backward_overlapped: f64,
    terminal_r: Vec<f64>,
    terminal_rx: Vec<f64>,
    nominal: Trajectory,
    rollouts: Vec<Rollout>,
    alphas: Vec<f64>,
    backward: Backward,
    gains: Vec<f64>,
    feedforward: Vec<f64>,
    quu: Vec<f64>,
    mu: f64,
    stats: Vec<IterationStats>,
}

impl<'m, R: Residual, RT: Residual> Ilqg<'m, R, RT> {
    /// Allocates every workspace for `problem` and rolls out its initial controls.
    ///
    /// Errors: [`IlqgError::Setting`] for an invalid setting (checked here: no solve starts
    /// from settings that cannot work), [`IlqgError::Sim`] if a Data cannot be made or the
    /// initial rollout fails.
    pub fn new(problem: Problem<'m, R, RT>, settings: IlqgSettings) -> Result<Self, IlqgError> {
        settings.validate()?;
        let model = problem.model;
        let s = model.sizes();
        let (nx, nu, horizon) = (s.nx(), s.nu, problem.horizon);
        let (lower, upper) = ctrl_bounds(model);
        let fd = FdSettings {
            eps: settings.fd_eps,
            centered: settings.fd_centered,
            substeps: problem.substeps,
            separate_trees: settings.fd_separate_trees,
        };
        let workers = rayon::current_num_threads().max(1);
        let linearizer = TrajectoryLinearizer::new(model, fd, workers)?;
        let terminal_linearizer = Linearizer::new(model, fd)?;
        let nr = problem.running_residual.dim();
        let nrt = problem.terminal_residual.dim();
        let n_rollouts = match settings.line_search {
            LineSearch::Parallel { steps } => steps.max(1),
            LineSearch::Armijo { .. } => 1,
        };
        let rollouts = (0..n_rollouts.max(1))
            .map(|_| Rollout::new(model, &problem.initial_state, horizon, nr, nrt))
            .collect::<SimResult<Vec<_>>>()?;
        let mut solver = Ilqg {
            nu,
            lower,
            upper,
            linearizer,
            terminal_linearizer,
            lin: (0..horizon)
                .map(|_| Mutex::new(Linearization::new(model, nr)))
                .collect(),
            ready: (0..horizon).map(|_| AtomicBool::new(false)).collect(),
            time_backward_overlapped: 0.0,
            terminal_r: vec![0.0; nrt],
            terminal_rx: vec![0.0; nrt * nx],
            nominal: Trajectory::new(&problem.initial_state, horizon, nu),
            rollouts,
            alphas: Vec::new(),
            backward: Backward::new(nx, nu),
            gains: vec![0.0; horizon * nu * nx],
            feedforward: vec![0.0; horizon * nu],
            quu: vec![0.0; horizon * nu * nu],
            mu: settings.regularization_initial,
            stats: Vec::with_capacity(settings.max_iterations),
            settings,
            problem,
        };
        solver.set_alphas();
        solver
            .nominal
            .ctrls
            .copy_from_slice(&solver.problem.initial_ctrls);
        solver.roll(0, 0.0, true);
        let r = &solver.rollouts[0];
        if let Some(e) = &r.error {
            return Err(e.clone().into());
        }
        solver.nominal.copy_from(&solver.rollouts[0].trajectory);
        Ok(solver)
    }

    /// The current nominal trajectory (the best found so far).
    pub fn nominal(&self) -> &Trajectory {
        &self.nominal
    }

    /// Feedback gains K (T × nu × nx, row-major per knot) of the last backward pass, in the
    /// tangent state `(dq, qvel, act)`.
    pub fn gains(&self) -> &[f64] {
        &self.gains
    }

    /// Feedforward terms k (T × nu) of the last backward pass.
    pub fn feedforward(&self) -> &[f64] {
        &self.feedforward
    }

    /// Regularized `Quu` per knot (T × nu × nu) of the last backward pass.
    pub fn quu(&self) -> &[f64] {
        &self.quu
    }

    /// Per-iteration statistics so far.
    pub fn stats(&self) -> &[IterationStats] {
        &self.stats
    }

    /// Current regularization μ.
    pub fn regularization(&self) -> f64 {
        self.mu
    }

    /// The problem being solved.
    pub fn problem(&self) -> &Problem<'m, R, RT> {
        &self.problem
    }

    /// The problem, to edit between iterations (cost weights, targets). Sizes must not change:
    /// the workspaces were allocated for them.
    pub fn problem_mut(&mut self) -> &mut Problem<'m, R, RT> {
        &mut self.problem
    }

    /// Gives the problem back (with the start state of the last solve).
    pub fn into_problem(self) -> Problem<'m, R, RT> {
        self.problem
    }

    /// Replaces the start state (MPC) and the nominal controls, and rolls them out open-loop.
    /// Errors: as the rollout.
    pub fn reset_start(&mut self, state: &crate::sim::State, ctrls: &[f64]) -> SimResult<()> {
        state.check_sizes(&self.problem.model.sizes())?;
        self.problem.initial_state.copy_from(state);
        self.nominal.ctrls.copy_from_slice(ctrls);
        self.roll(0, 0.0, true);
        if let Some(e) = &self.rollouts[0].error {
            return Err(e.clone());
        }
        self.nominal.copy_from(&self.rollouts[0].trajectory);
        Ok(())
    }

    /// MPC warm start: shifts the plan by one knot ([`Ilqg::shift_plan`]), makes `state` the
    /// new start, and re-rolls the shifted policy with its feedback from that state
    /// ([`Ilqg::reroll`]).
    ///
    /// Errors: [`SimError`] if the state does not fit or the re-roll fails.
    pub fn shift_and_reroll(&mut self, state: &crate::sim::State) -> SimResult<()> {
        self.shift_plan();
        self.reroll(state)
    }

    /// Shifts the plan by one knot: states, controls, gains and feedforward move one step
    /// earlier, and the last knot holds its control, gains and feedforward.
    pub fn shift_plan(&mut self) {
        let nu = self.nu;
        let horizon = self.problem.horizon;
        let per_knot = self.gains.len() / horizon;
        if horizon > 1 {
            self.nominal.states[..horizon].rotate_left(1);
            let last = horizon - 1;
            let (head, tail) = self.nominal.states.split_at_mut(last);
            tail[0].copy_from(&head[last - 1]);
            self.nominal.ctrls.rotate_left(nu);
            self.nominal
                .ctrls
                .copy_within((last - 1) * nu..last * nu, last * nu);
            self.gains.rotate_left(per_knot);
            self.gains
                .copy_within((last - 1) * per_knot..last * per_knot, last * per_knot);
            self.feedforward.rotate_left(nu);
            self.feedforward
                .copy_within((last - 1) * nu..last * nu, last * nu);
            self.quu.rotate_left(nu * nu);
        }
    }

    /// Makes `state` the start and re-rolls the current policy with its feedback from it,
    /// `u = ū + K (x ⊖ x̄)`, as the new nominal.
    ///
    /// Errors: [`SimError`] if the state does not fit or the re-roll fails.
    pub fn reroll(&mut self, state: &crate::sim::State) -> SimResult<()> {
        state.check_sizes(&self.problem.model.sizes())?;
        state.check_finite()?;
        self.problem.initial_state.copy_from(state);
        self.roll(0, 0.0, false);
        if let Some(e) = &self.rollouts[0].error {
            return Err(e.clone());
        }
        self.nominal.copy_from(&self.rollouts[0].trajectory);
        Ok(())
    }

    fn increase_mu(&mut self) {
        let s = &self.settings;
        self.mu = (self.mu * s.regularization_factor).max(s.regularization_min);
    }

    fn decrease_mu(&mut self) {
        let s = &self.settings;
        self.mu /= s.regularization_factor;
        if self.mu < s.regularization_min {
            self.mu = 0.0;
        }
    }

    fn gradient_measure(&self) -> f64 {
        let (nu, horizon) = (self.nu, self.problem.horizon);
        let total: f64 = (0..horizon)
            .map(|t| {
                (0..nu)
                    .map(|j| {
                        self.feedforward[t * nu + j].abs()
                            / (self.nominal.ctrls[t * nu + j].abs() + 1.0)
                    })
                    .fold(0.0, f64::max)
            })
            .sum();
        total / horizon as f64
    }

    /// One iteration. Returns the status if the solve should stop.
    ///
    /// Errors: as [`Ilqg::solve`].
    pub fn iterate(&mut self) -> Result<Option<IlqgStatus>, IlqgError> {
        let iteration = self.stats.len() + 1;
        let start = Instant::now();
        let (first, overlapped) = self.linearize_and_backward()?;
        self.time_backward_overlapped = overlapped;
        let mut first = Some(first);
        let time_fd = start.elapsed().as_secs_f64();
        let mut time_backward = 0.0;
        let mut time_line_search = 0.0;
        loop {
            // Backward pass, raising μ until it succeeds (the first one ran with the finite
            // differences).
            let t0 = Instant::now();
            let ok = loop {
                let outcome = match first.take() {
                    Some(outcome) => outcome,
                    None => self.backward_pass(),
                };
                match outcome {
                    Ok(_) => break true,
                    Err(_) => {
                        self.increase_mu();
                        if self.mu > self.settings.regularization_max {
                            break false;
                        }
                    }
                }
            };
            time_backward += t0.elapsed().as_secs_f64();
            if !ok {
                return Ok(Some(IlqgStatus::BackwardFailed));
            }
            let gradient = self.gradient_measure();
            // A small step only means convergence at small regularization (with a large μ
            // every step is small).
            let small_mu = self.mu <= 10.0 * self.settings.regularization_min;
            if gradient < self.settings.tolerance_gradient && iteration > 1 && small_mu {
                self.push_stats(
                    iteration,
                    0.0,
                    0.0,
                    0.0,
                    gradient,
                    time_fd,
                    time_backward,
                    time_line_search,
                );
                return Ok(Some(IlqgStatus::Converged));
            }
            let t1 = Instant::now();
            let chosen = self.line_search();
            time_line_search += t1.elapsed().as_secs_f64();
            match chosen {
                Some((i, alpha)) => {
                    let old = self.nominal.cost;
                    let new = self.rollouts[i].trajectory.cost;
                    let expected =
                        -(alpha * self.backward.dv[0] + alpha * alpha * self.backward.dv[1]);
                    let actual = old - new;
                    let mu_used = self.mu;
                    // Regularization schedule from the surprise z = actual / expected.
                    let z = if expected > 0.0 {
                        actual / expected
                    } else {
                        1.0
                    };
                    if z > 0.5 || alpha > 0.3 {
                        self.decrease_mu();
                    } else if z < 0.1 || alpha < 0.06 {
                        self.increase_mu();
                    }
                    self.nominal.copy_from(&self.rollouts[i].trajectory);
                    self.push_stats(
                        iteration,
                        expected,
                        actual,
                        alpha,
                        gradient,
                        time_fd,
                        time_backward,
                        time_line_search,
                    );
                    if let Some(last) = self.stats.last_mut() {
                        last.regularization = mu_used;
                    }
                    if actual < self.settings.tolerance_cost * old.abs().max(1e-12) {
                        return Ok(Some(IlqgStatus::Converged));
                    }
                    return Ok(None);
                }
                None => {
                    self.increase_mu();
                    if self.mu > self.settings.regularization_max {
                        self.push_stats(
                            iteration,
                            0.0,
                            0.0,
                            0.0,
                            gradient,
                            time_fd,
                            time_backward,
                            time_line_search,
                        );
                        return Ok(Some(IlqgStatus::NoImprovement));
                    }
                }
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn push_stats(
        &mut self,
        iteration: usize,
        expected: f64,
        actual: f64,
        step: f64,
        gradient: f64,
        time_fd: f64,
        time_backward: f64,
        time_line_search: f64,
    ) {
        self.stats.push(IterationStats {
            iteration,
            cost: self.nominal.cost,
            expected_reduction: expected,
            actual_reduction: actual,
            step,
            regularization: self.mu,
            active_constraints: self.backward.active,
            gradient,
            time_fd,
            time_backward_overlapped: self.time_backward_overlapped,
            time_backward,
            time_line_search,
        });
    }

    /// Iterates until convergence or `max_iterations`, calling `progress` after each
    /// iteration with its statistics; `ControlFlow::Break` from it ends the solve with
    /// [`IlqgStatus::Stopped`] (every accepted step lowers the cost, so the nominal is the
    /// best plan so far).
    ///
    /// Errors: as [`Ilqg::solve`].
    pub fn solve_with_progress(
        &mut self,
        mut progress: impl FnMut(&IterationStats) -> std::ops::ControlFlow<()>,
    ) -> Result<IlqgOutcome, IlqgError> {
        let mut status = IlqgStatus::MaxIterations;
        let start = self.stats.len();
        for _ in 0..self.settings.max_iterations {
            let stop = self.iterate()?;
            let flow = self
                .stats
                .last()
                .map_or(std::ops::ControlFlow::Continue(()), &mut progress);
            if let Some(s) = stop {
                status = s;
                break;
            }
            if flow.is_break() {
                status = IlqgStatus::Stopped;
                break;
            }
        }
        Ok(IlqgOutcome {
            status,
            iterations: self.stats.len() - start,
            cost: self.nominal.cost,
        })
    }

    /// Iterates until convergence or `max_iterations`.
    ///
    /// Errors: [`IlqgError::Sim`] from the finite differences (an engine error or an
    /// unstable nominal trajectory); line-search rollouts that fail only count as rejected
    /// steps, and a backward pass that fails at every regularization ends the solve with
    /// [`IlqgStatus::BackwardFailed`] (a status, not an error).
    pub fn solve(&mut self) -> Result<IlqgOutcome, IlqgError> {
        self.solve_with_progress(|_| std::ops::ControlFlow::Continue(()))
    }
}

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

mod backward;
mod planner;
mod rollout;

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;

pub use backward::Regularization;
pub use planner::IlqgPlanner;
pub use rollout::Trajectory;

use backward::{Backward, BackwardFailure, Gains, SweepInputs};
use rollout::{Policy, Rollout};

use super::cost::Residual;
use super::problem::{Problem, ctrl_bounds};
use crate::sim::linearize::{FdSettings, Linearization, Linearizer, TrajectoryLinearizer};
use crate::sim::{SimError, SimResult};

/// How the step size is chosen.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LineSearch {
    /// `steps` step sizes log-spaced from 1 down to `min_step`, rolled out in parallel; the
    /// cheapest wins (ties go to the larger step). MJPC's choice; uses every core.
    Parallel {
        /// Number of step sizes. Default 10.
        steps: usize,
    },
    /// Backtracking from α = 1 by `factor` until the actual improvement is at least `armijo`
    /// times the expected one (one rollout at a time; cheap when α = 1 is usually accepted).
    Armijo {
        /// Backtracking factor in (0, 1). Default 0.5.
        factor: f64,
        /// Required fraction of the expected improvement. Default 0.1.
        armijo: f64,
    },
}

/// Settings of [`Ilqg`]; defaults after MJPC and Tassa's `iLQG.m`. In a config file, missing
/// fields take their defaults and unknown fields are an error.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IlqgSettings {
    /// Maximum iterations. Default 100.
    pub max_iterations: usize,
    /// Converged when an accepted step improves the cost by less than this, relative. Default
    /// 1e-7.
    pub tolerance_cost: f64,
    /// Converged when the mean over knots of `max_i |k_i| / (|ū_i| + 1)` is below this while
    /// μ ≤ 10 · `regularization_min`. Default 1e-4.
    pub tolerance_gradient: f64,
    /// Line-search mode. Default parallel with 10 steps.
    pub line_search: LineSearch,
    /// Smallest step size. Default 1e-3.
    pub min_step: f64,
    /// Initial regularization μ. Default 1.
    pub regularization_initial: f64,
    /// Multiplicative change of μ. Default 2.
    pub regularization_factor: f64,
    /// Smallest non-zero μ (a decrease below it sets μ = 0). Default 1e-6.
    pub regularization_min: f64,
    /// Largest μ before giving up. Default 1e10.
    pub regularization_max: f64,
    /// Where μ enters. Default [`Regularization::Control`].
    pub regularization: Regularization,
    /// Finite-difference step (tangent units). Default 1e-6.
    pub fd_eps: f64,
    /// Centered finite differences. Default false.
    pub fd_centered: bool,
    /// Let kinematic trees that nothing couples at a knot share finite-difference runs
    /// ([`FdSettings::separate_trees`]). Default true.
    pub fd_separate_trees: bool,
}

impl Default for IlqgSettings {
    fn default() -> Self {
        IlqgSettings {
            max_iterations: 100,
            tolerance_cost: 1e-7,
            tolerance_gradient: 1e-4,
            line_search: LineSearch::Parallel { steps: 10 },
            min_step: 1e-3,
            regularization_initial: 1.0,
            regularization_factor: 2.0,
            regularization_min: 1e-6,
            regularization_max: 1e10,
            regularization: Regularization::Control,
            fd_eps: 1e-6,
            fd_centered: false,
            fd_separate_trees: true,
        }
    }
}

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
    /// Errors: [`SimError`] if a Data cannot be made or the initial rollout fails.
    pub fn new(problem: Problem<'m, R, RT>, settings: IlqgSettings) -> SimResult<Self> {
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
            return Err(e.clone());
        }
        solver.nominal.copy_from(&solver.rollouts[0].trajectory);
        Ok(solver)
    }

    fn set_alphas(&mut self) {
        self.alphas.clear();
        let n = self.rollouts.len();
        let min = self.settings.min_step.clamp(1e-12, 1.0);
        for i in 0..n {
            let f = if n > 1 {
                i as f64 / (n - 1) as f64
            } else {
                0.0
            };
            self.alphas.push(min.powf(f));
        }
    }

    /// Rolls out rollout `i` with step `alpha`; `open_loop` ignores the gains.
    fn roll(&mut self, i: usize, alpha: f64, open_loop: bool) {
        let p = &self.problem;
        let zero_gains;
        let gains: &[f64] = if open_loop {
            zero_gains = vec![0.0; self.gains.len()];
            &zero_gains
        } else {
            &self.gains
        };
        let policy = Policy {
            nominal: &self.nominal,
            gains,
            feedforward: &self.feedforward,
            alpha,
            lower: &self.lower,
            upper: &self.upper,
            constraints: p.ctrl_constraints.as_ref(),
        };
        self.rollouts[i].run(
            p.model,
            &p.initial_state,
            p.substeps,
            &p.running,
            &p.running_residual,
            &p.terminal,
            &p.terminal_residual,
            &policy,
        );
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

    /// Linearizes the nominal trajectory (the terminal residual, then the knots from the last
    /// to the first) and runs the first backward pass at the current μ alongside: knot t
    /// enters the sweep as soon as it and every later knot are linearized, on whichever worker
    /// is free (the sweep is sequential and its numbers are those of [`Backward::run`]).
    /// Returns that pass's outcome and its thread-seconds during the finite differences.
    /// Errors: a finite-difference error.
    fn linearize_and_backward(&mut self) -> SimResult<(Result<f64, BackwardFailure>, f64)> {
        let p = &mut self.problem;
        let horizon = p.horizon;
        self.terminal_linearizer.residual_jacobian(
            p.model,
            &self.nominal.states[horizon],
            &p.terminal_residual,
            &mut self.terminal_rx,
            &mut self.terminal_r,
        )?;
        for r in &self.ready {
            r.store(false, Ordering::Relaxed);
        }
        let total = self
            .backward
            .begin(&mut p.terminal, &self.terminal_r, &self.terminal_rx);
        let inputs = sweep_inputs(
            &self.nominal.ctrls,
            (&self.lower, &self.upper),
            self.mu,
            &self.settings,
            p.ctrl_constraints.as_ref(),
        );
        let job = Mutex::new(SweepJob {
            backward: &mut self.backward,
            running: &mut p.running,
            out: Gains {
                gains: &mut self.gains,
                feedforward: &mut self.feedforward,
                quu: &mut self.quu,
            },
            remaining: horizon,
            total,
            failure: None,
            seconds: 0.0,
        });
        let (lin, ready) = (&self.lin, &self.ready);
        // Called by a worker that just finished a knot: advance the sweep as far as the
        // finished knots allow, unless another worker is at it (then that one will).
        let advance = || {
            loop {
                let Ok(mut sweep) = job.try_lock() else {
                    return;
                };
                sweep.advance(lin, ready, &inputs);
                let waiting = sweep.waiting_on();
                drop(sweep);
                // A knot that finished while this worker held the sweep: take it too.
                match waiting {
                    Some(t) if ready[t].load(Ordering::Acquire) => continue,
                    _ => return,
                }
            }
        };
        self.linearizer.linearize_from_the_end(
            p.model,
            &self.nominal.states[..horizon],
            &self.nominal.ctrls,
            &p.running_residual,
            lin,
            |t| {
                ready[t].store(true, Ordering::Release);
                advance();
            },
        )?;
        let mut sweep = job.into_inner().unwrap_or_else(|e| e.into_inner());
        let overlapped = sweep.seconds;
        // The knots no worker got to (all are finished now).
        sweep.advance(lin, ready, &inputs);
        let outcome = match sweep.failure {
            Some(failure) => Err(failure),
            None => Ok(sweep.total),
        };
        Ok((outcome, overlapped))
    }

    fn backward_pass(&mut self) -> Result<f64, BackwardFailure> {
        let p = &mut self.problem;
        let mut out = Gains {
            gains: &mut self.gains,
            feedforward: &mut self.feedforward,
            quu: &mut self.quu,
        };
        let inputs = sweep_inputs(
            &self.nominal.ctrls,
            (&self.lower, &self.upper),
            self.mu,
            &self.settings,
            p.ctrl_constraints.as_ref(),
        );
        self.backward.run(
            &mut p.running,
            &mut p.terminal,
            &self.terminal_r,
            &self.terminal_rx,
            &self.lin,
            &inputs,
            &mut out,
        )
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

    /// Line search: returns (index of the chosen rollout, step) or None.
    fn line_search(&mut self) -> Option<(usize, f64)> {
        let cost = self.nominal.cost;
        match self.settings.line_search {
            LineSearch::Parallel { .. } => {
                let p = &self.problem;
                let policy_parts = (&self.nominal, &self.gains, &self.feedforward);
                let (lower, upper) = (&self.lower, &self.upper);
                self.rollouts
                    .par_iter_mut()
                    .zip(self.alphas.par_iter())
                    .for_each(|(r, &alpha)| {
                        let policy = Policy {
                            nominal: policy_parts.0,
                            gains: policy_parts.1,
                            feedforward: policy_parts.2,
                            alpha,
                            lower,
                            upper,
                            constraints: p.ctrl_constraints.as_ref(),
                        };
                        r.run(
                            p.model,
                            &p.initial_state,
                            p.substeps,
                            &p.running,
                            &p.running_residual,
                            &p.terminal,
                            &p.terminal_residual,
                            &policy,
                        );
                    });
                let mut best: Option<(usize, f64)> = None;
                for (i, r) in self.rollouts.iter().enumerate() {
                    let c = r.trajectory.cost;
                    if c < cost && best.is_none_or(|(_, b)| c < b) {
                        best = Some((i, c));
                    }
                }
                best.map(|(i, _)| (i, self.alphas[i]))
            }
            LineSearch::Armijo { factor, armijo } => {
                let mut alpha = 1.0;
                while alpha >= self.settings.min_step {
                    self.roll(0, alpha, false);
                    let new = self.rollouts[0].trajectory.cost;
                    let expected =
                        -(alpha * self.backward.dv[0] + alpha * alpha * self.backward.dv[1]);
                    let actual = cost - new;
                    if actual > 0.0 && (expected <= 0.0 || actual >= armijo * expected) {
                        return Some((0, alpha));
                    }
                    alpha *= factor;
                }
                None
            }
        }
    }

    /// One iteration. Returns the status if the solve should stop.
    pub fn iterate(&mut self) -> SimResult<Option<IlqgStatus>> {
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
    /// iteration with its statistics.
    ///
    /// Errors: as [`Ilqg::solve`].
    pub fn solve_with_progress(
        &mut self,
        mut progress: impl FnMut(&IterationStats),
    ) -> SimResult<IlqgOutcome> {
        let mut status = IlqgStatus::MaxIterations;
        let start = self.stats.len();
        for _ in 0..self.settings.max_iterations {
            let stop = self.iterate()?;
            if let Some(s) = self.stats.last() {
                progress(s);
            }
            if let Some(s) = stop {
                status = s;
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
    /// Errors: a [`SimError`] from the finite differences (an engine error or an unstable
    /// nominal trajectory); line-search rollouts that fail only count as rejected steps.
    pub fn solve(&mut self) -> SimResult<IlqgOutcome> {
        self.solve_with_progress(|_| {})
    }
}

impl From<backward::BackwardFailure> for SimError {
    fn from(f: backward::BackwardFailure) -> Self {
        SimError::InvalidArgument(format!("backward pass failed at knot {}", f.knot))
    }
}

/// What a backward pass reads besides the knots, from the solver's parts (a function, not a
/// method: the callers hold the problem's cost terms mutably at the same time).
fn sweep_inputs<'a>(
    ctrls: &'a [f64],
    (lower, upper): (&'a [f64], &'a [f64]),
    mu: f64,
    settings: &IlqgSettings,
    constraints: Option<&'a super::problem::CtrlConstraints>,
) -> SweepInputs<'a> {
    SweepInputs {
        ctrls,
        lower,
        upper,
        mu,
        kind: settings.regularization,
        constraints,
    }
}

/// The first backward pass of an iteration while the finite differences run: the sweep's
/// state, advanced knot by knot by whichever worker holds it.
struct SweepJob<'a> {
    backward: &'a mut Backward,
    running: &'a mut super::cost::Terms,
    out: Gains<'a>,
    /// Knots not yet swept: the next is `remaining − 1`.
    remaining: usize,
    total: f64,
    failure: Option<BackwardFailure>,
    /// Seconds spent in `advance`.
    seconds: f64,
}

impl SweepJob<'_> {
    /// Sweeps every knot whose linearization (and every later one) is finished.
    fn advance(
        &mut self,
        lin: &[Mutex<Linearization>],
        ready: &[AtomicBool],
        inputs: &SweepInputs<'_>,
    ) {
        let start = Instant::now();
        while let Some(t) = self.waiting_on() {
            if !ready[t].load(Ordering::Acquire) {
                break;
            }
            let l = lin[t].lock().unwrap_or_else(|e| e.into_inner());
            match self
                .backward
                .step(t, self.running, &l, inputs, &mut self.out)
            {
                Ok(cost) => self.total += cost,
                Err(failure) => self.failure = Some(failure),
            }
            self.remaining -= 1;
        }
        self.seconds += start.elapsed().as_secs_f64();
    }

    /// The knot the sweep needs next, if it is not done or failed.
    fn waiting_on(&self) -> Option<usize> {
        (self.failure.is_none() && self.remaining > 0).then(|| self.remaining - 1)
    }
}

impl crate::settings::Validate for IlqgSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{at_least, between, non_negative, positive};
        at_least("max_iterations", self.max_iterations, 1)?;
        non_negative("tolerance_cost", self.tolerance_cost)?;
        non_negative("tolerance_gradient", self.tolerance_gradient)?;
        match self.line_search {
            LineSearch::Parallel { steps } => at_least("line_search.steps", steps, 1)?,
            LineSearch::Armijo { factor, armijo } => {
                between("line_search.factor", factor, 0.0, 1.0)?;
                between("line_search.armijo", armijo, 0.0, 1.0)?;
            }
        }
        between("min_step", self.min_step, 0.0, 1.0 + f64::EPSILON)?;
        non_negative("regularization_initial", self.regularization_initial)?;
        if !(self.regularization_factor.is_finite() && self.regularization_factor > 1.0) {
            return Err(crate::settings::SettingError::new(
                "regularization_factor",
                self.regularization_factor,
                "must be finite and > 1",
            ));
        }
        positive("regularization_min", self.regularization_min)?;
        positive("regularization_max", self.regularization_max)?;
        if self.regularization_max < self.regularization_min {
            return Err(crate::settings::SettingError::new(
                "regularization_max",
                self.regularization_max,
                format!("must be ≥ regularization_min ({})", self.regularization_min),
            ));
        }
        positive("fd_eps", self.fd_eps)
    }
}

//! Tasks: what to do on a model. Every task is an environment ([`Task`]: reset distribution,
//! actions, observation, reward, goal, success); a task an optimizer can plan on adds its
//! planning cost ([`PlanningTask`]: residuals and terms, a nominal start state, a horizon,
//! planning stages) — MJPC's "task = model + residual".
//!
//! - [`environment`]: the [`Task`] trait, [`StepEval`], [`TaskError`];
//! - [`planning`]: what planning tasks share as environments (reset noise, reward = − cost);
//! - [`pendulum`] and [`cartpole`]: swing-up and balance;
//! - [`peg`]: 2D and 3D peg insertion (GPS's benchmark), with hole offsets as conditions;
//! - [`swimmer`], [`walker`], [`octopus`]: GPS's swimming, walking and octopus-arm reaching
//!   tasks (NIPS 2014) on our own models;
//! - [`reach`]: DMP tracking on arms (episodic movement-primitive tasks);
//! - [`adroit`]: the four ADROIT hand tasks of the DAPG paper;
//! - [`registry`]: every task by name (constructor, model file, settings file
//!   `configs/<task>.toml`).

pub mod adroit;
pub mod cartpole;
pub mod environment;
pub mod octopus;
pub mod peg;
pub mod pendulum;
pub mod planning;
pub mod reach;
pub mod registry;
pub mod swimmer;
pub mod walker;

pub use environment::{AtParams, OneCondition, StepEval, Task, TaskError};
pub use planning::{Observation, PlanningTaskSettings, ResetNoise};

use crate::control::cost::{Residual, Term};
use crate::control::problem::{Problem, ProblemError};
use crate::sim::{Model, State};

/// A task an optimizer plans on: an environment ([`Task`]) with a planning cost. Its reward
/// as an environment is minus that cost ([`planning::step`]).
pub trait PlanningTask: Task {
    /// The running residual type.
    type Running: Residual + Clone + Send;
    /// The terminal residual type.
    type Terminal: Residual + Clone + Send;

    /// The start state of the current condition, without noise.
    fn initial_state(&self) -> State;
    /// Sets the number of control steps in a plan (and an episode).
    fn set_horizon(&mut self, horizon: usize);
    /// Initial guess of the controls (T × nu; empty = zeros).
    fn initial_ctrls(&self) -> Vec<f64> {
        Vec::new()
    }
    /// Running cost terms and their residual.
    fn running(&self) -> (Vec<Term>, Self::Running);
    /// Terminal cost terms and their residual.
    fn terminal(&self) -> (Vec<Term>, Self::Terminal);
    /// The iLQG settings this task plans best with: the `[ilqg]` table of its settings file
    /// (`configs/<task>.toml`, [`registry`]) over the defaults; the defaults for a task that
    /// is not registered.
    fn ilqg_settings(&self) -> crate::control::ilqg::IlqgSettings {
        registry::table_or_default(self.name(), "ilqg")
    }
    /// The predictive-sampling settings this task's sampling MPC works best with (horizon in
    /// control steps): the `[mpc.sampling]` table of its settings file over the defaults.
    fn sampling_settings(&self) -> crate::control::sampling::SamplingSettings {
        registry::table_or_default(self.name(), "mpc.sampling")
    }
    /// Number of planning stages (continuation): stage 0 is the easiest version of the task,
    /// the last is the task itself; each stage starts from the previous stage's plan.
    /// Default 1.
    fn stages(&self) -> usize {
        1
    }
    /// Selects a planning stage (see [`PlanningTask::stages`]); the last one by default.
    fn set_stage(&mut self, _stage: usize) {}
    /// The condition the task is in (see [`Task::conditions`]). Default 0.
    fn condition(&self) -> usize {
        0
    }
    /// Moves the task to `condition` (peg insertion: moves the hole). Default: only
    /// condition 0 exists. Errors: [`TaskError::Condition`].
    fn set_condition(&mut self, condition: usize) -> Result<(), TaskError> {
        environment::check_condition(self, condition)
    }
    /// The start-state noise of the reset distribution.
    fn reset_noise(&self) -> ResetNoise;
    /// Sets the start-state noise. Errors: [`TaskError::Setting`] for a negative or
    /// non-finite deviation (nothing changes then).
    fn set_reset_noise(&mut self, noise: ResetNoise) -> Result<(), TaskError>;
    /// Sets what the observation holds ([`Observation`]; [`Task::obs_dim`] follows).
    /// Errors: [`TaskError::Setting`] for a kind the task does not have (the default: only
    /// `full`).
    fn set_observation(&mut self, observation: Observation) -> Result<(), TaskError> {
        match observation {
            Observation::Full => Ok(()),
            other => Err(TaskError::Setting {
                task: self.name(),
                setting: "task.observation",
                value: other.name().to_string(),
                expected: "is not one of this task's (it observes its full state: `full`)",
            }),
        }
    }
    /// Whether the final state of an episode counts as success.
    fn success(&self, final_state: &State) -> bool;
    /// Named scalar measures of the final state, for reports (distances, angles …).
    fn measures(&self, final_state: &State) -> Vec<(&'static str, f64)>;
    /// The distance to the target of a final state, lower is better, for the NIPS 2014
    /// comparison (`gps --compare`; peg: from the peg's bottom to the slot floor's centre, m).
    /// Default none: the comparison then ranks by the trajectory's planning cost.
    fn target_distance(&self, _final_state: &State) -> Option<f64> {
        None
    }

    /// The iLQG problem of this task from its start state (current condition and stage).
    fn problem(&self) -> Result<Problem<'_, Self::Running, Self::Terminal>, ProblemError> {
        let (running, running_residual) = self.running();
        let (terminal, terminal_residual) = self.terminal();
        Problem::new(
            self.model(),
            running,
            running_residual,
            terminal,
            terminal_residual,
            self.horizon(),
            self.frame_skip(),
            self.initial_state(),
            self.initial_ctrls(),
        )
    }
}

/// Angle wrapped into (−π, π].
pub fn wrap_angle(angle: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let wrapped = (angle + pi).rem_euclid(std::f64::consts::TAU) - pi;
    if wrapped <= -pi {
        wrapped + std::f64::consts::TAU
    } else {
        wrapped
    }
}

/// The result of [`plan`].
pub struct Plan {
    /// How the last stage's solve ended.
    pub outcome: crate::control::ilqg::IlqgOutcome,
    /// Statistics of every iteration, all stages in order.
    pub stats: Vec<crate::control::ilqg::IterationStats>,
    /// The planned controls (T × nu).
    pub ctrls: Vec<f64>,
    /// The planned states (T + 1).
    pub states: Vec<State>,
    /// The time-varying linear-Gaussian controller of the plan.
    pub controller: crate::control::tvlg::LinearGaussianController,
    /// Whether the plan's final state is a success.
    pub success: bool,
    /// The task's measures of the final state.
    pub measures: Vec<(&'static str, f64)>,
}

/// Errors of [`plan`].
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The problem could not be built.
    #[error(transparent)]
    Problem(#[from] ProblemError),
    /// The simulator failed.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// iLQG could not start or continue.
    #[error(transparent)]
    Ilqg(#[from] crate::control::ilqg::IlqgError),
    /// The controller could not be formed.
    #[error(transparent)]
    Controller(#[from] crate::control::tvlg::ControllerError),
}

/// Iterations at most for a planning stage before the last.
pub const EARLY_STAGE_ITERATIONS: usize = 40;

/// Offline iLQG from the task's start state, through its planning stages.
pub fn plan<T: PlanningTask>(
    task: &mut T,
    settings: crate::control::ilqg::IlqgSettings,
    covariance_scale: f64,
) -> Result<Plan, PlanError> {
    plan_with_progress(task, settings, covariance_scale, |_, _| {
        std::ops::ControlFlow::Continue(())
    })
}

/// [`plan`], calling `progress(stage, stats)` after every iteration.
pub fn plan_with_progress<T: PlanningTask>(
    task: &mut T,
    settings: crate::control::ilqg::IlqgSettings,
    covariance_scale: f64,
    mut progress: impl FnMut(usize, &crate::control::ilqg::IterationStats) -> std::ops::ControlFlow<()>,
) -> Result<Plan, PlanError> {
    let stages = task.stages().max(1);
    let mut ctrls = task.initial_ctrls();
    let mut stats = Vec::new();
    let mut last = None;
    for stage in 0..stages {
        task.set_stage(stage);
        let mut problem = task.problem()?;
        if !ctrls.is_empty() {
            problem.initial_ctrls.copy_from_slice(&ctrls);
        }
        // Earlier stages only have to bring the plan near: fewer iterations.
        let mut stage_settings = settings;
        if stage + 1 < stages {
            stage_settings.max_iterations = settings.max_iterations.min(EARLY_STAGE_ITERATIONS);
        }
        let mut solver = crate::control::ilqg::Ilqg::new(problem, stage_settings)?;
        let outcome = solver.solve_with_progress(|s| progress(stage, s))?;
        stats.extend_from_slice(solver.stats());
        ctrls = solver.nominal().ctrls.clone();
        let stopped = outcome.status == crate::control::ilqg::IlqgStatus::Stopped;
        if stage + 1 == stages || stopped {
            let controller = crate::control::tvlg::LinearGaussianController::from_ilqg(
                &solver,
                covariance_scale,
            )?;
            let states = solver.nominal().states.clone();
            last = Some((outcome, controller, states));
        }
        if stopped {
            break;
        }
    }
    let (outcome, controller, states) = last.expect("at least one stage");
    let final_state = states.last().expect("T + 1 states");
    let success = task.success(final_state);
    let measures = task.measures(final_state);
    Ok(Plan {
        outcome,
        stats,
        ctrls,
        states,
        controller,
        success,
        measures,
    })
}

/// Checks that `model` has the shape a task needs: errors with
/// [`crate::sim::SimError::ModelMismatch`] naming the task and both shapes.
pub fn require_shape(
    model: &Model,
    task: &str,
    nq: usize,
    nv: usize,
    nu: usize,
) -> crate::sim::SimResult<()> {
    let s = model.sizes();
    if (s.nq, s.nv, s.nu) == (nq, nv, nu) {
        return Ok(());
    }
    Err(crate::sim::SimError::ModelMismatch(format!(
        "the {task} task needs nq = {nq}, nv = {nv}, nu = {nu}; {} has {} / {} / {}",
        model.source(),
        s.nq,
        s.nv,
        s.nu
    )))
}

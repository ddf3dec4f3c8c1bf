//! [`Task`]: what every task is to an environment — the reset distribution (conditions and
//! their parameters, start-state noise), the action → ctrl map, the observation, the control
//! step with its reward / goal / termination, the horizon and the episode's success rule.
//! [`crate::env::TaskEnv`] drives it; [`crate::task::PlanningTask`] extends it with the
//! planning cost an optimizer minimizes.

use crate::control::cost::CostError;
use crate::models::ModelPathError;
use crate::sim::{Data, Model, SimError};

/// What one control step earned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepEval {
    /// The reward of the step.
    pub reward: f64,
    /// Whether the task's per-step goal holds (gymnasium's `info["success"]`). Planning tasks
    /// judge their goal on the final state only: it is `false` before the last step.
    pub goal: bool,
    /// Whether the episode ends here (a failure state such as a dropped pen).
    pub terminated: bool,
}

/// Errors of the task layer.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// The simulator refused something (a missing name, a bad file, an unstable step).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The model has other dimensions than the task requires.
    #[error("{task}: the model has {what} = {got}, the task needs {expected}")]
    ModelDimension {
        /// The task.
        task: &'static str,
        /// Which dimension (nq, nv, nu).
        what: &'static str,
        /// The task's value.
        expected: usize,
        /// The model's value.
        got: usize,
    },
    /// The task's movement primitive could not be built (the reach task's DMP).
    #[error("the task's DMP: {0}")]
    Dmp(#[from] crate::dmp::DmpError),
    /// No task of that name is registered ([`crate::task::registry`]).
    #[error("unknown task {name:?} (the tasks: {known})")]
    UnknownTask {
        /// The name asked for.
        name: String,
        /// The registered names, comma-separated.
        known: String,
    },
    /// The model file could not be found (the ADROIT models not fetched, say).
    #[error(transparent)]
    ModelPath(#[from] ModelPathError),
    /// The task's cost terms do not fit its residuals (a task defined inconsistently).
    #[error("the {task} task's cost: {source}")]
    Cost {
        /// The task.
        task: &'static str,
        /// What the cost layer said.
        source: CostError,
    },
    /// A condition index beyond the task's conditions.
    #[error("{task} has conditions 0..{conditions}, not {condition}")]
    Condition {
        /// The task.
        task: &'static str,
        /// The index asked for.
        condition: usize,
        /// How many there are.
        conditions: usize,
    },
    /// A reset-distribution or task setting out of range (named, with the value).
    #[error("{task}: {setting} = {value} {expected}")]
    Setting {
        /// The task.
        task: &'static str,
        /// The setting's name.
        setting: &'static str,
        /// Its value, printed.
        value: String,
        /// What it must be ("must be finite and ≥ 0").
        expected: &'static str,
    },
}

/// A task an [`crate::env::Env`] can run. It owns its model: resets may edit model fields
/// (ADROIT moves the door, the board, the ball and the target; peg insertion moves the hole),
/// so every environment holds its own copy (`Clone`).
///
/// An episode: [`Task::reset`] (condition `c` of [`Task::conditions`], noise from the rng),
/// then up to [`Task::horizon`] control steps, each [`Task::action_to_ctrl`] then
/// [`Task::step`] ([`Task::frame_skip`] physics steps) and [`Task::observe`]. It succeeds with
/// at least [`Task::success_goal_steps`] goal steps.
pub trait Task: Clone + Send + Sync {
    /// What [`Task::step`] keeps between steps of one episode (buffers of the planning cost);
    /// the environment owns it and resets it to `Default` at every episode start.
    type Scratch: Default + Send;

    /// Short name (`door`, `peg2d`, …).
    fn name(&self) -> &'static str;
    /// The model (with the current episode's reset parameters written in).
    fn model(&self) -> &Model;
    /// Observation dimension.
    fn obs_dim(&self) -> usize;
    /// Action dimension.
    fn action_dim(&self) -> usize;
    /// Physics steps per control step.
    fn frame_skip(&self) -> usize;
    /// Control steps in an episode.
    fn horizon(&self) -> usize;
    /// Goal steps an episode needs to count as a success (planning tasks: 1, the final state).
    fn success_goal_steps(&self) -> usize;
    /// Conditions of the reset distribution (peg insertion: the hole offsets). Default 1.
    fn conditions(&self) -> usize {
        1
    }
    /// Writes the controls (nu) of `action` (action_dim).
    fn action_to_ctrl(&self, action: &[f64], ctrl: &mut [f64]);
    /// The range of each action entry (low, high), for a declared action space (Gymnasium's
    /// `Box`): by default, when actions are controls (action_dim = nu), the actuators'
    /// control ranges (±∞ for an unlimited one); else ±∞.
    fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.action_dim();
        let ranges = self.model().ctrl_ranges();
        if ranges.len() == n {
            ranges
                .iter()
                .map(|r| r.unwrap_or((f64::NEG_INFINITY, f64::INFINITY)))
                .unzip()
        } else {
            (vec![f64::NEG_INFINITY; n], vec![f64::INFINITY; n])
        }
    }
    /// Starts an episode in `condition` (< [`Task::conditions`]): draws and writes the reset
    /// parameters with `rng`, resets `data` to the task's start state (with its noise), and
    /// runs a forward pass. Errors: [`TaskError::Condition`], the engine's.
    fn reset(
        &mut self,
        condition: usize,
        rng: &mut dyn rand::RngCore,
        data: &mut Data,
    ) -> Result<(), TaskError>;
    /// Writes the observation (obs_dim) of `data` as it is after a control step.
    fn observe(&self, data: &Data, obs: &mut [f64]);
    /// One control step: applies `ctrl` (nu) for [`Task::frame_skip`] physics steps and
    /// returns the step's reward, goal flag and termination; `last` is true on the episode's
    /// final step (planning tasks add their terminal cost and judge their goal then).
    /// Errors: the simulator's (an unstable state, a NaN control).
    fn step(
        &self,
        scratch: &mut Self::Scratch,
        data: &mut Data,
        ctrl: &[f64],
        last: bool,
    ) -> Result<StepEval, TaskError>;
    /// The current reset parameters (the model fields a reset randomizes).
    fn params(&self) -> Vec<f64>;
    /// Writes reset parameters into the model. Errors: [`SimError::Dimension`] for a wrong
    /// length, [`SimError::NonFinite`].
    fn set_params(&mut self, params: &[f64]) -> Result<(), TaskError>;
}

/// Checks a condition index. Errors: [`TaskError::Condition`].
pub fn check_condition<T: Task>(task: &T, condition: usize) -> Result<(), TaskError> {
    if condition < task.conditions() {
        Ok(())
    } else {
        Err(TaskError::Condition {
            task: task.name(),
            condition,
            conditions: task.conditions(),
        })
    }
}

/// The [`Task`] methods a wrapper around `self.task` forwards unchanged (all but `reset` and
/// `conditions`, which the wrappers define).
macro_rules! forward_task_methods {
    () => {
        type Scratch = T::Scratch;
        fn name(&self) -> &'static str {
            self.task.name()
        }
        fn model(&self) -> &Model {
            self.task.model()
        }
        fn obs_dim(&self) -> usize {
            self.task.obs_dim()
        }
        fn action_dim(&self) -> usize {
            self.task.action_dim()
        }
        fn frame_skip(&self) -> usize {
            self.task.frame_skip()
        }
        fn horizon(&self) -> usize {
            self.task.horizon()
        }
        fn success_goal_steps(&self) -> usize {
            self.task.success_goal_steps()
        }
        fn action_to_ctrl(&self, action: &[f64], ctrl: &mut [f64]) {
            self.task.action_to_ctrl(action, ctrl)
        }
        fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
            self.task.action_bounds()
        }
        fn observe(&self, data: &Data, obs: &mut [f64]) {
            self.task.observe(data, obs)
        }
        fn step(
            &self,
            scratch: &mut Self::Scratch,
            data: &mut Data,
            ctrl: &[f64],
            last: bool,
        ) -> Result<StepEval, TaskError> {
            self.task.step(scratch, data, ctrl, last)
        }
        fn params(&self) -> Vec<f64> {
            self.task.params()
        }
        fn set_params(&mut self, params: &[f64]) -> Result<(), TaskError> {
            self.task.set_params(params)
        }
    };
}

/// A task restricted to one of its conditions: every episode resets in `condition` (for a
/// learner compared with a planner on that condition alone, as `gps --compare` does).
#[derive(Debug, Clone)]
pub struct OneCondition<T: Task> {
    /// The task.
    pub task: T,
    /// The condition every episode resets in.
    pub condition: usize,
}

impl<T: Task> OneCondition<T> {
    /// `task` in `condition`. Errors: [`TaskError::Condition`] for a condition it lacks.
    pub fn new(task: T, condition: usize) -> Result<OneCondition<T>, TaskError> {
        check_condition(&task, condition)?;
        Ok(OneCondition { task, condition })
    }
}

impl<T: Task> Task for OneCondition<T> {
    forward_task_methods!();
    /// Resets in the fixed condition whatever `condition` says (there is only one).
    fn reset(
        &mut self,
        _condition: usize,
        rng: &mut dyn rand::RngCore,
        data: &mut Data,
    ) -> Result<(), TaskError> {
        self.task.reset(self.condition, rng, data)
    }
}

/// A task whose conditions are given reset parameters ([`Task::params`]; the pegs' hole
/// offsets, a target's position): episode condition `c` resets as the task's condition 0
/// does (its start state and reset noise), then takes `params[c]` (for held-out positions
/// between the training ones: the tasks whose conditions move a target, not the start).
#[derive(Debug, Clone)]
pub struct AtParams<T: Task> {
    /// The task.
    pub task: T,
    /// The reset parameters of each condition.
    pub params: Vec<Vec<f64>>,
}

impl<T: Task> AtParams<T> {
    /// `task` with one condition per entry of `params`.
    ///
    /// Errors: [`TaskError::Condition`] for no entries; the task's [`Task::set_params`]
    /// errors for an entry it refuses (a wrong length, a NaN).
    pub fn new(task: T, params: Vec<Vec<f64>>) -> Result<AtParams<T>, TaskError> {
        if params.is_empty() {
            return Err(TaskError::Condition {
                task: task.name(),
                condition: 0,
                conditions: 0,
            });
        }
        let mut probe = task.clone();
        for p in &params {
            probe.set_params(p)?;
        }
        Ok(AtParams { task, params })
    }
}

impl<T: Task> Task for AtParams<T> {
    forward_task_methods!();
    fn conditions(&self) -> usize {
        self.params.len()
    }
    /// The task's condition-0 reset, then `params[condition]` and a forward pass.
    fn reset(
        &mut self,
        condition: usize,
        rng: &mut dyn rand::RngCore,
        data: &mut Data,
    ) -> Result<(), TaskError> {
        check_condition(self, condition)?;
        self.task.reset(0, rng, data)?;
        self.task.set_params(&self.params[condition])?;
        data.forward(self.task.model())?;
        Ok(())
    }
}

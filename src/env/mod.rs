//! Gymnasium-shaped environments over any [`Task`], and the one episode runner.
//!
//! - [`Env`]: `reset(seed)` → observation; `step(action)` → observation, reward,
//!   terminated, truncated, info (the per-step goal, the goal steps so far, episode success);
//! - [`TaskEnv`]: the one implementation, over any [`Task`] (its own model copy and `Data`);
//! - [`policy`]: the [`Policy`] trait every expert and learner implements;
//! - [`episode::run_episode`]: the one episode function (an environment, a policy, a start,
//!   and an [`EpisodeHook`] that sees every step);
//! - [`vec_env::VecEnv`]: one environment per rayon worker, whole episodes per worker,
//!   deterministic per-episode seeds (results do not depend on the thread count), episodes
//!   recorded as the dataset's [`crate::io::dataset::EpisodeRecord`];
//! - [`lockstep::Lockstep`]: the Gymnasium-style batched interface (every environment one
//!   step per call) on a [`team::Team`] (the calling thread and workers that spin between
//!   calls), for callers that step from outside at a high rate (the Python `VectorEnv`).

pub mod episode;
pub mod lockstep;
pub mod policy;
pub mod team;
pub mod vec_env;

use rand::{Rng, SeedableRng};

use crate::sim::{Data, SimError, State};
use crate::task::{Task, TaskError};

pub use episode::{
    Episode, EpisodeBuffers, EpisodeError, EpisodeHook, EpisodeSpec, Seen, run_episode,
};
pub use lockstep::{Lockstep, StepRow};
pub use policy::{EpisodeStart, FnPolicy, Policy, PolicyError, PolicyInput};
pub use team::{Team, TeamError, TeamSettings};
pub use vec_env::{EpisodeOptions, EpisodeSummary, Evaluation, VecEnv, episode_seed};

/// Errors of an environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The action has the wrong length.
    #[error("action has {got} entries, the environment takes {expected}")]
    ActionDimension {
        /// The environment's action dimension.
        expected: usize,
        /// What was passed.
        got: usize,
    },
    /// An action entry is NaN or infinite.
    #[error("action[{index}] = {value} is not finite")]
    NonFiniteAction {
        /// Which entry.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// `step` before the first `reset`, or after the episode ended.
    #[error("the episode is over (or was never started): call reset first")]
    NeedsReset,
    /// A saved state of another task or model.
    #[error("state does not fit this environment: {0}")]
    StateMismatch(String),
    /// The simulator failed (an unstable state, an engine error).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The task refused (a condition out of range, a bad reset setting).
    #[error(transparent)]
    Task(#[from] TaskError),
    /// The team stepping a [`Lockstep`] failed (bad settings, a thread refused, a panic).
    #[error(transparent)]
    Team(#[from] TeamError),
}

/// What a step reports beside observation and reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepInfo {
    /// Whether the task's per-step goal holds after this step (gymnasium's
    /// `info["success"]`).
    pub success: bool,
    /// Goal steps in the episode so far.
    pub goal_steps: usize,
    /// Whether the episode counts as a success so far (goal steps ≥ the task's threshold).
    pub episode_success: bool,
    /// Control steps taken in the episode, this one included.
    pub step: usize,
}

/// The result of [`Env::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition<'a> {
    /// The observation after the step.
    pub obs: &'a [f64],
    /// The reward of the step.
    pub reward: f64,
    /// The episode ended in a terminal state (a dropped pen in the paper mode).
    pub terminated: bool,
    /// The episode reached its horizon.
    pub truncated: bool,
    /// Per-step goal and success counters.
    pub info: StepInfo,
}

/// A Gymnasium-shaped environment.
pub trait Env {
    /// Observation dimension.
    fn obs_dim(&self) -> usize;
    /// Action dimension.
    fn action_dim(&self) -> usize;
    /// Starts an episode whose condition and reset parameters are drawn from `seed`; returns
    /// the first observation. Errors: the simulator's.
    fn reset(&mut self, seed: u64) -> Result<&[f64], EnvError>;
    /// Applies `action` for one control step. Errors: [`EnvError::ActionDimension`],
    /// [`EnvError::NonFiniteAction`], [`EnvError::NeedsReset`], the simulator's.
    fn step(&mut self, action: &[f64]) -> Result<Transition<'_>, EnvError>;
    /// The current observation.
    fn observation(&self) -> &[f64];
}

/// The full state of an environment mid-episode: restoring it with [`TaskEnv::set_state`]
/// and applying the same actions reproduces the episode bit for bit.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvState {
    /// The physical state.
    pub physics: State,
    /// The task's reset parameters (model fields; see [`Task::params`]).
    pub params: Vec<f64>,
    /// The task condition of the episode.
    pub condition: usize,
    /// Control steps taken.
    pub step: usize,
    /// Goal steps so far.
    pub goal_steps: usize,
    /// Whether the episode has ended.
    pub done: bool,
}

impl EnvState {
    /// The physics state and the reset parameters as one flat vector (for datasets:
    /// [`State::to_flat`] followed by the parameters).
    pub fn to_flat(&self) -> Vec<f64> {
        let mut flat = self.physics.to_flat();
        flat.extend_from_slice(&self.params);
        flat
    }

    /// The inverse of [`EnvState::to_flat`] for `model` and a task whose reset parameters have
    /// `params_len` entries (a dataset's `initial_states` row), at step 0 of an episode in
    /// condition 0 (the parameters carry what a condition changes).
    /// Errors: [`EnvError::StateMismatch`] if the length does not fit.
    pub fn from_flat(
        model: &crate::sim::Model,
        params_len: usize,
        flat: &[f64],
    ) -> Result<EnvState, EnvError> {
        let physics_len = State::flat_len(&model.sizes());
        if flat.len() != physics_len + params_len {
            return Err(EnvError::StateMismatch(format!(
                "a flat state of {} values; this model and task take {} + {}",
                flat.len(),
                physics_len,
                params_len
            )));
        }
        let physics = State::from_flat(model, &flat[..physics_len])
            .map_err(|e| EnvError::StateMismatch(e.to_string()))?;
        Ok(EnvState {
            physics,
            params: flat[physics_len..].to_vec(),
            condition: 0,
            step: 0,
            goal_steps: 0,
            done: false,
        })
    }
}

/// An environment over a task: the task (with its own model copy), a `Data`, and the episode's
/// counters.
pub struct TaskEnv<T: Task> {
    task: T,
    scratch: T::Scratch,
    data: Data,
    obs: Vec<f64>,
    ctrl: Vec<f64>,
    condition: usize,
    step: usize,
    goal_steps: usize,
    /// `true` before the first reset and after the episode ends.
    done: bool,
}

impl<T: Task + std::fmt::Debug> std::fmt::Debug for TaskEnv<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TaskEnv")
            .field("task", &self.task)
            .field("condition", &self.condition)
            .field("step", &self.step)
            .field("goal_steps", &self.goal_steps)
            .field("done", &self.done)
            .finish_non_exhaustive()
    }
}

impl<T: Task> TaskEnv<T> {
    /// An environment over `task`. Errors: [`SimError::Engine`] if MuJoCo cannot allocate the
    /// `Data`.
    pub fn new(task: T) -> Result<TaskEnv<T>, EnvError> {
        let data = Data::new(task.model())?;
        Ok(TaskEnv {
            obs: vec![0.0; task.obs_dim()],
            ctrl: vec![0.0; task.model().nu()],
            scratch: T::Scratch::default(),
            data,
            task,
            condition: 0,
            step: 0,
            goal_steps: 0,
            done: true,
        })
    }

    /// Starts an episode in `condition` with reset parameters drawn from `seed`; returns the
    /// first observation. Errors: [`TaskError::Condition`], the simulator's.
    pub fn reset_in(&mut self, seed: u64, condition: usize) -> Result<&[f64], EnvError> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        self.done = true;
        self.task.reset(condition, &mut rng, &mut self.data)?;
        self.scratch = T::Scratch::default();
        self.condition = condition;
        self.step = 0;
        self.goal_steps = 0;
        self.done = false;
        self.task.observe(&self.data, &mut self.obs);
        Ok(&self.obs)
    }

    /// The task condition of the current episode.
    pub fn condition(&self) -> usize {
        self.condition
    }

    /// The task.
    pub fn task(&self) -> &T {
        &self.task
    }

    /// The simulation data (state after the last step).
    pub fn data(&self) -> &Data {
        &self.data
    }

    /// The simulation data, mutably: for disturbances between steps (`qfrc_applied`,
    /// `xfrc_applied`; [`crate::control::mpc::Pushes`]). Editing the state itself makes the
    /// episode something other than the task's.
    pub fn data_mut(&mut self) -> &mut Data {
        &mut self.data
    }

    /// The model and the simulation data, the data mutably (what a hook sees before a step).
    pub fn model_and_data_mut(&mut self) -> (&crate::sim::Model, &mut Data) {
        (self.task.model(), &mut self.data)
    }

    /// Control steps taken in this episode.
    pub fn steps_taken(&self) -> usize {
        self.step
    }

    /// Goal steps so far in this episode.
    pub fn goal_steps(&self) -> usize {
        self.goal_steps
    }

    /// Whether the episode has ended (or was never started).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The full state (allocates).
    pub fn state(&self) -> EnvState {
        EnvState {
            physics: self.data.state(),
            params: self.task.params(),
            condition: self.condition,
            step: self.step,
            goal_steps: self.goal_steps,
            done: self.done,
        }
    }

    /// Restores a state from [`TaskEnv::state`] (of this or another environment over the same
    /// task and model). The observation is recomputed from the restored state's kinematics.
    /// Errors: [`EnvError::StateMismatch`] for another model's state or wrong parameters,
    /// [`SimError::NonFinite`] for NaN entries; nothing is changed then.
    pub fn set_state(&mut self, state: &EnvState) -> Result<(), EnvError> {
        state
            .physics
            .check_sizes(&self.task.model().sizes())
            .map_err(|e| EnvError::StateMismatch(e.to_string()))?;
        state.physics.check_finite()?;
        let old = self.task.params();
        self.task
            .set_params(&state.params)
            .map_err(|e| EnvError::StateMismatch(e.to_string()))?;
        if let Err(e) = self
            .data
            .restore_state_and_forward(self.task.model(), &state.physics)
        {
            self.task.set_params(&old)?;
            return Err(e.into());
        }
        self.scratch = T::Scratch::default();
        self.condition = state.condition;
        self.step = state.step;
        self.goal_steps = state.goal_steps;
        self.done = state.done;
        self.task.observe(&self.data, &mut self.obs);
        Ok(())
    }
}

impl<T: Task> Env for TaskEnv<T> {
    fn obs_dim(&self) -> usize {
        self.task.obs_dim()
    }

    fn action_dim(&self) -> usize {
        self.task.action_dim()
    }

    /// The condition is drawn uniformly from a generator seeded by `seed` (one stream; the
    /// reset parameters from another), so a task with one condition resets as
    /// [`TaskEnv::reset_in`]`(seed, 0)` does.
    fn reset(&mut self, seed: u64) -> Result<&[f64], EnvError> {
        let conditions = self.task.conditions();
        let condition = if conditions > 1 {
            rand_chacha::ChaCha8Rng::seed_from_u64(crate::seeds::derive(
                seed,
                crate::seeds::Stream::Condition,
                0,
            ))
            .random_range(0..conditions)
        } else {
            0
        };
        self.reset_in(seed, condition)
    }

    fn step(&mut self, action: &[f64]) -> Result<Transition<'_>, EnvError> {
        if self.done {
            return Err(EnvError::NeedsReset);
        }
        let expected = self.task.action_dim();
        if action.len() != expected {
            return Err(EnvError::ActionDimension {
                expected,
                got: action.len(),
            });
        }
        if let Some(index) = action.iter().position(|a| !a.is_finite()) {
            return Err(EnvError::NonFiniteAction {
                index,
                value: action[index],
            });
        }
        self.task.action_to_ctrl(action, &mut self.ctrl);
        let last = self.step + 1 >= self.task.horizon();
        let eval = match self
            .task
            .step(&mut self.scratch, &mut self.data, &self.ctrl, last)
        {
            Ok(eval) => eval,
            Err(e) => {
                self.done = true;
                return Err(e.into());
            }
        };
        self.step += 1;
        self.goal_steps += usize::from(eval.goal);
        self.task.observe(&self.data, &mut self.obs);
        let truncated = !eval.terminated && self.step >= self.task.horizon();
        self.done = eval.terminated || truncated;
        Ok(Transition {
            obs: &self.obs,
            reward: eval.reward,
            terminated: eval.terminated,
            truncated,
            info: StepInfo {
                success: eval.goal,
                goal_steps: self.goal_steps,
                episode_success: self.goal_steps >= self.task.success_goal_steps(),
                step: self.step,
            },
        })
    }

    fn observation(&self) -> &[f64] {
        &self.obs
    }
}

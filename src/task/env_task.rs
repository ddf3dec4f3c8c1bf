//! `EnvTask`: what an episodic environment needs from a task — the reset distribution, the
//! action → ctrl map, the observation, the per-step reward / goal / termination, the horizon
//! and the episode success rule. [`crate::env::Env`] drives it.

use crate::sim::{Data, Model, SimError};

/// What one control step earned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepEval {
    /// The reward of the step.
    pub reward: f64,
    /// Whether the task's per-step goal holds (gymnasium's `info["success"]`).
    pub goal: bool,
    /// Whether the episode ends here (a failure state such as a dropped pen).
    pub terminated: bool,
}

/// Errors building a task.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// The simulator refused something (a missing name, a bad file).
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
    /// The model file could not be found.
    #[error("{0}")]
    ModelPath(String),
}

/// A task an [`crate::env::Env`] can run. It owns its model: resets may edit model fields
/// (ADROIT moves the door, the board, the ball and the target), so every environment holds its
/// own copy (`Clone`).
pub trait EnvTask: Clone + Send + Sync {
    /// Short name (`door`, …).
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
    /// Goal steps an episode needs to count as a success.
    fn success_goal_steps(&self) -> usize;
    /// Writes the controls (nu) of `action` (action_dim).
    fn action_to_ctrl(&self, action: &[f64], ctrl: &mut [f64]);
    /// Starts an episode: draws and writes the reset parameters with `rng`, resets `data` to
    /// the task's start state, and runs a forward pass. Errors: the engine's.
    fn reset(&mut self, rng: &mut dyn rand::RngCore, data: &mut Data) -> Result<(), SimError>;
    /// Writes the observation (obs_dim) of `data` as it is after a control step.
    fn observe(&self, data: &Data, obs: &mut [f64]);
    /// The reward, goal flag and termination of `data` as it is after a control step.
    fn evaluate(&self, data: &Data) -> StepEval;
    /// The current reset parameters (the model fields a reset randomizes).
    fn params(&self) -> Vec<f64>;
    /// Writes reset parameters into the model. Errors: [`SimError::Dimension`] for a wrong
    /// length, [`SimError::NonFinite`].
    fn set_params(&mut self, params: &[f64]) -> Result<(), SimError>;
    /// Draws reset parameters from the reset distribution without writing them.
    fn sample_params(&self, rng: &mut dyn rand::RngCore) -> Vec<f64>;
}

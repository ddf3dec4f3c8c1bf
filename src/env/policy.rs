//! [`Policy`]: everything that acts — experts (a linear-Gaussian controller from offline iLQG,
//! MPC over a planner, the ADROIT sampling expert) and learners (a neural Gaussian policy) —
//! behind one interface that the episode runner ([`crate::env::VecEnv::run_episodes`]) drives.

use rand::RngCore;

use crate::sim::{SimError, State};

/// What a policy is told when an episode begins.
#[derive(Debug, Clone, Copy)]
pub struct EpisodeStart<'a> {
    /// The episode's index in its run.
    pub episode: usize,
    /// Its reset seed (derive per-episode randomness from it: the same numbers on any
    /// thread count).
    pub seed: u64,
    /// The task condition it was reset in.
    pub condition: usize,
    /// The task's reset parameters of the episode (model fields: ADROIT's object positions,
    /// the peg's hole offset).
    pub params: &'a [f64],
    /// The state right after the reset.
    pub state: &'a State,
}

/// What a policy sees at a control step: the step index within the episode, the learner's
/// observation vector and the full simulator state (experts plan from it).
#[derive(Debug, Clone, Copy)]
pub struct PolicyInput<'a> {
    /// Control step within the episode (0 at the start).
    pub step: usize,
    /// The observation (the task's obs_dim).
    pub obs: &'a [f64],
    /// The full simulator state.
    pub state: &'a State,
}

/// Errors of a policy.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// The simulator failed (inside a planner's rollout, or a state of another model).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A network operation failed.
    #[error(transparent)]
    Nn(#[from] crate::nn::NnError),
    /// A linear-Gaussian controller rejected its input.
    #[error(transparent)]
    Controller(#[from] crate::control::tvlg::ControllerError),
    /// The sampling planner failed.
    #[error(transparent)]
    Sampling(#[from] crate::control::sampling::SamplingError),
    /// A planner failed (an MPC expert's).
    #[error(transparent)]
    Planner(#[from] crate::control::planner::PlannerError),
    /// A movement primitive rejected its weights or could not step.
    #[error(transparent)]
    Dmp(#[from] crate::dmp::DmpError),
    /// The task refused something (a condition, reset parameters).
    #[error(transparent)]
    Task(#[from] crate::task::TaskError),
    /// An input or output of the wrong length.
    #[error("{what}: {got} values, {expected} expected")]
    Dimension {
        /// Which vector.
        what: &'static str,
        /// The length needed.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// The policy has nothing for this episode (no expert for a condition, say).
    #[error("{0}")]
    Unavailable(String),
}

/// Something that maps what it sees to actions (the task's action space: normalized [−1, 1]
/// on ADROIT, controls on the planning tasks).
pub trait Policy {
    /// A short description (`tvlg`, `mpc`, `mlp 64-64 tanh` …).
    fn name(&self) -> String;
    /// Called after the reset of every episode, before its first action: drop per-episode
    /// memory (an MPC warm start) here. Default: nothing.
    ///
    /// Errors: a policy that cannot act in this episode (a condition it has no expert for).
    fn begin(&mut self, _start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
        Ok(())
    }
    /// The deterministic action (the mean), written to `action` (action_dim).
    ///
    /// Errors: [`PolicyError`] for wrong dimensions or a failed simulation or plan.
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError>;
    /// A sampled action. Default: the deterministic one.
    ///
    /// Errors: as [`Policy::act`].
    fn sample(
        &mut self,
        input: &PolicyInput<'_>,
        _rng: &mut dyn RngCore,
        action: &mut [f64],
    ) -> Result<(), PolicyError> {
        self.act(input, action)
    }
    /// The label to record for the last action, if it is not the action itself (DAgger's
    /// mixture executes the learner's action and records the expert's). Default: `None`.
    fn label(&self) -> Option<&[f64]> {
        None
    }
}

impl<P: Policy + ?Sized> Policy for Box<P> {
    fn name(&self) -> String {
        (**self).name()
    }
    fn begin(&mut self, start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
        (**self).begin(start)
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        (**self).act(input, action)
    }
    fn sample(
        &mut self,
        input: &PolicyInput<'_>,
        rng: &mut dyn RngCore,
        action: &mut [f64],
    ) -> Result<(), PolicyError> {
        (**self).sample(input, rng, action)
    }
    fn label(&self) -> Option<&[f64]> {
        (**self).label()
    }
}

/// A stateless policy from a closure `(episode_seed, step, obs, action)`: the action may depend
/// on the episode's seed (for reproducible noise), the step and the observation.
pub struct FnPolicy<F> {
    f: F,
    seed: u64,
}

impl<F> FnPolicy<F> {
    /// Wraps `f`.
    pub fn new(f: F) -> FnPolicy<F> {
        FnPolicy { f, seed: 0 }
    }
}

impl<F> Policy for FnPolicy<F>
where
    F: FnMut(u64, usize, &[f64], &mut [f64]),
{
    fn name(&self) -> String {
        "closure".into()
    }
    fn begin(&mut self, start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
        self.seed = start.seed;
        Ok(())
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        (self.f)(self.seed, input.step, input.obs, action);
        Ok(())
    }
}

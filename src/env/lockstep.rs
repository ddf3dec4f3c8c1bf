//! `Lockstep`: the Gymnasium-style batched interface — every environment one control step
//! per call ([`Lockstep::step_all`]), reset together or one at a time — on a [`Team`] (the
//! calling thread and spinning workers), for callers that step at a high rate from outside
//! (the Python `VectorEnv`, a learner's own loop).
//!
//! Whole episodes without a round trip per step go to [`super::VecEnv`] (the one episode
//! runner); this is its step-at-a-time counterpart. Each environment is independent of the
//! others and of the thread that steps it, so the numbers are the same for any thread count.

use super::team::{Team, TeamSettings};
use super::{Env, EnvError, EnvState, StepInfo, TaskEnv};
use crate::task::Task;

/// What a step of one environment reports: (reward, terminated, truncated, info).
pub type StepRow = (f64, bool, bool, StepInfo);

#[derive(Debug, Clone, Copy)]
enum Command {
    Idle,
    Step,
    Reset(u64),
}

struct Slot<T: Task> {
    env: TaskEnv<T>,
    command: Command,
    action: Vec<f64>,
    outcome: Option<Result<StepRow, EnvError>>,
}

fn work<T: Task>(slot: &mut Slot<T>) {
    slot.outcome = match slot.command {
        Command::Idle => None,
        Command::Step => Some(
            slot.env
                .step(&slot.action)
                .map(|t| (t.reward, t.terminated, t.truncated, t.info)),
        ),
        Command::Reset(seed) => Some(slot.env.reset(seed).map(|_| Default::default())),
    };
    slot.command = Command::Idle;
}

/// `count` environments over one task, stepped together on a [`Team`].
pub struct Lockstep<T: Task + 'static> {
    team: Team<Slot<T>>,
    obs_dim: usize,
    action_dim: usize,
}

impl<T: Task + 'static> std::fmt::Debug for Lockstep<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lockstep")
            .field("obs_dim", &self.obs_dim)
            .field("action_dim", &self.action_dim)
            .field("team", &self.team)
            .finish()
    }
}

impl<T: Task + 'static> Lockstep<T> {
    /// `count` (at least 1) environments over copies of `task`, worked on by `settings`'
    /// team. Errors: as [`TaskEnv::new`]; the team's ([`EnvError::Team`]).
    pub fn new(task: &T, count: usize, settings: TeamSettings) -> Result<Lockstep<T>, EnvError> {
        let slots = (0..count.max(1))
            .map(|_| {
                Ok(Slot {
                    env: TaskEnv::new(task.clone())?,
                    command: Command::Idle,
                    action: vec![0.0; task.action_dim()],
                    outcome: None,
                })
            })
            .collect::<Result<Vec<_>, EnvError>>()?;
        Ok(Lockstep {
            team: Team::new(slots, work::<T>, settings)?,
            obs_dim: task.obs_dim(),
            action_dim: task.action_dim(),
        })
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.team.len()
    }

    /// Whether there are none (never: `new` makes at least one).
    pub fn is_empty(&self) -> bool {
        self.team.is_empty()
    }

    /// Threads that step a call, the caller included.
    pub fn threads(&self) -> usize {
        self.team.threads()
    }

    /// `f` of environment `index` (None if there is no such environment).
    pub fn with_env<R>(&mut self, index: usize, f: impl FnOnce(&TaskEnv<T>) -> R) -> Option<R> {
        (index < self.len()).then(|| f(&self.team.item(index).env))
    }

    /// The full state of environment `index` (None if there is no such environment).
    pub fn state(&mut self, index: usize) -> Option<EnvState> {
        self.with_env(index, TaskEnv::state)
    }

    /// Runs the commands written into the slots; returns each slot's outcome (a default row
    /// where there was no command) and copies the observations of the slots that ran into
    /// `obs` (zeros for the others).
    fn run(&mut self, obs: &mut [f64]) -> Result<Vec<StepRow>, EnvError> {
        self.team.run()?;
        let mut rows = Vec::with_capacity(self.len());
        let mut first_error = None;
        for (k, row) in obs.chunks_mut(self.obs_dim).enumerate() {
            let mut slot = self.team.item(k);
            match slot.outcome.take() {
                Some(Ok(step)) => {
                    row.copy_from_slice(slot.env.observation());
                    rows.push(step);
                }
                other => {
                    row.fill(0.0);
                    rows.push(StepRow::default());
                    if let Some(Err(e)) = other {
                        first_error.get_or_insert(e);
                    }
                }
            }
        }
        match first_error {
            Some(e) => Err(e),
            None => Ok(rows),
        }
    }

    /// Resets environment k with `seeds[k]`, in parallel; writes the first observations into
    /// `obs` (len × obs_dim). Errors: [`EnvError::StateMismatch`] for wrong lengths; the
    /// first environment's error (by index) if any failed.
    pub fn reset_all(&mut self, seeds: &[u64], obs: &mut [f64]) -> Result<(), EnvError> {
        let n = self.len();
        if seeds.len() != n || obs.len() != n * self.obs_dim {
            return Err(EnvError::StateMismatch(format!(
                "reset_all: {n} environments, {} seeds, {} observation entries (expected {})",
                seeds.len(),
                obs.len(),
                n * self.obs_dim
            )));
        }
        for (k, &seed) in seeds.iter().enumerate() {
            self.team.item(k).command = Command::Reset(seed);
        }
        self.run(obs).map(|_| ())
    }

    /// Resets environment `index` alone (on the calling thread); writes its first observation
    /// into `obs` (obs_dim). Errors: [`EnvError::StateMismatch`] for a missing environment or
    /// a wrong length; the environment's.
    pub fn reset_one(&mut self, index: usize, seed: u64, obs: &mut [f64]) -> Result<(), EnvError> {
        let n = self.len();
        if index >= n || obs.len() != self.obs_dim {
            return Err(EnvError::StateMismatch(format!(
                "reset_one: environment {index} of {n}, {} observation entries (expected {})",
                obs.len(),
                self.obs_dim
            )));
        }
        let mut slot = self.team.item(index);
        obs.copy_from_slice(slot.env.reset(seed)?);
        Ok(())
    }

    /// Steps every environment with its row of `actions` (len × action_dim), in parallel;
    /// writes the observations into `obs` (len × obs_dim) and returns one [`StepRow`] per
    /// environment. An environment whose episode has ended is an [`EnvError::NeedsReset`]
    /// (reset it with [`Lockstep::reset_one`]); NaN actions are
    /// [`EnvError::NonFiniteAction`]; an unstable simulation is the engine's error (that
    /// environment's episode ends). Where several fail, the first by index is returned (the
    /// others stepped).
    pub fn step_all(&mut self, actions: &[f64], obs: &mut [f64]) -> Result<Vec<StepRow>, EnvError> {
        self.step_where(actions, None, obs)
    }

    /// [`Lockstep::step_all`] for the environments whose `active` entry is true (all if
    /// `None`); the others keep their state and get a zero row. Errors: as
    /// [`Lockstep::step_all`]; [`EnvError::StateMismatch`] if `active` does not have one
    /// entry per environment; [`EnvError::ActionDimension`] for a wrong `actions` length.
    pub fn step_where(
        &mut self,
        actions: &[f64],
        active: Option<&[bool]>,
        obs: &mut [f64],
    ) -> Result<Vec<StepRow>, EnvError> {
        let n = self.len();
        if let Some(a) = active
            && a.len() != n
        {
            return Err(EnvError::StateMismatch(format!(
                "step_where: {} active flags for {n} environments",
                a.len()
            )));
        }
        if actions.len() != n * self.action_dim {
            return Err(EnvError::ActionDimension {
                expected: n * self.action_dim,
                got: actions.len(),
            });
        }
        if obs.len() != n * self.obs_dim {
            return Err(EnvError::StateMismatch(format!(
                "step_where: {} observation entries for {n} environments (expected {})",
                obs.len(),
                n * self.obs_dim
            )));
        }
        for (k, action) in actions.chunks(self.action_dim).enumerate() {
            let mut slot = self.team.item(k);
            if active.is_none_or(|a| a[k]) {
                slot.action.copy_from_slice(action);
                slot.command = Command::Step;
            } else {
                slot.command = Command::Idle;
            }
        }
        self.run(obs)
    }
}

//! `VecEnv`: many episodes over rayon workers, one [`TaskEnv`] per worker.
//!
//! Workers take whole episodes (chunks of work; no synchronisation per step) from a shared
//! counter; episode `i` is reset with [`episode_seed`]`(seed, i)` and its results land at index
//! `i`, so the results are the same whatever the thread count, as long as the policy's action
//! depends only on the episode (its index, seed and what it observes), not on which worker
//! runs it. [`VecEnv::reset_all`] / [`VecEnv::step_all`] give the Gymnasium-style batched
//! interface (one step of every environment per call) on top of the same environments.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::{Env, EnvError, EnvState, StepInfo, TaskEnv};
use crate::task::env_task::EnvTask;

/// The seed of episode `index` of a run seeded `seed` (SplitMix64 of the pair): distinct,
/// well-mixed seeds for consecutive episodes.
pub fn episode_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(
        (index as u64)
            .wrapping_add(1)
            .wrapping_mul(0xBF58_476D_1CE4_E5B9),
    );
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A policy run by [`VecEnv::run_episodes`]: one instance per worker, told when an episode
/// begins, asked for an action at every step.
pub trait EnvPolicy<T: EnvTask> {
    /// Called after the reset of episode `episode` (seeded `seed`): drop per-episode memory
    /// (an MPC warm start) here. Default: nothing.
    fn begin(&mut self, _episode: usize, _seed: u64, _env: &TaskEnv<T>) {}
    /// Writes the action (action_dim) for the environment's current state. Errors end the
    /// episode and are reported in its summary.
    fn act(&mut self, env: &TaskEnv<T>, action: &mut [f64]) -> Result<(), String>;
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

impl<T: EnvTask, F> EnvPolicy<T> for FnPolicy<F>
where
    F: FnMut(u64, usize, &[f64], &mut [f64]),
{
    fn begin(&mut self, _episode: usize, seed: u64, _env: &TaskEnv<T>) {
        self.seed = seed;
    }

    fn act(&mut self, env: &TaskEnv<T>, action: &mut [f64]) -> Result<(), String> {
        (self.f)(self.seed, env.steps_taken(), env.observation(), action);
        Ok(())
    }
}

/// What an episode recorded (with `record`): observations before each action, the actions,
/// the rewards.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodeRecord {
    /// Observations, one row (obs_dim) per step, the one the action was chosen from.
    pub observations: Vec<f64>,
    /// Actions, one row (action_dim) per step, as the policy wrote them (before clipping).
    pub actions: Vec<f64>,
    /// Rewards, one per step.
    pub rewards: Vec<f64>,
}

/// The outcome of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// Episode index in the run.
    pub episode: usize,
    /// Its reset seed.
    pub seed: u64,
    /// Sum of rewards.
    pub episode_return: f64,
    /// Control steps taken.
    pub steps: usize,
    /// Steps on which the task's goal held.
    pub goal_steps: usize,
    /// Whether the episode met the task's success rule.
    pub success: bool,
    /// Whether it ended in a terminal state.
    pub terminated: bool,
    /// The state right after the reset.
    pub initial_state: EnvState,
    /// The trajectory, if recorded.
    pub record: Option<EpisodeRecord>,
    /// Why it stopped early (a policy or simulator error), if it did.
    pub error: Option<String>,
}

/// A batch of environments over one task, one per worker.
#[derive(Debug)]
pub struct VecEnv<T: EnvTask> {
    envs: Vec<TaskEnv<T>>,
}

impl<T: EnvTask> VecEnv<T> {
    /// `count` environments over copies of `task` (each owns its model copy). Errors: as
    /// [`TaskEnv::new`].
    pub fn new(task: &T, count: usize) -> Result<VecEnv<T>, EnvError> {
        let envs = (0..count.max(1))
            .map(|_| TaskEnv::new(task.clone()))
            .collect::<Result<_, _>>()?;
        Ok(VecEnv { envs })
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Whether there are none (never: `new` makes at least one).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The environments.
    pub fn envs(&self) -> &[TaskEnv<T>] {
        &self.envs
    }

    /// Runs `episodes` episodes (episode `i` reset with `episode_seed(seed, i)`), the
    /// environments working in parallel in the current rayon pool, each with its own policy
    /// from `make_policy(worker)`. `progress(done)` is called after every episode (from the
    /// worker that finished it). With `record`, each summary holds the trajectory.
    pub fn run_episodes<P, M>(
        &mut self,
        seed: u64,
        episodes: usize,
        record: bool,
        make_policy: M,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Vec<EpisodeSummary>
    where
        P: EnvPolicy<T>,
        M: Fn(usize) -> P + Sync,
    {
        let next = AtomicUsize::new(0);
        let finished = AtomicUsize::new(0);
        let results: Mutex<Vec<Option<EpisodeSummary>>> = Mutex::new(vec![None; episodes]);
        let workers = self.envs.len().min(episodes.max(1));
        self.envs[..workers]
            .par_iter_mut()
            .enumerate()
            .for_each(|(worker, env)| {
                let mut policy = make_policy(worker);
                let mut action = vec![0.0; env.action_dim()];
                loop {
                    let episode = next.fetch_add(1, Ordering::Relaxed);
                    if episode >= episodes {
                        break;
                    }
                    let summary = run_one(env, &mut policy, seed, episode, record, &mut action);
                    results.lock().expect("no worker panicked")[episode] = Some(summary);
                    progress(finished.fetch_add(1, Ordering::Relaxed) + 1);
                }
            });
        results
            .into_inner()
            .expect("no worker panicked")
            .into_iter()
            .map(|s| s.expect("every episode ran"))
            .collect()
    }

    /// Resets environment `k` with `seeds[k]` (one seed per environment), in parallel; writes
    /// the observations row by row into `obs` (len × obs_dim). Errors: the first failing
    /// environment's; [`EnvError::StateMismatch`] if the lengths do not fit.
    pub fn reset_all(&mut self, seeds: &[u64], obs: &mut [f64]) -> Result<(), EnvError> {
        let obs_dim = self.envs[0].obs_dim();
        if seeds.len() != self.envs.len() || obs.len() != self.envs.len() * obs_dim {
            return Err(EnvError::StateMismatch(format!(
                "reset_all: {} environments, {} seeds, {} observation entries",
                self.envs.len(),
                seeds.len(),
                obs.len()
            )));
        }
        self.envs
            .par_iter_mut()
            .zip(seeds)
            .zip(obs.par_chunks_mut(obs_dim))
            .try_for_each(|((env, seed), row)| {
                row.copy_from_slice(env.reset(*seed)?);
                Ok(())
            })
    }

    /// Steps every environment with its row of `actions` (len × action_dim), in parallel;
    /// writes the observations into `obs` and returns (reward, terminated, truncated, info)
    /// per environment. An environment whose episode has ended is an [`EnvError::NeedsReset`]
    /// (reset it with [`VecEnv::reset_one`]).
    pub fn step_all(
        &mut self,
        actions: &[f64],
        obs: &mut [f64],
    ) -> Result<Vec<(f64, bool, bool, StepInfo)>, EnvError> {
        let obs_dim = self.envs[0].obs_dim();
        let action_dim = self.envs[0].action_dim();
        if actions.len() != self.envs.len() * action_dim {
            return Err(EnvError::ActionDimension {
                expected: self.envs.len() * action_dim,
                got: actions.len(),
            });
        }
        if obs.len() != self.envs.len() * obs_dim {
            return Err(EnvError::StateMismatch(format!(
                "step_all: {} observation entries for {} environments",
                obs.len(),
                self.envs.len()
            )));
        }
        self.envs
            .par_iter_mut()
            .zip(actions.par_chunks(action_dim))
            .zip(obs.par_chunks_mut(obs_dim))
            .map(|((env, action), row)| {
                let t = env.step(action)?;
                row.copy_from_slice(t.obs);
                Ok((t.reward, t.terminated, t.truncated, t.info))
            })
            .collect()
    }

    /// Resets environment `index` alone; returns its observation.
    pub fn reset_one(&mut self, index: usize, seed: u64) -> Result<&[f64], EnvError> {
        let n = self.envs.len();
        let env = self
            .envs
            .get_mut(index)
            .ok_or_else(|| EnvError::StateMismatch(format!("no environment {index} of {n}")))?;
        env.reset(seed)
    }
}

fn run_one<T: EnvTask, P: EnvPolicy<T>>(
    env: &mut TaskEnv<T>,
    policy: &mut P,
    seed: u64,
    episode: usize,
    record: bool,
    action: &mut [f64],
) -> EpisodeSummary {
    let episode_seed = episode_seed(seed, episode);
    let reset = env.reset(episode_seed).map(|_| ());
    let mut summary = EpisodeSummary {
        episode,
        seed: episode_seed,
        episode_return: 0.0,
        steps: 0,
        goal_steps: 0,
        success: false,
        terminated: false,
        initial_state: env.state(),
        record: record.then(EpisodeRecord::default),
        error: reset.as_ref().err().map(ToString::to_string),
    };
    if reset.is_err() {
        return summary;
    }
    policy.begin(episode, episode_seed, env);
    while !env.is_done() {
        if let Err(e) = policy.act(env, action) {
            summary.error = Some(e);
            break;
        }
        if let Some(r) = summary.record.as_mut() {
            r.observations.extend_from_slice(env.observation());
            r.actions.extend_from_slice(action);
        }
        match env.step(action) {
            Ok(t) => {
                summary.episode_return += t.reward;
                summary.steps = t.info.step;
                summary.goal_steps = t.info.goal_steps;
                summary.success = t.info.episode_success;
                summary.terminated = t.terminated;
                if let Some(r) = summary.record.as_mut() {
                    r.rewards.push(t.reward);
                }
            }
            Err(e) => {
                summary.error = Some(e.to_string());
                if let Some(r) = summary.record.as_mut() {
                    let (o, a) = (env.obs_dim(), env.action_dim());
                    r.observations.truncate(r.observations.len() - o);
                    r.actions.truncate(r.actions.len() - a);
                }
                break;
            }
        }
    }
    summary
}

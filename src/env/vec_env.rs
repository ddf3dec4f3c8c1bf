//! `VecEnv`: the one episode runner — many episodes over rayon workers, one [`TaskEnv`] per
//! worker.
//!
//! Workers take whole episodes (chunks of work; no synchronisation per step) from a shared
//! counter; episode `i` is reset in condition `i mod conditions` with
//! [`episode_seed`]`(seed, i)` and its results land at index `i`, so the results are the same
//! whatever the thread count, as long as the policy's action depends only on the episode (its
//! index, seed and what it observes), not on which worker runs it. Sampled actions draw from
//! a generator seeded by the episode's seed ([`crate::seeds::Stream::Exploration`]).
//! The Gymnasium-style batched interface (one step of every environment per call) is
//! [`super::Lockstep`].

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::episode::{EpisodeBuffers, EpisodeHook, EpisodeSpec, run_episode};
use super::policy::{Policy, PolicyError};
use super::{EnvError, EnvState, TaskEnv};
use crate::io::dataset::EpisodeRecord;
use crate::seeds;
use crate::task::Task;

/// The seed of episode `index` of a run seeded `seed` ([`crate::seeds::episode`]).
pub fn episode_seed(seed: u64, index: usize) -> u64 {
    seeds::episode(seed, index)
}

/// Which episodes [`VecEnv::run_episodes`] runs, and how.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeOptions {
    /// Index of the first episode (its seed and condition follow from it).
    pub first: usize,
    /// Number of episodes.
    pub count: usize,
    /// Record observations, labels and rewards (the summaries' `record`).
    pub record: bool,
    /// Act with [`Policy::sample`] instead of the deterministic [`Policy::act`].
    pub sample: bool,
    /// Reset every episode in this condition instead of `i mod conditions` (guided policy
    /// search's samples of one condition).
    pub condition: Option<usize>,
}

impl EpisodeOptions {
    /// Episodes `0..count`, deterministic actions, not recorded.
    pub fn new(count: usize) -> EpisodeOptions {
        EpisodeOptions {
            first: 0,
            count,
            record: false,
            sample: false,
            condition: None,
        }
    }
    /// The same, recorded.
    pub fn recorded(self) -> EpisodeOptions {
        EpisodeOptions {
            record: true,
            ..self
        }
    }
    /// The same, starting at episode `first`.
    pub fn starting_at(self, first: usize) -> EpisodeOptions {
        EpisodeOptions { first, ..self }
    }
    /// The same, every episode reset in `condition`.
    pub fn in_condition(self, condition: usize) -> EpisodeOptions {
        EpisodeOptions {
            condition: Some(condition),
            ..self
        }
    }
    /// The same, with sampled actions.
    pub fn sampled(self) -> EpisodeOptions {
        EpisodeOptions {
            sample: true,
            ..self
        }
    }
}

/// The outcome of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// Episode index in the run.
    pub episode: usize,
    /// Its reset seed.
    pub seed: u64,
    /// Its task condition.
    pub condition: usize,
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
    /// Whether an [`EpisodeHook`] stopped it before its end (Ctrl-C): the figures are those
    /// of the steps taken, and it is not a success.
    pub stopped: bool,
    /// The state right after the reset.
    pub initial_state: EnvState,
    /// The trajectory, if recorded: observations before each action, the labels (the action
    /// itself unless the policy gives another, [`Policy::label`]), the rewards; the initial
    /// state as [`EnvState::to_flat`].
    pub record: Option<EpisodeRecord>,
    /// Why it stopped early (a policy or simulator error), if it did.
    pub error: Option<String>,
}

/// Success rate and return of a batch of episodes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Evaluation {
    /// Episodes run.
    pub episodes: usize,
    /// Fraction that met the task's success rule (episodes that failed with an error count as
    /// failures).
    pub success_rate: f64,
    /// Mean return over the episodes that ran to their end (NaN if none did).
    pub mean_return: f64,
    /// Mean goal steps.
    pub mean_goal_steps: f64,
    /// Episodes that stopped with an error.
    pub failed_episodes: usize,
    /// Per-episode success.
    pub successes: Vec<bool>,
    /// Per-episode return (NaN for an episode that stopped with an error).
    pub returns: Vec<f64>,
}

impl Evaluation {
    /// The figures of `summaries`.
    pub fn of(summaries: &[EpisodeSummary]) -> Evaluation {
        let n = summaries.len();
        let returns: Vec<f64> = summaries
            .iter()
            .map(|s| {
                if s.error.is_some() {
                    f64::NAN
                } else {
                    s.episode_return
                }
            })
            .collect();
        let finite: Vec<f64> = returns.iter().copied().filter(|r| r.is_finite()).collect();
        Evaluation {
            episodes: n,
            success_rate: summaries.iter().filter(|s| s.success).count() as f64 / n.max(1) as f64,
            mean_return: if finite.is_empty() {
                f64::NAN
            } else {
                finite.iter().sum::<f64>() / finite.len() as f64
            },
            mean_goal_steps: summaries.iter().map(|s| s.goal_steps as f64).sum::<f64>()
                / n.max(1) as f64,
            failed_episodes: summaries.iter().filter(|s| s.error.is_some()).count(),
            successes: summaries.iter().map(|s| s.success).collect(),
            returns,
        }
    }
}

/// A batch of environments over one task, one per worker.
#[derive(Debug)]
pub struct VecEnv<T: Task> {
    envs: Vec<TaskEnv<T>>,
}

impl<T: Task> VecEnv<T> {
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

    /// The task (of the first environment).
    pub fn task(&self) -> &T {
        self.envs[0].task()
    }

    /// Runs the episodes `options` names (episode `i` reset in condition `i mod conditions`
    /// with `episode_seed(seed, i)`), the environments working in parallel in the current
    /// rayon pool, each with its own policy from `make_policy(worker)`. `progress(done)` is
    /// called after every episode (from the worker that finished it). An episode that fails
    /// (the policy's error, an unstable simulation) ends there and says why in its summary;
    /// the others go on.
    ///
    /// Errors: the first error of `make_policy` (no episode runs then).
    pub fn run_episodes<P, M>(
        &mut self,
        seed: u64,
        options: EpisodeOptions,
        make_policy: M,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<EpisodeSummary>, PolicyError>
    where
        P: Policy + Send,
        M: Fn(usize) -> Result<P, PolicyError> + Sync,
    {
        self.run_episodes_until(seed, options, make_policy, progress, &|| false)
    }

    /// [`VecEnv::run_episodes`] that starts no new episode once `stop()` is true (Ctrl-C):
    /// the episodes already begun finish, so the summaries returned are those of the first
    /// `k ≤ count` episodes, in order, each exactly as an uninterrupted run has it.
    ///
    /// Errors: as [`VecEnv::run_episodes`].
    pub fn run_episodes_until<P, M>(
        &mut self,
        seed: u64,
        options: EpisodeOptions,
        make_policy: M,
        progress: &(dyn Fn(usize) + Sync),
        stop: &(dyn Fn() -> bool + Sync),
    ) -> Result<Vec<EpisodeSummary>, PolicyError>
    where
        P: Policy + Send,
        M: Fn(usize) -> Result<P, PolicyError> + Sync,
    {
        self.run_episodes_hooked(seed, options, make_policy, |_| (), progress, stop)
    }

    /// [`VecEnv::run_episodes_until`] with a hook on every step of every episode
    /// ([`EpisodeHook`]; each worker its own, from `make_hook(worker)`, told of each of its
    /// episodes by [`EpisodeHook::begin`]). A hook that changes what the policy sees or what
    /// the physics gets keeps the numbers independent of the thread count as long as what it
    /// does depends only on the episode (seed it from [`EpisodeSpec::seed`]).
    ///
    /// Errors: as [`VecEnv::run_episodes`].
    pub fn run_episodes_hooked<P, M, H, MH>(
        &mut self,
        seed: u64,
        options: EpisodeOptions,
        make_policy: M,
        make_hook: MH,
        progress: &(dyn Fn(usize) + Sync),
        stop: &(dyn Fn() -> bool + Sync),
    ) -> Result<Vec<EpisodeSummary>, PolicyError>
    where
        P: Policy + Send,
        M: Fn(usize) -> Result<P, PolicyError> + Sync,
        H: EpisodeHook + Send,
        MH: Fn(usize) -> H + Sync,
    {
        let episodes = options.count;
        let workers = self.envs.len().min(episodes.max(1));
        let mut policies = (0..workers)
            .map(&make_policy)
            .collect::<Result<Vec<P>, _>>()?;
        let mut hooks: Vec<H> = (0..workers).map(&make_hook).collect();
        let next = AtomicUsize::new(0);
        let finished = AtomicUsize::new(0);
        let results: Mutex<Vec<Option<EpisodeSummary>>> = Mutex::new(vec![None; episodes]);
        self.envs[..workers]
            .par_iter_mut()
            .zip(policies.par_iter_mut())
            .zip(hooks.par_iter_mut())
            .for_each(|((env, policy), hook)| {
                let mut buffers = EpisodeBuffers::new(env);
                loop {
                    if stop() {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= episodes {
                        break;
                    }
                    let episode = options.first + k;
                    let spec = EpisodeSpec {
                        episode,
                        seed: episode_seed(seed, episode),
                        condition: options
                            .condition
                            .unwrap_or(episode % env.task().conditions().max(1)),
                        record: options.record,
                        sample: options.sample,
                    };
                    let summary = run_episode(env, policy, &spec, &mut *hook, &mut buffers).summary;
                    results.lock().expect("no worker panicked")[k] = Some(summary);
                    progress(finished.fetch_add(1, Ordering::Relaxed) + 1);
                }
            });
        // Every episode taken from the counter finished, so the ones that ran are a prefix.
        Ok(results
            .into_inner()
            .expect("no worker panicked")
            .into_iter()
            .map_while(|s| s)
            .collect())
    }
}

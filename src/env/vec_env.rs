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

use super::policy::{EpisodeStart, Policy, PolicyError, PolicyInput};
use super::{Env, EnvError, EnvState, TaskEnv};
use crate::io::dataset::EpisodeRecord;
use crate::seeds::{self, Stream};
use crate::sim::State;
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
}

impl EpisodeOptions {
    /// Episodes `0..count`, deterministic actions, not recorded.
    pub fn new(count: usize) -> EpisodeOptions {
        EpisodeOptions {
            first: 0,
            count,
            record: false,
            sample: false,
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
        let episodes = options.count;
        let workers = self.envs.len().min(episodes.max(1));
        let mut policies = (0..workers)
            .map(&make_policy)
            .collect::<Result<Vec<P>, _>>()?;
        let next = AtomicUsize::new(0);
        let finished = AtomicUsize::new(0);
        let results: Mutex<Vec<Option<EpisodeSummary>>> = Mutex::new(vec![None; episodes]);
        self.envs[..workers]
            .par_iter_mut()
            .zip(policies.par_iter_mut())
            .for_each(|(env, policy)| {
                let mut buffers = Buffers::new(env);
                loop {
                    if stop() {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= episodes {
                        break;
                    }
                    let summary =
                        run_one(env, policy, seed, options, options.first + k, &mut buffers);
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

/// A worker's buffers, reused across its episodes.
struct Buffers {
    action: Vec<f64>,
    state: State,
}

impl Buffers {
    fn new<T: Task>(env: &TaskEnv<T>) -> Buffers {
        Buffers {
            action: vec![0.0; env.action_dim()],
            state: env.data().state(),
        }
    }
}

fn run_one<T: Task, P: Policy>(
    env: &mut TaskEnv<T>,
    policy: &mut P,
    seed: u64,
    options: EpisodeOptions,
    episode: usize,
    buffers: &mut Buffers,
) -> EpisodeSummary {
    let episode_seed = episode_seed(seed, episode);
    let condition = episode % env.task().conditions().max(1);
    let reset = env.reset_in(episode_seed, condition).map(|_| ());
    let initial_state = env.state();
    let mut summary = EpisodeSummary {
        episode,
        seed: episode_seed,
        condition,
        episode_return: 0.0,
        steps: 0,
        goal_steps: 0,
        success: false,
        terminated: false,
        record: options.record.then(|| EpisodeRecord {
            observations: Vec::with_capacity(env.task().horizon() * env.obs_dim()),
            actions: Vec::with_capacity(env.task().horizon() * env.action_dim()),
            rewards: Vec::with_capacity(env.task().horizon()),
            terminated: false,
            initial_state: initial_state.to_flat(),
            condition,
            success: false,
        }),
        initial_state,
        error: reset.as_ref().err().map(ToString::to_string),
    };
    if reset.is_err() {
        return summary;
    }
    let Buffers { action, state } = buffers;
    env.data().save_state(state);
    let start = EpisodeStart {
        episode,
        seed: episode_seed,
        condition,
        params: &summary.initial_state.params,
        state,
    };
    if let Err(e) = policy.begin(&start) {
        summary.error = Some(e.to_string());
        return summary;
    }
    let mut rng = seeds::rng(episode_seed, Stream::Exploration, 0);
    while !env.is_done() {
        env.data().save_state(state);
        let input = PolicyInput {
            step: env.steps_taken(),
            obs: env.observation(),
            state,
        };
        let acted = if options.sample {
            policy.sample(&input, &mut rng, action)
        } else {
            policy.act(&input, action)
        };
        if let Err(e) = acted {
            summary.error = Some(e.to_string());
            break;
        }
        if let Some(r) = summary.record.as_mut() {
            r.observations.extend_from_slice(env.observation());
            r.actions
                .extend_from_slice(policy.label().unwrap_or(action.as_slice()));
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
    if summary.error.is_some() {
        // A failed episode is never a success, whatever its goal steps so far.
        summary.success = false;
    }
    if let Some(r) = summary.record.as_mut() {
        r.terminated = summary.terminated;
        r.success = summary.success;
    }
    summary
}

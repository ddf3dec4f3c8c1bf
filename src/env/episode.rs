//! The one episode function: [`run_episode`] runs one episode of an environment with a policy
//! from a given start, and an [`EpisodeHook`] sees every step — it may change what the policy
//! sees (sensor noise) and what the physics gets (pushes), and records, renders video frames,
//! reports progress or stops the episode (Ctrl-C). [`super::VecEnv`] runs its episodes through
//! it, one worker per environment; MPC runs, videos and the benchmarks call it directly.
//!
//! One control step, in order:
//!
//! ```text
//! state ← data's state; seen ← (state, observation)
//! hook.before_act(step, model, data, seen)      may edit seen (noise); Break ends the episode
//! action ← policy.act(seen) | policy.sample(seen, rng)
//! record (true observation, label or action)
//! hook.before_step(step, model, data, action)   may edit data's applied forces (pushes)
//! transition ← env.step(action)                 TaskEnv::step, the step Lockstep runs too
//! hook.after_step(step, model, data, transition)
//! ```
//!
//! and once at the end `hook.end(steps, model, data)`. The buffers ([`EpisodeBuffers`]) are
//! made once per worker and reused: nothing is allocated per step (the record's vectors are
//! sized for the horizon when the episode begins).

use std::ops::ControlFlow;

use super::policy::{EpisodeStart, Policy, PolicyError, PolicyInput};
use super::vec_env::EpisodeSummary;
use super::{Env, EnvError, TaskEnv, Transition};
use crate::io::dataset::EpisodeRecord;
use crate::seeds::{self, Stream};
use crate::sim::{Data, Model, State};
use crate::task::Task;

/// Which episode [`run_episode`] runs, and how.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeSpec {
    /// The episode's index in its run (the policy is told it).
    pub episode: usize,
    /// Its reset seed (the reset parameters and the exploration noise derive from it).
    pub seed: u64,
    /// The task condition it is reset in.
    pub condition: usize,
    /// Record observations, labels and rewards ([`EpisodeSummary::record`]).
    pub record: bool,
    /// Act with [`Policy::sample`] instead of the deterministic [`Policy::act`].
    pub sample: bool,
}

impl EpisodeSpec {
    /// Episode 0 reset with `seed` in `condition`: deterministic actions, not recorded.
    pub fn new(seed: u64, condition: usize) -> EpisodeSpec {
        EpisodeSpec {
            episode: 0,
            seed,
            condition,
            record: false,
            sample: false,
        }
    }
}

/// What the policy is about to see at a step; a hook may change it (sensor noise) without
/// touching the simulated system.
#[derive(Debug)]
pub struct Seen<'a> {
    /// The full state (experts plan from it). Before the hook: the simulator's own.
    pub state: &'a mut State,
    /// The observation. Before the hook: the environment's own.
    pub obs: &'a mut [f64],
}

/// Sees every step of an episode run by [`run_episode`]. Every method has a default that does
/// nothing, so a hook implements only what it needs; `()` is the hook that does nothing.
pub trait EpisodeHook {
    /// The episode begins (after the reset, before the policy's `begin`).
    fn begin(&mut self, _spec: &EpisodeSpec, _model: &Model, _data: &Data) {}
    /// Before the policy acts at control step `step`, with the simulated system as it is:
    /// may change what the policy sees. `Break` ends the episode here, before this step
    /// ([`EpisodeSummary::stopped`]; Ctrl-C, a video's last frame).
    fn before_act(
        &mut self,
        _step: usize,
        _model: &Model,
        _data: &Data,
        _seen: &mut Seen<'_>,
    ) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
    /// After the policy acted, before the physics step: may change the forces applied to the
    /// system (`qfrc_applied`, `xfrc_applied`: pushes). Editing the state itself makes the
    /// episode something other than the task's.
    fn before_step(&mut self, _step: usize, _model: &Model, _data: &mut Data, _action: &[f64]) {}
    /// After the physics step `step` (the transition's `info.step` is `step + 1`).
    fn after_step(
        &mut self,
        _step: usize,
        _model: &Model,
        _data: &Data,
        _transition: &Transition<'_>,
    ) {
    }
    /// Once when the episode ends (its last state; `steps` control steps taken), however it
    /// ended.
    fn end(&mut self, _steps: usize, _model: &Model, _data: &Data) {}
}

impl EpisodeHook for () {}

impl<H: EpisodeHook + ?Sized> EpisodeHook for &mut H {
    fn begin(&mut self, spec: &EpisodeSpec, model: &Model, data: &Data) {
        (**self).begin(spec, model, data)
    }
    fn before_act(
        &mut self,
        step: usize,
        model: &Model,
        data: &Data,
        seen: &mut Seen<'_>,
    ) -> ControlFlow<()> {
        (**self).before_act(step, model, data, seen)
    }
    fn before_step(&mut self, step: usize, model: &Model, data: &mut Data, action: &[f64]) {
        (**self).before_step(step, model, data, action)
    }
    fn after_step(&mut self, step: usize, model: &Model, data: &Data, t: &Transition<'_>) {
        (**self).after_step(step, model, data, t)
    }
    fn end(&mut self, steps: usize, model: &Model, data: &Data) {
        (**self).end(steps, model, data)
    }
}

/// Why an episode stopped before its end.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    /// The reset failed (a condition out of range, an unstable start).
    #[error(transparent)]
    Reset(EnvError),
    /// The policy refused the episode or an action.
    #[error(transparent)]
    Policy(#[from] PolicyError),
    /// The step failed (an unstable simulation, a non-finite action).
    #[error(transparent)]
    Step(EnvError),
}

/// The outcome of [`run_episode`]: the summary, and the error that ended it early, if any
/// (the summary's `error` is its message).
#[derive(Debug)]
pub struct Episode {
    /// The episode's figures (and record).
    pub summary: EpisodeSummary,
    /// What ended it early, typed.
    pub error: Option<EpisodeError>,
}

impl Episode {
    /// The summary, or the error that ended the episode early.
    ///
    /// Errors: the [`EpisodeError`] that ended it.
    pub fn into_result(self) -> Result<EpisodeSummary, EpisodeError> {
        match self.error {
            Some(e) => Err(e),
            None => Ok(self.summary),
        }
    }
}

/// One worker's buffers for [`run_episode`], made once and reused across its episodes.
#[derive(Debug)]
pub struct EpisodeBuffers {
    action: Vec<f64>,
    obs: Vec<f64>,
    state: State,
}

impl EpisodeBuffers {
    /// Buffers sized for `env`.
    pub fn new<T: Task>(env: &TaskEnv<T>) -> EpisodeBuffers {
        EpisodeBuffers {
            action: vec![0.0; env.action_dim()],
            obs: vec![0.0; env.obs_dim()],
            state: env.data().state(),
        }
    }
}

/// Runs one episode of `env` with `policy` as `spec` says (reset with `spec.seed` in
/// `spec.condition`, then control steps until the task's horizon or a terminal state), `hook`
/// seeing every step (see the module's docs for the order). Sampled actions draw from a
/// generator seeded by the episode's seed ([`Stream::Exploration`]). An episode that fails
/// (the reset's, the policy's or the simulator's error) ends there: its summary says why and
/// is never a success; an episode the hook stops ends with `stopped` and is not a success.
pub fn run_episode<T: Task, P: Policy + ?Sized, H: EpisodeHook>(
    env: &mut TaskEnv<T>,
    policy: &mut P,
    spec: &EpisodeSpec,
    mut hook: H,
    buffers: &mut EpisodeBuffers,
) -> Episode {
    let reset = env.reset_in(spec.seed, spec.condition).map(|_| ());
    let initial_state = env.state();
    let horizon = env.task().horizon();
    let mut summary = EpisodeSummary {
        episode: spec.episode,
        seed: spec.seed,
        condition: spec.condition,
        episode_return: 0.0,
        steps: 0,
        goal_steps: 0,
        success: false,
        terminated: false,
        stopped: false,
        record: spec.record.then(|| EpisodeRecord {
            observations: Vec::with_capacity(horizon * env.obs_dim()),
            actions: Vec::with_capacity(horizon * env.action_dim()),
            rewards: Vec::with_capacity(horizon),
            terminated: false,
            initial_state: initial_state.to_flat(),
            condition: spec.condition,
            success: false,
        }),
        initial_state,
        error: None,
    };
    if let Err(e) = reset {
        summary.error = Some(e.to_string());
        return Episode {
            summary,
            error: Some(EpisodeError::Reset(e)),
        };
    }
    hook.begin(spec, env.task().model(), env.data());
    let EpisodeBuffers { action, obs, state } = buffers;
    env.data().save_state(state);
    let start = EpisodeStart {
        episode: spec.episode,
        seed: spec.seed,
        condition: spec.condition,
        params: &summary.initial_state.params,
        state,
    };
    let mut error = policy.begin(&start).err().map(EpisodeError::Policy);
    let mut rng = seeds::rng(spec.seed, Stream::Exploration, 0);
    while error.is_none() && !env.is_done() {
        let step = env.steps_taken();
        env.data().save_state(state);
        obs.copy_from_slice(env.observation());
        let mut seen = Seen {
            state: &mut *state,
            obs: obs.as_mut_slice(),
        };
        if hook
            .before_act(step, env.task().model(), env.data(), &mut seen)
            .is_break()
        {
            summary.stopped = true;
            break;
        }
        let input = PolicyInput {
            step,
            obs: seen.obs,
            state: seen.state,
        };
        let acted = if spec.sample {
            policy.sample(&input, &mut rng, action)
        } else {
            policy.act(&input, action)
        };
        if let Err(e) = acted {
            error = Some(EpisodeError::Policy(e));
            break;
        }
        let recorded = summary.record.as_ref().map_or(0, |r| r.observations.len());
        if let Some(r) = summary.record.as_mut() {
            r.observations.extend_from_slice(env.observation());
            r.actions
                .extend_from_slice(policy.label().unwrap_or(action.as_slice()));
        }
        let (model, data) = env.model_and_data_mut();
        hook.before_step(step, model, data, action);
        match env.step(action) {
            Ok(t) => {
                let (reward, terminated, truncated, info) =
                    (t.reward, t.terminated, t.truncated, t.info);
                summary.episode_return += reward;
                summary.steps = info.step;
                summary.goal_steps = info.goal_steps;
                summary.success = info.episode_success;
                summary.terminated = terminated;
                if let Some(r) = summary.record.as_mut() {
                    r.rewards.push(reward);
                }
                // The step's transition borrowed the environment mutably; the hook's sees the
                // observation beside the model and data.
                let t = Transition {
                    obs: env.observation(),
                    reward,
                    terminated,
                    truncated,
                    info,
                };
                hook.after_step(step, env.task().model(), env.data(), &t);
            }
            Err(e) => {
                if let Some(r) = summary.record.as_mut() {
                    let a = env.action_dim();
                    r.observations.truncate(recorded);
                    r.actions.truncate(r.actions.len() - a);
                }
                error = Some(EpisodeError::Step(e));
                break;
            }
        }
    }
    if error.is_some() || summary.stopped {
        // A failed or stopped episode is never a success, whatever its goal steps so far.
        summary.success = false;
    }
    summary.error = error.as_ref().map(ToString::to_string);
    if let Some(r) = summary.record.as_mut() {
        r.terminated = summary.terminated;
        r.success = summary.success;
    }
    hook.end(env.steps_taken(), env.task().model(), env.data());
    Episode { summary, error }
}

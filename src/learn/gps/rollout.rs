//! GPS's trajectories on the one runner: [`Sampler`] runs a policy's episodes of a planning
//! task through [`VecEnv`] (one environment per worker, whole episodes per worker) in the
//! task's current condition from its start state (no reset noise), and a hook records what
//! guided policy search needs of each: the state before every control, the control the
//! policy commanded (the simulator clamps it to the actuator ranges as it applies it), the
//! observation, and the planning cost in GPS's convention — the running cost of (x_t, u_t) at every step,
//! read after a forward pass with u_t set (where iLQG reads it; the solver's warm start put
//! back after it, so the trajectory is the runner's own), and the terminal cost at the
//! last state before the last control (the samples hold no state after it). Episode i of a
//! call is the i-th of the results whatever the thread count; a policy that draws its noise
//! from the episode's index ([`crate::learn::experts::ExplorationNoise::Smoothed`]) gives the
//! same numbers on any number of workers.

use std::sync::Mutex;

use crate::control::problem::Problem;
use std::ops::ControlFlow;

use crate::env::{
    EpisodeHook, EpisodeOptions, EpisodeSpec, EpisodeSummary, Policy, PolicyError, Seen, VecEnv,
};
use crate::sim::linearize::Residual;
use crate::sim::{Data, Model, State};
use crate::task::{PlanningTask, ResetNoise};

use super::LearnError;

/// A rollout's figures: its planning cost and its trajectory.
#[derive(Debug, Clone, Default)]
pub struct Rollout {
    /// The planning cost: running cost at every step, the terminal cost at the last state
    /// before the last control.
    pub cost: f64,
    /// The controls the policy commanded (T × nu; the simulator clamps them to the actuator
    /// ranges as it applies them). GPS fits its dynamics and quadratizes its cost on these,
    /// the variable its controllers output (cbfinn/gps records the commanded action too);
    /// fitting on the clamped controls while the LQG step moves the unclamped mean made the
    /// two describe different inputs wherever an actuator saturates.
    pub ctrls: Vec<f64>,
    /// The state before each control (T), with that control set.
    pub states: Vec<State>,
    /// What the policy observed before each control (T × the task's observation size).
    pub observations: Vec<f64>,
    /// The state after the last control.
    pub final_state: State,
}

/// One episode of [`Sampler::run_each`]: its rollout and summary, or why it failed.
pub type EpisodeOutcome = Result<(Rollout, EpisodeSummary), LearnError>;

/// Episodes of a planning task's current condition for guided policy search (module docs).
#[derive(Debug)]
pub struct Sampler<T: PlanningTask> {
    envs: VecEnv<T>,
    condition: usize,
}

impl<T: PlanningTask> Sampler<T> {
    /// `workers` environments over a copy of `task` without reset noise, resetting in its
    /// current condition (`workers` 0: the current rayon pool's thread count).
    ///
    /// Errors: the task's (a reset noise it refuses), the simulator's.
    pub fn new(task: &T, workers: usize) -> Result<Sampler<T>, LearnError> {
        let mut task = task.clone();
        task.set_reset_noise(ResetNoise {
            qpos_std: 0.0,
            qvel_std: 0.0,
        })?;
        Self::keeping_reset_noise(&task, workers)
    }

    /// [`Sampler::new`] with the task's own reset noise: every episode starts from the
    /// condition's start state plus that noise, drawn from the episode's seed (MDGPS's
    /// samples, so that the network is trained where it is tested).
    ///
    /// Errors: as [`Sampler::new`].
    pub fn keeping_reset_noise(task: &T, workers: usize) -> Result<Sampler<T>, LearnError> {
        let task = task.clone();
        let workers = if workers == 0 {
            rayon::current_num_threads()
        } else {
            workers
        };
        Ok(Sampler {
            condition: task.condition(),
            envs: VecEnv::new(&task, workers)?,
        })
    }

    /// Runs the episodes `options` names (`first..first + count`; sampled actions and the
    /// record as it says; the condition is always the task's) of a run seeded `seed` (the
    /// runner's per-episode generators), with a policy per worker from `make_policy`, the
    /// costs those of `problem` (the stage GPS minimizes); the rollouts in episode order, each
    /// with its summary.
    ///
    /// Errors: [`LearnError::Episode`] for an episode that failed (an unstable simulation, a
    /// policy's error), or a `problem` of another horizon than the task's episodes; the first
    /// error of `make_policy`.
    pub fn run<R, RT, P, M>(
        &mut self,
        problem: &Problem<'_, R, RT>,
        seed: u64,
        options: EpisodeOptions,
        make_policy: M,
    ) -> Result<Vec<(Rollout, EpisodeSummary)>, LearnError>
    where
        R: Residual,
        RT: Residual,
        P: Policy + Send,
        M: Fn(usize) -> Result<P, PolicyError> + Sync,
    {
        self.run_each(problem, seed, options, make_policy)?
            .into_iter()
            .collect()
    }

    /// [`Sampler::run`] with each episode's own outcome: an episode that failed (an unstable
    /// simulation) is its error, and the others are kept (a baseline's candidate that blows
    /// up is a bad candidate, not the end of the comparison).
    ///
    /// Errors: a `problem` of another horizon than the task's episodes; the first error of
    /// `make_policy`.
    pub fn run_each<R, RT, P, M>(
        &mut self,
        problem: &Problem<'_, R, RT>,
        seed: u64,
        options: EpisodeOptions,
        make_policy: M,
    ) -> Result<Vec<EpisodeOutcome>, LearnError>
    where
        R: Residual,
        RT: Residual,
        P: Policy + Send,
        M: Fn(usize) -> Result<P, PolicyError> + Sync,
    {
        let (first, count) = (options.first, options.count);
        let task = self.envs.task();
        if problem.horizon != task.horizon() || problem.substeps != task.frame_skip() {
            return Err(LearnError::Episode {
                episode: first,
                message: format!(
                    "a problem of {} steps of {} substeps for episodes of {} steps of {}",
                    problem.horizon,
                    problem.substeps,
                    task.horizon(),
                    task.frame_skip()
                ),
            });
        }
        let obs_dim = crate::task::Task::obs_dim(task);
        let results: Mutex<Vec<Option<Rollout>>> = Mutex::new(vec![None; count]);
        let summaries = self.envs.run_episodes_hooked(
            seed,
            options.in_condition(self.condition),
            make_policy,
            |_| CostHook {
                problem,
                warmstart: Vec::with_capacity(problem.model.nv()),
                first,
                obs_dim,
                results: &results,
                r: vec![0.0; problem.running_residual.dim()],
                rt: vec![0.0; problem.terminal_residual.dim()],
                current: None,
            },
            &|_| (),
            &|| false,
        )?;
        let rollouts = results.into_inner().expect("no worker panicked");
        Ok(summaries
            .into_iter()
            .zip(rollouts)
            .map(|(summary, rollout)| match (&summary.error, rollout) {
                (None, Some(r)) => Ok((r, summary)),
                (Some(message), _) => Err(LearnError::Episode {
                    episode: summary.episode,
                    message: message.clone(),
                }),
                (None, None) => Err(LearnError::Episode {
                    episode: summary.episode,
                    message: "the episode recorded no rollout".into(),
                }),
            })
            .collect())
    }
}

/// The hook of [`Sampler::run`]: one per worker, its rollout in progress.
struct CostHook<'a, 'm, R: Residual, RT: Residual> {
    problem: &'a Problem<'m, R, RT>,
    /// The solver's warm start before the hook's forward pass.
    warmstart: Vec<f64>,
    first: usize,
    /// The task's observation size.
    obs_dim: usize,
    results: &'a Mutex<Vec<Option<Rollout>>>,
    r: Vec<f64>,
    rt: Vec<f64>,
    /// The episode's index and its rollout so far (`None` once a forward pass failed).
    current: Option<(usize, Option<Rollout>)>,
}

impl<R: Residual, RT: Residual> EpisodeHook for CostHook<'_, '_, R, RT> {
    fn begin(&mut self, spec: &EpisodeSpec, _model: &Model, _data: &Data) {
        let p = self.problem;
        self.current = Some((
            spec.episode,
            Some(Rollout {
                cost: 0.0,
                ctrls: Vec::with_capacity(p.horizon * p.model.nu()),
                states: Vec::with_capacity(p.horizon),
                observations: Vec::with_capacity(p.horizon * self.obs_dim),
                final_state: State::default(),
            }),
        ));
    }

    fn before_act(
        &mut self,
        _step: usize,
        _model: &Model,
        _data: &Data,
        seen: &mut Seen<'_>,
    ) -> ControlFlow<()> {
        if let Some((_, Some(rollout))) = self.current.as_mut() {
            rollout.observations.extend_from_slice(seen.obs);
        }
        ControlFlow::Continue(())
    }

    fn before_step(&mut self, step: usize, model: &Model, data: &mut Data, action: &[f64]) {
        let p = self.problem;
        let Some((_, Some(rollout))) = self.current.as_mut() else {
            return;
        };
        // The forward pass saves its accelerations as the solver's next warm start: put the
        // step's own back, so that the trajectory is the one the runner has without this hook
        // (and the cost is read exactly where the step's forward dynamics will read it).
        self.warmstart.clear();
        self.warmstart.extend_from_slice(data.qacc_warmstart());
        if data
            .set_ctrl(action)
            .and_then(|()| data.forward(model))
            .is_err()
        {
            // The step that follows fails the same way and the episode says why.
            self.current.as_mut().expect("checked").1 = None;
            return;
        }
        p.running_residual.eval(model, data, &mut self.r);
        rollout.cost += p.running.value(&self.r);
        if step + 1 == p.horizon {
            p.terminal_residual.eval(model, data, &mut self.rt);
            rollout.cost += p.terminal.value(&self.rt);
        }
        data.qacc_warmstart_mut().copy_from_slice(&self.warmstart);
        rollout.states.push(data.state());
        rollout.ctrls.extend_from_slice(action);
    }

    fn end(&mut self, _steps: usize, _model: &Model, data: &Data) {
        if let Some((episode, Some(mut rollout))) = self.current.take() {
            rollout.final_state = data.state();
            self.results.lock().expect("no worker panicked")[episode - self.first] = Some(rollout);
        }
    }
}

/// Open-loop controls as a [`Policy`]: episode `first + i` applies `plans[i]` (T × nu
/// controls, one row per step) whatever it observes (CEM's candidates, the initial controls).
#[derive(Debug, Clone)]
pub struct OpenLoop<'a> {
    plans: &'a [Vec<f64>],
    first: usize,
    current: usize,
}

impl<'a> OpenLoop<'a> {
    /// The plans of episodes `first..first + plans.len()`.
    pub fn new(plans: &'a [Vec<f64>], first: usize) -> OpenLoop<'a> {
        OpenLoop {
            plans,
            first,
            current: 0,
        }
    }
}

impl Policy for OpenLoop<'_> {
    fn name(&self) -> String {
        "open-loop controls".into()
    }
    fn begin(&mut self, start: &crate::env::EpisodeStart<'_>) -> Result<(), PolicyError> {
        self.current = start
            .episode
            .checked_sub(self.first)
            .filter(|&i| i < self.plans.len())
            .ok_or_else(|| {
                PolicyError::Unavailable(format!(
                    "no open-loop plan for episode {} (plans for {}..{})",
                    start.episode,
                    self.first,
                    self.first + self.plans.len()
                ))
            })?;
        Ok(())
    }
    fn act(
        &mut self,
        input: &crate::env::PolicyInput<'_>,
        action: &mut [f64],
    ) -> Result<(), PolicyError> {
        let nu = action.len();
        let plan = &self.plans[self.current];
        let row =
            plan.get(input.step * nu..(input.step + 1) * nu)
                .ok_or(PolicyError::Dimension {
                    what: "open-loop plan",
                    expected: (input.step + 1) * nu,
                    got: plan.len(),
                })?;
        action.copy_from_slice(row);
        Ok(())
    }
}

/// A policy whose actions are clamped to the actuator ranges (what the simulator applies), so
/// that its label is the control that acts: MPC's demonstrations, before their noise.
pub(crate) struct Clamped<P> {
    /// The policy.
    pub inner: P,
    /// The ranges (`None`: unbounded).
    pub ranges: Vec<Option<(f64, f64)>>,
}

impl<P: Policy> Policy for Clamped<P> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn begin(&mut self, start: &crate::env::EpisodeStart<'_>) -> Result<(), PolicyError> {
        self.inner.begin(start)
    }
    fn act(
        &mut self,
        input: &crate::env::PolicyInput<'_>,
        action: &mut [f64],
    ) -> Result<(), PolicyError> {
        self.inner.act(input, action)?;
        for (a, range) in action.iter_mut().zip(&self.ranges) {
            if let Some((lo, hi)) = *range {
                *a = a.clamp(lo, hi);
            }
        }
        Ok(())
    }
}

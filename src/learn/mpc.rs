//! MPC over any planner, as a [`Policy`]: at an episode's start the planner is reset to the
//! measured state (optionally from a nominal plan) and improved by its warm-up budget; at every
//! later step the plan is shifted by one control step, re-rolled from the measured state and
//! improved by the per-step budget; the action is the plan's first.

use crate::control::planner::{Budget, Planner};
use crate::env::{EpisodeStart, Policy, PolicyError, PolicyInput};

/// Receding-horizon control with a [`Planner`].
#[derive(Debug)]
pub struct MpcPolicy<P: Planner> {
    planner: P,
    nominal: Option<Vec<f64>>,
    warmup: Budget,
    per_step: Budget,
}

impl<P: Planner> MpcPolicy<P> {
    /// MPC with `planner`, restarted at every episode from `nominal` (horizon × nu controls;
    /// `None`: the planner's own guess), `warmup` at the start and `per_step` at every step.
    pub fn new(planner: P, nominal: Option<Vec<f64>>, warmup: Budget, per_step: Budget) -> Self {
        MpcPolicy {
            planner,
            nominal,
            warmup,
            per_step,
        }
    }

    /// The planner.
    pub fn planner(&self) -> &P {
        &self.planner
    }

    /// The planner, mutably (to edit its model between episodes).
    pub fn planner_mut(&mut self) -> &mut P {
        &mut self.planner
    }
}

impl<P: Planner> Policy for MpcPolicy<P> {
    fn name(&self) -> String {
        format!("mpc ({})", self.planner.name())
    }

    fn begin(&mut self, start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
        self.planner
            .reset(start.state, self.nominal.as_deref(), start.seed)?;
        self.planner.improve(self.warmup)?;
        Ok(())
    }

    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        let nu = self.planner.nu();
        if action.len() != nu {
            return Err(PolicyError::Dimension {
                what: "MPC action",
                expected: nu,
                got: action.len(),
            });
        }
        if input.step > 0 {
            self.planner.shift(1);
            self.planner.set_state(input.state)?;
            self.planner.improve(self.per_step)?;
        }
        self.planner.action(0, action);
        Ok(())
    }
}

/// What [`run_disturbed`] measured.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcRun {
    /// Control steps simulated.
    pub steps: usize,
    /// The episode's return (on a planning task: minus the running costs along the executed
    /// trajectory and the terminal cost at its end).
    pub episode_return: f64,
    /// Whether the episode met the task's success rule.
    pub success: bool,
    /// Executed positions at every control step, steps + 1 rows of nq.
    pub qpos: Vec<f64>,
    /// Executed controls, steps rows of nu.
    pub ctrl: Vec<f64>,
    /// The state after the last step.
    pub final_state: crate::sim::State,
    /// Simulated seconds per wall-clock second (planning included).
    pub realtime_factor: f64,
    /// Whether `progress` stopped the episode before its end (Ctrl-C): the figures are those
    /// of the steps taken, and `success` is false.
    pub stopped: bool,
}

/// One episode of `env` in `condition` (reset seeded `seed`) with `policy`, disturbed: the
/// pushes act on the simulated system (its `qfrc_applied` is cleared before every step) and
/// the sensor noise corrupts the state the policy sees. `progress(step, model, data)` before
/// every step and once after the last (with `step` = the steps taken; what it returns then
/// is ignored), with the simulated system as it is (a video recorder draws it); when it
/// breaks, the episode ends there ([`MpcRun::stopped`]).
///
/// Errors: the reset's, the policy's, the simulator's (an unstable state ends the run).
pub fn run_disturbed<T: crate::task::Task, P: Policy>(
    env: &mut crate::env::TaskEnv<T>,
    policy: &mut P,
    seed: u64,
    condition: usize,
    disturbances: &mut crate::control::mpc::Disturbances,
    mut progress: impl FnMut(usize, &crate::sim::Model, &crate::sim::Data) -> std::ops::ControlFlow<()>,
) -> Result<MpcRun, super::LearnError> {
    use crate::env::Env;
    env.reset_in(seed, condition)?;
    let (nq, nu) = (env.task().model().nq(), env.task().model().nu());
    let horizon = env.task().horizon();
    let mut state = env.data().state();
    let params = env.task().params();
    policy.begin(&EpisodeStart {
        episode: 0,
        seed,
        condition,
        params: &params,
        state: &state,
    })?;
    let mut run = MpcRun {
        steps: 0,
        episode_return: 0.0,
        success: false,
        qpos: Vec::with_capacity((horizon + 1) * nq),
        ctrl: Vec::with_capacity(horizon * nu),
        final_state: state.clone(),
        realtime_factor: 0.0,
        stopped: false,
    };
    let mut action = vec![0.0; env.action_dim()];
    let started = std::time::Instant::now();
    let sim_start = env.data().time();
    while !env.is_done() {
        let step = env.steps_taken();
        if progress(step, env.task().model(), env.data()).is_break() {
            run.stopped = true;
            run.success = false;
            break;
        }
        env.data().save_state(&mut state);
        run.qpos.extend_from_slice(&state.qpos);
        disturbances.noise.apply(&mut state);
        policy.act(
            &PolicyInput {
                step,
                obs: env.observation(),
                state: &state,
            },
            &mut action,
        )?;
        let data = env.data_mut();
        data.qfrc_applied_mut().fill(0.0);
        data.xfrc_applied_mut().fill(0.0);
        disturbances.pushes.apply(step, data);
        let t = env.step(&action)?;
        run.episode_return += t.reward;
        run.success = t.info.episode_success;
        run.steps = t.info.step;
        run.ctrl.extend_from_slice(env.data().ctrl());
    }
    run.qpos.extend_from_slice(env.data().qpos());
    run.final_state = env.data().state();
    let _ = progress(env.steps_taken(), env.task().model(), env.data());
    let wall = started.elapsed().as_secs_f64();
    run.realtime_factor = (env.data().time() - sim_start) / wall.max(1e-12);
    Ok(run)
}

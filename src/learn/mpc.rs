//! MPC over any planner, as a [`Policy`]: at an episode's start the planner is reset to the
//! measured state (optionally from a nominal plan) and improved by its warm-up budget; at every
//! later step the plan is shifted by one control step, re-rolled from the measured state and
//! improved by the per-step budget; the action is the plan's first.

use crate::control::planner::{Budget, Planner};
use crate::env::{
    EpisodeBuffers, EpisodeHook, EpisodeSpec, EpisodeStart, Policy, PolicyError, PolicyInput, Seen,
    run_episode,
};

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

/// The hook of [`run_disturbed`]: the pushes on the simulated system, the sensor noise on the
/// state the policy sees, the executed positions and controls, and `progress`.
struct Disturbed<'d, F> {
    disturbances: &'d mut crate::control::mpc::Disturbances,
    progress: F,
    qpos: Vec<f64>,
    ctrl: Vec<f64>,
    final_state: Option<crate::sim::State>,
    /// When the first step began (the warm-up plan is not timed).
    started: Option<std::time::Instant>,
    sim_start: f64,
    sim_end: f64,
}

impl<F> EpisodeHook for Disturbed<'_, F>
where
    F: FnMut(usize, &crate::sim::Model, &crate::sim::Data) -> std::ops::ControlFlow<()>,
{
    fn begin(&mut self, _spec: &EpisodeSpec, _model: &crate::sim::Model, data: &crate::sim::Data) {
        self.sim_start = data.time();
    }
    fn before_act(
        &mut self,
        step: usize,
        model: &crate::sim::Model,
        data: &crate::sim::Data,
        seen: &mut Seen<'_>,
    ) -> std::ops::ControlFlow<()> {
        self.started.get_or_insert_with(std::time::Instant::now);
        (self.progress)(step, model, data)?;
        self.qpos.extend_from_slice(&seen.state.qpos);
        self.disturbances.noise.apply(seen.state);
        std::ops::ControlFlow::Continue(())
    }
    fn before_step(
        &mut self,
        step: usize,
        _model: &crate::sim::Model,
        data: &mut crate::sim::Data,
        _action: &[f64],
    ) {
        data.qfrc_applied_mut().fill(0.0);
        data.xfrc_applied_mut().fill(0.0);
        self.disturbances.pushes.apply(step, data);
    }
    fn after_step(
        &mut self,
        _step: usize,
        _model: &crate::sim::Model,
        data: &crate::sim::Data,
        _transition: &crate::env::Transition<'_>,
    ) {
        self.ctrl.extend_from_slice(data.ctrl());
    }
    fn end(&mut self, steps: usize, model: &crate::sim::Model, data: &crate::sim::Data) {
        self.qpos.extend_from_slice(data.qpos());
        self.final_state = Some(data.state());
        self.sim_end = data.time();
        // What progress returns after the last step is ignored.
        let _ = (self.progress)(steps, model, data);
    }
}

/// One episode of `env` in `condition` (reset seeded `seed`) with `policy`, disturbed, on the
/// one episode function ([`crate::env::run_episode`]): the pushes act on the simulated system
/// (its `qfrc_applied` and `xfrc_applied` are cleared before every step) and the sensor noise
/// corrupts the state the policy sees. `progress(step, model, data)` before every step and
/// once after the last (with `step` = the steps taken; what it returns then is ignored), with
/// the simulated system as it is (a video recorder draws it); when it breaks, the episode
/// ends there ([`MpcRun::stopped`]).
///
/// Errors: the reset's, the policy's, the simulator's (an unstable state ends the run).
pub fn run_disturbed<T: crate::task::Task, P: Policy>(
    env: &mut crate::env::TaskEnv<T>,
    policy: &mut P,
    seed: u64,
    condition: usize,
    disturbances: &mut crate::control::mpc::Disturbances,
    progress: impl FnMut(usize, &crate::sim::Model, &crate::sim::Data) -> std::ops::ControlFlow<()>,
) -> Result<MpcRun, super::LearnError> {
    let (nq, nu) = (env.task().model().nq(), env.task().model().nu());
    let horizon = env.task().horizon();
    let mut hook = Disturbed {
        disturbances,
        progress,
        qpos: Vec::with_capacity((horizon + 1) * nq),
        ctrl: Vec::with_capacity(horizon * nu),
        final_state: None,
        started: None,
        sim_start: 0.0,
        sim_end: 0.0,
    };
    let mut buffers = EpisodeBuffers::new(env);
    let episode = run_episode(
        env,
        policy,
        &EpisodeSpec::new(seed, condition),
        &mut hook,
        &mut buffers,
    );
    let summary = episode.into_result()?;
    let wall = hook.started.map_or(0.0, |s| s.elapsed().as_secs_f64());
    Ok(MpcRun {
        steps: summary.steps,
        episode_return: summary.episode_return,
        success: summary.success,
        qpos: hook.qpos,
        ctrl: hook.ctrl,
        final_state: hook.final_state.expect("the hook's end ran"),
        realtime_factor: (hook.sim_end - hook.sim_start) / wall.max(1e-12),
        stopped: summary.stopped,
    })
}

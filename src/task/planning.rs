//! What planning tasks share as environments: the start-state noise of their reset
//! distribution ([`ResetNoise`]), their per-step reward (minus the planning cost: the running
//! cost of each step, the last step also paying the terminal cost, so an episode's return is
//! minus the cost iLQG minimizes), and the [`Task`] methods every planning task implements the
//! same way ([`planning_env_methods!`](crate::planning_env_methods)).

use rand_distr::{Distribution, Normal};

use super::PlanningTask;
use super::environment::{StepEval, Task, TaskError, check_condition};
use crate::control::cost::{Residual, Terms};
use crate::sim::Data;

/// What a planning task's observation holds (`[task] observation`): everything the task
/// observes, or (`blind`) the joint angles and velocities only — the peg tasks' "search for an
/// unknown slot" of guided policy search, where the hole's position is left out and the
/// policy must find it by touch. Planners always see the full state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Observation {
    /// The task's whole observation. The default.
    #[default]
    Full,
    /// `qpos` and `qvel` only (the tasks that have more: the pegs).
    Blind,
}

impl Observation {
    /// The name in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Observation::Full => "full",
            Observation::Blind => "blind",
        }
    }
}

/// The `[task]` table of the planning binaries: what the learners observe.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanningTaskSettings {
    /// The observation. Default `full`.
    pub observation: Observation,
}

/// Gaussian noise added to a condition's start state at reset.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ResetNoise {
    /// Standard deviation on every `qpos` entry (rad or m; finite, ≥ 0). Default 0.05.
    pub qpos_std: f64,
    /// Standard deviation on every `qvel` entry (rad/s or m/s; finite, ≥ 0). Default 0.
    pub qvel_std: f64,
}

impl Default for ResetNoise {
    fn default() -> Self {
        ResetNoise {
            qpos_std: 0.05,
            qvel_std: 0.0,
        }
    }
}

impl ResetNoise {
    /// The registered task `name`'s reset noise: its task file's `[reset]` over the defaults
    /// (the defaults for a task that is not registered).
    pub fn for_task(name: &str) -> ResetNoise {
        crate::task::registry::table_or_default(name, "reset")
    }

    /// Checks both deviations. Errors: [`TaskError::Setting`] naming the one that is negative,
    /// NaN or infinite.
    pub fn check(&self, task: &'static str) -> Result<(), TaskError> {
        for (setting, value) in [
            ("reset.qpos_std", self.qpos_std),
            ("reset.qvel_std", self.qvel_std),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(TaskError::Setting {
                    task,
                    setting,
                    value: value.to_string(),
                    expected: "must be finite and ≥ 0",
                });
            }
        }
        Ok(())
    }
}

/// The planning cost's terms and residual buffers, built at an episode's first step.
#[derive(Debug, Clone)]
pub struct PlanningCost<R, RT> {
    running: Terms,
    running_residual: R,
    terminal: Terms,
    terminal_residual: RT,
    r: Vec<f64>,
    rt: Vec<f64>,
}

impl<R: Residual, RT: Residual> PlanningCost<R, RT> {
    /// The cost of `task` as it is now (stage, condition). Errors: [`TaskError::Cost`] if its
    /// terms do not fit its residuals.
    pub fn of<T: PlanningTask<Running = R, Terminal = RT>>(task: &T) -> Result<Self, TaskError> {
        let (running, running_residual) = task.running();
        let (terminal, terminal_residual) = task.terminal();
        let cost = |source| TaskError::Cost {
            task: task.name(),
            source,
        };
        Ok(PlanningCost {
            running: Terms::new(running, running_residual.dim()).map_err(cost)?,
            terminal: Terms::new(terminal, terminal_residual.dim()).map_err(cost)?,
            r: vec![0.0; running_residual.dim()],
            rt: vec![0.0; terminal_residual.dim()],
            running_residual,
            terminal_residual,
        })
    }
}

/// The environment scratch of a planning task: its cost, built at the first step.
pub type PlanningScratch<T> =
    Option<PlanningCost<<T as PlanningTask>::Running, <T as PlanningTask>::Terminal>>;

/// [`Task::reset`] of a planning task: selects `condition`, then restores its start state with
/// [`PlanningTask::reset_noise`] added (drawn from `rng`, qpos entries first) and runs a
/// forward pass. Errors: [`TaskError::Condition`], [`TaskError::Setting`] for a bad noise, the
/// simulator's.
pub fn reset<T: PlanningTask>(
    task: &mut T,
    condition: usize,
    rng: &mut dyn rand::RngCore,
    data: &mut Data,
) -> Result<(), TaskError> {
    check_condition(task, condition)?;
    let noise = task.reset_noise();
    noise.check(task.name())?;
    task.set_condition(condition)?;
    let mut state = task.initial_state();
    let normal = |std: f64| Normal::new(0.0, std).expect("validated: finite, ≥ 0");
    let (qp, qv) = (normal(noise.qpos_std), normal(noise.qvel_std));
    for q in &mut state.qpos {
        *q += qp.sample(rng);
    }
    for v in &mut state.qvel {
        *v += qv.sample(rng);
    }
    data.restore_state_and_forward(task.model(), &state)?;
    Ok(())
}

/// [`Task::step`] of a planning task: the control step with the running residual read where
/// iLQG reads it, then a forward pass (observations see the new state's kinematics); the
/// reward is minus the running cost, on the last step also minus the terminal cost, and the
/// goal is [`PlanningTask::success`] of the final state (false before it).
pub fn step<T: PlanningTask>(
    task: &T,
    scratch: &mut PlanningScratch<T>,
    data: &mut Data,
    ctrl: &[f64],
    last: bool,
) -> Result<StepEval, TaskError> {
    if scratch.is_none() {
        *scratch = Some(PlanningCost::of(task)?);
    }
    let PlanningCost {
        running,
        running_residual,
        terminal,
        terminal_residual,
        r,
        rt,
    } = scratch.as_mut().expect("built above");
    let model = task.model();
    data.control_step_observed(model, ctrl, task.frame_skip(), |m, d| {
        running_residual.eval(m, d, r)
    })?;
    data.forward(model)?;
    let mut reward = -running.value(r);
    let mut goal = false;
    if last {
        terminal_residual.eval(model, data, rt);
        reward -= terminal.value(rt);
        goal = task.success(&data.state());
    }
    Ok(StepEval {
        reward,
        goal,
        terminated: false,
    })
}

/// The [`Task`] methods of a planning task with no reset parameters whose horizon is its
/// field `horizon` (inside its `impl Task for …` block, beside [`planning_env_methods`]):
/// `horizon`, `params` (none) and `set_params` (refuses any).
#[macro_export]
macro_rules! unparameterized_env_methods {
    () => {
        fn horizon(&self) -> usize {
            self.horizon
        }
        fn params(&self) -> Vec<f64> {
            Vec::new()
        }
        fn set_params(&mut self, params: &[f64]) -> Result<(), $crate::task::TaskError> {
            $crate::task::planning::no_params(self, params)
        }
    };
}

/// The [`PlanningTask`](crate::task::PlanningTask) methods over the fields `reset_noise` and
/// `horizon` (inside its `impl PlanningTask for …` block): `reset_noise`, `set_reset_noise`
/// (checked, the error naming the task) and `set_horizon`.
#[macro_export]
macro_rules! planning_task_field_methods {
    () => {
        fn reset_noise(&self) -> $crate::task::ResetNoise {
            self.reset_noise
        }
        fn set_reset_noise(
            &mut self,
            noise: $crate::task::ResetNoise,
        ) -> Result<(), $crate::task::TaskError> {
            noise.check($crate::task::Task::name(self))?;
            self.reset_noise = noise;
            Ok(())
        }
        fn set_horizon(&mut self, horizon: usize) {
            self.horizon = horizon;
        }
    };
}

/// The [`Task`] methods that every planning task implements the same way (inside its
/// `impl Task for …` block): the scratch, actions = controls (MuJoCo clamps them to the
/// ctrlrange), success = the final state's goal, [`reset`] and [`step`].
#[macro_export]
macro_rules! planning_env_methods {
    () => {
        type Scratch = $crate::task::planning::PlanningScratch<Self>;
        fn action_dim(&self) -> usize {
            $crate::task::Task::model(self).nu()
        }
        fn success_goal_steps(&self) -> usize {
            1
        }
        fn action_to_ctrl(&self, action: &[f64], ctrl: &mut [f64]) {
            ctrl.copy_from_slice(action);
        }
        fn reset(
            &mut self,
            condition: usize,
            rng: &mut dyn rand::RngCore,
            data: &mut $crate::sim::Data,
        ) -> Result<(), $crate::task::TaskError> {
            $crate::task::planning::reset(self, condition, rng, data)
        }
        fn step(
            &self,
            scratch: &mut Self::Scratch,
            data: &mut $crate::sim::Data,
            ctrl: &[f64],
            last: bool,
        ) -> Result<$crate::task::StepEval, $crate::task::TaskError> {
            $crate::task::planning::step(self, scratch, data, ctrl, last)
        }
    };
}

/// Observation of the planning tasks that do not define their own: `qpos` then `qvel`.
pub fn observe_state(data: &Data, obs: &mut [f64]) {
    let nq = data.qpos().len();
    obs[..nq].copy_from_slice(data.qpos());
    obs[nq..nq + data.qvel().len()].copy_from_slice(data.qvel());
}

/// The [`Task`] methods of a planning task whose reset parameters are a planar target (the
/// swimmer's and the octopus arm's; inside its `impl Task for …` block, over the fields
/// `horizon`, `target: [f64; 2]`, `target_site` and `model`): `horizon`; `params` = the target
/// (x, y, m); `set_params` moves the target and the model's target site with it (by the same
/// shift of its position in its body's frame: exact for a site of the world body, as in the
/// shipped models).
#[macro_export]
macro_rules! planar_target_env_methods {
    () => {
        fn horizon(&self) -> usize {
            self.horizon
        }
        fn params(&self) -> Vec<f64> {
            self.target.to_vec()
        }
        fn set_params(&mut self, params: &[f64]) -> Result<(), $crate::task::TaskError> {
            let old = self.target;
            $crate::task::planning::set_target(&mut self.target, params)?;
            let mut pos = self.model.site_pos(self.target_site)?;
            pos[0] += self.target[0] - old[0];
            pos[1] += self.target[1] - old[1];
            self.model.set_site_pos(self.target_site, pos)?;
            Ok(())
        }
    };
}

/// Sets a planar target (x, y, m) from reset parameters (the swimmer's and the octopus arm's).
/// Errors: [`crate::sim::SimError::Dimension`] for other than 2 values,
/// [`crate::sim::SimError::NonFinite`].
pub fn set_target(target: &mut [f64; 2], params: &[f64]) -> Result<(), TaskError> {
    let t: [f64; 2] = params
        .try_into()
        .map_err(|_| crate::sim::SimError::Dimension {
            what: "reset parameters (the target's x and y)",
            expected: 2,
            got: params.len(),
        })?;
    if let Some(i) = t.iter().position(|v| !v.is_finite()) {
        return Err(crate::sim::SimError::NonFinite {
            what: "target",
            index: i,
            value: t[i],
        }
        .into());
    }
    *target = t;
    Ok(())
}

/// Parameters of a task without reset parameters: checks that `params` is empty.
/// Errors: [`crate::sim::SimError::Dimension`].
pub fn no_params<T: Task>(_task: &T, params: &[f64]) -> Result<(), TaskError> {
    if params.is_empty() {
        Ok(())
    } else {
        Err(crate::sim::SimError::Dimension {
            what: "reset parameters",
            expected: 0,
            got: params.len(),
        }
        .into())
    }
}

impl crate::settings::Validate for ResetNoise {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        crate::settings::non_negative("qpos_std", self.qpos_std)?;
        crate::settings::non_negative("qvel_std", self.qvel_std)
    }
}

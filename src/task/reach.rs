//! Movement-primitive tasks on a simulated arm: a joint-space DMP (one dof per actuated joint)
//! is tracked by the arm — directly by position actuators (`models/reach.xml`: the 2-link
//! arm) or by a PD law on torque motors (the 7-joint arm of `models/peg3d.xml`) — and the
//! reward of Peters & Schaal's benchmarks ([`Objective`]: minimum motor command, via point) is
//! computed on the simulated joint trajectory (positions, velocities, and accelerations from
//! the velocity change per control step).
//!
//! The same task is an environment ([`Task`]), so that any policy runs on it and the DMP is one
//! policy among others ([`crate::learn::dmp_policy::DmpPolicy`]):
//! - **observation** (3·dofs + 1): joint positions (rad), joint velocities (rad/s), the DMP's
//!   goal (rad), and the phase of the episode `t / steps` in [0, 1];
//! - **action** (dofs): the controls — joint targets (rad) for position actuators, torques
//!   (N·m) for [`Tracking::Pd`] (the tracking law is then the policy's) — clamped to the
//!   control range;
//! - **reward** per step: the [`Objective`] on the simulated joints (summed over joints) minus
//!   `effort_weight · Σ u²` (the episodic learners' reward too: their rollouts are episodes of
//!   this environment, [`crate::learn::dmp_policy::rollout`]);
//! - **goal**: judged on the final step — every joint within [`GOAL_TOLERANCE`] rad of the
//!   goal and slower than [`GOAL_SPEED`] rad/s;
//! - **reset**: the joints at the DMP's start, at rest (one condition, no noise, no reset
//!   parameters).

use crate::dmp::discrete::DiscreteDmp;
use crate::dmp::episodic::Objective;
use crate::sim::{Data, Model, SimResult};
use crate::task::{Task, TaskError, environment::StepEval, planning};

/// Distance (rad) of every joint from its goal for the final state to count as reached.
pub const GOAL_TOLERANCE: f64 = 0.05;
/// Speed (rad/s) every joint must be under at the end for the goal to count.
pub const GOAL_SPEED: f64 = 0.5;

/// How the arm follows the DMP's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tracking {
    /// The controls are the joint targets (position actuators).
    PositionActuators,
    /// Torque motors: `u = kp (y − q) + kd (ẏ − q̇)`, clamped to the control range.
    Pd {
        /// Stiffness (N·m/rad).
        kp: f64,
        /// Damping (N·m·s/rad).
        kd: f64,
    },
}

/// A DMP-tracking task on an arm: every actuator drives one joint; the DMP runs from the
/// joints' start to `goal` over `tau` seconds in `steps` control steps of `substeps` physics
/// steps.
#[derive(Debug, Clone)]
pub struct DmpArmTask {
    model: Model,
    /// The primitive (dofs = actuators).
    pub dmp: DiscreteDmp,
    joints_qpos: Vec<usize>,
    joints_dof: Vec<usize>,
    /// Tracking law.
    pub tracking: Tracking,
    /// Control steps per rollout.
    pub steps: usize,
    /// Physics steps per control step.
    pub substeps: usize,
    /// The objective (on every joint, summed).
    pub objective: Objective,
    /// Weight of an effort term `−w Σ u²` per step (0: none).
    pub effort_weight: f64,
    /// The control ranges, read once (the step clamps with them).
    ranges: Vec<Option<(f64, f64)>>,
}

/// The arm's joint positions in its reset state (`qpos0`), one per actuator.
///
/// Errors: [`crate::sim::SimError::ModelMismatch`] for an actuator that drives no joint.
pub fn start_positions(model: &Model) -> SimResult<Vec<f64>> {
    let data = Data::new(model)?;
    (0..model.nu())
        .map(|a| {
            let j = model.actuator_joint(a)?.ok_or_else(|| {
                crate::sim::SimError::ModelMismatch(format!("actuator {a} drives no joint"))
            })?;
            Ok(data.qpos()[model.joint_qpos_address(j)?])
        })
        .collect()
}

impl DmpArmTask {
    /// The reach binary's default task on `model` (`models/reach.xml`: position actuators):
    /// a DMP of 10 kernels per joint from the start positions to 1 rad further on every
    /// joint over 1 s, 5 physics steps per control step, the minimum-motor-command objective.
    ///
    /// Errors: as [`DmpArmTask::new`] and [`start_positions`]; a DMP that cannot be built.
    pub fn standard(model: Model) -> Result<DmpArmTask, TaskError> {
        let start = start_positions(&model)?;
        let goal: Vec<f64> = start.iter().map(|s| s + 1.0).collect();
        let settings = crate::dmp::discrete::DmpSettings {
            kernels: 10,
            ..Default::default()
        };
        let dmp = DiscreteDmp::new(settings, &start, &goal, 1.0)?;
        let steps = (1.0 / model.timestep() / 5.0).round() as usize;
        Ok(DmpArmTask::new(
            model,
            dmp,
            Tracking::PositionActuators,
            steps,
            Objective::MinimumMotorCommand,
        )?)
    }
    /// The task on `model` with the DMP `dmp` (its dofs must equal the actuators, each on a
    /// hinge or slide joint), `steps` control steps of `dt = tau / steps` (a multiple of the
    /// model's timestep).
    ///
    /// Errors: [`crate::sim::SimError::ModelMismatch`] for actuators that do not drive one
    /// scalar joint each, a DMP of the wrong dofs, or a control period that is not a whole
    /// number of physics steps.
    pub fn new(
        model: Model,
        dmp: DiscreteDmp,
        tracking: Tracking,
        steps: usize,
        objective: Objective,
    ) -> SimResult<Self> {
        let nu = model.nu();
        let mismatch = |m: String| crate::sim::SimError::ModelMismatch(m);
        if dmp.dofs() != nu || nu == 0 {
            return Err(mismatch(format!(
                "a DMP of {} dofs for {} actuators of {}",
                dmp.dofs(),
                nu,
                model.source()
            )));
        }
        let (mut joints_qpos, mut joints_dof) = (Vec::new(), Vec::new());
        for a in 0..nu {
            let j = model.actuator_joint(a)?.ok_or_else(|| {
                mismatch(format!(
                    "actuator {a} of {} drives no joint",
                    model.source()
                ))
            })?;
            joints_qpos.push(model.joint_qpos_address(j)?);
            joints_dof.push(model.joint_dof_address(j)?);
        }
        let dt = dmp.tau() / steps.max(1) as f64;
        let ratio = dt / model.timestep();
        if (ratio - ratio.round()).abs() > 1e-6 || ratio.round() < 1.0 {
            return Err(mismatch(format!(
                "control period {dt} s is not a whole number of timesteps ({} s)",
                model.timestep()
            )));
        }
        Ok(DmpArmTask {
            ranges: model.ctrl_ranges(),
            substeps: ratio.round() as usize,
            model,
            dmp,
            joints_qpos,
            joints_dof,
            tracking,
            steps,
            objective,
            effort_weight: 0.0,
        })
    }

    /// The control period `tau / steps` (s).
    pub fn control_period(&self) -> f64 {
        self.dmp.tau() / self.steps.max(1) as f64
    }
}

/// Between the steps of one episode: the step index (the phase) and the joint velocities
/// before the step (for the accelerations of the reward).
#[derive(Debug, Clone, Default)]
pub struct ReachScratch {
    step: usize,
    qd: Vec<f64>,
}

impl Task for DmpArmTask {
    type Scratch = ReachScratch;

    fn name(&self) -> &'static str {
        "reach"
    }
    fn model(&self) -> &Model {
        &self.model
    }
    fn obs_dim(&self) -> usize {
        3 * self.dmp.dofs() + 1
    }
    fn action_dim(&self) -> usize {
        self.dmp.dofs()
    }
    fn frame_skip(&self) -> usize {
        self.substeps
    }
    fn horizon(&self) -> usize {
        self.steps
    }
    fn success_goal_steps(&self) -> usize {
        1
    }
    fn action_to_ctrl(&self, action: &[f64], ctrl: &mut [f64]) {
        for (d, (c, a)) in ctrl.iter_mut().zip(action).enumerate() {
            *c = match self.ranges.get(d) {
                Some(Some((lo, hi))) => a.clamp(*lo, *hi),
                _ => *a,
            };
        }
    }
    fn reset(
        &mut self,
        condition: usize,
        _rng: &mut dyn rand::RngCore,
        data: &mut Data,
    ) -> Result<(), TaskError> {
        crate::task::environment::check_condition(self, condition)?;
        data.reset(&self.model)?;
        for (d, &adr) in self.joints_qpos.iter().enumerate() {
            data.qpos_mut()[adr] = self.dmp.start()[d];
        }
        data.forward(&self.model)?;
        Ok(())
    }
    fn observe(&self, data: &Data, obs: &mut [f64]) {
        let dofs = self.dmp.dofs();
        for d in 0..dofs {
            obs[d] = data.qpos()[self.joints_qpos[d]];
            obs[dofs + d] = data.qvel()[self.joints_dof[d]];
            obs[2 * dofs + d] = self.dmp.goal()[d];
        }
        // The phase after the step just taken (the environment observes after each step).
        let dt = self.control_period();
        obs[3 * dofs] = (data.time() / (dt * self.steps.max(1) as f64)).clamp(0.0, 1.0);
    }
    fn step(
        &self,
        scratch: &mut ReachScratch,
        data: &mut Data,
        ctrl: &[f64],
        last: bool,
    ) -> Result<StepEval, TaskError> {
        let dofs = self.dmp.dofs();
        if scratch.qd.len() != dofs {
            scratch.qd = self.joints_dof.iter().map(|&a| data.qvel()[a]).collect();
        }
        data.control_step(&self.model, ctrl, self.substeps)?;
        let dt = self.control_period();
        let goal = self.dmp.goal();
        let mut reward = 0.0;
        let mut reached = true;
        for (d, &g) in goal.iter().enumerate() {
            let q1 = data.qpos()[self.joints_qpos[d]];
            let qd1 = data.qvel()[self.joints_dof[d]];
            let qdd = (qd1 - scratch.qd[d]) / dt;
            reward += self
                .objective
                .reward(scratch.step, self.steps, q1, qd1, qdd, g);
            reached &= (q1 - g).abs() < GOAL_TOLERANCE && qd1.abs() < GOAL_SPEED;
            scratch.qd[d] = qd1;
        }
        reward -= self.effort_weight * ctrl.iter().map(|u| u * u).sum::<f64>();
        scratch.step += 1;
        Ok(StepEval {
            reward,
            goal: last && reached,
            terminated: false,
        })
    }
    fn params(&self) -> Vec<f64> {
        Vec::new()
    }
    fn set_params(&mut self, params: &[f64]) -> Result<(), TaskError> {
        planning::no_params(self, params)
    }
}

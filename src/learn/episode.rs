//! Episodes on planning tasks for learners: a set of task conditions (one task instance per
//! condition, e.g. per hole offset), a reset distribution around each condition's start state,
//! and an episode runner that records observations, expert labels and rewards.
//!
//! The reward of a step is minus the task's running cost at the state after the step (the last
//! step also pays the terminal cost), so an episode's return is minus the cost iLQG minimizes.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::LearnError;
use super::policy::PolicyInput;
use crate::control::cost::{Residual, Terms};
use crate::io::dataset::EpisodeRecord;
use crate::sim::{Data, State};
use crate::task::PlanningTask;

/// Gaussian noise added to a condition's start state at reset.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ResetNoise {
    /// Standard deviation on every `qpos` entry (rad or m). Default 0.05.
    pub qpos_std: f64,
    /// Standard deviation on every `qvel` entry (rad/s or m/s). Default 0.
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

/// The conditions of a task and its reset distribution.
pub struct TaskSet<T: PlanningTask> {
    /// One task per condition.
    pub tasks: Vec<T>,
    /// The reset noise.
    pub reset: ResetNoise,
}

impl<T: PlanningTask> TaskSet<T> {
    /// Number of conditions.
    pub fn conditions(&self) -> usize {
        self.tasks.len()
    }
    /// Observation dimension (of the first condition; all must agree).
    pub fn obs_dim(&self) -> usize {
        self.tasks[0].obs_dim()
    }
    /// Control dimension.
    pub fn act_dim(&self) -> usize {
        self.tasks[0].model().nu()
    }
    /// Length of a flat initial state ([`State::to_flat`]).
    pub fn state_dim(&self) -> usize {
        State::flat_len(&self.tasks[0].model().sizes())
    }

    /// Episode `index` of a run seeded `seed`: condition `index mod conditions` and the start
    /// state of that condition with noise drawn from a generator seeded by `(seed, index)`.
    ///
    /// Errors: [`LearnError::Invalid`] for a task set without conditions.
    pub fn episode_start(&self, seed: u64, index: usize) -> Result<(usize, State), LearnError> {
        if self.tasks.is_empty() {
            return Err(LearnError::Invalid(
                "a task set needs at least one condition".into(),
            ));
        }
        let condition = index % self.tasks.len();
        let mut state = self.tasks[condition].initial_state();
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let noise = |std: f64| Normal::new(0.0, std.max(0.0)).expect("finite std");
        let (qp, qv) = (noise(self.reset.qpos_std), noise(self.reset.qvel_std));
        for q in &mut state.qpos {
            *q += qp.sample(&mut rng);
        }
        for v in &mut state.qvel {
            *v += qv.sample(&mut rng);
        }
        Ok((condition, state))
    }
}

/// What [`run_episode`] returns.
#[derive(Debug, Clone)]
pub struct EpisodeOutcome {
    /// Observations, labels (as `actions`), rewards, initial state, success.
    pub record: EpisodeRecord,
    /// The controls actually executed (steps × nu).
    pub executed: Vec<f64>,
    /// The state after the last step.
    pub final_state: State,
    /// Sum of the rewards.
    pub ret: f64,
}

/// Runs one episode of `task` (condition `condition`) from `init` for the task's horizon.
/// At every control step `decide(input, executed, label)` writes the control to execute and the
/// label to record (e.g. the learner's action and the expert's).
///
/// Errors: [`LearnError::Sim`] from the simulator (an unstable or NaN control ends the episode
/// with an error), or whatever `decide` returns.
pub fn run_episode<T: PlanningTask>(
    task: &T,
    condition: usize,
    init: &State,
    mut decide: impl FnMut(&PolicyInput<'_>, &mut [f64], &mut [f64]) -> Result<(), LearnError>,
) -> Result<EpisodeOutcome, LearnError> {
    let model = task.model();
    let (nu, od) = (model.nu(), task.obs_dim());
    let horizon = task.horizon();
    let substeps = task.substeps();
    let (running, running_residual) = task.running();
    let (terminal, terminal_residual) = task.terminal();
    let invalid =
        |e: crate::control::cost::CostError| LearnError::Invalid(format!("task cost: {e}"));
    let running = Terms::new(running, running_residual.dim()).map_err(invalid)?;
    let terminal = Terms::new(terminal, terminal_residual.dim()).map_err(invalid)?;
    let mut residual = vec![0.0; running_residual.dim()];
    let mut terminal_r = vec![0.0; terminal_residual.dim()];
    let mut data = Data::new(model)?;
    data.restore_state_and_forward(model, init)?;
    let mut record = EpisodeRecord {
        observations: Vec::with_capacity(horizon * od),
        actions: Vec::with_capacity(horizon * nu),
        rewards: Vec::with_capacity(horizon),
        terminated: false,
        initial_state: init.to_flat(),
        condition,
        success: false,
    };
    let mut executed_all = Vec::with_capacity(horizon * nu);
    let mut obs = vec![0.0; od];
    let mut state = init.clone();
    let (mut executed, mut label) = (vec![0.0; nu], vec![0.0; nu]);
    for step in 0..horizon {
        task.observe(&data, &mut obs);
        data.save_state(&mut state);
        decide(
            &PolicyInput {
                step,
                obs: &obs,
                state: &state,
            },
            &mut executed,
            &mut label,
        )?;
        record.observations.extend_from_slice(&obs);
        record.actions.extend_from_slice(&label);
        executed_all.extend_from_slice(&executed);
        let r = &mut residual;
        data.control_step_observed(model, &executed, substeps, |m, d| {
            running_residual.eval(m, d, r)
        })?;
        data.forward(model)?;
        record.rewards.push(-running.value(&residual));
    }
    terminal_residual.eval(model, &data, &mut terminal_r);
    if let Some(last) = record.rewards.last_mut() {
        *last -= terminal.value(&terminal_r);
    }
    let final_state = data.state();
    record.success = task.success(&final_state);
    let ret = record.rewards.iter().sum();
    Ok(EpisodeOutcome {
        record,
        executed: executed_all,
        final_state,
        ret,
    })
}

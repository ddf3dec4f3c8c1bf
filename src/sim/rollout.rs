//! Parallel rollouts: many initial states under a control law.

use rayon::prelude::*;

use super::data::Data;
use super::error::{SimError, SimResult};
use super::model::Model;
use super::state::State;

/// A feedback law evaluated at every control step of a rollout.
///
/// It must be a pure function of its arguments (shared by all workers, `Sync`), so that a
/// rollout's result does not depend on which thread runs it. Randomness, if any, should be
/// derived from `(rollout, step)` (see [`crate::seeds::uniform`]).
pub trait ControlLaw: Sync {
    /// Writes the control (nu) for control step `step` of rollout `rollout`, given the state in
    /// `data` (qpos, qvel, act and time are current; derived quantities such as xpos are those
    /// of the last substep's forward pass, one substep stale, as Gymnasium reads them; at step 0
    /// they are those of the initial state).
    fn ctrl(&self, rollout: usize, step: usize, model: &Model, data: &Data, ctrl: &mut [f64]);
}

impl<F> ControlLaw for F
where
    F: Fn(usize, usize, &Model, &Data, &mut [f64]) + Sync,
{
    fn ctrl(&self, rollout: usize, step: usize, model: &Model, data: &Data, ctrl: &mut [f64]) {
        self(rollout, step, model, data, ctrl)
    }
}

/// Length and resolution of a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutSettings {
    /// Control steps per rollout.
    pub steps: usize,
    /// Physics timesteps per control step (the frame skip). Default 1.
    pub substeps: usize,
    /// Record qpos / qvel / act / ctrl at every control step (`false`: only the final state and
    /// the counts, for throughput runs). Default `true`.
    pub record: bool,
}

impl Default for RolloutSettings {
    fn default() -> Self {
        RolloutSettings {
            steps: 100,
            substeps: 1,
            record: true,
        }
    }
}

impl RolloutSettings {
    fn validate(&self) -> SimResult<()> {
        if self.substeps == 0 || self.substeps > i32::MAX as usize {
            return Err(SimError::InvalidArgument(format!(
                "substeps must be at least 1, got {}",
                self.substeps
            )));
        }
        Ok(())
    }
}

/// The result of one rollout. With `record`, `qpos` holds `(steps_done + 1) × nq` values (the
/// initial configuration first), likewise `qvel`, `act` and `time`, and `ctrl` holds
/// `steps_done × nu`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rollout {
    /// Control steps completed (less than requested if `error` is set).
    pub steps_done: usize,
    /// Configurations, row per recorded state.
    pub qpos: Vec<f64>,
    /// Velocities, row per recorded state.
    pub qvel: Vec<f64>,
    /// Activations, row per recorded state.
    pub act: Vec<f64>,
    /// Simulation time (s) of each recorded state.
    pub time: Vec<f64>,
    /// Controls applied at each step.
    pub ctrl: Vec<f64>,
    /// The full state at the end.
    pub final_state: State,
    /// Why the rollout stopped early (an unstable simulation, a NaN control, an engine error).
    pub error: Option<SimError>,
}

/// Runs one rollout per initial state, in parallel over rollouts in the current rayon pool, one
/// `Data` per chunk of rollouts. The results (in the order of `initial`) are identical whatever
/// the thread count. A rollout that fails stops and reports its error; the others go on.
///
/// Errors: [`SimError::Dimension`] for an initial state of another model; [`SimError::Engine`]
/// if a Data cannot be made; [`SimError::InvalidArgument`] for 0 substeps.
pub fn rollout<L: ControlLaw + ?Sized>(
    model: &Model,
    initial: &[State],
    law: &L,
    settings: RolloutSettings,
) -> SimResult<Vec<Rollout>> {
    settings.validate()?;
    let sizes = model.sizes();
    for state in initial {
        state.check_sizes(&sizes)?;
    }
    let threads = rayon::current_num_threads().max(1);
    // A few chunks per thread: balance without making a Data per rollout.
    let chunk = initial.len().div_ceil(4 * threads).max(1);
    let chunks: Vec<SimResult<Vec<Rollout>>> = initial
        .par_chunks(chunk)
        .enumerate()
        .map(|(c, states)| {
            let mut data = Data::new(model)?;
            Ok(states
                .iter()
                .enumerate()
                .map(|(i, s)| run_one(model, &mut data, c * chunk + i, s, law, &settings))
                .collect())
        })
        .collect();
    let mut out = Vec::with_capacity(initial.len());
    for c in chunks {
        out.extend(c?);
    }
    Ok(out)
}

/// [`rollout`] on the calling thread only (a reference for tests and single-thread runs).
pub fn rollout_sequential<L: ControlLaw + ?Sized>(
    model: &Model,
    initial: &[State],
    law: &L,
    settings: RolloutSettings,
) -> SimResult<Vec<Rollout>> {
    settings.validate()?;
    let mut data = Data::new(model)?;
    initial
        .iter()
        .enumerate()
        .map(|(i, s)| {
            s.check_sizes(&model.sizes())?;
            Ok(run_one(model, &mut data, i, s, law, &settings))
        })
        .collect()
}

fn run_one<L: ControlLaw + ?Sized>(
    model: &Model,
    data: &mut Data,
    index: usize,
    initial: &State,
    law: &L,
    settings: &RolloutSettings,
) -> Rollout {
    let s = model.sizes();
    let rows = if settings.record {
        settings.steps + 1
    } else {
        0
    };
    let mut r = Rollout {
        steps_done: 0,
        qpos: Vec::with_capacity(rows * s.nq),
        qvel: Vec::with_capacity(rows * s.nv),
        act: Vec::with_capacity(rows * s.na),
        time: Vec::with_capacity(rows),
        ctrl: Vec::with_capacity(rows.saturating_sub(1) * s.nu),
        final_state: State::default(),
        error: None,
    };
    let mut ctrl = vec![0.0; s.nu];
    let mut step = || -> SimResult<()> {
        data.reset(model)?;
        data.restore_state_and_forward(model, initial)?;
        for t in 0..settings.steps {
            if settings.record {
                r.qpos.extend_from_slice(data.qpos());
                r.qvel.extend_from_slice(data.qvel());
                r.act.extend_from_slice(data.act());
                r.time.push(data.time());
            }
            ctrl.copy_from_slice(data.ctrl());
            law.ctrl(index, t, model, data, &mut ctrl);
            data.control_step(model, &ctrl, settings.substeps)?;
            if settings.record {
                r.ctrl.extend_from_slice(&ctrl);
            }
            r.steps_done = t + 1;
        }
        if settings.record {
            r.qpos.extend_from_slice(data.qpos());
            r.qvel.extend_from_slice(data.qvel());
            r.act.extend_from_slice(data.act());
            r.time.push(data.time());
        }
        Ok(())
    };
    r.error = step().err();
    if r.error.is_some() && settings.record {
        // Keep the rows consistent: states recorded = steps_done + 1 is not guaranteed after a
        // failure inside a step, so trim to steps_done rows of controls.
        r.ctrl.truncate(r.steps_done * s.nu);
    }
    data.save_state(&mut r.final_state);
    r
}

/// Makes `count` copies of the state in `data` (for rollouts from one initial state).
pub fn replicate(data: &Data, count: usize) -> Vec<State> {
    vec![data.state(); count]
}

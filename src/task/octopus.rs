//! Reaching with the octopus arm of `models/octopus.xml` (GPS's octopus task, NIPS 2014): a
//! planar muscular arm in water (25 degrees of freedom, a 50-dimensional state) must bring its
//! tip to the target, 0.85 m from where the tip starts and off the arm's axis, by bending
//! and contracting.
//!
//! As an environment: observation (qpos, qvel, tip − target in x and y): 52 numbers; action =
//! the 25 controls (the base motor in [−1, 1], the 24 muscles in [0, 1], clamped by the
//! model); reward = − the planning cost of the step (the last step also pays the terminal
//! cost); goal and success: the tip ends within 0.1 m of the target; reset: the start state
//! (straight along +x, at rest) plus [`ResetNoise`] (default 0.02 on qpos); one condition; reset parameters: the target
//! (x, y, m; MDGPS trains at several, `[mdgps] conditions` in `configs/octopus.toml`).
//! Planning cost: running ½·1‖tip − target‖² + ½·0.01‖u‖², terminal ½·100‖tip − target‖² +
//! ½·0.1‖qvel‖².

use super::{PlanningTask, ResetNoise, Task, planning};
use crate::control::cost::{Residual, Term};
use crate::control::norm::Norm;
use crate::sim::{Data, Model, SimResult, State};

/// Distance (m) from the target within which the tip must end.
pub const SUCCESS_RADIUS: f64 = 0.1;

/// The reaching task on `models/octopus.xml` (or a swapped-in model of the same shape).
#[derive(Debug, Clone)]
pub struct Octopus {
    model: Model,
    tip: usize,
    /// The target (x, y, m): the model's `target` site.
    target: [f64; 2],
    /// The `target` site (moved with the target, so that a video shows it where it is).
    target_site: usize,
    reset_noise: ResetNoise,
    /// Control steps (0.05 s each). Default 60.
    pub horizon: usize,
}

impl Octopus {
    /// The task on `model` (25 joints and actuators, sites `tip` and `target`). Errors: a
    /// model of another shape, a missing site.
    pub fn new(model: Model) -> SimResult<Octopus> {
        super::require_shape(&model, "octopus", 25, 25, 25)?;
        let tip = model.site_id("tip")?;
        let target_site = model.site_id("target")?;
        let mut data = Data::new(&model)?;
        data.forward(&model)?;
        let t = data.site_pos(target_site)?;
        Ok(Octopus {
            model,
            tip,
            target: [t[0], t[1]],
            target_site,
            reset_noise: ResetNoise::for_task("octopus"),
            horizon: 60,
        })
    }

    /// Tip − target (m) of a state.
    fn offset(&self, x: &State) -> [f64; 2] {
        let Ok(mut data) = Data::new(&self.model) else {
            return [f64::NAN; 2];
        };
        if data.restore_state_and_forward(&self.model, x).is_err() {
            return [f64::NAN; 2];
        }
        let p = data.site_pos(self.tip).unwrap_or([f64::NAN; 3]);
        [p[0] - self.target[0], p[1] - self.target[1]]
    }
}

/// Residual (tip − target in x and y, then the 25 controls when running, or the 25
/// velocities at the end).
#[derive(Debug, Clone, Copy)]
pub struct OctopusResidual {
    tip: usize,
    target: [f64; 2],
    terminal: bool,
}

impl Residual for OctopusResidual {
    fn dim(&self) -> usize {
        27
    }
    fn needs_sensors(&self) -> bool {
        false
    }
    /// Reads the state, the site poses and the controls only.
    fn kinematic(&self) -> bool {
        true
    }
    fn eval(&self, _: &Model, d: &Data, r: &mut [f64]) {
        let p = d.site_pos(self.tip).unwrap_or([f64::NAN; 3]);
        r[0] = p[0] - self.target[0];
        r[1] = p[1] - self.target[1];
        if self.terminal {
            r[2..27].copy_from_slice(d.qvel());
        } else {
            r[2..27].copy_from_slice(d.ctrl());
        }
    }
}

impl Task for Octopus {
    crate::planning_env_methods!();

    fn name(&self) -> &'static str {
        "octopus"
    }
    fn model(&self) -> &Model {
        &self.model
    }
    fn obs_dim(&self) -> usize {
        52
    }
    fn observe(&self, data: &Data, obs: &mut [f64]) {
        planning::observe_state(data, obs);
        let p = data.site_pos(self.tip).unwrap_or([f64::NAN; 3]);
        obs[50] = p[0] - self.target[0];
        obs[51] = p[1] - self.target[1];
    }
    crate::planar_target_env_methods!();
    fn frame_skip(&self) -> usize {
        5
    }
}

impl PlanningTask for Octopus {
    type Running = OctopusResidual;
    type Terminal = OctopusResidual;
    crate::planning_task_field_methods!();

    fn initial_state(&self) -> State {
        Data::new(&self.model).expect("Data").state()
    }
    fn running(&self) -> (Vec<Term>, OctopusResidual) {
        (
            vec![
                Term::new("tip", 2, Norm::Quadratic, 1.0),
                Term::new("effort", 25, Norm::Quadratic, 0.01),
            ],
            OctopusResidual {
                tip: self.tip,
                target: self.target,
                terminal: false,
            },
        )
    }
    fn terminal(&self) -> (Vec<Term>, OctopusResidual) {
        (
            vec![
                Term::new("tip", 2, Norm::Quadratic, 100.0),
                Term::new("velocity", 25, Norm::Quadratic, 0.1),
            ],
            OctopusResidual {
                tip: self.tip,
                target: self.target,
                terminal: true,
            },
        )
    }
    fn success(&self, x: &State) -> bool {
        self.target_distance(x).is_some_and(|d| d < SUCCESS_RADIUS)
    }
    fn measures(&self, x: &State) -> Vec<(&'static str, f64)> {
        let [dx, dy] = self.offset(x);
        vec![("tip_to_target", dx.hypot(dy))]
    }
    fn target_distance(&self, x: &State) -> Option<f64> {
        let [dx, dy] = self.offset(x);
        let d = dx.hypot(dy);
        d.is_finite().then_some(d)
    }
}

//! Swimming: the three-link swimmer of `models/swimmer.xml` (GPS's swimming task, NIPS 2014)
//! must bring its nose to the target ahead of it, 0.5 m from where the nose starts, through
//! a viscous medium (undulation is what moves it: drag across a link exceeds drag along it).
//!
//! As an environment: observation (x, y, heading, j1, j2, their velocities, nose − target in
//! x and y): 12 numbers; action = the two body torques (N·m, clamped to ±1 by the model);
//! reward = − the planning cost of the step (the last step also pays the terminal cost); goal
//! and success: the nose ends within 0.1 m of the target; reset: the start state (at rest,
//! straight, at the origin) plus [`ResetNoise`] (default 0.05 on qpos); one condition; reset parameters: the target
//! (x, y, m; MDGPS trains at several, `[mdgps] conditions` in `configs/swimmer.toml`).
//! Planning cost: running ½·0.1‖nose − target‖² + ½·0.01‖u‖², terminal ½·100‖nose − target‖²;
//! the initial controls are a travelling wave (forward thrust is second order in the wave's
//! amplitude, so the cost's gradient at zero controls does not point forward).

use super::{PlanningTask, ResetNoise, Task, planning};
use crate::control::cost::{Residual, Term};
use crate::control::norm::Norm;
use crate::sim::{Data, Model, SimResult, State};

/// Distance (m) from the target within which the nose must end.
pub const SUCCESS_RADIUS: f64 = 0.1;

/// The swimming task on `models/swimmer.xml` (or a swapped-in model of the same shape).
#[derive(Debug, Clone)]
pub struct Swimmer {
    model: Model,
    nose: usize,
    /// The target (x, y, m): the model's `target` site.
    target: [f64; 2],
    /// The `target` site (moved with the target, so that a video shows it where it is).
    target_site: usize,
    reset_noise: ResetNoise,
    /// Control steps (0.05 s each). Default 100.
    pub horizon: usize,
}

impl Swimmer {
    /// The task on `model` (5 joints, 2 motors, sites `nose` and `target`). Errors: a model
    /// of another shape, a missing site.
    pub fn new(model: Model) -> SimResult<Swimmer> {
        super::require_shape(&model, "swimmer", 5, 5, 2)?;
        let nose = model.site_id("nose")?;
        let target_site = model.site_id("target")?;
        let mut data = Data::new(&model)?;
        data.forward(&model)?;
        let t = data.site_pos(target_site)?;
        Ok(Swimmer {
            model,
            nose,
            target: [t[0], t[1]],
            target_site,
            reset_noise: ResetNoise::for_task("swimmer"),
            horizon: 100,
        })
    }

    /// The target (x, y, m).
    pub fn target(&self) -> [f64; 2] {
        self.target
    }

    /// Nose − target (m) of a state.
    fn offset(&self, x: &State) -> [f64; 2] {
        let Ok(mut data) = Data::new(&self.model) else {
            return [f64::NAN; 2];
        };
        if data.restore_state_and_forward(&self.model, x).is_err() {
            return [f64::NAN; 2];
        }
        let p = data.site_pos(self.nose).unwrap_or([f64::NAN; 3]);
        [p[0] - self.target[0], p[1] - self.target[1]]
    }
}

/// Residual (nose − target in x and y, then u when `with_ctrl`).
#[derive(Debug, Clone, Copy)]
pub struct SwimmerResidual {
    nose: usize,
    target: [f64; 2],
    with_ctrl: bool,
}

impl Residual for SwimmerResidual {
    fn dim(&self) -> usize {
        if self.with_ctrl { 4 } else { 2 }
    }
    fn needs_sensors(&self) -> bool {
        false
    }
    /// Reads the site poses and the controls only.
    fn kinematic(&self) -> bool {
        true
    }
    fn eval(&self, _: &Model, d: &Data, r: &mut [f64]) {
        let p = d.site_pos(self.nose).unwrap_or([f64::NAN; 3]);
        r[0] = p[0] - self.target[0];
        r[1] = p[1] - self.target[1];
        if self.with_ctrl {
            r[2..4].copy_from_slice(d.ctrl());
        }
    }
}

impl Task for Swimmer {
    crate::planning_env_methods!();

    fn name(&self) -> &'static str {
        "swimmer"
    }
    fn model(&self) -> &Model {
        &self.model
    }
    fn obs_dim(&self) -> usize {
        12
    }
    fn observe(&self, data: &Data, obs: &mut [f64]) {
        planning::observe_state(data, obs);
        let p = data.site_pos(self.nose).unwrap_or([f64::NAN; 3]);
        obs[10] = p[0] - self.target[0];
        obs[11] = p[1] - self.target[1];
    }
    crate::planar_target_env_methods!();
    fn frame_skip(&self) -> usize {
        5
    }
}

impl PlanningTask for Swimmer {
    type Running = SwimmerResidual;
    type Terminal = SwimmerResidual;
    crate::planning_task_field_methods!();

    fn initial_state(&self) -> State {
        Data::new(&self.model).expect("Data").state()
    }
    /// A travelling wave of amplitude 0.5 N·m at 1 Hz, the tail 1.2 rad behind the middle.
    fn initial_ctrls(&self) -> Vec<f64> {
        let dt = self.model.timestep() * self.frame_skip() as f64;
        (0..self.horizon)
            .flat_map(|t| {
                let phase = std::f64::consts::TAU * t as f64 * dt;
                [0.5 * phase.sin(), 0.5 * (phase - 1.2).sin()]
            })
            .collect()
    }
    fn running(&self) -> (Vec<Term>, SwimmerResidual) {
        (
            vec![
                Term::new("nose", 2, Norm::Quadratic, 0.1),
                Term::new("effort", 2, Norm::Quadratic, 0.01),
            ],
            SwimmerResidual {
                nose: self.nose,
                target: self.target,
                with_ctrl: true,
            },
        )
    }
    fn terminal(&self) -> (Vec<Term>, SwimmerResidual) {
        (
            vec![Term::new("nose", 2, Norm::Quadratic, 100.0)],
            SwimmerResidual {
                nose: self.nose,
                target: self.target,
                with_ctrl: false,
            },
        )
    }
    fn success(&self, x: &State) -> bool {
        self.target_distance(x).is_some_and(|d| d < SUCCESS_RADIUS)
    }
    fn measures(&self, x: &State) -> Vec<(&'static str, f64)> {
        let [dx, dy] = self.offset(x);
        vec![
            ("nose_to_target", dx.hypot(dy)),
            ("x", x.qpos[0]),
            ("y", x.qpos[1]),
        ]
    }
    fn target_distance(&self, x: &State) -> Option<f64> {
        let [dx, dy] = self.offset(x);
        let d = dx.hypot(dy);
        d.is_finite().then_some(d)
    }
}

//! Pendulum swing-up: θ = 0 hangs down, θ = π is upright; the torque limit (2 N·m) is below
//! m·g·l (4.9 N·m), so the plan must pump energy.

//!
//! As an environment: observation (θ, θ̇); action = the torque (N·m, clamped to ±2 by the
//! model); reward = − the planning cost of the step (the last step also pays the terminal
//! cost); goal and success: the final state is upright (|θ − π| < 0.05, |θ̇| < 0.1); reset:
//! hanging still plus [`ResetNoise`] (default 0.05 rad on θ); one condition.

use super::{PlanningTask, ResetNoise, Task, planning, wrap_angle};
use crate::control::cost::{Residual, Term};
use crate::control::norm::Norm;
use crate::sim::{Data, Model, SimResult, State};

/// The swing-up task on `models/pendulum.xml` (or a swapped-in model of the same shape).
#[derive(Debug, Clone)]
pub struct Pendulum {
    model: Model,
    /// Control steps (0.01 s each). Default 400.
    pub horizon: usize,
    reset_noise: ResetNoise,
}

impl Pendulum {
    /// The task on `model` (one hinge, one actuator). Errors: [`crate::sim::SimError`] if the
    /// model does not have nq = nv = nu = 1.
    pub fn new(model: Model) -> SimResult<Pendulum> {
        super::require_shape(&model, "pendulum", 1, 1, 1)?;
        Ok(Pendulum {
            model,
            horizon: 400,
            reset_noise: ResetNoise::for_task("pendulum"),
        })
    }
}

/// Running residual (1 + cos θ, sin θ, θ̇, u); terminal without u.
#[derive(Debug, Clone, Copy)]
pub struct UprightResidual {
    with_ctrl: bool,
}

impl Residual for UprightResidual {
    fn dim(&self) -> usize {
        if self.with_ctrl { 4 } else { 3 }
    }
    fn needs_sensors(&self) -> bool {
        false
    }

    /// Reads the state, controls and site/body poses only.
    fn kinematic(&self) -> bool {
        true
    }
    fn eval(&self, _: &Model, d: &Data, r: &mut [f64]) {
        let th = d.qpos()[0];
        r[0] = 1.0 + th.cos();
        r[1] = th.sin();
        r[2] = d.qvel()[0];
        if self.with_ctrl {
            r[3] = d.ctrl()[0];
        }
    }
}

impl Task for Pendulum {
    crate::planning_env_methods!();

    fn name(&self) -> &'static str {
        "pendulum"
    }
    fn model(&self) -> &Model {
        &self.model
    }
    fn obs_dim(&self) -> usize {
        2
    }
    fn observe(&self, data: &Data, obs: &mut [f64]) {
        planning::observe_state(data, obs);
    }
    crate::unparameterized_env_methods!();
    fn frame_skip(&self) -> usize {
        1
    }
}

impl PlanningTask for Pendulum {
    type Running = UprightResidual;
    type Terminal = UprightResidual;
    crate::planning_task_field_methods!();

    fn initial_state(&self) -> State {
        Data::new(&self.model).expect("Data").state()
    }
    fn initial_ctrls(&self) -> Vec<f64> {
        // Hanging still is a stationary point of the cost: start from a small push.
        vec![0.3; self.horizon]
    }
    fn running(&self) -> (Vec<Term>, UprightResidual) {
        (
            vec![
                Term::new("upright", 2, Norm::Quadratic, 0.5),
                Term::new("velocity", 1, Norm::Quadratic, 0.001),
                Term::new("effort", 1, Norm::Quadratic, 0.01),
            ],
            UprightResidual { with_ctrl: true },
        )
    }
    fn terminal(&self) -> (Vec<Term>, UprightResidual) {
        (
            vec![
                Term::new("upright", 2, Norm::Quadratic, 200.0),
                Term::new("velocity", 1, Norm::Quadratic, 20.0),
            ],
            UprightResidual { with_ctrl: false },
        )
    }
    fn success(&self, x: &State) -> bool {
        wrap_angle(x.qpos[0] - std::f64::consts::PI).abs() < 0.05 && x.qvel[0].abs() < 0.1
    }
    fn measures(&self, x: &State) -> Vec<(&'static str, f64)> {
        vec![
            (
                "angle_from_upright",
                wrap_angle(x.qpos[0] - std::f64::consts::PI).abs(),
            ),
            ("angular_velocity", x.qvel[0]),
        ]
    }
}

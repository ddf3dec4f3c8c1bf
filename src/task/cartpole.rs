//! Cart-pole swing-up: θ = 0 hangs down, θ = π is upright; the cart must end near x = 0.

//!
//! As an environment: observation (x, θ, ẋ, θ̇); action = the cart force (clamped by the
//! model); reward = − the planning cost of the step (the last step also pays the terminal
//! cost); goal and success: the final state as [`PlanningTask::success`] says; reset: the
//! start state plus [`ResetNoise`] (default 0.05 on x and θ); one condition.

use super::{PlanningTask, ResetNoise, Task, planning, wrap_angle};
use crate::control::cost::{Residual, Term};
use crate::control::norm::Norm;
use crate::sim::{Data, Model, SimResult, State};

/// The swing-up task on `models/cartpole.xml` (or a swapped-in model of the same shape).
#[derive(Debug, Clone)]
pub struct Cartpole {
    model: Model,
    reset_noise: ResetNoise,
    /// Control steps (0.01 s each). Default 300.
    pub horizon: usize,
    /// Start upright (θ = π − 0.1) instead of hanging, for balancing. Default false.
    pub start_upright: bool,
}

impl Cartpole {
    /// The task on `model` (slider + hinge, one actuator). Errors: a model of another shape.
    pub fn new(model: Model) -> SimResult<Cartpole> {
        super::require_shape(&model, "cartpole", 2, 2, 1)?;
        Ok(Cartpole {
            model,
            reset_noise: ResetNoise::for_task("cartpole"),
            horizon: 300,
            start_upright: false,
        })
    }
}

/// Residual (x, 1 + cos θ, sin θ, ẋ, θ̇, u); terminal without u.
#[derive(Debug, Clone, Copy)]
pub struct CartpoleResidual {
    with_ctrl: bool,
}

impl Residual for CartpoleResidual {
    fn dim(&self) -> usize {
        if self.with_ctrl { 6 } else { 5 }
    }
    fn needs_sensors(&self) -> bool {
        false
    }

    /// Reads the state, controls and site/body poses only.
    fn kinematic(&self) -> bool {
        true
    }
    fn eval(&self, _: &Model, d: &Data, r: &mut [f64]) {
        let th = d.qpos()[1];
        r[0] = d.qpos()[0];
        r[1] = 1.0 + th.cos();
        r[2] = th.sin();
        r[3] = d.qvel()[0];
        r[4] = d.qvel()[1];
        if self.with_ctrl {
            r[5] = d.ctrl()[0];
        }
    }
}

impl Task for Cartpole {
    crate::planning_env_methods!();

    fn name(&self) -> &'static str {
        "cartpole"
    }
    fn model(&self) -> &Model {
        &self.model
    }
    fn obs_dim(&self) -> usize {
        4
    }
    fn observe(&self, data: &Data, obs: &mut [f64]) {
        planning::observe_state(data, obs);
    }
    crate::unparameterized_env_methods!();
    fn frame_skip(&self) -> usize {
        1
    }
}

impl PlanningTask for Cartpole {
    type Running = CartpoleResidual;
    type Terminal = CartpoleResidual;
    crate::planning_task_field_methods!();

    fn initial_state(&self) -> State {
        let mut data = Data::new(&self.model).expect("Data");
        if self.start_upright {
            data.qpos_mut()[1] = std::f64::consts::PI - 0.1;
        }
        data.state()
    }
    fn initial_ctrls(&self) -> Vec<f64> {
        if self.start_upright {
            Vec::new()
        } else {
            vec![0.2; self.horizon]
        }
    }
    fn running(&self) -> (Vec<Term>, CartpoleResidual) {
        let upright = if self.start_upright { 5.0 } else { 0.5 };
        (
            vec![
                Term::new("cart", 1, Norm::Quadratic, 0.01),
                Term::new("upright", 2, Norm::Quadratic, upright),
                Term::new("velocity", 2, Norm::Quadratic, 0.001),
                Term::new("effort", 1, Norm::Quadratic, 0.01),
            ],
            CartpoleResidual { with_ctrl: true },
        )
    }
    fn terminal(&self) -> (Vec<Term>, CartpoleResidual) {
        (
            vec![
                Term::new("cart", 1, Norm::Quadratic, 10.0),
                Term::new("upright", 2, Norm::Quadratic, 300.0),
                Term::new("velocity", 2, Norm::Quadratic, 30.0),
            ],
            CartpoleResidual { with_ctrl: false },
        )
    }
    fn success(&self, x: &State) -> bool {
        wrap_angle(x.qpos[1] - std::f64::consts::PI).abs() < 0.05
            && x.qvel[1].abs() < 0.1
            && x.qpos[0].abs() < 0.5
    }
    fn measures(&self, x: &State) -> Vec<(&'static str, f64)> {
        vec![
            (
                "angle_from_upright",
                wrap_angle(x.qpos[1] - std::f64::consts::PI).abs(),
            ),
            ("cart_position", x.qpos[0]),
        ]
    }
}

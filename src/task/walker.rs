//! Walking: the planar seven-link biped of `models/walker.xml` (GPS's walking task, NIPS 2014)
//! is asked to walk forward at a target speed without falling.
//!
//! As an environment: observation (qpos, qvel): 18 numbers (x, z offset, pitch, the six
//! joint angles, their velocities); action = the six motor controls (in [−1, 1], clamped by
//! the model; gears 100, 80, 40 N·m at hip, knee, ankle); reward = − the planning cost of the
//! step (the last step also pays the terminal cost); goal and success: at the end the walker
//! stands (torso centre above 0.8 m, pitch within 1 rad) and has covered at least half of
//! what the target speed asks (`speed` · duration); reset: standing at the origin plus
//! [`ResetNoise`] (default 0.01 on qpos: more lifts the feet off the floor); one condition.
//! Planning cost: running ½(1·(ẋ − speed)² + 30·(z − 1.25)² + 10·pitch² + 0.01‖u‖²),
//! terminal ½·10·((ẋ − speed)² + (z − 1.25)² + pitch²).
//!
//! The comparison's figure ([`PlanningTask::target_distance`]): how far the torso ends from
//! where the target speed would have brought it, |speed · duration − x|, or the whole
//! `speed · duration` after a fall ("distance travelled without falling").

use super::{PlanningTask, ResetNoise, Task, planning};
use crate::control::cost::{Residual, Term};
use crate::control::norm::Norm;
use crate::sim::{Data, Model, SimResult, State};

/// Height (m) of the torso's centre when standing.
pub const STANDING_HEIGHT: f64 = 1.25;

/// The walking task on `models/walker.xml` (or a swapped-in model of the same shape).
#[derive(Debug, Clone)]
pub struct Walker {
    model: Model,
    reset_noise: ResetNoise,
    /// The target speed (m/s). Default 0.8.
    pub speed: f64,
    /// Control steps (0.02 s each). Default 100.
    pub horizon: usize,
}

impl Walker {
    /// The task on `model` (9 joints, 6 motors: planar root then hips, knees, ankles). Errors:
    /// a model of another shape.
    pub fn new(model: Model) -> SimResult<Walker> {
        super::require_shape(&model, "walker", 9, 9, 6)?;
        Ok(Walker {
            model,
            reset_noise: ResetNoise::for_task("walker"),
            speed: 0.8,
            horizon: 100,
        })
    }

    /// Seconds in an episode.
    fn duration(&self) -> f64 {
        self.horizon as f64 * self.model.timestep() * self.frame_skip() as f64
    }

    /// Whether a state stands: the torso's centre above 0.8 m, its pitch within 1 rad.
    pub fn standing(x: &State) -> bool {
        STANDING_HEIGHT + x.qpos[1] > 0.8 && x.qpos[2].abs() < 1.0
    }
}

/// Residual (ẋ − speed, z − 1.25, pitch, then u when `with_ctrl`).
#[derive(Debug, Clone, Copy)]
pub struct WalkerResidual {
    speed: f64,
    with_ctrl: bool,
}

impl Residual for WalkerResidual {
    fn dim(&self) -> usize {
        if self.with_ctrl { 9 } else { 3 }
    }
    fn needs_sensors(&self) -> bool {
        false
    }
    /// Reads the state and the controls only.
    fn kinematic(&self) -> bool {
        true
    }
    fn eval(&self, _: &Model, d: &Data, r: &mut [f64]) {
        r[0] = d.qvel()[0] - self.speed;
        r[1] = d.qpos()[1];
        r[2] = d.qpos()[2];
        if self.with_ctrl {
            r[3..9].copy_from_slice(d.ctrl());
        }
    }
}

impl Task for Walker {
    crate::planning_env_methods!();

    fn name(&self) -> &'static str {
        "walker"
    }
    fn model(&self) -> &Model {
        &self.model
    }
    fn obs_dim(&self) -> usize {
        18
    }
    fn observe(&self, data: &Data, obs: &mut [f64]) {
        planning::observe_state(data, obs);
    }
    crate::unparameterized_env_methods!();
    fn frame_skip(&self) -> usize {
        4
    }
}

impl PlanningTask for Walker {
    type Running = WalkerResidual;
    type Terminal = WalkerResidual;
    crate::planning_task_field_methods!();

    fn initial_state(&self) -> State {
        Data::new(&self.model).expect("Data").state()
    }
    fn running(&self) -> (Vec<Term>, WalkerResidual) {
        (
            vec![
                Term::new("speed", 1, Norm::Quadratic, 1.0),
                Term::new("height", 1, Norm::Quadratic, 30.0),
                Term::new("upright", 1, Norm::Quadratic, 10.0),
                Term::new("effort", 6, Norm::Quadratic, 0.01),
            ],
            WalkerResidual {
                speed: self.speed,
                with_ctrl: true,
            },
        )
    }
    fn terminal(&self) -> (Vec<Term>, WalkerResidual) {
        (
            vec![Term::new("posture", 3, Norm::Quadratic, 10.0)],
            WalkerResidual {
                speed: self.speed,
                with_ctrl: false,
            },
        )
    }
    fn success(&self, x: &State) -> bool {
        Walker::standing(x) && x.qpos[0] >= 0.5 * self.speed * self.duration()
    }
    fn measures(&self, x: &State) -> Vec<(&'static str, f64)> {
        vec![
            ("distance_travelled", x.qpos[0]),
            ("torso_height", STANDING_HEIGHT + x.qpos[1]),
            ("pitch", x.qpos[2]),
            ("standing", f64::from(u8::from(Walker::standing(x)))),
        ]
    }
    fn target_distance(&self, x: &State) -> Option<f64> {
        let goal = self.speed * self.duration();
        Some(if Walker::standing(x) {
            (goal - x.qpos[0]).abs()
        } else {
            goal
        })
    }
}

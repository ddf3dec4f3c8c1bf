//! Planning costs for the ADROIT experts, as residuals and named terms (MJPC's "task = model +
//! residual"). They are designed for a sampling planner, not copied from the rewards: each has
//! a reach term (palm to the object), a grasp term that closes the fingers once the palm is
//! near the object, the task's goal terms, and a small control-effort term. All weights are
//! settings with documented defaults.

use serde::{Deserialize, Serialize};

use super::{ActionMap, Adroit, AdroitKind, row3};
use crate::control::cost::{Residual, Term};
use crate::control::norm::Norm;
use crate::sim::{Data, Model, SimError};
use crate::task::env_task::EnvTask;

/// The finger-flexion actuators the grasp term closes (index, middle, ring, little: joints 2,
/// 1, 0 of each) and the thumb's flexion.
const GRASP_ACTUATORS: [&str; 14] = [
    "A_FFJ2", "A_FFJ1", "A_FFJ0", "A_MFJ2", "A_MFJ1", "A_MFJ0", "A_RFJ2", "A_RFJ1", "A_RFJ0",
    "A_LFJ2", "A_LFJ1", "A_LFJ0", "A_THJ1", "A_THJ0",
];

/// Weights of the planning cost (dimensionless multipliers of distances in m and of
/// normalized actions).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CostWeights {
    /// Palm to the object (the ball, the handle, the hammer). Default 5.
    pub reach: f64,
    /// Fingers closed (normalized flexion actions toward `grasp_closure`) once the palm is
    /// within `grasp_radius` of the object. Default 0.05.
    pub grasp: f64,
    /// Normalized flexion action the grasp term asks for. Default 0.4.
    pub grasp_closure: f64,
    /// Distance (m) from the palm to the object within which the grasp term acts. Default 0.03.
    pub grasp_radius: f64,
    /// The task's goal: ball to target (relocate), door angle (door), nail depth and head to
    /// nail (hammer), pen axis and position (pen). Default 2.
    pub goal: f64,
    /// Lifting the object clear of the table (relocate, hammer). Default 1.
    pub lift: f64,
    /// Normalized actions away from the action at reset (effort). Default 0.001.
    pub effort: f64,
    /// Pen only: scale of the pen's speed in the lift slot (s). Default 0 (off).
    pub pen_damping: f64,
}

impl Default for CostWeights {
    fn default() -> Self {
        CostWeights {
            reach: 5.0,
            grasp: 0.05,
            grasp_closure: 0.4,
            grasp_radius: 0.03,
            goal: 2.0,
            lift: 1.0,
            effort: 0.001,
            pen_damping: 0.0,
        }
    }
}

impl CostWeights {
    /// The defaults tuned for `kind`: the door's handle is thinner than the ball, so the palm
    /// stops farther from it and the grasp term acts within 5 cm (3 cm elsewhere).
    pub fn for_task(kind: AdroitKind) -> CostWeights {
        match kind {
            AdroitKind::Door => CostWeights {
                grasp_radius: 0.05,
                ..CostWeights::default()
            },
            _ => CostWeights::default(),
        }
    }
}

/// The running residual of an ADROIT planning cost. Components: reach (3), grasp
/// (14 flexion actions), goal (3), lift (1), effort (nu).
#[derive(Debug, Clone)]
pub struct AdroitResidual {
    task: Adroit,
    weights: CostWeights,
    grasp_actuators: Vec<usize>,
    action_map: ActionMap,
}

impl AdroitResidual {
    /// The residual of `task` with `weights`. Errors: a model without the grasp actuators.
    pub fn new(task: &Adroit, weights: CostWeights) -> Result<AdroitResidual, SimError> {
        let grasp_actuators = GRASP_ACTUATORS
            .iter()
            .map(|name| task.model().actuator_id(name))
            .collect::<Result<_, _>>()?;
        Ok(AdroitResidual {
            task: task.clone(),
            weights,
            grasp_actuators,
            action_map: task.action_map().clone(),
        })
    }

    /// The cost terms over this residual.
    pub fn terms(&self) -> Vec<Term> {
        let w = &self.weights;
        let distance = Norm::L2 { alpha: 0.01 };
        vec![
            Term::new("reach", 3, distance, w.reach),
            Term::new("grasp", GRASP_ACTUATORS.len(), Norm::Quadratic, w.grasp),
            Term::new("goal", 3, distance, w.goal),
            Term::new("lift", 1, Norm::L2 { alpha: 0.01 }, w.lift),
            Term::new(
                "effort",
                self.action_map.mid.len(),
                Norm::Quadratic,
                w.effort,
            ),
        ]
    }

    /// (object the palm reaches for, goal error vector, lift deficit) of `data`.
    fn task_errors(&self, data: &Data) -> ([f64; 3], [f64; 3], f64) {
        let sites = data.site_xpos();
        match self.task.kind() {
            AdroitKind::Relocate => {
                let r = self.task.relocate().expect("relocate");
                let (ball, target) = (r.ball(data), r.target_pos(data));
                let lift = (0.08 - ball[2]).max(0.0);
                (ball, super::sub(ball, target), lift)
            }
            AdroitKind::Door => {
                let d = self.task.door().expect("door");
                let handle = d.handle_pos(data);
                let latch = data.qpos()[d.latch_qpos];
                let hinge = d.hinge(data);
                // Turn the latch, then swing the door to 1.57 rad.
                (
                    [handle[0], handle[1], handle[2]],
                    [1.57 - hinge, (1.0 - latch).max(0.0), 0.0],
                    0.0,
                )
            }
            AdroitKind::Hammer => {
                let h = self.task.hammer().expect("hammer");
                let hammer = row3(data.xpos(), h.object);
                let head = row3(sites, h.tool);
                let nail = row3(sites, h.nail);
                let d = super::sub(head, nail);
                let lift = (0.1 - hammer[2]).max(0.0);
                (
                    hammer,
                    [d[0], d[1], d[2] + 10.0 * h.nail_to_goal(data)],
                    lift,
                )
            }
            AdroitKind::Pen => {
                let p = self.task.pen().expect("pen");
                let axis = p.axis(data);
                let target = p.target_axis(data);
                // The "object" is where the pen should stay; reach is replaced below.
                let eps_ball = row3(sites, p.eps_ball);
                // The "lift" slot damps the pen's motion (m/s and rad/s, scaled by
                // `pen_damping`): a flung pen is a dropped pen.
                let speed = super::norm(&data.qvel()[24..30]);
                // Alignment only counts with the pen in place (as the reward's bonuses do):
                // otherwise flinging the pen around is the fastest way to turn it.
                let in_place = super::distance(p.position(data), eps_ball) < 0.075;
                let align = if in_place {
                    super::sub(axis, target)
                } else {
                    [2.0, 0.0, 0.0]
                };
                (eps_ball, align, self.weights.pen_damping * speed)
            }
        }
    }
}

impl Residual for AdroitResidual {
    fn dim(&self) -> usize {
        3 + GRASP_ACTUATORS.len() + 3 + 1 + self.action_map.mid.len()
    }

    fn needs_sensors(&self) -> bool {
        false
    }

    fn eval(&self, _model: &Model, data: &Data, out: &mut [f64]) {
        let palm = row3(data.site_xpos(), self.task.palm_site());
        let (object, goal, lift) = self.task_errors(data);
        let reach = super::sub(palm, object);
        let near = super::norm(&reach) < self.weights.grasp_radius;
        let pen = self.task.kind() == AdroitKind::Pen;
        if pen {
            // Keep the pen at eps_ball.
            let pos = self.task.pen().expect("pen").position(data);
            out[..3].copy_from_slice(&super::sub(pos, object));
        } else if self.task.kind() == AdroitKind::Door && goal[0] < 1.57 - 1.0 {
            // Past 1 rad the door is pushed open from inside: let go of the handle.
            out[..3].copy_from_slice(&reach.map(|v| 0.1 * v));
        } else {
            out[..3].copy_from_slice(&reach);
        }
        let ctrl = data.ctrl();
        let map = &self.action_map;
        for (o, &a) in out[3..3 + GRASP_ACTUATORS.len()]
            .iter_mut()
            .zip(&self.grasp_actuators)
        {
            let action = (ctrl[a] - map.mid[a]) / map.half_range[a];
            *o = if near && !pen {
                action - self.weights.grasp_closure
            } else {
                0.0
            };
        }
        let g = 3 + GRASP_ACTUATORS.len();
        out[g..g + 3].copy_from_slice(&goal);
        out[g + 3] = lift;
        for ((o, c), (mid, half)) in out[g + 4..]
            .iter_mut()
            .zip(ctrl)
            .zip(map.mid.iter().zip(&map.half_range))
        {
            *o = (c - mid) / half;
        }
    }
}

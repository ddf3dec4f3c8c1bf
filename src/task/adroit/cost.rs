//! Planning costs for the ADROIT experts, as residuals and named terms (MJPC's "task = model +
//! residual"). They are designed for a sampling planner, not copied from the rewards: each has
//! a reach term (palm to the object), a grasp term that closes the fingers once the palm is
//! near the object, the task's goal terms, and a small control-effort term. All weights are
//! settings with documented defaults.

use serde::{Deserialize, Serialize};

use super::{ActionMap, Adroit, AdroitKind, Spec, row3};
use crate::control::cost::{Residual, Term};
use crate::control::linalg::dot;
use crate::control::norm::Norm;
use crate::sim::{Data, Model, SimError};
use crate::task::Task;

/// The finger-flexion actuators the grasp term closes (index, middle, ring, little: joints 2,
/// 1, 0 of each) and the thumb's flexion.
const GRASP_ACTUATORS: [&str; 14] = [
    "A_FFJ2", "A_FFJ1", "A_FFJ0", "A_MFJ2", "A_MFJ1", "A_MFJ0", "A_RFJ2", "A_RFJ1", "A_RFJ0",
    "A_LFJ2", "A_LFJ1", "A_LFJ0", "A_THJ1", "A_THJ0",
];

/// Hammer: the head counts as lined up behind the nail within this distance (m) of the nail's
/// axis.
const HAMMER_LINE_UP: f64 = 0.02;
/// Hammer: how far behind the nail head (m, along the nail's axis) the head lines up.
const HAMMER_BACK_OFF: f64 = 0.04;
/// Hammer: the progress residual's constant while the head is not lined up.
const HAMMER_NOT_LINED_UP: f64 = 0.2;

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
    /// Normalized actions away from the action at reset (effort). Default 0.001 (relocate
    /// 0.2).
    pub effort: f64,
    /// The orientation residual (hammer: the head's face toward the nail). Default 0.5.
    pub orient: f64,
    /// Hammer only: a constant added to the lift residual while the hammer lies on the table
    /// (below z = 0.04 m). Default 0 (0.1 for the hammer task).
    pub hammer_on_table: f64,
    /// Pen only: scale of the pen's speed in the lift slot (s). Default 0 (off).
    pub pen_damping: f64,
    /// The arm's joint velocities (the `AR*` joints: m/s for the slides, rad/s for the
    /// rotations), a quadratic term that slows the arm down (slower, more clonable
    /// demonstrations). Default 0 (off).
    pub arm_speed: f64,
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
            orient: 0.5,
            hammer_on_table: 0.0,
            pen_damping: 0.0,
            arm_speed: 0.0,
        }
    }
}

impl CostWeights {
    /// The task's own cost weights: the `[expert.weights]` table of its settings file
    /// (`configs/<task>.toml`, [`crate::task::registry`]: the door's grasp radius, the
    /// hammer's grip and lift, relocate's effort, with the reasons).
    pub fn for_task(kind: AdroitKind) -> CostWeights {
        crate::task::registry::table_or_default(kind.name(), "expert.weights")
    }
}

/// At most this many arm joints (`AR*`) enter the arm-speed residual (relocate has six).
const ARM_JOINTS: usize = 6;

/// The running residual of an ADROIT planning cost. Components: reach (3), grasp
/// (14 flexion actions), goal (3), lift (1), progress (1), orient (1), arm speed (6; zero
/// beyond the task's arm joints), effort (nu).
#[derive(Debug, Clone)]
pub struct AdroitResidual {
    spec: Spec,
    palm: usize,
    /// The dof addresses of the arm joints (`AR*`), at most [`ARM_JOINTS`].
    arm_dofs: Vec<usize>,
    weights: CostWeights,
    grasp_actuators: Vec<usize>,
    action_map: ActionMap,
}

/// What a task's planning cost measures at a state.
struct TaskErrors {
    /// The reach residual (m): palm to object (pen: pen to where it should stay).
    reach: [f64; 3],
    /// Whether the grasp term acts.
    grasp: bool,
    /// The goal residual.
    goal: [f64; 3],
    /// The lift residual.
    lift: f64,
    /// The task's progress residual, weighted like the goal (hammer: the nail's distance to
    /// its goal, plus a constant until the head is lined up behind the nail).
    progress: f64,
    /// An orientation residual in [0, 2], weighted by `orient` (hammer: 1 − face normal ·
    /// drive direction).
    orient: f64,
}

impl AdroitResidual {
    /// The residual of `task` with `weights`. Errors: a model without the grasp actuators.
    pub fn new(task: &Adroit, weights: CostWeights) -> Result<AdroitResidual, SimError> {
        let grasp_actuators = GRASP_ACTUATORS
            .iter()
            .map(|name| task.model().actuator_id(name))
            .collect::<Result<_, _>>()?;
        let mut arm_dofs = Vec::new();
        for name in ["ARTx", "ARTy", "ARTz", "ARRx", "ARRy", "ARRz"] {
            if let Ok(joint) = task.model().joint_id(name) {
                arm_dofs.push(task.model().joint_dof_address(joint)?);
            }
        }
        Ok(AdroitResidual {
            spec: task.spec().clone(),
            palm: task.palm_site(),
            arm_dofs,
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
            Term::new("lift", 1, distance, w.lift),
            Term::new("progress", 1, distance, w.goal),
            Term::new("orient", 1, distance, w.orient),
            Term::new("arm_speed", ARM_JOINTS, Norm::Quadratic, w.arm_speed),
            Term::new(
                "effort",
                self.action_map.mid.len(),
                Norm::Quadratic,
                w.effort,
            ),
        ]
    }

    /// The task-specific residuals of `data`.
    fn task_errors(&self, data: &Data) -> TaskErrors {
        let sites = data.site_xpos();
        let palm = row3(sites, self.palm);
        // Reach for `object`; the grasp term acts once the palm is within the radius.
        let reaching = |object: [f64; 3]| {
            let reach = super::sub(palm, object);
            (reach, super::norm(&reach) < self.weights.grasp_radius)
        };
        match &self.spec {
            Spec::Relocate(r) => {
                let (ball, target) = (r.ball(data), r.target_pos(data));
                let (reach, grasp) = reaching(ball);
                TaskErrors {
                    reach,
                    grasp,
                    goal: super::sub(ball, target),
                    lift: (0.08 - ball[2]).max(0.0),
                    progress: 0.0,
                    orient: 0.0,
                }
            }
            Spec::Door(d) => {
                let (reach, grasp) = reaching(d.handle_pos(data));
                let latch = data.qpos()[d.latch_qpos];
                let hinge = d.hinge(data);
                // Past 1 rad the door is pushed open from inside: let go of the handle.
                let hold = if hinge > 1.0 { 0.1 } else { 1.0 };
                TaskErrors {
                    reach: reach.map(|v| hold * v),
                    grasp,
                    // Turn the latch, then swing the door to 1.57 rad.
                    goal: [1.57 - hinge, (1.0 - latch).max(0.0), 0.0],
                    lift: 0.0,
                    progress: 0.0,
                    orient: 0.0,
                }
            }
            Spec::Hammer(h) => {
                let hammer = row3(data.xpos(), h.object);
                let (reach, grasp) = reaching(hammer);
                let head = row3(sites, h.tool);
                let nail = row3(sites, h.nail);
                let drive = h.drive_direction(data);
                // The head relative to the nail head: along the drive direction (negative on
                // the side it must strike from) and across it.
                let rel = super::sub(head, nail);
                let along = dot(&rel, &drive);
                let across = super::distance(rel, drive.map(|d| along * d));
                let (goal, progress) = if across < HAMMER_LINE_UP && along < 0.01 {
                    // Lined up: push the head through toward the nail's goal on the board.
                    (super::sub(head, row3(sites, h.goal)), 0.0)
                } else {
                    // Line up: the head a few cm behind the nail head on its axis. The constant
                    // makes lining up pay even where it moves the head away from that point.
                    let aim = std::array::from_fn(|i| nail[i] - HAMMER_BACK_OFF * drive[i]);
                    (super::sub(head, aim), HAMMER_NOT_LINED_UP)
                };
                // A hammer still on the table costs a constant on top of its height error.
                let on_table = if hammer[2] < 0.04 {
                    self.weights.hammer_on_table
                } else {
                    0.0
                };
                TaskErrors {
                    reach,
                    grasp,
                    goal,
                    lift: (0.1 - hammer[2]).max(0.0) + on_table,
                    progress: 10.0 * h.nail_to_goal(data) + progress,
                    orient: 1.0 - dot(&h.face_normal(data), &drive),
                }
            }
            Spec::Pen(p) => {
                // Keep the pen at eps_ball; no grasp term.
                let eps_ball = row3(sites, p.eps_ball);
                let offset = super::sub(p.position(data), eps_ball);
                // Alignment only counts with the pen in place (as the reward's bonuses do):
                // otherwise flinging the pen around is the fastest way to turn it.
                let goal = if super::norm(&offset) < 0.075 {
                    super::sub(p.axis(data), p.target_axis(data))
                } else {
                    [2.0, 0.0, 0.0]
                };
                // The lift slot damps the pen's motion (m/s and rad/s, scaled by
                // `pen_damping`): a flung pen is a dropped pen.
                let speed = super::norm(&data.qvel()[24..30]);
                TaskErrors {
                    reach: offset,
                    grasp: false,
                    goal,
                    lift: self.weights.pen_damping * speed,
                    progress: 0.0,
                    orient: 0.0,
                }
            }
        }
    }
}

impl Residual for AdroitResidual {
    fn dim(&self) -> usize {
        3 + GRASP_ACTUATORS.len() + 3 + 3 + ARM_JOINTS + self.action_map.mid.len()
    }

    fn needs_sensors(&self) -> bool {
        false
    }

    /// Reads the state, controls and site/body poses only.
    fn kinematic(&self) -> bool {
        true
    }

    fn eval(&self, _model: &Model, data: &Data, out: &mut [f64]) {
        let errors = self.task_errors(data);
        out[..3].copy_from_slice(&errors.reach);
        let ctrl = data.ctrl();
        let map = &self.action_map;
        for (o, &a) in out[3..3 + GRASP_ACTUATORS.len()]
            .iter_mut()
            .zip(&self.grasp_actuators)
        {
            let action = (ctrl[a] - map.mid[a]) / map.half_range[a];
            *o = if errors.grasp {
                action - self.weights.grasp_closure
            } else {
                0.0
            };
        }
        let g = 3 + GRASP_ACTUATORS.len();
        out[g..g + 3].copy_from_slice(&errors.goal);
        out[g + 3] = errors.lift;
        out[g + 4] = errors.progress;
        out[g + 5] = errors.orient;
        let speed = &mut out[g + 6..g + 6 + ARM_JOINTS];
        speed.fill(0.0);
        let qvel = data.qvel();
        for (o, &dof) in speed.iter_mut().zip(&self.arm_dofs) {
            *o = qvel[dof];
        }
        for ((o, c), (mid, half)) in out[g + 6 + ARM_JOINTS..]
            .iter_mut()
            .zip(ctrl)
            .zip(map.mid.iter().zip(&map.half_range))
        {
            *o = (c - mid) / half;
        }
    }
}

impl crate::settings::Validate for CostWeights {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{finite, non_negative};
        for (name, w) in [
            ("reach", self.reach),
            ("grasp", self.grasp),
            ("grasp_radius", self.grasp_radius),
            ("goal", self.goal),
            ("lift", self.lift),
            ("effort", self.effort),
            ("orient", self.orient),
            ("pen_damping", self.pen_damping),
            ("arm_speed", self.arm_speed),
        ] {
            non_negative(name, w)?;
        }
        finite("grasp_closure", self.grasp_closure)?;
        finite("hammer_on_table", self.hammer_on_table)
    }
}

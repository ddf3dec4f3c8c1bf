//! Hammer: pick up a hammer and drive a nail into a board. nq = nv = 33, nu = 26,
//! observation 46.
//!
//! Observation: `qpos[0..27]` (hand and the nail's slide), clip(qvel[27..33], ±1) (the
//! hammer's velocities), the palm, the hammer body `Object`'s position and its Euler angles
//! (the reference convention, [`super::rotations`]), the nail head `S_target`, and
//! clip(touch `S_nail`, ±1). Reward (v0 sign), with g = ‖nail − goal‖ (m): −0.1·‖palm −
//! hammer‖ − ‖head − nail‖ − 10·g − 0.01·‖qvel‖ (Euclidean), +2 if the hammer and its head
//! (`tool`) are both above z = 0.04, +25 if g < 0.02, +75 more if g < 0.01. Goal: g < 0.01.
//! Reset: body `nail_board` at z ~ U(0.1, 0.25) (m).

use crate::sim::{Data, Model, SimError};

use super::{distance, norm, row3};

/// Nail-to-goal distance (m) below which the nail counts as driven in.
pub const GOAL_DISTANCE: f64 = 0.01;

/// The hammer task's ids.
#[derive(Debug, Clone)]
pub struct Hammer {
    /// Body `nail_board` (its position is the reset parameter).
    pub board: usize,
    /// Body `Object`, the hammer.
    pub object: usize,
    /// Site `tool`, the hammer's head.
    pub tool: usize,
    /// Site `S_target`, the nail head.
    pub nail: usize,
    /// Site `nail_goal`.
    pub goal: usize,
    /// Address of the `S_nail` touch sensor in sensordata.
    pub touch_address: usize,
}

impl Hammer {
    pub(super) fn new(model: &Model) -> Result<Hammer, SimError> {
        Ok(Hammer {
            board: model.body_id("nail_board")?,
            object: model.body_id("Object")?,
            tool: model.site_id("tool")?,
            nail: model.site_id("S_target")?,
            goal: model.site_id("nail_goal")?,
            touch_address: model.sensor_range(model.sensor_id("S_nail")?)?.start,
        })
    }

    /// The nail head's distance to its goal (m).
    pub fn nail_to_goal(&self, data: &Data) -> f64 {
        distance(
            row3(data.site_xpos(), self.nail),
            row3(data.site_xpos(), self.goal),
        )
    }

    /// The direction (unit, world) in which the nail is driven: from its head toward the board,
    /// the nail's −z axis (`nail_goal`'s frame is the board's).
    pub fn drive_direction(&self, data: &Data) -> [f64; 3] {
        let m = &data.site_xmat()[9 * self.goal..9 * self.goal + 9];
        [-m[2], -m[5], -m[8]]
    }

    /// The outward normal (unit, world) of the hammer head's striking face, the face the `tool`
    /// site sits on (the hammer's local −z).
    pub fn face_normal(&self, data: &Data) -> [f64; 3] {
        let m = &data.site_xmat()[9 * self.tool..9 * self.tool + 9];
        [-m[2], -m[5], -m[8]]
    }

    pub(super) fn observe(&self, _model: &Model, data: &Data, palm: [f64; 3], obs: &mut [f64]) {
        let qpos = data.qpos();
        let qvel = data.qvel();
        obs[..27].copy_from_slice(&qpos[..27]);
        for (o, v) in obs[27..33].iter_mut().zip(&qvel[27..33]) {
            *o = v.clamp(-1.0, 1.0);
        }
        obs[33..36].copy_from_slice(&palm);
        obs[36..39].copy_from_slice(&row3(data.xpos(), self.object));
        let q = &data.xquat()[4 * self.object..4 * self.object + 4];
        let euler = super::rotations::quat_to_euler([q[0], q[1], q[2], q[3]]);
        obs[39..42].copy_from_slice(&euler);
        obs[42..45].copy_from_slice(&row3(data.site_xpos(), self.nail));
        obs[45] = data.sensordata()[self.touch_address].clamp(-1.0, 1.0);
    }

    pub(super) fn reward(&self, data: &Data, palm: [f64; 3]) -> (f64, bool) {
        let hammer = row3(data.xpos(), self.object);
        let head = row3(data.site_xpos(), self.tool);
        let nail = row3(data.site_xpos(), self.nail);
        let g = self.nail_to_goal(data);
        let mut reward = -0.1 * distance(palm, hammer)
            - distance(head, nail)
            - 10.0 * g
            - 0.01 * norm(data.qvel());
        if hammer[2] > 0.04 && head[2] > 0.04 {
            reward += 2.0;
        }
        if g < 0.02 {
            reward += 25.0;
        }
        if g < GOAL_DISTANCE {
            reward += 75.0;
        }
        (reward, g < GOAL_DISTANCE)
    }
}

//! Relocate: pick up a ball from the table and carry it to a target in the air.
//! nq = nv = 36, nu = 30, observation 39.
//!
//! Observation: `qpos[0..30]` (arm and hand), palm − ball, palm − target, ball − target.
//! Reward (v0 sign), distances in m: −0.1·‖palm − ball‖; if the ball is above z = 0.04: +1,
//! −0.5·‖palm − target‖, −0.5·‖ball − target‖; +10 if ‖ball − target‖ < 0.1, +20 more if
//! < 0.05. Goal: ‖ball − target‖ < 0.1. Reset: body `Object` at x ~ U(−0.15, 0.15),
//! y ~ U(−0.15, 0.3); site `target` at x, y ~ U(−0.2, 0.2), z ~ U(0.15, 0.35).
//!
//! The task state keeps the ball's *body* position (the reset parameter) apart from its joint
//! translation in qpos, so restoring a mid-episode state does not count the translation twice
//! (the bug of mj_envs v0 and gymnasium v1).

use crate::sim::{Data, Model, SimError};

use super::{distance, row3, sub};

/// Ball-to-target distance (m) below which the goal holds.
pub const GOAL_DISTANCE: f64 = 0.1;

/// The relocate task's ids.
#[derive(Debug, Clone)]
pub struct Relocate {
    /// Body `Object`, the ball.
    pub object: usize,
    /// Site `target` (a world site).
    pub target: usize,
}

impl Relocate {
    pub(super) fn new(model: &Model) -> Result<Relocate, SimError> {
        Ok(Relocate {
            object: model.body_id("Object")?,
            target: model.site_id("target")?,
        })
    }

    /// The ball's position (m).
    pub fn ball(&self, data: &Data) -> [f64; 3] {
        row3(data.xpos(), self.object)
    }

    /// The target's position (m).
    pub fn target_pos(&self, data: &Data) -> [f64; 3] {
        row3(data.site_xpos(), self.target)
    }

    pub(super) fn observe(&self, data: &Data, palm: [f64; 3], obs: &mut [f64]) {
        let (ball, target) = (self.ball(data), self.target_pos(data));
        obs[..30].copy_from_slice(&data.qpos()[..30]);
        obs[30..33].copy_from_slice(&sub(palm, ball));
        obs[33..36].copy_from_slice(&sub(palm, target));
        obs[36..39].copy_from_slice(&sub(ball, target));
    }

    pub(super) fn reward(&self, data: &Data, palm: [f64; 3]) -> (f64, bool) {
        let (ball, target) = (self.ball(data), self.target_pos(data));
        let ball_to_target = distance(ball, target);
        let mut reward = -0.1 * distance(palm, ball);
        if ball[2] > 0.04 {
            reward += 1.0;
            reward -= 0.5 * distance(palm, target);
            reward -= 0.5 * ball_to_target;
        }
        if ball_to_target < 0.1 {
            reward += 10.0;
        }
        if ball_to_target < 0.05 {
            reward += 20.0;
        }
        (reward, ball_to_target < GOAL_DISTANCE)
    }
}

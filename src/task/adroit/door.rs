//! Door: unlatch a door by its handle and swing it open. nq = nv = 30, nu = 28, observation 39.
//!
//! Observation: `qpos[1..28]` (ARTz is not observed), the latch angle `qpos[29]`, the hinge
//! angle `qpos[28]`, the palm (`S_grasp`), the handle (`S_handle`), palm − handle, and +1 if
//! the hinge is past 1.0 rad else −1. Reward (v0 sign), with d = ‖palm − handle‖ and h the
//! hinge angle (rad): −0.1·d − 0.1·(h − 1.57)² − 1e-5·Σ qvel², +2 if h > 0.2, +8 more if
//! h > 1.0, +10 more if h > 1.35. Goal: h ≥ 1.35. Reset: body `frame` at
//! x ~ U(−0.3, −0.2), y ~ U(0.25, 0.35), z ~ U(0.252, 0.35) (m).

use crate::sim::{Data, Model, SimError};

use super::{row3, sub};

/// Hinge angle (rad) at which the door counts as open.
pub const OPEN_ANGLE: f64 = 1.35;

/// The door task's ids.
#[derive(Debug, Clone)]
pub struct Door {
    /// Body `frame` (its position is the reset parameter).
    pub frame: usize,
    /// Site `S_handle` on the latch.
    pub handle: usize,
    /// qpos address of joint `door_hinge`.
    pub hinge_qpos: usize,
    /// qpos address of joint `latch`.
    pub latch_qpos: usize,
}

impl Door {
    pub(super) fn new(model: &Model) -> Result<Door, SimError> {
        Ok(Door {
            frame: model.body_id("frame")?,
            handle: model.site_id("S_handle")?,
            hinge_qpos: model.joint_qpos_address(model.joint_id("door_hinge")?)?,
            latch_qpos: model.joint_qpos_address(model.joint_id("latch")?)?,
        })
    }

    /// The handle's position (m) in `data`.
    pub fn handle_pos(&self, data: &Data) -> [f64; 3] {
        row3(data.site_xpos(), self.handle)
    }

    /// The hinge angle (rad).
    pub fn hinge(&self, data: &Data) -> f64 {
        data.qpos()[self.hinge_qpos]
    }

    pub(super) fn observe(&self, data: &Data, palm: [f64; 3], obs: &mut [f64]) {
        let qpos = data.qpos();
        obs[..27].copy_from_slice(&qpos[1..28]);
        obs[27] = qpos[self.latch_qpos];
        obs[28] = qpos[self.hinge_qpos];
        let handle = self.handle_pos(data);
        obs[29..32].copy_from_slice(&palm);
        obs[32..35].copy_from_slice(&handle);
        obs[35..38].copy_from_slice(&sub(palm, handle));
        obs[38] = if qpos[self.hinge_qpos] > 1.0 {
            1.0
        } else {
            -1.0
        };
    }

    pub(super) fn reward(&self, data: &Data, palm: [f64; 3]) -> (f64, bool) {
        let hinge = self.hinge(data);
        let d = super::distance(palm, self.handle_pos(data));
        let qvel_sq: f64 = data.qvel().iter().map(|v| v * v).sum();
        let mut reward = -0.1 * d - 0.1 * (hinge - 1.57) * (hinge - 1.57) - 1e-5 * qvel_sq;
        if hinge > 0.2 {
            reward += 2.0;
        }
        if hinge > 1.0 {
            reward += 8.0;
        }
        if hinge > OPEN_ANGLE {
            reward += 10.0;
        }
        (reward, hinge >= OPEN_ANGLE)
    }
}

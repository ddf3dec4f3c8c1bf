//! Pen: rotate a pen lying in the palm to a random target orientation. nq = nv = 30, nu = 24
//! (the forearm is fixed), observation 45.
//!
//! Observation: `qpos[0..24]`, the pen body's position, `qvel[24..30]` (the pen's, not
//! clipped), the pen axis (top − bottom)/length, the target axis, pen − `eps_ball`, and the
//! axis difference. Reward, with dist = ‖pen − eps_ball‖ (m) and c = pen axis · target axis:
//! −dist + c, +10 if dist < 0.075 and c > 0.9, +50 more if dist < 0.075 and c > 0.95, −5 if
//! the pen is below z = 0.075 (dropped; in the paper mode this also ends the episode). Goal:
//! dist < 0.075 and c > 0.95. Reset: body `target` orientation = euler(U(−1, 1), U(−1, 1), 0).

use crate::sim::{Data, Model, SimError};

use super::{distance, row3, sub};

/// Height (m) below which the pen counts as dropped.
pub const DROP_HEIGHT: f64 = 0.075;

/// The pen task's ids and lengths.
#[derive(Debug, Clone)]
pub struct Pen {
    /// Body `target` (its orientation is the reset parameter).
    pub target: usize,
    /// Body `Object`, the pen.
    pub object: usize,
    /// Site `eps_ball`, where the pen should stay.
    pub eps_ball: usize,
    /// Sites `object_top`, `object_bottom`.
    pub top: usize,
    /// See `top`.
    pub bottom: usize,
    /// Sites `target_top`, `target_bottom`.
    pub target_top: usize,
    /// See `target_top`.
    pub target_bottom: usize,
    /// ‖top − bottom‖ at the model's default state (m; 0.13).
    pub pen_length: f64,
    /// ‖target_top − target_bottom‖ at the default state (m).
    pub target_length: f64,
}

impl Pen {
    pub(super) fn new(model: &Model) -> Result<Pen, SimError> {
        let mut data = Data::new(model)?;
        data.forward(model)?;
        let site = |name: &str| model.site_id(name);
        let (top, bottom) = (site("object_top")?, site("object_bottom")?);
        let (target_top, target_bottom) = (site("target_top")?, site("target_bottom")?);
        let length =
            |a: usize, b: usize| distance(row3(data.site_xpos(), a), row3(data.site_xpos(), b));
        Ok(Pen {
            target: model.body_id("target")?,
            object: model.body_id("Object")?,
            eps_ball: site("eps_ball")?,
            pen_length: length(top, bottom),
            target_length: length(target_top, target_bottom),
            top,
            bottom,
            target_top,
            target_bottom,
        })
    }

    /// The pen's unit axis (bottom → top).
    pub fn axis(&self, data: &Data) -> [f64; 3] {
        let d = sub(
            row3(data.site_xpos(), self.top),
            row3(data.site_xpos(), self.bottom),
        );
        d.map(|v| v / self.pen_length)
    }

    /// The target's unit axis.
    pub fn target_axis(&self, data: &Data) -> [f64; 3] {
        let d = sub(
            row3(data.site_xpos(), self.target_top),
            row3(data.site_xpos(), self.target_bottom),
        );
        d.map(|v| v / self.target_length)
    }

    /// The pen's position (m).
    pub fn position(&self, data: &Data) -> [f64; 3] {
        row3(data.xpos(), self.object)
    }

    /// Whether the pen has dropped below [`DROP_HEIGHT`].
    pub fn dropped(&self, data: &Data) -> bool {
        self.position(data)[2] < DROP_HEIGHT
    }

    /// (dist, c): the pen's distance to `eps_ball` (m) and the cosine between the axes.
    pub fn errors(&self, data: &Data) -> (f64, f64) {
        let dist = distance(self.position(data), row3(data.site_xpos(), self.eps_ball));
        let (a, b) = (self.axis(data), self.target_axis(data));
        (dist, a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
    }

    pub(super) fn observe(&self, data: &Data, obs: &mut [f64]) {
        let pos = self.position(data);
        let (axis, target_axis) = (self.axis(data), self.target_axis(data));
        obs[..24].copy_from_slice(&data.qpos()[..24]);
        obs[24..27].copy_from_slice(&pos);
        obs[27..33].copy_from_slice(&data.qvel()[24..30]);
        obs[33..36].copy_from_slice(&axis);
        obs[36..39].copy_from_slice(&target_axis);
        obs[39..42].copy_from_slice(&sub(pos, row3(data.site_xpos(), self.eps_ball)));
        obs[42..45].copy_from_slice(&sub(axis, target_axis));
    }

    pub(super) fn reward(&self, data: &Data) -> (f64, bool) {
        let (dist, c) = self.errors(data);
        let mut reward = -dist + c;
        if dist < 0.075 && c > 0.9 {
            reward += 10.0;
        }
        if dist < 0.075 && c > 0.95 {
            reward += 50.0;
        }
        if self.dropped(data) {
            reward -= 5.0;
        }
        (reward, dist < 0.075 && c > 0.95)
    }
}

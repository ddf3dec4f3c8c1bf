//! Peg insertion (GPS, Levine & Abbeel 2014; cbfinn/gps' MuJoCo example): bring the bottom of
//! a peg held by an arm to the floor of a hole, the peg upright. Conditions move the hole.
//!
//! Costs after GPS: the two end-effector points (peg bottom and top) against their targets with
//! per-axis weights (2, 2, 1) under the l1-l2 norm `l2·d² + l1·log(d² + α)` (running: l1 0.1,
//! l2 10, α 1e-5; terminal: l1 1, ×10), and an effort term `½ Σ wᵤ u²`. Success: at the last
//! step the peg bottom is inside the opening (each horizontal offset below half the opening)
//! and less than 0.05 above the hole floor.
//!
//! As an environment: observation `qpos`, `qvel`, then the peg bottom and top relative to
//! their targets at the hole floor (m; left out with [`super::Observation::Blind`], `[task]
//! observation = "blind"`, so that a policy must find the hole by touch); action = the joint torques (clamped by the model);
//! reward = − the planning cost of the step (the last step also pays the terminal cost); goal
//! and success: the final state inserts the peg (above); reset: one of the four hole offsets
//! ([`Peg::conditions`]) and the start posture plus [`ResetNoise`] (default 0.05 rad per
//! joint). The reset parameters are the hole's offset (m, 3 values).

use super::{PlanningTask, ResetNoise, Task, TaskError};
use crate::control::cost::{Residual, Term};
use crate::control::norm::Norm;
use crate::sim::{Data, Model, SimError, SimResult, State};

/// Which peg model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PegKind {
    /// `models/peg2d.xml`: a planar 3-link arm whose last link is the peg; a slot in x.
    Planar,
    /// `models/peg3d.xml`: a 7-joint PR2-like arm holding a peg; a square hole.
    Arm3d,
}

impl PegKind {
    /// Its registered task name (`peg2d`, `peg3d`).
    pub fn name(self) -> &'static str {
        match self {
            PegKind::Planar => "peg2d",
            PegKind::Arm3d => "peg3d",
        }
    }
}

/// The insertion task; the hole moves per condition.
#[derive(Debug, Clone)]
pub struct Peg {
    kind: PegKind,
    model: Model,
    bottom: usize,
    top: usize,
    hole: usize,
    floor_site: usize,
    /// The hole body's position in the model as loaded (m).
    base_hole_pos: [f64; 3],
    peg_length: f64,
    offset: [f64; 3],
    condition: usize,
    observation: super::Observation,
    reset_noise: ResetNoise,
    targets: [f64; 6],
    floor_targets: [f64; 6],
    stage: usize,
    half_opening: f64,
    initial_qpos: Vec<f64>,
    /// Control steps (0.05 s each: 5 substeps of 0.01 s). Default 100.
    pub horizon: usize,
    effort: Vec<f64>,
}

/// Per-axis weights of the end-effector residual (GPS's wp).
const AXIS_WEIGHTS: [f64; 3] = [2.0, 2.0, 1.0];

impl Peg {
    /// The task on `model` in condition 0 (the first hole offset of [`Peg::conditions`]).
    ///
    /// Errors: [`crate::sim::SimError::UnknownName`] if the model lacks the bodies and sites of
    /// the task (`slot`/`hole`, `slot_floor`/`hole_floor`, `peg_bottom`, `peg_top`).
    pub fn new(kind: PegKind, model: Model) -> SimResult<Peg> {
        let (hole_body, floor_site, half_opening, peg_length) = match kind {
            PegKind::Planar => ("slot", "slot_floor", 0.025, 0.5),
            PegKind::Arm3d => ("hole", "hole_floor", 0.033, 0.3),
        };
        let hole = model.body_id(hole_body)?;
        let base_hole_pos = model.body_pos(hole)?;
        let bottom = model.site_id("peg_bottom")?;
        let top = model.site_id("peg_top")?;
        let floor_site = model.site_id(floor_site)?;
        let mut data = Data::new(&model)?;
        let initial_qpos = match kind {
            PegKind::Planar => vec![0.0; model.nq()],
            PegKind::Arm3d => {
                if model.sizes().nkey > 0 {
                    data.reset_to_keyframe(&model, 0)?;
                }
                data.qpos().to_vec()
            }
        };
        let nu = model.nu();
        let effort = match kind {
            PegKind::Planar => vec![1e-3; nu],
            // GPS: 1e-3 / PR2 gains.
            PegKind::Arm3d => {
                let gains = [3.09, 1.08, 0.393, 0.674, 0.111, 0.152, 0.098];
                (0..nu)
                    .map(|j| 1e-3 / gains.get(j).copied().unwrap_or(1.0))
                    .collect()
            }
        };
        let mut peg = Peg {
            kind,
            model,
            bottom,
            top,
            hole,
            floor_site,
            base_hole_pos,
            peg_length,
            offset: [0.0; 3],
            condition: 0,
            observation: super::Observation::Full,
            reset_noise: ResetNoise::for_task(kind.name()),
            targets: [0.0; 6],
            floor_targets: [0.0; 6],
            stage: Self::STAGE_HEIGHTS.len() - 1,
            half_opening,
            initial_qpos,
            horizon: 100,
            effort,
        };
        peg.set_offset(Self::conditions(kind)[0])?;
        Ok(peg)
    }

    /// Moves the hole by `offset` (m, world frame, from the model's own position; the planar
    /// slot only moves along x and z) and the targets with it. The condition index stays.
    /// Errors: [`crate::sim::SimError::NonFinite`] for a NaN offset.
    pub fn set_offset(&mut self, offset: [f64; 3]) -> SimResult<()> {
        let mut pos = self.base_hole_pos;
        for i in 0..3 {
            pos[i] += offset[i];
        }
        self.model.set_body_pos(self.hole, pos)?;
        let mut data = Data::new(&self.model)?;
        data.forward(&self.model)?;
        let f = data.site_pos(self.floor_site)?;
        self.floor_targets = [f[0], f[1], f[2], f[0], f[1], f[2] + self.peg_length];
        self.offset = offset;
        self.set_stage(self.stage);
        Ok(())
    }

    /// The hole's current offset (m).
    pub fn offset(&self) -> [f64; 3] {
        self.offset
    }

    /// The four training conditions (hole offsets, m) of each kind.
    pub fn conditions(kind: PegKind) -> Vec<[f64; 3]> {
        match kind {
            PegKind::Planar => vec![
                [-0.1, 0.0, 0.0],
                [-0.05, 0.0, 0.0],
                [0.05, 0.0, 0.0],
                [0.1, 0.0, 0.0],
            ],
            PegKind::Arm3d => vec![
                [0.1, 0.1, 0.0],
                [0.1, -0.1, 0.0],
                [-0.1, 0.1, 0.0],
                [-0.1, -0.1, 0.0],
            ],
        }
    }

    /// World positions of the peg bottom and top at `state` (after a forward pass).
    pub fn end_effector(&self, state: &State) -> SimResult<([f64; 3], [f64; 3])> {
        let mut data = Data::new(&self.model)?;
        data.restore_state_and_forward(&self.model, state)?;
        Ok((data.site_pos(self.bottom)?, data.site_pos(self.top)?))
    }

    /// The hole floor centre (m, world).
    pub fn floor(&self) -> [f64; 3] {
        [
            self.floor_targets[0],
            self.floor_targets[1],
            self.floor_targets[2],
        ]
    }

    /// Heights (m) above the floor of the targets in the planning stages: the peg first
    /// learns to hover above the opening, then to enter it, then to reach the floor, each stage
    /// started from the previous plan (descending straight at the rim from afar gets stuck on
    /// it).
    pub const STAGE_HEIGHTS: [f64; 3] = [0.15, 0.05, 0.0];
}

/// End-effector residual: `√wp ⊙ (p_bottom − target_bottom, p_top − target_top)`, then
/// `√wᵤ ⊙ u` (running) or `qvel` (terminal).
#[derive(Debug, Clone)]
pub struct PegResidual {
    bottom: usize,
    top: usize,
    targets: [f64; 6],
    effort: Vec<f64>,
    velocities: usize,
}

impl Residual for PegResidual {
    fn dim(&self) -> usize {
        6 + self.effort.len() + self.velocities
    }
    fn needs_sensors(&self) -> bool {
        false
    }

    /// Reads the state, controls and site/body poses only.
    fn kinematic(&self) -> bool {
        true
    }
    fn eval(&self, _: &Model, d: &Data, r: &mut [f64]) {
        let sites = d.site_xpos();
        for (k, site) in [self.bottom, self.top].into_iter().enumerate() {
            for i in 0..3 {
                r[3 * k + i] =
                    AXIS_WEIGHTS[i].sqrt() * (sites[3 * site + i] - self.targets[3 * k + i]);
            }
        }
        for (j, w) in self.effort.iter().enumerate() {
            r[6 + j] = w.sqrt() * d.ctrl()[j];
        }
        let (ne, nv) = (self.effort.len(), self.velocities);
        r[6 + ne..6 + ne + nv].copy_from_slice(&d.qvel()[..nv]);
    }
}

impl Task for Peg {
    crate::planning_env_methods!();

    fn name(&self) -> &'static str {
        self.kind.name()
    }
    fn model(&self) -> &Model {
        &self.model
    }
    fn horizon(&self) -> usize {
        self.horizon
    }
    fn frame_skip(&self) -> usize {
        5
    }
    fn conditions(&self) -> usize {
        Self::conditions(self.kind).len()
    }
    /// The hole's offset (m, 3 values).
    fn params(&self) -> Vec<f64> {
        self.offset.to_vec()
    }
    fn set_params(&mut self, params: &[f64]) -> Result<(), TaskError> {
        let offset: [f64; 3] = params.try_into().map_err(|_| SimError::Dimension {
            what: "peg reset parameters (hole offset)",
            expected: 3,
            got: params.len(),
        })?;
        if let Some(i) = offset.iter().position(|v| !v.is_finite()) {
            return Err(SimError::NonFinite {
                what: "hole offset",
                index: i,
                value: offset[i],
            }
            .into());
        }
        Ok(self.set_offset(offset)?)
    }
    fn obs_dim(&self) -> usize {
        let hole = match self.observation {
            super::Observation::Full => 6,
            super::Observation::Blind => 0,
        };
        self.model.nq() + self.model.nv() + hole
    }
    /// `qpos`, `qvel`, then (unless blind) the peg bottom and top relative to their targets
    /// at the hole floor (m, world): what tells a policy where the hole is (GPS's
    /// end-effector points).
    fn observe(&self, data: &Data, obs: &mut [f64]) {
        let (nq, nv) = (self.model.nq(), self.model.nv());
        obs[..nq].copy_from_slice(data.qpos());
        obs[nq..nq + nv].copy_from_slice(data.qvel());
        if self.observation == super::Observation::Blind {
            return;
        }
        let sites = data.site_xpos();
        for (k, site) in [self.bottom, self.top].into_iter().enumerate() {
            for i in 0..3 {
                obs[nq + nv + 3 * k + i] = sites[3 * site + i] - self.floor_targets[3 * k + i];
            }
        }
    }
}

impl PlanningTask for Peg {
    type Running = PegResidual;
    type Terminal = PegResidual;
    crate::planning_task_field_methods!();

    fn initial_state(&self) -> State {
        let mut data = Data::new(&self.model).expect("Data");
        data.qpos_mut().copy_from_slice(&self.initial_qpos);
        data.state()
    }
    fn condition(&self) -> usize {
        self.condition
    }
    fn set_observation(&mut self, observation: super::Observation) -> Result<(), TaskError> {
        self.observation = observation;
        Ok(())
    }
    fn set_condition(&mut self, condition: usize) -> Result<(), TaskError> {
        super::environment::check_condition(self, condition)?;
        self.set_offset(Self::conditions(self.kind)[condition])?;
        self.condition = condition;
        Ok(())
    }
    fn running(&self) -> (Vec<Term>, PegResidual) {
        let nu = self.model.nu();
        (
            vec![
                Term::new(
                    "end_effector",
                    6,
                    Norm::L1L2Log {
                        l1: 0.1,
                        l2: 10.0,
                        alpha: 1e-5,
                    },
                    1.0,
                ),
                Term::new("effort", nu, Norm::Quadratic, 1.0),
            ],
            PegResidual {
                bottom: self.bottom,
                top: self.top,
                targets: self.targets,
                effort: self.effort.clone(),
                velocities: 0,
            },
        )
    }
    fn terminal(&self) -> (Vec<Term>, PegResidual) {
        let nv = self.model.nv();
        (
            vec![
                Term::new(
                    "end_effector",
                    6,
                    Norm::L1L2Log {
                        l1: 1.0,
                        l2: 10.0,
                        alpha: 1e-5,
                    },
                    10.0,
                ),
                Term::new("velocity", nv, Norm::Quadratic, 0.1),
            ],
            PegResidual {
                bottom: self.bottom,
                top: self.top,
                targets: self.targets,
                effort: Vec::new(),
                velocities: nv,
            },
        )
    }
    /// 32 candidates over 1 s (5 knots, noise 0.2 of each torque range).
    fn stages(&self) -> usize {
        Self::STAGE_HEIGHTS.len()
    }
    fn set_stage(&mut self, stage: usize) {
        self.stage = stage.min(Self::STAGE_HEIGHTS.len() - 1);
        self.targets = self.floor_targets;
        let lift = Self::STAGE_HEIGHTS[self.stage];
        self.targets[2] += lift;
        self.targets[5] += lift;
    }
    fn success(&self, x: &State) -> bool {
        let Ok((bottom, _)) = self.end_effector(x) else {
            return false;
        };
        let floor = self.floor();
        let inside = match self.kind {
            PegKind::Planar => (bottom[0] - floor[0]).abs() < self.half_opening,
            PegKind::Arm3d => {
                (bottom[0] - floor[0]).abs() < self.half_opening
                    && (bottom[1] - floor[1]).abs() < self.half_opening
            }
        };
        inside && bottom[2] - floor[2] < 0.05
    }
    fn measures(&self, x: &State) -> Vec<(&'static str, f64)> {
        let Ok((bottom, _)) = self.end_effector(x) else {
            return vec![];
        };
        let floor = self.floor();
        let horizontal = ((bottom[0] - floor[0]).powi(2) + (bottom[1] - floor[1]).powi(2)).sqrt();
        vec![
            ("height_above_floor", bottom[2] - floor[2]),
            ("horizontal_offset", horizontal),
            (
                "distance_to_floor_centre",
                (horizontal.powi(2) + (bottom[2] - floor[2]).powi(2)).sqrt(),
            ),
        ]
    }
    fn target_distance(&self, x: &State) -> Option<f64> {
        let (bottom, _) = self.end_effector(x).ok()?;
        let floor = self.floor();
        Some(
            (0..3)
                .map(|i| (bottom[i] - floor[i]).powi(2))
                .sum::<f64>()
                .sqrt(),
        )
    }
}

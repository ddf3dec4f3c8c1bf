//! The four ADROIT hand tasks of the DAPG paper (Rajeswaran et al. 2018) on the real models
//! (the gymnasium-robotics assets; `scripts/fetch-adroit`), as `../shared/specs/adroit.md`
//! defines them:
//!
//! - [`door`]: unlatch and swing open a door (hinge ≥ 1.35 rad);
//! - [`hammer`]: drive a nail into a board (nail head within 1 cm of its goal);
//! - [`pen`]: rotate a pen in the hand to a random target orientation;
//! - [`relocate`]: pick up a ball and carry it to a random target in the air.
//!
//! Common to all four: actions in [−1, 1] (clipped) mapped affinely onto each actuator's
//! ctrlrange, held for 5 physics steps of 2 ms (control at 100 Hz); observations and rewards
//! read right after the 5th step with no extra forward pass (kinematics one substep stale, as
//! the reference does); dense rewards with the original negative sign of the distance terms
//! (gymnasium-robotics 1.2.1–1.4.2's v1 has them positive: a bug) or the sparse variant (+10 on
//! a goal step, −0.1 otherwise); an episode succeeds with more than 25 goal steps (pen: 20).
//! Resets edit model fields (body or site positions, a body orientation), so each environment
//! owns its model copy.

pub mod cost;
pub mod door;
pub mod hammer;
pub mod pen;
pub mod relocate;
pub mod rotations;
pub mod synergy;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::models;
use crate::sim::{Data, Model, SimError};
use crate::task::environment::{StepEval, Task, TaskError, check_condition};

/// Which ADROIT task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AdroitKind {
    /// Open a door (`adroit_door.xml`).
    Door,
    /// Hammer a nail (`adroit_hammer.xml`).
    Hammer,
    /// Reorient a pen (`adroit_pen.xml`).
    Pen,
    /// Relocate a ball (`adroit_relocate.xml`).
    Relocate,
}

impl AdroitKind {
    /// All four, in the order relocate, door, hammer, pen.
    pub const ALL: [AdroitKind; 4] = [
        AdroitKind::Relocate,
        AdroitKind::Door,
        AdroitKind::Hammer,
        AdroitKind::Pen,
    ];

    /// The task's short name (`door`, …), also the model file's suffix.
    pub fn name(self) -> &'static str {
        match self {
            AdroitKind::Door => "door",
            AdroitKind::Hammer => "hammer",
            AdroitKind::Pen => "pen",
            AdroitKind::Relocate => "relocate",
        }
    }

    /// The task named `name`, if it is one of the four.
    pub fn from_name(name: &str) -> Option<AdroitKind> {
        AdroitKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// (nq = nv, nu, observation dimension) of the reference model.
    pub fn dims(self) -> (usize, usize, usize) {
        match self {
            AdroitKind::Door => (30, 28, 39),
            AdroitKind::Hammer => (33, 26, 46),
            AdroitKind::Pen => (30, 24, 45),
            AdroitKind::Relocate => (36, 30, 39),
        }
    }

    /// Length of the task's reset parameters ([`Adroit::params`]).
    pub fn params_len(self) -> usize {
        match self {
            AdroitKind::Door | AdroitKind::Hammer => 3,
            AdroitKind::Pen => 4,
            AdroitKind::Relocate => 6,
        }
    }
}

/// Episode length and termination.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HorizonMode {
    /// The DAPG paper (mj_envs v0): 200 steps, pen 100 steps and ending when the pen drops
    /// below z = 0.075 m. The default.
    #[default]
    Paper,
    /// Gymnasium-robotics v1/v2: 200 steps everywhere, never terminated.
    Gymnasium,
}

/// Which reward the environment returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RewardKind {
    /// The shaped reward of mj_envs v0 / gymnasium v2 (negative distances plus bonuses). The
    /// default.
    #[default]
    Dense,
    /// +10 on a goal step, −0.1 otherwise.
    Sparse,
}

/// Options of an ADROIT task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdroitSettings {
    /// Horizon and termination (default `paper`).
    pub horizon: HorizonMode,
    /// Dense or sparse reward (default `dense`).
    pub reward: RewardKind,
    /// Append every joint velocity (`qvel`, nv entries: arm, hand and object, in m/s and
    /// rad/s) to the observation, which then has the task's size plus nv. Default `false`
    /// (mj_envs' observation: positions only).
    pub velocities: bool,
}

/// Physics steps per control step in every ADROIT task.
pub const FRAME_SKIP: usize = 5;

/// The affine map from normalized actions in [−1, 1] to controls: `ctrl = mid + a·half_range`
/// per actuator, after clipping `a` to [−1, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct ActionMap {
    /// Midpoint of each actuator's ctrlrange.
    pub mid: Vec<f64>,
    /// Half-width of each actuator's ctrlrange.
    pub half_range: Vec<f64>,
}

impl ActionMap {
    /// The map of `model`'s ctrlranges; an actuator without one maps onto [−1, 1] (MuJoCo's
    /// default range, which is what A_THJ4 gets from the XML).
    pub fn of(model: &Model) -> ActionMap {
        let (mid, half_range) = model
            .ctrl_ranges()
            .into_iter()
            .map(|r| {
                let (lo, hi) = r.unwrap_or((-1.0, 1.0));
                ((lo + hi) / 2.0, (hi - lo) / 2.0)
            })
            .unzip();
        ActionMap { mid, half_range }
    }

    /// Writes `ctrl` (nu) for `action` (nu; each entry clipped to [−1, 1]; NaN maps to the
    /// midpoint).
    pub fn to_ctrl(&self, action: &[f64], ctrl: &mut [f64]) {
        for (((c, a), mid), half) in ctrl
            .iter_mut()
            .zip(action)
            .zip(&self.mid)
            .zip(&self.half_range)
        {
            let a = if a.is_nan() { 0.0 } else { a.clamp(-1.0, 1.0) };
            *c = mid + a * half;
        }
    }

    /// The normalized action of `ctrl` (the inverse map, not clipped).
    pub fn to_action(&self, ctrl: &[f64], action: &mut [f64]) {
        for (((a, c), mid), half) in action
            .iter_mut()
            .zip(ctrl)
            .zip(&self.mid)
            .zip(&self.half_range)
        {
            *a = (c - mid) / half;
        }
    }
}

/// The per-task part: named ids and the task's formulas (cheap to clone: no model).
#[derive(Debug, Clone)]
pub enum Spec {
    /// The door's ids.
    Door(door::Door),
    /// The hammer's ids.
    Hammer(hammer::Hammer),
    /// The pen's ids and lengths.
    Pen(pen::Pen),
    /// Relocate's ids.
    Relocate(relocate::Relocate),
}

/// One ADROIT task on its own model copy.
///
/// Errors at construction ([`TaskError`]): a model whose nq, nv or nu differ from the
/// reference's, or that lacks one of the task's named bodies, sites, joints or sensors.
#[derive(Debug, Clone)]
pub struct Adroit {
    kind: AdroitKind,
    settings: AdroitSettings,
    model: Model,
    action_map: ActionMap,
    /// Site `S_grasp` (the palm).
    palm: usize,
    spec: Spec,
}

impl Adroit {
    /// The task on the fetched reference model. Errors: [`TaskError::ModelPath`] if the models
    /// have not been fetched, else as [`Adroit::new`].
    pub fn load(kind: AdroitKind, settings: AdroitSettings) -> Result<Adroit, TaskError> {
        let path = models::adroit_path(kind.name())?;
        let model = Model::from_xml_path(&path)?;
        Adroit::new(kind, model, settings)
    }

    /// The task on `model` (the reference model or a swapped-in MJCF with the same joints,
    /// sites and actuators). Errors: see the type.
    pub fn new(
        kind: AdroitKind,
        model: Model,
        settings: AdroitSettings,
    ) -> Result<Adroit, TaskError> {
        let (n, nu, _) = kind.dims();
        for (what, expected, got) in [
            ("nq", n, model.nq()),
            ("nv", n, model.nv()),
            ("nu", nu, model.nu()),
        ] {
            if expected != got {
                return Err(TaskError::ModelDimension {
                    task: kind.name(),
                    what,
                    expected,
                    got,
                });
            }
        }
        let spec = match kind {
            AdroitKind::Door => Spec::Door(door::Door::new(&model)?),
            AdroitKind::Hammer => Spec::Hammer(hammer::Hammer::new(&model)?),
            AdroitKind::Pen => Spec::Pen(pen::Pen::new(&model)?),
            AdroitKind::Relocate => Spec::Relocate(relocate::Relocate::new(&model)?),
        };
        Ok(Adroit {
            kind,
            settings,
            action_map: ActionMap::of(&model),
            palm: model.site_id("S_grasp")?,
            model,
            spec,
        })
    }

    /// The model, mutably (for planning copies: a coarser timestep). Reset parameters are
    /// written by [`Task::reset`] / [`Task::set_params`].
    pub fn model_mut(&mut self) -> &mut Model {
        &mut self.model
    }

    /// Which task.
    pub fn kind(&self) -> AdroitKind {
        self.kind
    }

    /// The task's options.
    pub fn settings(&self) -> AdroitSettings {
        self.settings
    }

    /// The action → ctrl map.
    pub fn action_map(&self) -> &ActionMap {
        &self.action_map
    }

    /// Index of site `S_grasp`, the palm point every reward measures from.
    pub fn palm_site(&self) -> usize {
        self.palm
    }

    /// The task's ids and formulas.
    pub fn spec(&self) -> &Spec {
        &self.spec
    }

    /// The door task's ids and formulas, if this is the door.
    pub fn door(&self) -> Option<&door::Door> {
        match &self.spec {
            Spec::Door(d) => Some(d),
            _ => None,
        }
    }

    /// The hammer task's ids and formulas, if this is the hammer.
    pub fn hammer(&self) -> Option<&hammer::Hammer> {
        match &self.spec {
            Spec::Hammer(h) => Some(h),
            _ => None,
        }
    }

    /// The pen task's ids and formulas, if this is the pen.
    pub fn pen(&self) -> Option<&pen::Pen> {
        match &self.spec {
            Spec::Pen(p) => Some(p),
            _ => None,
        }
    }

    /// The relocate task's ids and formulas, if this is relocate.
    pub fn relocate(&self) -> Option<&relocate::Relocate> {
        match &self.spec {
            Spec::Relocate(r) => Some(r),
            _ => None,
        }
    }

    /// The task's dense reward and goal flag of `data` as it is after a control step (see the
    /// module docs for the staleness of its kinematics), without the sparse switch.
    pub fn dense(&self, data: &Data) -> (f64, bool) {
        let palm = row3(data.site_xpos(), self.palm);
        match &self.spec {
            Spec::Door(d) => d.reward(data, palm),
            Spec::Hammer(h) => h.reward(data, palm),
            Spec::Pen(p) => p.reward(data),
            Spec::Relocate(r) => r.reward(data, palm),
        }
    }
}

impl Task for Adroit {
    type Scratch = ();

    fn name(&self) -> &'static str {
        self.kind.name()
    }

    fn model(&self) -> &Model {
        &self.model
    }

    fn obs_dim(&self) -> usize {
        let velocities = if self.settings.velocities {
            self.model.nv()
        } else {
            0
        };
        self.kind.dims().2 + velocities
    }

    fn action_dim(&self) -> usize {
        self.model.nu()
    }

    fn frame_skip(&self) -> usize {
        FRAME_SKIP
    }

    fn horizon(&self) -> usize {
        match (self.settings.horizon, self.kind) {
            (HorizonMode::Paper, AdroitKind::Pen) => 100,
            _ => 200,
        }
    }

    fn success_goal_steps(&self) -> usize {
        match self.kind {
            AdroitKind::Pen => 21,
            _ => 26,
        }
    }

    fn action_to_ctrl(&self, action: &[f64], ctrl: &mut [f64]) {
        self.action_map.to_ctrl(action, ctrl);
    }

    /// Actions are normalized: −1 to 1 maps onto each actuator's control range.
    fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.action_dim();
        (vec![-1.0; n], vec![1.0; n])
    }

    fn reset(
        &mut self,
        condition: usize,
        rng: &mut dyn rand::RngCore,
        data: &mut Data,
    ) -> Result<(), TaskError> {
        check_condition(self, condition)?;
        data.reset(&self.model)?;
        let params = self.sample_params(rng);
        self.set_params(&params)?;
        data.qpos_mut().fill(0.0);
        data.qvel_mut().fill(0.0);
        Ok(data.forward(&self.model)?)
    }

    fn step(
        &self,
        _scratch: &mut (),
        data: &mut Data,
        ctrl: &[f64],
        _last: bool,
    ) -> Result<StepEval, TaskError> {
        data.control_step(&self.model, ctrl, FRAME_SKIP)?;
        Ok(self.evaluate(data))
    }

    fn observe(&self, data: &Data, obs: &mut [f64]) {
        let palm = row3(data.site_xpos(), self.palm);
        match &self.spec {
            Spec::Door(d) => d.observe(data, palm, obs),
            Spec::Hammer(h) => h.observe(&self.model, data, palm, obs),
            Spec::Pen(p) => p.observe(data, obs),
            Spec::Relocate(r) => r.observe(data, palm, obs),
        }
        if self.settings.velocities {
            let base = self.kind.dims().2;
            obs[base..base + self.model.nv()].copy_from_slice(data.qvel());
        }
    }

    fn params(&self) -> Vec<f64> {
        self.current_params()
    }

    fn set_params(&mut self, params: &[f64]) -> Result<(), TaskError> {
        Ok(self.write_params(params)?)
    }
}

impl Adroit {
    /// The reward, goal flag and termination of `data` as it is after a control step.
    pub fn evaluate(&self, data: &Data) -> StepEval {
        let (dense, goal) = self.dense(data);
        let reward = match self.settings.reward {
            RewardKind::Dense => dense,
            RewardKind::Sparse => {
                if goal {
                    10.0
                } else {
                    -0.1
                }
            }
        };
        let terminated = match (&self.spec, self.settings.horizon) {
            (Spec::Pen(p), HorizonMode::Paper) => p.dropped(data),
            _ => false,
        };
        StepEval {
            reward,
            goal,
            terminated,
        }
    }

    /// The current reset parameters (see [`Task::params`]).
    fn current_params(&self) -> Vec<f64> {
        let m = &self.model;
        let params = match &self.spec {
            Spec::Door(d) => m.body_pos(d.frame).map(|p| p.to_vec()),
            Spec::Hammer(h) => m.body_pos(h.board).map(|p| p.to_vec()),
            Spec::Pen(p) => m.body_quat(p.target).map(|q| q.to_vec()),
            Spec::Relocate(r) => m.body_pos(r.object).and_then(|ball| {
                m.site_pos(r.target)
                    .map(|target| ball.iter().chain(&target).copied().collect())
            }),
        };
        params.expect("ids were checked at construction")
    }

    fn write_params(&mut self, params: &[f64]) -> Result<(), SimError> {
        write_params(self.kind, &self.spec, &mut self.model, params)
    }

    /// Writes reset parameters (see [`Task::params`]) into `model`, another copy of this
    /// task's model (a planner's). Errors: [`SimError::Dimension`] for a wrong length, the
    /// model's refusal of a non-finite value.
    pub fn write_params_into(&self, model: &mut Model, params: &[f64]) -> Result<(), SimError> {
        write_params(self.kind, &self.spec, model, params)
    }

    /// Draws reset parameters from the reset distribution without writing them.
    pub fn sample_params(&self, rng: &mut dyn rand::RngCore) -> Vec<f64> {
        let m = &self.model;
        let mut u = |lo: f64, hi: f64| rng.random_range(lo..hi);
        match &self.spec {
            Spec::Door(_) => vec![u(-0.3, -0.2), u(0.25, 0.35), u(0.252, 0.35)],
            Spec::Hammer(h) => {
                let mut pos = m.body_pos(h.board).expect("checked id");
                pos[2] = u(0.1, 0.25);
                pos.to_vec()
            }
            Spec::Pen(_) => {
                let roll = u(-1.0, 1.0);
                let pitch = u(-1.0, 1.0);
                rotations::euler_to_quat([roll, pitch, 0.0]).to_vec()
            }
            Spec::Relocate(r) => {
                let ball = m.body_pos(r.object).expect("checked id");
                let (x, y) = (u(-0.15, 0.15), u(-0.15, 0.3));
                let (tx, ty, tz) = (u(-0.2, 0.2), u(-0.2, 0.2), u(0.15, 0.35));
                vec![x, y, ball[2], tx, ty, tz]
            }
        }
    }
}

/// Row `index` of a row-major n × 3 array.
pub(crate) fn row3(values: &[f64], index: usize) -> [f64; 3] {
    values[3 * index..3 * index + 3]
        .try_into()
        .expect("3 values")
}

/// Euclidean distance between two points (m).
pub(crate) fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// `a − b`.
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Euclidean norm.
pub(crate) fn norm(values: &[f64]) -> f64 {
    values.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Writes an ADROIT task's reset parameters into `model`.
fn write_params(
    kind: AdroitKind,
    spec: &Spec,
    model: &mut Model,
    params: &[f64],
) -> Result<(), SimError> {
    if params.len() != kind.params_len() {
        return Err(SimError::Dimension {
            what: "reset parameters",
            expected: kind.params_len(),
            got: params.len(),
        });
    }
    let v3 = |at: usize| -> [f64; 3] { params[at..at + 3].try_into().expect("3") };
    match spec {
        Spec::Door(d) => model.set_body_pos(d.frame, v3(0)),
        Spec::Hammer(h) => model.set_body_pos(h.board, v3(0)),
        Spec::Pen(p) => model.set_body_quat(p.target, params.try_into().expect("4")),
        Spec::Relocate(r) => {
            model.set_body_pos(r.object, v3(0))?;
            model.set_site_pos(r.target, v3(3))
        }
    }
}

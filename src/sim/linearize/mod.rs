//! Linearization of the control step `x' = f(x, u)` around a state and control, in tangent
//! space: `x = (dq, qvel, act)` with `dq` the tangent of the configuration (quaternion joints
//! differ through `mj_differentiatePos` / `mj_integratePos`), so `nx = 2·nv + na`.
//!
//! - [`transition_fd`]: MuJoCo's own `mjd_transitionFD` (one `mj_step`), wrapped safely;
//! - [`Linearizer`]: our finite differences of the control step (k substeps), one-sided or
//!   centered, that also returns the Jacobians of caller-supplied [`Residual`]s in the same
//!   sweep;
//! - [`TrajectoryLinearizer`]: a whole trajectory of T knots, in parallel over knots (rayon),
//!   one workspace per worker, no allocation per knot.
//!
//! Matrices are row-major `Vec<f64>`s: `a[row * nx + col]`.

mod coloring;
mod fd;
mod trajectory;
mod transition_fd;

pub use fd::Linearizer;
pub use trajectory::TrajectoryLinearizer;
pub use transition_fd::{TransitionMatrices, transition_fd};

use super::data::Data;
use super::error::{SimError, SimResult};
use super::model::Model;

/// Settings of our finite differences.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FdSettings {
    /// Perturbation size, in the units of each coordinate (rad, m, rad/s, …). Default `1e-6`.
    pub eps: f64,
    /// Centered differences (two runs per column, error O(eps²)) instead of one-sided (one run,
    /// O(eps)). Default `false`.
    pub centered: bool,
    /// Substeps of `opt.timestep` per control step (the frame skip), with the control held.
    /// Default 1.
    pub substeps: usize,
    /// Perturb one dof of every group of kinematic trees that nothing couples at the knot in
    /// the same run (no constraint row, actuator or tendon spans two groups: the object lying
    /// apart from the hand, say), which gives one column per group from one run: the same
    /// derivatives from fewer runs. Used when the model has no activations (na = 0) and the
    /// residual is [`Residual::kinematic`] (or there is none); otherwise, or with one group,
    /// every column has its own run. Entries between groups are exactly 0. Default `true`.
    pub separate_trees: bool,
}

impl Default for FdSettings {
    fn default() -> Self {
        FdSettings {
            eps: 1e-6,
            centered: false,
            substeps: 1,
            separate_trees: true,
        }
    }
}

impl FdSettings {
    pub(crate) fn validate(&self) -> SimResult<()> {
        if !(self.eps.is_finite() && self.eps > 0.0) {
            return Err(SimError::InvalidArgument(format!(
                "finite-difference eps must be positive and finite, got {}",
                self.eps
            )));
        }
        if self.substeps == 0 || self.substeps > i32::MAX as usize {
            return Err(SimError::InvalidArgument(format!(
                "substeps must be at least 1, got {}",
                self.substeps
            )));
        }
        Ok(())
    }
}

/// A vector function `r(x, u)` of the simulation (site positions, joint values, controls,
/// sensor values …) whose Jacobians the sweep returns alongside `A` and `B` (cost terms are such
/// residuals passed through a norm).
pub trait Residual: Sync {
    /// Number of components.
    fn dim(&self) -> usize;

    /// Whether [`Residual::eval`] reads `sensordata` (if not, the sweep may skip sensors).
    fn needs_sensors(&self) -> bool {
        true
    }

    /// Whether [`Residual::eval`] reads only the state (qpos, qvel, act, ctrl, time, mocap) and
    /// what the kinematics compute (`mj_kinematics` and `mj_comPos`: body, geom and site
    /// poses, subtree centres of mass), nothing of the velocity or acceleration stages
    /// (sensors, contacts, `qacc`, forces, `cvel`). The sweep may then evaluate it after a
    /// kinematics-only pass, which lets it group the columns of independent kinematic trees
    /// ([`FdSettings::separate_trees`]). Default `false` (declaring `true` for a residual that
    /// reads more gives wrong Jacobians).
    fn kinematic(&self) -> bool {
        false
    }

    /// Writes `r` into `out` (length [`Residual::dim`]). Called with `data` after the forward
    /// dynamics at the knot's (perturbed) state, before integration: kinematics, contacts,
    /// sensors, `qacc` and `actuator_force` are current, and `data.ctrl()` holds the control.
    fn eval(&self, model: &Model, data: &Data, out: &mut [f64]);
}

/// No residual: linearize the dynamics only.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoResidual;

impl Residual for NoResidual {
    fn dim(&self) -> usize {
        0
    }
    fn needs_sensors(&self) -> bool {
        false
    }
    fn kinematic(&self) -> bool {
        true
    }
    fn eval(&self, _: &Model, _: &Data, _: &mut [f64]) {}
}

/// A residual from a closure `|model, data, out| …` and its dimension.
pub struct FnResidual<F> {
    dim: usize,
    f: F,
    sensors: bool,
    kinematic: bool,
}

impl<F: Fn(&Model, &Data, &mut [f64]) + Sync> FnResidual<F> {
    /// Wraps `f`, which writes `dim` components and may read `sensordata`.
    pub fn new(dim: usize, f: F) -> Self {
        FnResidual {
            dim,
            f,
            sensors: true,
            kinematic: false,
        }
    }

    /// Wraps `f`, which never reads `sensordata`: the sweep then skips the sensor stages
    /// (cheaper on models with many sensors, like ADROIT's 65).
    pub fn without_sensors(dim: usize, f: F) -> Self {
        FnResidual {
            dim,
            f,
            sensors: false,
            kinematic: false,
        }
    }

    /// Wraps `f`, which reads only the state and the kinematics ([`Residual::kinematic`]):
    /// the sweep skips sensors and may group independent kinematic trees.
    pub fn kinematic(dim: usize, f: F) -> Self {
        FnResidual {
            dim,
            f,
            sensors: false,
            kinematic: true,
        }
    }
}

impl<F: Fn(&Model, &Data, &mut [f64]) + Sync> Residual for FnResidual<F> {
    fn dim(&self) -> usize {
        self.dim
    }
    fn needs_sensors(&self) -> bool {
        self.sensors
    }
    fn kinematic(&self) -> bool {
        self.kinematic
    }
    fn eval(&self, model: &Model, data: &Data, out: &mut [f64]) {
        (self.f)(model, data, out)
    }
}

/// The linearization of one knot: `δx' ≈ A δx + B δu`, `δr ≈ Rx δx + Ru δu`.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    /// Tangent-state dimension `2·nv + na`.
    pub nx: usize,
    /// Control dimension `nu`.
    pub nu: usize,
    /// Residual dimension.
    pub nr: usize,
    /// `∂x'/∂x`, nx × nx, row-major.
    pub a: Vec<f64>,
    /// `∂x'/∂u`, nx × nu, row-major.
    pub b: Vec<f64>,
    /// `∂r/∂x`, nr × nx, row-major.
    pub rx: Vec<f64>,
    /// `∂r/∂u`, nr × nu, row-major.
    pub ru: Vec<f64>,
    /// `r` at the knot (unperturbed).
    pub residual: Vec<f64>,
    /// The unperturbed next configuration (nq).
    pub next_qpos: Vec<f64>,
    /// The unperturbed next velocity (nv).
    pub next_qvel: Vec<f64>,
    /// The unperturbed next activation (na).
    pub next_act: Vec<f64>,
}

impl Linearization {
    /// Zeroed buffers for `model` and a residual of dimension `nr`.
    pub fn new(model: &Model, nr: usize) -> Linearization {
        let s = model.sizes();
        let nx = s.nx();
        Linearization {
            nx,
            nu: s.nu,
            nr,
            a: vec![0.0; nx * nx],
            b: vec![0.0; nx * s.nu],
            rx: vec![0.0; nr * nx],
            ru: vec![0.0; nr * s.nu],
            residual: vec![0.0; nr],
            next_qpos: vec![0.0; s.nq],
            next_qvel: vec![0.0; s.nv],
            next_act: vec![0.0; s.na],
        }
    }

    /// `A[row, col]`.
    pub fn a_at(&self, row: usize, col: usize) -> f64 {
        self.a[row * self.nx + col]
    }

    /// `B[row, col]`.
    pub fn b_at(&self, row: usize, col: usize) -> f64 {
        self.b[row * self.nu + col]
    }

    pub(crate) fn check_shape(&self, model: &Model, nr: usize) -> SimResult<()> {
        let s = model.sizes();
        let ok = self.nx == s.nx()
            && self.nu == s.nu
            && self.nr == nr
            && self.a.len() == self.nx * self.nx
            && self.b.len() == self.nx * self.nu
            && self.rx.len() == nr * self.nx
            && self.ru.len() == nr * self.nu
            && self.residual.len() == nr
            && self.next_qpos.len() == s.nq
            && self.next_qvel.len() == s.nv
            && self.next_act.len() == s.na;
        if ok {
            Ok(())
        } else {
            Err(SimError::ModelMismatch(format!(
                "linearization buffers are nx={} nu={} nr={}, the model and residual need \
                 nx={} nu={} nr={nr} (make them with Linearization::new)",
                self.nx,
                self.nu,
                self.nr,
                s.nx(),
                s.nu
            )))
        }
    }
}

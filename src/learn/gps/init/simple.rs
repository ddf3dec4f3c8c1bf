//! The starting controllers that need no demonstration: [`init_lqr`] (LQR of a guessed double
//! integrator holding the start state) and [`init_pd`] (a PD servo to it), cbfinn/gps's
//! `init_lqr` and `init_pd`, both in the affine form of the one controller type.

use nalgebra::{DMatrix, DVector};

use crate::control::dynamics::LinearGaussianDynamics;
use crate::control::lqg_kl::{self, LqgKlError, QuadraticCost};
use crate::control::tvlg::{LinearGaussianController, Shape};

/// Settings of [`init_lqr`] (cbfinn/gps's `INIT_LG_LQR` defaults).
#[derive(Debug, Clone, PartialEq)]
pub struct InitLqrSettings {
    /// The controller's variance scale: the cost is divided by it (default 1).
    pub init_var: f64,
    /// Weight on the joint positions (default 1).
    pub stiffness: f64,
    /// Weight on the velocities relative to the positions (default 0.5).
    pub stiffness_vel: f64,
    /// Weight of the last step's cost (default 1; the peg examples 50).
    pub final_weight: f64,
    /// Per-joint gain of the guessed double integrator (default: ones).
    pub gains: Option<Vec<f64>>,
    /// Control period of the guessed dynamics (seconds).
    pub dt: f64,
}

impl InitLqrSettings {
    /// The defaults at control period `dt`.
    pub fn new(dt: f64) -> InitLqrSettings {
        InitLqrSettings {
            init_var: 1.0,
            stiffness: 1.0,
            stiffness_vel: 0.5,
            final_weight: 1.0,
            gains: None,
            dt,
        }
    }
}

/// `init_lqr`: a controller that holds `x0` with about `init_var` of action variance, from
/// the LQR of a guessed double integrator (the first du state entries are joint positions, the
/// next du their velocities; other entries map to zero) and a cost centred at x0.
///
/// Errors: [`LqgKlError::Settings`] for dx < 2 du, a non-positive dt or variance, gains of the
/// wrong length, a start state that is not the shape's; as [`lqg_kl::lqr`].
pub fn init_lqr(
    shape: &Shape,
    x0: &[f64],
    steps: usize,
    settings: &InitLqrSettings,
) -> Result<LinearGaussianController, LqgKlError> {
    let (dx, du) = (x0.len(), shape.nu);
    check_shape(shape, dx)?;
    let s = settings;
    if dx < 2 * du || du == 0 || steps == 0 {
        return Err(LqgKlError::Settings(format!(
            "init_lqr needs a state of positions then velocities for each of the {du} actions \
             (dx {dx} ≥ 2·du) and at least one step ({steps})"
        )));
    }
    if !(s.dt.is_finite() && s.dt > 0.0 && s.init_var.is_finite() && s.init_var > 0.0) {
        return Err(LqgKlError::Settings(format!(
            "dt {} and init_var {} must be finite and > 0",
            s.dt, s.init_var
        )));
    }
    let gains = s.gains.clone().unwrap_or_else(|| vec![1.0; du]);
    if gains.len() != du {
        return Err(LqgKlError::Settings(format!(
            "{} gains for {du} actions",
            gains.len()
        )));
    }
    let dt = s.dt;
    let mut f = DMatrix::zeros(dx, dx + du);
    for j in 0..du {
        f[(j, j)] = 1.0;
        f[(j, du + j)] = dt;
        f[(j, dx + j)] = dt * dt * gains[j];
        f[(du + j, du + j)] = 1.0;
        f[(du + j, dx + j)] = dt * gains[j];
    }
    let dynamics = LinearGaussianDynamics::time_invariant(
        &f,
        &DMatrix::zeros(dx, dx),
        DVector::from_column_slice(x0),
        DMatrix::zeros(dx, dx),
        steps,
    );
    let mut diag = DVector::zeros(dx + du);
    for j in 0..du {
        diag[j] = s.stiffness;
        diag[du + j] = s.stiffness * s.stiffness_vel;
        diag[dx + j] = 1.0;
    }
    let h = DMatrix::from_diagonal(&diag) / s.init_var;
    let mut centre = DVector::zeros(dx + du);
    centre.rows_mut(0, dx).copy_from_slice(x0);
    let cost = QuadraticCost {
        hessian: (0..steps)
            .map(|t| {
                if t + 1 == steps {
                    &h * s.final_weight
                } else {
                    h.clone()
                }
            })
            .collect(),
        gradient: (0..steps)
            .map(|t| {
                let w = if t + 1 == steps { s.final_weight } else { 1.0 };
                -(&h * &centre) * w
            })
            .collect(),
        constant: vec![0.0; steps],
    };
    lqg_kl::lqr(&dynamics, &cost, shape)
}

/// `init_pd`: K_t = −pos_gain [I, vel_mult I, 0] on the first du positions and velocities,
/// k_t = −K_t x0 (it servoes to x0), Σ_t = init_var I (cbfinn/gps defaults: pos_gain 10,
/// vel_mult 0.01, init_var 10).
///
/// Errors: [`LqgKlError::Settings`] for dx < 2 du or a non-positive variance.
pub fn init_pd(
    shape: &Shape,
    x0: &[f64],
    steps: usize,
    pos_gain: f64,
    vel_mult: f64,
    init_var: f64,
) -> Result<LinearGaussianController, LqgKlError> {
    let (dx, du) = (x0.len(), shape.nu);
    check_shape(shape, dx)?;
    if dx < 2 * du || du == 0 || !(init_var.is_finite() && init_var > 0.0) {
        return Err(LqgKlError::Settings(format!(
            "init_pd needs dx {dx} ≥ 2·du {du} > 0 and init_var {init_var} > 0"
        )));
    }
    let mut k = DMatrix::zeros(du, dx);
    for j in 0..du {
        k[(j, j)] = -pos_gain;
        k[(j, du + j)] = -pos_gain * vel_mult;
    }
    let bias = -(&k * DVector::from_column_slice(x0));
    LinearGaussianController::affine(
        shape,
        &vec![k; steps],
        &vec![bias; steps],
        &vec![DMatrix::identity(du, du) * init_var; steps],
    )
    .map_err(|e| LqgKlError::Dimension(e.to_string()))
}

/// A state of `dx` values must be the shape's tangent state.
fn check_shape(shape: &Shape, dx: usize) -> Result<(), LqgKlError> {
    if shape.nx() == dx {
        Ok(())
    } else {
        Err(LqgKlError::Dimension(format!(
            "a start state of {dx} values for controllers of {} (2·nv + na)",
            shape.nx()
        )))
    }
}

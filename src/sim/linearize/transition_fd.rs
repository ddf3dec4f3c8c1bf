//! A safe wrapper of MuJoCo's `mjd_transitionFD`.

use mujoco_sys as ffi;

use crate::sim::data::Data;
use crate::sim::error::{SimError, SimResult};
use crate::sim::model::Model;

/// Output of [`transition_fd`]: the Jacobians of one `mj_step` in tangent space, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct TransitionMatrices {
    /// Tangent-state dimension `2·nv + na`.
    pub nx: usize,
    /// Control dimension.
    pub nu: usize,
    /// Sensor dimension (`nsensordata`).
    pub ns: usize,
    /// `∂x'/∂x`, nx × nx.
    pub a: Vec<f64>,
    /// `∂x'/∂u`, nx × nu.
    pub b: Vec<f64>,
    /// `∂sensor/∂x`, ns × nx (only if requested). MuJoCo 2.2.2's header comment swaps the
    /// shapes of C and D; these are the true ones.
    pub c: Option<Vec<f64>>,
    /// `∂sensor/∂u`, ns × nu (only if requested).
    pub d: Option<Vec<f64>>,
}

impl TransitionMatrices {
    /// Zeroed buffers for `model`; `sensors` also requests C and D.
    pub fn new(model: &Model, sensors: bool) -> TransitionMatrices {
        let s = model.sizes();
        let nx = s.nx();
        let ns = s.nsensordata;
        TransitionMatrices {
            nx,
            nu: s.nu,
            ns,
            a: vec![0.0; nx * nx],
            b: vec![0.0; nx * s.nu],
            c: sensors.then(|| vec![0.0; ns * nx]),
            d: sensors.then(|| vec![0.0; ns * s.nu]),
        }
    }
}

/// Linearizes one `mj_step` at the state in `data` with MuJoCo's `mjd_transitionFD`.
///
/// MuJoCo 2.2.2 leaves `data.time` advanced after the call (fixed upstream in 2.3.2); this
/// wrapper restores it. It always evaluates sensors, and accepts the RK4 integrator.
///
/// Errors: [`SimError::InvalidArgument`] for `eps <= 0`; [`SimError::ModelMismatch`] for buffers
/// of another model; [`SimError::Engine`] for an engine error (e.g. "Stack overflow" with a
/// small `nstack`; `data` then needs [`Data::reset`]); [`SimError::Unstable`].
pub fn transition_fd(
    model: &Model,
    data: &mut Data,
    eps: f64,
    centered: bool,
    out: &mut TransitionMatrices,
) -> SimResult<()> {
    data.ensure_ready(model)?;
    if !(eps.is_finite() && eps > 0.0) {
        return Err(SimError::InvalidArgument(format!(
            "eps must be positive and finite, got {eps}"
        )));
    }
    let s = model.sizes();
    let nx = s.nx();
    let shape_ok = out.nx == nx
        && out.nu == s.nu
        && out.ns == s.nsensordata
        && out.a.len() == nx * nx
        && out.b.len() == nx * s.nu
        && out.c.as_ref().is_none_or(|c| c.len() == s.nsensordata * nx)
        && out
            .d
            .as_ref()
            .is_none_or(|d| d.len() == s.nsensordata * s.nu);
    if !shape_ok {
        return Err(SimError::ModelMismatch(format!(
            "transition matrices are for nx={} nu={} ns={}, the model has nx={nx} nu={} ns={}",
            out.nx, out.nu, out.ns, s.nu, s.nsensordata
        )));
    }
    let time = data.time();
    let c = out
        .c
        .as_mut()
        .map_or(std::ptr::null_mut(), |c| c.as_mut_ptr());
    let d = out
        .d
        .as_mut()
        .map_or(std::ptr::null_mut(), |d| d.as_mut_ptr());
    // SAFETY: model and data match (checked); A, B, C, D have the lengths mjd_transitionFD
    // writes (checked above), C and D may be NULL.
    let code = unsafe {
        ffi::apx_transition_fd(
            model.raw(),
            data.raw_mut(),
            eps,
            centered as u8,
            out.a.as_mut_ptr(),
            out.b.as_mut_ptr(),
            c,
            d,
        )
    };
    data.set_time(time);
    data.after_call(code, "mjd_transitionFD", time)
}

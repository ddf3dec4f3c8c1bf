//! Raw FFI loops, the reference for our benchmarks ("how fast is MuJoCo itself here").

use mujoco_sys as ffi;

use super::data::Data;
use super::error::SimResult;
use super::model::Model;

/// Calls `mj_step` directly through the FFI `steps` times (no shim, no checks), writing
/// `ctrl_at(step, ctrl)` into the controls before each step: the raw engine rate our
/// [`Data::step`] is measured against. Errors: [`crate::sim::SimError::ModelMismatch`] only; an
/// engine error inside this loop aborts the process, as it would in C.
pub fn raw_step_loop(
    model: &Model,
    data: &mut Data,
    steps: usize,
    mut ctrl_at: impl FnMut(usize, &mut [f64]),
) -> SimResult<()> {
    data.check_model(model)?;
    for t in 0..steps {
        ctrl_at(t, data.ctrl_mut());
        // SAFETY: model and data match (checked above); an engine error here reaches the shim's
        // handler, which aborts outside a trap (documented).
        unsafe { ffi::mj_step(model.raw(), data.raw_mut()) };
    }
    Ok(())
}

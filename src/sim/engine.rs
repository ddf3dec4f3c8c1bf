//! The bridge to the C shim: one-time handler installation, the version guard, and turning the
//! shim's return codes into [`SimError`]s.

use std::ffi::CStr;
use std::sync::OnceLock;

use mujoco_sys as ffi;

use super::error::{SimError, SimResult};

static INIT: OnceLock<SimResult<()>> = OnceLock::new();

/// Whether the constraint solver always takes a step from its warm start, however close that
/// is to the solution: MuJoCo 2.2.2's Newton line search always tries one Newton step, so a
/// perturbed run of a finite-difference sweep may start from the unperturbed run's solution.
/// MuJoCo 4.0.1 returns such a warm start unchanged (0 iterations when the gradient there is
/// below its tolerance), which would zero the constraint part of the derivatives: its sweep
/// starts every run from the knot's warm start, as `mjd_transitionFD` does.
pub(crate) const SOLVER_STEPS_FROM_WARM_START: bool = ffi::mjVERSION_HEADER < 4_000_000;

/// Installs the shim's `mju_user_error` / `mju_user_warning` handlers (once per process) and
/// checks that the MuJoCo library loaded at run time matches the header the bindings were
/// generated from. Every constructor of this layer calls it first.
pub(crate) fn ensure_initialized() -> SimResult<()> {
    INIT.get_or_init(|| {
        // SAFETY: mj_version has no preconditions.
        let library = unsafe { ffi::mj_version() };
        if library as u32 != ffi::mjVERSION_HEADER {
            return Err(SimError::VersionMismatch {
                library,
                header: ffi::mjVERSION_HEADER,
            });
        }
        // SAFETY: installs two C function pointers into MuJoCo's process-global handler slots;
        // nothing else in this process writes them (the -sys crate documents that the shim owns
        // them), and OnceLock makes this run once.
        unsafe { ffi::apx_install_handlers() };
        Ok(())
    })
    .clone()
}

/// The message of the last engine error trapped on this thread.
pub(crate) fn last_error_message() -> String {
    // SAFETY: apx_last_error returns a pointer to a NUL-terminated thread-local buffer that
    // lives as long as the thread; we copy it out immediately.
    unsafe { CStr::from_ptr(ffi::apx_last_error()) }
        .to_string_lossy()
        .trim()
        .to_string()
}

/// Converts a shim return code into a result, reading the trapped message on failure.
pub(crate) fn check(code: std::os::raw::c_int, call: &'static str) -> SimResult<()> {
    if code == ffi::APX_OK as std::os::raw::c_int {
        Ok(())
    } else {
        Err(SimError::Engine {
            call,
            message: last_error_message(),
        })
    }
}

/// Forwards the text of engine warnings raised on this thread since `seen` to `tracing`, and
/// returns the new count.
pub(crate) fn forward_warnings(seen: u64) -> u64 {
    // SAFETY: reads a thread-local counter of the shim.
    let count = unsafe { ffi::apx_warning_count() } as u64;
    if count != seen {
        // SAFETY: as in last_error_message: a NUL-terminated thread-local buffer, copied at once.
        let text = unsafe { CStr::from_ptr(ffi::apx_last_warning()) }.to_string_lossy();
        tracing::warn!(target: "mujoco", "{}", text.trim());
    }
    count
}

/// The number of engine warnings seen on this thread so far.
pub(crate) fn warning_count() -> u64 {
    // SAFETY: reads a thread-local counter of the shim.
    unsafe { ffi::apx_warning_count() as u64 }
}

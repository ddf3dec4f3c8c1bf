//! `Data`: the simulation state and scratch memory of one simulation (`mjData`), and stepping.

use std::ptr::NonNull;

use mujoco_sys as ffi;

use super::engine;
use super::error::{SimError, SimResult, Warning};
#[cfg(feature = "mujoco4")]
use super::model::Flag;
use super::model::{Model, Sizes, check_finite, check_len, raw_slice, raw_slice_mut};
use super::object::ObjectKind;

/// The simulation state and workspace of one simulation of a [`Model`].
///
/// A `Data` belongs to one thread at a time (`Send`, not `Sync`). It does not borrow its model:
/// like MuJoCo's own API, every call that runs the engine takes the `&Model` explicitly, so a
/// task can own both a model copy (which it edits between episodes) and a `Data`. Each call checks
/// that the model has the dimensions this `Data` was made for ([`SimError::ModelMismatch`]).
///
/// Failure modes, never silent:
/// - an engine error (`mju_error`, e.g. "Stack overflow") returns [`SimError::Engine`]; after it
///   the `Data` refuses further engine calls ([`SimError::NeedsReset`]) until [`Data::reset`];
/// - a NaN / huge value in qpos, qvel, qacc or ctrl makes MuJoCo reset the state; the step returns
///   [`SimError::Unstable`] (every time, whatever the engine's warning counter says, with the
///   time at which the failing call began), and the `Data` refuses to step again
///   ([`SimError::NeedsReset`]) until it is reset or a full state is restored;
/// - a full contact or constraint buffer is counted in [`Data::warning_count`] (and logged through
///   `tracing` the first time); physics continues without the dropped contacts.
pub struct Data {
    ptr: NonNull<ffi::mjData>,
    sizes: Sizes,
    warmstart_scratch: Vec<f64>,
    broken: Option<String>,
    /// Set by a bad-state warning: the state was reset by the engine, so stepping on would
    /// silently continue from another state. Cleared by a reset or a restored state.
    unstable: Option<String>,
    /// Per [`Warning::ALL`] kind since the last reset: for the bad-state kinds, how many
    /// instabilities were reported (the engine's counters are cleared after each); for the
    /// others, the engine's counter when last read (a change is logged once).
    warnings_seen: [i32; 8],
    shim_warnings: u64,
}

// SAFETY: an mjData is plain memory owned by this value; moving it to another thread is fine.
// It is not Sync: all mutation goes through &mut self.
unsafe impl Send for Data {}

/// One detected contact (a view of `mjContact`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Signed distance between the geoms (m); negative means penetration.
    pub dist: f64,
    /// Contact point, midway between the geoms, in world coordinates (m).
    pub pos: [f64; 3],
    /// Contact normal (unit vector, world coordinates), pointing from geom1 to geom2.
    pub normal: [f64; 3],
    /// Index of the first geom.
    pub geom1: usize,
    /// Index of the second geom.
    pub geom2: usize,
    /// Dimensionality of the contact space: 1 (frictionless), 3, 4 or 6.
    pub dim: usize,
}

macro_rules! data_arrays {
    ($($(#[$doc:meta])* $get:ident, $get_mut:ident, $field:ident, |$s:ident| $len:expr;)*) => {
        impl Data {
            $(
                $(#[$doc])*
                pub fn $get(&self) -> &[f64] {
                    let $s = &self.sizes;
                    // SAFETY: MuJoCo allocated this array with this length for a model of these
                    // sizes; it lives as long as self and &self forbids mutation.
                    unsafe { raw_slice(self.d().$field, $len) }
                }

                /// Mutable view of the same array.
                pub fn $get_mut(&mut self) -> &mut [f64] {
                    let $s = self.sizes;
                    // SAFETY: as above, and &mut self gives exclusive access.
                    unsafe { raw_slice_mut(self.d_mut().$field, $len) }
                }
            )*
        }
    };
}

data_arrays! {
    /// Generalized coordinates (nq): hinge angles (rad), slide positions (m), free/ball joint
    /// positions and unit quaternions (w, x, y, z).
    qpos, qpos_mut, qpos, |s| s.nq;
    /// Generalized velocities (nv): rad/s, m/s.
    qvel, qvel_mut, qvel, |s| s.nv;
    /// Actuator activations (na).
    act, act_mut, act, |s| s.na;
    /// Actuator controls (nu), as commanded: MuJoCo 2.2.2 clamps `ctrllimited` controls inside
    /// the step without writing the clamped value back.
    ctrl, ctrl_mut, ctrl, |s| s.nu;
    /// Generalized accelerations of the last forward pass (nv).
    qacc, qacc_mut, qacc, |s| s.nv;
    /// The constraint solver's warm start (nv); part of the state for bit-exact replays.
    qacc_warmstart, qacc_warmstart_mut, qacc_warmstart, |s| s.nv;
    /// Applied generalized forces (nv): N or N·m.
    qfrc_applied, qfrc_applied_mut, qfrc_applied, |s| s.nv;
    /// Applied Cartesian force and torque per body (nbody × 6, world frame): N, N·m.
    xfrc_applied, xfrc_applied_mut, xfrc_applied, |s| 6 * s.nbody;
    /// Positions of mocap bodies (nmocap × 3, m).
    mocap_pos, mocap_pos_mut, mocap_pos, |s| 3 * s.nmocap;
    /// Orientations of mocap bodies (nmocap × 4, unit quaternions).
    mocap_quat, mocap_quat_mut, mocap_quat, |s| 4 * s.nmocap;
    /// User data (nuserdata), never touched by the engine.
    userdata, userdata_mut, userdata, |s| s.nuserdata;
    /// Sensor values (nsensordata), as of the last forward pass.
    sensordata, sensordata_mut, sensordata, |s| s.nsensordata;
    /// Body frame positions in world coordinates (nbody × 3, m), as of the last forward pass.
    xpos, xpos_mut, xpos, |s| 3 * s.nbody;
    /// Body frame orientations (nbody × 4, unit quaternions), as of the last forward pass.
    xquat, xquat_mut, xquat, |s| 4 * s.nbody;
    /// Site positions in world coordinates (nsite × 3, m), as of the last forward pass.
    site_xpos, site_xpos_mut, site_xpos, |s| 3 * s.nsite;
    /// Site orientations as row-major rotation matrices (nsite × 9), as of the last forward pass.
    site_xmat, site_xmat_mut, site_xmat, |s| 9 * s.nsite;
    /// Geom positions in world coordinates (ngeom × 3, m), as of the last forward pass.
    geom_xpos, geom_xpos_mut, geom_xpos, |s| 3 * s.ngeom;
    /// Actuator forces (nu), as of the last forward pass.
    actuator_force, actuator_force_mut, actuator_force, |s| s.nu;
}

/// Calls around each substep of [`Data::step_observed_with`]: the finite-difference sweep sets
/// warm starts and reads constraint rows there. `()` does nothing (a plain step).
pub(crate) trait SubstepHooks {
    /// Before substep `substep` (0-based).
    fn before(&mut self, _substep: usize, _data: &mut Data) {}
    /// After substep `substep`: `data` holds its integrated state and the stage results of its
    /// last forward pass (contacts, constraint rows, the solver's `qacc` as the warm start).
    fn after(&mut self, _substep: usize, _model: &Model, _data: &Data) {}
}

impl SubstepHooks for () {}

impl Data {
    /// Makes a `Data` for `model` (`mj_makeData`), in the model's default state.
    ///
    /// Errors: [`SimError::Engine`] if MuJoCo cannot allocate it (for example a huge `nstack`).
    pub fn new(model: &Model) -> SimResult<Data> {
        engine::ensure_initialized()?;
        let mut out = std::ptr::null_mut();
        // SAFETY: model.raw() is valid; the shim writes the new pointer into `out`.
        engine::check(
            unsafe { ffi::apx_make_data(model.raw(), &mut out) },
            "mj_makeData",
        )?;
        let ptr = NonNull::new(out).ok_or_else(|| SimError::Engine {
            call: "mj_makeData",
            message: "allocation failed".to_string(),
        })?;
        let sizes = model.sizes();
        Ok(Data {
            ptr,
            warmstart_scratch: vec![0.0; sizes.nv],
            sizes,
            broken: None,
            unstable: None,
            warnings_seen: [0; 8],
            shim_warnings: engine::warning_count(),
        })
    }

    /// A deep copy (`mj_copyData`) for the same model. Errors: [`SimError::ModelMismatch`],
    /// [`SimError::Engine`].
    pub fn try_clone(&self, model: &Model) -> SimResult<Data> {
        self.check_model(model)?;
        let mut copy = Data::new(model)?;
        // SAFETY: both Data were made for models of identical sizes (checked), so their buffers
        // have the same layout.
        engine::check(
            unsafe { ffi::apx_copy_data(copy.ptr.as_ptr(), model.raw(), self.ptr.as_ptr()) },
            "mj_copyData",
        )?;
        copy.broken = self.broken.clone();
        copy.unstable = self.unstable.clone();
        copy.warnings_seen = self.warnings_seen;
        Ok(copy)
    }

    fn d(&self) -> &ffi::mjData {
        // SAFETY: valid pointer owned by self; &self forbids concurrent mutation.
        unsafe { self.ptr.as_ref() }
    }

    fn d_mut(&mut self) -> &mut ffi::mjData {
        // SAFETY: valid pointer owned by self; &mut self is exclusive.
        unsafe { self.ptr.as_mut() }
    }

    pub(crate) fn raw_mut(&mut self) -> *mut ffi::mjData {
        self.ptr.as_ptr()
    }

    pub(crate) fn raw(&self) -> *const ffi::mjData {
        self.ptr.as_ptr()
    }

    /// The dimensions of the model this `Data` was made for.
    pub fn sizes(&self) -> &Sizes {
        &self.sizes
    }

    /// Checks that `model` has the dimensions this `Data` was made for.
    pub fn check_model(&self, model: &Model) -> SimResult<()> {
        let sizes = model.sizes();
        if sizes == self.sizes {
            Ok(())
        } else {
            Err(SimError::ModelMismatch(format!(
                "this Data was made for a model with nq={} nv={} nu={} nbody={} ..., \
                 but {} has nq={} nv={} nu={} nbody={} ...",
                self.sizes.nq,
                self.sizes.nv,
                self.sizes.nu,
                self.sizes.nbody,
                model.source(),
                sizes.nq,
                sizes.nv,
                sizes.nu,
                sizes.nbody
            )))
        }
    }

    fn ready(&self, model: &Model) -> SimResult<()> {
        if let Some(message) = self.broken.as_ref().or(self.unstable.as_ref()) {
            return Err(SimError::NeedsReset {
                message: message.clone(),
            });
        }
        self.check_model(model)
    }

    /// Whether a full state may be restored: after an engine error only a reset helps; after
    /// an instability a restored state is a fresh start.
    pub(crate) fn ensure_restorable(&self, model: &Model) -> SimResult<()> {
        if let Some(message) = &self.broken {
            return Err(SimError::NeedsReset {
                message: message.clone(),
            });
        }
        self.check_model(model)
    }

    /// Forgets an instability (a full state was restored).
    pub(crate) fn clear_unstable(&mut self) {
        self.unstable = None;
    }

    /// Simulation time (s).
    pub fn time(&self) -> f64 {
        self.d().time
    }

    /// Sets the simulation time (s).
    pub fn set_time(&mut self, time: f64) {
        self.d_mut().time = time;
    }

    /// Writes the controls. Errors: [`SimError::Dimension`] unless `ctrl.len() == nu`;
    /// [`SimError::NonFinite`] for a NaN or infinite entry (nothing is written then).
    pub fn set_ctrl(&mut self, ctrl: &[f64]) -> SimResult<()> {
        check_len("ctrl", self.sizes.nu, ctrl.len())?;
        check_finite("ctrl", ctrl)?;
        self.ctrl_mut().copy_from_slice(ctrl);
        Ok(())
    }

    /// Number of contacts found by the last forward pass.
    pub fn ncon(&self) -> usize {
        self.d().ncon.max(0) as usize
    }

    /// The contacts found by the last forward pass.
    pub fn contacts(&self) -> impl ExactSizeIterator<Item = Contact> + '_ {
        // SAFETY: MuJoCo keeps `ncon` valid entries at `contact` (ncon <= nconmax).
        let raw = unsafe { raw_slice(self.d().contact, self.ncon()) };
        raw.iter().map(|c| Contact {
            dist: c.dist,
            pos: c.pos,
            normal: [c.frame[0], c.frame[1], c.frame[2]],
            geom1: c.geom1.max(0) as usize,
            geom2: c.geom2.max(0) as usize,
            dim: c.dim.max(0) as usize,
        })
    }

    /// Position of body `index` in world coordinates (m), as of the last forward pass.
    /// Errors: [`SimError::IndexOutOfRange`].
    pub fn body_xpos(&self, index: usize) -> SimResult<[f64; 3]> {
        row3(self.xpos(), ObjectKind::Body, index)
    }

    /// Position of site `index` in world coordinates (m), as of the last forward pass.
    /// Errors: [`SimError::IndexOutOfRange`].
    pub fn site_pos(&self, index: usize) -> SimResult<[f64; 3]> {
        row3(self.site_xpos(), ObjectKind::Site, index)
    }

    /// The values of sensor `index` (see [`Model::sensor_range`]).
    pub fn sensor<'a>(&'a self, model: &Model, index: usize) -> SimResult<&'a [f64]> {
        self.check_model(model)?;
        Ok(&self.sensordata()[model.sensor_range(index)?])
    }

    /// How many times the engine raised warning `kind` since the last reset (for the
    /// bad-state kinds: how many steps this `Data` reported as [`SimError::Unstable`]).
    pub fn warning_count(&self, kind: Warning) -> usize {
        let i = Warning::ALL.iter().position(|k| *k == kind).expect("known");
        if kind.is_instability() {
            self.warnings_seen[i].max(0) as usize
        } else {
            self.warning_numbers()[i].max(0) as usize
        }
    }

    /// The engine's warning counters in [`Warning::ALL`] order (the shim maps the engines'
    /// different `mjtWarning` enums onto it).
    fn warning_numbers(&self) -> [i32; 8] {
        let mut out = [0i32; 8];
        // SAFETY: the shim reads d->warning and writes 8 ints.
        unsafe { ffi::apx_data_warnings(self.ptr.as_ptr(), out.as_mut_ptr()) };
        out
    }

    /// The largest number of contacts seen since the last reset, against the buffer size
    /// `nconmax`.
    pub fn max_contacts_used(&self) -> usize {
        self.d().maxuse_con.max(0) as usize
    }

    /// Engine errors and new warnings after an engine call.
    ///
    /// A bad-state warning (MuJoCo reset the state) is reported whatever its count, with
    /// `time_before` (the simulation time when the call began: the engine's reset has zeroed the
    /// time since); its counter is then cleared, so the next one is seen too, and the `Data`
    /// refuses to step until it is reset or a state is restored.
    pub(crate) fn after_call(
        &mut self,
        code: std::os::raw::c_int,
        call: &'static str,
        time_before: f64,
    ) -> SimResult<()> {
        if let Err(e) = engine::check(code, call) {
            if let SimError::Engine { message, .. } = &e {
                self.broken = Some(message.clone());
            }
            return Err(e);
        }
        let mut unstable = None;
        let numbers = self.warning_numbers();
        for (i, kind) in Warning::ALL.iter().enumerate() {
            let number = numbers[i];
            if kind.is_instability() {
                if number != 0 {
                    unstable.get_or_insert(*kind);
                    self.warnings_seen[i] = self.warnings_seen[i].saturating_add(1);
                }
            } else if number != self.warnings_seen[i] {
                if self.warnings_seen[i] == 0 {
                    tracing::warn!(target: "mujoco", "{kind} at time {}", self.time());
                }
                self.warnings_seen[i] = number;
            }
        }
        self.shim_warnings = engine::forward_warnings(self.shim_warnings);
        match unstable {
            Some(warning) => {
                // SAFETY: the shim writes four counters of this Data's warning array.
                unsafe { ffi::apx_data_clear_instability(self.ptr.as_ptr()) };
                let error = SimError::Unstable {
                    time: time_before,
                    warning,
                };
                self.unstable = Some(error.to_string());
                Err(error)
            }
            None => Ok(()),
        }
    }

    fn check_ctrl_finite(&self) -> SimResult<()> {
        check_finite("ctrl", self.ctrl())
    }

    /// Advances the simulation by one timestep (`mj_step`) with the controls in [`Data::ctrl`].
    ///
    /// Errors: [`SimError::NonFinite`] for a NaN control (nothing is stepped);
    /// [`SimError::Unstable`]; [`SimError::Engine`]; [`SimError::NeedsReset`];
    /// [`SimError::ModelMismatch`].
    pub fn step(&mut self, model: &Model) -> SimResult<()> {
        self.ready(model)?;
        self.check_ctrl_finite()?;
        let time_before = self.time();
        // SAFETY: model and data are valid and of matching sizes (checked in ready()).
        let code = unsafe { ffi::apx_step(model.raw(), self.raw_mut()) };
        self.after_call(code, "mj_step", time_before)
    }

    /// Advances the simulation by `substeps` timesteps holding the current controls: one control
    /// period. Stops at the first unstable substep. Errors: as [`Data::step`], and
    /// [`SimError::InvalidArgument`] for 0 substeps.
    pub fn step_n(&mut self, model: &Model, substeps: usize) -> SimResult<()> {
        self.ready(model)?;
        self.check_ctrl_finite()?;
        let n = i32::try_from(substeps)
            .ok()
            .filter(|n| *n > 0)
            .ok_or_else(|| SimError::InvalidArgument(format!("substeps = {substeps}")))?;
        let time_before = self.time();
        // SAFETY: as in step().
        let code = unsafe { ffi::apx_step_n(model.raw(), self.raw_mut(), n) };
        self.after_call(code, "mj_step", time_before)
    }

    /// One control step: writes `ctrl` (checked as in [`Data::set_ctrl`]) and advances
    /// `substeps` timesteps (the frame skip). Errors: as [`Data::set_ctrl`] and [`Data::step_n`].
    pub fn control_step(&mut self, model: &Model, ctrl: &[f64], substeps: usize) -> SimResult<()> {
        self.set_ctrl(ctrl)?;
        self.step_n(model, substeps)
    }

    /// One control step like [`Data::control_step`], calling `observe(model, data)` once, at
    /// the point where the forward dynamics of the knot state under `ctrl` are complete
    /// (kinematics, contacts, sensors, `qacc` and actuator forces current; nothing integrated
    /// yet). This is where costs `r(x, u)` are read: the finite-difference sweep reads its
    /// residuals at the same point, so rollouts and linearizations agree. The trajectory is
    /// bit-identical to `control_step`.
    ///
    /// Errors: as [`Data::control_step`].
    pub fn control_step_observed(
        &mut self,
        model: &Model,
        ctrl: &[f64],
        substeps: usize,
        observe: impl FnOnce(&Model, &Data),
    ) -> SimResult<()> {
        self.set_ctrl(ctrl)?;
        self.ready(model)?;
        if substeps == 0 || substeps > i32::MAX as usize {
            return Err(SimError::InvalidArgument(format!("substeps = {substeps}")));
        }
        self.step_observed_with(
            model,
            ffi::mjSTAGE_NONE,
            false,
            substeps,
            Some(observe),
            &mut (),
        )
    }

    /// `substeps` steps, the first split at the end of its forward dynamics (skipping stages
    /// below `skip_stage`, which is only valid when the Data's stage results are those of the
    /// current state) with `observe` called there, and `hooks` called around every substep.
    /// Integrators whose step cannot be split get an extra forward pass for `observe` instead
    /// (the warm start is put back, so the trajectory is unchanged). The caller has checked
    /// model, controls and `substeps`.
    pub(crate) fn step_observed_with<F: FnOnce(&Model, &Data)>(
        &mut self,
        model: &Model,
        skip_stage: u32,
        skip_sensors: bool,
        substeps: usize,
        observe: Option<F>,
        hooks: &mut dyn SubstepHooks,
    ) -> SimResult<()> {
        hooks.before(0, self);
        if model.step_split_supported() {
            self.step_begin(model, skip_stage, skip_sensors)?;
            if let Some(observe) = observe {
                observe(model, self);
            }
            self.step_finish(model)?;
        } else {
            if let Some(observe) = observe {
                let mut saved = std::mem::take(&mut self.warmstart_scratch);
                saved.copy_from_slice(self.qacc_warmstart());
                let result = self.step_begin(model, ffi::mjSTAGE_NONE, skip_sensors);
                if result.is_ok() {
                    observe(model, self);
                    self.qacc_warmstart_mut().copy_from_slice(&saved);
                }
                self.warmstart_scratch = saved;
                result?;
            }
            self.step_n_unchecked(model, 1)?;
        }
        hooks.after(0, model, self);
        for substep in 1..substeps {
            hooks.before(substep, self);
            self.step_n_unchecked(model, 1)?;
            hooks.after(substep, model, self);
        }
        Ok(())
    }

    /// The kinematics alone (`mj_kinematics`, `mj_comPos`) for the current qpos, for
    /// [`Residual::kinematic`](crate::sim::linearize::Residual::kinematic) residuals. The
    /// caller has checked the model.
    pub(crate) fn kinematics_unchecked(&mut self, model: &Model) -> SimResult<()> {
        let time_before = self.time();
        // SAFETY: as in step_begin().
        let code = unsafe { ffi::apx_kinematics(model.raw(), self.raw_mut()) };
        self.after_call(code, "mj_kinematics", time_before)
    }

    /// First half of a step (`mj_step1`): position and velocity stages, before the controls
    /// are set. Only equivalent to [`Data::step`] with the Euler integrator. Errors: as `step`.
    pub fn step1(&mut self, model: &Model) -> SimResult<()> {
        self.ready(model)?;
        let time_before = self.time();
        // SAFETY: as in step().
        let code = unsafe { ffi::apx_step1(model.raw(), self.raw_mut()) };
        self.after_call(code, "mj_step1", time_before)
    }

    /// Second half of a step (`mj_step2`): actuation, acceleration, constraints, integration.
    /// Errors: as `step`.
    pub fn step2(&mut self, model: &Model) -> SimResult<()> {
        self.ready(model)?;
        self.check_ctrl_finite()?;
        let time_before = self.time();
        // SAFETY: as in step().
        let code = unsafe { ffi::apx_step2(model.raw(), self.raw_mut()) };
        self.after_call(code, "mj_step2", time_before)
    }

    /// Forward dynamics without integrating (`mj_forward`): computes kinematics (xpos,
    /// site_xpos, …), contacts, sensors and qacc for the current state. Errors: as `step`.
    pub fn forward(&mut self, model: &Model) -> SimResult<()> {
        self.ready(model)?;
        self.check_ctrl_finite()?;
        let time_before = self.time();
        // SAFETY: as in step().
        let code = unsafe { ffi::apx_forward(model.raw(), self.raw_mut()) };
        self.after_call(code, "mj_forward", time_before)
    }

    /// The first part of a step split at the point where the forward dynamics are complete
    /// (MuJoCo's checks, then `mj_forwardSkip(skip_stage, skip_sensors)`); `step_finish` does
    /// the rest. Used by finite differencing, which reads residuals in between.
    pub(crate) fn step_begin(
        &mut self,
        model: &Model,
        skip_stage: u32,
        skip_sensors: bool,
    ) -> SimResult<()> {
        let time_before = self.time();
        // SAFETY: callers in this module check ready() once per sweep; sizes match.
        let code = unsafe {
            ffi::apx_step_begin(
                model.raw(),
                self.raw_mut(),
                skip_stage as i32,
                skip_sensors as i32,
            )
        };
        self.after_call(code, "mj_step", time_before)
    }

    /// See [`Data::step_begin`]: MuJoCo's acceleration check and the model's integrator.
    pub(crate) fn step_finish(&mut self, model: &Model) -> SimResult<()> {
        let time_before = self.time();
        // SAFETY: as in step_begin().
        let code = unsafe { ffi::apx_step_finish(model.raw(), self.raw_mut()) };
        self.after_call(code, "mj_step", time_before)
    }

    /// Like [`Data::step_n`] without the per-call checks of the model and the controls; for the
    /// finite-difference sweep, which checks them once.
    pub(crate) fn step_n_unchecked(&mut self, model: &Model, substeps: i32) -> SimResult<()> {
        let time_before = self.time();
        // SAFETY: as in step_begin().
        let code = unsafe { ffi::apx_step_n(model.raw(), self.raw_mut(), substeps) };
        self.after_call(code, "mj_step", time_before)
    }

    pub(crate) fn ensure_ready(&self, model: &Model) -> SimResult<()> {
        self.ready(model)
    }

    /// Resets to the model's default state (`mj_resetData`: qpos0, zero velocities, time 0,
    /// zero controls) and clears warnings and any earlier engine error.
    /// Errors: [`SimError::ModelMismatch`], [`SimError::Engine`].
    pub fn reset(&mut self, model: &Model) -> SimResult<()> {
        self.check_model(model)?;
        let time_before = self.time();
        // SAFETY: sizes match (checked); mj_resetData also restores the stack mark that an
        // engine error may have left behind.
        let code = unsafe { ffi::apx_reset_data(model.raw(), self.raw_mut()) };
        self.broken = None;
        self.unstable = None;
        self.warnings_seen = [0; 8];
        self.after_call(code, "mj_resetData", time_before)
    }

    /// Resets to keyframe `key` of the model (`mj_resetDataKeyframe`).
    /// Errors: [`SimError::IndexOutOfRange`], as [`Data::reset`].
    pub fn reset_to_keyframe(&mut self, model: &Model, key: usize) -> SimResult<()> {
        self.check_model(model)?;
        model.check_index(ObjectKind::Keyframe, key)?;
        let time_before = self.time();
        // SAFETY: sizes match and key < nkey.
        let code = unsafe { ffi::apx_reset_data_keyframe(model.raw(), self.raw_mut(), key as i32) };
        self.broken = None;
        self.unstable = None;
        self.warnings_seen = [0; 8];
        self.after_call(code, "mj_resetDataKeyframe", time_before)
    }
}

impl Data {
    /// Copies the engine-specific state (see [`crate::sim::State::extra`]) into `out`:
    /// history, plastic state, plugin state, then equality activation as 0.0 / 1.0.
    pub(crate) fn save_extra_state(&self, out: &mut Vec<f64>) {
        out.clear();
        #[cfg(feature = "mujoco4")]
        {
            let s = self.sizes;
            let d = self.d();
            // SAFETY: MuJoCo allocated these arrays with these lengths for this model layout.
            unsafe {
                out.extend_from_slice(raw_slice(d.history, s.nhistory));
                out.extend_from_slice(raw_slice(d.plastic, s.nplastic));
                out.extend_from_slice(raw_slice(d.plugin_state, s.npluginstate));
                out.extend(
                    raw_slice(d.eq_active, s.neq)
                        .iter()
                        .map(|&b| if b.is_set() { 1.0 } else { 0.0 }),
                );
            }
        }
    }

    /// The inverse of [`Data::save_extra_state`]; `extra` has [`Sizes::nextra`] values.
    pub(crate) fn restore_extra_state(&mut self, extra: &[f64]) {
        #[cfg(feature = "mujoco4")]
        {
            let s = self.sizes;
            let d = self.d_mut();
            let (history, rest) = extra.split_at(s.nhistory);
            let (plastic, rest) = rest.split_at(s.nplastic);
            let (plugin, eq) = rest.split_at(s.npluginstate);
            // SAFETY: as above, and &mut self is exclusive.
            unsafe {
                raw_slice_mut(d.history, s.nhistory).copy_from_slice(history);
                raw_slice_mut(d.plastic, s.nplastic).copy_from_slice(plastic);
                raw_slice_mut(d.plugin_state, s.npluginstate).copy_from_slice(plugin);
                for (dst, v) in raw_slice_mut(d.eq_active, s.neq).iter_mut().zip(eq) {
                    *dst = Flag::from_bool(*v != 0.0);
                }
            }
        }
        #[cfg(not(feature = "mujoco4"))]
        let _ = extra;
    }
}

fn row3(flat: &[f64], kind: ObjectKind, index: usize) -> SimResult<[f64; 3]> {
    flat.get(3 * index..3 * index + 3)
        .map(|r| [r[0], r[1], r[2]])
        .ok_or(SimError::IndexOutOfRange {
            kind,
            index,
            count: flat.len() / 3,
        })
}

impl Drop for Data {
    fn drop(&mut self) {
        // SAFETY: we own the mjData; mj_deleteData needs no model.
        unsafe { ffi::mj_deleteData(self.ptr.as_ptr()) };
    }
}

impl std::fmt::Debug for Data {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Data")
            .field("time", &self.time())
            .field("qpos", &self.qpos())
            .field("qvel", &self.qvel())
            .field("ctrl", &self.ctrl())
            .field("broken", &self.broken)
            .field("unstable", &self.unstable)
            .finish()
    }
}

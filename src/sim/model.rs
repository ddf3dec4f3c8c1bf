//! `Model`: a compiled MuJoCo model (`mjModel`), loaded from MJCF.

use std::ffi::CString;
use std::path::Path;
use std::ptr::NonNull;

use mujoco_sys as ffi;

use super::engine;
use super::error::{SimError, SimResult};
use super::object::ObjectKind;

/// Length of the buffer MuJoCo writes load errors into (100 bytes truncates real messages).
const LOAD_ERROR_LEN: usize = 2000;

/// A compiled MuJoCo model.
///
/// Immutable once shared: `&Model` may be read from many threads at once (`Send + Sync`). The
/// fields a task edits per episode (`body_pos`, `site_pos`, `geom_size`, …) are written through
/// `&mut self` on an owned copy ([`Clone`] is `mj_copyModel`), so each worker that randomizes the
/// model owns its own.
pub struct Model {
    ptr: NonNull<ffi::mjModel>,
    source: String,
}

// SAFETY: an mjModel is plain data that MuJoCo only reads during simulation; mutation goes
// through &mut self only, so sharing &Model across threads cannot race.
unsafe impl Send for Model {}
// SAFETY: see above; MuJoCo documents mjModel as safe to read concurrently.
unsafe impl Sync for Model {}

/// The model's dimensions (`nq`, `nv`, …), as `usize`. Two `Sizes` are equal only if every
/// size field of the engine's model agrees (a private fingerprint covers the engine-specific
/// ones, such as buffer capacities), i.e. if a `Data` made for one fits the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Sizes {
    /// Number of generalized coordinates, the length of `qpos`.
    pub nq: usize,
    /// Number of degrees of freedom, the length of `qvel`.
    pub nv: usize,
    /// Number of actuators, the length of `ctrl`.
    pub nu: usize,
    /// Number of activation states, the length of `act`.
    pub na: usize,
    /// Number of bodies, including the world body 0.
    pub nbody: usize,
    /// Number of joints.
    pub njnt: usize,
    /// Number of geoms.
    pub ngeom: usize,
    /// Number of sites.
    pub nsite: usize,
    /// Number of cameras.
    pub ncam: usize,
    /// Number of lights.
    pub nlight: usize,
    /// Number of meshes.
    pub nmesh: usize,
    /// Number of tendons.
    pub ntendon: usize,
    /// Number of sensors.
    pub nsensor: usize,
    /// Length of `sensordata`.
    pub nsensordata: usize,
    /// Number of mocap bodies.
    pub nmocap: usize,
    /// Length of `userdata`.
    pub nuserdata: usize,
    /// Number of keyframes.
    pub nkey: usize,
    /// Number of equality constraints.
    pub neq: usize,
    /// Length of the engine-specific part of a [`crate::sim::State`] (MuJoCo 4: history,
    /// equality activation, plugin and plastic state; always 0 on 2.2.2).
    pub nextra: usize,
    pub(crate) nhistory: usize,
    pub(crate) nplastic: usize,
    pub(crate) npluginstate: usize,
    layout: u64,
}

impl Sizes {
    /// Dimension of the tangent-space state used by linearization: `2·nv + na`
    /// (position tangent `dq`, then `qvel`, then `act`).
    pub fn nx(&self) -> usize {
        2 * self.nv + self.na
    }
}

/// Numerical integrators (`mjtIntegrator`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Semi-implicit Euler (MuJoCo's default).
    Euler,
    /// Fourth-order Runge-Kutta.
    Rk4,
    /// Implicit in velocity.
    Implicit,
}

/// Type of a joint (`mjtJoint`), with its qpos / qvel widths.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointType {
    /// 3D position + unit quaternion: 7 qpos, 6 dofs.
    Free,
    /// Unit quaternion: 4 qpos, 3 dofs.
    Ball,
    /// Translation along an axis (m): 1 qpos, 1 dof.
    Slide,
    /// Rotation about an axis (rad): 1 qpos, 1 dof.
    Hinge,
}

/// A MuJoCo boolean flag: `mjtByte` (u8) in 2.2.2, `mjtBool` (C bool) in 4.0.
pub(crate) trait Flag: Copy {
    /// Whether the flag is set.
    fn is_set(self) -> bool;
    /// The flag for `value`.
    #[cfg_attr(not(feature = "mujoco4"), allow(dead_code))]
    fn from_bool(value: bool) -> Self;
}

impl Flag for u8 {
    fn is_set(self) -> bool {
        self != 0
    }
    fn from_bool(value: bool) -> Self {
        u8::from(value)
    }
}

impl Flag for bool {
    fn is_set(self) -> bool {
        self
    }
    fn from_bool(value: bool) -> Self {
        value
    }
}

/// A MuJoCo size field (`int` in 2.2.2, `int64` in 4.0) as usize; negative values become 0.
pub(crate) fn size<T: TryInto<usize>>(value: T) -> usize {
    value.try_into().unwrap_or(0)
}

/// # Safety
/// `ptr` must point to `len` valid, initialized `T`s that outlive the returned slice (or `len`
/// must be 0).
pub(crate) unsafe fn raw_slice<'a, T>(ptr: *const T, len: usize) -> &'a [T] {
    if len == 0 || ptr.is_null() {
        &[]
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts(ptr, len) }
    }
}

/// # Safety
/// As [`raw_slice`], and no other reference to the memory may exist while the slice lives.
pub(crate) unsafe fn raw_slice_mut<'a, T>(ptr: *mut T, len: usize) -> &'a mut [T] {
    if len == 0 || ptr.is_null() {
        &mut []
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts_mut(ptr, len) }
    }
}

impl Model {
    /// Loads and compiles an MJCF (or URDF) file. Included files and meshes are found relative
    /// to the file's directory.
    ///
    /// Errors: [`SimError::FileNotFound`] (with the path) when the file cannot be read;
    /// [`SimError::Load`] with MuJoCo's own message when it does not compile (bad XML, unknown
    /// attribute, a `range` without `limited` — MuJoCo 2.2.2 requires explicit `limited` —, a
    /// missing mesh, …).
    pub fn from_xml_path(path: impl AsRef<Path>) -> SimResult<Model> {
        engine::ensure_initialized()?;
        let path = path.as_ref();
        if let Err(e) = std::fs::File::open(path).and_then(|f| f.metadata()) {
            return Err(SimError::FileNotFound {
                path: path.to_path_buf(),
                reason: e.to_string(),
            });
        }
        if path.is_dir() {
            return Err(SimError::FileNotFound {
                path: path.to_path_buf(),
                reason: "is a directory".to_string(),
            });
        }
        let source = path.display().to_string();
        let c_path = CString::new(path.as_os_str().as_encoded_bytes()).map_err(|_| {
            SimError::FileNotFound {
                path: path.to_path_buf(),
                reason: "path contains a NUL byte".to_string(),
            }
        })?;
        Self::load(&c_path, source)
    }

    /// Compiles an MJCF model given as a string. Files it includes or meshes it names are looked
    /// up relative to the current directory.
    ///
    /// Errors: [`SimError::Load`] with MuJoCo's message, or for an empty string.
    pub fn from_xml_str(xml: &str) -> SimResult<Model> {
        engine::ensure_initialized()?;
        let source = "<xml string>".to_string();
        if xml.trim().is_empty() {
            // MuJoCo's virtual file system aborts the process on an empty file.
            return Err(SimError::Load {
                source_name: source,
                message: "the XML string is empty".to_string(),
            });
        }
        let len = i32::try_from(xml.len()).map_err(|_| SimError::Load {
            source_name: source.clone(),
            message: "XML string too large".to_string(),
        })?;
        let mut error = vec![0 as std::os::raw::c_char; LOAD_ERROR_LEN];
        // SAFETY: xml points to len bytes; the error buffer has LOAD_ERROR_LEN bytes, as we tell
        // the shim. Load errors come back through the buffer, never through mju_error.
        let raw = unsafe {
            ffi::apx_load_xml_string(
                xml.as_ptr() as *const std::os::raw::c_char,
                len,
                error.as_mut_ptr(),
                LOAD_ERROR_LEN as i32,
            )
        };
        Self::finish_load(raw, &error, source)
    }

    fn load(path: &std::ffi::CStr, source: String) -> SimResult<Model> {
        let mut error = vec![0 as std::os::raw::c_char; LOAD_ERROR_LEN];
        // SAFETY: path is NUL-terminated; the error buffer has LOAD_ERROR_LEN bytes, as we tell
        // MuJoCo. Load errors are reported through the buffer, never through mju_error (the
        // compiler installs its own thread-local handler).
        let raw = unsafe {
            ffi::mj_loadXML(
                path.as_ptr(),
                std::ptr::null(),
                error.as_mut_ptr(),
                LOAD_ERROR_LEN as i32,
            )
        };
        Self::finish_load(raw, &error, source)
    }

    fn finish_load(
        raw: *mut ffi::mjModel,
        error: &[std::os::raw::c_char],
        source: String,
    ) -> SimResult<Model> {
        let Some(ptr) = NonNull::new(raw) else {
            // SAFETY: MuJoCo NUL-terminates the message within the buffer (zeroed beforehand).
            let message = unsafe { std::ffi::CStr::from_ptr(error.as_ptr()) }
                .to_string_lossy()
                .trim()
                .to_string();
            return Err(SimError::Load {
                source_name: source,
                message: if message.is_empty() {
                    "unknown error".to_string()
                } else {
                    message
                },
            });
        };
        let model = Model { ptr, source };
        model.check_supported()?;
        Ok(model)
    }

    /// Refuses what this layer does not model: actuators with several scalar controls
    /// (MuJoCo 4 distinguishes `nactuator` from `nu`).
    fn check_supported(&self) -> SimResult<()> {
        #[cfg(feature = "mujoco4")]
        if self.m().nactuator != self.m().nu {
            return Err(SimError::Load {
                source_name: self.source.clone(),
                message: format!(
                    "{} actuators drive {} controls; actuators with several controls are not \
                     supported",
                    self.m().nactuator,
                    self.m().nu
                ),
            });
        }
        Ok(())
    }

    /// Where the model came from: the file path, or `<xml string>`.
    pub fn source(&self) -> &str {
        &self.source
    }

    pub(crate) fn raw(&self) -> *const ffi::mjModel {
        self.ptr.as_ptr()
    }

    /// The model, mutably: for fields that change no size (a caller that edits must not
    /// have a Data computing with it at the same time, which `&mut self` ensures).
    pub(crate) fn raw_mut(&mut self) -> *mut ffi::mjModel {
        self.ptr.as_ptr()
    }

    fn m(&self) -> &ffi::mjModel {
        // SAFETY: the pointer is valid and not mutated while &self lives.
        unsafe { self.ptr.as_ref() }
    }

    fn m_mut(&mut self) -> &mut ffi::mjModel {
        // SAFETY: the pointer is valid and &mut self guarantees exclusive access.
        unsafe { self.ptr.as_mut() }
    }

    /// The model's dimensions.
    pub fn sizes(&self) -> Sizes {
        let m = self.m();
        // SAFETY: the shim reads the model's size fields only.
        let layout = unsafe { ffi::apx_model_layout(self.raw()) };
        #[cfg(feature = "mujoco4")]
        let (nhistory, nplastic, npluginstate) =
            (size(m.nhistory), size(m.nplastic), size(m.npluginstate));
        #[cfg(not(feature = "mujoco4"))]
        let (nhistory, nplastic, npluginstate) = (0, 0, 0);
        let neq_extra = if cfg!(feature = "mujoco4") {
            size(m.neq)
        } else {
            0
        };
        Sizes {
            nq: size(m.nq),
            nv: size(m.nv),
            nu: size(m.nu),
            na: size(m.na),
            nbody: size(m.nbody),
            njnt: size(m.njnt),
            ngeom: size(m.ngeom),
            nsite: size(m.nsite),
            ncam: size(m.ncam),
            nlight: size(m.nlight),
            nmesh: size(m.nmesh),
            ntendon: size(m.ntendon),
            nsensor: size(m.nsensor),
            nsensordata: size(m.nsensordata),
            nmocap: size(m.nmocap),
            nuserdata: size(m.nuserdata),
            nkey: size(m.nkey),
            neq: size(m.neq),
            nextra: nhistory + nplastic + npluginstate + neq_extra,
            nhistory,
            nplastic,
            npluginstate,
            layout,
        }
    }

    /// Number of generalized coordinates (length of `qpos`).
    pub fn nq(&self) -> usize {
        size(self.m().nq)
    }
    /// Number of degrees of freedom (length of `qvel`).
    pub fn nv(&self) -> usize {
        size(self.m().nv)
    }
    /// Number of actuators (length of `ctrl`).
    pub fn nu(&self) -> usize {
        size(self.m().nu)
    }
    /// Number of activation states (length of `act`).
    pub fn na(&self) -> usize {
        size(self.m().na)
    }

    /// The simulation timestep (s).
    pub fn timestep(&self) -> f64 {
        self.m().opt.timestep
    }

    /// Sets the simulation timestep (s). Errors: [`SimError::InvalidArgument`] unless
    /// `0 < timestep` and finite.
    pub fn set_timestep(&mut self, timestep: f64) -> SimResult<()> {
        if !(timestep.is_finite() && timestep > 0.0) {
            return Err(SimError::InvalidArgument(format!(
                "timestep must be positive and finite, got {timestep}"
            )));
        }
        self.m_mut().opt.timestep = timestep;
        Ok(())
    }

    /// The numerical integrator.
    pub fn integrator(&self) -> Integrator {
        match self.m().opt.integrator as u32 {
            x if x == ffi::mjINT_RK4 => Integrator::Rk4,
            x if x == ffi::mjINT_IMPLICIT => Integrator::Implicit,
            _ => Integrator::Euler,
        }
    }

    /// Sets the numerical integrator.
    pub fn set_integrator(&mut self, integrator: Integrator) {
        self.m_mut().opt.integrator = match integrator {
            Integrator::Euler => ffi::mjINT_EULER,
            Integrator::Rk4 => ffi::mjINT_RK4,
            Integrator::Implicit => ffi::mjINT_IMPLICIT,
        } as i32;
    }

    /// Whether the step can be split where the forward dynamics are complete (checks +
    /// forward, then the integrator) and still equal `mj_step` bit for bit: true for the
    /// Euler, RK4 and implicit integrators.
    pub(crate) fn step_split_supported(&self) -> bool {
        // SAFETY: reads opt.integrator only.
        unsafe { ffi::apx_step_split_supported(self.raw()) != 0 }
    }

    /// Gravity (m/s²).
    pub fn gravity(&self) -> [f64; 3] {
        self.m().opt.gravity
    }

    /// The control range `(low, high)` of actuator `index`, or `None` if it is not
    /// `ctrllimited` (any value is accepted). Errors: [`SimError::IndexOutOfRange`].
    pub fn ctrl_range(&self, index: usize) -> SimResult<Option<(f64, f64)>> {
        self.check_index(ObjectKind::Actuator, index)?;
        let m = self.m();
        // SAFETY: actuator_ctrllimited has nu entries and actuator_ctrlrange 2·nu; index < nu.
        let (limited, range) = unsafe {
            (
                *m.actuator_ctrllimited.add(index),
                raw_slice(m.actuator_ctrlrange.add(2 * index), 2),
            )
        };
        Ok(limited.is_set().then(|| (range[0], range[1])))
    }

    /// The control ranges of all actuators (see [`Model::ctrl_range`]).
    pub fn ctrl_ranges(&self) -> Vec<Option<(f64, f64)>> {
        (0..self.nu())
            .map(|i| self.ctrl_range(i).expect("index in range"))
            .collect()
    }

    /// The joint actuator `index` drives, or `None` if its transmission is not a joint
    /// (tendon, site, body …). Errors: [`SimError::IndexOutOfRange`].
    pub fn actuator_joint(&self, index: usize) -> SimResult<Option<usize>> {
        self.check_index(ObjectKind::Actuator, index)?;
        let m = self.m();
        // SAFETY: actuator_trntype has nu entries and actuator_trnid 2·nu; index < nu.
        let (kind, target) = unsafe {
            (
                *m.actuator_trntype.add(index) as u32,
                *m.actuator_trnid.add(2 * index),
            )
        };
        let joint = kind == ffi::mjTRN_JOINT || kind == ffi::mjTRN_JOINTINPARENT;
        Ok((joint && target >= 0).then_some(target as usize))
    }

    /// The type of joint `index`. Errors: [`SimError::IndexOutOfRange`].
    pub fn joint_type(&self, index: usize) -> SimResult<JointType> {
        self.check_index(ObjectKind::Joint, index)?;
        // SAFETY: jnt_type has njnt entries; index < njnt.
        let t = unsafe { *self.m().jnt_type.add(index) } as u32;
        Ok(match t {
            x if x == ffi::mjJNT_FREE => JointType::Free,
            x if x == ffi::mjJNT_BALL => JointType::Ball,
            x if x == ffi::mjJNT_SLIDE => JointType::Slide,
            _ => JointType::Hinge,
        })
    }

    /// First index of joint `index` in `qpos`. Errors: [`SimError::IndexOutOfRange`].
    pub fn joint_qpos_address(&self, index: usize) -> SimResult<usize> {
        self.check_index(ObjectKind::Joint, index)?;
        // SAFETY: jnt_qposadr has njnt entries; index < njnt.
        Ok(unsafe { *self.m().jnt_qposadr.add(index) } as usize)
    }

    /// First index of joint `index` in `qvel`. Errors: [`SimError::IndexOutOfRange`].
    pub fn joint_dof_address(&self, index: usize) -> SimResult<usize> {
        self.check_index(ObjectKind::Joint, index)?;
        // SAFETY: jnt_dofadr has njnt entries; index < njnt.
        Ok(unsafe { *self.m().jnt_dofadr.add(index) } as usize)
    }

    /// The range `(low, high)` of joint `index` (m or rad), or `None` if it is not limited.
    /// Errors: [`SimError::IndexOutOfRange`].
    pub fn joint_range(&self, index: usize) -> SimResult<Option<(f64, f64)>> {
        self.check_index(ObjectKind::Joint, index)?;
        let m = self.m();
        // SAFETY: jnt_limited has njnt entries and jnt_range 2·njnt; index < njnt.
        let (limited, range) = unsafe {
            (
                *m.jnt_limited.add(index),
                raw_slice(m.jnt_range.add(2 * index), 2),
            )
        };
        Ok(limited.is_set().then(|| (range[0], range[1])))
    }

    /// The values of sensor `index` occupy `sensordata[range]`. Errors:
    /// [`SimError::IndexOutOfRange`].
    pub fn sensor_range(&self, index: usize) -> SimResult<std::ops::Range<usize>> {
        self.check_index(ObjectKind::Sensor, index)?;
        let m = self.m();
        // SAFETY: sensor_adr and sensor_dim have nsensor entries; index < nsensor.
        let (adr, dim) = unsafe { (*m.sensor_adr.add(index), *m.sensor_dim.add(index)) };
        Ok(adr as usize..(adr + dim) as usize)
    }

    /// Mass of body `index` (kg). Errors: [`SimError::IndexOutOfRange`].
    pub fn body_mass(&self, index: usize) -> SimResult<f64> {
        self.check_index(ObjectKind::Body, index)?;
        // SAFETY: body_mass has nbody entries; index < nbody.
        Ok(unsafe { *self.m().body_mass.add(index) })
    }

    /// Tangent-space difference of two configurations: `qvel = (qpos2 ⊖ qpos1) / dt`, with
    /// quaternion joints handled on the manifold (`mj_differentiatePos`). Errors:
    /// [`SimError::Dimension`] when lengths differ from nq / nv.
    pub fn differentiate_pos(
        &self,
        qvel: &mut [f64],
        dt: f64,
        qpos1: &[f64],
        qpos2: &[f64],
    ) -> SimResult<()> {
        check_len("qvel", self.nv(), qvel.len())?;
        check_len("qpos1", self.nq(), qpos1.len())?;
        check_len("qpos2", self.nq(), qpos2.len())?;
        // SAFETY: lengths checked against nv / nq; mj_differentiatePos only reads the model.
        unsafe {
            ffi::mj_differentiatePos(
                self.raw(),
                qvel.as_mut_ptr(),
                dt,
                qpos1.as_ptr(),
                qpos2.as_ptr(),
            )
        };
        Ok(())
    }

    /// Integrates a configuration in place along a tangent velocity: `qpos ← qpos ⊕ qvel·dt`
    /// (`mj_integratePos`, quaternions stay unit). Errors: [`SimError::Dimension`].
    pub fn integrate_pos(&self, qpos: &mut [f64], qvel: &[f64], dt: f64) -> SimResult<()> {
        check_len("qpos", self.nq(), qpos.len())?;
        check_len("qvel", self.nv(), qvel.len())?;
        // SAFETY: lengths checked against nq / nv.
        unsafe { ffi::mj_integratePos(self.raw(), qpos.as_mut_ptr(), qvel.as_ptr(), dt) };
        Ok(())
    }
}

/// Generates a get/set pair for a per-object model array of N f64s (`body_pos`, …).
macro_rules! model_row_accessors {
    ($($(#[$doc:meta])* $get:ident, $set:ident, $field:ident, $kind:expr, $n:literal;)*) => {
        impl Model {
            $(
                $(#[$doc])*
                /// Errors: [`SimError::IndexOutOfRange`].
                pub fn $get(&self, index: usize) -> SimResult<[f64; $n]> {
                    self.check_index($kind, index)?;
                    // SAFETY: the array has count(kind) rows of $n; index is in range.
                    let row = unsafe { raw_slice(self.m().$field.add($n * index), $n) };
                    Ok(row.try_into().expect("row length"))
                }

                /// Writes the same field on this (owned) model copy; takes effect at the next
                /// step / forward. Errors: [`SimError::IndexOutOfRange`],
                /// [`SimError::NonFinite`].
                pub fn $set(&mut self, index: usize, value: [f64; $n]) -> SimResult<()> {
                    self.check_index($kind, index)?;
                    check_finite(stringify!($field), &value)?;
                    // SAFETY: as above, and &mut self gives exclusive access.
                    let row = unsafe { raw_slice_mut(self.m_mut().$field.add($n * index), $n) };
                    row.copy_from_slice(&value);
                    Ok(())
                }
            )*
        }
    };
}

model_row_accessors! {
    /// Position of body `index` relative to its parent (m).
    body_pos, set_body_pos, body_pos, ObjectKind::Body, 3;
    /// Orientation of body `index` relative to its parent, unit quaternion (w, x, y, z).
    body_quat, set_body_quat, body_quat, ObjectKind::Body, 4;
    /// Position of site `index` relative to its body (m).
    site_pos, set_site_pos, site_pos, ObjectKind::Site, 3;
    /// Orientation of site `index` relative to its body, unit quaternion (w, x, y, z).
    site_quat, set_site_quat, site_quat, ObjectKind::Site, 4;
    /// Size parameters of geom `index` (m; meaning per geom type, e.g. sphere radius first).
    geom_size, set_geom_size, geom_size, ObjectKind::Geom, 3;
    /// Position of geom `index` relative to its body (m).
    geom_pos, set_geom_pos, geom_pos, ObjectKind::Geom, 3;
    /// Orientation of geom `index` relative to its body, unit quaternion (w, x, y, z).
    geom_quat, set_geom_quat, geom_quat, ObjectKind::Geom, 4;
    /// Friction of geom `index`: sliding, torsional, rolling.
    geom_friction, set_geom_friction, geom_friction, ObjectKind::Geom, 3;
}

pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> SimResult<()> {
    if expected == got {
        Ok(())
    } else {
        Err(SimError::Dimension {
            what,
            expected,
            got,
        })
    }
}

pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> SimResult<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(SimError::NonFinite {
            what,
            index,
            value: values[index],
        }),
    }
}

impl Clone for Model {
    /// A deep copy (`mj_copyModel`). Panics only if MuJoCo cannot allocate the copy.
    fn clone(&self) -> Model {
        self.try_clone().expect("mj_copyModel failed")
    }
}

impl Model {
    /// A deep copy (`mj_copyModel`). Errors: [`SimError::Engine`] if MuJoCo cannot allocate it.
    pub fn try_clone(&self) -> SimResult<Model> {
        let mut out = std::ptr::null_mut();
        // SAFETY: self.raw() is a valid model; the shim writes the new pointer to `out`.
        engine::check(
            unsafe { ffi::apx_copy_model(self.raw(), &mut out) },
            "mj_copyModel",
        )?;
        let ptr = NonNull::new(out).ok_or_else(|| SimError::Engine {
            call: "mj_copyModel",
            message: "allocation failed".to_string(),
        })?;
        Ok(Model {
            ptr,
            source: self.source.clone(),
        })
    }
}

impl Drop for Model {
    fn drop(&mut self) {
        // SAFETY: we own the model; no Data borrows it past this point (Data methods take
        // &Model per call and never keep the pointer).
        unsafe { ffi::mj_deleteModel(self.ptr.as_ptr()) };
    }
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = self.sizes();
        f.debug_struct("Model")
            .field("source", &self.source)
            .field("nq", &s.nq)
            .field("nv", &s.nv)
            .field("nu", &s.nu)
            .field("na", &s.na)
            .field("timestep", &self.timestep())
            .finish()
    }
}

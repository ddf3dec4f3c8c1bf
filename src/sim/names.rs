//! Kinds of named model objects, and name ↔ index lookups.

use std::ffi::{CStr, CString};

use mujoco_sys as ffi;

use super::error::{SimError, SimResult};
use super::model::Model;

/// The kinds of model objects that have names (a subset of MuJoCo's `mjtObj`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObjectKind {
    /// A body (`<body>`); index into `xpos`, `body_pos`, … (`nbody` of them, 0 = world).
    Body,
    /// A joint (`<joint>`, `<freejoint>`).
    Joint,
    /// A geom (`<geom>`).
    Geom,
    /// A site (`<site>`).
    Site,
    /// A camera (`<camera>`).
    Camera,
    /// A tendon (`<tendon>`).
    Tendon,
    /// An actuator (`<actuator>`); index into `ctrl`.
    Actuator,
    /// A sensor (`<sensor>`).
    Sensor,
    /// A keyframe (`<key>`).
    Keyframe,
    /// An equality constraint.
    Equality,
    /// A mesh asset.
    Mesh,
}

impl ObjectKind {
    pub(crate) fn mjt_obj(self) -> i32 {
        (match self {
            ObjectKind::Body => ffi::mjOBJ_BODY,
            ObjectKind::Joint => ffi::mjOBJ_JOINT,
            ObjectKind::Geom => ffi::mjOBJ_GEOM,
            ObjectKind::Site => ffi::mjOBJ_SITE,
            ObjectKind::Camera => ffi::mjOBJ_CAMERA,
            ObjectKind::Tendon => ffi::mjOBJ_TENDON,
            ObjectKind::Actuator => ffi::mjOBJ_ACTUATOR,
            ObjectKind::Sensor => ffi::mjOBJ_SENSOR,
            ObjectKind::Keyframe => ffi::mjOBJ_KEY,
            ObjectKind::Equality => ffi::mjOBJ_EQUALITY,
            ObjectKind::Mesh => ffi::mjOBJ_MESH,
        }) as i32
    }

    /// How many objects of this kind the model has.
    pub fn count(self, model: &Model) -> usize {
        let s = model.sizes();
        match self {
            ObjectKind::Body => s.nbody,
            ObjectKind::Joint => s.njnt,
            ObjectKind::Geom => s.ngeom,
            ObjectKind::Site => s.nsite,
            ObjectKind::Camera => s.ncam,
            ObjectKind::Tendon => s.ntendon,
            ObjectKind::Actuator => s.nu,
            ObjectKind::Sensor => s.nsensor,
            ObjectKind::Keyframe => s.nkey,
            ObjectKind::Equality => s.neq,
            ObjectKind::Mesh => s.nmesh,
        }
    }
}

impl std::fmt::Display for ObjectKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ObjectKind::Body => "body",
            ObjectKind::Joint => "joint",
            ObjectKind::Geom => "geom",
            ObjectKind::Site => "site",
            ObjectKind::Camera => "camera",
            ObjectKind::Tendon => "tendon",
            ObjectKind::Actuator => "actuator",
            ObjectKind::Sensor => "sensor",
            ObjectKind::Keyframe => "keyframe",
            ObjectKind::Equality => "equality constraint",
            ObjectKind::Mesh => "mesh",
        })
    }
}

impl Model {
    /// The index of the object of `kind` named `name`.
    ///
    /// Errors: [`SimError::UnknownName`] naming the kind and the name when there is none.
    pub fn id(&self, kind: ObjectKind, name: &str) -> SimResult<usize> {
        let unknown = || SimError::UnknownName {
            kind,
            name: name.to_string(),
        };
        let c_name = CString::new(name).map_err(|_| unknown())?;
        // SAFETY: the model pointer is valid for the lifetime of &self; c_name is NUL-terminated.
        let id = unsafe { ffi::mj_name2id(self.raw(), kind.mjt_obj(), c_name.as_ptr()) };
        usize::try_from(id).map_err(|_| unknown())
    }

    /// The name of object `index` of `kind`, or `None` if it is unnamed or out of range.
    pub fn name(&self, kind: ObjectKind, index: usize) -> Option<&str> {
        if index >= kind.count(self) {
            return None;
        }
        // SAFETY: index is in range; mj_id2name returns NULL or a pointer into the model's
        // names buffer, which lives as long as &self.
        let ptr = unsafe { ffi::mj_id2name(self.raw(), kind.mjt_obj(), index as i32) };
        if ptr.is_null() {
            return None;
        }
        // SAFETY: non-null, NUL-terminated, borrowed from the model.
        let name = unsafe { CStr::from_ptr(ptr) }.to_str().ok()?;
        (!name.is_empty()).then_some(name)
    }

    /// Index of the body named `name` (see [`Model::id`]).
    pub fn body_id(&self, name: &str) -> SimResult<usize> {
        self.id(ObjectKind::Body, name)
    }
    /// Index of the joint named `name` (see [`Model::id`]).
    pub fn joint_id(&self, name: &str) -> SimResult<usize> {
        self.id(ObjectKind::Joint, name)
    }
    /// Index of the geom named `name` (see [`Model::id`]).
    pub fn geom_id(&self, name: &str) -> SimResult<usize> {
        self.id(ObjectKind::Geom, name)
    }
    /// Index of the site named `name` (see [`Model::id`]).
    pub fn site_id(&self, name: &str) -> SimResult<usize> {
        self.id(ObjectKind::Site, name)
    }
    /// Index of the actuator named `name`, i.e. its position in `ctrl` (see [`Model::id`]).
    pub fn actuator_id(&self, name: &str) -> SimResult<usize> {
        self.id(ObjectKind::Actuator, name)
    }
    /// Index of the sensor named `name` (see [`Model::id`]; its values: [`Model::sensor_range`]).
    pub fn sensor_id(&self, name: &str) -> SimResult<usize> {
        self.id(ObjectKind::Sensor, name)
    }
    /// Index of the tendon named `name` (see [`Model::id`]).
    pub fn tendon_id(&self, name: &str) -> SimResult<usize> {
        self.id(ObjectKind::Tendon, name)
    }
}

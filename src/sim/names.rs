//! Name ↔ index lookups of model objects, and index checks ([`ObjectKind`] counts).

use std::ffi::{CStr, CString};

use mujoco_sys as ffi;

use super::error::{SimError, SimResult};
use super::model::Model;
use super::object::ObjectKind;

impl ObjectKind {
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

impl Model {
    pub(crate) fn check_index(&self, kind: ObjectKind, index: usize) -> SimResult<()> {
        let count = kind.count(self);
        if index < count {
            Ok(())
        } else {
            Err(SimError::IndexOutOfRange { kind, index, count })
        }
    }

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

//! [`ObjectKind`]: the kinds of named model objects (a subset of MuJoCo's `mjtObj`).

use mujoco_sys as ffi;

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

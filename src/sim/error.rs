//! The typed errors of the simulation layer.

use std::path::PathBuf;

/// Everything that can go wrong in [`crate::sim`]. Every variant names the offending path, name
/// or value, so that a message is useful without a debugger; no user input makes this layer panic.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum SimError {
    /// The MJCF file does not exist or cannot be read.
    #[error("cannot read MJCF file {path}: {reason}")]
    FileNotFound {
        /// The path as given.
        path: PathBuf,
        /// What the operating system said.
        reason: String,
    },
    /// MuJoCo's compiler rejected the model; `message` is MuJoCo's own text.
    #[error("MuJoCo could not load {source_name}: {message}")]
    Load {
        /// The file path, or `<xml string>` for a model compiled from a string.
        source_name: String,
        /// MuJoCo's error message (XML schema violations, unknown targets, missing `limited`, …).
        message: String,
    },
    /// The MuJoCo library linked at run time is not the one the bindings were generated for.
    #[error("MuJoCo library version {library} does not match the header version {header}")]
    VersionMismatch {
        /// `mj_version()` of the loaded library.
        library: i32,
        /// `mjVERSION_HEADER` of the header the bindings were generated from.
        header: u32,
    },
    /// The engine called `mju_error` (for example "Stack overflow" when `nstack` is too small).
    /// The `Data` involved has been marked as needing [`crate::sim::Data::reset`].
    #[error("MuJoCo engine error in {call}: {message}")]
    Engine {
        /// The entry point that failed (`mj_step`, `mjd_transitionFD`, …).
        call: &'static str,
        /// MuJoCo's message.
        message: String,
    },
    /// A `Data` was stepped after an engine error without a reset, or after an instability
    /// without a reset or a restored state.
    #[error(
        "this Data failed earlier ({message}); reset it (or, after an instability, restore a saved state) before stepping again"
    )]
    NeedsReset {
        /// The message of the earlier error.
        message: String,
    },
    /// The simulation went unstable: MuJoCo found a NaN or huge value in qpos, qvel, qacc or
    /// ctrl and reset the state. The state at the failure is lost; restore a saved `State`.
    #[error("simulation unstable at time {time} s: {warning} (MuJoCo reset the state)")]
    Unstable {
        /// Simulation time (s) of the step that failed.
        time: f64,
        /// Which check failed.
        warning: Warning,
    },
    /// No object of this kind has this name in the model.
    #[error("the model has no {kind} named {name:?}")]
    UnknownName {
        /// The kind of object looked up.
        kind: super::ObjectKind,
        /// The name that was not found.
        name: String,
    },
    /// An object index outside the model's range.
    #[error("{kind} index {index} out of range (the model has {count})")]
    IndexOutOfRange {
        /// The kind of object.
        kind: super::ObjectKind,
        /// The index given.
        index: usize,
        /// How many objects of that kind the model has.
        count: usize,
    },
    /// A slice had the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    Dimension {
        /// Which quantity (`ctrl`, `qpos`, `state.qvel`, …).
        what: &'static str,
        /// The length the model requires.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A NaN or infinite value where a finite number is required.
    #[error("{what}[{index}] is not finite ({value})")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
        /// The first offending index.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A `Data`, `State` or workspace made for one model was used with an incompatible one.
    #[error("model mismatch: {0}")]
    ModelMismatch(String),
    /// An argument outside its documented range (a negative epsilon, zero substeps, …).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
}

/// The engine's warning kinds (`mjtWarning`), in MuJoCo's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Warning {
    /// (Near) singular inertia matrix.
    Inertia,
    /// Too many contacts for the contact buffer (`<size nconmax>`); extra contacts are dropped.
    ContactFull,
    /// Too many constraints (`<size njmax>`); extra constraints are dropped.
    ConstraintFull,
    /// Too many visual geoms.
    VisualGeomFull,
    /// NaN or huge value in qpos.
    BadQpos,
    /// NaN or huge value in qvel.
    BadQvel,
    /// NaN or huge value in qacc.
    BadQacc,
    /// NaN or huge value in ctrl.
    BadCtrl,
}

impl Warning {
    /// All kinds, in MuJoCo's `mjtWarning` order.
    pub const ALL: [Warning; 8] = [
        Warning::Inertia,
        Warning::ContactFull,
        Warning::ConstraintFull,
        Warning::VisualGeomFull,
        Warning::BadQpos,
        Warning::BadQvel,
        Warning::BadQacc,
        Warning::BadCtrl,
    ];

    /// True for the kinds after which MuJoCo resets the state (the simulation is unusable).
    pub fn is_instability(self) -> bool {
        matches!(
            self,
            Warning::BadQpos | Warning::BadQvel | Warning::BadQacc | Warning::BadCtrl
        )
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let text = match self {
            Warning::Inertia => "singular inertia matrix",
            Warning::ContactFull => "contact buffer full (raise <size nconmax>)",
            Warning::ConstraintFull => "constraint buffer full (raise <size njmax>)",
            Warning::VisualGeomFull => "visual geom buffer full",
            Warning::BadQpos => "bad value (NaN or huge) in qpos",
            Warning::BadQvel => "bad value (NaN or huge) in qvel",
            Warning::BadQacc => "bad value (NaN or huge) in qacc",
            Warning::BadCtrl => "bad value (NaN or huge) in ctrl",
        };
        f.write_str(text)
    }
}

/// Shorthand for results of this layer.
pub type SimResult<T> = Result<T, SimError>;

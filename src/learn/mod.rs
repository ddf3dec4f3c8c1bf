//! Experts label, learners fit: the [`policy::Policy`] interface shared by experts
//! (linear-Gaussian controllers, MPC) and learners (neural policies), episodes on planning
//! tasks, behaviour cloning and DAgger.

pub mod adroit_expert;
pub mod bc;
pub mod dagger;
pub mod episode;
pub mod policy;

/// Errors of the learning layer.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// The simulator failed.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// A network operation failed.
    #[error(transparent)]
    Nn(#[from] crate::nn::NnError),
    /// A controller rejected its input.
    #[error(transparent)]
    Controller(#[from] crate::control::tvlg::ControllerError),
    /// A dataset operation failed.
    #[error(transparent)]
    Dataset(#[from] crate::io::dataset::DatasetError),
    /// Inconsistent inputs (dimensions, empty data, conditions without an expert).
    #[error("{0}")]
    Invalid(String),
}

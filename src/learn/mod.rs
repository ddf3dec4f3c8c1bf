//! Experts label, learners fit, through the one [`crate::env::Policy`] interface and the one
//! episode runner ([`crate::env::VecEnv`]):
//!
//! - [`policy`]: the neural policy and the planning tasks' experts (TVLG, MPC) as policies;
//! - [`experts`]: planning those experts once per task condition;
//! - [`mpc`]: MPC over any planner as a policy;
//! - [`adroit_expert`]: the ADROIT sampling-MPC expert;
//! - [`bc`]: behaviour cloning; [`dagger`]: DAgger (and BC at the same label budget);
//! - [`evaluate`]: success rate and return of a policy over evaluation episodes.

pub mod adroit_expert;
pub mod bc;
pub mod dagger;
pub mod evaluate;
pub mod experts;
pub mod mpc;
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
    /// A policy (an expert, the learner) failed or could not be made.
    #[error(transparent)]
    Policy(#[from] crate::env::PolicyError),
    /// An environment could not be made.
    #[error(transparent)]
    Env(#[from] crate::env::EnvError),
    /// The task refused a condition or setting.
    #[error(transparent)]
    Task(#[from] crate::task::TaskError),
    /// Planning an expert failed.
    #[error("planning the expert of condition {condition}: {source}")]
    Plan {
        /// The condition.
        condition: usize,
        /// Why.
        source: crate::task::PlanError,
    },
    /// An episode the expert ran alone failed (nothing to learn from).
    #[error("episode {episode} failed: {message}")]
    Episode {
        /// The episode's index.
        episode: usize,
        /// What stopped it.
        message: String,
    },
    /// A dataset operation failed.
    #[error(transparent)]
    Dataset(#[from] crate::io::dataset::DatasetError),
    /// Inconsistent inputs (dimensions, empty data, a saved state of another run).
    #[error("{0}")]
    Invalid(String),
}

//! [`LqgKlError`]: what can go wrong in the LQG-KL step.

/// What can go wrong in the LQG-KL step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LqgKlError {
    /// The backward pass found no positive-definite Q_uu for any η up to 1e16.
    #[error(
        "the backward pass failed at every η up to 1e16 (time step {step}): check that the \
         dynamics and the cost are finite and reasonably well conditioned"
    )]
    Diverged {
        /// The step whose Q_uu failed last.
        step: usize,
    },
    /// Sizes that do not fit (dynamics, cost and controller of different dimensions or
    /// horizons).
    #[error("LQG-KL step: {0}")]
    Dimension(String),
    /// A matrix that must be positive definite is not (`what` names it, at time step `step`).
    #[error("{what} at time step {step} is not positive definite")]
    NotPositiveDefinite {
        /// The matrix (a controller's Σ, a covariance of demonstrations).
        what: &'static str,
        /// The time step.
        step: usize,
    },
    /// A NaN or an infinity in an input (`0` names it).
    #[error("a non-finite value in {0}")]
    NonFinite(String),
    /// The simulation failed while the cost was quadratized at the samples.
    #[error("quadratizing the cost: {0}")]
    Sim(#[from] crate::sim::SimError),
    /// A setting out of range.
    #[error("LQG-KL settings: {0}")]
    Settings(String),
}

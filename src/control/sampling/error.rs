//! [`SamplingError`]: what the sampling planner can fail with (every candidate failing is an
//! error; a replan that keeps the nominal is not).

use crate::sim::SimError;

/// Errors of the sampling planner.
#[derive(Debug, thiserror::Error)]
pub enum SamplingError {
    /// A setting is out of range.
    #[error("invalid sampling setting: {0}")]
    Settings(String),
    /// The cost terms do not fit the residuals.
    #[error(transparent)]
    Cost(#[from] crate::control::cost::CostError),
    /// The simulator failed on set-up (a state of another model, a NaN state).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Every candidate's rollout failed (an unstable simulation, NaN costs).
    #[error("every sampled rollout failed from the state at t = {time} s")]
    AllFailed {
        /// Simulation time (s) of the state planned from.
        time: f64,
    },
}

//! The errors of iLQG.

use crate::settings::SettingError;
use crate::sim::SimError;

/// Why iLQG could not start or continue. A backward pass that fails at every regularization
/// is not an error but a status ([`super::IlqgStatus::BackwardFailed`]).
#[derive(Debug, Clone, thiserror::Error)]
pub enum IlqgError {
    /// A setting is out of range (it names the setting and the value).
    #[error("iLQG setting: {0}")]
    Setting(#[from] SettingError),
    /// The simulator failed: making a Data, the initial rollout, the finite differences, or a
    /// state that does not fit the model.
    #[error(transparent)]
    Sim(#[from] SimError),
}

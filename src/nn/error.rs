//! Errors of the network layer.

/// What can go wrong in [`crate::nn`].
#[derive(Debug, thiserror::Error)]
pub enum NnError {
    /// An impossible architecture (no layers, a zero width).
    #[error("architecture: {0}")]
    Architecture(String),
    /// A buffer of the wrong length or a batch of the wrong shape.
    #[error("dimensions: {0}")]
    Dimension(String),
    /// NaN or infinity where finite numbers are needed (observations, targets, gradients).
    #[error("non-finite values in {0}")]
    NotFinite(&'static str),
    /// An invalid setting (a negative learning rate, a zero batch …).
    #[error("setting {name}: {message}")]
    Setting {
        /// The setting.
        name: &'static str,
        /// What is wrong with it.
        message: String,
    },
}

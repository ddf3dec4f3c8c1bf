//! [`ControllerError`]: what can go wrong with a linear-Gaussian controller.

use std::path::PathBuf;

use crate::sim::SimError;

/// Errors of [`super::LinearGaussianController`].
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// Reading or writing the file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a controller (corrupt, truncated, another format).
    #[error("{path} is not a valid controller file: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        message: String,
    },
    /// Inconsistent dimensions (in a file, or against a model or state).
    #[error("controller dimensions: {0}")]
    Dimension(String),
    /// A knot's Quu, or its Σ, is not positive definite (no covariance, or no noise factor).
    #[error("{what} at knot {knot} is not positive definite")]
    NotPositiveDefinite {
        /// `Quu` or `Σ`.
        what: &'static str,
        /// The knot.
        knot: usize,
    },
    /// The simulation layer rejected an input.
    #[error(transparent)]
    Sim(#[from] SimError),
}

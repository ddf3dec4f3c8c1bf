//! What every binary shares: logging set-up and resolving the `--model` argument.

use std::path::PathBuf;

use crate::models::{self, ModelPathError};

/// Logs to stderr through `tracing`, at the level `RUST_LOG` names (default `warn`).
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    // A second call (tests) keeps the first subscriber.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

/// Resolves a `--model` argument: an ADROIT task name (`relocate`, `door`, `hammer`, `pen`)
/// becomes the fetched model's path (an error says how to fetch it); anything else is taken as
/// an MJCF path. Returns (short name for output, path).
pub fn resolve_model(arg: &str) -> Result<(String, PathBuf), ModelPathError> {
    if models::ADROIT_TASKS.contains(&arg) {
        return Ok((arg.to_string(), models::adroit_path(arg)?));
    }
    let path = PathBuf::from(arg);
    let name = path
        .file_stem()
        .map_or_else(|| arg.to_string(), |s| s.to_string_lossy().into_owned());
    Ok((name, path))
}

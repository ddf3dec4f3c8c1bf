//! Where model files live: the project's own MJCF in `models/`, and the ADROIT hand models
//! fetched from the gymnasium-robotics wheel by `scripts/fetch-adroit`.

use std::path::PathBuf;

/// Environment variable that overrides the project's model directory.
pub const MODELS_DIR_ENV: &str = "APPRENTICE_MODELS_DIR";
/// Environment variable that overrides the ADROIT model directory.
pub const ADROIT_DIR_ENV: &str = "APPRENTICE_ADROIT_DIR";

/// The project's `models/` directory: `$APPRENTICE_MODELS_DIR` if set, else the directory the
/// crate was built from.
pub fn dir() -> PathBuf {
    std::env::var_os(MODELS_DIR_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("APPRENTICE_MODELS_DIR")))
}

/// Path of a project model by file stem, e.g. `path("cartpole")` → `models/cartpole.xml`.
pub fn path(name: &str) -> PathBuf {
    dir().join(format!("{name}.xml"))
}

/// The ADROIT model directory: `$APPRENTICE_ADROIT_DIR` if set, else
/// `~/.cache/apprentice/adroit_hand` (where `scripts/fetch-adroit` puts them).
pub fn adroit_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os(ADROIT_DIR_ENV) {
        return PathBuf::from(dir);
    }
    let home = std::env::var_os("HOME").map_or_else(|| PathBuf::from("."), PathBuf::from);
    home.join(".cache/apprentice/adroit_hand")
}

/// Errors finding a model file.
#[derive(Debug, thiserror::Error)]
pub enum ModelPathError {
    /// The ADROIT models have not been fetched.
    #[error(
        "ADROIT model {path} not found: fetch the models with `scripts/fetch-adroit` \
         (downloads gymnasium-robotics 1.4.2 from PyPI into {dir}), or set {ADROIT_DIR_ENV}"
    )]
    AdroitMissing {
        /// The file looked for.
        path: PathBuf,
        /// The directory searched.
        dir: PathBuf,
    },
}

/// Path of an ADROIT task model (`relocate`, `door`, `hammer`, `pen`), checked to exist.
/// Errors: [`ModelPathError::AdroitMissing`] says how to fetch the models.
pub fn adroit_path(task: &str) -> Result<PathBuf, ModelPathError> {
    let dir = adroit_dir();
    let path = dir.join(format!("adroit_{task}.xml"));
    if path.is_file() {
        Ok(path)
    } else {
        Err(ModelPathError::AdroitMissing { path, dir })
    }
}

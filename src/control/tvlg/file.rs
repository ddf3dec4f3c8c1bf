//! Saving and loading a [`LinearGaussianController`] (JSON, written atomically).

use std::path::Path;

use super::{ControllerError, LinearGaussianController};

impl LinearGaussianController {
    /// Writes the controller as JSON, atomically (a temporary file, then a rename).
    ///
    /// Errors: [`ControllerError::Io`] naming the file.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), ControllerError> {
        let path = path.as_ref();
        let io = |source| ControllerError::Io {
            path: path.to_path_buf(),
            source,
        };
        let text = serde_json::to_string(self).map_err(|e| ControllerError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let tmp = crate::io::run_dir::temp_path(path);
        let written = std::fs::File::create(&tmp).and_then(|mut f| {
            std::io::Write::write_all(&mut f, text.as_bytes())?;
            f.sync_all()
        });
        if let Err(e) = written {
            let _ = std::fs::remove_file(&tmp);
            return Err(io(e));
        }
        crate::io::run_dir::commit_temp(&tmp, path).map_err(io)
    }

    /// Reads a controller written by [`LinearGaussianController::save`] (either covariance
    /// form; files written before the full form existed load as the precision form).
    ///
    /// Errors: [`ControllerError::Io`], [`ControllerError::Parse`] for a corrupt or truncated
    /// file, [`ControllerError::Dimension`] for inconsistent arrays.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ControllerError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ControllerError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let controller: LinearGaussianController =
            serde_json::from_str(&text).map_err(|e| ControllerError::Parse {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        controller.check()?;
        Ok(controller)
    }
}

//! A run directory: `runs/<task>/<timestamp>-<command>/` (or the `--out` directory), holding
//! `config.toml`, metrics as JSON lines, results as JSON, plots. Every file is written
//! atomically (a temporary file, then a rename), so an interrupted run never leaves a
//! half-written file.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Errors writing a run directory.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    /// A file system operation failed.
    #[error("{path}: {source}")]
    Io {
        /// The path involved.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Serialization failed.
    #[error("{path}: {message}")]
    Serialize {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

/// An open run directory.
#[derive(Debug, Clone)]
pub struct RunDir {
    path: PathBuf,
}

impl RunDir {
    /// Creates (or reuses) `dir`, or `runs/<task>/<unix-seconds>-<command>` when `dir` is None.
    pub fn create(dir: Option<&Path>, task: &str, command: &str) -> Result<RunDir, RunDirError> {
        let path = match dir {
            Some(d) => d.to_path_buf(),
            None => {
                let secs = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs());
                PathBuf::from("runs")
                    .join(task)
                    .join(format!("{secs}-{command}"))
            }
        };
        std::fs::create_dir_all(&path).map_err(|source| RunDirError::Io {
            path: path.clone(),
            source,
        })?;
        Ok(RunDir { path })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Path of a file in the run directory.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Writes `bytes` to `name` atomically.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf, RunDirError> {
        let path = self.file(name);
        write_atomic(&path, bytes)?;
        Ok(path)
    }

    /// Writes a value as pretty JSON.
    pub fn write_json<T: serde::Serialize>(
        &self,
        name: &str,
        value: &T,
    ) -> Result<PathBuf, RunDirError> {
        let text = serde_json::to_vec_pretty(value).map_err(|e| RunDirError::Serialize {
            path: self.file(name),
            message: e.to_string(),
        })?;
        self.write(name, &text)
    }

    /// Writes a value as TOML.
    pub fn write_toml<T: serde::Serialize>(
        &self,
        name: &str,
        value: &T,
    ) -> Result<PathBuf, RunDirError> {
        let text = toml::to_string_pretty(value).map_err(|e| RunDirError::Serialize {
            path: self.file(name),
            message: e.to_string(),
        })?;
        self.write(name, text.as_bytes())
    }

    /// Writes one JSON object per line.
    pub fn write_jsonl<T: serde::Serialize>(
        &self,
        name: &str,
        rows: &[T],
    ) -> Result<PathBuf, RunDirError> {
        let mut out = Vec::new();
        for row in rows {
            serde_json::to_writer(&mut out, row).map_err(|e| RunDirError::Serialize {
                path: self.file(name),
                message: e.to_string(),
            })?;
            out.push(b'\n');
        }
        self.write(name, &out)
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), RunDirError> {
    let io = |source| RunDirError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut tmp_name = path.file_name().unwrap_or_default().to_os_string();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    let mut file = std::fs::File::create(&tmp).map_err(io)?;
    file.write_all(bytes).map_err(io)?;
    file.sync_all().map_err(io)?;
    drop(file);
    std::fs::rename(&tmp, path).map_err(io)
}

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

/// A fresh temporary path beside `path`: `.<name>.tmp.<pid>.<n>` (`n` counts this process's
/// temporary files), so two writers never share one.
pub fn temp_path(path: &Path) -> PathBuf {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut name = std::ffi::OsString::from(".");
    name.push(path.file_name().unwrap_or_default());
    name.push(format!(".tmp.{}.{n}", std::process::id()));
    path.with_file_name(name)
}

/// Flushes a directory's entries (a rename or a new file in it) to the disk.
///
/// Errors: the directory cannot be opened or synced.
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    std::fs::File::open(dir)?.sync_all()
}

/// Moves the finished temporary file `tmp` to `path` and flushes the directory; on error the
/// temporary file is removed.
pub fn commit_temp(tmp: &Path, path: &Path) -> std::io::Result<()> {
    let result = std::fs::rename(tmp, path)
        .and_then(|()| sync_dir(path.parent().unwrap_or_else(|| Path::new("."))));
    if result.is_err() {
        let _ = std::fs::remove_file(tmp);
    }
    result
}

/// Writes `bytes` to `path` atomically: a uniquely named temporary file in the same directory
/// ([`temp_path`]), synced, renamed over `path`, and the directory synced. A failure leaves
/// `path` as it was and removes the temporary file.
///
/// Errors: [`RunDirError::Io`] naming `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), RunDirError> {
    let io = |source| RunDirError::Io {
        path: path.to_path_buf(),
        source,
    };
    let tmp = temp_path(path);
    let written = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    commit_temp(&tmp, path).map_err(io)
}

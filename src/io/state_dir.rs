//! A learner's saved state as committed snapshots: every save is one transaction.
//!
//! A save writes all its files (weights, optimizer state, data, progress) into a fresh staging
//! directory `<root>/.staging.<pid>.<n>`, syncs each file and the directory, renames it to
//! `<root>/<name>` (say `iteration-000012`), and then commits by replacing the one-line file
//! `<root>/CURRENT` (atomically, see [`super::run_dir::write_atomic`]) with that name. Older
//! snapshots are removed after the commit. A reader follows `CURRENT` only, so a kill at any
//! moment leaves either the previous snapshot or the new one, never a mix of the two; a
//! staging directory or an uncommitted snapshot left by a kill is removed by the next save.
//!
//! A state directory written before snapshots existed (its files directly in `<root>`, no
//! `CURRENT`) is read as one snapshot, so older runs still resume.

use std::path::{Path, PathBuf};

use super::run_dir::{RunDirError, sync_dir, write_atomic};

/// The file that names the committed snapshot.
pub const CURRENT: &str = "CURRENT";
const STAGING_PREFIX: &str = ".staging.";

/// A directory of committed snapshots (see the module documentation).
#[derive(Debug, Clone)]
pub struct StateDir {
    root: PathBuf,
}

/// A snapshot being written: files go into [`Staging::path`]; nothing is visible to a reader
/// until [`Staging::commit`]. Dropped without a commit, the staging directory is removed.
#[derive(Debug)]
pub struct Staging {
    root: PathBuf,
    dir: PathBuf,
    name: String,
    committed: bool,
}

/// A snapshot name: not empty, no path separator, not hidden (staging directories are).
fn plain(name: &str) -> bool {
    !name.is_empty() && !name.contains(['/', '\\']) && !name.starts_with('.')
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> RunDirError + '_ {
    move |source| RunDirError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl StateDir {
    /// The state directory `root` (created on the first save).
    pub fn new(root: &Path) -> StateDir {
        StateDir {
            root: root.to_path_buf(),
        }
    }

    /// The directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The committed snapshot's directory, or None if nothing was ever committed. A legacy
    /// state (no `CURRENT`, but `legacy_marker` directly in the root) is its own snapshot.
    ///
    /// Errors: [`RunDirError::Io`] if `CURRENT` cannot be read; [`RunDirError::Serialize`] if
    /// it names a snapshot that does not exist or is not a plain name (a corrupt state).
    pub fn committed(&self, legacy_marker: &str) -> Result<Option<PathBuf>, RunDirError> {
        match self.pointer()? {
            Some(name) => Ok(Some(self.root.join(name))),
            None => Ok(self
                .root
                .join(legacy_marker)
                .is_file()
                .then(|| self.root.clone())),
        }
    }

    /// The name `CURRENT` holds, checked to be a plain name of an existing snapshot; None
    /// without `CURRENT`.
    fn pointer(&self) -> Result<Option<String>, RunDirError> {
        let current = self.root.join(CURRENT);
        if !current.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&current).map_err(io_err(&current))?;
        let name = text.trim();
        let corrupt = |message: String| RunDirError::Serialize {
            path: current.clone(),
            message,
        };
        if !plain(name) {
            return Err(corrupt(format!("names no snapshot ({name:?})")));
        }
        if !self.root.join(name).is_dir() {
            return Err(corrupt(format!(
                "names the snapshot {name}, which does not exist"
            )));
        }
        Ok(Some(name.to_string()))
    }

    /// Begins the snapshot `name` (a plain directory name, say `iteration-000012`): creates
    /// the root if needed, removes what earlier kills left behind (staging directories,
    /// snapshots that were never committed) and returns an empty staging directory.
    ///
    /// Errors: [`RunDirError::Io`]; [`RunDirError::Serialize`] if `name` is not a plain name.
    pub fn begin(&self, name: &str) -> Result<Staging, RunDirError> {
        if !plain(name) || name == CURRENT {
            return Err(RunDirError::Serialize {
                path: self.root.join(name),
                message: "a snapshot needs a plain directory name".into(),
            });
        }
        std::fs::create_dir_all(&self.root).map_err(io_err(&self.root))?;
        let keep = self.pointer()?;
        self.remove_others(keep.as_deref().map(std::ffi::OsStr::new));
        static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = self
            .root
            .join(format!("{STAGING_PREFIX}{}.{n}", std::process::id()));
        std::fs::create_dir(&dir).map_err(io_err(&dir))?;
        Ok(Staging {
            root: self.root.clone(),
            dir,
            name: name.to_string(),
            committed: false,
        })
    }

    /// Removes every snapshot and staging directory except `keep` (best effort: a directory
    /// that cannot be removed is left for the next save).
    fn remove_others(&self, keep: Option<&std::ffi::OsStr>) {
        let Ok(entries) = std::fs::read_dir(&self.root) else {
            return;
        };
        for entry in entries.flatten() {
            let name = entry.file_name();
            let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
            if is_dir && Some(name.as_os_str()) != keep {
                let _ = std::fs::remove_dir_all(entry.path());
            }
        }
    }
}

impl Staging {
    /// Where the snapshot's files go.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// The path of one file of the snapshot.
    pub fn file(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Commits the snapshot (see the module documentation) and returns its directory. The
    /// files must be complete and synced (the writers of [`super`] sync every file).
    ///
    /// Errors: [`RunDirError::Io`]; the previous snapshot stays committed.
    pub fn commit(mut self) -> Result<PathBuf, RunDirError> {
        sync_dir(&self.dir).map_err(io_err(&self.dir))?;
        let target = self.root.join(&self.name);
        if target.exists() {
            // An uncommitted snapshot of the same name (a kill after its rename, before
            // CURRENT); the committed one is never overwritten in place.
            if StateDir::new(&self.root).pointer()?.as_deref() == Some(self.name.as_str()) {
                return Err(RunDirError::Serialize {
                    path: target,
                    message: "is the committed snapshot; a new save needs a new name".into(),
                });
            }
            std::fs::remove_dir_all(&target).map_err(io_err(&target))?;
        }
        std::fs::rename(&self.dir, &target).map_err(io_err(&target))?;
        sync_dir(&self.root).map_err(io_err(&self.root))?;
        write_atomic(
            &self.root.join(CURRENT),
            format!("{}\n", self.name).as_bytes(),
        )?;
        self.committed = true;
        StateDir::new(&self.root).remove_others(Some(std::ffi::OsStr::new(&self.name)));
        Ok(target)
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("apprentice-state-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn commits_replace_the_snapshot_and_clean_up() {
        let root = scratch("commit");
        let state = StateDir::new(&root);
        assert_eq!(state.committed("progress.json").unwrap(), None);
        let s = state.begin("iteration-000001").unwrap();
        write_atomic(&s.file("progress.json"), b"1").unwrap();
        let first = s.commit().unwrap();
        assert_eq!(
            state.committed("progress.json").unwrap(),
            Some(first.clone())
        );
        // A save that is dropped before its commit changes nothing.
        let s = state.begin("iteration-000002").unwrap();
        write_atomic(&s.file("progress.json"), b"2").unwrap();
        let staged = s.path().to_path_buf();
        drop(s);
        assert!(!staged.exists());
        assert_eq!(
            state.committed("progress.json").unwrap(),
            Some(first.clone())
        );
        // A kill after the rename but before CURRENT: the reader still sees iteration 1,
        // and the next save of iteration 2 replaces the orphan.
        std::fs::create_dir_all(root.join("iteration-000002")).unwrap();
        std::fs::create_dir_all(root.join(".staging.999999.0")).unwrap();
        assert_eq!(
            state.committed("progress.json").unwrap(),
            Some(first.clone())
        );
        let s = state.begin("iteration-000002").unwrap();
        assert!(!root.join(".staging.999999.0").exists());
        write_atomic(&s.file("progress.json"), b"2").unwrap();
        let second = s.commit().unwrap();
        assert_eq!(std::fs::read(second.join("progress.json")).unwrap(), b"2");
        assert!(
            !first.exists(),
            "the older snapshot is removed after the commit"
        );
        let left: Vec<_> = std::fs::read_dir(&root).unwrap().flatten().collect();
        assert_eq!(left.len(), 2, "CURRENT and one snapshot: {left:?}");
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn a_corrupt_pointer_and_legacy_states() {
        let root = scratch("corrupt");
        std::fs::create_dir_all(&root).unwrap();
        write_atomic(&root.join("progress.json"), b"{}").unwrap();
        let state = StateDir::new(&root);
        assert_eq!(
            state.committed("progress.json").unwrap(),
            Some(root.clone())
        );
        write_atomic(&root.join(CURRENT), b"iteration-000007\n").unwrap();
        let err = state.committed("progress.json").unwrap_err().to_string();
        assert!(err.contains("iteration-000007"), "{err}");
        write_atomic(&root.join(CURRENT), b"../elsewhere\n").unwrap();
        assert!(state.committed("progress.json").is_err());
        assert!(state.begin("../x").is_err());
        let _ = std::fs::remove_dir_all(&root);
    }
}

//! The peers' runner: the Python interpreter of `../shared/peers`' environment and its
//! scripts, each run as a subprocess that prints its figure after the colon of its last line.
//! Benchmarks call it once per round, between rounds of their own (A/B interleaved).

use std::path::{Path, PathBuf};
use std::process::Command;

use super::PerfError;

/// The peers' Python: `python` if given, else `$PEERS_VENV/bin/python`, else
/// `~/.cache/apprentice/peers-venv/bin/python`.
pub fn python(python: Option<&PathBuf>) -> PathBuf {
    python.cloned().unwrap_or_else(|| {
        let venv = std::env::var_os("PEERS_VENV").map_or_else(
            || {
                PathBuf::from(std::env::var_os("HOME").unwrap_or_default())
                    .join(".cache/apprentice/peers-venv")
            },
            PathBuf::from,
        );
        venv.join("bin/python")
    })
}

/// Whether `python` exists and imports every module of `modules` (e.g. `"torch"`).
pub fn imports(python: &Path, modules: &str) -> bool {
    python.is_file()
        && Command::new(python)
            .args(["-c", &format!("import {modules}")])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
}

/// Runs `script` with `args` (the ADROIT models' directory in `ADROIT_DIR`) and parses the
/// number after the colon on its last line; `None` when the interpreter or the script is
/// missing (the peers are not set up).
///
/// Errors: [`PerfError::Peer`] for a script that fails (its standard error) or whose last line
/// holds no number.
pub fn run(python: &Path, script: &Path, args: &[&str]) -> Result<Option<f64>, PerfError> {
    if !python.is_file() || !script.is_file() {
        return Ok(None);
    }
    let out = Command::new(python)
        .arg(script)
        .args(args)
        .env("ADROIT_DIR", crate::models::adroit_dir())
        .output()
        .map_err(|e| PerfError::Peer(format!("running {}: {e}", script.display())))?;
    if !out.status.success() {
        return Err(PerfError::Peer(format!(
            "python peer failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.lines().last().unwrap_or_default();
    last.split(':')
        .nth(1)
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse::<f64>().ok())
        .map(Some)
        .ok_or_else(|| PerfError::Peer(format!("cannot parse the peer's output {last:?}")))
}

/// A peer's figure over rounds, or why there is none: the best value (by `better`) of the
/// rounds it ran, or the note of the first round that could not run.
#[derive(Debug, Clone, Default)]
pub struct PeerRounds {
    /// The values of the rounds that ran, in order.
    pub values: Vec<f64>,
    /// Why a round could not run (not set up, an error), if one could not.
    pub note: Option<String>,
}

impl PeerRounds {
    /// Records one round's outcome of [`run`].
    pub fn record(&mut self, outcome: Result<Option<f64>, PerfError>, setup: &str) {
        match outcome {
            Ok(Some(v)) => self.values.push(v),
            Ok(None) => {
                self.note
                    .get_or_insert_with(|| format!("skipped (run `{setup}` to set up the peers)"));
            }
            Err(e) => {
                self.note.get_or_insert_with(|| format!("skipped ({e})"));
            }
        }
    }

    /// Whether every round so far ran (keep running the peer).
    pub fn ok(&self) -> bool {
        self.note.is_none()
    }

    /// The smallest value (a time), if any round ran.
    pub fn min(&self) -> Option<f64> {
        self.values.iter().copied().reduce(f64::min)
    }

    /// The largest value (a rate), if any round ran.
    pub fn max(&self) -> Option<f64> {
        self.values.iter().copied().reduce(f64::max)
    }
}

/// The worker pool of `threads` threads (default: all cores).
///
/// Errors: [`PerfError::Pool`].
pub fn pool(threads: Option<usize>) -> Result<(usize, rayon::ThreadPool), PerfError> {
    let threads =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    Ok((
        threads,
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?,
    ))
}

/// The engine this build runs (`2.2.2` or `4.0.1`).
pub fn engine() -> &'static str {
    if cfg!(feature = "mujoco4") {
        "4.0.1"
    } else {
        "2.2.2"
    }
}

//! The peers' runner: the Python interpreter of `../shared/peers`' environment and its
//! scripts, each run as a subprocess that prints its figure after the colon of its last line.
//! Benchmarks call it once per round, between rounds of their own (A/B interleaved).

use std::path::{Path, PathBuf};
use std::process::Command;

use super::PerfError;

/// Where the peers are: the flags every benchmark with a peer shares.
#[derive(Debug, Clone, clap::Args)]
pub struct PeerArgs {
    /// Python interpreter of the peers' environment (default: $PEERS_VENV/bin/python or
    /// ~/.cache/apprentice/peers-venv/bin/python); a peer's figure is skipped if it is missing.
    #[arg(long)]
    pub python: Option<PathBuf>,
    /// Directory of the peer scripts.
    #[arg(long = "peers", default_value = "../shared/peers")]
    pub dir: PathBuf,
}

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

/// The median of `values` (NaN for none): a benchmark's figure from per-round ratios, each
/// taken between two measurements of the same minute.
pub fn median(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.to_vec();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Per-round figures as printed (three decimals, space-separated).
pub fn joined(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format!("{v:.3}"))
        .collect::<Vec<_>>()
        .join(" ")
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

#[cfg(test)]
mod tests {
    use super::*;

    fn script(name: &str, body: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("apprentice-peers-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, body).unwrap();
        path
    }

    #[test]
    fn a_peer_prints_its_figure_last_and_failures_are_notes() {
        let sh = Path::new("/bin/sh");
        let good = script(
            "good.sh",
            "echo warming up\necho \"peer_rate: 3.5 steps/s\"\n",
        );
        assert_eq!(run(sh, &good, &[]).unwrap(), Some(3.5));
        let bad = script("bad.sh", "echo broken >&2\nexit 3\n");
        let e = run(sh, &bad, &[]).unwrap_err().to_string();
        assert!(e.contains("broken"), "{e}");
        let garbage = script("garbage.sh", "echo no number here\n");
        assert!(run(sh, &garbage, &[]).is_err());
        // Not set up: no interpreter, or no script.
        assert_eq!(
            run(Path::new("/nonexistent/python"), &good, &[]).unwrap(),
            None
        );
        assert_eq!(run(sh, Path::new("/nonexistent.py"), &[]).unwrap(), None);

        let mut rounds = PeerRounds::default();
        rounds.record(run(sh, &good, &[]), "setup");
        rounds.record(Ok(Some(2.0)), "setup");
        assert!(rounds.ok());
        assert_eq!((rounds.min(), rounds.max()), (Some(2.0), Some(3.5)));
        rounds.record(Ok(None), "bash setup.sh");
        assert!(!rounds.ok());
        assert!(rounds.note.as_deref().unwrap().contains("bash setup.sh"));
        std::fs::remove_dir_all(good.parent().unwrap()).ok();
    }

    #[test]
    fn figures_keep_their_order_and_split_at_the_first_colon() {
        let mut f = crate::perf::Figures::new();
        f.text("task", "peg3d");
        f.value("ratio", 1.23456, 3);
        f.line("model: a: b");
        f.line("# a note");
        assert_eq!(f.get("ratio"), Some("1.235"));
        assert_eq!(f.get("model"), Some("a: b"));
        assert_eq!(
            f.to_string(),
            "task: peg3d\nratio: 1.235\nmodel: a: b\n# a note\n"
        );
        assert_eq!(f.lines().last(), Some(("# a note", "")));
    }

    #[test]
    fn the_median_of_rounds() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
        assert_eq!(joined(&[1.0, 2.25]), "1.000 2.250");
    }
}

//! `bench py`: our Python package's vectorized ADROIT environment (random actions, 8
//! environments on 2 worker threads) against gymnasium-robotics' environment, both driven from
//! Python in one process, interleaved in rounds (python/bench/pyenv_vs_gymnasium.py). Prints
//! `pyenv_vs_gymnasium` (targets ≥ 1.3 on MuJoCo 2.2.2, ≥ 2.3 on 4.0.1) and, beside it in the
//! same rounds, `raw_bound_vs_gymnasium`: the peer's engine stepping the peer's model alone in
//! `--threads` processes, over the peer. Needs the peers' environment with our package in it:
//! `bash ../shared/peers/setup.sh` then `~/.cache/apprentice/peers-venv/bin/pip install
//! ./python`; the engine measured is the installed package's.

use std::path::PathBuf;
use std::process::Command;

use super::{Figures, PerfError, peers};

/// Options of `bench py`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// The ADROIT task.
    #[arg(long, default_value = "relocate")]
    pub task: String,
    /// Our environments (stepped together).
    #[arg(long, default_value_t = 8)]
    pub num_envs: usize,
    /// Our worker threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Environment steps per round (each side).
    #[arg(long, default_value_t = 2000)]
    pub steps: usize,
    /// Interleaved rounds.
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    /// Python interpreter of the peers' environment (default as for `sim`).
    #[arg(long)]
    pub python: Option<PathBuf>,
}

/// Runs `bench py` (module docs): the script's `name: value` lines are the figures.
///
/// Errors: [`PerfError::Peer`] when the peers' environment is missing, lacks our package or
/// gymnasium-robotics, or the script fails.
pub fn run(args: &Args) -> Result<Figures, PerfError> {
    let python = peers::python(args.python.as_ref());
    if !python.is_file() {
        return Err(PerfError::Peer(format!(
            "{} not found: set up the peers (bash ../shared/peers/setup.sh)",
            python.display()
        )));
    }
    if !peers::imports(&python, "apprentice, gymnasium_robotics") {
        return Err(PerfError::Peer(format!(
            "{} cannot import apprentice and gymnasium_robotics: install our package into it \
             ({} -m pip install ./python)",
            python.display(),
            python.display()
        )));
    }
    let script =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("python/bench/pyenv_vs_gymnasium.py");
    let output = Command::new(&python)
        .arg(&script)
        .arg(&args.task)
        .args(["--num-envs", &args.num_envs.to_string()])
        .args(["--threads", &args.threads.to_string()])
        .args(["--steps", &args.steps.to_string()])
        .args(["--rounds", &args.rounds.to_string()])
        .env("ADROIT_DIR", crate::models::adroit_dir())
        .output()
        .map_err(|e| PerfError::Peer(format!("running {}: {e}", script.display())))?;
    if !output.status.success() {
        return Err(PerfError::Peer(format!(
            "{} failed ({}): {}",
            script.display(),
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        )));
    }
    let mut out = Figures::new();
    for line in String::from_utf8_lossy(&output.stdout).lines() {
        out.line(line);
    }
    Ok(out)
}

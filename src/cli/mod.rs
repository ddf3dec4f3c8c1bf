//! What the binaries share, as library code (tested like the rest): the shared flags
//! ([`Common`]), the one config loader ([`config`]), logging, `--model` resolution, and the
//! subcommands themselves — [`learning`] (`demos`, `bc`, `dagger`, `eval` on every task),
//! [`pg`] (`reinforce`, `npg`, `dapg`, `ppo` on every task), [`gps`] (guided policy search
//! on the planning tasks),
//! [`planning`] (the planning tasks' binaries: `plan`, `mpc`, `gps` and the learning commands) and
//! [`adroit`] (the ADROIT binaries: `mpc` with the sampling expert and the learning
//! commands). A task binary is a few lines that call [`planning::main`] or [`adroit::main`].

pub mod adroit;
pub mod config;
pub mod gps;
pub mod learning;
pub mod pg;
pub mod planning;
pub mod run;
pub mod video;

use std::path::PathBuf;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::Args;

use crate::models::ModelPathError;

/// Flags every task binary has.
#[derive(Args, Debug, Clone)]
pub struct Common {
    /// Swap in another MJCF file of the same task (same joints, sites, bodies and actuators);
    /// default: the task's own model.
    #[arg(long, value_name = "FILE.xml", global = true)]
    pub model: Option<PathBuf>,
    /// A TOML config merged over the task's defaults (see the `config.toml` a run writes for
    /// every field and its value; passing it back reproduces the run).
    #[arg(long, value_name = "FILE.toml", global = true)]
    pub config: Option<PathBuf>,
    /// Run directory (default: runs/<task>/<unix-time>-<command>). Rerunning a learning
    /// command on the same directory resumes it.
    #[arg(long, value_name = "DIR", global = true)]
    pub out: Option<PathBuf>,
    /// Seed of everything random (resets, noise, networks); overrides the config's
    /// `[run] seed` (default 0).
    #[arg(long, global = true)]
    pub seed: Option<u64>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, global = true, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub threads: Option<u64>,
    /// Let a command that does not resume (`plan`, `mpc`, `gps`, `bc`, `eval`) replace the
    /// results of an earlier run in `--out`; without it such a rerun is refused.
    #[arg(long, global = true)]
    pub overwrite: bool,
}

impl Common {
    /// Sets up the global thread pool (`--threads`, else all cores) and returns its size. A
    /// pool set up before (a second command in one process) is kept; asking it for another
    /// size is an error.
    pub fn thread_pool(&self) -> anyhow::Result<usize> {
        let threads = self.threads.map_or_else(
            || std::thread::available_parallelism().map_or(1, |n| n.get()),
            |t| t as usize,
        );
        if rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()
            .is_err()
        {
            let current = rayon::current_num_threads();
            if self.threads.is_some() && current != threads {
                anyhow::bail!(
                    "--threads {threads}: this process already runs {current} worker threads"
                );
            }
            return Ok(current);
        }
        Ok(threads)
    }
}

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

/// Resolves a `--model` argument: a registered task's name ([`crate::task::registry`]:
/// `relocate`, `cartpole` …) becomes its model file (for ADROIT the fetched one; an error says
/// how to fetch it); anything else is taken as an MJCF path. Returns (short name for output,
/// path).
pub fn resolve_model(arg: &str) -> Result<(String, PathBuf), ModelPathError> {
    crate::task::registry::resolve_model(arg)
}

/// The saved `config.toml` of the run directory `--out` names, for a resumable command
/// ([`RESUMABLE`]) rerun there: the layer that keeps a run's recorded settings when a task
/// file changed since ([`config::task_layers`]). `None` for other commands or without `--out`.
pub fn saved_config(common: &Common, command: &str) -> Option<PathBuf> {
    let out = common.out.as_ref()?;
    RESUMABLE
        .contains(&command)
        .then(|| out.join("config.toml"))
        .filter(|p| p.is_file())
}

/// The commands that resume a saved run when rerun on the same `--out`.
pub const RESUMABLE: [&str; 6] = ["dagger", "reinforce", "npg", "dapg", "ppo", "mdgps"];

/// The settings a resumed run may change: the iteration budget and the success to stop at
/// (the iterations already run do not depend on them), the size of the final evaluation, and
/// whether `mdgps` then runs its comparison (and to what budget).
pub const RESUME_MAY_CHANGE: [&str; 6] = [
    "pg.learner.iterations",
    "pg.learner.stop_at_success",
    "pg.final_episodes",
    "mdgps.iterations",
    "run.compare",
    "mdgps_compare.budget_factor",
];

/// The commands that add to their run directory on a rerun rather than replace it (`demos`
/// appends to its dataset, numbering on).
pub const APPENDING: [&str; 1] = ["demos"];

/// Writes the run's `config.toml`. For a resumable command ([`RESUMABLE`]) whose run
/// directory already holds a `config.toml`, first compares the two and refuses, naming every
/// setting that differs (apart from [`RESUME_MAY_CHANGE`]), before anything is overwritten.
/// Any other command ([`APPENDING`] aside) refuses a run directory that holds a `config.toml`
/// unless `overwrite` (`--overwrite`).
///
/// Errors: the saved config is unreadable, a setting differs, the directory holds another run,
/// the file cannot be written.
pub fn write_run_config<C: serde::Serialize>(
    run: &crate::io::run_dir::RunDir,
    config: &C,
    command: &str,
    overwrite: bool,
) -> anyhow::Result<()> {
    let path = run.file("config.toml");
    let current = toml::Table::try_from(config)?;
    if !RESUMABLE.contains(&command)
        && !APPENDING.contains(&command)
        && !overwrite
        && path.is_file()
    {
        anyhow::bail!(
            "{} already holds a run ({}); `{command}` does not resume, so rerunning it there \
             would replace that run's files: use a new --out directory, or pass --overwrite",
            run.path().display(),
            path.display()
        );
    }
    if RESUMABLE.contains(&command) && path.is_file() {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| anyhow::anyhow!("reading the saved {}: {e}", path.display()))?;
        let saved: toml::Table = toml::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "the saved {} is not valid TOML ({e}); use a new --out directory",
                path.display()
            )
        })?;
        let diff = config::differences(&saved, &current, &RESUME_MAY_CHANGE);
        if !diff.is_empty() {
            anyhow::bail!(
                "{} holds a run with other settings; resuming it would mix two runs:\n  {}\n\
                 rerun with the same flags and config (or `--config {}`), or use a new --out directory",
                run.path().display(),
                diff.join("\n  "),
                path.display()
            );
        }
    }
    run.write_toml("config.toml", config)?;
    Ok(())
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);
static HANDLER: OnceLock<bool> = OnceLock::new();

/// Installs the Ctrl-C handler (once per process): the first Ctrl-C sets the flag
/// [`interrupted`] reads (a long command finishes its current iteration, saves and exits with a
/// message that says how to resume); a second one exits at once (status 130). Returns whether
/// the handler is installed (false if another handler holds the signal).
pub fn install_interrupt_handler() -> bool {
    *HANDLER.get_or_init(|| {
        ctrlc::set_handler(|| {
            if INTERRUPTED.swap(true, Ordering::SeqCst) {
                eprintln!("\ninterrupted twice: exiting without saving the current iteration");
                std::process::exit(130);
            }
            eprintln!("\ninterrupted: finishing the running iteration or episodes, then saving (Ctrl-C again to exit now)");
        })
        .is_ok()
    })
}

/// Whether Ctrl-C was pressed since [`install_interrupt_handler`].
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// What a command returns when Ctrl-C stopped it after it saved what was complete: the
/// message says what was kept and how to resume. [`exit`] prints it without a backtrace.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

/// The error of a command that Ctrl-C stopped (see [`Interrupted`]).
pub fn stopped(message: String) -> anyhow::Error {
    Interrupted(message).into()
}

/// A binary's exit: success is 0; an error is printed by [`report`] and exits with 1. An
/// [`Interrupted`] run prints its message only (no backtrace, whatever `RUST_BACKTRACE` says:
/// nothing failed).
pub fn exit(result: anyhow::Result<()>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<Interrupted>().is_some() => {
            eprintln!("{e:#}");
            std::process::ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("{}", report(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// What [`exit`] prints for an error, in anyhow's layout: `Error: ` and the message, then under
/// `Caused by:` each cause whose message the one before it in the chain does not already
/// contain (most of this library's errors name their cause in their own message, so the chain
/// would say it twice), then the backtrace where `RUST_BACKTRACE` (or `RUST_LIB_BACKTRACE`)
/// asked anyhow to capture one.
pub fn report(e: &anyhow::Error) -> String {
    let mut out = format!("Error: {e}");
    let mut previous = e.to_string();
    let mut causes = Vec::new();
    for cause in e.chain().skip(1) {
        let text = cause.to_string();
        if !previous.contains(&text) {
            causes.push(text.clone());
        }
        previous = text;
    }
    // A cause of several lines keeps them under its first, indented as anyhow does.
    let indented = |text: &str, first: &str, rest: &str| {
        let mut lines = text.lines();
        let mut block = format!("\n{first}{}", lines.next().unwrap_or(""));
        for line in lines {
            block.push_str(&format!("\n{rest}{line}"));
        }
        block
    };
    match causes.as_slice() {
        [] => {}
        [one] => {
            out.push_str("\n\nCaused by:");
            out.push_str(&indented(one, "    ", "    "));
        }
        many => {
            out.push_str("\n\nCaused by:");
            for (i, cause) in many.iter().enumerate() {
                out.push_str(&indented(cause, &format!("    {i}: "), "       "));
            }
        }
    }
    let backtrace = e.backtrace();
    if backtrace.status() == std::backtrace::BacktraceStatus::Captured {
        out.push_str(&format!("\n\nStack backtrace:\n{backtrace}"));
    }
    out
}

//! `bench sim`: the simulation layer against raw MuJoCo — step overhead (`step_vs_raw`, our
//! `Data::step` over a raw FFI `mj_step` loop, same process), rollout scaling from one thread
//! to all (`rollout_<n>t_vs_1t`) beside MuJoCo's own `testspeed` scaling in the same rounds
//! (`rollout_scaling_vs_testspeed`: ours over testspeed's; ../shared/peers/testspeed.sh),
//! trajectory finite differences (`fd_vs_ideal`, `fd_vs_mjd`, `fd_vs_python`) and the two
//! engines (`engine4_vs_engine2`, against the other engine's build of `bench`).

use std::path::PathBuf;
use std::process::Command;

use super::peers::{self, PeerRounds};
use super::{Figures, PerfError};
use crate::sim::{Model, mujoco_version};

/// How the peers are set up.
const SETUP: &str = "bash ../shared/peers/setup.sh";

/// Options of `bench sim`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Model: an ADROIT task name (relocate, door, hammer, pen) or an MJCF path.
    #[arg(long, default_value = "relocate")]
    pub model: String,
    /// Worker threads for the parallel figures (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Steps per round of the step comparison.
    #[arg(long, default_value_t = 4000)]
    pub steps: usize,
    /// Interleaved rounds per comparison.
    #[arg(long, default_value_t = 6)]
    pub rounds: usize,
    /// Knots of the linearized trajectory.
    #[arg(long, default_value_t = 50)]
    pub knots: usize,
    /// Substeps per control step (ADROIT's frame skip is 5).
    #[arg(long, default_value_t = 5)]
    pub substeps: usize,
    /// Steps per thread of each testspeed run.
    #[arg(long, default_value_t = 20000)]
    pub testspeed_steps: usize,
    /// The peers (their Python, their scripts).
    #[command(flatten)]
    pub peers: super::peers::PeerArgs,
    /// The other engine's build of this benchmark, for `engine4_vs_engine2`.
    #[arg(long)]
    pub other_engine: Option<PathBuf>,
}

/// A model by task name or path.
fn load(arg: &str) -> Result<(String, Model), PerfError> {
    let (name, path) = crate::task::registry::resolve_model(arg)?;
    Ok((name, Model::from_xml_path(path)?))
}

/// MuJoCo's testspeed on the model at `threads` threads (steps/s over all threads), `None`
/// when it is not installed.
fn testspeed(args: &Args, threads: usize) -> Result<Option<f64>, PerfError> {
    let script = args.peers.dir.join("testspeed.sh");
    let installed = Command::new("sh")
        .args(["-c", "command -v mujoco-testspeed"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !script.is_file() || !installed {
        return Ok(None);
    }
    peers::run(
        std::path::Path::new("/bin/bash"),
        &script,
        &[
            &args.model,
            &args.testspeed_steps.to_string(),
            &threads.to_string(),
        ],
    )
}

/// Our `Data::step` rate on one thread, steps/s (`bench step-rate`, which `bench sim` runs in
/// the other engine's build).
pub fn step_rate(model: &Model, steps: usize) -> Result<f64, PerfError> {
    Ok(super::compare_step(model, steps, 1)?.ours_steps_per_s)
}

/// Where the other engine's build of `bench` is by default.
fn other_engine_default() -> PathBuf {
    let dir = if cfg!(feature = "mujoco4") {
        "engine2"
    } else {
        "mujoco4"
    };
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("target")
        .join(dir)
        .join("release/bench")
}

/// Runs `bench step-rate` of another build and parses its rate.
fn other_engine_rate(bench: &PathBuf, model: &str, steps: usize) -> Result<f64, PerfError> {
    let out = Command::new(bench)
        .args(["step-rate", "--model", model, "--steps", &steps.to_string()])
        .output()
        .map_err(|e| PerfError::Peer(format!("running {}: {e}", bench.display())))?;
    if !out.status.success() {
        return Err(PerfError::Peer(format!(
            "{} failed: {}",
            bench.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    text.lines()
        .find_map(|l| l.strip_prefix("steps_per_s: "))
        .and_then(|v| v.trim().parse().ok())
        .ok_or_else(|| PerfError::Peer(format!("no steps_per_s in {text:?}")))
}

/// 4.0.1 over 2.2.2 step throughput, interleaved with the other build, if it exists.
fn engine_comparison(args: &Args, model: &Model) -> Result<Option<f64>, PerfError> {
    let bench = args
        .other_engine
        .clone()
        .unwrap_or_else(other_engine_default);
    if !bench.is_file() {
        return Ok(None);
    }
    let (mut own_secs, mut other_secs) = (0.0, 0.0);
    for round in 0..args.rounds.max(2) {
        let (a, b) = if round % 2 == 0 {
            let a = step_rate(model, args.steps)?;
            (a, other_engine_rate(&bench, &args.model, args.steps)?)
        } else {
            let b = other_engine_rate(&bench, &args.model, args.steps)?;
            (step_rate(model, args.steps)?, b)
        };
        own_secs += 1.0 / a;
        other_secs += 1.0 / b;
    }
    Ok(Some(if cfg!(feature = "mujoco4") {
        other_secs / own_secs
    } else {
        own_secs / other_secs
    }))
}

fn python_peer_us(args: &Args, model: &str) -> Result<Option<f64>, PerfError> {
    let python = peers::python(args.peers.python.as_ref());
    peers::run(
        &python,
        &args.peers.dir.join("py_transitionfd.py"),
        &[model],
    )
}

/// Runs `bench sim` (module docs).
///
/// Errors: the model's (a name or path that does not resolve, XML the engine refuses), the
/// simulator's; a peer that runs but fails is a note, not an error.
pub fn run(args: &Args) -> Result<Figures, PerfError> {
    let mut out = Figures::new();
    let (name, model) = load(&args.model)?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let s = model.sizes();
    out.line(format!("mujoco_version: {}", mujoco_version()));
    out.line(format!(
        "model: {name} (nq {} nv {} nu {} na {})",
        s.nq, s.nv, s.nu, s.na
    ));
    out.line(format!("threads: {threads}"));

    // 1. Step overhead.
    let step = super::compare_step(&model, args.steps, args.rounds)?;
    out.line(format!("raw_steps_per_s: {:.0}", step.raw_steps_per_s));
    out.line(format!("our_steps_per_s: {:.0}", step.ours_steps_per_s));
    out.line(format!("step_vs_raw: {:.3}", step.ratio()));
    let step_time = 1.0 / step.raw_steps_per_s;

    // 2. Rollout scaling, interleaved with MuJoCo's own testspeed at one and `threads`
    //    threads (how far this machine scales a bare MuJoCo loop in the same minutes).
    let (_, one) = peers::pool(Some(1))?;
    let (_, many) = peers::pool(Some(threads))?;
    let rollouts = 4 * threads.max(2);
    let (mut t1, mut tn) = (0.0, 0.0);
    let (mut speed1, mut speedn) = (PeerRounds::default(), PeerRounds::default());
    // Each round's own scaling beside testspeed's of the same minute: the median of those
    // ratios is the figure (a slow minute slows both sides of its round).
    let mut ours_scaling = Vec::new();
    for round in 0..args.rounds.max(2) {
        let seed = round as u64;
        let a =
            one.install(|| super::rollout_throughput(&model, rollouts, 100, args.substeps, seed))?;
        let b =
            many.install(|| super::rollout_throughput(&model, rollouts, 100, args.substeps, seed))?;
        t1 += 1.0 / a.0;
        tn += 1.0 / b.0;
        ours_scaling.push(b.0 / a.0);
        if speed1.ok() && speedn.ok() {
            speed1.record(testspeed(args, 1), SETUP);
            speedn.record(testspeed(args, threads), SETUP);
        }
    }
    out.line(format!(
        "rollout_steps_per_s_1t: {:.0}",
        args.rounds.max(2) as f64 / t1
    ));
    out.line(format!(
        "rollout_steps_per_s_{threads}t: {:.0}",
        args.rounds.max(2) as f64 / tn
    ));
    out.line(format!("rollout_{threads}t_vs_1t: {:.3}", t1 / tn));
    match (speed1.max(), speedn.max(), speed1.note.or(speedn.note)) {
        (Some(a), Some(b), None) => {
            out.line(format!("testspeed_steps_per_s_1t: {a:.0}"));
            out.line(format!("testspeed_steps_per_s_{threads}t: {b:.0}"));
            out.line(format!("testspeed_{threads}t_vs_1t: {:.3}", b / a));
            let ratios: Vec<f64> = ours_scaling
                .iter()
                .zip(speed1.values.iter().zip(&speedn.values))
                .map(|(ours, (one, many))| ours / (many / one))
                .collect();
            out.line(format!(
                "rollout_scaling_vs_testspeed_rounds: {}",
                super::peers::joined(&ratios)
            ));
            out.line(format!(
                "rollout_scaling_vs_testspeed: {:.3}",
                super::peers::median(&ratios)
            ));
        }
        (_, _, note) => out.line(format!(
            "rollout_scaling_vs_testspeed: {}",
            note.unwrap_or_else(|| "skipped".into())
        )),
    }

    // 3. Trajectory linearization at the control step.
    let (states, ctrls) = super::noisy_trajectory(&model, args.knots, args.substeps, 200)?;
    let runs_per_knot = (1 + s.nu + s.na + 2 * s.nv) as f64;
    let fd_secs = many.install(|| -> Result<f64, PerfError> {
        let mut lin = super::trajectory_linearizer(&model, args.substeps)?;
        Ok(super::time_trajectory_fd(
            &model, &mut lin, &states, &ctrls, 3,
        )?)
    })?;
    let ideal =
        args.knots as f64 * runs_per_knot * args.substeps as f64 * step_time / threads as f64;
    out.line(format!(
        "fd_seconds_T{}_k{}: {:.4}",
        args.knots, args.substeps, fd_secs
    ));
    out.line(format!("fd_ideal_seconds: {ideal:.4}"));
    out.line(format!("fd_vs_ideal: {:.3}", ideal / fd_secs));

    // 4. One-step linearization (k = 1), ours on all threads against mjd_transitionFD on one
    //    thread and the Python peer, interleaved in rounds; the best time of each is kept
    //    (these machines are noisy: the minimum is the least disturbed measurement).
    let mut lin1 = many.install(|| super::trajectory_linearizer(&model, 1))?;
    let (mut fd1_secs, mut mjd_secs, mut python_secs) = (f64::MAX, f64::MAX, f64::MAX);
    let mut python_note = None;
    for _ in 0..args.rounds.clamp(2, 4) {
        fd1_secs = fd1_secs.min(
            many.install(|| super::time_trajectory_fd(&model, &mut lin1, &states, &ctrls, 2))?,
        );
        mjd_secs = mjd_secs.min(super::time_mjd_per_knot(&model, &states, 2)?);
        if python_note.is_none() {
            match python_peer_us(args, &args.model) {
                Ok(Some(us)) => python_secs = python_secs.min(us * 1e-6 * args.knots as f64),
                Ok(None) => {
                    python_note = Some(
                        "skipped (run `bash ../shared/peers/setup.sh` to set up the peers)"
                            .to_string(),
                    )
                }
                Err(e) => python_note = Some(format!("skipped ({e})")),
            }
        }
    }
    out.line(format!("fd_seconds_T{}_k1: {:.4}", args.knots, fd1_secs));
    out.line(format!("mjd_seconds_T{}_1t: {:.4}", args.knots, mjd_secs));
    out.line(format!("fd_vs_mjd: {:.3}", mjd_secs / fd1_secs));

    // 5. Python peer (MuJoCo 4.0.1 bindings), if set up.
    match python_note {
        None => {
            out.line(format!(
                "python_mjd_seconds_T{}: {python_secs:.4}",
                args.knots
            ));
            out.line(format!("fd_vs_python: {:.3}", python_secs / fd1_secs));
        }
        Some(note) => out.line(format!("fd_vs_python: {note}")),
    }

    // 6. The two engines, both from this library.
    match engine_comparison(args, &model)? {
        Some(ratio) => out.line(format!("engine4_vs_engine2: {ratio:.3}")),
        None => out.line(format!(
            "engine4_vs_engine2: skipped (build the other engine first: {})",
            if cfg!(feature = "mujoco4") {
                "cargo build --release --bin bench --target-dir target/engine2"
            } else {
                "scripts/fetch-mujoco4 && cargo build --release --features mujoco4 --bin bench \
                 --target-dir target/mujoco4"
            }
        )),
    }
    Ok(out)
}

//! Benchmarks that print ratios measured in one run.
//!
//! `cargo run --release --bin bench -- sim` prints one `name: value` line per figure of the
//! simulation layer (see `bench sim --help`).
use std::path::PathBuf;
use std::process::Command;

use anyhow::{Context, Result, bail};
use apprentice::models;
use apprentice::perf;
use apprentice::sim::{Model, mujoco_version};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    about = "apprentice benchmarks: ratios against raw MuJoCo, mjd_transitionFD and the Python peers"
)]
struct Cli {
    #[command(subcommand)]
    command: Command_,
}

#[derive(Subcommand)]
enum Command_ {
    /// Simulation layer: step overhead, rollout scaling, trajectory finite differences.
    ///
    /// Prints, one `name: value` line each:
    ///
    /// - `step_vs_raw`: our Data::step over a raw FFI mj_step loop, same process (target 0.97);
    /// - `rollout_2t_vs_1t`: two-thread over one-thread rollout throughput (target 1.8);
    /// - `fd_vs_ideal`: T-knot linearization at the control step against
    ///   T x (1 + nu + na + 2 nv) x k x step time / threads (target 0.85);
    /// - `fd_vs_mjd`: T knots of one step each, ours on all threads, against
    ///   mjd_transitionFD per knot on one thread;
    /// - `fd_vs_python`: the same against the Python bindings' mjd_transitionFD (MuJoCo
    ///   4.0.1), when ../shared/peers is set up;
    /// - `engine4_vs_engine2`: step throughput of this build's engine against the other
    ///   engine's build of this benchmark (MuJoCo 4.0.1 over 2.2.2), interleaved, when that
    ///   build exists: `target/engine2/release/bench` for a `mujoco4` build,
    ///   `target/mujoco4/release/bench` for a default build (or `--other-engine PATH`).
    Sim(SimArgs),
    /// One iLQG iteration on ../shared/peers/ilqr_numpy.py's problem (ADROIT relocate, T = 50
    /// stages, tangent-space state, quadratic posture tracking): the time split into finite
    /// differences (with the first backward pass, which runs alongside them: its thread time
    /// there is printed as `..._backward_overlapped_ms`), backward pass after them and line
    /// search; `ilqg_vs_ideal` (the iteration against the
    /// FD and line-search step-equivalents at the raw step rate over the threads; target 0.8);
    /// `ilqg_vs_numpy` (against ilqr_numpy.py's whole iteration, run in the same benchmark:
    /// rounds of ours then the peer's, the best round of each; targets 1.3 on MuJoCo 2.2.2, 2 on
    /// 4.0.1); and the same split at the ADROIT control period (5 substeps).
    Ilqg {
        /// Stages.
        #[arg(long, default_value_t = 50)]
        knots: usize,
        /// Iterations timed per round (the median of a round is its time).
        #[arg(long, default_value_t = 5)]
        iterations: usize,
        /// Interleaved rounds of ours and the peer's at one substep (the best of each is
        /// compared).
        #[arg(long, default_value_t = 3)]
        rounds: usize,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Python interpreter of the peers' environment (default as for `sim`).
        #[arg(long)]
        python: Option<PathBuf>,
        /// Directory of the peer scripts.
        #[arg(long, default_value = "../shared/peers")]
        peers: PathBuf,
    },
    /// Microseconds per solve of random box QPs (n = 2, 4, 8, 16, 30) for the native box QP
    /// and Clarabel (and OSQP with the `osqp` feature), in the same run.
    Qp {
        /// Random problems per size.
        #[arg(long, default_value_t = 200)]
        problems: usize,
    },
    /// Behaviour-cloning throughput (samples/s) of an MLP 39 → 64 → 64 → 30 (tanh) with MSE and
    /// Adam on 100k synthetic samples, at batch 64 and 1024 on one and two threads, and the
    /// latency of one deterministic action for a single observation. With ../shared/peers
    /// set up with PyTorch (`bash ../shared/peers/setup.sh torch`) it runs torch_bc_train.py and
    /// torch_infer.py in the same run and prints `bc_b64_vs_torch` (target ≥ 4),
    /// `bc_b1024_vs_torch` (target ≥ 2) and `infer_vs_torch` (target ≥ 20), each against
    /// PyTorch's faster thread setting.
    Nn {
        /// Samples in the synthetic training set.
        #[arg(long, default_value_t = 100_000)]
        samples: usize,
        /// Timed epochs per configuration (after one warm-up epoch).
        #[arg(long, default_value_t = 3)]
        epochs: usize,
        /// Timed epochs of the PyTorch peer.
        #[arg(long, default_value_t = 4)]
        torch_epochs: usize,
        /// Python interpreter of the peers' environment (default as for `sim`).
        #[arg(long)]
        python: Option<PathBuf>,
        /// Directory of the peer scripts.
        #[arg(long, default_value = "../shared/peers")]
        peers: PathBuf,
    },
    /// The ADROIT environments: a random policy on the VecEnv (one environment per thread,
    /// whole episodes per worker, resets included) against raw mj_step on the same model and
    /// threads, counting 5 physics steps per environment step, interleaved over rounds (best
    /// round each): `env_vs_raw_<task>` and `env_vs_raw` (the lowest of the four; target ≥ 0.9).
    /// With ../shared/peers set up it runs gymnasium-robotics (gym_adroit.py, a single process:
    /// its fastest configuration on 2 cores) in the same run and prints
    /// `env_vs_gymnasium_<task>` and `env_vs_gymnasium` (the lowest; targets ≥ 1.2 on MuJoCo
    /// 2.2.2, ≥ 2 on 4.0.1), our env steps/s over the threads against its env steps/s.
    Env {
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Episodes per thread per round.
        #[arg(long, default_value_t = 3)]
        episodes: usize,
        /// Interleaved rounds.
        #[arg(long, default_value_t = 3)]
        rounds: usize,
        /// Environment steps the gymnasium peer times.
        #[arg(long, default_value_t = 3000)]
        gym_steps: usize,
        /// Python interpreter of the peers' environment (default as for `sim`).
        #[arg(long)]
        python: Option<PathBuf>,
        /// Directory of the peer scripts.
        #[arg(long, default_value = "../shared/peers")]
        peers: PathBuf,
    },
    /// The batched step (every environment one step per call, from the calling thread, as the
    /// Python `VectorEnv` drives it) on relocate: the `Lockstep` (the caller and spinning
    /// workers) and a rayon pool entered per call (the executor before it), against raw
    /// mj_step over the same threads, in interleaved rounds (the caller busy `--gap-us`
    /// between calls, as a Python caller is). Prints per round and then, as medians of the
    /// per-round ratios, `lockstep_vs_raw` (target ≥ 0.9), `pool_vs_raw` and
    /// `lockstep_vs_pool`.
    Batched {
        /// Threads (the caller included for the lockstep; default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Environments stepped per call.
        #[arg(long, default_value_t = 8)]
        envs: usize,
        /// Calls per round and executor.
        #[arg(long, default_value_t = 400)]
        calls: usize,
        /// Microseconds the caller is busy between calls.
        #[arg(long, default_value_t = 100)]
        gap_us: u64,
        /// Interleaved rounds.
        #[arg(long, default_value_t = 7)]
        rounds: usize,
    },
    /// The ADROIT sampling expert: wall time per control step against its ideal (candidates ×
    /// horizon × planning substeps physics steps at the raw FFI mj_step rate of the planning
    /// model from the states the expert visits, over the threads), with the split of where the
    /// time goes. Prints `expert_vs_ideal_<task>` and `expert_vs_ideal` (the lowest; target ≥
    /// 0.7).
    Expert {
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Control steps of one episode to time per task.
        #[arg(long, default_value_t = 60)]
        steps: usize,
        /// Tasks (default: all four).
        #[arg(long, value_delimiter = ',')]
        tasks: Vec<String>,
    },
    /// One NPG iteration on ADROIT relocate (200 trajectories × 200 steps, the value baseline,
    /// GAE, CG on Fisher-vector products; the policy 32 × 32 tanh from scratch) split into
    /// sampling / value / update, against ../shared/peers/torch_npg_iter.py (the same iteration
    /// in PyTorch on gymnasium-robotics, one process) in the same run. Prints
    /// `sampling_vs_raw` (our sampling's physics steps/s against a raw FFI mj_step loop on
    /// every thread; target ≥ 0.9) and `npg_iter_vs_torch` (the peer's iteration time over
    /// ours; targets ≥ 1.8 on MuJoCo 2.2.2, ≥ 3.5 on 4.0.1), when the peer is set up
    /// (`bash ../shared/peers/setup.sh torch`).
    Pg {
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Trajectories per iteration.
        #[arg(long, default_value_t = 200)]
        trajectories: usize,
        /// Interleaved rounds (ours, the raw loop, the peer); the best of each is kept.
        #[arg(long, default_value_t = 2)]
        rounds: usize,
        /// Python interpreter of the peers' environment (default as for `sim`).
        #[arg(long)]
        python: Option<PathBuf>,
        /// Directory of the peer scripts.
        #[arg(long, default_value = "../shared/peers")]
        peers: PathBuf,
    },
    /// Our Python package's vectorized ADROIT environment (random actions, 8 environments on 2
    /// worker threads) against gymnasium-robotics' environment, both driven from Python in one
    /// process, interleaved (python/bench/pyenv_vs_gymnasium.py). Prints `pyenv_vs_gymnasium`
    /// (targets ≥ 1.3 on MuJoCo 2.2.2, ≥ 2.3 on 4.0.1) and, beside it in the same rounds,
    /// `raw_bound_vs_gymnasium`: the peer's engine stepping the peer's model alone in
    /// `--threads` processes, over the peer (the most any environment running that engine on
    /// that many cores can reach against it). Needs the peers' environment with our
    /// package in it: `bash ../shared/peers/setup.sh` then
    /// `~/.cache/apprentice/peers-venv/bin/pip install ./python` (on MuJoCo 4.0.1:
    /// `MATURIN_PEP517_ARGS="--features mujoco4"` before the pip command); the engine measured
    /// is the installed package's.
    Py {
        /// The ADROIT task.
        #[arg(long, default_value = "relocate")]
        task: String,
        /// Our environments (stepped together).
        #[arg(long, default_value_t = 8)]
        num_envs: usize,
        /// Our worker threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Environment steps per round (each side).
        #[arg(long, default_value_t = 2000)]
        steps: usize,
        /// Interleaved rounds.
        #[arg(long, default_value_t = 5)]
        rounds: usize,
        /// Python interpreter of the peers' environment (default as for `sim`).
        #[arg(long)]
        python: Option<PathBuf>,
    },
    /// Prints `steps_per_s: …` of our Data::step on one thread (used by `bench sim` to compare
    /// two engine builds in one run).
    #[command(hide = true)]
    StepRate {
        /// An ADROIT task name or an MJCF path.
        #[arg(long, default_value = "relocate")]
        model: String,
        /// Steps to time.
        #[arg(long, default_value_t = 4000)]
        steps: usize,
    },
}

#[derive(clap::Args)]
struct SimArgs {
    /// Model: an ADROIT task name (relocate, door, hammer, pen) or an MJCF path.
    #[arg(long, default_value = "relocate")]
    model: String,
    /// Worker threads for the parallel figures (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Steps per round of the step comparison.
    #[arg(long, default_value_t = 4000)]
    steps: usize,
    /// Interleaved rounds per comparison.
    #[arg(long, default_value_t = 6)]
    rounds: usize,
    /// Knots of the linearized trajectory.
    #[arg(long, default_value_t = 50)]
    knots: usize,
    /// Substeps per control step (ADROIT's frame skip is 5).
    #[arg(long, default_value_t = 5)]
    substeps: usize,
    /// Python interpreter of the peers' environment (default: $PEERS_VENV/bin/python or
    /// ~/.cache/apprentice/peers-venv/bin/python); the figure is skipped if it is missing.
    #[arg(long)]
    python: Option<PathBuf>,
    /// Directory of the peer scripts.
    #[arg(long, default_value = "../shared/peers")]
    peers: PathBuf,
    /// The other engine's build of this benchmark, for `engine4_vs_engine2`.
    #[arg(long)]
    other_engine: Option<PathBuf>,
}

const ENGINE4: bool = cfg!(feature = "mujoco4");

/// Where the other engine's build of this binary is by default.
fn other_engine_default() -> PathBuf {
    let dir = if ENGINE4 { "engine2" } else { "mujoco4" };
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("target")
        .join(dir)
        .join("release/bench")
}

/// Runs `bench step-rate` of another build and parses its rate.
fn other_engine_rate(bench: &PathBuf, model: &str, steps: usize) -> Result<f64> {
    let out = Command::new(bench)
        .args(["step-rate", "--model", model, "--steps", &steps.to_string()])
        .output()
        .with_context(|| format!("running {}", bench.display()))?;
    if !out.status.success() {
        bail!(
            "{} failed: {}",
            bench.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    text.lines()
        .find_map(|l| l.strip_prefix("steps_per_s: "))
        .and_then(|v| v.trim().parse().ok())
        .with_context(|| format!("no steps_per_s in {text:?}"))
}

/// Our step rate on this engine, one thread.
fn own_rate(model: &Model, steps: usize) -> Result<f64> {
    Ok(perf::compare_step(model, steps, 1)?.ours_steps_per_s)
}

fn engine_comparison(args: &SimArgs, model: &Model) -> Result<Option<f64>> {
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
            let a = own_rate(model, args.steps)?;
            (a, other_engine_rate(&bench, &args.model, args.steps)?)
        } else {
            let b = other_engine_rate(&bench, &args.model, args.steps)?;
            (own_rate(model, args.steps)?, b)
        };
        own_secs += 1.0 / a;
        other_secs += 1.0 / b;
    }
    // engine 4 over engine 2, whichever this build is
    let ratio = if ENGINE4 {
        other_secs / own_secs
    } else {
        own_secs / other_secs
    };
    Ok(Some(ratio))
}

fn load(arg: &str) -> Result<(String, Model)> {
    let (name, path) = apprentice::cli::resolve_model(arg)?;
    Ok((name, Model::from_xml_path(path)?))
}

fn pool(threads: usize) -> Result<rayon::ThreadPool> {
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?)
}

/// The worker pool (`--threads`, default all cores), after printing the engine and its size.
fn engine_and_pool(threads: Option<usize>) -> Result<(usize, rayon::ThreadPool)> {
    let threads = threads.unwrap_or_else(rayon::current_num_threads);
    println!("engine: MuJoCo {}", if ENGINE4 { "4.0.1" } else { "2.2.2" });
    println!("threads: {threads}");
    Ok((threads, pool(threads)?))
}

fn peer_python(python: Option<&PathBuf>) -> PathBuf {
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

/// Runs a peer script and parses the number after the colon on its last line.
fn run_peer(python: &PathBuf, script: &PathBuf, args: &[&str]) -> Result<Option<f64>> {
    if !python.is_file() || !script.is_file() {
        return Ok(None);
    }
    let out = Command::new(python)
        .arg(script)
        .args(args)
        .env("ADROIT_DIR", models::adroit_dir())
        .output()
        .context("running the Python peer")?;
    if !out.status.success() {
        bail!(
            "python peer failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.lines().last().unwrap_or_default();
    let value = last
        .split(':')
        .nth(1)
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse::<f64>().ok())
        .with_context(|| format!("cannot parse the peer's output {last:?}"))?;
    Ok(Some(value))
}

fn python_peer_us(args: &SimArgs, model: &str) -> Result<Option<f64>> {
    let python = peer_python(args.python.as_ref());
    run_peer(&python, &args.peers.join("py_transitionfd.py"), &[model])
}

fn bench_sim(args: &SimArgs) -> Result<()> {
    let (name, model) = load(&args.model)?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let s = model.sizes();
    println!("mujoco_version: {}", mujoco_version());
    println!(
        "model: {name} (nq {} nv {} nu {} na {})",
        s.nq, s.nv, s.nu, s.na
    );
    println!("threads: {threads}");

    // 1. Step overhead.
    let step = perf::compare_step(&model, args.steps, args.rounds)?;
    println!("raw_steps_per_s: {:.0}", step.raw_steps_per_s);
    println!("our_steps_per_s: {:.0}", step.ours_steps_per_s);
    println!("step_vs_raw: {:.3}", step.ratio());
    let step_time = 1.0 / step.raw_steps_per_s;

    // 2. Rollout scaling, interleaved.
    let one = pool(1)?;
    let many = pool(threads)?;
    let rollouts = 4 * threads.max(2);
    let (mut t1, mut tn) = (0.0, 0.0);
    for round in 0..args.rounds.max(2) {
        let seed = round as u64;
        let a =
            one.install(|| perf::rollout_throughput(&model, rollouts, 100, args.substeps, seed))?;
        let b =
            many.install(|| perf::rollout_throughput(&model, rollouts, 100, args.substeps, seed))?;
        t1 += 1.0 / a.0;
        tn += 1.0 / b.0;
    }
    println!(
        "rollout_steps_per_s_1t: {:.0}",
        args.rounds.max(2) as f64 / t1
    );
    println!(
        "rollout_steps_per_s_{threads}t: {:.0}",
        args.rounds.max(2) as f64 / tn
    );
    println!("rollout_{threads}t_vs_1t: {:.3}", t1 / tn);

    // 3. Trajectory linearization at the control step.
    let (states, ctrls) = perf::noisy_trajectory(&model, args.knots, args.substeps, 200)?;
    let runs_per_knot = (1 + s.nu + s.na + 2 * s.nv) as f64;
    let fd_secs = many.install(|| -> Result<f64> {
        let mut lin = perf::trajectory_linearizer(&model, args.substeps)?;
        Ok(perf::time_trajectory_fd(
            &model, &mut lin, &states, &ctrls, 3,
        )?)
    })?;
    let ideal =
        args.knots as f64 * runs_per_knot * args.substeps as f64 * step_time / threads as f64;
    println!(
        "fd_seconds_T{}_k{}: {:.4}",
        args.knots, args.substeps, fd_secs
    );
    println!("fd_ideal_seconds: {ideal:.4}");
    println!("fd_vs_ideal: {:.3}", ideal / fd_secs);

    // 4. One-step linearization (k = 1), ours on all threads against mjd_transitionFD on one
    //    thread and the Python peer, interleaved in rounds; the best time of each is kept
    //    (these machines are noisy: the minimum is the least disturbed measurement).
    let mut lin1 = many.install(|| perf::trajectory_linearizer(&model, 1))?;
    let (mut fd1_secs, mut mjd_secs, mut python_secs) = (f64::MAX, f64::MAX, f64::MAX);
    let mut python_note = None;
    for _ in 0..args.rounds.clamp(2, 4) {
        fd1_secs = fd1_secs
            .min(many.install(|| perf::time_trajectory_fd(&model, &mut lin1, &states, &ctrls, 2))?);
        mjd_secs = mjd_secs.min(perf::time_mjd_per_knot(&model, &states, 2)?);
        if python_note.is_none() {
            match python_peer_us(args, &args.model) {
                Ok(Some(us)) => python_secs = python_secs.min(us * 1e-6 * args.knots as f64),
                Ok(None) => {
                    python_note = Some(
                        "skipped (run `bash ../shared/peers/setup.sh` to set up the peers)"
                            .to_string(),
                    )
                }
                Err(e) => python_note = Some(format!("skipped ({e:#})")),
            }
        }
    }
    println!("fd_seconds_T{}_k1: {:.4}", args.knots, fd1_secs);
    println!("mjd_seconds_T{}_1t: {:.4}", args.knots, mjd_secs);
    println!("fd_vs_mjd: {:.3}", mjd_secs / fd1_secs);

    // 5. Python peer (MuJoCo 4.0.1 bindings), if set up.
    match python_note {
        None => {
            println!("python_mjd_seconds_T{}: {python_secs:.4}", args.knots);
            println!("fd_vs_python: {:.3}", python_secs / fd1_secs);
        }
        Some(note) => println!("fd_vs_python: {note}"),
    }

    // 6. The two engines, both from this library.
    match engine_comparison(args, &model)? {
        Some(ratio) => println!("engine4_vs_engine2: {ratio:.3}"),
        None => println!(
            "engine4_vs_engine2: skipped (build the other engine first: {})",
            if ENGINE4 {
                "cargo build --release --bin bench --target-dir target/engine2"
            } else {
                "scripts/fetch-mujoco4 && cargo build --release --features mujoco4 --bin bench \
                 --target-dir target/mujoco4"
            }
        ),
    }
    Ok(())
}

fn main() -> Result<()> {
    apprentice::cli::init_logging();
    let cli = Cli::parse();
    match &cli.command {
        Command_::Sim(args) => bench_sim(args),
        Command_::Ilqg {
            knots,
            iterations,
            rounds,
            threads,
            python,
            peers,
        } => bench_ilqg(
            *knots,
            *iterations,
            *rounds,
            *threads,
            python.as_ref(),
            peers,
        ),
        Command_::Qp { problems } => bench_qp(*problems),
        Command_::Batched {
            threads,
            envs,
            calls,
            gap_us,
            rounds,
        } => bench_batched(*threads, *envs, *calls, *gap_us, *rounds),
        Command_::Env {
            threads,
            episodes,
            rounds,
            gym_steps,
            python,
            peers,
        } => bench_env(
            *threads,
            *episodes,
            *rounds,
            *gym_steps,
            python.as_ref(),
            peers,
        ),
        Command_::Nn {
            samples,
            epochs,
            torch_epochs,
            python,
            peers,
        } => bench_nn(*samples, *epochs, *torch_epochs, python.as_ref(), peers),
        Command_::Expert {
            threads,
            steps,
            tasks,
        } => bench_expert(*threads, *steps, tasks),
        Command_::Pg {
            threads,
            trajectories,
            rounds,
            python,
            peers,
        } => bench_pg(*threads, *trajectories, *rounds, python.as_ref(), peers),
        Command_::Py {
            task,
            num_envs,
            threads,
            steps,
            rounds,
            python,
        } => bench_py(task, *num_envs, *threads, *steps, *rounds, python.as_ref()),
        Command_::StepRate { model, steps } => {
            let (_, model) = load(model)?;
            println!("steps_per_s: {:.1}", own_rate(&model, *steps)?);
            Ok(())
        }
    }
}

fn bench_ilqg(
    knots: usize,
    iterations: usize,
    rounds: usize,
    threads: Option<usize>,
    python: Option<&PathBuf>,
    peers: &std::path::Path,
) -> Result<()> {
    use apprentice::control::ilqg::{IlqgSettings, LineSearch};
    let (_, model) = load("relocate")?;
    let threads =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let s = model.sizes();
    println!("mujoco_version: {}", mujoco_version());
    println!("threads: {threads}");
    let step = perf::compare_step(&model, 3000, 2)?;
    let step_time = 1.0 / step.raw_steps_per_s;
    println!("raw_steps_per_s: {:.0}", step.raw_steps_per_s);
    let pool = pool(threads)?;
    let settings = IlqgSettings {
        max_iterations: iterations + 1,
        // One rollout per thread, in parallel.
        line_search: LineSearch::Parallel { steps: threads },
        tolerance_cost: 0.0,
        tolerance_gradient: 0.0,
        ..IlqgSettings::default()
    };
    let time = |substeps: usize| -> Result<perf::ilqg::IterationTimes> {
        pool.install(|| {
            let problem = perf::ilqg::relocate_problem(&model, knots, substeps)?;
            Ok(perf::ilqg::time_iterations(problem, settings, iterations)?)
        })
    };
    let python = peer_python(python);
    let script = peers.join("ilqr_numpy.py");
    let knots_arg = knots.to_string();
    // Rounds at one substep: ours, then the peer's (one process, its own median over 5
    // repetitions); the best round of each is kept.
    let mut best: Option<perf::ilqg::IterationTimes> = None;
    let mut peer_best: Option<f64> = None;
    let mut peer_error = None;
    let mut ratios = Vec::new();
    for _ in 0..rounds.max(1) {
        let ours = time(1)?;
        if best.is_none_or(|b| ours.total < b.total) {
            best = Some(ours);
        }
        let peer = run_peer(
            &python,
            &script,
            &["--what", "iteration", "--T", &knots_arg],
        );
        match peer {
            Ok(Some(ms)) => {
                ratios.push(ms / (1e3 * ours.total));
                peer_best = Some(peer_best.map_or(ms, |b| b.min(ms)));
            }
            Ok(None) => {}
            Err(e) => peer_error = Some(e),
        }
    }
    let k5 = time(5)?;
    for (substeps, times) in [(1usize, best.expect("at least one round")), (5, k5)] {
        let suffix = format!("T{knots}_k{substeps}");
        let fd_steps = knots * (1 + s.nu + s.na + 2 * s.nv) * substeps;
        let ls_steps = threads * knots * substeps;
        let ideal = (fd_steps + ls_steps) as f64 * step_time / threads as f64;
        println!("ilqg_fd_ms_{suffix}: {:.2}", 1e3 * times.fd);
        println!("ilqg_backward_ms_{suffix}: {:.2}", 1e3 * times.backward);
        println!(
            "ilqg_backward_overlapped_ms_{suffix}: {:.2}",
            1e3 * times.backward_overlapped
        );
        println!(
            "ilqg_line_search_ms_{suffix}: {:.2}",
            1e3 * times.line_search
        );
        println!("ilqg_iteration_ms_{suffix}: {:.2}", 1e3 * times.total);
        println!("ilqg_ideal_ms_{suffix}: {:.2}", 1e3 * ideal);
        if substeps == 1 {
            println!("ilqg_vs_ideal: {:.3}", ideal / times.total);
        } else {
            println!("ilqg_vs_ideal_{suffix}: {:.3}", ideal / times.total);
        }
    }
    match (peer_best, peer_error) {
        (Some(ms), _) => {
            let ours = best.expect("at least one round").total;
            println!("numpy_iteration_ms_T{knots}: {ms:.2}");
            let rounds: Vec<String> = ratios.iter().map(|r| format!("{r:.3}")).collect();
            println!("ilqg_vs_numpy_rounds: {}", rounds.join(" "));
            println!("ilqg_vs_numpy: {:.3}", ms / (1e3 * ours));
        }
        (None, None) => println!(
            "ilqg_vs_numpy: skipped (run `bash ../shared/peers/setup.sh` to set up the peers)"
        ),
        (None, Some(e)) => println!("ilqg_vs_numpy: skipped ({e:#})"),
    }
    Ok(())
}

/// (H, g, lower, upper) of a random box QP.
type BoxProblem = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// Seconds for `solver` to solve every box problem of `data` (n variables) through the
/// general QP trait.
fn time_qp(
    solver: &mut dyn apprentice::control::qp::QpSolver,
    data: &[BoxProblem],
    n: usize,
    x: &mut [f64],
) -> f64 {
    perf::time(|| {
        for (h, g, lo, hi) in data {
            let p = apprentice::control::qp::QpProblem {
                n,
                h,
                g,
                c: &[],
                d: &[],
                lower: lo,
                upper: hi,
            };
            solver.solve(&p, x);
        }
    })
    .0
}

fn bench_qp(problems: usize) -> Result<()> {
    use apprentice::control::boxqp::BoxQp;
    use apprentice::control::qp::ClarabelQp;
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for n in [2usize, 4, 8, 16, 30] {
        let data: Vec<BoxProblem> = (0..problems)
            .map(|_| {
                let m: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
                let mut h = vec![0.0; n * n];
                for i in 0..n {
                    for j in 0..n {
                        h[i * n + j] = (0..n).map(|k| m[i * n + k] * m[j * n + k]).sum::<f64>()
                            + if i == j { 0.1 } else { 0.0 };
                    }
                }
                let g: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
                let lo: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..0.0)).collect();
                let hi: Vec<f64> = lo.iter().map(|l| l + rng.random_range(0.5..2.0)).collect();
                (h, g, lo, hi)
            })
            .collect();
        let mut qp = BoxQp::new(n);
        let mut x = vec![0.0; n];
        let (box_secs, _) = perf::time(|| {
            for (h, g, lo, hi) in &data {
                x.iter_mut().for_each(|v| *v = 0.0);
                qp.solve(h, g, lo, hi, &mut x);
            }
        });
        let clarabel_secs = time_qp(&mut ClarabelQp::default(), &data, n, &mut x);
        let per = |secs: f64| 1e6 * secs / problems as f64;
        println!("qp_boxqp_us_n{n}: {:.2}", per(box_secs));
        println!("qp_clarabel_us_n{n}: {:.2}", per(clarabel_secs));
        println!("qp_clarabel_vs_boxqp_n{n}: {:.1}", clarabel_secs / box_secs);
        #[cfg(feature = "osqp")]
        {
            let osqp_secs = time_qp(
                &mut apprentice::control::qp::OsqpQp::default(),
                &data,
                n,
                &mut x,
            );
            println!("qp_osqp_us_n{n}: {:.2}", per(osqp_secs));
            println!("qp_osqp_vs_boxqp_n{n}: {:.1}", osqp_secs / box_secs);
        }
    }
    Ok(())
}

fn bench_py(
    task: &str,
    num_envs: usize,
    threads: usize,
    steps: usize,
    rounds: usize,
    python: Option<&PathBuf>,
) -> Result<()> {
    // The engine measured is the installed package's (printed by the script), whichever
    // engine this binary was built on.
    let python = peer_python(python);
    if !python.is_file() {
        bail!(
            "{} not found: set up the peers (bash ../shared/peers/setup.sh)",
            python.display()
        );
    }
    let ready = Command::new(&python)
        .args(["-c", "import apprentice, gymnasium_robotics"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ready {
        bail!(
            "{} cannot import apprentice and gymnasium_robotics: install our package into it \
             ({} -m pip install ./python)",
            python.display(),
            python.display()
        );
    }
    let script =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("python/bench/pyenv_vs_gymnasium.py");
    let status = Command::new(&python)
        .arg(&script)
        .arg(task)
        .args(["--num-envs", &num_envs.to_string()])
        .args(["--threads", &threads.to_string()])
        .args(["--steps", &steps.to_string()])
        .args(["--rounds", &rounds.to_string()])
        .env("ADROIT_DIR", models::adroit_dir())
        .status()
        .with_context(|| format!("running {}", script.display()))?;
    if !status.success() {
        bail!("{} failed: {status}", script.display());
    }
    Ok(())
}

fn bench_nn(
    samples: usize,
    epochs: usize,
    torch_epochs: usize,
    python: Option<&PathBuf>,
    peers: &std::path::Path,
) -> Result<()> {
    use apprentice::perf::nn as work;
    let (obs, act) = work::synthetic_data(samples, 1);
    let mut ours = std::collections::HashMap::new();
    for batch in [64usize, 1024] {
        for threads in [1usize, 2] {
            let rate = pool(threads)?
                .install(|| work::bc_samples_per_second(&obs, &act, batch, epochs))?;
            println!("bc_b{batch}_t{threads}_samples_per_s: {rate:.0}");
            ours.insert((batch, threads), rate);
        }
    }
    let infer = work::inference_us(200_000)?;
    println!("infer_us: {infer:.3}");
    let python = peer_python(python);
    let train_script = peers.join("torch_bc_train.py");
    let torch_ready = python.is_file()
        && Command::new(&python)
            .args(["-c", "import torch"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false);
    if !torch_ready || !train_script.is_file() {
        println!("# PyTorch peer not set up (bash ../shared/peers/setup.sh torch): no ratios");
        return Ok(());
    }
    let n = samples.to_string();
    let e = torch_epochs.to_string();
    for batch in [64usize, 1024] {
        let mut best_torch: f64 = 0.0;
        for threads in [1usize, 2] {
            let b = batch.to_string();
            let t = threads.to_string();
            let rate = run_peer(
                &python,
                &train_script,
                &[
                    "--batch",
                    &b,
                    "--threads",
                    &t,
                    "--epochs",
                    &e,
                    "--nsamples",
                    &n,
                ],
            )?
            .context("torch_bc_train.py")?;
            println!("torch_bc_b{batch}_t{threads}_samples_per_s: {rate:.0}");
            best_torch = best_torch.max(rate);
        }
        let best_ours = ours[&(batch, 1)].max(ours[&(batch, 2)]);
        println!("bc_b{batch}_vs_torch: {:.2}", best_ours / best_torch);
    }
    let mut best_infer = f64::INFINITY;
    for threads in ["1", "2"] {
        let us = run_peer(
            &python,
            &peers.join("torch_infer.py"),
            &["--threads", threads, "--mode", "numpy"],
        )?
        .context("torch_infer.py")?;
        println!("torch_infer_t{threads}_us: {us:.1}");
        best_infer = best_infer.min(us);
    }
    println!("infer_vs_torch: {:.1}", best_infer / infer);
    Ok(())
}

fn bench_batched(
    threads: Option<usize>,
    envs: usize,
    calls: usize,
    gap_us: u64,
    rounds: usize,
) -> Result<()> {
    use apprentice::perf::env::{Batched, batched_rate, raw_rate};
    use apprentice::task::Task;
    use apprentice::task::adroit::AdroitKind;
    let (threads, pool) = engine_and_pool(threads)?;
    let task = gymnasium_task(AdroitKind::Relocate)?;
    let gap = std::time::Duration::from_micros(gap_us);
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (mut to_raw, mut pool_to_raw, mut to_pool) = (Vec::new(), Vec::new(), Vec::new());
    println!(
        "relocate, {envs} environments, {threads} threads, {calls} calls a round, caller busy {gap_us} us between calls"
    );
    for round in 0..rounds.max(1) {
        let seed = round as u64;
        let lockstep = batched_rate(&task, Batched::Lockstep, envs, threads, calls, gap, seed)?;
        let raw = pool.install(|| raw_rate(&task, 4, seed))? / task.frame_skip() as f64;
        let pooled = batched_rate(&task, Batched::Pool, envs, threads, calls, gap, seed)?;
        println!(
            "round {round}: lockstep {lockstep:.0}, pool {pooled:.0}, raw {raw:.0} env steps/s"
        );
        to_raw.push(lockstep / raw);
        pool_to_raw.push(pooled / raw);
        to_pool.push(lockstep / pooled);
    }
    println!("lockstep_vs_raw: {:.3}", median(to_raw));
    println!("pool_vs_raw: {:.3}", median(pool_to_raw));
    println!("lockstep_vs_pool: {:.3}", median(to_pool));
    Ok(())
}

/// An ADROIT task with Gymnasium's horizons (200 steps everywhere, no termination), like the
/// peers.
fn gymnasium_task(
    kind: apprentice::task::adroit::AdroitKind,
) -> Result<apprentice::task::adroit::Adroit> {
    use apprentice::task::adroit::{Adroit, AdroitSettings, HorizonMode};
    let settings = AdroitSettings {
        horizon: HorizonMode::Gymnasium,
        ..Default::default()
    };
    Ok(Adroit::load(kind, settings)?)
}

fn bench_env(
    threads: Option<usize>,
    episodes: usize,
    rounds: usize,
    gym_steps: usize,
    python: Option<&PathBuf>,
    peers: &std::path::Path,
) -> Result<()> {
    use apprentice::task::adroit::AdroitKind;
    let (_, pool) = engine_and_pool(threads)?;
    let python = peer_python(python);
    let (mut worst_raw, mut worst_gym): (f64, Option<f64>) = (f64::INFINITY, None);
    let mut gym_note = None;
    for kind in AdroitKind::ALL {
        let task = gymnasium_task(kind)?;
        let (mut raw, mut env) = (0.0f64, 0.0f64);
        for round in 0..rounds.max(1) {
            let seed = round as u64;
            pool.install(|| -> Result<()> {
                raw = raw.max(apprentice::perf::env::raw_rate(&task, episodes, seed)?);
                env = env.max(apprentice::perf::env::env_rate(&task, episodes, seed)?);
                Ok(())
            })?;
        }
        let name = kind.name();
        let env_steps = env / 5.0;
        println!("env_steps_per_s_{name}: {env_steps:.0}");
        println!("raw_steps_per_s_{name}: {:.0}", raw / 5.0);
        let ratio = env / raw;
        println!("env_vs_raw_{name}: {ratio:.3}");
        worst_raw = worst_raw.min(ratio);
        let env_id = format!("AdroitHand{}{}-v1", name[..1].to_uppercase(), &name[1..]);
        let steps = gym_steps.to_string();
        match run_peer(&python, &peers.join("gym_adroit.py"), &[&env_id, &steps]) {
            Ok(Some(gym)) => {
                let ratio = env_steps / gym;
                println!("gym_steps_per_s_{name}: {gym:.0}");
                println!("env_vs_gymnasium_{name}: {ratio:.3}");
                worst_gym = Some(worst_gym.map_or(ratio, |w: f64| w.min(ratio)));
            }
            Ok(None) => gym_note = Some("skipped (../shared/peers is not set up)".to_string()),
            Err(e) => gym_note = Some(format!("skipped ({e:#})")),
        }
    }
    println!("env_vs_raw: {worst_raw:.3}");
    match (worst_gym, gym_note) {
        (Some(w), None) => println!("env_vs_gymnasium: {w:.3}"),
        (_, Some(note)) => println!("env_vs_gymnasium: {note}"),
        (None, None) => println!("env_vs_gymnasium: skipped"),
    }
    Ok(())
}

fn bench_pg(
    threads: Option<usize>,
    trajectories: usize,
    rounds: usize,
    python: Option<&PathBuf>,
    peers: &std::path::Path,
) -> Result<()> {
    use apprentice::env::VecEnv;
    use apprentice::learn::pg::{self, Algorithm, PgSettings, PolicySettings};
    use apprentice::task::Task;
    use apprentice::task::adroit::AdroitKind;
    let (threads, pool) = engine_and_pool(threads)?;
    let python = peer_python(python);
    let task = gymnasium_task(AdroitKind::Relocate)?;
    let settings = PgSettings {
        iterations: 1,
        trajectories,
        eval_episodes: 0,
        policy: PolicySettings {
            init_log_std: -0.5,
            ..Default::default()
        },
        ..Default::default()
    };
    let (mut best, mut raw, mut peer): (Option<pg::IterationMetrics>, f64, Option<f64>) =
        (None, 0.0, None);
    let mut peer_note = None;
    for round in 0..rounds.max(1) {
        let m = pool.install(|| -> Result<pg::IterationMetrics> {
            let mut envs = VecEnv::new(&task, threads)?;
            let init = pg::new_policy(&task, &settings, round as u64)?;
            let r = pg::train(
                &mut envs,
                Algorithm::Npg,
                &settings,
                init,
                None,
                round as u64,
                None,
                &|_| {},
                |_, _| std::ops::ControlFlow::Continue(()),
            )?;
            r.history.last().cloned().context("no iteration")
        })?;
        let total = |m: &pg::IterationMetrics| m.time_sampling + m.time_value + m.time_update;
        if best.as_ref().is_none_or(|b| total(&m) < total(b)) {
            best = Some(m);
        }
        raw = raw.max(pool.install(|| apprentice::perf::env::raw_rate(&task, 2, round as u64))?);
        let args = [
            "AdroitHandRelocate-v1",
            "--trajectories",
            &trajectories.to_string(),
            "--horizon",
            "200",
        ];
        match run_peer(&python, &peers.join("torch_npg_iter.py"), &args) {
            Ok(Some(s)) => peer = Some(peer.map_or(s, |p: f64| p.min(s))),
            Ok(None) => peer_note = Some("skipped (bash ../shared/peers/setup.sh torch)".into()),
            Err(e) if format!("{e:#}").contains("No module named 'torch'") => {
                peer_note = Some(
                    "skipped (PyTorch is not installed: bash ../shared/peers/setup.sh torch)"
                        .into(),
                )
            }
            Err(e) => peer_note = Some(format!("skipped ({e:#})")),
        }
    }
    let m = best.context("no round")?;
    let ours = m.time_sampling + m.time_value + m.time_update;
    let physics_rate = (m.samples * task.frame_skip()) as f64 / m.time_sampling;
    println!("samples: {}", m.samples);
    println!("sampling_s: {:.3}", m.time_sampling);
    println!("value_s: {:.3}", m.time_value);
    println!("update_s: {:.3}", m.time_update);
    println!("npg_iteration_s: {ours:.3}");
    println!("raw_physics_steps_per_s_all_threads: {raw:.0}");
    println!("sampling_physics_steps_per_s: {physics_rate:.0}");
    println!("sampling_vs_raw: {:.3}", physics_rate / raw);
    match (peer, peer_note) {
        (Some(p), _) => {
            println!("torch_npg_iteration_s: {p:.3}");
            println!("npg_iter_vs_torch: {:.3}", p / ours);
        }
        (None, note) => println!(
            "npg_iter_vs_torch: {}",
            note.unwrap_or_else(|| "skipped".into())
        ),
    }
    Ok(())
}

fn bench_expert(threads: Option<usize>, steps: usize, tasks: &[String]) -> Result<()> {
    use apprentice::learn::experts::ExpertSettings;
    use apprentice::task::adroit::{Adroit, AdroitKind, AdroitSettings};
    let threads =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = pool(threads)?;
    let kinds: Vec<AdroitKind> = if tasks.is_empty() {
        AdroitKind::ALL.to_vec()
    } else {
        tasks
            .iter()
            .map(|t| {
                AdroitKind::from_name(t).ok_or_else(|| {
                    anyhow::anyhow!("unknown task {t:?} (relocate, door, hammer, pen)")
                })
            })
            .collect::<Result<_>>()?
    };
    let mut lowest = f64::INFINITY;
    for kind in kinds {
        let task = Adroit::load(kind, AdroitSettings::default())?;
        let t = pool.install(|| {
            perf::expert::expert_timing(&task, ExpertSettings::for_task(kind), steps, 0)
        })?;
        let name = kind.name();
        let ms = |s: f64| s * 1e3;
        println!("{name}_steps: {}", t.steps);
        println!("{name}_ms_per_step: {:.3}", ms(t.seconds_per_step));
        println!("{name}_ms_candidates: {:.3}", ms(t.candidates));
        println!("{name}_ms_rollouts: {:.3}", ms(t.rollouts));
        println!("{name}_ms_select: {:.3}", ms(t.select));
        println!(
            "{name}_ms_other: {:.3}",
            ms(t.seconds_per_step - t.candidates - t.rollouts - t.select)
        );
        println!("{name}_raw_steps_per_s: {:.0}", t.raw_steps_per_s);
        println!("{name}_ms_ideal: {:.3}", ms(t.ideal()));
        println!("expert_vs_ideal_{name}: {:.3}", t.ratio());
        lowest = lowest.min(t.ratio());
    }
    println!("threads: {threads}");
    println!("expert_vs_ideal: {lowest:.3}");
    Ok(())
}

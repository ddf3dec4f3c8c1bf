//! Benchmarks that print ratios measured in one run: a thin dispatcher over
//! `apprentice::perf::<name>::run`, each printing its figures one `name: value` line each (the
//! headline ratio last). `cargo run --release --bin bench -- <name> --help` says what each
//! measures and against what.
//!
//! Commands: `sim`, `gps`, `ilqg`, `qp`, `nn`, `env`, `batched`, `expert`, `pg`, `py`,
//! `throughput` (formerly `apprentice throughput`).
use anyhow::Result;
use apprentice::perf;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    about = "apprentice benchmarks: ratios against raw MuJoCo, mjd_transitionFD and the Python peers"
)]
struct Cli {
    #[command(subcommand)]
    command: Bench,
}

#[derive(Subcommand)]
enum Bench {
    /// Simulation layer: step overhead, rollout scaling, trajectory finite differences.
    ///
    /// Prints, one `name: value` line each:
    ///
    /// - `step_vs_raw`: our Data::step over a raw FFI mj_step loop, same process (target 0.97);
    /// - `rollout_2t_vs_1t`: two-thread over one-thread rollout throughput (target 1.8), and
    ///   `rollout_scaling_vs_testspeed`: that scaling over MuJoCo's own `testspeed`'s from one
    ///   thread to the same count, in the same rounds (../shared/peers/testspeed.sh; target
    ///   ≥ 0.95);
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
    Sim(perf::sim::Args),
    /// Guided policy search on two threads against one (peg3d's GPS iterations at 5 and at 10
    /// samples an iteration, the task's own settings): the two thread counts give the same
    /// numbers (`identical: 1`, or the benchmark fails), and `gps_2t_vs_1t` (the last sample
    /// count's wall-time ratio, the best of interleaved rounds; target ≥ 1.7 at 10 samples) is
    /// printed last.
    Gps(perf::gps::Args),
    /// One iLQG iteration on ../shared/peers/ilqr_numpy.py's problem (ADROIT relocate, T = 50
    /// stages, tangent-space state, quadratic posture tracking): the time split into finite
    /// differences (with the first backward pass, which runs alongside them: its thread time
    /// there is printed as `..._backward_overlapped_ms`), backward pass after them and line
    /// search; `ilqg_vs_ideal` (the iteration against the
    /// FD and line-search step-equivalents at the raw step rate over the threads; target 0.8);
    /// `ilqg_vs_numpy` (against ilqr_numpy.py's whole iteration, run in the same benchmark:
    /// rounds of ours then the peer's, the best round of each; targets 1.3 on MuJoCo 2.2.2, 2 on
    /// 4.0.1); and the same split at the ADROIT control period (5 substeps).
    Ilqg(perf::ilqg::Args),
    /// Microseconds per solve of random box QPs (n = 2, 4, 8, 16, 30) for the native box QP
    /// and Clarabel (and OSQP with the `osqp` feature), in the same run.
    Qp(perf::qp::Args),
    /// Behaviour-cloning throughput (samples/s) of an MLP 39 → 64 → 64 → 30 (tanh) with MSE and
    /// Adam on 100k synthetic samples, at batch 64 and 1024 on one and two threads, and the
    /// latency of one deterministic action for a single observation. With ../shared/peers
    /// set up with PyTorch (`bash ../shared/peers/setup.sh torch`) it runs torch_bc_train.py and
    /// torch_infer.py in the same rounds, each after ours, and prints, each the median of the
    /// rounds' ratios (the per-round ratios beside it), `bc_b64_vs_torch` (target ≥ 4),
    /// `bc_b1024_vs_torch` (target ≥ 2) and `infer_vs_torch` (target ≥ 20), each against
    /// PyTorch's faster thread setting.
    Nn(perf::nn::Args),
    /// The ADROIT environments: a random policy on the VecEnv (one environment per thread,
    /// whole episodes per worker, resets included) against raw mj_step on the same model and
    /// threads, counting 5 physics steps per environment step, interleaved over rounds (best
    /// round each): `env_vs_raw_<task>` and `env_vs_raw` (the lowest of the four; target ≥ 0.9).
    /// With ../shared/peers set up it runs gymnasium-robotics (gym_adroit.py, a single process:
    /// its fastest configuration on 2 cores) in the same rounds, after ours, and prints
    /// `env_vs_gymnasium_<task>` (the median of the rounds' ratios: our env steps/s over the
    /// threads against its env steps/s) and `env_vs_gymnasium` (the lowest; targets ≥ 1.2 on
    /// MuJoCo 2.2.2, ≥ 2 on 4.0.1).
    Env(perf::env::Args),
    /// The batched step (every environment one step per call, from the calling thread, as the
    /// Python `VectorEnv` drives it) on relocate: the `Lockstep` (the caller and spinning
    /// workers) and a rayon pool entered per call (the executor before it), against raw
    /// mj_step over the same threads, in interleaved rounds (the caller busy `--gap-us`
    /// between calls, as a Python caller is). Prints per round and then, as medians of the
    /// per-round ratios, `lockstep_vs_raw` (target ≥ 0.9), `pool_vs_raw` and
    /// `lockstep_vs_pool`.
    Batched(perf::batched::Args),
    /// The ADROIT sampling expert: wall time per control step against its ideal (candidates ×
    /// horizon × planning substeps physics steps at the raw FFI mj_step rate of the planning
    /// model from the states the expert visits, over the threads), with the split of where the
    /// time goes. Prints `expert_vs_ideal_<task>` and `expert_vs_ideal` (the lowest; target ≥
    /// 0.7).
    Expert(perf::expert::Args),
    /// One NPG iteration on ADROIT relocate (200 trajectories × 200 steps, the value baseline,
    /// GAE, CG on Fisher-vector products; the policy 32 × 32 tanh from scratch) split into
    /// sampling / value / update, against ../shared/peers/torch_npg_iter.py (the same iteration
    /// in PyTorch on gymnasium-robotics, one process) in the same run. Prints
    /// `sampling_vs_raw` (our sampling's physics steps/s against a raw FFI mj_step loop on
    /// every thread; target ≥ 0.9) and `npg_iter_vs_torch` (the peer's iteration time over
    /// ours; targets ≥ 1.8 on MuJoCo 2.2.2, ≥ 3.5 on 4.0.1), when the peer is set up
    /// (`bash ../shared/peers/setup.sh torch`).
    Pg(perf::pg::Args),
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
    Py(perf::py::Args),
    /// Random actions rolled out on all cores against raw MuJoCo (formerly `apprentice
    /// throughput`): `raw_steps_per_s_1t`, `rollout_steps_per_s` and
    /// `rollout_vs_raw_all_cores` (1.0: perfect scaling with no overhead).
    Throughput(perf::throughput::Args),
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

fn main() -> Result<()> {
    apprentice::cli::init_logging();
    let figures = match &Cli::parse().command {
        Bench::Sim(args) => perf::sim::run(args)?,
        Bench::Gps(args) => perf::gps::run(args)?,
        Bench::Ilqg(args) => perf::ilqg::run(args)?,
        Bench::Qp(args) => perf::qp::run(args)?,
        Bench::Nn(args) => perf::nn::run(args)?,
        Bench::Env(args) => perf::env::run(args)?,
        Bench::Batched(args) => perf::batched::run(args)?,
        Bench::Expert(args) => perf::expert::run(args)?,
        Bench::Pg(args) => perf::pg::run(args)?,
        Bench::Py(args) => perf::py::run(args)?,
        Bench::Throughput(args) => perf::throughput::run(args)?,
        Bench::StepRate { model, steps } => {
            let (_, path) = apprentice::task::registry::resolve_model(model)?;
            let model = apprentice::sim::Model::from_xml_path(path)?;
            let mut f = perf::Figures::new();
            f.value("steps_per_s", perf::sim::step_rate(&model, *steps)?, 1);
            f
        }
    };
    print!("{figures}");
    Ok(())
}

//! The main job: the whole pipeline on an ADROIT task (default relocate): 25 demonstrations by
//! the sampling-MPC expert → behaviour cloning → DAPG until 90 % sampled success (or its
//! iteration budget) → the final policy evaluated over 100 episodes, `success_rate:` printed
//! last. Its demonstrations are the expert's successful episodes; its DAPG takes the step δ
//! 0.2 on relocate and door (hammer mjrl's 0.05, pen the paper's 0.1), explores with σ × 0.3
//! after cloning (pen: mjrl's σ), and keeps relocate's demonstrations longer (λ1 0.99), recorded
//! under noise on the expert's executed actions (DART, σ 0.1, ρ 0.7; the labels stay its
//! clean actions). The physics-throughput check is `bench throughput`.
//!
//! `cargo run --release --bin apprentice` · `… -- --task door`
use std::path::PathBuf;

use anyhow::Result;
use apprentice::cli::Common;
use apprentice::cli::adroit::{AdroitArgs, Command};
use apprentice::cli::learning::{LearnArgs, LearnCommand};
use apprentice::cli::pg::{PgArgs, PgCommand, PgCommandArgs};
use clap::{Args, Parser, ValueEnum};

#[derive(Parser)]
#[command(
    about = "apprentice: optimal-control experts teach neural-network policies (MuJoCo 2.2.2)",
    long_about = "apprentice: optimal-control experts teach neural-network policies.\n\n\
        With no subcommand, runs the whole pipeline on an ADROIT task: demonstrations by the \
        sampling-MPC expert, behaviour cloning, DAPG until 90 % success or the iteration \
        budget, and the final policy over 100 episodes (success_rate printed last). The run \
        directory (default runs/apprentice/<task>-seed<seed>) keeps the demonstrations and \
        the learner after every iteration: rerunning the same command resumes."
)]
struct Cli {
    /// Flags every binary has (`--model`, `--config`, `--out`, `--seed`, `--threads`).
    #[command(flatten)]
    common: Common,
    #[command(flatten)]
    pipeline: Pipeline,
}

/// `--task` values.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum TaskArg {
    Relocate,
    Door,
    Hammer,
    Pen,
}

#[derive(Args, Debug)]
struct Pipeline {
    /// The ADROIT task.
    #[arg(long, value_enum, default_value = "relocate")]
    task: TaskArg,
    /// DAPG iterations at most (the default keeps the whole job within about 25 minutes on
    /// 2 cores on relocate: ~6 min of demonstrations, 10 – 19 s per iteration).
    #[arg(long = "pg-iterations", default_value_t = 70)]
    iterations: usize,
    /// Expert demonstrations: the expert's successful episodes, run until this many succeeded
    /// (at most 4 × as many; `[learn] demos_successful_only = false` in a `--config` file
    /// keeps the unsuccessful ones too). On relocate the expert records them under AR(1)
    /// noise on its executed actions, σ 0.1, ρ 0.7, its clean actions the labels (DART; a
    /// `--config` file's `[learn.demo_noise]` changes it).
    #[arg(long, default_value_t = 25)]
    demo_episodes: usize,
    /// The exploration σ after behaviour cloning as a multiple of the demonstrations' action
    /// standard deviation (`relocate dapg --bc-std-scale`; mjrl's is 1). Default 0.3 on
    /// relocate, door and hammer, where it reached 90 % sooner or ended higher; 1 on pen,
    /// which needs the exploration to turn the pen (docs/results.md). The defaults sit under
    /// a `--config` file's `[pg.learner.dapg]`; this flag goes over it.
    #[arg(long)]
    bc_std_scale: Option<f64>,
    /// DAPG's λ1, the decay of the demonstrations' weight per iteration (default 0.99 on
    /// relocate, whose first sampled successes come late; 0.95, mjrl's, on the others).
    #[arg(long)]
    lambda1: Option<f64>,
    /// NPG/DAPG normalized step δ (twice the KL aimed at per update; default 0.2 on relocate
    /// and door, which reached 90 % sooner there than the paper's 0.1; mjrl's 0.05 on hammer,
    /// sooner there than 0.1; 0.1 on pen).
    #[arg(long)]
    step_size: Option<f64>,
    /// A video of the final policy's first evaluation episode.
    #[command(flatten)]
    video: apprentice::cli::video::VideoArgs,
}

fn pipeline(p: Pipeline, shared: Common) -> Result<()> {
    // The task by its registered name.
    let name = p
        .task
        .to_possible_value()
        .map(|v| v.get_name().to_string())
        .unwrap_or_default();
    let kind = apprentice::cli::adroit::kind_of(&name)?;
    let seed = shared.seed.unwrap_or(0);
    let out = shared.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs/apprentice").join(format!("{}-seed{seed}", kind.name()))
    });
    let common = Common {
        out: Some(out),
        seed: Some(seed),
        ..shared
    };
    let command = Command::Learn(LearnCommand::Pg(Box::new(PgCommand::Dapg(PgCommandArgs {
        task: AdroitArgs::default(),
        pg: PgArgs {
            iterations: Some(p.iterations),
            demo_episodes: Some(p.demo_episodes),
            bc_std_scale: p.bc_std_scale,
            lambda1: p.lambda1,
            step_size: p.step_size,
            ..PgArgs::default()
        },
        learn: LearnArgs {
            expert: None,
            init_noise: None,
            eval_episodes: None,
            loss: None,
            demo_noise: None,
            demo_noise_correlation: None,
            successful_only: false,
        },
        video: p.video,
    }))));
    // The pipeline's tuned DAPG, as defaults: a --config file and the flags go over them.
    let defaults = apprentice::cli::adroit::main_job_defaults(kind, &common, &command)?;
    apprentice::cli::adroit::run_over(kind, &defaults, &common, &command)
}

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(run())
}

fn run() -> Result<()> {
    apprentice::cli::init_logging();
    let cli = Cli::parse();
    pipeline(cli.pipeline, cli.common)
}

//! The policy-gradient subcommands every task binary has: `reinforce`, `npg`, `dapg`, `ppo`
//! ([`crate::learn::pg`]). Each trains from scratch with a fixed seed (DAPG from behaviour
//! cloning on demonstrations: `--demos FILE.npz`, or `demo_episodes` episodes of the task's
//! expert recorded into the run directory's `demos.npz` and reused on a rerun), saves the
//! learner after every iteration in `state/` (rerunning the same command on the same `--out`
//! resumes), writes `metrics.jsonl`, `learning_curve.svg`/`.png`, `policy.safetensors` and
//! `summary.json`, evaluates the final policy, and prints `iterations_to_90:` and, last,
//! `success_rate:`.

use super::video::{Recorder, VideoArgs, control_dt, record_evaluation_episode};
use std::ops::ControlFlow;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use serde::{Deserialize, Serialize};

use super::learning::{DemoRecording, LearnArgs};
use super::learning::{ExpertFactory, RunContext, progress_bar};
use crate::env::VecEnv;
use crate::io::checkpoint::save_policy;
use crate::io::dataset::Dataset;
use crate::io::plot::{Series, line_plot};
use crate::learn::bc::{BcSettings, fit};
use crate::learn::evaluate::evaluate;
use crate::learn::pg::{self, Algorithm, BaselineKind, DapgVariant, Demos, PgSettings};
use crate::learn::policy::NeuralPolicy;
use crate::nn::{AdamSettings, BcLoss};
use crate::seeds::{self, Stream};
use crate::settings::{SettingError, Validate};
use crate::task::Task;

/// The flags of one policy-gradient command on any task binary; `T` holds the binary's own
/// task flags (`AdroitArgs` on the ADROIT binaries, `PlanLearnArgs` on the planning ones).
#[derive(Args, Debug, Clone)]
pub struct PgCommandArgs<T: Args> {
    /// Task flags.
    #[command(flatten)]
    pub task: T,
    /// Policy-gradient flags.
    #[command(flatten)]
    pub pg: PgArgs,
    /// Learning flags (`--eval-episodes`: the final evaluation, default 100).
    #[command(flatten)]
    pub learn: LearnArgs,
    /// A video of the final policy's first evaluation episode.
    #[command(flatten)]
    pub video: VideoArgs,
}

/// The policy-gradient subcommands, flattened into every binary's command enum so that each
/// binary has the same four with the same flags.
#[derive(Subcommand, Debug, Clone)]
pub enum PgCommand<T: Args> {
    /// REINFORCE (returns-to-go minus a baseline, Adam) on the neural policy from scratch;
    /// files and output as `npg`.
    Reinforce(PgCommandArgs<T>),
    /// Natural policy gradient from scratch (mjrl's NPG: 200 trajectories, value baseline,
    /// GAE, CG on Fisher-vector products, normalized step δ 0.05). Saves the learner after
    /// every iteration (rerun on the same --out to resume; Ctrl-C saves the last complete
    /// iteration); writes metrics.jsonl, learning_curve.svg / .png, policy.safetensors,
    /// summary.json; prints iterations_to_90 and, last, success_rate (the final policy's
    /// mean action over the final episodes, default 100).
    Npg(PgCommandArgs<T>),
    /// DAPG: behaviour cloning on demonstrations (--demos FILE.npz, or --demo-episodes
    /// episodes of the task's expert recorded into the run directory, reused on a rerun),
    /// then NPG on the demonstration-augmented gradient until 90 % sampled success (the
    /// paper's rule) or the iteration budget. Files and output as `npg`, with
    /// bc_success_rate first.
    Dapg(PgCommandArgs<T>),
    /// PPO from scratch (clipped surrogate, value clipping, minibatch Adam epochs, GAE);
    /// files and output as `npg`.
    Ppo(PgCommandArgs<T>),
}

impl<T: Args> PgCommand<T> {
    /// The learner.
    pub fn algorithm(&self) -> Algorithm {
        match self {
            PgCommand::Reinforce(_) => Algorithm::Reinforce,
            PgCommand::Npg(_) => Algorithm::Npg,
            PgCommand::Dapg(_) => Algorithm::Dapg,
            PgCommand::Ppo(_) => Algorithm::Ppo,
        }
    }

    /// The command's flags.
    pub fn args(&self) -> &PgCommandArgs<T> {
        match self {
            PgCommand::Reinforce(a)
            | PgCommand::Npg(a)
            | PgCommand::Dapg(a)
            | PgCommand::Ppo(a) => a,
        }
    }
}

/// Flags of the policy-gradient subcommands (each overrides its `[pg]` entry).
#[derive(Args, Debug, Clone, Default)]
pub struct PgArgs {
    /// Iterations at most (`[pg.learner] iterations`; default 100).
    #[arg(id = "pg_iterations", long = "pg-iterations", value_name = "N")]
    pub iterations: Option<usize>,
    /// Trajectories sampled per iteration (default 200).
    #[arg(long)]
    pub trajectories: Option<usize>,
    /// The baseline (default value: a learned value MLP with GAE).
    #[arg(long, value_enum)]
    pub baseline: Option<BaselineArg>,
    /// NPG/DAPG normalized step δ (twice the KL aimed at; default 0.05).
    #[arg(long)]
    pub step_size: Option<f64>,
    /// DAPG's λ0 (default 0.01; 0 turns DAPG into BC followed by NPG).
    #[arg(long)]
    pub lambda0: Option<f64>,
    /// DAPG's λ1 (default 0.95).
    #[arg(long)]
    pub lambda1: Option<f64>,
    /// DAPG's demonstration weight: the released code's λ0 λ1^k or the paper's
    /// λ0 λ1^k max Â (default code).
    #[arg(long, value_enum)]
    pub variant: Option<VariantArg>,
    /// DAPG: the exploration σ after behaviour cloning as a multiple of the demonstrations'
    /// action standard deviation (default 1, mjrl's; below 1 the sampled rollouts explore
    /// less). Overrides `[pg.learner.dapg] bc_std_scale`.
    #[arg(long, value_name = "SCALE")]
    pub bc_std_scale: Option<f64>,
    /// DAPG: the demonstrations (an .npz dataset from `demos`). Default: `demo_episodes`
    /// episodes of the task's expert recorded into the run directory (reused on a rerun).
    #[arg(long, value_name = "FILE.npz")]
    pub demos: Option<PathBuf>,
    /// DAPG: expert episodes to record when no `--demos` is given (default 25).
    #[arg(long)]
    pub demo_episodes: Option<usize>,
    /// Stop once the sampled success rate reaches this (default: 0.9 for dapg, never for the
    /// others).
    #[arg(long)]
    pub until_success: Option<f64>,
    /// `reinforce` only: train once per baseline (none, constant, time-varying, value) with
    /// the same seed and unstandardized advantages, and print each one's final return and the
    /// mean variance of its gradient estimate.
    #[arg(long)]
    pub compare_baselines: bool,
}

/// `--baseline` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BaselineArg {
    /// None.
    None,
    /// The batch's mean return-to-go.
    Constant,
    /// The mean return-to-go per step index.
    TimeVarying,
    /// A learned value MLP (GAE advantages).
    Value,
}

/// `--variant` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum VariantArg {
    /// λ0 λ1^k (hand_dapg's code).
    Code,
    /// λ0 λ1^k max Â (the paper).
    Paper,
}

/// The `[pg]` table of a config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PgConfig {
    /// The learner's settings.
    pub learner: PgSettings,
    /// DAPG's demonstrations (none: recorded into the run directory).
    pub demos: Option<PathBuf>,
    /// Expert episodes recorded for DAPG when no file is given. Default 25.
    pub demo_episodes: usize,
    /// Episodes of the final evaluation. Default 100.
    pub final_episodes: usize,
    /// `reinforce`: compare the baselines. Default false.
    pub compare_baselines: bool,
}

impl Default for PgConfig {
    fn default() -> Self {
        PgConfig {
            learner: PgSettings::default(),
            demos: None,
            demo_episodes: 25,
            final_episodes: 100,
            compare_baselines: false,
        }
    }
}

impl PgConfig {
    /// The defaults of a command: DAPG stops at 90 % sampled success (the DAPG table's rule).
    pub fn defaults_for(algorithm: Algorithm) -> PgConfig {
        let mut c = PgConfig::default();
        if algorithm == Algorithm::Dapg {
            c.learner.stop_at_success = Some(0.9);
        }
        c
    }

    /// Applies the flags.
    pub fn apply(&mut self, args: &PgArgs) {
        let l = &mut self.learner;
        if let Some(n) = args.iterations {
            l.iterations = n;
        }
        if let Some(n) = args.trajectories {
            l.trajectories = n;
        }
        if let Some(b) = args.baseline {
            l.baseline = match b {
                BaselineArg::None => BaselineKind::None,
                BaselineArg::Constant => BaselineKind::Constant,
                BaselineArg::TimeVarying => BaselineKind::TimeVarying,
                BaselineArg::Value => BaselineKind::Value,
            };
        }
        if let Some(s) = args.step_size {
            l.npg.step_size = s;
        }
        if let Some(v) = args.lambda0 {
            l.dapg.lambda0 = v;
        }
        if let Some(v) = args.lambda1 {
            l.dapg.lambda1 = v;
        }
        if let Some(s) = args.bc_std_scale {
            l.dapg.bc_std_scale = s;
        }
        if let Some(v) = args.variant {
            l.dapg.variant = match v {
                VariantArg::Code => DapgVariant::Code,
                VariantArg::Paper => DapgVariant::Paper,
            };
        }
        if let Some(s) = args.until_success {
            l.stop_at_success = Some(s);
        }
        if let Some(d) = &args.demos {
            self.demos = Some(d.clone());
        }
        if let Some(n) = args.demo_episodes {
            self.demo_episodes = n;
        }
        self.compare_baselines |= args.compare_baselines;
    }
}

impl Validate for PgConfig {
    fn validate(&self) -> Result<(), SettingError> {
        use crate::settings::at_least;
        self.learner.validate().map_err(|e| e.within("learner"))?;
        at_least("demo_episodes", self.demo_episodes, 1)?;
        at_least("final_episodes", self.final_episodes, 1)
    }
}

/// Behaviour cloning of DAPG's pre-training (mjrl: MSE, Adam at the configured rate, the
/// configured epochs and batch, the policy's architecture).
fn pretraining(settings: &PgSettings) -> BcSettings {
    BcSettings {
        hidden: settings.policy.hidden.clone(),
        activation: settings.policy.activation,
        loss: BcLoss::Mse,
        epochs: settings.dapg.bc_epochs,
        batch_size: settings.dapg.bc_batch_size,
        adam: AdamSettings {
            learning_rate: settings.dapg.bc_learning_rate,
            ..AdamSettings::default()
        },
        ..BcSettings::default()
    }
}

/// The demonstrations of a DAPG run: the given file, or the run directory's `demos.npz`
/// (recorded by the expert on the first run, reused after).
fn demonstrations<T: Task>(
    ctx: &RunContext<'_, T>,
    config: &PgConfig,
    make_expert: Option<&ExpertFactory<'_>>,
    recording: DemoRecording,
) -> Result<(Dataset, PathBuf)> {
    let path = match &config.demos {
        Some(p) => p.clone(),
        None => {
            let p = ctx.run.file("demos.npz");
            if !p.is_file() {
                let Some(make) = make_expert else {
                    bail!("{} has no expert: give --demos FILE.npz", ctx.task.name());
                };
                // Recorded into demos.partial.npz (which keeps the episodes of an interrupted
                // recording, continued on the rerun) and renamed once complete.
                let partial = ctx.run.file("demos.partial.npz");
                let have = if partial.is_file() {
                    Dataset::load(&partial)?.episodes().len()
                } else {
                    0
                };
                if have < config.demo_episodes {
                    super::learning::demos(
                        ctx,
                        make,
                        config.demo_episodes - have,
                        Some(&partial),
                        Some(&p),
                        recording,
                    )
                    .map_err(|e| {
                        // `demos`' own advice (its flags) is not this command's.
                        if e.downcast_ref::<super::Interrupted>().is_some() {
                            super::stopped(format!(
                                "interrupted while recording the demonstrations: the episodes \
                                 so far are saved in {}; rerun the same command with --out {} \
                                 to record the rest and go on",
                                partial.display(),
                                ctx.run.path().display()
                            ))
                        } else {
                            e
                        }
                    })?;
                }
                std::fs::rename(&partial, &p).with_context(|| {
                    format!("renaming {} to {}", partial.display(), p.display())
                })?;
                println!("demonstrations_file: {}", p.display());
            } else {
                eprintln!("reusing the demonstrations in {}", p.display());
            }
            p
        }
    };
    let data = Dataset::load(&path).with_context(|| format!("loading {}", path.display()))?;
    ctx.check_dataset_dims(&data, &path)?;
    if config.demos.is_some() {
        // The recording settings describe a recording; a given file was recorded already.
        let saved = DemoRecording::of(&data, &path)?;
        if saved != recording {
            eprintln!(
                "note: {} was recorded with demo noise σ {} ρ {} and successful_only = {}; \
                 this run's [learn] demo_noise (σ {} ρ {}) and demos_successful_only ({}) only \
                 shape demonstrations it records, and with --demos it records none",
                path.display(),
                saved.noise.std,
                saved.noise.correlation,
                saved.successful_only,
                recording.noise.std,
                recording.noise.correlation,
                recording.successful_only
            );
        }
    }
    if data.steps() == 0 {
        bail!("{} holds no samples", path.display());
    }
    Ok((data, path))
}

/// `reinforce --compare-baselines`: REINFORCE once per baseline, same seed, advantages not
/// standardized (standardizing subtracts the batch mean, which is the constant baseline);
/// state per baseline in `state_<baseline>/`; prints `final_return_<baseline>:` (the
/// mean-action return over the final episodes) and `gradient_variance_<baseline>:` (the mean
/// over iterations of the estimate's variance).
fn compare_baselines<T: Task>(ctx: &RunContext<'_, T>, config: &PgConfig) -> Result<()> {
    let name = ctx.task.name();
    let kinds = [
        ("none", BaselineKind::None),
        ("constant", BaselineKind::Constant),
        ("time_varying", BaselineKind::TimeVarying),
        ("value", BaselineKind::Value),
    ];
    let mut envs = VecEnv::new(ctx.task, rayon::current_num_threads())?;
    let mut rows = Vec::new();
    let bar = progress_bar(
        (config.learner.iterations * kinds.len()) as u64,
        &format!("{name} reinforce baselines"),
    );
    for (label, kind) in kinds {
        let mut settings = config.learner.clone();
        settings.baseline = kind;
        settings.standardize = false;
        let initial = pg::new_policy(ctx.task, &settings, ctx.seed)?;
        let result = pg::train(
            &mut envs,
            Algorithm::Reinforce,
            &settings,
            initial,
            None,
            ctx.seed,
            Some(&ctx.run.file(&format!("state_{label}"))),
            &|_| {},
            |m, _| {
                bar.inc(1);
                bar.set_message(format!(
                    "{label}: iteration {} return {:.1}",
                    m.iteration, m.return_mean
                ));
                ControlFlow::Continue(())
            },
        )?;
        let e = evaluate(
            &mut envs,
            &NeuralPolicy::new(result.policy.clone()),
            config.final_episodes,
            ctx.seed,
        )?;
        let v: Vec<f64> = result
            .history
            .iter()
            .filter_map(|m| m.gradient_variance)
            .collect();
        let variance = v.iter().sum::<f64>() / v.len().max(1) as f64;
        let last_sampled = result.history.last().map_or(f64::NAN, |m| m.return_mean);
        rows.push(
            serde_json::json!({"baseline": label, "final_return": e.mean_return,
            "final_sampled_return": last_sampled, "gradient_variance": variance,
            "history": result.history}),
        );
        println!("final_return_{label}: {:.4}", e.mean_return);
        println!("final_sampled_return_{label}: {last_sampled:.4}");
        println!("gradient_variance_{label}: {variance:.6e}");
    }
    bar.finish_and_clear();
    ctx.run.write_json("summary.json", &rows)?;
    Ok(())
}

/// Runs `algorithm` with `config` in the run directory of `ctx`; `make_expert` records DAPG's
/// demonstrations when no file is given, recorded as `recording` says (noise on the executed
/// actions, successful episodes only).
pub fn run_pg<T: Task>(
    ctx: &RunContext<'_, T>,
    algorithm: Algorithm,
    config: &PgConfig,
    make_expert: Option<&ExpertFactory<'_>>,
    recording: DemoRecording,
    video: Option<&VideoArgs>,
) -> Result<()> {
    if config.compare_baselines {
        if algorithm != Algorithm::Reinforce {
            bail!("--compare-baselines is a reinforce option");
        }
        if video.is_some_and(|v| v.video.is_some()) {
            bail!("--video is not available with --compare-baselines (four final policies)");
        }
        return compare_baselines(ctx, config);
    }
    // Made first, so that a bad camera or a missing EGL fails before the training.
    let recorder = match video {
        Some(v) => Recorder::start(v, ctx.task.model(), control_dt(ctx.task))?,
        None => None,
    };
    let name = ctx.task.name();
    let settings = &config.learner;
    let mut envs = VecEnv::new(ctx.task, rayon::current_num_threads())?;
    let (initial, demos) = if algorithm == Algorithm::Dapg {
        let (data, path) = demonstrations(ctx, config, make_expert, recording)?;
        let (obs, act) = data.flat();
        let mut rng = seeds::rng(ctx.seed, Stream::Init, 0);
        let (mut policy, _) = fit(
            &obs,
            &act,
            data.obs_dim,
            data.act_dim,
            &pretraining(settings),
            &mut rng,
        )?;
        pg::dapg::scale_exploration(&mut policy, settings.dapg.bc_std_scale);
        let bc = evaluate(
            &mut envs,
            &NeuralPolicy::new(policy.clone()),
            config.final_episodes,
            ctx.seed,
        )?;
        save_policy(
            &ctx.run.file("bc_policy.safetensors"),
            &policy,
            Some(name),
            serde_json::json!({"algorithm": "bc", "demos": path}),
        )?;
        println!(
            "demonstrations: {} ({} samples)",
            data.episodes().len(),
            data.steps()
        );
        println!("bc_mean_return: {:.4}", bc.mean_return);
        println!("bc_success_rate: {:.3}", bc.success_rate);
        (
            policy,
            Some(Demos {
                observations: obs,
                actions: act,
            }),
        )
    } else {
        (pg::new_policy(ctx.task, settings, ctx.seed)?, None)
    };
    super::install_interrupt_handler();
    let per = settings.trajectories as u64;
    let bar = progress_bar(
        settings.iterations as u64 * per,
        &format!("{name} {}", algorithm.name()),
    );
    let state = ctx.run.file("state");
    let done = std::sync::atomic::AtomicU64::new(0);
    let result = pg::train(
        &mut envs,
        algorithm,
        settings,
        initial,
        demos.as_ref(),
        ctx.seed,
        Some(&state),
        &|n| bar.set_position(done.load(std::sync::atomic::Ordering::Relaxed) + n as u64),
        |m, _| {
            done.store(
                m.iteration as u64 * per,
                std::sync::atomic::Ordering::Relaxed,
            );
            bar.set_position(m.iteration as u64 * per);
            bar.set_message(format!(
                "iteration {}: return {:.1}, success {:.2}",
                m.iteration, m.return_mean, m.success_stochastic
            ));
            if super::interrupted() {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        },
    )
    .with_context(|| format!("{name} {}", algorithm.name()))?;
    bar.finish_and_clear();
    if super::interrupted() {
        ctx.run.write_jsonl("metrics.jsonl", &result.history)?;
        return Err(crate::cli::stopped(format!(
            "interrupted after iteration {} (saved in {}): rerun the same command with --out {} \
             to resume",
            result.history.len(),
            state.display(),
            ctx.run.path().display()
        )));
    }
    if result.resumed_iterations > 0 {
        eprintln!(
            "resumed after {} saved iterations in {}",
            result.resumed_iterations,
            state.display()
        );
    }
    ctx.run.write_jsonl("metrics.jsonl", &result.history)?;
    let ckpt = ctx.run.file("policy.safetensors");
    save_policy(
        &ckpt,
        &result.policy,
        Some(name),
        serde_json::json!({"algorithm": algorithm.name(), "iterations": result.history.len()}),
    )?;
    let final_eval = evaluate(
        &mut envs,
        &NeuralPolicy::new(result.policy.clone()),
        config.final_episodes,
        ctx.seed,
    )?;
    let iterations = result.history.len();
    let to_target = result
        .iterations_to_target
        .map_or_else(|| format!(">{iterations}"), |k| k.to_string());
    ctx.run.write_json(
        "summary.json",
        &serde_json::json!({
            "task": name,
            "algorithm": algorithm.name(),
            "iterations": iterations,
            "iterations_to_90": to_target,
            "samples": result.history.last().map_or(0, |m| m.samples),
            "final": final_eval,
        }),
    )?;
    // Plots last: a plotting error loses nothing.
    let stochastic: Vec<(f64, f64)> = result
        .history
        .iter()
        .map(|m| (m.iteration as f64, m.success_stochastic))
        .collect();
    let deterministic: Vec<(f64, f64)> = result
        .history
        .iter()
        .filter_map(|m| m.success_deterministic.map(|s| (m.iteration as f64, s)))
        .collect();
    let returns: Vec<(f64, f64)> = result
        .history
        .iter()
        .map(|m| (m.iteration as f64, m.return_mean))
        .collect();
    let plots = [
        (
            "learning_curve",
            "success rate",
            vec![
                Series {
                    label: "sampled",
                    points: &stochastic,
                },
                Series {
                    label: "mean action",
                    points: &deterministic,
                },
            ],
        ),
        (
            "return_curve",
            "mean return",
            vec![Series {
                label: "sampled",
                points: &returns,
            }],
        ),
    ];
    for (stem, y, series) in &plots {
        if let Err(e) = line_plot(
            &ctx.run.file(stem),
            &format!("{name} {}", algorithm.name()),
            "iteration",
            y,
            series,
        ) {
            eprintln!("warning: {e}");
        }
    }
    if let Some(m) = result.history.last() {
        println!("final_sampled_success: {:.3}", m.success_stochastic);
        println!("samples: {}", m.samples);
    }
    println!("checkpoint: {}", ckpt.display());
    println!("iterations: {iterations}");
    println!("iterations_to_90: {to_target}");
    println!("final_episodes: {}", config.final_episodes);
    if let Some(recorder) = recorder {
        record_evaluation_episode(
            recorder,
            ctx.task,
            &mut NeuralPolicy::new(result.policy.clone()),
            ctx.seed,
        )?;
    }
    println!("mean_return: {:.4}", final_eval.mean_return);
    println!("success_rate: {:.3}", final_eval.success_rate);
    Ok(())
}

//! The learning subcommands every task binary has, over any [`Task`] and any expert, declared
//! once ([`LearnCommand`], flattened into every binary family's commands) and run by one
//! dispatcher ([`run_learning`]): `demos` (expert episodes to an .npz dataset), `bc`
//! (behaviour cloning on a dataset), `dagger` (DAgger, and with `--compare-bc` behaviour
//! cloning at the same label budget), `eval` (a checkpoint over episodes) and the
//! policy-gradient learners ([`super::pg`]). Each writes into the run directory and prints
//! `name: value` lines, the success rate last.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use super::pg::{PgArgs, PgCommand, PgConfig};
use super::run::RunSettings;
use super::video::VideoArgs;
use crate::env::{Evaluation, Policy, PolicyError, VecEnv};
use crate::io::checkpoint::{load_policy, save_policy};
use crate::io::dataset::Dataset;
use crate::io::plot::{Series, line_plot};
use crate::io::run_dir::RunDir;
use crate::learn::bc::{BcSettings, new_policy, train, training_arrays};
use crate::learn::dagger::{DaggerSettings, IterationReport, dagger};
use crate::learn::evaluate::{evaluate, evaluate_until};
use crate::learn::experts::{DemoNoise, ExpertKind};
use crate::learn::pg::Algorithm;
use crate::learn::policy::NeuralPolicy;
use crate::nn::BcTrainer;
use crate::seeds::{self, Stream};
use crate::sim::State;
use crate::task::Task;

use crate::learn::demos::{
    DEMO_NOISE, RecordSpec, Recorded, SUCCESSFUL_ONLY, Skipped, record, recording_expert,
};
pub use crate::learn::demos::{DemoRecording, ExpertFactory};

/// Flags of the learning subcommands.
#[derive(Args, Debug, Clone)]
pub struct LearnArgs {
    /// Which expert labels the states (planning tasks; the ADROIT tasks have one expert, the
    /// sampling MPC, and refuse `tvlg`); overrides `[run] expert` (default mpc).
    #[arg(long, value_enum)]
    pub expert: Option<ExpertKind>,
    /// Standard deviation of the noise on the start state's qpos (rad or m; planning tasks);
    /// overrides `[reset] qpos_std` (default 0.05).
    #[arg(long, allow_negative_numbers = true)]
    pub init_noise: Option<f64>,
    /// Evaluation episodes (conditions cycle).
    #[arg(long)]
    pub eval_episodes: Option<usize>,
    /// Behaviour-cloning loss (overrides the config's `[learn.bc] loss` and
    /// `[learn.dagger.bc] loss`): mse on the mean, or nll (Gaussian negative log-likelihood,
    /// which also fits log σ).
    #[arg(long, value_enum)]
    pub loss: Option<LossArg>,
    /// Noise injected into the expert's executed actions while it records demonstrations
    /// (`demos`, and the demonstrations `dapg` records): the standard deviation σ in action
    /// units; the label stays the expert's clean action (DART). Overrides
    /// `[learn.demo_noise] std` (default 0: clean demonstrations).
    #[arg(long, allow_negative_numbers = true, value_name = "STD")]
    pub demo_noise: Option<f64>,
    /// The correlation ρ in [0, 1) of consecutive noise values (0: white noise). Overrides
    /// `[learn.demo_noise] correlation` (default 0).
    #[arg(long, allow_negative_numbers = true, value_name = "RHO")]
    pub demo_noise_correlation: Option<f64>,
    /// Record only the expert's successful episodes (`demos`, and the demonstrations `dapg`
    /// and the main job record): episodes are run until that many succeeded, at most 4 ×
    /// as many in all. Sets `[learn] demos_successful_only` (default false: every episode
    /// that ran without an error is recorded).
    #[arg(long)]
    pub successful_only: bool,
}

/// `--loss` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LossArg {
    /// Mean squared error of the mean action.
    Mse,
    /// Gaussian negative log-likelihood.
    Nll,
}

impl LossArg {
    /// The library's loss.
    pub fn loss(self) -> crate::nn::BcLoss {
        match self {
            LossArg::Mse => crate::nn::BcLoss::Mse,
            LossArg::Nll => crate::nn::BcLoss::Nll,
        }
    }
}

/// The `[learn]` table of a config file: DAgger (and its BC comparison), behaviour cloning
/// of the `bc` subcommand, and the evaluation episodes of `bc` and `eval`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnConfig {
    /// DAgger (and its BC comparison).
    pub dagger: DaggerSettings,
    /// Behaviour cloning of the `bc` subcommand.
    pub bc: BcSettings,
    /// Evaluation episodes of `bc` and `eval`. Default 20.
    pub eval_episodes: usize,
    /// Noise injected into the expert's actions while it records demonstrations (`demos`,
    /// DAPG's recorded demonstrations). Default none.
    pub demo_noise: DemoNoise,
    /// Whether the demonstrations keep only the expert's successful episodes. Default false.
    pub demos_successful_only: bool,
}

impl Default for LearnConfig {
    fn default() -> Self {
        LearnConfig {
            dagger: DaggerSettings::default(),
            bc: BcSettings::default(),
            eval_episodes: 20,
            demo_noise: DemoNoise::default(),
            demos_successful_only: false,
        }
    }
}

impl LearnConfig {
    /// Applies the flags: `--eval-episodes` to every evaluation, `--loss` to both losses.
    pub fn apply(&mut self, args: &LearnArgs) {
        if let Some(e) = args.eval_episodes {
            self.dagger.eval_episodes = e;
            self.eval_episodes = e;
        }
        if let Some(l) = args.loss {
            self.dagger.bc.loss = l.loss();
            self.bc.loss = l.loss();
        }
        if let Some(s) = args.demo_noise {
            self.demo_noise.std = s;
        }
        if let Some(r) = args.demo_noise_correlation {
            self.demo_noise.correlation = r;
        }
        if args.successful_only {
            self.demos_successful_only = true;
        }
    }

    /// How demonstrations are recorded under this config.
    pub fn recording(&self) -> DemoRecording {
        DemoRecording {
            noise: self.demo_noise,
            successful_only: self.demos_successful_only,
        }
    }
}

/// What every learning command works on: the task (its reset distribution as configured),
/// the run directory and the seed.
pub struct RunContext<'a, T: Task> {
    /// The task.
    pub task: &'a T,
    /// The run directory.
    pub run: &'a RunDir,
    /// The run's seed.
    pub seed: u64,
}

impl<T: Task> RunContext<'_, T> {
    fn envs(&self) -> Result<VecEnv<T>> {
        Ok(VecEnv::new(self.task, rayon::current_num_threads())?)
    }

    /// What the task would say about a dataset's or checkpoint's observation size
    /// `found_obs_dim` that is not its own: a hint when the difference is the model's velocity
    /// count (the file was made with or without `--velocities`), else nothing.
    pub(crate) fn obs_dim_hint(&self, found_obs_dim: usize) -> &'static str {
        velocities_hint(found_obs_dim, self.task.obs_dim(), self.task.model().nv())
    }

    /// Refuses a dataset whose observation or action size is not the task's, naming the
    /// file, both sizes and, when the difference is the velocity count, the flag to change.
    pub(crate) fn check_dataset_dims(&self, data: &Dataset, path: &Path) -> Result<()> {
        if (data.obs_dim, data.act_dim) != (self.task.obs_dim(), self.task.action_dim()) {
            bail!(
                "{} has obs_dim {} / act_dim {}, the {} task needs {} / {}{}",
                path.display(),
                data.obs_dim,
                data.act_dim,
                self.task.name(),
                self.task.obs_dim(),
                self.task.action_dim(),
                self.obs_dim_hint(data.obs_dim)
            );
        }
        Ok(())
    }

    fn state_dim(&self) -> usize {
        State::flat_len(&self.task.model().sizes()) + self.task.params().len()
    }
}

/// A progress bar over `len` items.
pub fn progress_bar(len: u64, message: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message(message.to_string());
    bar
}

/// The hint of [`RunContext::obs_dim_hint`]: `found` observations against the task's
/// `expected`, whose model has `nv` velocities.
fn velocities_hint(found: usize, expected: usize, nv: usize) -> &'static str {
    if nv > 0 && found == expected + nv {
        " (it holds the joint velocities too: it was made with --velocities; pass --velocities)"
    } else if nv > 0 && found + nv == expected {
        " (it was made without --velocities; drop --velocities)"
    } else {
        ""
    }
}

fn print_eval(prefix: &str, e: &Evaluation) {
    println!("{prefix}mean_return: {:.4}", e.mean_return);
    println!("{prefix}success_rate: {:.3}", e.success_rate);
}

/// `demos`: `episodes` expert episodes to an .npz dataset (appended to `dataset` if it names
/// an existing file; default `demos.npz` in the run directory). Prints the file (as
/// `shown_as` where the caller renames it once complete, as dapg does), its episode count and
/// the expert's success rate (over every episode run). Episodes that failed with an
/// error are reported and not recorded; with `successful_only`, neither are those that did
/// not meet the task's success rule, and episodes are run until `episodes` successful ones
/// are recorded (at most [`crate::learn::demos::ATTEMPTS_PER_DEMO`] × `episodes` in all, else an error; the file
/// keeps those recorded). The file is saved after every batch.
pub fn demos<T: Task>(
    ctx: &RunContext<'_, T>,
    make_expert: &ExpertFactory<'_>,
    episodes: usize,
    dataset: Option<&Path>,
    shown_as: Option<&Path>,
    recording: DemoRecording,
) -> Result<()> {
    let successful_only = recording.successful_only;
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    super::install_interrupt_handler();
    let path = dataset.map_or_else(|| ctx.run.file("demos.npz"), Path::to_path_buf);
    let name = recording_expert(make_expert, recording.noise)?.name();
    println!("expert: {name}");
    let meta = serde_json::json!({
        "task": ctx.task.name(),
        "expert": name,
        DEMO_NOISE: recording.noise,
        SUCCESSFUL_ONLY: successful_only,
        "seed": ctx.seed,
        "model": ctx.task.model().source(),
        "initial_state_layout": "State::to_flat (time, qpos, qvel, act, ctrl, qacc_warmstart, \
            mocap, userdata, applied forces, extra) followed by the task's reset parameters",
    });
    let bar = progress_bar(episodes as u64, &format!("{} demos", ctx.task.name()));
    let mut envs = ctx.envs()?;
    let spec = RecordSpec {
        episodes,
        seed: ctx.seed,
        recording,
        metadata: meta,
    };
    let recorded = record(
        &mut envs,
        make_expert,
        &path,
        &spec,
        ctx.state_dim(),
        &mut |s, why| match why {
            Skipped::Failed => bar.suspend(|| {
                eprintln!(
                    "episode {} failed and is not recorded: {}",
                    s.episode,
                    s.error.as_deref().unwrap_or("")
                )
            }),
            Skipped::Unsuccessful => bar.suspend(|| {
                eprintln!(
                    "episode {} did not succeed ({} goal steps) and is not recorded",
                    s.episode, s.goal_steps
                )
            }),
        },
        &|kept| bar.set_position(kept as u64),
        &super::interrupted,
    )?;
    bar.finish_and_clear();
    let Recorded {
        dataset: total,
        summaries,
        kept,
        interrupted,
    } = recorded;
    let eval = Evaluation::of(&summaries);
    ctx.run.write_json("summary.json", &eval)?;
    let remaining = if successful_only {
        episodes - kept
    } else {
        episodes - summaries.len()
    };
    if interrupted {
        return Err(crate::cli::stopped(format!(
            "interrupted after {} episodes ({kept} of the {episodes} recorded): they are saved in \
             {} ({} episodes in the file); rerun with --episodes {} --dataset {} to add the rest",
            summaries.len(),
            path.display(),
            total.episodes().len(),
            remaining,
            path.display()
        )));
    }
    if successful_only && kept < episodes {
        bail!(
            "the expert succeeded in {kept} of {} episodes, short of the {episodes} asked for: \
             they are saved in {} ({} episodes in the file); rerun to try more, or drop \
             --successful-only",
            summaries.len(),
            path.display(),
            total.episodes().len()
        );
    }
    println!("dataset: {}", shown_as.unwrap_or(&path).display());
    println!("episodes_in_file: {}", total.episodes().len());
    println!("failed_episodes: {}", eval.failed_episodes);
    if successful_only {
        println!(
            "unsuccessful_not_recorded: {}",
            summaries.len() - eval.failed_episodes - kept
        );
    }
    println!("mean_return: {:.4}", eval.mean_return);
    println!("expert_success_rate: {:.3}", eval.success_rate);
    Ok(())
}

/// `bc`: behaviour cloning on a dataset, then an evaluation over `eval_episodes`; writes
/// `policy.safetensors` (+ `.json`), `metrics.jsonl`, `loss.svg`/`.png`, `summary.json`.
pub fn bc<T: Task>(
    ctx: &RunContext<'_, T>,
    dataset_path: &Path,
    settings: &BcSettings,
    eval_episodes: usize,
) -> Result<()> {
    let name = ctx.task.name();
    let data = Dataset::load(dataset_path)?;
    ctx.check_dataset_dims(&data, dataset_path)?;
    let (obs, act) = data.flat();
    super::install_interrupt_handler();
    // `learn::bc::fit` epoch by epoch, so that Ctrl-C keeps the last complete epoch.
    let mut rng = seeds::rng(ctx.seed, Stream::Init, 0);
    let mut policy = new_policy(&obs, &act, data.obs_dim, data.act_dim, settings, &mut rng)?;
    let (obs_n, act_n) = training_arrays(&policy, &obs, &act)?;
    let mut trainer = BcTrainer::new(&policy, settings.loss, settings.adam)?;
    let bar = progress_bar(settings.epochs as u64, &format!("{name} bc"));
    let mut losses = Vec::with_capacity(settings.epochs);
    while losses.len() < settings.epochs && !super::interrupted() {
        let loss = train(
            &mut policy,
            &mut trainer,
            &obs_n,
            &act_n,
            1,
            settings.batch_size,
            &mut rng,
        )?;
        losses.extend(loss);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let ckpt = ctx.run.file("policy.safetensors");
    save_policy(
        &ckpt,
        &policy,
        Some(name),
        serde_json::json!({"algorithm": "bc", "dataset": dataset_path, "samples": data.steps(),
            "settings": settings}),
    )?;
    #[derive(Serialize)]
    struct Line {
        epoch: usize,
        loss: f64,
    }
    let lines: Vec<Line> = losses
        .iter()
        .enumerate()
        .map(|(epoch, &loss)| Line { epoch, loss })
        .collect();
    ctx.run.write_jsonl("metrics.jsonl", &lines)?;
    if losses.len() < settings.epochs {
        return Err(crate::cli::stopped(format!(
            "interrupted after {} of {} epochs: that policy is saved in {} (not evaluated)",
            losses.len(),
            settings.epochs,
            ckpt.display()
        )));
    }
    let neural = NeuralPolicy::new(policy);
    let mut envs = ctx.envs()?;
    let eval = evaluate(&mut envs, &neural, eval_episodes, ctx.seed)?;
    ctx.run.write_json("summary.json", &eval)?;
    let points: Vec<(f64, f64)> = lines
        .iter()
        .map(|l| ((l.epoch + 1) as f64, l.loss))
        .collect();
    line_plot(
        &ctx.run.file("loss"),
        &format!("{name}: behaviour cloning loss"),
        "epoch",
        "loss",
        &[Series {
            label: "train loss",
            points: &points,
        }],
    )?;
    println!("checkpoint: {}", ckpt.display());
    println!("demonstrations: {}", data.episodes().len());
    println!("samples: {}", data.steps());
    println!(
        "final_loss: {:.6}",
        losses.last().copied().unwrap_or(f64::NAN)
    );
    println!("eval_episodes: {eval_episodes}");
    print_eval("", &eval);
    Ok(())
}

/// `eval`: a checkpoint's mean action over `episodes` evaluation episodes. Any hidden widths
/// and activation load; the dimensions must be the task's.
pub fn eval<T: Task>(
    ctx: &RunContext<'_, T>,
    checkpoint: &Path,
    episodes: usize,
    video: &super::video::VideoArgs,
) -> Result<()> {
    let (policy, _) = load_policy(checkpoint)?;
    if policy.obs_dim() != ctx.task.obs_dim() || policy.act_dim() != ctx.task.action_dim() {
        bail!(
            "{}: the checkpoint maps {} observations to {} actions; {} has {} and {}{}",
            checkpoint.display(),
            policy.obs_dim(),
            policy.act_dim(),
            ctx.task.name(),
            ctx.task.obs_dim(),
            ctx.task.action_dim(),
            ctx.obs_dim_hint(policy.obs_dim())
        );
    }
    let neural = NeuralPolicy::new(policy);
    let recorder =
        super::video::Recorder::start(video, ctx.task.model(), super::video::control_dt(ctx.task))?;
    let mut envs = ctx.envs()?;
    super::install_interrupt_handler();
    println!(
        "policy: {} ({} observations → {} actions)",
        checkpoint.display(),
        ctx.task.obs_dim(),
        ctx.task.action_dim()
    );
    let bar = progress_bar(episodes as u64, "evaluation");
    // Ctrl-C starts no new episode; the finished ones are reported and saved.
    let e = evaluate_until(
        &mut envs,
        &neural,
        episodes,
        ctx.seed,
        &|done| bar.set_position(done as u64),
        &super::interrupted,
    )?;
    bar.finish_and_clear();
    ctx.run.write_json("summary.json", &e)?;
    println!("episodes: {}", e.episodes);
    println!("failed_episodes: {}", e.failed_episodes);
    println!("mean_goal_steps: {:.1}", e.mean_goal_steps);
    print_eval("", &e);
    if e.episodes < episodes {
        return Err(crate::cli::stopped(format!(
            "interrupted after {} of {episodes} episodes: their figures above are saved in {}",
            e.episodes,
            ctx.run.file("summary.json").display()
        )));
    }
    if let Some(recorder) = recorder {
        super::video::record_evaluation_episode(recorder, ctx.task, &mut neural.clone(), ctx.seed)?;
    }
    Ok(())
}

/// `dagger` (and `--compare-bc`): DAgger with experts from `make_expert`, and optionally
/// behaviour cloning at the same label budget; state saved after every iteration in
/// `<method>_state/` (a rerun on the same `--out` resumes); writes `metrics.jsonl`,
/// `learning_curve.svg`/`.png`, `<method>_policy.safetensors`, `<method>_data.npz`,
/// `summary.json`; prints `<method>_labels`, `<method>_mean_return` and, last,
/// `<method>_success_rate` for each. The first Ctrl-C finishes the current iteration, saves it
/// and exits with a message that says how to resume.
pub fn run_dagger<T: Task>(
    ctx: &RunContext<'_, T>,
    make_expert: &ExpertFactory<'_>,
    settings: &DaggerSettings,
    compare_bc: bool,
) -> Result<()> {
    super::install_interrupt_handler();
    let name = ctx.task.name();
    println!("expert: {}", make_expert()?.name());
    let total = settings.iterations as u64 * (1 + u64::from(compare_bc));
    let bar = progress_bar(total, &format!("{name} dagger"));
    let mut runs: Vec<(&str, DaggerSettings)> = vec![("dagger", settings.clone())];
    if compare_bc {
        runs.push(("bc", settings.as_bc()));
    }
    let mut envs = ctx.envs()?;
    let mut finals = Vec::new();
    let mut curves = Vec::new();
    let mut all_lines = Vec::new();
    for (label, s) in &runs {
        let state_dir = ctx.run.file(&format!("{label}_state"));
        let result = dagger(
            &mut envs,
            make_expert,
            s,
            ctx.seed,
            Some(&state_dir),
            |r: &IterationReport, _: &_| {
                bar.inc(1);
                bar.set_message(format!(
                    "{label} iteration {}: success {:.2}",
                    r.iteration, r.success_rate
                ));
                if super::interrupted() {
                    std::ops::ControlFlow::Break(())
                } else {
                    std::ops::ControlFlow::Continue(())
                }
            },
        )
        .with_context(|| format!("{name} {label}"))?;
        if !result.complete && super::interrupted() {
            bar.finish_and_clear();
            return Err(crate::cli::stopped(format!(
                "interrupted: {label} saved {} iterations in {}; rerun the same command with \
                 --out {} to resume",
                result.reports.len(),
                state_dir.display(),
                ctx.run.path().display()
            )));
        }
        if result.resumed_iterations > 0 {
            bar.inc(result.resumed_iterations as u64);
            eprintln!(
                "{label}: resumed after {} saved iterations in {}",
                result.resumed_iterations,
                ctx.run.path().display()
            );
        }
        for r in &result.reports {
            all_lines.push(serde_json::json!({"method": label, "report": r}));
        }
        let ckpt = ctx.run.file(&format!("{label}_policy.safetensors"));
        save_policy(
            &ckpt,
            &result.policy.policy,
            Some(name),
            serde_json::json!({"algorithm": label, "labels": result.dataset.steps(), "settings": s}),
        )?;
        result
            .dataset
            .save(&ctx.run.file(&format!("{label}_data.npz")))?;
        let points: Vec<(f64, f64)> = result
            .reports
            .iter()
            .map(|r| (r.labels as f64, r.success_rate))
            .collect();
        let last = result.reports.last().cloned().context("no iterations")?;
        finals.push((*label, last));
        curves.push((*label, points));
    }
    bar.finish_and_clear();
    ctx.run.write_jsonl("metrics.jsonl", &all_lines)?;
    let summary: serde_json::Map<String, serde_json::Value> = finals
        .iter()
        .map(|(l, r)| (l.to_string(), serde_json::to_value(r).unwrap_or_default()))
        .collect();
    ctx.run.write_json("summary.json", &summary)?;
    let series: Vec<Series<'_>> = curves
        .iter()
        .map(|(label, points)| Series { label, points })
        .collect();
    line_plot(
        &ctx.run.file("learning_curve"),
        &format!("{name}: success rate against expert labels"),
        "expert labels",
        "success rate",
        &series,
    )?;
    println!("eval_episodes: {}", settings.eval_episodes);
    for (label, r) in &finals {
        println!("{label}_labels: {}", r.labels);
        println!("{label}_mean_return: {:.4}", r.mean_return);
    }
    for (label, r) in &finals {
        println!("{label}_success_rate: {:.3}", r.success_rate);
    }
    Ok(())
}

/// The learning commands every task binary has, declared once: `demos`, `bc`, `dagger`,
/// `eval` and the policy-gradient learners ([`PgCommand`]); `T` holds the binary family's own
/// task flags (`AdroitArgs` on the ADROIT binaries, `PlanLearnArgs` on the planning ones),
/// flattened into each. A family's command enum flattens this one beside its own commands
/// (`plan`, `mpc`, `gps`), and [`run_learning`] runs them for every family.
#[derive(Subcommand, Debug, Clone)]
pub enum LearnCommand<T: Args> {
    /// Records expert demonstrations to an .npz dataset (observations, the expert's actions —
    /// in [−1, 1] on ADROIT —, rewards, terminated/truncated, episode boundaries, each
    /// episode's initial task state: the physics state then the reset parameters; numpy opens
    /// it with np.load). Conditions cycle; on the planning tasks the experts are planned for
    /// every condition first, and episodes start from each condition's start state plus noise.
    Demos {
        /// Task flags.
        #[command(flatten)]
        task: T,
        /// Learning flags (`--demo-noise`, `--demo-noise-correlation`, `--successful-only`).
        #[command(flatten)]
        learn: LearnArgs,
        /// Dataset file to append to (default: demos.npz in the run directory). An existing
        /// file is extended (the episode numbering, and so the seeds, continue after its
        /// episodes); it is replaced only once the new file is complete. Ctrl-C keeps the
        /// episodes finished so far.
        #[arg(long, value_name = "FILE.npz")]
        dataset: Option<PathBuf>,
    },
    /// Behaviour cloning on a dataset (from `demos`); evaluates the policy over
    /// --eval-episodes episodes; writes policy.safetensors (+ .json), metrics.jsonl, loss.svg /
    /// .png, summary.json; prints success_rate last.
    Bc {
        /// Task flags.
        #[command(flatten)]
        task: T,
        /// Learning flags.
        #[command(flatten)]
        learn: LearnArgs,
        /// The dataset.
        #[arg(long, value_name = "FILE.npz")]
        dataset: PathBuf,
    },
    /// DAgger with the task's expert: β-mixed roll-outs, expert labels at every visited state,
    /// aggregated data, retraining, evaluation after every iteration. `--compare-bc` also runs
    /// behaviour cloning with the same budget of expert labels and prints both success rates.
    /// Writes metrics.jsonl, learning_curve.svg / .png, checkpoints and datasets per method;
    /// rerunning on the same --out resumes.
    Dagger {
        /// Task flags.
        #[command(flatten)]
        task: T,
        /// Learning flags.
        #[command(flatten)]
        learn: LearnArgs,
        /// Also run behaviour cloning with the same label budget.
        #[arg(long)]
        compare_bc: bool,
    },
    /// Evaluates a neural checkpoint (policy.safetensors from a trainer) with its mean action
    /// over episodes from the reset distribution: success rate and mean return.
    Eval {
        /// Task flags.
        #[command(flatten)]
        task: T,
        /// Learning flags (`--eval-episodes`: the episodes).
        #[command(flatten)]
        learn: LearnArgs,
        /// The checkpoint.
        #[arg(long, value_name = "FILE.safetensors")]
        checkpoint: PathBuf,
        /// A video of the first evaluation episode.
        #[command(flatten)]
        video: VideoArgs,
    },
    /// The policy-gradient learners (`reinforce`, `npg`, `dapg`, `ppo`; DAPG's demonstrations
    /// recorded from the task's expert).
    #[command(flatten)]
    Pg(Box<PgCommand<T>>),
}

impl<T: Args> LearnCommand<T> {
    /// The command's name (its run directory's suffix, the config's resume rule).
    pub fn name(&self) -> &'static str {
        match self {
            LearnCommand::Demos { .. } => "demos",
            LearnCommand::Bc { .. } => "bc",
            LearnCommand::Dagger { .. } => "dagger",
            LearnCommand::Eval { .. } => "eval",
            LearnCommand::Pg(c) => c.algorithm().name(),
        }
    }

    /// The family's task flags.
    pub fn task_args(&self) -> &T {
        match self {
            LearnCommand::Demos { task, .. }
            | LearnCommand::Bc { task, .. }
            | LearnCommand::Dagger { task, .. }
            | LearnCommand::Eval { task, .. } => task,
            LearnCommand::Pg(c) => &c.args().task,
        }
    }

    /// The learning flags.
    pub fn learn_args(&self) -> &LearnArgs {
        match self {
            LearnCommand::Demos { learn, .. }
            | LearnCommand::Bc { learn, .. }
            | LearnCommand::Dagger { learn, .. }
            | LearnCommand::Eval { learn, .. } => learn,
            LearnCommand::Pg(c) => &c.args().learn,
        }
    }

    /// The video flags of the commands that have them.
    pub fn video(&self) -> Option<&VideoArgs> {
        match self {
            LearnCommand::Eval { video, .. } => Some(video),
            LearnCommand::Pg(c) => Some(&c.args().video),
            _ => None,
        }
    }

    /// The policy-gradient learner and its flags, for those commands.
    pub fn pg(&self) -> Option<(Algorithm, &PgArgs)> {
        match self {
            LearnCommand::Pg(c) => Some((c.algorithm(), &c.args().pg)),
            _ => None,
        }
    }

    /// Applies the flags every family shares to its config's `[learn]` and `[pg]` tables and
    /// to `run`, the `[run]` entries of the learning commands (the family applies its own
    /// task flags).
    pub fn apply(&self, learn: &mut LearnConfig, pg: &mut PgConfig, run: &mut RunSettings) {
        learn.apply(self.learn_args());
        match self {
            LearnCommand::Demos { dataset, .. } => {
                if let Some(d) = dataset {
                    run.dataset = Some(d.clone());
                }
            }
            LearnCommand::Bc { dataset, .. } => run.dataset = Some(dataset.clone()),
            LearnCommand::Dagger { compare_bc, .. } => run.compare_bc |= *compare_bc,
            LearnCommand::Eval { checkpoint, .. } => run.checkpoint = Some(checkpoint.clone()),
            LearnCommand::Pg(c) => {
                if let Some(e) = c.args().learn.eval_episodes {
                    pg.final_episodes = e;
                }
                pg.apply(&c.args().pg);
            }
        }
    }
}

/// What a binary family gives the shared learning commands: its experts, made only when a
/// command needs them (the planning tasks plan one per condition first).
pub trait Experts<T: Task> {
    /// What the experts are made from (planned controllers, a planner's settings).
    type Source: Sync;
    /// Makes the source (plans, say). Errors: the planning's.
    fn source(&self) -> Result<Self::Source>;
    /// One expert (one per worker of the episode runner) from `source`.
    ///
    /// Errors: an expert that cannot be built (a condition without a plan).
    fn expert<'s>(source: &'s Self::Source) -> Result<Box<dyn Policy + Send + 's>, PolicyError>;
}

/// The figures of a learning command that differ by family.
#[derive(Debug, Clone, Copy)]
pub struct LearnCounts {
    /// Episodes `demos` records.
    pub demo_episodes: usize,
    /// Episodes `eval` runs.
    pub eval_episodes: usize,
}

/// Runs a learning command on `ctx` — the one dispatcher every binary family shares: `demos`,
/// `bc`, `dagger`, `eval` and the policy-gradient learners, with the family's `experts` made
/// only for the commands that use them (`demos`, `dagger`, and DAPG without demonstrations).
///
/// Errors: the command's.
#[allow(clippy::too_many_arguments)]
pub fn run_learning<T: Task, A: Args, E: Experts<T>>(
    ctx: &RunContext<'_, T>,
    command: &LearnCommand<A>,
    experts: &E,
    learn: &LearnConfig,
    pg: &PgConfig,
    run: &RunSettings,
    counts: LearnCounts,
) -> Result<()> {
    match command {
        LearnCommand::Demos { .. } => {
            let source = experts.source()?;
            let make = || E::expert(&source);
            demos(
                ctx,
                &make,
                counts.demo_episodes,
                run.dataset.as_deref(),
                None,
                learn.recording(),
            )
        }
        LearnCommand::Bc { dataset, .. } => bc(ctx, dataset, &learn.bc, learn.eval_episodes),
        LearnCommand::Dagger { .. } => {
            let source = experts.source()?;
            let make = || E::expert(&source);
            run_dagger(ctx, &make, &learn.dagger, run.compare_bc)
        }
        LearnCommand::Eval {
            checkpoint, video, ..
        } => eval(ctx, checkpoint, counts.eval_episodes, video),
        LearnCommand::Pg(c) => {
            let algorithm = c.algorithm();
            // The expert is made only if DAPG's demonstrations must be recorded.
            let needs_expert = algorithm == Algorithm::Dapg
                && pg.demos.is_none()
                && !ctx.run.file("demos.npz").is_file();
            let source = if needs_expert {
                Some(experts.source()?)
            } else {
                None
            };
            let make = || match &source {
                Some(s) => E::expert(s),
                None => Err(PolicyError::Unavailable("no expert was made".into())),
            };
            super::pg::run_pg(
                ctx,
                algorithm,
                pg,
                needs_expert.then_some(&make as &ExpertFactory<'_>),
                learn.recording(),
                command.video(),
            )
        }
    }
}

impl crate::settings::Validate for LearnConfig {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        self.dagger.validate().map_err(|e| e.within("dagger"))?;
        self.bc.validate().map_err(|e| e.within("bc"))?;
        crate::settings::at_least("eval_episodes", self.eval_episodes, 1)?;
        self.demo_noise
            .validate()
            .map_err(|e| e.within("demo_noise"))
    }
}

#[cfg(test)]
mod tests {
    use super::{DemoRecording, velocities_hint};
    use crate::io::dataset::Dataset;
    use crate::learn::experts::DemoNoise;

    #[test]
    fn a_files_recording_settings_are_read_from_its_metadata() {
        let path = std::path::Path::new("demos.npz");
        let of = |meta| DemoRecording::of(&Dataset::new(1, 1, 1, meta), path);
        // A file from before the settings existed: clean, every episode.
        assert_eq!(of(serde_json::json!({})).unwrap(), DemoRecording::default());
        let r = of(serde_json::json!({
            "successful_only": true,
            "demo_noise": {"std": 0.2, "correlation": 0.5},
        }))
        .unwrap();
        assert!(r.successful_only);
        assert_eq!((r.noise.std, r.noise.correlation), (0.2, 0.5));
        assert_ne!(r.noise, DemoNoise::default());
        let e = of(serde_json::json!({"demo_noise": "loud"})).unwrap_err();
        assert!(format!("{e:#}").contains("metadata demo_noise"), "{e:#}");
    }

    #[test]
    fn a_velocity_sized_mismatch_names_the_flag() {
        // relocate: 39 observations, 36 velocities.
        assert!(velocities_hint(75, 39, 36).contains("pass --velocities"));
        assert!(velocities_hint(39, 75, 36).contains("drop --velocities"));
        assert_eq!(velocities_hint(40, 39, 36), "");
        assert_eq!(velocities_hint(39, 39, 0), "");
    }
}

//! The ADROIT binaries (relocate, door, hammer, pen): `mpc` (the sampling-MPC expert over N
//! reset seeds: success rate, return, seconds per episode) and the learning commands
//! ([`super::learning`]: `demos`, `bc`, `dagger`, `eval`) with that expert. Every command
//! writes a run directory whose `config.toml` holds every setting, flags included.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use serde::{Deserialize, Serialize};

use super::Common;
use super::config::{self, ConfigError};
use super::learning::{
    self, Experts, LearnArgs, LearnCommand, LearnConfig, LearnCounts, progress_bar,
};
use super::pg::{PgArgs, PgConfig};
use super::run::RunSettings;
use super::video::{Recorder, VideoArgs, control_dt, record_episode};
use crate::env::{EpisodeOptions, EpisodeSummary, Evaluation, Policy, VecEnv};
use crate::io::run_dir::RunDir;
use crate::learn::experts::{ExpertSettings, SamplingExpert};
use crate::learn::pg::Algorithm;
use crate::settings::{SettingError, Validate};
use crate::sim::Model;
use crate::task::adroit::{Adroit, AdroitKind, AdroitSettings, HorizonMode, RewardKind};

/// Task flags of every ADROIT subcommand.
#[derive(Args, Debug, Clone, Default)]
pub struct AdroitArgs {
    /// Episodes to run (`mpc`, `demos`, `eval`); overrides `[run] episodes` (default 10).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Horizon and termination: `paper` (pen 100 steps, ends when dropped; others 200) or
    /// `gymnasium` (200 everywhere, never terminated). Overrides `[task] horizon`.
    #[arg(long, value_enum)]
    pub horizon: Option<HorizonArg>,
    /// Dense (shaped) or sparse (+10 / −0.1) reward. Overrides `[task] reward`.
    #[arg(long, value_enum)]
    pub reward: Option<RewardArg>,
    /// Append the joint velocities (qvel) to the observation (mj_envs' observation has
    /// positions only). Sets `[task] velocities`; a dataset or checkpoint made with it needs it.
    #[arg(long)]
    pub velocities: bool,
}

/// `--horizon` values.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum HorizonArg {
    /// The DAPG paper's horizons.
    Paper,
    /// Gymnasium's.
    Gymnasium,
}

/// `--reward` values.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum RewardArg {
    /// Shaped.
    Dense,
    /// Sparse.
    Sparse,
}

/// The subcommands.
#[derive(Subcommand, Debug, Clone)]
pub enum Command {
    /// Runs the expert (predictive-sampling MPC on the task's planning cost, replanning at
    /// every control step) for --episodes episodes from the reset distribution. Writes
    /// config.toml, episodes.jsonl, summary.json; prints seconds_per_episode and success_rate.
    Mpc {
        /// Task flags.
        #[command(flatten)]
        task: AdroitArgs,
        /// A video of episode 0 (run once more, after the episodes, with the same start).
        #[command(flatten)]
        video: VideoArgs,
    },
    /// The learning commands every binary has (`demos`, `bc`, `dagger`, `eval`, `reinforce`,
    /// `npg`, `dapg`, `ppo`), with the sampling expert.
    #[command(flatten)]
    Learn(LearnCommand<AdroitArgs>),
}

impl Command {
    /// The video flags of the commands that have them.
    pub fn video(&self) -> Option<&VideoArgs> {
        match self {
            Command::Mpc { video, .. } => Some(video),
            Command::Learn(l) => l.video(),
        }
    }

    fn name(&self) -> &'static str {
        match self {
            Command::Mpc { .. } => "mpc",
            Command::Learn(l) => l.name(),
        }
    }
    fn task_args(&self) -> &AdroitArgs {
        match self {
            Command::Mpc { task, .. } => task,
            Command::Learn(l) => l.task_args(),
        }
    }
    /// The policy-gradient learner, its flags and the learning flags, for those commands.
    pub fn pg(&self) -> Option<(Algorithm, &PgArgs, &LearnArgs)> {
        match self {
            Command::Learn(l) => l.pg().map(|(a, pg)| (a, pg, l.learn_args())),
            Command::Mpc { .. } => None,
        }
    }
}

/// The command line of an ADROIT binary.
#[derive(Parser, Debug)]
pub struct Cli {
    /// Flags every binary has.
    #[command(flatten)]
    pub common: Common,
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The config of an ADROIT binary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdroitConfig {
    /// What the flags set.
    pub run: RunSettings,
    /// Horizon mode and reward.
    pub task: AdroitSettings,
    /// The expert's planner and cost weights (default: the task's,
    /// [`ExpertSettings::for_task`]).
    pub expert: ExpertSettings,
    /// Learning: DAgger, behaviour cloning, evaluation.
    pub learn: LearnConfig,
    /// Policy gradients (`reinforce`, `npg`, `dapg`, `ppo`).
    pub pg: PgConfig,
}

impl Default for AdroitConfig {
    fn default() -> Self {
        AdroitConfig::defaults_for(AdroitKind::Relocate)
    }
}

impl AdroitConfig {
    /// The defaults of `kind`, with DAgger sized for the sampling expert (about 13 s per
    /// expert episode on two cores): 6 iterations of 4 episodes, 20 evaluation episodes, the
    /// DAPG paper's 32 × 32 policy.
    pub fn defaults_for(kind: AdroitKind) -> AdroitConfig {
        let mut learn = LearnConfig::default();
        learn.dagger.bc.hidden = vec![32, 32];
        learn.bc.hidden = vec![32, 32];
        AdroitConfig {
            run: RunSettings::adroit(),
            task: AdroitSettings::default(),
            expert: ExpertSettings::for_task(kind),
            learn,
            pg: PgConfig::default(),
        }
    }

    /// Applies the command's flags over the config.
    pub fn apply(&mut self, common: &Common, command: &Command) {
        self.run.apply_common(common);
        let t = command.task_args();
        if let Some(e) = t.episodes {
            self.run.episodes = e;
        }
        if let Some(h) = t.horizon {
            self.task.horizon = match h {
                HorizonArg::Paper => HorizonMode::Paper,
                HorizonArg::Gymnasium => HorizonMode::Gymnasium,
            };
        }
        if let Some(r) = t.reward {
            self.task.reward = match r {
                RewardArg::Dense => RewardKind::Dense,
                RewardArg::Sparse => RewardKind::Sparse,
            };
        }
        if t.velocities {
            self.task.velocities = true;
        }
        if let Command::Learn(l) = command {
            if let Some(e) = l.learn_args().expert {
                self.run.expert = e;
            }
            l.apply(&mut self.learn, &mut self.pg, &mut self.run);
            // `eval` runs --episodes episodes; --eval-episodes says the same.
            if let (LearnCommand::Eval { .. }, Some(e)) = (l, l.learn_args().eval_episodes) {
                self.run.episodes = e;
            }
        }
    }
}

impl Validate for AdroitConfig {
    fn validate(&self) -> Result<(), SettingError> {
        self.run.validate().map_err(|e| e.within("run"))?;
        self.run.validate_adroit().map_err(|e| e.within("run"))?;
        self.expert.validate().map_err(|e| e.within("expert"))?;
        self.learn.validate().map_err(|e| e.within("learn"))?;
        self.pg.validate().map_err(|e| e.within("pg"))
    }
}

/// Loads the config of an ADROIT run: the generic defaults, the task's settings file
/// ([`config::task_layers`]; a resumed run's saved config), the user's file merged over them,
/// the flags over that, all validated.
pub fn load_config(
    kind: AdroitKind,
    common: &Common,
    command: &Command,
) -> Result<AdroitConfig, ConfigError> {
    let defaults = layered_defaults(kind, common, command, None)?;
    load_config_over(&defaults, common, command)
}

/// The defaults a command starts from: the generic ADROIT defaults
/// ([`AdroitConfig::defaults_for`]), with the learner's defaults for a policy-gradient
/// command.
pub fn command_defaults(kind: AdroitKind, command: &Command) -> AdroitConfig {
    let mut defaults = AdroitConfig::defaults_for(kind);
    if let Some((algorithm, _, _)) = command.pg() {
        defaults.pg = PgConfig::defaults_for(algorithm);
    }
    defaults
}

/// [`command_defaults`] with the layers of [`config::task_layers`]: the task's settings file,
/// `layer`'s own choices (`[command.<layer>]` of the file: `apprentice` for the main job) and
/// a resumed run's saved config.
///
/// Errors: a layer that does not fit ([`ConfigError`], naming it).
pub fn layered_defaults(
    kind: AdroitKind,
    common: &Common,
    command: &Command,
    layer: Option<&str>,
) -> Result<AdroitConfig, ConfigError> {
    let info = crate::task::registry::find(kind.name()).map_err(|e| ConfigError::Parse {
        path: PathBuf::from("<registry>"),
        message: e.to_string(),
    })?;
    let saved = super::saved_config(common, command.name());
    config::task_layers(
        &command_defaults(kind, command),
        info,
        layer,
        saved.as_deref(),
    )
}

/// The main job's defaults (`apprentice` with no subcommand): [`layered_defaults`] with the
/// `[command.apprentice]` layer of the task's settings file — DAPG's exploration σ at 0.3 ×
/// the demonstrations' after cloning (pen: 1, mjrl's), the step δ 0.2 on relocate and door,
/// mjrl's 0.05 on hammer and the paper's 0.1 on pen, only the expert's successful episodes as
/// demonstrations, and, on relocate, λ1 0.99 and demonstrations recorded under noise σ 0.1,
/// ρ 0.7 on the expert's executed actions (DART; docs/results.md has the runs that chose them).
///
/// Errors: as [`layered_defaults`].
pub fn main_job_defaults(
    kind: AdroitKind,
    common: &Common,
    command: &Command,
) -> Result<AdroitConfig, ConfigError> {
    layered_defaults(kind, common, command, Some("apprentice"))
}

/// [`load_config`] from other `defaults` (the main job's tuned DAPG): the file merged over
/// them, the flags over that, all validated.
pub fn load_config_over(
    defaults: &AdroitConfig,
    common: &Common,
    command: &Command,
) -> Result<AdroitConfig, ConfigError> {
    let mut config = config::load(defaults, common.config.as_deref())?;
    config.apply(common, command);
    config.validate().map_err(|source| ConfigError::Setting {
        path: PathBuf::from("<flags>"),
        source,
    })?;
    Ok(config)
}

#[derive(Serialize)]
struct EpisodeLine {
    episode: usize,
    seed: u64,
    episode_return: f64,
    steps: usize,
    goal_steps: usize,
    success: bool,
    terminated: bool,
    error: Option<String>,
}

fn episode_line(s: &EpisodeSummary) -> EpisodeLine {
    EpisodeLine {
        episode: s.episode,
        seed: s.seed,
        episode_return: s.episode_return,
        steps: s.steps,
        goal_steps: s.goal_steps,
        success: s.success,
        terminated: s.terminated,
        error: s.error.clone(),
    }
}

/// The ADROIT tasks' expert for the learning commands: the sampling MPC with the config's
/// `[expert]` settings.
struct AdroitExperts<'a> {
    task: &'a Adroit,
    settings: ExpertSettings,
}

impl Experts<Adroit> for AdroitExperts<'_> {
    type Source = (Adroit, ExpertSettings);
    fn source(&self) -> Result<Self::Source> {
        Ok((self.task.clone(), self.settings))
    }
    fn expert<'s>(
        (task, settings): &'s Self::Source,
    ) -> Result<Box<dyn Policy + Send + 's>, crate::env::PolicyError> {
        Ok(Box::new(SamplingExpert::new(task, *settings)?))
    }
}

/// Runs the ADROIT binary of the registered task `name` ([`crate::task::registry`]).
pub fn main(name: &str) -> Result<()> {
    super::init_logging();
    let cli = Cli::parse();
    run(kind_of(name)?, &cli.common, &cli.command)
}

/// The ADROIT task the registry names `name`.
///
/// Errors: an unknown name (listing the known ones), or a task that is not ADROIT's.
pub fn kind_of(name: &str) -> Result<AdroitKind> {
    match crate::task::registry::find(name)?.family {
        crate::task::registry::Family::Adroit(kind) => Ok(kind),
        _ => anyhow::bail!("{name} is not an ADROIT task (relocate, door, hammer, pen)"),
    }
}

/// [`main`] on parsed arguments.
pub fn run(kind: AdroitKind, common: &Common, command: &Command) -> Result<()> {
    run_over(
        kind,
        &layered_defaults(kind, common, command, None)?,
        common,
        command,
    )
}

/// [`run`] from other `defaults` (see [`load_config_over`]).
pub fn run_over(
    kind: AdroitKind,
    defaults: &AdroitConfig,
    common: &Common,
    command: &Command,
) -> Result<()> {
    let threads = common.thread_pool()?;
    let config = load_config_over(defaults, common, command)?;
    let task = match &config.run.model {
        Some(path) => {
            let model = Model::from_xml_path(path)
                .with_context(|| format!("loading --model {}", path.display()))?;
            Adroit::new(kind, model, config.task)?
        }
        None => Adroit::load(kind, config.task)?,
    };
    let expert = config.expert;
    // Checks the settings against the model before any episode runs.
    let probe = SamplingExpert::new(&task, expert)?;
    let cmd = command.name();
    let run = RunDir::create(common.out.as_deref(), kind.name(), cmd)?;
    super::write_run_config(&run, &config, cmd, common.overwrite)?;
    eprintln!(
        "{} {cmd}: run directory {}",
        kind.name(),
        run.path().display()
    );
    let ctx = learning::RunContext {
        task: &task,
        run: &run,
        seed: config.run.seed,
    };
    if let Command::Learn(l) = command {
        let counts = LearnCounts {
            demo_episodes: config.run.episodes,
            eval_episodes: config.run.episodes,
        };
        let experts = AdroitExperts {
            task: &task,
            settings: expert,
        };
        return learning::run_learning(
            &ctx,
            l,
            &experts,
            &config.learn,
            &config.pg,
            &config.run,
            counts,
        );
    }
    // `mpc`: the expert over the episodes.
    let recorder = match command {
        Command::Mpc { video, .. } => {
            Recorder::start(video, crate::task::Task::model(&task), control_dt(&task))?
        }
        _ => None,
    };
    println!("planner: {}", probe.describe());
    let episodes = config.run.episodes;
    let mut vec_env = VecEnv::new(&task, threads.min(episodes))?;
    let bar = progress_bar(episodes as u64, &format!("{} expert", kind.name()));
    let started = Instant::now();
    super::install_interrupt_handler();
    // Ctrl-C starts no new episode; the finished ones are reported and kept.
    let summaries = vec_env.run_episodes_until(
        config.run.seed,
        EpisodeOptions::new(episodes),
        |_| SamplingExpert::new(&task, expert).map_err(Into::into),
        &|done| bar.set_position(done as u64),
        &super::interrupted,
    )?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let episodes = summaries.len().max(1);
    let lines: Vec<EpisodeLine> = summaries.iter().map(episode_line).collect();
    run.write_jsonl("episodes.jsonl", &lines)?;
    let eval = Evaluation::of(&summaries);
    let seconds_per_episode = seconds / episodes as f64;
    run.write_json(
        "summary.json",
        &serde_json::json!({
            "task": kind.name(),
            "policy": probe.describe(),
            "evaluation": eval,
            "seconds_per_episode": seconds_per_episode,
            "threads": threads,
        }),
    )?;
    for s in summaries.iter().filter(|s| s.error.is_some()) {
        eprintln!(
            "episode {} stopped early: {}",
            s.episode,
            s.error.as_deref().unwrap_or("")
        );
    }
    println!("run: {}", run.path().display());
    println!("episodes: {}", eval.episodes);
    println!("failed_episodes: {}", eval.failed_episodes);
    println!("mean_return: {:.3}", eval.mean_return);
    println!("mean_goal_steps: {:.1}", eval.mean_goal_steps);
    println!("seconds_per_episode: {seconds_per_episode:.2}");
    if summaries.len() < config.run.episodes {
        println!("success_rate: {:.3}", eval.success_rate);
        return Err(crate::cli::stopped(format!(
            "interrupted after {} of {} episodes: their figures above are saved in {}",
            summaries.len(),
            config.run.episodes,
            run.path().display()
        )));
    }
    if let Some(recorder) = recorder {
        eprintln!("recording episode 0 again for the video");
        let mut expert = SamplingExpert::new(&task, expert)?;
        record_episode(
            recorder,
            &task,
            &mut expert,
            crate::env::episode_seed(config.run.seed, 0),
        )?;
    }
    println!("success_rate: {:.3}", eval.success_rate);
    Ok(())
}

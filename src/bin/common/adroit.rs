//! The subcommands shared by the ADROIT binaries (relocate, door, hammer, pen): `mpc` (the
//! sampling-MPC expert over N reset seeds: success rate, return, seconds per episode),
//! `demos` (N expert demonstrations to .npz with initial states) and `eval` (a neural
//! checkpoint over N episodes). Every command writes a run directory.
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use apprentice::env::{Env, EnvPolicy, EpisodeSummary, TaskEnv, VecEnv};
use apprentice::io::checkpoint::load_policy;
use apprentice::io::dataset::{Dataset, EpisodeRecord};
use apprentice::io::run_dir::RunDir;
use apprentice::learn::adroit_expert::{ExpertSettings, SamplingExpert};
use apprentice::nn::{GaussianPolicy, PolicyWorkspace};
use apprentice::sim::Model;
use apprentice::task::adroit::{Adroit, AdroitKind, AdroitSettings, HorizonMode, RewardKind};
use apprentice::task::env_task::EnvTask;
use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

/// Flags every ADROIT binary has.
#[derive(Args, Debug, Clone)]
pub struct Common {
    /// Swap in another MJCF file of the same task (same joints, sites, bodies and actuators);
    /// default: the fetched gymnasium-robotics model.
    #[arg(long, value_name = "FILE.xml")]
    pub model: Option<PathBuf>,
    /// A TOML config with `[task]` (horizon, reward) and `[expert]` tables (see the
    /// `config.toml` a run writes for every field and its default).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Run directory (default: runs/<task>/<unix-time>-<command>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Seed of the reset distribution: episode i is reset with a seed derived from (seed, i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: all cores); each worker runs whole episodes.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Episodes to run.
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Horizon and termination: `paper` (pen 100 steps, ends when dropped; others 200) or
    /// `gymnasium` (200 everywhere, never terminated). Overrides the config.
    #[arg(long, value_enum)]
    pub horizon: Option<HorizonArg>,
    /// Dense (shaped) or sparse (+10 / −0.1) reward. Overrides the config.
    #[arg(long, value_enum)]
    pub reward: Option<RewardArg>,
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

#[derive(Subcommand, Debug, Clone)]
pub enum Command {
    /// Runs the expert (predictive-sampling MPC on the task's planning cost, replanning at
    /// every control step) for --episodes episodes from the reset distribution. Writes
    /// config.toml, episodes.jsonl, summary.json; prints success_rate and seconds_per_episode.
    Mpc {
        #[command(flatten)]
        common: Common,
    },
    /// Records expert demonstrations to an .npz dataset (observations, actions in [−1, 1],
    /// rewards, terminated/truncated, episode boundaries, each episode's initial task state:
    /// the physics state then the reset parameters; numpy opens it with np.load).
    Demos {
        #[command(flatten)]
        common: Common,
        /// Dataset file to append to (default: demos.npz in the run directory). An existing
        /// file is extended; it is replaced only once the new file is complete.
        #[arg(long, value_name = "FILE.npz")]
        dataset: Option<PathBuf>,
    },
    /// Evaluates a neural checkpoint (policy.safetensors from a trainer) with its mean action
    /// over --episodes episodes: success rate and mean return.
    Eval {
        #[command(flatten)]
        common: Common,
        /// The checkpoint.
        #[arg(long, value_name = "FILE.safetensors")]
        checkpoint: PathBuf,
    },
}

#[derive(Parser, Debug)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// The config file: every field optional, unknown fields refused.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Horizon mode and reward.
    pub task: AdroitSettings,
    /// The expert's planner and cost weights (default: the task's, `ExpertSettings::for_task`).
    pub expert: Option<ExpertSettings>,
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

#[derive(Serialize)]
struct Summary {
    task: &'static str,
    policy: String,
    episodes: usize,
    success_rate: f64,
    mean_return: f64,
    mean_goal_steps: f64,
    seconds_per_episode: f64,
    threads: usize,
    failed_episodes: usize,
}

pub fn main(kind: AdroitKind) -> Result<()> {
    apprentice::cli::init_logging();
    let cli = Cli::parse();
    let (common, command) = match &cli.command {
        Command::Mpc { common } => (common, "mpc"),
        Command::Demos { common, .. } => (common, "demos"),
        Command::Eval { common, .. } => (common, "eval"),
    };
    if let Some(threads) = common.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()
            .context("setting up the thread pool")?;
    }
    if common.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let mut config: Config = match &common.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?
        }
        None => Config::default(),
    };
    if let Some(h) = common.horizon {
        config.task.horizon = match h {
            HorizonArg::Paper => HorizonMode::Paper,
            HorizonArg::Gymnasium => HorizonMode::Gymnasium,
        };
    }
    if let Some(r) = common.reward {
        config.task.reward = match r {
            RewardArg::Dense => RewardKind::Dense,
            RewardArg::Sparse => RewardKind::Sparse,
        };
    }
    let task = match &common.model {
        Some(path) => {
            let model = Model::from_xml_path(path)
                .with_context(|| format!("loading --model {}", path.display()))?;
            Adroit::new(kind, model, config.task)?
        }
        None => Adroit::load(kind, config.task)?,
    };
    let expert = *config
        .expert
        .get_or_insert_with(|| ExpertSettings::for_task(kind));
    let run = RunDir::create(common.out.as_deref(), kind.name(), command)?;
    run.write_toml("config.toml", &config)?;
    let threads = rayon::current_num_threads();
    let mut vec_env = VecEnv::new(&task, threads.min(common.episodes))?;
    let bar = ProgressBar::new(common.episodes as u64).with_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} episodes, eta {eta}")
            .expect("template"),
    );
    let started = Instant::now();
    let (summaries, policy_name) = match &cli.command {
        Command::Mpc { .. } | Command::Demos { .. } => {
            let probe = SamplingExpert::new(&task, expert)?;
            println!("planner: {}", probe.describe());
            bar.set_message(format!("{} expert", kind.name()));
            let record = matches!(cli.command, Command::Demos { .. });
            let summaries = vec_env.run_episodes(
                common.seed,
                common.episodes,
                record,
                |_| SamplingExpert::new(&task, expert).expect("checked above"),
                &|done| bar.set_position(done as u64),
            );
            (summaries, probe.describe())
        }
        Command::Eval { checkpoint, .. } => {
            let (policy, _) = load_policy(checkpoint)?;
            if policy.obs_dim() != task.obs_dim() || policy.act_dim() != task.action_dim() {
                bail!(
                    "{}: the checkpoint maps {} observations to {} actions; {} has {} and {}",
                    checkpoint.display(),
                    policy.obs_dim(),
                    policy.act_dim(),
                    kind.name(),
                    task.obs_dim(),
                    task.action_dim()
                );
            }
            bar.set_message(format!("{} eval", kind.name()));
            let summaries = vec_env.run_episodes(
                common.seed,
                common.episodes,
                false,
                |_| NeuralEnvPolicy {
                    policy: policy.clone(),
                    ws: PolicyWorkspace::default(),
                },
                &|done| bar.set_position(done as u64),
            );
            (summaries, format!("checkpoint {}", checkpoint.display()))
        }
    };
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let lines: Vec<EpisodeLine> = summaries.iter().map(episode_line).collect();
    run.write_jsonl("episodes.jsonl", &lines)?;
    if let Command::Demos { dataset, .. } = &cli.command {
        let path = dataset.clone().unwrap_or_else(|| run.file("demos.npz"));
        write_demos(&task, &summaries, &config, &path)?;
        println!("dataset: {}", path.display());
    }
    let n = summaries.len() as f64;
    let summary = Summary {
        task: kind.name(),
        policy: policy_name,
        episodes: summaries.len(),
        success_rate: summaries.iter().filter(|s| s.success).count() as f64 / n,
        mean_return: summaries.iter().map(|s| s.episode_return).sum::<f64>() / n,
        mean_goal_steps: summaries.iter().map(|s| s.goal_steps as f64).sum::<f64>() / n,
        seconds_per_episode: seconds / n,
        threads,
        failed_episodes: summaries.iter().filter(|s| s.error.is_some()).count(),
    };
    run.write_json("summary.json", &summary)?;
    for s in summaries.iter().filter(|s| s.error.is_some()) {
        eprintln!(
            "episode {} stopped early: {}",
            s.episode,
            s.error.as_deref().unwrap_or("")
        );
    }
    println!("run: {}", run.path().display());
    println!("episodes: {}", summary.episodes);
    println!("mean_return: {:.3}", summary.mean_return);
    println!("mean_goal_steps: {:.1}", summary.mean_goal_steps);
    println!("seconds_per_episode: {:.2}", summary.seconds_per_episode);
    println!("success_rate: {:.3}", summary.success_rate);
    Ok(())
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

/// Writes (or extends) the demonstrations dataset.
fn write_demos(
    task: &Adroit,
    summaries: &[EpisodeSummary],
    config: &Config,
    path: &std::path::Path,
) -> Result<()> {
    let state_dim = summaries
        .first()
        .map_or(0, |s| s.initial_state.to_flat().len());
    let metadata = serde_json::json!({
        "task": task.kind().name(),
        "expert": "predictive-sampling MPC",
        "config": config.expert,
        "task_settings": config.task,
        "initial_state_layout": "State::to_flat (time, qpos, qvel, act, ctrl, qacc_warmstart, \
            mocap, userdata, applied forces, extra) followed by the reset parameters",
        "model": task.model().source(),
    });
    let mut dataset = Dataset::new(task.obs_dim(), task.action_dim(), state_dim, metadata);
    for s in summaries {
        let Some(record) = &s.record else { continue };
        if record.rewards.is_empty() {
            continue;
        }
        dataset.push(EpisodeRecord {
            observations: record.observations.clone(),
            actions: record.actions.clone(),
            rewards: record.rewards.clone(),
            terminated: s.terminated,
            initial_state: s.initial_state.to_flat(),
            condition: s.episode,
            success: s.success,
        })?;
    }
    if path.exists() {
        let merged = dataset.append_to_file(path)?;
        println!("dataset_episodes: {}", merged.episodes().len());
    } else {
        dataset.save(path)?;
        println!("dataset_episodes: {}", dataset.episodes().len());
    }
    Ok(())
}

/// A neural Gaussian policy acting with its mean on the observation.
struct NeuralEnvPolicy {
    policy: GaussianPolicy<f32>,
    ws: PolicyWorkspace<f32>,
}

impl EnvPolicy<Adroit> for NeuralEnvPolicy {
    fn act(&mut self, env: &TaskEnv<Adroit>, action: &mut [f64]) -> Result<(), String> {
        self.policy
            .act(env.observation(), action, &mut self.ws)
            .map_err(|e| e.to_string())
    }
}

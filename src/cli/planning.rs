//! The planning tasks' binaries (pendulum, cartpole, peg2d, peg3d): `plan` (offline iLQG),
//! `mpc` (receding horizon against the simulator, with pushes and sensor noise) and the
//! learning commands ([`super::learning`]) with the iLQG experts (`--expert tvlg|mpc`). The
//! same flags everywhere; every setting, flags included, lands in the run's `config.toml`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use serde::{Deserialize, Serialize};

use super::Common;
use super::config::{self, ConfigError};
use super::gps::{GpsArgs, MdgpsArgs};
use super::learning::{self, Experts, LearnCommand, LearnConfig, LearnCounts, progress_bar};
use super::pg::{PgArgs, PgConfig};
use super::run::RunSettings;
use super::video::{Recorder, VideoArgs};
use crate::control::ilqg::{IlqgSettings, IterationStats};
use crate::control::mpc::{Disturbances, MpcSettings, planner_for};
use crate::control::planner::PlannerKind;
use crate::env::TaskEnv;
use crate::io::plot::{Series, line_plot};
use crate::io::run_dir::RunDir;
use crate::learn::experts::{ExpertKind, PlannedExperts};
use crate::learn::gps::GpsSettings;
use crate::learn::gps::compare::CompareSettings;
use crate::learn::gps::mdgps::{MdgpsCompareSettings, MdgpsSettings};
use crate::learn::mpc::{MpcPolicy, run_disturbed};
use crate::learn::pg::Algorithm;
use crate::settings::{SettingError, Validate};
use crate::sim::{Model, State};
use crate::task::registry::FromAny;
use crate::task::{
    Observation, PlanningTask, PlanningTaskSettings, ResetNoise, plan_with_progress,
};

/// Flags of the planning subcommands that select the task's condition and size the plan.
#[derive(Args, Debug, Clone, Default)]
pub struct PlanArgs {
    /// Task condition of `plan` and `mpc` (peg: which of the 4 hole offsets, 0-3); overrides
    /// `[run] condition` (default 0).
    #[arg(long)]
    pub condition: Option<usize>,
    /// Control steps in a plan and an episode; overrides `[run] horizon` (default: the
    /// task's).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Maximum iLQG iterations; overrides `[ilqg] max_iterations`.
    #[arg(long)]
    pub iterations: Option<usize>,
    /// The learners see joint angles and velocities only (the pegs: the hole's position is
    /// left out of the observation, so a policy must find it by touch); overrides `[task]
    /// observation = "blind"` (default full). Planners always see the full state.
    #[arg(long)]
    pub blind: bool,
    /// MPC's planner (`mpc` and the MPC expert): iLQG, warm-started from the offline plan, or
    /// predictive sampling (derivative-free, from scratch); overrides `[mpc] planner`
    /// (default ilqg).
    #[arg(long, value_enum)]
    pub planner: Option<PlannerKind>,
}

/// The subcommands.
#[derive(Subcommand, Debug, Clone)]
pub enum Command {
    /// Offline iLQG from the task's start state. Writes config.toml, stats.jsonl (one line per
    /// iteration), trajectory.json, controller.json (time-varying linear-Gaussian), summary.json,
    /// cost.svg / cost.png; prints the task's measures, then `success:` and `final_cost:`.
    /// Ctrl-C stops after the current iteration and saves the best plan so far.
    Plan {
        /// Planning flags.
        #[command(flatten)]
        plan: PlanArgs,
        /// A video of the plan (its states, from the start state).
        #[command(flatten)]
        video: VideoArgs,
    },
    /// MPC against the simulator from the task's start state: iLQG warm-started by an offline
    /// plan (`--planner ilqg`, the default) or predictive sampling from scratch (`--planner
    /// sampling`); optional pushes and sensor noise. Writes config.toml, trajectory.json,
    /// summary.json (cost, success, real-time factor); prints `success:` and `final_cost:`
    /// last.
    Mpc {
        /// Planning flags.
        #[command(flatten)]
        plan: PlanArgs,
        /// Control steps to simulate (default: 1.5 × the plan's horizon, time to settle).
        #[arg(long)]
        steps: Option<usize>,
        /// Magnitude of random generalized-force pushes (N or N·m on a random dof, 5 control
        /// steps every 100; default 0).
        #[arg(long, allow_negative_numbers = true)]
        push: Option<f64>,
        /// Standard deviation of the sensor noise added to the planner's qpos and qvel
        /// (default 0).
        #[arg(long, allow_negative_numbers = true)]
        noise: Option<f64>,
        /// A video of the MPC episode.
        #[command(flatten)]
        video: VideoArgs,
    },
    /// Guided policy search with unknown dynamics, trajectory-centric (Levine & Abbeel 2014):
    /// samples of a linear-Gaussian controller with smoothed noise, dynamics fitted under a
    /// GMM prior, KL-constrained LQG steps; the controller is the result. On --condition.
    /// Writes metrics.jsonl, controller.json, dynamics.json, distance.svg / .png,
    /// summary.json; prints the final rollout's measures, samples:, final_distance:, then
    /// success:. `--compare` adds the NIPS 2014 comparison (compare.json, compare.svg / .png;
    /// samples_<method>: and gps_vs_model_free: last). Ctrl-C keeps the iterations done.
    Gps {
        /// Planning flags (--iterations: iLQG's, for the comparison).
        #[command(flatten)]
        plan: PlanArgs,
        /// GPS flags.
        #[command(flatten)]
        gps: GpsArgs,
    },
    /// Guided policy search's policy half, mirror descent (MDGPS; Montgomery & Levine 2016):
    /// one local linear-Gaussian controller per condition (every hole position of the task),
    /// each improved by the KL-constrained LQG step toward the network's linearization, and
    /// one neural network trained on all their samples with precision-weighted targets; the
    /// network alone is tested on the training positions and on held-out positions between
    /// them (`[mdgps] heldout`). Writes metrics.jsonl, policy.safetensors (for `eval` and
    /// `--video`), controllers.json, success.svg / .png, summary.json; prints samples:,
    /// heldout_success_rate:, then success_rate: (the training positions). Ctrl-C keeps the
    /// iterations done. With --compare, then BC, DAgger (the iLQG plans' controllers as the
    /// expert) and NPG on the same network: prints <method>_heldout_success_rate: at MDGPS's
    /// samples and mdgps_vs_dagger_samples: last.
    Mdgps {
        /// Planning flags (--horizon).
        #[command(flatten)]
        plan: PlanArgs,
        /// MDGPS flags.
        #[command(flatten)]
        mdgps: MdgpsArgs,
    },
    /// The learning commands every binary has (`demos`, `bc`, `dagger`, `eval`, `reinforce`,
    /// `npg`, `dapg`, `ppo`), with the iLQG experts (`--expert tvlg|mpc`).
    #[command(flatten)]
    Learn(LearnCommand<PlanLearnArgs>),
}

/// The planning binaries' task flags on the learning commands.
#[derive(Args, Debug, Clone, Default)]
pub struct PlanLearnArgs {
    /// Planning flags (the experts' plans and MPC; the episodes' horizon).
    #[command(flatten)]
    pub plan: PlanArgs,
    /// Episodes `demos` records (conditions cycle); overrides `[run] episodes` (default 8).
    #[arg(long)]
    pub episodes: Option<usize>,
}

impl Command {
    /// The video flags of the commands that have them.
    pub fn video(&self) -> Option<&VideoArgs> {
        match self {
            Command::Plan { video, .. } | Command::Mpc { video, .. } => Some(video),
            Command::Learn(l) => l.video(),
            Command::Gps { .. } | Command::Mdgps { .. } => None,
        }
    }

    fn name(&self) -> &'static str {
        match self {
            Command::Plan { .. } => "plan",
            Command::Mpc { .. } => "mpc",
            Command::Gps { .. } => "gps",
            Command::Mdgps { .. } => "mdgps",
            Command::Learn(l) => l.name(),
        }
    }
    fn plan_args(&self) -> &PlanArgs {
        match self {
            Command::Plan { plan, .. }
            | Command::Mpc { plan, .. }
            | Command::Gps { plan, .. }
            | Command::Mdgps { plan, .. } => plan,
            Command::Learn(l) => &l.task_args().plan,
        }
    }
    /// The policy-gradient learner and its flags, for those commands.
    pub fn pg(&self) -> Option<(Algorithm, &PgArgs)> {
        match self {
            Command::Learn(l) => l.pg(),
            _ => None,
        }
    }
}

/// The command line of a planning binary.
#[derive(Parser, Debug)]
pub struct Cli {
    /// Flags every binary has.
    #[command(flatten)]
    pub common: Common,
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The config of a planning binary: every field optional in a file, unknown fields refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanningConfig {
    /// What the flags set.
    pub run: RunSettings,
    /// What the learners observe.
    pub task: PlanningTaskSettings,
    /// The start-state noise of the learning commands' episodes.
    pub reset: ResetNoise,
    /// iLQG settings of offline planning (the plans of `plan`, `mpc` and the experts).
    pub ilqg: IlqgSettings,
    /// MPC settings (`mpc` and the MPC expert).
    pub mpc: MpcSettings,
    /// Σ = covariance_scale · Quu⁻¹ in the saved controller. Default 1.
    pub covariance_scale: f64,
    /// Learning: DAgger, behaviour cloning, evaluation.
    pub learn: LearnConfig,
    /// Policy gradients (`reinforce`, `npg`, `dapg`, `ppo`).
    pub pg: PgConfig,
    /// Guided policy search (`gps`).
    pub gps: GpsSettings,
    /// The comparison of `gps --compare`.
    pub gps_compare: CompareSettings,
    /// Guided policy search's policy half (`mdgps`; its sampling, fit and cost are `[gps]`'s).
    pub mdgps: MdgpsSettings,
    /// The comparison of `mdgps --compare`.
    pub mdgps_compare: MdgpsCompareSettings,
}

impl Default for PlanningConfig {
    fn default() -> Self {
        PlanningConfig {
            run: RunSettings::default(),
            task: PlanningTaskSettings::default(),
            reset: ResetNoise::default(),
            ilqg: IlqgSettings::default(),
            mpc: MpcSettings::default(),
            covariance_scale: 1.0,
            learn: LearnConfig::default(),
            pg: PgConfig::default(),
            gps: GpsSettings::default(),
            gps_compare: CompareSettings::default(),
            mdgps: MdgpsSettings::default(),
            mdgps_compare: MdgpsCompareSettings::default(),
        }
    }
}

impl PlanningConfig {
    /// The defaults of `task`: its iLQG settings for planning and for MPC's iterations (no
    /// MPC warm-up: MPC starts from an offline plan).
    pub fn defaults_for<T: PlanningTask>(task: &T) -> PlanningConfig {
        PlanningConfig {
            ilqg: task.ilqg_settings(),
            mpc: MpcSettings {
                ilqg: task.ilqg_settings(),
                sampling: task.sampling_settings(),
                warmup_iterations: 0,
                ..MpcSettings::default()
            },
            reset: task.reset_noise(),
            gps: GpsSettings::for_task(task.name()),
            mdgps: MdgpsSettings::for_task(task.name()),
            ..PlanningConfig::default()
        }
    }

    /// Applies the command's flags over the config.
    pub fn apply(&mut self, common: &Common, command: &Command) {
        let run = &mut self.run;
        run.apply_common(common);
        let p = command.plan_args();
        if let Some(c) = p.condition {
            run.condition = c;
        }
        if let Some(h) = p.horizon {
            run.horizon = h;
        }
        if let Some(n) = p.iterations {
            self.ilqg.max_iterations = n;
        }
        if let Some(k) = p.planner {
            self.mpc.planner = k;
        }
        if p.blind {
            self.task.observation = Observation::Blind;
        }
        match command {
            Command::Mpc {
                steps, push, noise, ..
            } => {
                if let Some(s) = steps {
                    run.steps = *s;
                }
                if let Some(p) = push {
                    run.push = *p;
                }
                if let Some(n) = noise {
                    run.noise = *n;
                }
            }
            Command::Gps { gps, .. } => {
                run.compare |= gps.compare;
                gps.apply(&mut self.gps, &mut self.gps_compare);
            }
            Command::Mdgps { mdgps, .. } => {
                run.compare |= mdgps.compare;
                mdgps.apply(&mut self.gps, &mut self.mdgps, &mut self.mdgps_compare);
            }
            Command::Learn(l) => {
                let flags = l.learn_args();
                if let Some(e) = flags.expert {
                    run.expert = e;
                }
                if let Some(n) = flags.init_noise {
                    self.reset.qpos_std = n;
                }
                if let (LearnCommand::Demos { .. }, Some(e)) = (l, l.task_args().episodes) {
                    run.episodes = e;
                }
                l.apply(&mut self.learn, &mut self.pg, run);
            }
            Command::Plan { .. } => {}
        }
    }
}

impl Validate for PlanningConfig {
    fn validate(&self) -> Result<(), SettingError> {
        self.run.validate().map_err(|e| e.within("run"))?;
        crate::settings::Validate::validate(&self.reset).map_err(|e| e.within("reset"))?;
        self.ilqg.validate().map_err(|e| e.within("ilqg"))?;
        self.mpc.validate().map_err(|e| e.within("mpc"))?;
        crate::settings::non_negative("covariance_scale", self.covariance_scale)?;
        self.learn.validate().map_err(|e| e.within("learn"))?;
        self.pg.validate().map_err(|e| e.within("pg"))?;
        self.gps.validate().map_err(|e| match e {
            crate::learn::LearnError::Setting(s) => s,
            other => SettingError::new("gps", "", other.to_string()),
        })?;
        self.gps_compare
            .validate()
            .map_err(|e| e.within("gps_compare"))?;
        self.mdgps.validate().map_err(|e| e.within("mdgps"))?;
        self.mdgps_compare
            .validate()
            .map_err(|e| e.within("mdgps_compare"))
    }
}

#[derive(Serialize)]
struct TrajectoryFile<'a> {
    qpos: Vec<&'a [f64]>,
    qvel: Vec<&'a [f64]>,
    ctrl: Vec<&'a [f64]>,
}

fn trajectory_file<'a>(states: &'a [State], ctrls: &'a [f64], nu: usize) -> TrajectoryFile<'a> {
    TrajectoryFile {
        qpos: states.iter().map(|s| s.qpos.as_slice()).collect(),
        qvel: states.iter().map(|s| s.qvel.as_slice()).collect(),
        ctrl: if nu == 0 {
            Vec::new()
        } else {
            ctrls.chunks(nu).collect()
        },
    }
}

/// Loads the config of a planning run: the generic defaults, the task's settings file and the
/// command's own layer ([`config::task_layers`]; a resumed run's saved config), the user's
/// file merged over them, the flags over that, all validated. Errors: [`ConfigError`] naming the file or the setting.
pub fn load_config<T: PlanningTask>(
    task: &T,
    common: &Common,
    command: &Command,
) -> Result<PlanningConfig, ConfigError> {
    let mut defaults = PlanningConfig::defaults_for(task);
    if let Some((algorithm, _)) = command.pg() {
        defaults.pg = PgConfig::defaults_for(algorithm);
    }
    if let Ok(info) = crate::task::registry::find(task.name()) {
        let saved = super::saved_config(common, command.name());
        defaults = config::task_layers(&defaults, info, Some(command.name()), saved.as_deref())?;
    }
    let mut config = config::load(&defaults, common.config.as_deref())?;
    config.apply(common, command);
    config.validate().map_err(|source| ConfigError::Setting {
        path: PathBuf::from("<flags>"),
        source,
    })?;
    Ok(config)
}

/// Runs the planning binary of the registered task `name` ([`crate::task::registry`]: its
/// model file, its settings file; the task built as `T`).
pub fn main<T: PlanningTask + FromAny>(name: &str) -> Result<()> {
    super::init_logging();
    let cli = Cli::parse();
    run::<T>(name, &cli.common, &cli.command)
}

/// [`main`] on parsed arguments.
pub fn run<T: PlanningTask + FromAny>(
    name: &str,
    common: &Common,
    command: &Command,
) -> Result<()> {
    let threads = common.thread_pool()?;
    let info = crate::task::registry::find(name)?;
    let model_path = match &common.model {
        Some(path) => path.clone(),
        None => info.model_path()?,
    };
    let model =
        Model::from_xml_path(&model_path).with_context(|| format!("loading the {name} model"))?;
    let mut task: T = crate::task::registry::build_as(name, model, Default::default())?;
    let config = load_config(&task, common, command)?;
    if config.run.horizon > 0 {
        task.set_horizon(config.run.horizon);
    }
    task.set_reset_noise(config.reset)?;
    task.set_observation(config.task.observation)?;
    let cmd = command.name();
    let run = RunDir::create(common.out.as_deref(), name, cmd)?;
    super::write_run_config(&run, &config, cmd, common.overwrite)?;
    eprintln!(
        "{name} {cmd}: model {}, run directory {}",
        model_path.display(),
        run.path().display()
    );
    let ctx = learning::RunContext {
        task: &task,
        run: &run,
        seed: config.run.seed,
    };
    match command {
        Command::Plan { .. } | Command::Mpc { .. } => {}
        Command::Gps { .. } => {
            task.set_condition(config.run.condition)?;
            return super::gps::run_gps(
                &task,
                &run,
                config.run.seed,
                &config.gps,
                config.run.compare.then_some(&config.gps_compare),
                config.ilqg,
                threads,
            );
        }
        Command::Mdgps { .. } => {
            return super::gps::run_mdgps(&task, &run, &config);
        }
        Command::Learn(l) => {
            let experts = PlanningExperts {
                task: &task,
                config: &config,
            };
            let counts = LearnCounts {
                demo_episodes: config.run.episodes,
                eval_episodes: config.learn.eval_episodes,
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
    }
    task.set_condition(config.run.condition)?;
    let is_plan = matches!(command, Command::Plan { .. });
    let control_dt = task.model().timestep() * task.frame_skip() as f64;
    // The recorder is made before planning, so that a bad camera or a missing EGL fails
    // before the work.
    let mut recorder = match command.video() {
        Some(args) => Recorder::start(args, task.model(), control_dt)?,
        None => None,
    };
    // `plan` keeps the best plan so far and `mpc` the steps taken at Ctrl-C.
    super::install_interrupt_handler();
    // Offline plan: the `plan` result, and iLQG-MPC's warm start.
    let (plan, all_stats) = if is_plan || config.mpc.planner == PlannerKind::Ilqg {
        let (plan, stats) = offline_plan(&mut task, &config, &run)?;
        (Some(plan), stats)
    } else {
        (None, Vec::new())
    };
    let (success, final_cost, summary) = match (command, plan) {
        (Command::Plan { .. }, Some(plan)) => plan_command(name, &task, &run, plan, &mut recorder)?,
        (_, plan) => mpc_command(name, &task, &config, &run, plan, &mut recorder)?,
    };
    run.write_json("summary.json", &summary)?;
    if let Some(rec) = recorder {
        rec.finish()?;
    }
    if !all_stats.is_empty() {
        let points: Vec<(f64, f64)> = all_stats
            .iter()
            .enumerate()
            .map(|(i, (_, s))| ((i + 1) as f64, s.cost))
            .collect();
        line_plot(
            &run.file("cost"),
            &format!("{name}: iLQG cost per iteration"),
            "iteration",
            "cost",
            &[Series {
                label: "cost",
                points: &points,
            }],
        )?;
    }
    println!("run_dir: {}", run.path().display());
    println!("success: {}", u8::from(success));
    println!("final_cost: {final_cost:.6}");
    if super::interrupted() {
        if is_plan {
            return Err(crate::cli::stopped(format!(
                "interrupted: the best plan so far ({} iterations) is saved in {}",
                all_stats.len(),
                run.path().display()
            )));
        }
        return Err(crate::cli::stopped(format!(
            "interrupted: the MPC steps taken so far are saved in {} (success not judged)",
            run.path().display()
        )));
    }
    Ok(())
}

/// The offline iLQG plan of `task` (all its stages) with a progress bar, its iteration stats
/// written to `stats.jsonl`; Ctrl-C stops it and keeps the best plan so far.
///
/// Errors: the planner's, writing the file.
fn offline_plan<T: PlanningTask>(
    task: &mut T,
    config: &PlanningConfig,
    run: &RunDir,
) -> Result<(crate::task::Plan, Vec<(usize, IterationStats)>)> {
    let mut all_stats: Vec<(usize, IterationStats)> = Vec::new();
    let bar = progress_bar(
        (config.ilqg.max_iterations * task.stages().max(1)) as u64,
        "iLQG",
    );
    let plan = plan_with_progress(task, config.ilqg, config.covariance_scale, |stage, s| {
        bar.inc(1);
        bar.set_message(format!("iLQG stage {stage}: cost {:.4}", s.cost));
        all_stats.push((stage, *s));
        // `plan` stops at Ctrl-C and keeps the best plan so far.
        if super::interrupted() {
            std::ops::ControlFlow::Break(())
        } else {
            std::ops::ControlFlow::Continue(())
        }
    })?;
    bar.finish_and_clear();
    #[derive(Serialize)]
    struct StatsLine<'a> {
        stage: usize,
        #[serde(flatten)]
        stats: &'a IterationStats,
    }
    let lines: Vec<StatsLine<'_>> = all_stats
        .iter()
        .map(|(stage, stats)| StatsLine {
            stage: *stage,
            stats,
        })
        .collect();
    run.write_jsonl("stats.jsonl", &lines)?;
    Ok((plan, all_stats))
}

/// `plan`: writes the plan's trajectory, its controller and its video frames; returns
/// (success, final cost, the summary).
///
/// Errors: writing the files, the recorder's.
fn plan_command<T: PlanningTask>(
    name: &str,
    task: &T,
    run: &RunDir,
    plan: crate::task::Plan,
    recorder: &mut Option<Recorder>,
) -> Result<(bool, f64, serde_json::Value)> {
    let nu = task.model().nu();
    run.write_json(
        "trajectory.json",
        &trajectory_file(&plan.states, &plan.ctrls, nu),
    )?;
    plan.controller.save(run.file("controller.json"))?;
    if let Some(rec) = recorder.as_mut() {
        let stride = rec.stride();
        for state in plan.states.iter().step_by(stride) {
            rec.push_state(task.model(), state)?;
        }
    }
    let summary = serde_json::json!({
        "task": name,
        "command": "plan",
        "status": format!("{:?}", plan.outcome.status),
        "iterations": plan.stats.len(),
        "final_cost": plan.outcome.cost,
        "success": plan.success,
        "measures": plan.measures.iter().map(|(k, v)| (k.to_string(), *v)).collect::<std::collections::BTreeMap<_, _>>(),
    });
    for (k, v) in &plan.measures {
        println!("{k}: {v:.6}");
    }
    println!("iterations: {}", plan.stats.len());
    Ok((plan.success, plan.outcome.cost, summary))
}

/// `mpc`: MPC over the configured planner (warm-started by `plan` for iLQG) against the
/// simulator from the condition's start state, disturbed by the configured pushes and sensor
/// noise, on the one episode function; writes the executed trajectory; returns (success, final
/// cost, the summary).
///
/// Errors: the planner's, the episode's, writing the files.
fn mpc_command<T: PlanningTask>(
    name: &str,
    task: &T,
    config: &PlanningConfig,
    run: &RunDir,
    plan: Option<crate::task::Plan>,
    recorder: &mut Option<Recorder>,
) -> Result<(bool, f64, serde_json::Value)> {
    let nu = task.model().nu();
    let steps = if config.run.steps > 0 {
        config.run.steps
    } else {
        task.horizon() * 3 / 2
    };
    let planner = planner_for(task.problem()?, &config.mpc)?;
    println!("planner: {}", planner.name());
    let mut policy = MpcPolicy::new(
        planner,
        plan.map(|p| p.ctrls),
        config.mpc.warmup(),
        config.mpc.per_step(),
    );
    let mut env_task = task.clone();
    env_task.set_horizon(steps);
    env_task.set_reset_noise(ResetNoise {
        qpos_std: 0.0,
        qvel_std: 0.0,
    })?;
    let mut env = TaskEnv::new(env_task)?;
    let mut disturbances = Disturbances::new(
        config.run.seed,
        steps,
        task.model().nv(),
        config.run.push,
        config.run.noise,
    );
    let bar = progress_bar(steps as u64, "MPC");
    let report = run_disturbed(
        &mut env,
        &mut policy,
        config.run.seed,
        config.run.condition,
        &mut disturbances,
        |step, model, data| {
            bar.set_position(step as u64);
            if let Some(rec) = recorder.as_mut() {
                rec.offer(step, model, data);
            }
            if super::interrupted() {
                std::ops::ControlFlow::Break(())
            } else {
                std::ops::ControlFlow::Continue(())
            }
        },
    )?;
    bar.finish_and_clear();
    let nq = task.model().nq();
    let measures = task.measures(&report.final_state);
    #[derive(Serialize)]
    struct Executed<'a> {
        qpos: Vec<&'a [f64]>,
        ctrl: Vec<&'a [f64]>,
    }
    run.write_json(
        "trajectory.json",
        &Executed {
            qpos: report.qpos.chunks(nq.max(1)).collect(),
            ctrl: report.ctrl.chunks(nu.max(1)).collect(),
        },
    )?;
    for (k, v) in &measures {
        println!("{k}: {v:.6}");
    }
    println!("realtime_factor: {:.3}", report.realtime_factor);
    let cost = -report.episode_return;
    let summary = serde_json::json!({
        "task": name,
        "command": "mpc",
        "planner": config.mpc.planner.name(),
        "steps": steps,
        "final_cost": cost,
        "success": report.success,
        "realtime_factor": report.realtime_factor,
        "steps_taken": report.steps,
        "interrupted": report.stopped,
        "push": config.run.push,
        "noise": config.run.noise,
        "measures": measures.iter().map(|(k, v)| (k.to_string(), *v)).collect::<std::collections::BTreeMap<_, _>>(),
    });
    Ok((report.success, cost, summary))
}

/// The planning tasks' experts for the learning commands: iLQG planned for every condition
/// (`[run] expert`: the plan's linear-Gaussian controller, or MPC warm-started by it).
struct PlanningExperts<'a, T: PlanningTask> {
    task: &'a T,
    config: &'a PlanningConfig,
}

impl<T: PlanningTask> Experts<T> for PlanningExperts<'_, T> {
    type Source = (PlannedExperts<T>, ExpertKind);
    fn source(&self) -> Result<Self::Source> {
        Ok((
            plan_experts(self.task, self.config)?,
            self.config.run.expert,
        ))
    }
    fn expert<'s>(
        (experts, kind): &'s Self::Source,
    ) -> Result<Box<dyn crate::env::Policy + Send + 's>, crate::env::PolicyError> {
        experts.policy(*kind)
    }
}

/// Plans the experts of every condition, with a progress bar.
pub(crate) fn plan_experts<T: PlanningTask>(
    task: &T,
    config: &PlanningConfig,
) -> Result<PlannedExperts<T>> {
    let bar = progress_bar(task.conditions() as u64, "planning experts");
    let experts = PlannedExperts::plan(
        task,
        config.ilqg,
        config.covariance_scale,
        config.mpc,
        |c, success| {
            bar.inc(1);
            eprintln!(
                "expert for condition {c}: plan success {}",
                u8::from(success)
            );
        },
    )?;
    bar.finish_and_clear();
    Ok(experts)
}

/// Which expert kinds exist for a planning task (for `--help` and errors).
pub const EXPERTS: [ExpertKind; 2] = [ExpertKind::Tvlg, ExpertKind::Mpc];

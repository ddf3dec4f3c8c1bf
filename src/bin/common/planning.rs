//! The `plan` and `mpc` subcommands shared by the planning-task binaries (pendulum, cartpole,
//! peg2d, peg3d): the same flags everywhere, a run directory per run, and the last two lines
//! `success: 0|1` and `final_cost: …`.
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use apprentice::control::ilqg::{IlqgSettings, IterationStats};
use apprentice::control::mpc::{Mpc, MpcSettings, run_mpc};
use apprentice::io::plot::{Series, line_plot};
use apprentice::io::run_dir::RunDir;
use apprentice::sim::{Model, State};
use apprentice::task::{PlanningTask, plan_with_progress};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// Flags every binary has.
#[derive(Args, Debug, Clone)]
pub struct Common {
    /// Swap in another MJCF file of the same task (same joints, sites and actuators).
    #[arg(long, value_name = "FILE.xml")]
    pub model: Option<PathBuf>,
    /// A TOML config (see the `config.toml` a run writes for every field and its default).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Run directory (default: runs/<task>/<unix-time>-<command>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Seed of everything random (pushes, sensor noise).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Task condition (peg: which of the 4 hole offsets, 0-3).
    #[arg(long, default_value_t = 0)]
    pub condition: usize,
    /// Control steps in a plan (default: the task's).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Maximum iLQG iterations (overrides the config).
    #[arg(long)]
    pub iterations: Option<usize>,
}

#[derive(Subcommand, Debug, Clone)]
pub enum Command {
    /// Offline iLQG from the task's start state. Writes config.toml, stats.jsonl (one line per
    /// iteration), trajectory.json, controller.json (time-varying linear-Gaussian), cost.svg /
    /// cost.png, summary.json.
    Plan {
        #[command(flatten)]
        common: Common,
    },
    /// Receding-horizon iLQG against the simulator, seeded by an offline plan; optional pushes
    /// and sensor noise. Writes config.toml, trajectory.json, cost.svg / cost.png,
    /// summary.json (cost, success, real-time factor).
    Mpc {
        #[command(flatten)]
        common: Common,
        /// Control steps to simulate (default: 1.5 × the plan's horizon, time to settle).
        #[arg(long)]
        steps: Option<usize>,
        /// Magnitude of random generalized-force pushes (N or N·m on a random dof, 5 control
        /// steps every 100).
        #[arg(long, default_value_t = 0.0)]
        push: f64,
        /// Standard deviation of the sensor noise added to the planner's qpos and qvel.
        #[arg(long, default_value_t = 0.0)]
        noise: f64,
    },
    /// Expert demonstrations to an .npz dataset (observations, expert actions, rewards,
    /// episode boundaries, initial states; numpy opens it with np.load). Experts are planned
    /// for every condition; episodes start from each condition's start state plus noise.
    Demos {
        #[command(flatten)]
        common: Common,
        #[command(flatten)]
        learn: crate::learning::LearnArgs,
        /// Episodes to record (conditions cycle).
        #[arg(long, default_value_t = 8)]
        episodes: usize,
        /// Dataset file to append to (default: demos.npz in the run directory). An existing
        /// file is extended; it is replaced only once the new file is complete.
        #[arg(long, value_name = "FILE.npz")]
        dataset: Option<PathBuf>,
    },
    /// Behaviour cloning on a dataset (from `demos`); writes policy.safetensors (+ .json),
    /// metrics.jsonl, loss.svg / loss.png, summary.json; prints success_rate and mean_return.
    Bc {
        #[command(flatten)]
        common: Common,
        #[command(flatten)]
        learn: crate::learning::LearnArgs,
        /// The dataset.
        #[arg(long, value_name = "FILE.npz")]
        dataset: PathBuf,
    },
    /// DAgger with the chosen expert: β-mixed roll-outs, expert labels at every visited state,
    /// aggregated data, retraining, evaluation after every iteration. `--compare-bc` also runs
    /// behaviour cloning with the same budget of expert labels and prints both success rates.
    /// Writes metrics.jsonl, learning_curve.svg / .png, checkpoints and datasets per method.
    Dagger {
        #[command(flatten)]
        common: Common,
        #[command(flatten)]
        learn: crate::learning::LearnArgs,
        /// Also run behaviour cloning with the same label budget.
        #[arg(long)]
        compare_bc: bool,
    },
    /// Evaluates a checkpoint over episodes from the reset distribution: success rate and mean
    /// return.
    Eval {
        #[command(flatten)]
        common: Common,
        #[command(flatten)]
        learn: crate::learning::LearnArgs,
        /// The checkpoint (policy.safetensors).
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
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// iLQG settings of offline planning (and of MPC's iterations).
    pub ilqg: IlqgSettings,
    /// MPC settings.
    pub mpc: MpcSettings,
    /// Σ = covariance_scale · Quu⁻¹ in the saved controller.
    pub covariance_scale: f64,
    /// Learning: reset distribution, DAgger, behaviour cloning.
    pub learn: crate::learning::LearnConfig,
}

impl Config {
    fn defaults_for<T: PlanningTask>(task: &T) -> Config {
        Config {
            ilqg: task.ilqg_settings(),
            mpc: MpcSettings {
                ilqg: task.ilqg_settings(),
                warmup_iterations: 0,
                ..MpcSettings::default()
            },
            covariance_scale: 1.0,
            learn: crate::learning::LearnConfig::default(),
        }
    }
}

impl Default for Config {
    fn default() -> Self {
        Config {
            ilqg: IlqgSettings::default(),
            mpc: MpcSettings::default(),
            covariance_scale: 1.0,
            learn: crate::learning::LearnConfig::default(),
        }
    }
}

fn load_config<T: PlanningTask>(task: &T, path: Option<&PathBuf>) -> Result<Config> {
    let defaults = Config::defaults_for(task);
    let Some(path) = path else {
        return Ok(defaults);
    };
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading config {}", path.display()))?;
    // Merge the file over the task's defaults: serialize defaults, overlay the file's tables.
    let mut base = toml::Table::try_from(&defaults)?;
    let file: toml::Table =
        toml::from_str(&text).with_context(|| format!("parsing config {}", path.display()))?;
    for (key, value) in file {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(f)) => {
                for (k, v) in f {
                    b.insert(k, v);
                }
            }
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
    base.try_into()
        .with_context(|| format!("invalid config {}", path.display()))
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

fn progress_bar(len: u64, message: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {wide_msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message(message.to_string());
    bar
}

/// Runs a planning binary: `make(model, condition)` builds the task.
pub fn main<T: PlanningTask>(
    name: &str,
    default_model: PathBuf,
    conditions: usize,
    make: impl Fn(Model, usize) -> Result<T>,
) -> Result<()> {
    apprentice::cli::init_logging();
    let cli = Cli::parse();
    let (common, command) = match &cli.command {
        Command::Plan { common } => (common, "plan"),
        Command::Mpc { common, .. } => (common, "mpc"),
        Command::Demos { common, .. } => (common, "demos"),
        Command::Bc { common, .. } => (common, "bc"),
        Command::Dagger { common, .. } => (common, "dagger"),
        Command::Eval { common, .. } => (common, "eval"),
    };
    let threads = common
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .ok();
    let model_path = common.model.clone().unwrap_or(default_model);
    let model =
        Model::from_xml_path(&model_path).with_context(|| format!("loading the {name} model"))?;
    let mut task = make(model, common.condition)?;
    if let Some(h) = common.horizon {
        if h == 0 {
            bail!("--horizon must be at least 1");
        }
        task.set_horizon(h);
    }
    let mut config = load_config(&task, common.config.as_ref())?;
    if let Some(n) = common.iterations {
        config.ilqg.max_iterations = n;
    }
    let run = RunDir::create(common.out.as_deref(), name, command)?;
    run.write_toml("config.toml", &config)?;
    eprintln!(
        "{name} {command}: model {}, run directory {}",
        model_path.display(),
        run.path().display()
    );
    if !matches!(cli.command, Command::Plan { .. } | Command::Mpc { .. }) {
        learning_main(name, &cli.command, common, &config, &run, conditions, |c| {
            let model = Model::from_xml_path(&model_path)
                .with_context(|| format!("loading the {name} model"))?;
            let mut task = make(model, c)?;
            if let Some(h) = common.horizon {
                task.set_horizon(h);
            }
            Ok(task)
        })?;
        println!("run_dir: {}", run.path().display());
        return Ok(());
    }

    // Offline plan (the `plan` result, and MPC's seed).
    let bar = progress_bar(
        (config.ilqg.max_iterations * task.stages().max(1)) as u64,
        "iLQG",
    );
    let mut all_stats: Vec<(usize, IterationStats)> = Vec::new();
    let plan = plan_with_progress(
        &mut task,
        config.ilqg,
        config.covariance_scale,
        |stage, s| {
            bar.inc(1);
            bar.set_message(format!("iLQG stage {stage}: cost {:.4}", s.cost));
            all_stats.push((stage, *s));
        },
    )?;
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
    let nu = task.model().nu();

    let (success, final_cost, summary) = match &cli.command {
        Command::Demos { .. }
        | Command::Bc { .. }
        | Command::Dagger { .. }
        | Command::Eval { .. } => {
            unreachable!("handled above")
        }
        Command::Plan { .. } => {
            run.write_json(
                "trajectory.json",
                &trajectory_file(&plan.states, &plan.ctrls, nu),
            )?;
            plan.controller.save(run.file("controller.json"))?;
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
            (plan.success, plan.outcome.cost, summary)
        }
        Command::Mpc {
            steps, push, noise, ..
        } => {
            let steps = steps.unwrap_or(task.horizon() * 3 / 2);
            let mut problem = task.problem()?;
            problem.initial_ctrls.copy_from_slice(&plan.ctrls);
            let mut mpc = Mpc::new(&mut problem, config.mpc)?;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(common.seed);
            let nv = task.model().nv();
            let pushes: Vec<(usize, usize, f64)> = (1..=steps / 100)
                .map(|k| {
                    let dof = rng.random_range(0..nv.max(1));
                    let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                    (k * 100, dof, sign * push)
                })
                .collect();
            let mut noise_rng = rand_chacha::ChaCha8Rng::seed_from_u64(common.seed ^ 0x5eed);
            let normal = rand_distr::Normal::new(0.0, noise.max(0.0)).context("noise")?;
            let bar = progress_bar(steps as u64, "MPC");
            let report = run_mpc(
                task.model(),
                &mut mpc,
                steps,
                |step, d| {
                    bar.set_position(step as u64);
                    for &(at, dof, f) in &pushes {
                        if (at..at + 5).contains(&step) && nv > 0 {
                            d.qfrc_applied_mut()[dof] = f;
                        }
                    }
                },
                |_, state| {
                    if *noise > 0.0 {
                        use rand_distr::Distribution;
                        for v in state.qpos.iter_mut().chain(state.qvel.iter_mut()) {
                            *v += normal.sample(&mut noise_rng);
                        }
                    }
                },
            )?;
            bar.finish_and_clear();
            let nq = task.model().nq();
            let mut final_state = task.initial_state();
            final_state
                .qpos
                .copy_from_slice(&report.qpos[steps * nq..(steps + 1) * nq]);
            // Velocity is not recorded per step; success uses positions at the end.
            let success = task.success(&final_state);
            let measures = task.measures(&final_state);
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
            let summary = serde_json::json!({
                "task": name,
                "command": "mpc",
                "steps": steps,
                "final_cost": report.cost,
                "success": success,
                "realtime_factor": report.realtime_factor,
                "push": push,
                "noise": noise,
            });
            (success, report.cost, summary)
        }
    };
    run.write_json("summary.json", &summary)?;
    println!("run_dir: {}", run.path().display());
    println!("success: {}", u8::from(success));
    println!("final_cost: {final_cost:.6}");
    Ok(())
}

/// The learning subcommands: build the task set over all conditions, plan the experts if
/// needed, dispatch.
fn learning_main<T: PlanningTask>(
    name: &str,
    command: &Command,
    common: &Common,
    config: &Config,
    run: &RunDir,
    conditions: usize,
    make: impl Fn(usize) -> Result<T>,
) -> Result<()> {
    use crate::learning;
    let (Command::Demos { learn, .. }
    | Command::Bc { learn, .. }
    | Command::Dagger { learn, .. }
    | Command::Eval { learn, .. }) = command
    else {
        unreachable!("learning commands only")
    };
    let mut reset = config.learn.reset;
    if let Some(n) = learn.init_noise {
        if !(n >= 0.0 && n.is_finite()) {
            bail!("--init-noise must be a non-negative number");
        }
        reset.qpos_std = n;
    }
    let tasks = (0..conditions).map(&make).collect::<Result<Vec<T>>>()?;
    let mut set = apprentice::learn::episode::TaskSet { tasks, reset };
    let mut dagger_settings = config.learn.dagger.clone();
    let mut bc_settings = config.learn.bc.clone();
    if let Some(e) = learn.eval_episodes {
        dagger_settings.eval_episodes = e;
    }
    if let Some(l) = learn.loss {
        dagger_settings.bc.loss = l.loss();
        bc_settings.loss = l.loss();
    }
    let eval_episodes = dagger_settings.eval_episodes;
    match command {
        Command::Bc { dataset, .. } => learning::bc(
            name,
            run,
            &set,
            dataset,
            &config.learn.bc,
            eval_episodes,
            common.seed,
        ),
        Command::Eval { checkpoint, .. } => learning::eval(
            run,
            &set,
            checkpoint,
            &config.learn.bc,
            eval_episodes,
            common.seed,
        ),
        Command::Demos {
            episodes, dataset, ..
        } => {
            let experts = learning::plan_experts(&mut set, config.ilqg, config.covariance_scale)?;
            learning::demos(
                name,
                run,
                &set,
                &experts,
                learn.expert,
                config.mpc,
                *episodes,
                dataset.as_deref(),
                common.seed,
            )
        }
        Command::Dagger { compare_bc, .. } => {
            let experts = learning::plan_experts(&mut set, config.ilqg, config.covariance_scale)?;
            learning::run_dagger(
                name,
                run,
                &set,
                &experts,
                learn.expert,
                config.mpc,
                &dagger_settings,
                *compare_bc,
                common.seed,
            )
        }
        Command::Plan { .. } | Command::Mpc { .. } => unreachable!("planning commands"),
    }
}

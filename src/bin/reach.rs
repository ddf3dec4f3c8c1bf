//! `reach`: dynamic movement primitives on a simulated arm (models/reach.xml, the 2-link arm
//! with position servos; or `--arm peg3d`, the 7-joint arm with PD tracking on its motors).
//!
//! - `dmp-imitate`: fit a DMP to a demonstration (a CSV `t,q1,…,qn` or a built-in one), print
//!   the fit error, run it on the arm, plot demo vs rollout;
//! - `dmp-learn --method fd|vpg|vpg-tv|enac|power`: episodic RL of the DMP weights on the
//!   via-point (or minimum-motor-command) task of Peters & Schaal 2008, computed on the
//!   simulated joint trajectory; `--compare` runs every method over several seeds and prints
//!   `rollouts_to_95_<method>: …` and `enac_vs_vpg: …`.
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use apprentice::dmp::discrete::{DiscreteDmp, DmpSettings, Regression};
use apprentice::dmp::episodic::{Curve, LearnSettings, Method, Objective, learn};
use apprentice::io::plot::{Series, line_plot};
use apprentice::io::run_dir::RunDir;
use apprentice::sim::Model;
use apprentice::task::reach::{DmpArmTask, Tracking};
use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::ProgressBar;
use serde::{Deserialize, Serialize};

#[derive(Parser)]
#[command(about = "DMPs on a simulated arm: imitation and episodic policy-gradient learning")]
struct Cli {
    /// Flags every binary has (`--model`, `--config`, `--out`, `--seed`, `--threads`).
    #[command(flatten)]
    common: apprentice::cli::Common,
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
enum Arm {
    /// models/reach.xml: 2 joints, position servos.
    Reach,
    /// models/peg3d.xml: 7 joints, torque motors with PD tracking.
    Peg3d,
}

/// The DMP commands' own flag beside the shared ones.
#[derive(Args, Debug, Clone)]
struct ArmArgs {
    /// Which arm.
    #[arg(long, value_enum, default_value_t = Arm::Reach)]
    arm: Arm,
}

/// What the commands read of the flags: the shared ones resolved, and the arm.
struct Common {
    arm: Arm,
    model: Option<PathBuf>,
    seed: u64,
}

#[derive(Subcommand)]
enum Command {
    /// Fits a DMP to a demonstration and runs it on the arm. Prints fit_rms (DMP vs demo, rad)
    /// and tracking_rms (simulated joints vs demo, rad); writes demo_vs_rollout.svg/.png,
    /// rollout.json, dmp.json.
    DmpImitate {
        #[command(flatten)]
        arm: ArmArgs,
        /// Demonstration CSV: rows `t,q1,…,qn` (n = the arm's actuated joints), t in seconds
        /// from 0, increasing. Default: a built-in 1-s movement with a bump.
        #[arg(long, value_name = "FILE.csv")]
        demo: Option<PathBuf>,
        /// Kernels per joint.
        #[arg(long, default_value_t = 30)]
        kernels: usize,
    },
    /// Episodic RL of the DMP weights (from zero) on the via-point task; writes
    /// metrics.jsonl, learning_curve.svg/.png (mean return ± standard error against log10
    /// rollouts) and summary.json.
    DmpLearn {
        #[command(flatten)]
        arm: ArmArgs,
        /// The learning rule.
        #[arg(long, value_enum, default_value_t = Method::Enac)]
        method: Method,
        /// Run every method and compare (rollouts to 95 % of the best final return).
        #[arg(long)]
        compare: bool,
        /// Seeds (runs per method).
        #[arg(long)]
        seeds: Option<usize>,
        /// Rollout budget per run (overrides the config).
        #[arg(long)]
        rollouts: Option<usize>,
        /// The objective.
        #[arg(long, value_enum, default_value_t = Objective::ViaPoint)]
        objective: Objective,
    },
}

/// The config file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct Config {
    /// Learning settings (per method run).
    learn: LearnSettings,
    /// Kernels per joint of the learned DMP.
    kernels: usize,
    /// Seeds of `--compare`.
    seeds: usize,
    /// Joint goal (rad) of every joint in dmp-learn.
    goal: f64,
}

impl apprentice::settings::Validate for Config {
    fn validate(&self) -> Result<(), apprentice::settings::SettingError> {
        use apprentice::settings::{at_least, finite, positive};
        at_least("kernels", self.kernels, 1)?;
        at_least("seeds", self.seeds, 1)?;
        finite("goal", self.goal)?;
        at_least("learn.rollouts", self.learn.rollouts, 1)?;
        positive("learn.sigma", self.learn.sigma)?;
        positive("learn.step", self.learn.step)
    }
}

impl Default for Config {
    fn default() -> Self {
        Config {
            learn: LearnSettings::default(),
            kernels: 10,
            seeds: 10,
            goal: 1.0,
        }
    }
}

fn load_model(common: &Common) -> Result<(Model, Tracking)> {
    let (name, tracking) = match common.arm {
        Arm::Reach => ("reach", Tracking::PositionActuators),
        Arm::Peg3d => (
            "peg3d",
            Tracking::Pd {
                kp: 100.0,
                kd: 10.0,
            },
        ),
    };
    let path = common
        .model
        .clone()
        .unwrap_or_else(|| apprentice::models::path(name));
    let model =
        Model::from_xml_path(&path).with_context(|| format!("loading {}", path.display()))?;
    Ok((model, tracking))
}

fn read_demo(path: &Path, dofs: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let (mut t, mut q) = (Vec::new(), Vec::new());
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let values: Result<Vec<f64>, _> =
            line.split(',').map(|v| v.trim().parse::<f64>()).collect();
        let Ok(values) = values else {
            if t.is_empty() {
                continue; // a header line
            }
            bail!("{}:{}: not a row of numbers", path.display(), i + 1);
        };
        if values.len() != dofs + 1 {
            bail!(
                "{}:{}: {} columns, expected t and {dofs} joints",
                path.display(),
                i + 1,
                values.len()
            );
        }
        t.push(values[0]);
        q.extend_from_slice(&values[1..]);
    }
    if t.len() < 3 {
        bail!("{}: a demonstration needs at least 3 rows", path.display());
    }
    Ok((t, q))
}

fn builtin_demo(start: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let dofs = start.len();
    let t: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.001).collect();
    let mut q = Vec::with_capacity(t.len() * dofs);
    for &s in &t {
        let mj = 10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5);
        let bump = (std::f64::consts::PI * s).sin().powi(2);
        for (d, q0) in start.iter().enumerate() {
            let amp = if d % 2 == 0 { 0.8 } else { -0.6 } / (1.0 + d as f64 * 0.3);
            let side = if d % 2 == 0 { 0.3 } else { -0.25 };
            q.push(q0 + amp * mj + side * bump);
        }
    }
    (t, q)
}

fn imitate(
    common: &Common,
    run: &RunDir,
    demo_path: Option<&PathBuf>,
    kernels: usize,
) -> Result<()> {
    let (model, tracking) = load_model(common)?;
    let start = apprentice::task::reach::start_positions(&model)?;
    let dofs = start.len();
    let (t, q) = match demo_path {
        Some(p) => read_demo(p, dofs)?,
        None => builtin_demo(&start),
    };
    let settings = DmpSettings {
        kernels,
        ..Default::default()
    };
    let mut dmp = DiscreteDmp::new(settings, &q[..dofs], &q[(t.len() - 1) * dofs..], 1.0)?;
    dmp.learn(&[(&t, &q)], Regression::Ridge(1e-8), false)?;
    let tau = dmp.tau();
    let dt = tau / (t.len() - 1) as f64;
    let kinematic = dmp.rollout(dt, t.len() - 1)?;
    let fit_rms = rms(&kinematic.y, &q);
    let control_dt = 0.01;
    let steps = (tau / control_dt).round() as usize;
    let task = DmpArmTask::new(model, dmp.clone(), tracking, steps, Objective::ViaPoint)?;
    let sim = apprentice::learn::dmp_policy::rollout(&task, dmp.weights(), &[])?;
    // Compare the simulated joints with the demo at the control steps.
    let stride = ((t.len() - 1) as f64 / steps as f64).round().max(1.0) as usize;
    let demo_at: Vec<f64> = (0..=steps)
        .flat_map(|k| q[(k * stride).min(t.len() - 1) * dofs..][..dofs].to_vec())
        .collect();
    let tracking_rms = rms(&sim.q, &demo_at);
    let mut series_data = Vec::new();
    for d in 0..dofs.min(3) {
        let demo_pts: Vec<(f64, f64)> = t
            .iter()
            .enumerate()
            .map(|(k, &s)| (s, q[k * dofs + d]))
            .collect();
        let sim_pts: Vec<(f64, f64)> = (0..=steps)
            .map(|k| (k as f64 * control_dt, sim.q[k * dofs + d]))
            .collect();
        series_data.push((format!("joint {d} demo"), demo_pts));
        series_data.push((format!("joint {d} simulated"), sim_pts));
    }
    let series: Vec<Series<'_>> = series_data
        .iter()
        .map(|(l, p)| Series {
            label: l,
            points: p,
        })
        .collect();
    line_plot(
        &run.file("demo_vs_rollout"),
        "DMP imitation: demonstration vs simulated arm",
        "time (s)",
        "joint angle (rad)",
        &series,
    )?;
    run.write_json(
        "rollout.json",
        &serde_json::json!({"q": sim.q, "dmp_y": sim.dmp_y, "dofs": dofs, "dt": control_dt}),
    )?;
    run.write_json("dmp.json", &serde_json::json!({"weights": dmp.weights(), "start": dmp.start(), "goal": dmp.goal(), "tau": tau, "kernels": kernels}))?;
    println!("dofs: {dofs}");
    println!("fit_rms: {fit_rms:.6}");
    println!("tracking_rms: {tracking_rms:.6}");
    println!("run_dir: {}", run.path().display());
    Ok(())
}

fn rms(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len().max(1) as f64).sqrt()
}

fn make_task(common: &Common, config: &Config, objective: Objective) -> Result<DmpArmTask> {
    let (model, tracking) = load_model(common)?;
    let start = apprentice::task::reach::start_positions(&model)?;
    let goal: Vec<f64> = start.iter().map(|s| s + config.goal).collect();
    let settings = DmpSettings {
        kernels: config.kernels,
        ..Default::default()
    };
    let dmp = DiscreteDmp::new(settings, &start, &goal, 1.0)?;
    let steps = (1.0 / model.timestep() / 5.0).round() as usize; // 5 substeps per control step
    Ok(DmpArmTask::new(model, dmp, tracking, steps, objective)?)
}

/// (rollouts, mean return, standard error).
type CurvePoint = (usize, f64, f64);

/// Mean and standard error across runs at every point (the runs share the rollout grid).
fn mean_se(curves: &[Curve]) -> Vec<CurvePoint> {
    let len = curves.iter().map(|c| c.returns.len()).min().unwrap_or(0);
    (0..len)
        .map(|i| {
            let v: Vec<f64> = curves.iter().map(|c| c.returns[i]).collect();
            let m = v.iter().sum::<f64>() / v.len() as f64;
            let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().max(2) - 1) as f64;
            (curves[0].rollouts[i], m, (var / v.len() as f64).sqrt())
        })
        .collect()
}

fn learn_command(
    common: &Common,
    run: &RunDir,
    config: &Config,
    methods: &[Method],
    seeds: usize,
    objective: Objective,
) -> Result<()> {
    let task = make_task(common, config, objective)?;
    let theta0 = vec![0.0; task.dmp.weights().len()];
    let bar = ProgressBar::new((methods.len() * seeds) as u64);
    let mut results: Vec<(Method, Vec<CurvePoint>)> = Vec::new();
    let mut lines = Vec::new();
    for &m in methods {
        let mut curves = Vec::with_capacity(seeds);
        for s in 0..seeds {
            bar.set_message(format!("{} seed {s}", m.name()));
            let seed = common.seed.wrapping_add(s as u64 * 7919);
            let c = learn(&task, &theta0, m, &config.learn, seed)?;
            lines.push(serde_json::json!({"method": m.name(), "seed": seed, "rollouts": c.rollouts, "returns": c.returns}));
            curves.push(c);
            bar.inc(1);
        }
        results.push((m, mean_se(&curves)));
    }
    bar.finish_and_clear();
    run.write_jsonl("metrics.jsonl", &lines)?;
    // Plot mean ± SE against log10(rollouts).
    let mut series_data = Vec::new();
    for (m, pts) in &results {
        let x = |r: usize| (r.max(1) as f64).log10();
        series_data.push((
            m.name().to_string(),
            pts.iter()
                .map(|(r, mu, _)| (x(*r), *mu))
                .collect::<Vec<_>>(),
        ));
        if seeds > 1 {
            series_data.push((
                format!("{} +se", m.name()),
                pts.iter().map(|(r, mu, se)| (x(*r), mu + se)).collect(),
            ));
            series_data.push((
                format!("{} -se", m.name()),
                pts.iter().map(|(r, mu, se)| (x(*r), mu - se)).collect(),
            ));
        }
    }
    let series: Vec<Series<'_>> = series_data
        .iter()
        .map(|(l, p)| Series {
            label: l,
            points: p,
        })
        .collect();
    line_plot(
        &run.file("learning_curve"),
        &format!("{objective:?}: mean return over {seeds} seeds"),
        "log10 rollouts",
        "return",
        &series,
    )?;
    // Rollouts to 95 % of the way from the initial return to the best final mean return.
    let initial = results[0].1[0].1;
    let best_final = results
        .iter()
        .map(|(_, p)| p.last().map_or(f64::NEG_INFINITY, |l| l.1))
        .fold(f64::NEG_INFINITY, f64::max);
    let threshold = initial + 0.95 * (best_final - initial);
    let mut summary = serde_json::Map::new();
    let mut to95 = std::collections::HashMap::new();
    for (m, pts) in &results {
        let hit = pts.iter().find(|(_, mu, _)| *mu >= threshold).map(|p| p.0);
        let final_ret = pts.last().map_or(f64::NAN, |l| l.1);
        println!(
            "final_return_{}: {final_ret:.4}",
            m.name().replace('-', "_")
        );
        match hit {
            Some(r) => println!("rollouts_to_95_{}: {r}", m.name().replace('-', "_")),
            None => println!(
                "rollouts_to_95_{}: >{}",
                m.name().replace('-', "_"),
                config.learn.rollouts
            ),
        }
        to95.insert(*m, hit);
        summary.insert(
            m.name().to_string(),
            serde_json::json!({"final_return": final_ret, "rollouts_to_95": hit}),
        );
    }
    summary.insert("threshold".into(), threshold.into());
    summary.insert("initial_return".into(), initial.into());
    // eNAC against vanilla PG: the rollouts each needs to reach 95 % of the way to the best
    // final return among the gradient methods (the black-box reference can dominate them all,
    // which would leave both without a figure above).
    let gradient_methods = [Method::Fd, Method::Vpg, Method::VpgTv, Method::Enac];
    let best_pg = results
        .iter()
        .filter(|(m, _)| gradient_methods.contains(m))
        .map(|(_, p)| p.last().map_or(f64::NEG_INFINITY, |l| l.1))
        .fold(f64::NEG_INFINITY, f64::max);
    let threshold_pg = initial + 0.95 * (best_pg - initial);
    let reach_pg = |m: Method| {
        results
            .iter()
            .find(|(x, _)| *x == m)
            .and_then(|(_, p)| p.iter().find(|(_, mu, _)| *mu >= threshold_pg).map(|q| q.0))
    };
    if results.iter().any(|(m, _)| *m == Method::Vpg)
        && results.iter().any(|(m, _)| *m == Method::Enac)
    {
        let (v, e) = (reach_pg(Method::Vpg), reach_pg(Method::Enac));
        let show =
            |r: Option<usize>| r.map_or(format!(">{}", config.learn.rollouts), |r| r.to_string());
        println!("rollouts_to_95_of_best_gradient_vpg: {}", show(v));
        println!("rollouts_to_95_of_best_gradient_enac: {}", show(e));
        match (v, e) {
            (Some(v), Some(e)) => {
                let ratio = v as f64 / e as f64;
                println!("enac_vs_vpg: {ratio:.2}");
                summary.insert("enac_vs_vpg".into(), ratio.into());
            }
            (None, Some(e)) => {
                let ratio = config.learn.rollouts as f64 / e as f64;
                println!("enac_vs_vpg: >{ratio:.2}");
                summary.insert("enac_vs_vpg_lower_bound".into(), ratio.into());
            }
            (_, None) => {
                println!("enac_vs_vpg: n/a (eNAC did not reach the threshold)");
            }
        }
    }
    run.write_json("summary.json", &summary)?;
    println!("run_dir: {}", run.path().display());
    Ok(())
}

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(run())
}

fn run() -> Result<()> {
    apprentice::cli::init_logging();
    let cli = Cli::parse();
    let (arm, name) = match &cli.command {
        Command::DmpImitate { arm, .. } => (arm.arm, "dmp-imitate"),
        Command::DmpLearn { arm, .. } => (arm.arm, "dmp-learn"),
    };
    cli.common.thread_pool()?;
    let common = &Common {
        arm,
        model: cli.common.model.clone(),
        seed: cli.common.seed.unwrap_or(0),
    };
    let mut config =
        apprentice::cli::config::load(&Config::default(), cli.common.config.as_deref())?;
    let run = RunDir::create(cli.common.out.as_deref(), "reach", name)?;
    match &cli.command {
        Command::DmpImitate { demo, kernels, .. } => {
            run.write_toml("config.toml", &config)?;
            imitate(common, &run, demo.as_ref(), *kernels)
        }
        Command::DmpLearn {
            method,
            compare,
            seeds,
            rollouts,
            objective,
            ..
        } => {
            if let Some(r) = rollouts {
                config.learn.rollouts = *r;
            }
            run.write_toml("config.toml", &config)?;
            let methods: Vec<Method> = if *compare {
                Method::ALL.to_vec()
            } else {
                vec![*method]
            };
            let seeds = seeds
                .unwrap_or(if *compare { config.seeds } else { 1 })
                .max(1);
            learn_command(common, &run, &config, &methods, seeds, *objective)
        }
    }
}

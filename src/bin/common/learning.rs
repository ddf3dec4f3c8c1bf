//! The learning subcommands shared by the planning-task binaries: `demos`, `bc`, `dagger`,
//! `eval`. Experts are planned per condition (offline iLQG through the task's stages); the
//! reset distribution adds noise to each condition's start state.
use std::path::Path;

use anyhow::{Context, Result, bail};
use apprentice::control::mpc::Mpc;
use apprentice::io::checkpoint::{Architecture, load_policy_expecting, save_policy};
use apprentice::io::dataset::Dataset;
use apprentice::io::plot::{Series, line_plot};
use apprentice::io::run_dir::RunDir;
use apprentice::learn::bc::{BcSettings, fit};
use apprentice::learn::dagger::{
    DaggerSettings, EVAL_SEED_OFFSET, Evaluation, IterationReport, dagger, evaluate,
};
use apprentice::learn::episode::{ResetNoise, TaskSet, run_episode};
use apprentice::learn::policy::{MpcExpert, NeuralPolicy, Policy, TvlgExpert};
use apprentice::task::{PlanningTask, plan};
use clap::{Args, ValueEnum};
use indicatif::ProgressBar;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

/// Which expert labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExpertKind {
    /// The time-varying linear-Gaussian controller of an offline iLQG plan per condition.
    Tvlg,
    /// Receding-horizon iLQG from every visited state (seeded by the offline plan).
    Mpc,
}

/// Flags of the learning subcommands.
#[derive(Args, Debug, Clone)]
pub struct LearnArgs {
    /// Which expert labels the states.
    #[arg(long, value_enum, default_value_t = ExpertKind::Mpc)]
    pub expert: ExpertKind,
    /// Standard deviation of the noise on the start state's qpos (rad or m).
    #[arg(long)]
    pub init_noise: Option<f64>,
    /// Evaluation episodes (conditions cycle).
    #[arg(long)]
    pub eval_episodes: Option<usize>,
    /// Behaviour-cloning loss (overrides the config's `[learn.bc] loss` and
    /// `[learn.dagger.bc] loss`): mse on the mean, or nll (Gaussian negative log-likelihood,
    /// which also fits log σ).
    #[arg(long, value_enum)]
    pub loss: Option<LossArg>,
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
    pub fn loss(self) -> apprentice::nn::BcLoss {
        match self {
            LossArg::Mse => apprentice::nn::BcLoss::Mse,
            LossArg::Nll => apprentice::nn::BcLoss::Nll,
        }
    }
}

/// The `[learn]` table of the config file.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct LearnConfig {
    /// Reset distribution.
    pub reset: ResetNoise,
    /// DAgger (and its BC comparison).
    pub dagger: DaggerSettings,
    /// Behaviour cloning of the `bc` subcommand.
    pub bc: BcSettings,
}

/// The experts, one per condition, and the plans' success.
pub struct Experts {
    pub tvlg: Vec<TvlgExpert>,
    pub plan_ctrls: Vec<Vec<f64>>,
    pub plan_success: Vec<bool>,
}

/// Plans every condition of `tasks` offline.
pub fn plan_experts<T: PlanningTask>(
    tasks: &mut TaskSet<T>,
    settings: apprentice::control::ilqg::IlqgSettings,
    covariance_scale: f64,
) -> Result<Experts> {
    let bar = ProgressBar::new(tasks.tasks.len() as u64);
    bar.set_message("planning experts");
    let mut experts = Experts {
        tvlg: Vec::new(),
        plan_ctrls: Vec::new(),
        plan_success: Vec::new(),
    };
    for (c, task) in tasks.tasks.iter_mut().enumerate() {
        let p = plan(task, settings, covariance_scale)
            .with_context(|| format!("planning the expert of condition {c}"))?;
        eprintln!(
            "expert for condition {c}: plan success {}",
            u8::from(p.success)
        );
        experts
            .tvlg
            .push(TvlgExpert::new(p.controller, task.model())?);
        experts.plan_ctrls.push(p.ctrls);
        experts.plan_success.push(p.success);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(experts)
}

fn print_eval(prefix: &str, e: &Evaluation) {
    println!("{prefix}success_rate: {:.3}", e.success_rate);
    println!("{prefix}mean_return: {:.4}", e.mean_return);
}

/// Runs `f` with boxed experts of the chosen kind (MPC experts borrow problems built here).
pub fn with_experts<T: PlanningTask, R>(
    tasks: &TaskSet<T>,
    experts: &Experts,
    kind: ExpertKind,
    mpc_settings: apprentice::control::mpc::MpcSettings,
    f: impl FnOnce(&mut [Box<dyn Policy + '_>]) -> Result<R>,
) -> Result<R> {
    match kind {
        ExpertKind::Tvlg => {
            let mut boxed: Vec<Box<dyn Policy>> = experts
                .tvlg
                .iter()
                .map(|e| Box::new(e.clone()) as Box<dyn Policy>)
                .collect();
            f(&mut boxed)
        }
        ExpertKind::Mpc => {
            let mut problems = Vec::new();
            for (task, ctrls) in tasks.tasks.iter().zip(&experts.plan_ctrls) {
                let mut p = task.problem()?;
                p.initial_ctrls.copy_from_slice(ctrls);
                problems.push(p);
            }
            let mut boxed: Vec<Box<dyn Policy + '_>> = Vec::new();
            for (p, ctrls) in problems.iter_mut().zip(&experts.plan_ctrls) {
                let mpc = Mpc::new(p, mpc_settings)?;
                boxed.push(Box::new(MpcExpert::new(mpc, ctrls.clone())));
            }
            f(&mut boxed)
        }
    }
}

fn curve(run: &RunDir, name: &str, title: &str, series: &[(&str, Vec<(f64, f64)>)]) -> Result<()> {
    let s: Vec<Series<'_>> = series
        .iter()
        .map(|(label, points)| Series { label, points })
        .collect();
    line_plot(&run.file(name), title, "expert labels", "success rate", &s)?;
    Ok(())
}

/// `demos`: N expert episodes to an .npz dataset (appended if `--dataset` names an existing
/// file).
#[allow(clippy::too_many_arguments)]
pub fn demos<T: PlanningTask>(
    name: &str,
    run: &RunDir,
    tasks: &TaskSet<T>,
    experts: &Experts,
    kind: ExpertKind,
    mpc_settings: apprentice::control::mpc::MpcSettings,
    episodes: usize,
    dataset_path: Option<&Path>,
    seed: u64,
) -> Result<()> {
    let path = dataset_path.map_or_else(|| run.file("demos.npz"), Path::to_path_buf);
    let bar = ProgressBar::new(episodes as u64);
    let dataset = with_experts(tasks, experts, kind, mpc_settings, |boxed| {
        let meta = serde_json::json!({
            "task": name, "expert": boxed[0].name(), "seed": seed, "reset": tasks.reset,
        });
        let mut data = Dataset::new(tasks.obs_dim(), tasks.act_dim(), tasks.state_dim(), meta);
        for k in 0..episodes {
            let (c, init) = tasks.episode_start(seed, k)?;
            let expert = &mut boxed[c];
            let o = run_episode(&tasks.tasks[c], c, &init, |input, exec, label| {
                expert.act(input, label)?;
                exec.copy_from_slice(label);
                Ok(())
            })?;
            data.push(o.record)?;
            bar.inc(1);
        }
        Ok(data)
    })?;
    bar.finish_and_clear();
    let total = dataset.append_to_file(&path)?;
    let rate =
        dataset.episodes().iter().filter(|e| e.success).count() as f64 / episodes.max(1) as f64;
    println!("dataset: {}", path.display());
    println!("episodes_in_file: {}", total.episodes().len());
    println!("expert_success_rate: {rate:.3}");
    Ok(())
}

fn architecture(tasks_obs: usize, tasks_act: usize, bc: &BcSettings) -> Architecture {
    Architecture {
        obs_dim: tasks_obs,
        act_dim: tasks_act,
        hidden: bc.hidden.clone(),
        activation: bc.activation,
    }
}

/// `bc`: behaviour cloning on a dataset; evaluates, saves the checkpoint.
pub fn bc<T: PlanningTask>(
    name: &str,
    run: &RunDir,
    tasks: &TaskSet<T>,
    dataset_path: &Path,
    settings: &BcSettings,
    eval_episodes: usize,
    seed: u64,
) -> Result<()> {
    let data = Dataset::load(dataset_path)?;
    if (data.obs_dim, data.act_dim) != (tasks.obs_dim(), tasks.act_dim()) {
        bail!(
            "{} has obs_dim {} / act_dim {}, the {name} task needs {} / {}",
            dataset_path.display(),
            data.obs_dim,
            data.act_dim,
            tasks.obs_dim(),
            tasks.act_dim()
        );
    }
    let (obs, act) = data.flat();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (policy, losses) = fit(&obs, &act, data.obs_dim, data.act_dim, settings, &mut rng)?;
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
    run.write_jsonl("metrics.jsonl", &lines)?;
    let points: Vec<(f64, f64)> = lines
        .iter()
        .map(|l| ((l.epoch + 1) as f64, l.loss))
        .collect();
    line_plot(
        &run.file("loss"),
        &format!("{name}: behaviour cloning loss"),
        "epoch",
        "loss",
        &[Series {
            label: "train loss",
            points: &points,
        }],
    )?;
    let ckpt = run.file("policy.safetensors");
    save_policy(
        &ckpt,
        &policy,
        Some(name),
        serde_json::json!({"algorithm": "bc", "dataset": dataset_path, "samples": data.steps()}),
    )?;
    let mut neural = NeuralPolicy::new(policy);
    let eval = evaluate(
        tasks,
        &mut neural,
        eval_episodes,
        seed.wrapping_add(EVAL_SEED_OFFSET),
    )?;
    run.write_json("summary.json", &eval)?;
    println!("checkpoint: {}", ckpt.display());
    println!(
        "final_loss: {:.6}",
        losses.last().copied().unwrap_or(f64::NAN)
    );
    print_eval("", &eval);
    Ok(())
}

/// `eval`: a checkpoint over N episodes.
pub fn eval<T: PlanningTask>(
    run: &RunDir,
    tasks: &TaskSet<T>,
    checkpoint: &Path,
    settings: &BcSettings,
    episodes: usize,
    seed: u64,
) -> Result<()> {
    let (policy, _) = load_policy_expecting(
        checkpoint,
        &Architecture {
            hidden: Vec::new(),
            ..architecture(tasks.obs_dim(), tasks.act_dim(), settings)
        },
    )
    .or_else(|e| match e {
        // Any hidden widths and activation are fine for evaluation; the dimensions are not.
        apprentice::io::checkpoint::CheckpointError::Mismatch {
            field: "hidden" | "activation",
            ..
        } => apprentice::io::checkpoint::load_policy(checkpoint),
        other => Err(other),
    })?;
    let mut neural = NeuralPolicy::new(policy);
    let e = evaluate(
        tasks,
        &mut neural,
        episodes,
        seed.wrapping_add(EVAL_SEED_OFFSET),
    )?;
    run.write_json("summary.json", &e)?;
    println!("episodes: {episodes}");
    print_eval("", &e);
    Ok(())
}

/// `dagger` (and `--compare-bc`).
#[allow(clippy::too_many_arguments)]
pub fn run_dagger<T: PlanningTask>(
    name: &str,
    run: &RunDir,
    tasks: &TaskSet<T>,
    experts: &Experts,
    kind: ExpertKind,
    mpc_settings: apprentice::control::mpc::MpcSettings,
    settings: &DaggerSettings,
    compare_bc: bool,
    seed: u64,
) -> Result<()> {
    let total = settings.iterations as u64 * (1 + u64::from(compare_bc));
    let bar = ProgressBar::new(total);
    let mut runs: Vec<(&str, DaggerSettings)> = vec![("dagger", settings.clone())];
    if compare_bc {
        runs.push(("bc", settings.as_bc()));
    }
    let mut curves = Vec::new();
    let mut finals = Vec::new();
    let mut all_lines = Vec::new();
    for (label, s) in &runs {
        let result = with_experts(tasks, experts, kind, mpc_settings, |boxed| {
            let state_dir = run.file(&format!("{label}_state"));
            Ok(dagger(
                tasks,
                boxed,
                s,
                seed,
                Some(&state_dir),
                |r: &IterationReport| {
                    bar.inc(1);
                    bar.set_message(format!(
                        "{label} iteration {}: success {:.2}",
                        r.iteration, r.success_rate
                    ));
                    std::ops::ControlFlow::Continue(())
                },
            )?)
        })?;
        if result.resumed_iterations > 0 {
            eprintln!(
                "{label}: resumed after {} saved iterations in {}",
                result.resumed_iterations,
                run.path().display()
            );
        }
        let points: Vec<(f64, f64)> = result
            .reports
            .iter()
            .map(|r| (r.labels as f64, r.success_rate))
            .collect();
        for r in &result.reports {
            all_lines.push(serde_json::json!({"method": label, "report": r}));
        }
        let ckpt = run.file(&format!("{label}_policy.safetensors"));
        save_policy(
            &ckpt,
            &result.policy.policy,
            Some(name),
            serde_json::json!({"algorithm": label, "labels": result.dataset.steps(), "settings": s}),
        )?;
        result
            .dataset
            .save(&run.file(&format!("{label}_data.npz")))?;
        let last = result.reports.last().cloned().context("no iterations")?;
        finals.push((*label, last));
        curves.push((*label, points));
    }
    bar.finish_and_clear();
    run.write_jsonl("metrics.jsonl", &all_lines)?;
    let series: Vec<(&str, Vec<(f64, f64)>)> =
        curves.iter().map(|(l, p)| (*l, p.clone())).collect();
    curve(
        run,
        "learning_curve",
        &format!("{name}: success rate against expert labels"),
        &series,
    )?;
    let summary: serde_json::Map<String, serde_json::Value> = finals
        .iter()
        .map(|(l, r)| (l.to_string(), serde_json::to_value(r).unwrap_or_default()))
        .collect();
    run.write_json("summary.json", &summary)?;
    for (label, r) in &finals {
        println!("{label}_labels: {}", r.labels);
        println!("{label}_mean_return: {:.4}", r.mean_return);
    }
    for (label, r) in &finals {
        println!("{label}_success_rate: {:.3}", r.success_rate);
    }
    Ok(())
}

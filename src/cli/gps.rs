//! The `gps` subcommand of the planning binaries: trajectory-centric guided policy search with
//! unknown dynamics ([`crate::learn::gps`]) on one condition, and with `--compare` the NIPS 2014
//! comparison ([`crate::learn::gps::compare`]).
//!
//! Run directory: `config.toml`, `metrics.jsonl` (one line per iteration), `controller.json`
//! (the final time-varying linear-Gaussian controller), `dynamics.json` (the last fitted
//! dynamics), `distance.svg`/`.png` (the figure against samples), `summary.json`; with
//! `--compare` also `compare.json` (every method's curve) and `compare.svg`/`.png`.

use std::ops::ControlFlow;

use anyhow::Result;
use clap::Args;
use serde::Serialize;

use super::learning::progress_bar;
use crate::control::dynamics::LinearGaussianDynamics;
use crate::control::ilqg::IlqgSettings;
use crate::control::tvlg::LinearGaussianController;
use crate::io::checkpoint::save_policy;
use crate::io::plot::{Series, line_plot};
use crate::io::run_dir::RunDir;
use crate::learn::gps::compare::{CompareSettings, Comparison, compare};
use crate::learn::gps::mdgps::{self, MdgpsCompareSettings, MdgpsComparison, MdgpsSettings};
use crate::learn::gps::{GpsSettings, train};
use crate::task::PlanningTask;

use super::planning::PlanningConfig;

/// Flags of `gps` (each overrides its `[gps]` or `[gps_compare]` entry).
#[derive(Args, Debug, Clone, Default)]
pub struct GpsArgs {
    /// GPS iterations (`[gps] iterations`; default 15, octopus 30, swimmer 60).
    #[arg(long = "gps-iterations", id = "gps_iterations", value_name = "N")]
    pub iterations: Option<usize>,
    /// Samples per iteration (`[gps] samples`; default 5).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Fit each iteration's dynamics without the GMM prior (`[gps] prior = false`; give it
    /// more samples than dim x + dim u, the paper's 20).
    #[arg(long)]
    pub no_prior: bool,
    /// Also run the NIPS 2014 comparison: GPS without the prior, iLQG on the true model, CEM
    /// and NPG at the model-free budget; prints samples_<method>: and gps_vs_model_free:.
    #[arg(long)]
    pub compare: bool,
    /// The model-free methods' sample budget (`[gps_compare] budget`; default 2000).
    #[arg(long, value_name = "SAMPLES")]
    pub budget: Option<usize>,
}

impl GpsArgs {
    /// Applies the flags over the settings.
    pub fn apply(&self, gps: &mut GpsSettings, compare: &mut CompareSettings) {
        if let Some(n) = self.iterations {
            gps.iterations = n;
        }
        if let Some(n) = self.samples {
            gps.samples = n;
        }
        if self.no_prior {
            gps.prior = false;
        }
        if let Some(b) = self.budget {
            compare.budget = b;
        }
    }
}

/// A controller as nested arrays (Python: `np.array(json["gain"])` is T × du × dx).
#[derive(Serialize)]
struct ControllerFile {
    steps: usize,
    dx: usize,
    du: usize,
    /// K_t, T × du × dx.
    gain: Vec<Vec<Vec<f64>>>,
    /// k_t, T × du.
    bias: Vec<Vec<f64>>,
    /// Σ_t, T × du × du.
    cov: Vec<Vec<Vec<f64>>>,
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

/// The file of a controller in the affine form GPS keeps (`K_t x + k_t`).
fn controller_file(c: &LinearGaussianController) -> anyhow::Result<ControllerFile> {
    let t = c.horizon;
    Ok(ControllerFile {
        steps: t,
        dx: c.nx(),
        du: c.nu,
        gain: (0..t).map(|t| rows(&c.gain_matrix(t))).collect(),
        bias: (0..t)
            .map(|t| Ok(c.affine_bias(t)?.iter().copied().collect()))
            .collect::<Result<_, crate::control::tvlg::ControllerError>>()?,
        cov: (0..t).map(|t| rows(&c.covariance_matrix(t))).collect(),
    })
}

/// Fitted dynamics as nested arrays: x_{t+1} ~ N(F_t [x_t; u_t] + f_t, W_t).
#[derive(Serialize)]
struct DynamicsFile {
    dx: usize,
    du: usize,
    /// F_t, (T − 1) × dx × (dx + du).
    fm: Vec<Vec<Vec<f64>>>,
    /// f_t, (T − 1) × dx.
    fv: Vec<Vec<f64>>,
    /// W_t, (T − 1) × dx × dx.
    cov: Vec<Vec<Vec<f64>>>,
    /// Mean of x_0.
    x0_mean: Vec<f64>,
    /// Covariance of x_0.
    x0_cov: Vec<Vec<f64>>,
}

fn dynamics_file(d: &LinearGaussianDynamics) -> DynamicsFile {
    DynamicsFile {
        dx: d.dx,
        du: d.du,
        fm: d.fm.iter().map(rows).collect(),
        fv: d.fv.iter().map(|v| v.iter().copied().collect()).collect(),
        cov: d.cov.iter().map(rows).collect(),
        x0_mean: d.x0_mean.iter().copied().collect(),
        x0_cov: rows(&d.x0_cov),
    }
}

/// Runs `gps` (and with `compare` the comparison) on `task`'s current condition into `run`.
/// Prints the measures of the final controller's noise-free rollout, `samples:`,
/// `final_distance:` (or `final_cost:`), then `success:`; with `compare` the comparison's lines
/// after them. Ctrl-C stops after the current iteration and keeps what is done.
///
/// Errors: the settings', the learner's, the files'.
#[allow(clippy::too_many_arguments)]
pub fn run_gps<T: PlanningTask>(
    task: &T,
    run: &RunDir,
    seed: u64,
    settings: &GpsSettings,
    compare_settings: Option<&CompareSettings>,
    ilqg: IlqgSettings,
    threads: usize,
) -> Result<()> {
    super::install_interrupt_handler();
    let name = task.name();
    let bar = progress_bar(settings.iterations as u64, "GPS");
    let mut lines = Vec::new();
    let result = train(task, settings, seed, |it| {
        bar.inc(1);
        bar.set_message(format!(
            "samples {}: cost {:.3}{}",
            it.samples,
            it.mean_cost,
            it.distance
                .map(|d| format!(", distance {d:.4}"))
                .unwrap_or_default()
        ));
        lines.push(it.clone());
        if super::interrupted() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })?;
    bar.finish_and_clear();
    run.write_jsonl("metrics.jsonl", &result.history)?;
    run.write_json("controller.json", &controller_file(&result.controller)?)?;
    if let Some(d) = &result.dynamics {
        run.write_json("dynamics.json", &dynamics_file(d))?;
    }
    let last = result.history.last();
    let figure_name = if last.is_some_and(|l| l.distance.is_some()) {
        "distance"
    } else {
        "cost"
    };
    let points: Vec<(f64, f64)> = result
        .history
        .iter()
        .map(|it| (it.samples as f64, it.distance.unwrap_or(it.rollout_cost)))
        .collect();
    let summary = serde_json::json!({
        "task": name,
        "command": "gps",
        "condition": task.condition(),
        "prior": settings.prior,
        "iterations": result.history.len(),
        "samples": last.map_or(0, |l| l.samples),
        "final_distance": last.and_then(|l| l.distance),
        "final_cost": last.map(|l| l.rollout_cost),
        "success": last.is_some_and(|l| l.success),
        "interrupted": result.stopped,
        "failure": result.failure.as_ref().map(|e| e.to_string()),
        "first_success_samples": result.history.iter().find(|l| l.success).map(|l| l.samples),
    });
    run.write_json("summary.json", &summary)?;
    line_plot(
        &run.file("distance"),
        &format!("{name}: GPS, {figure_name} of the noise-free rollout"),
        "samples",
        figure_name,
        &[Series {
            label: if settings.prior {
                "GPS (GMM prior)"
            } else {
                "GPS (no prior)"
            },
            points: &points,
        }],
    )?;
    if let Some(l) = last {
        for (k, v) in &l.measures {
            println!("{k}: {v:.6}");
        }
        println!("samples: {}", l.samples);
        match l.distance {
            Some(d) => println!("final_distance: {d:.6}"),
            None => println!("final_cost: {:.6}", l.rollout_cost),
        }
    }
    println!("run_dir: {}", run.path().display());
    println!("success: {}", u8::from(last.is_some_and(|l| l.success)));
    if let Some(e) = &result.failure {
        anyhow::bail!(
            "GPS stopped after {} consecutive failed LQG steps (gps.max_failed_steps) at iteration \
             {}: {e}; the iterations done and the controller they kept are saved in {}",
            settings.max_failed_steps,
            result.history.len(),
            run.path().display()
        );
    }
    if result.stopped {
        return Err(crate::cli::stopped(format!(
            "interrupted: the {} iterations done are saved in {} (gps does not resume: rerun \
             with --overwrite to start again)",
            result.history.len(),
            run.path().display()
        )));
    }
    if let Some(cs) = compare_settings {
        run_compare(task, run, seed, settings, cs, ilqg, threads)?;
    }
    Ok(())
}

fn run_compare<T: PlanningTask>(
    task: &T,
    run: &RunDir,
    seed: u64,
    settings: &GpsSettings,
    cs: &CompareSettings,
    ilqg: IlqgSettings,
    threads: usize,
) -> Result<()> {
    let bar = progress_bar(0, "comparison");
    let gps = GpsSettings {
        prior: true,
        ..settings.clone()
    };
    let comparison: Comparison = compare(task, &gps, ilqg, cs, seed, threads, |p| {
        bar.set_message(format!(
            "{}: {} samples, figure {:.4}",
            p.method, p.samples, p.figure
        ));
        bar.tick();
        if super::interrupted() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })?;
    bar.finish_and_clear();
    run.write_json("compare.json", &comparison)?;
    // The curves against log10 of the samples (the iLQG line drawn across).
    let max_samples = comparison
        .methods
        .iter()
        .filter(|m| m.method != "ilqg")
        .map(|m| m.samples)
        .max()
        .unwrap_or(1)
        .max(1);
    let curves: Vec<(String, Vec<(f64, f64)>)> = comparison
        .methods
        .iter()
        .map(|m| {
            let points = if m.method == "ilqg" {
                vec![
                    (0.0, comparison.ilqg),
                    ((max_samples as f64).log10(), comparison.ilqg),
                ]
            } else {
                m.curve
                    .iter()
                    .map(|(n, f)| (((*n).max(1) as f64).log10(), *f))
                    .collect()
            };
            (
                if m.method == "ilqg" {
                    "ilqg (true model)".to_string()
                } else {
                    m.method.to_string()
                },
                points,
            )
        })
        .collect();
    let series: Vec<Series<'_>> = curves
        .iter()
        .map(|(label, points)| Series { label, points })
        .collect();
    line_plot(
        &run.file("compare"),
        &format!("{}: {} against samples", task.name(), comparison.figure),
        "log10 samples",
        comparison.figure,
        &series,
    )?;
    println!("compare_figure: {}", comparison.figure);
    println!("start: {:.6}", comparison.start);
    println!("ilqg_true_model: {:.6}", comparison.ilqg);
    println!("reach: {:.6}", comparison.reach);
    if settings.init.from_demonstration() {
        // Not a like-for-like race: say so beside the figures.
        println!(
            "gps_init: {} (GPS starts from a demonstration on the true model, not counted in \
             its samples; CEM and NPG start from the initial controls)",
            settings.init.name()
        );
    }
    for m in &comparison.methods {
        println!("final_{}: {:.6}", m.method, m.final_figure);
    }
    for m in &comparison.methods {
        match m.samples_to_reach {
            Some(s) => println!("samples_{}: {s}", m.method),
            None => println!("samples_{}: >{}", m.method, m.samples),
        }
    }
    match comparison.gps_vs_model_free() {
        Some(r) => println!("gps_vs_model_free: {r}"),
        None => println!("gps_vs_model_free: none (GPS with the prior did not reach)"),
    }
    if comparison.methods.len() < 5 {
        return Err(crate::cli::stopped(format!(
            "interrupted: the comparison's finished methods are saved in {}",
            run.path().display()
        )));
    }
    Ok(())
}

/// Flags of `mdgps` (each overrides its `[mdgps]`, `[gps]` or `[mdgps_compare]` entry).
#[derive(Args, Debug, Clone, Default)]
pub struct MdgpsArgs {
    /// MDGPS iterations (`[mdgps] iterations`; default 12).
    #[arg(long = "mdgps-iterations", id = "mdgps_iterations", value_name = "N")]
    pub iterations: Option<usize>,
    /// Samples per condition per iteration (`[gps] samples`; default 5).
    #[arg(long = "samples", id = "mdgps_samples", value_name = "N")]
    pub samples: Option<usize>,
    /// Adam steps per S-step (`[mdgps] sstep_iterations`; default 4000).
    #[arg(long, value_name = "N")]
    pub sstep_iterations: Option<usize>,
    /// Evaluation episodes of the network per position (`[mdgps] eval_episodes`; default
    /// 10).
    #[arg(long = "eval-episodes", id = "mdgps_eval_episodes", value_name = "N")]
    pub eval_episodes: Option<usize>,
    /// Then train the same network by BC and by DAgger from the iLQG plans' controllers, and
    /// by NPG from scratch, each tested on the held-out positions up to --budget-factor times
    /// MDGPS's samples; prints <method>_heldout_success_rate: (at MDGPS's samples),
    /// samples_<method>: (to reach MDGPS's held-out success) and mdgps_vs_dagger_samples:
    /// last (the expert's planning rollouts counted).
    #[arg(long = "compare", id = "mdgps_compare")]
    pub compare: bool,
    /// The comparison runs each method up to this many times MDGPS's samples
    /// (`[mdgps_compare] budget_factor`; default 4).
    #[arg(long, value_name = "K")]
    pub budget_factor: Option<usize>,
}

impl MdgpsArgs {
    /// Applies the flags over the settings.
    pub fn apply(
        &self,
        gps: &mut GpsSettings,
        mdgps: &mut MdgpsSettings,
        compare: &mut MdgpsCompareSettings,
    ) {
        if let Some(n) = self.iterations {
            mdgps.iterations = n;
        }
        if let Some(n) = self.samples {
            gps.samples = n;
        }
        if let Some(n) = self.sstep_iterations {
            mdgps.sstep_iterations = n;
        }
        if let Some(n) = self.eval_episodes {
            mdgps.eval_episodes = n;
        }
        if let Some(k) = self.budget_factor {
            compare.budget_factor = k;
        }
    }
}

/// Runs `mdgps` on every condition of `task` into `run`: `metrics.jsonl` (one line per
/// iteration), `policy.safetensors` (the network, for `eval --checkpoint` and `--video`),
/// `controllers.json` (the last local controller of each condition), `success.svg`/`.png`
/// (the network's success against samples, training and held-out positions),
/// `summary.json`. Prints `samples:`, `heldout_success_rate:` (when the task has held-out
/// positions) and `success_rate:` (the network alone on the training positions). Ctrl-C
/// stops after the current iteration and keeps what is done. With `run.compare`, then
/// [`mdgps::compare`] into `compare.json` and `compare.svg`/`.png`, printing
/// `mdgps_vs_dagger_samples:` last.
///
/// Errors: the settings', the learner's, the experts' plans', the files'.
pub fn run_mdgps<T: PlanningTask>(task: &T, run: &RunDir, config: &PlanningConfig) -> Result<()> {
    let (seed, gps, settings) = (config.run.seed, &config.gps, &config.mdgps);
    super::install_interrupt_handler();
    let name = task.name();
    let bar = progress_bar(settings.iterations as u64, "MDGPS");
    let state = run.file("state");
    let result = mdgps::train(task, gps, settings, seed, Some(&state), |history| {
        let it = history.last().expect("called after an iteration");
        bar.set_position(history.len() as u64);
        bar.set_message(format!(
            "samples {}: network {:.2}{}",
            it.samples,
            it.train.success_rate,
            it.heldout
                .as_ref()
                .map(|h| format!(", held out {:.2}", h.success_rate))
                .unwrap_or_default()
        ));
        // Every iteration on disk as it ends (a killed run keeps what it did).
        let _ = run.write_jsonl("metrics.jsonl", history);
        if super::interrupted() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })?;
    bar.finish_and_clear();
    if result.resumed_iterations > 0 {
        eprintln!(
            "resumed after {} saved iterations in {}",
            result.resumed_iterations,
            state.display()
        );
    }
    run.write_jsonl("metrics.jsonl", &result.history)?;
    let last = result.history.last();
    let samples = last.map_or(0, |l| l.samples);
    save_policy(
        &run.file("policy.safetensors"),
        &result.policy,
        Some(name),
        serde_json::json!({"algorithm": "mdgps", "samples": samples, "settings": settings}),
    )?;
    let controllers = result
        .controllers
        .iter()
        .map(controller_file)
        .collect::<Result<Vec<_>>>()?;
    run.write_json("controllers.json", &controllers)?;
    let success = last.map(|l| l.train.success_rate);
    let heldout = last.and_then(|l| l.heldout.as_ref().map(|h| h.success_rate));
    run.write_json(
        "summary.json",
        &serde_json::json!({
            "task": name,
            "command": "mdgps",
            "conditions": result.controllers.len(),
            "heldout_positions": settings.heldout,
            "iterations": result.history.len(),
            "samples": samples,
            "success_rate": success,
            "heldout_success_rate": heldout,
            "final_distances": result.final_distances,
            "interrupted": result.stopped,
        }),
    )?;
    let train_points: Vec<(f64, f64)> = result
        .history
        .iter()
        .map(|it| (it.samples as f64, it.train.success_rate))
        .collect();
    let heldout_points = heldout_points(&result.history);
    let mut series = vec![Series {
        label: "training positions",
        points: &train_points,
    }];
    if !heldout_points.is_empty() {
        series.push(Series {
            label: "held-out positions",
            points: &heldout_points,
        });
    }
    line_plot(
        &run.file("success"),
        &format!("{name}: MDGPS network"),
        "samples",
        "success rate",
        &series,
    )?;
    if let Some(l) = last {
        for c in &l.conditions {
            println!(
                "condition_{}: samples cost {:.3}, controller expected {:.3}, network \
                 expected {:.3}",
                c.condition, c.mean_cost, c.expected_cost, c.policy_expected_cost
            );
        }
    }
    let fmt = |d: Option<f64>| d.map_or("none".to_string(), |d| format!("{d:.4}"));
    for d in &result.final_distances {
        println!(
            "final_distance_{}: controller {}, network {}",
            d.condition,
            fmt(d.controller),
            fmt(d.network)
        );
    }
    let mean = |f: fn(&mdgps::FinalDistance) -> Option<f64>| {
        let v: Option<Vec<f64>> = result.final_distances.iter().map(f).collect();
        v.filter(|v| !v.is_empty())
            .map(|v| v.iter().sum::<f64>() / v.len() as f64)
    };
    let (controllers_mean, network_mean) = (mean(|d| d.controller), mean(|d| d.network));
    println!("run: {}", run.path().display());
    println!("samples: {samples}");
    if let (Some(c), Some(n)) = (controllers_mean, network_mean) {
        println!("controllers_final_distance: {c:.4}");
        println!("network_final_distance: {n:.4}");
    }
    if let Some(h) = heldout {
        println!("heldout_success_rate: {h:.3}");
    }
    println!("success_rate: {:.3}", success.unwrap_or(0.0));
    if result.stopped {
        return Err(crate::cli::stopped(format!(
            "interrupted after iteration {} (saved in {}): rerun the same command with --out {} \
             to resume{}",
            result.history.len(),
            state.display(),
            run.path().display(),
            if config.run.compare {
                "; the comparison did not run"
            } else {
                ""
            }
        )));
    }
    if !config.run.compare {
        return Ok(());
    }
    run_mdgps_compare(task, run, config, &result)
}

/// The network's held-out success against the samples drawn, per iteration (none without
/// held-out positions).
fn heldout_points(history: &[mdgps::MdgpsIteration]) -> Vec<(f64, f64)> {
    history
        .iter()
        .filter_map(|it| {
            it.heldout
                .as_ref()
                .map(|h| (it.samples as f64, h.success_rate))
        })
        .collect()
}

/// `mdgps --compare` after the MDGPS run `result`: plans the experts, races BC, DAgger and
/// NPG, writes `compare.json` and `compare.svg`/`.png`, prints the figures.
fn run_mdgps_compare<T: PlanningTask>(
    task: &T,
    run: &RunDir,
    config: &PlanningConfig,
    result: &mdgps::MdgpsRun,
) -> Result<()> {
    let experts = super::planning::plan_experts(task, config)?;
    let budget =
        config.mdgps_compare.budget_factor * result.history.last().map_or(0, |l| l.samples);
    let bar = progress_bar(3 * budget as u64, "compare");
    let mut offset = 0;
    let mut last_method = "";
    let comparison: MdgpsComparison = mdgps::compare(
        task,
        &config.mdgps,
        &config.mdgps_compare,
        result,
        mdgps::Teacher {
            experts: &experts,
            ilqg: &config.ilqg,
        },
        config.run.seed,
        |p| {
            if p.method != last_method {
                if !last_method.is_empty() {
                    offset += budget as u64;
                }
                last_method = p.method;
            }
            bar.set_position(offset + p.samples as u64);
            bar.set_message(format!("{} held out {:.2}", p.method, p.heldout));
            if super::interrupted() {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        },
    )?;
    bar.finish_and_clear();
    run.write_json("compare.json", &comparison)?;
    let mdgps_curve = heldout_points(&result.history);
    let curves: Vec<(String, Vec<(f64, f64)>)> =
        std::iter::once(("mdgps".to_string(), mdgps_curve))
            .chain(comparison.methods.iter().map(|m| {
                (
                    m.method.to_string(),
                    m.curve.iter().map(|(s, h)| (*s as f64, *h)).collect(),
                )
            }))
            .collect();
    let series: Vec<Series<'_>> = curves
        .iter()
        .map(|(label, points)| Series { label, points })
        .collect();
    line_plot(
        &run.file("compare"),
        &format!("{}: held-out success of the network", task.name()),
        "samples (episodes simulated; the expert's plans not counted)",
        "held-out success rate",
        &series,
    )?;
    println!("mdgps_heldout_success_rate: {:.3}", comparison.target);
    println!("mdgps_samples: {}", comparison.mdgps_samples);
    println!(
        "expert_planning_rollouts: {} (iLQG on the true model, all training conditions; a lower \
         bound)",
        comparison.expert_planning_rollouts
    );
    println!(
        "expert_success_rate: {:.3} (training positions, under the reset noise)",
        comparison.expert_success_rate
    );
    for m in &comparison.methods {
        println!(
            "{}_heldout_success_rate: {:.3} (at {} samples; {:.3} at {}, training positions {:.3})",
            m.method,
            m.heldout_at_mdgps_samples,
            comparison.mdgps_samples,
            m.curve.last().map_or(0.0, |(_, h)| *h),
            m.samples,
            m.final_train_success
        );
    }
    for m in &comparison.methods {
        match m.samples_to_reach {
            Some(s) => println!("samples_{}: {s}", m.method),
            None => println!("samples_{}: >{}", m.method, m.samples),
        }
    }
    if let Some(r) = comparison.mdgps_vs_dagger_samples() {
        println!("mdgps_vs_dagger_samples: {r}");
    }
    if comparison.methods.len() < 3 {
        return Err(crate::cli::stopped(format!(
            "interrupted: the comparison's finished methods are saved in {}",
            run.path().display()
        )));
    }
    Ok(())
}

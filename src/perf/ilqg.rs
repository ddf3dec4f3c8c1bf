//! The iLQG benchmark problem: `../shared/peers/ilqr_numpy.py`'s, rebuilt on our solver so the
//! two are comparable. ADROIT relocate, T stages, tangent-space state; cost: quadratic
//! tracking of a goal posture (arm translated by (0.05, 0.05, −0.05), fingers at mid range,
//! zero velocity; object unweighted) with weights 100 on the 3 arm translations and 1 on the
//! other 27 hand dofs, 0.01 on their velocities, 1e-3 on `u − u_goal`; terminal 10×.

use super::{Figures, PerfError, peers};
use crate::control::cost::Term;
use crate::control::norm::Norm;
use crate::control::problem::{Problem, ProblemError};
use crate::sim::linearize::FnResidual;
use crate::sim::{Data, Model, mujoco_version};

/// The closure type of the benchmark's residuals.
pub type BenchResidual = FnResidual<Box<dyn Fn(&Model, &Data, &mut [f64]) + Sync>>;

/// Builds the benchmark problem on `model` (ADROIT relocate: nv = 36, nu = 30, the first 30
/// dofs the arm and hand) with `horizon` stages of `substeps` steps.
///
/// Errors: [`ProblemError`] if the model does not have at least 30 hinge/slide dofs first.
pub fn relocate_problem(
    model: &Model,
    horizon: usize,
    substeps: usize,
) -> Result<Problem<'_, BenchResidual, BenchResidual>, ProblemError> {
    let nu = model.nu();
    let hand = 30.min(model.nv());
    let mut data = Data::new(model)?;
    data.forward(model)?;
    let x0 = data.state();
    let mut goal = x0.qpos.clone();
    for j in 6..hand {
        if let Some((lo, hi)) = model.joint_range(j)? {
            goal[model.joint_qpos_address(j)?] = 0.5 * (lo + hi);
        }
    }
    for (i, d) in [0.05, 0.05, -0.05].iter().enumerate() {
        goal[i] += d;
    }
    let mut u_goal = vec![0.0; nu];
    let mut u_mid = vec![0.0; nu];
    for (j, ug) in u_goal.iter_mut().enumerate() {
        let range = model.ctrl_range(j)?.unwrap_or((-1.0, 1.0));
        u_mid[j] = 0.5 * (range.0 + range.1);
        if let Some(joint) = model.actuator_joint(j)? {
            *ug = goal[model.joint_qpos_address(joint)?].clamp(range.0, range.1);
        }
    }
    let weights: Vec<f64> = (0..hand).map(|i| if i < 3 { 100.0 } else { 1.0 }).collect();
    let make = |scale: f64, with_ctrl: bool| -> BenchResidual {
        let (goal, u_goal, weights) = (goal.clone(), u_goal.clone(), weights.clone());
        let dim = 2 * hand + if with_ctrl { nu } else { 0 };
        FnResidual::kinematic(
            dim,
            Box::new(move |_: &Model, d: &Data, r: &mut [f64]| {
                let (q, v) = (d.qpos(), d.qvel());
                for i in 0..hand {
                    r[i] = (scale * weights[i]).sqrt() * (q[i] - goal[i]);
                    r[hand + i] = (scale * 0.01).sqrt() * v[i];
                }
                if with_ctrl {
                    for (j, u) in d.ctrl().iter().enumerate() {
                        r[2 * hand + j] = 1e-3f64.sqrt() * (u - u_goal[j]);
                    }
                }
            }),
        )
    };
    let dim_running = 2 * hand + nu;
    Problem::new(
        model,
        vec![Term::new("tracking", dim_running, Norm::Quadratic, 1.0)],
        make(1.0, true),
        vec![Term::new("tracking", 2 * hand, Norm::Quadratic, 1.0)],
        make(10.0, false),
        horizon,
        substeps,
        x0,
        (0..horizon).flat_map(|_| u_mid.iter().copied()).collect(),
    )
}

/// Median seconds of each phase over `iterations` iLQG iterations (after one warm-up).
#[derive(Debug, Clone, Copy)]
pub struct IterationTimes {
    /// Finite differences.
    pub fd: f64,
    /// Backward pass(es) after the finite differences.
    pub backward: f64,
    /// Thread time of the backward pass while the finite differences ran (inside `fd`).
    pub backward_overlapped: f64,
    /// Line search.
    pub line_search: f64,
    /// Whole iteration.
    pub total: f64,
}

/// Runs `iterations + 1` iterations and returns the median phase times.
pub fn time_iterations(
    problem: Problem<'_, BenchResidual, BenchResidual>,
    settings: crate::control::ilqg::IlqgSettings,
    iterations: usize,
) -> Result<IterationTimes, crate::control::ilqg::IlqgError> {
    let mut solver = crate::control::ilqg::Ilqg::new(problem, settings)?;
    solver.iterate()?;
    let mut fd = Vec::new();
    let mut bw = Vec::new();
    let mut overlapped = Vec::new();
    let mut ls = Vec::new();
    let mut total = Vec::new();
    for _ in 0..iterations {
        let start = std::time::Instant::now();
        let stop = solver.iterate()?;
        total.push(start.elapsed().as_secs_f64());
        if let Some(s) = solver.stats().last() {
            fd.push(s.time_fd);
            bw.push(s.time_backward);
            overlapped.push(s.time_backward_overlapped);
            ls.push(s.time_line_search);
        }
        if stop.is_some() {
            break;
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    Ok(IterationTimes {
        fd: median(&mut fd),
        backward: median(&mut bw),
        backward_overlapped: median(&mut overlapped),
        line_search: median(&mut ls),
        total: median(&mut total),
    })
}

/// Options of `bench ilqg`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Stages.
    #[arg(long, default_value_t = 50)]
    pub knots: usize,
    /// Iterations timed per round (the median of a round is its time).
    #[arg(long, default_value_t = 5)]
    pub iterations: usize,
    /// Interleaved rounds of ours and the peer's at one substep (the best of each is
    /// compared).
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// The peers (their Python, their scripts).
    #[command(flatten)]
    pub peers: super::peers::PeerArgs,
}

/// Runs `bench ilqg` (see [`Args`]).
///
/// Errors: the relocate model's (not fetched), the simulator's and the solver's; a peer that
/// fails is a note.
pub fn run(args: &Args) -> Result<Figures, PerfError> {
    use crate::control::ilqg::{IlqgSettings, LineSearch};
    let Args {
        knots,
        iterations,
        rounds,
        threads,
        ..
    } = *args;
    let (python, peers) = (args.peers.python.as_ref(), args.peers.dir.as_path());
    let mut out = Figures::new();
    let model = Model::from_xml_path(crate::models::adroit_path("relocate")?)?;
    let (threads, pool) = super::peers::pool(threads)?;
    let s = model.sizes();
    out.line(format!("mujoco_version: {}", mujoco_version()));
    out.line(format!("threads: {threads}"));
    let step = super::compare_step(&model, 3000, 2)?;
    let step_time = 1.0 / step.raw_steps_per_s;
    out.line(format!("raw_steps_per_s: {:.0}", step.raw_steps_per_s));
    let settings = IlqgSettings {
        max_iterations: iterations + 1,
        // One rollout per thread, in parallel.
        line_search: LineSearch::Parallel { steps: threads },
        tolerance_cost: 0.0,
        tolerance_gradient: 0.0,
        ..IlqgSettings::default()
    };
    let time = |substeps: usize| -> Result<IterationTimes, PerfError> {
        pool.install(|| {
            let problem = relocate_problem(&model, knots, substeps)?;
            Ok(time_iterations(problem, settings, iterations)?)
        })
    };
    let python = peers::python(python);
    let script = peers.join("ilqr_numpy.py");
    let knots_arg = knots.to_string();
    // Rounds at one substep: ours, then the peer's (one process, its own median over 5
    // repetitions); the best round of each is kept.
    let mut best: Option<IterationTimes> = None;
    let mut peer_best: Option<f64> = None;
    let mut peer_error = None;
    let mut ratios = Vec::new();
    for _ in 0..rounds.max(1) {
        let ours = time(1)?;
        if best.is_none_or(|b| ours.total < b.total) {
            best = Some(ours);
        }
        let peer = peers::run(
            &python,
            &script,
            &["--what", "iteration", "--T", &knots_arg],
        );
        match peer {
            Ok(Some(ms)) => {
                ratios.push(ms / (1e3 * ours.total));
                peer_best = Some(peer_best.map_or(ms, |b| b.min(ms)));
            }
            Ok(None) => {}
            Err(e) => peer_error = Some(e),
        }
    }
    let k5 = time(5)?;
    for (substeps, times) in [(1usize, best.expect("at least one round")), (5, k5)] {
        let suffix = format!("T{knots}_k{substeps}");
        let fd_steps = knots * (1 + s.nu + s.na + 2 * s.nv) * substeps;
        let ls_steps = threads * knots * substeps;
        let ideal = (fd_steps + ls_steps) as f64 * step_time / threads as f64;
        out.line(format!("ilqg_fd_ms_{suffix}: {:.2}", 1e3 * times.fd));
        out.line(format!(
            "ilqg_backward_ms_{suffix}: {:.2}",
            1e3 * times.backward
        ));
        out.line(format!(
            "ilqg_backward_overlapped_ms_{suffix}: {:.2}",
            1e3 * times.backward_overlapped
        ));
        out.line(format!(
            "ilqg_line_search_ms_{suffix}: {:.2}",
            1e3 * times.line_search
        ));
        out.line(format!(
            "ilqg_iteration_ms_{suffix}: {:.2}",
            1e3 * times.total
        ));
        out.line(format!("ilqg_ideal_ms_{suffix}: {:.2}", 1e3 * ideal));
        if substeps == 1 {
            out.line(format!("ilqg_vs_ideal: {:.3}", ideal / times.total));
        } else {
            out.line(format!(
                "ilqg_vs_ideal_{suffix}: {:.3}",
                ideal / times.total
            ));
        }
    }
    match (peer_best, peer_error) {
        (Some(ms), _) => {
            let ours = best.expect("at least one round").total;
            out.line(format!("numpy_iteration_ms_T{knots}: {ms:.2}"));
            let rounds: Vec<String> = ratios.iter().map(|r| format!("{r:.3}")).collect();
            out.line(format!("ilqg_vs_numpy_rounds: {}", rounds.join(" ")));
            out.line(format!("ilqg_vs_numpy: {:.3}", ms / (1e3 * ours)));
        }
        (None, None) => out.line(
            "ilqg_vs_numpy: skipped (run `bash ../shared/peers/setup.sh` to set up the peers)",
        ),
        (None, Some(e)) => out.line(format!("ilqg_vs_numpy: skipped ({e})")),
    }
    Ok(out)
}

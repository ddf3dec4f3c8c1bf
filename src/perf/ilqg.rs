//! The iLQG benchmark problem: `../shared/peers/ilqr_numpy.py`'s, rebuilt on our solver so the
//! two are comparable. ADROIT relocate, T stages, tangent-space state; cost: quadratic
//! tracking of a goal posture (arm translated by (0.05, 0.05, −0.05), fingers at mid range,
//! zero velocity; object unweighted) with weights 100 on the 3 arm translations and 1 on the
//! other 27 hand dofs, 0.01 on their velocities, 1e-3 on `u − u_goal`; terminal 10×.

use crate::control::cost::Term;
use crate::control::norm::Norm;
use crate::control::problem::{Problem, ProblemError};
use crate::sim::linearize::FnResidual;
use crate::sim::{Data, Model};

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

//! iLQG against closed-form LQR, and swing-ups that must respect the torque limits.
mod common;

use apprentice::control::cost::Term;
use apprentice::control::ilqg::{Ilqg, IlqgSettings, IlqgStatus, LineSearch};
use apprentice::control::norm::Norm;
use apprentice::control::problem::Problem;
use apprentice::control::tvlg::{ControllerError, LinearGaussianController, smooth_noise};
use apprentice::sim::linearize::FnResidual;
use apprentice::sim::{Data, Model};
use common::{DAMPED_SLIDER, project_model};

#[test]
fn one_iteration_on_a_linear_quadratic_problem_is_the_lqr_solution() {
    let model = Model::from_xml_str(DAMPED_SLIDER).unwrap();
    let (h, m, b) = (0.01, 2.0, 0.5);
    let den = m + h * b;
    let a_mat = [[1.0, h * m / den], [0.0, m / den]];
    let b_mat = [h * h / den, h / den];
    let (wq, wv, wu, wt) = (3.0f64, 0.5f64, 0.2f64, 50.0f64);
    let horizon = 60;

    let running = FnResidual::new(3, move |_: &Model, d: &Data, r: &mut [f64]| {
        r[0] = wq.sqrt() * d.qpos()[0];
        r[1] = wv.sqrt() * d.qvel()[0];
        r[2] = wu.sqrt() * d.ctrl()[0];
    });
    let terminal = FnResidual::new(2, move |_: &Model, d: &Data, r: &mut [f64]| {
        r[0] = wt.sqrt() * d.qpos()[0];
        r[1] = wt.sqrt() * d.qvel()[0];
    });
    let mut data = Data::new(&model).unwrap();
    data.qpos_mut()[0] = 0.8;
    data.qvel_mut()[0] = -0.3;
    let x0 = data.state();
    let problem = Problem::new(
        &model,
        vec![Term::new("state_and_effort", 3, Norm::Quadratic, 1.0)],
        running,
        vec![Term::new("final", 2, Norm::Quadratic, 1.0)],
        terminal,
        horizon,
        1,
        x0,
        vec![],
    )
    .unwrap();
    // The dynamics are exactly linear, so a large FD step has no truncation error and less
    // rounding error.
    let settings = IlqgSettings {
        max_iterations: 1,
        regularization_initial: 0.0,
        fd_eps: 1e-3,
        ..IlqgSettings::default()
    };
    let mut solver = Ilqg::new(problem, settings).unwrap();
    solver.solve().unwrap();

    // Closed-form finite-horizon LQR.
    let mut p = [[wt, 0.0], [0.0, wt]];
    let mut gains = vec![[0.0; 2]; horizon];
    for t in (0..horizon).rev() {
        let pb = [
            p[0][0] * b_mat[0] + p[0][1] * b_mat[1],
            p[1][0] * b_mat[0] + p[1][1] * b_mat[1],
        ];
        let s = wu + b_mat[0] * pb[0] + b_mat[1] * pb[1];
        // BᵀPA
        let bpa = [
            pb[0] * a_mat[0][0] + pb[1] * a_mat[1][0],
            pb[0] * a_mat[0][1] + pb[1] * a_mat[1][1],
        ];
        let k = [-bpa[0] / s, -bpa[1] / s];
        gains[t] = k;
        // P = Q + AᵀPA + AᵀPB K  (= Q + AᵀPA − (BᵀPA)ᵀ(BᵀPA)/s)
        let mut pa = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                pa[i][j] = (0..2).map(|l| p[i][l] * a_mat[l][j]).sum();
            }
        }
        let mut next = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                let apa: f64 = (0..2).map(|l| a_mat[l][i] * pa[l][j]).sum();
                next[i][j] = apa - bpa[i] * bpa[j] / s;
            }
        }
        next[0][0] += wq;
        next[1][1] += wv;
        p = next;
    }
    let x0 = [0.8, -0.3];
    let optimal = 0.5
        * (x0[0] * (p[0][0] * x0[0] + p[0][1] * x0[1])
            + x0[1] * (p[1][0] * x0[0] + p[1][1] * x0[1]));

    let ours = solver.gains();
    for t in 0..horizon {
        for c in 0..2 {
            let diff = (ours[t * 2 + c] - gains[t][c]).abs();
            assert!(
                diff < 1e-8 * (1.0 + gains[t][c].abs()),
                "K[{t}][{c}]: {} vs {}",
                ours[t * 2 + c],
                gains[t][c]
            );
        }
    }
    let cost = solver.nominal().cost;
    assert!(
        (cost - optimal).abs() < 1e-8 * optimal,
        "cost {cost} vs closed form {optimal}"
    );
}

fn wrap(angle: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    (angle + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI
}

/// The result of a pendulum swing-up solve.
struct SwingUp {
    status: IlqgStatus,
    theta: f64,
    omega: f64,
    ctrls: Vec<f64>,
    costs: Vec<f64>,
    limit: (f64, f64),
    controller: LinearGaussianController,
    final_qpos: Vec<f64>,
}

/// Pendulum swing-up: θ = 0 hangs down, π is upright. Running residual (1 + cos θ, sin θ, θ̇,
/// u), terminal (1 + cos θ, sin θ, θ̇).
fn swing_up(settings: IlqgSettings) -> SwingUp {
    let model = project_model("pendulum");
    let limit = model.ctrl_range(0).unwrap().unwrap();
    assert!(limit.1 < 1.0 * 9.81 * 0.5, "the limit must be below m·g·l");
    let running = FnResidual::new(4, |_: &Model, d: &Data, r: &mut [f64]| {
        let th = d.qpos()[0];
        r[0] = 1.0 + th.cos();
        r[1] = th.sin();
        r[2] = d.qvel()[0];
        r[3] = d.ctrl()[0];
    });
    let terminal = FnResidual::new(3, |_: &Model, d: &Data, r: &mut [f64]| {
        let th = d.qpos()[0];
        r[0] = 1.0 + th.cos();
        r[1] = th.sin();
        r[2] = d.qvel()[0];
    });
    let data = Data::new(&model).unwrap();
    let horizon = 400;
    let problem = Problem::new(
        &model,
        vec![
            Term::new("upright", 2, Norm::Quadratic, 0.5),
            Term::new("velocity", 1, Norm::Quadratic, 0.001),
            Term::new("effort", 1, Norm::Quadratic, 0.01),
        ],
        running,
        vec![
            Term::new("upright", 2, Norm::Quadratic, 200.0),
            Term::new("velocity", 1, Norm::Quadratic, 20.0),
        ],
        terminal,
        horizon,
        1,
        data.state(),
        // Hanging still is a stationary point of the cost: start from a small push.
        vec![0.3; horizon],
    )
    .unwrap();
    let mut solver = Ilqg::new(problem, settings).unwrap();
    let outcome = solver.solve().unwrap();
    let last = &solver.nominal().states[horizon];
    eprintln!("{outcome:?}: θ = {}, θ̇ = {}", last.qpos[0], last.qvel[0]);
    SwingUp {
        status: outcome.status,
        theta: last.qpos[0],
        omega: last.qvel[0],
        ctrls: solver.nominal().ctrls.clone(),
        costs: solver.stats().iter().map(|s| s.cost).collect(),
        limit,
        controller: LinearGaussianController::from_ilqg(&solver, 1.0).unwrap(),
        final_qpos: last.qpos.clone(),
    }
}

#[test]
fn pendulum_swings_up_within_the_torque_limit() {
    let r = swing_up(IlqgSettings {
        max_iterations: 200,
        ..IlqgSettings::default()
    });
    assert!(
        wrap(r.theta - std::f64::consts::PI).abs() < 0.05,
        "not upright: θ = {}",
        r.theta
    );
    assert!(r.omega.abs() < 0.1, "still moving: θ̇ = {}", r.omega);
    assert!(r.ctrls.iter().all(|u| (r.limit.0..=r.limit.1).contains(u)));
    // It had to pump: the torque saturates somewhere.
    assert!(r.ctrls.iter().any(|u| (u.abs() - r.limit.1).abs() < 1e-9));
    assert_ne!(r.status, IlqgStatus::BackwardFailed);
}

#[test]
fn armijo_line_search_also_solves_the_swing_up() {
    let r = swing_up(IlqgSettings {
        max_iterations: 300,
        line_search: LineSearch::Armijo {
            factor: 0.5,
            armijo: 0.1,
        },
        ..IlqgSettings::default()
    });
    assert!(wrap(r.theta - std::f64::consts::PI).abs() < 0.05);
    assert!(r.omega.abs() < 0.1);
    assert!(
        r.costs.windows(2).all(|w| w[1] <= w[0]),
        "costs must not increase"
    );
}

#[test]
fn the_linear_gaussian_controller_reproduces_the_plan_and_round_trips() {
    let r = swing_up(IlqgSettings {
        max_iterations: 60,
        ..IlqgSettings::default()
    });
    let c = &r.controller;
    let model = project_model("pendulum");
    // Deterministic execution from x0 follows the nominal exactly.
    let mut data = Data::new(&model).unwrap();
    let mut u = [0.0];
    for t in 0..c.horizon {
        c.act(&model, t, data.qpos(), data.qvel(), data.act(), &mut u)
            .unwrap();
        assert_eq!(u[0], r.ctrls[t], "knot {t}");
        data.control_step(&model, &u, c.substeps).unwrap();
    }
    assert_eq!(data.qpos(), &r.final_qpos[..]);

    // Its affine form for GPS (x̄ = 0, u = K x + k, Σ in full): the same actions along the
    // plan, the same covariance, and a file of that form round-trips too.
    let g = c.to_affine().unwrap();
    assert!(matches!(
        g.covariance,
        apprentice::control::tvlg::Covariance::Full { .. }
    ));
    let mut data = Data::new(&model).unwrap();
    for t in 0..c.horizon {
        let mut u = [0.0];
        g.act(&model, t, data.qpos(), data.qvel(), data.act(), &mut u)
            .unwrap();
        assert!(
            (u[0] - r.ctrls[t]).abs() < 1e-9,
            "knot {t}: {} against {}",
            u[0],
            r.ctrls[t]
        );
        assert!((g.covariance(t)[0] - c.covariance(t)[0]).abs() < 1e-15);
        data.control_step(&model, &[r.ctrls[t]], c.substeps)
            .unwrap();
    }
    assert!(
        g.act(&model, 0, &[0.0, 1.0], &[0.0], &[], &mut [0.0])
            .is_err(),
        "a state of the wrong length"
    );
    // In the affine form the action is exactly K x + k + L ε (L the Cholesky factor of Σ),
    // as nalgebra computes it: guided policy search's samples did not move a bit.
    let factors = g.noise_factors().unwrap();
    for (t, (q, e)) in [(3, (0.7, 0.4)), (50, (-2.1, -1.3)), (99, (3.3, 2.2))] {
        let (q, v, eps) = ([q], [0.5 * q], [e]);
        let mut u = [0.0];
        g.sample_with(&factors, &model, t, &q, &v, &[], &eps, &mut u)
            .unwrap();
        let t = t.min(g.horizon - 1);
        let x = nalgebra::DVector::from_row_slice(&[q[0], v[0]]);
        let l = g.covariance_matrix(t).cholesky().unwrap().l();
        let expected = g.gain_matrix(t) * x
            + g.affine_bias(t).unwrap()
            + l * nalgebra::DVector::from_row_slice(&eps);
        let (lo, hi) = (c.lower[0].unwrap(), c.upper[0].unwrap());
        assert_eq!(u[0], expected[0].clamp(lo, hi), "knot {t}");
    }
    let dir = std::env::temp_dir().join(format!("apprentice-affine-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    g.save(dir.join("affine.json")).unwrap();
    assert_eq!(
        LinearGaussianController::load(dir.join("affine.json")).unwrap(),
        g
    );
    std::fs::remove_dir_all(&dir).ok();

    // Save / load round trip, and corrupt files are errors.
    let dir = std::env::temp_dir().join(format!("apprentice-tvlg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("controller.json");
    c.save(&path).unwrap();
    let loaded = LinearGaussianController::load(&path).unwrap();
    assert_eq!(&loaded, c);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, &text[..text.len() / 2]).unwrap();
    assert!(matches!(
        LinearGaussianController::load(&path),
        Err(ControllerError::Parse { .. })
    ));
    let mut broken = c.clone();
    broken.gains.pop();
    broken.save(&path).unwrap();
    assert!(matches!(
        LinearGaussianController::load(&path),
        Err(ControllerError::Dimension(_))
    ));
    assert!(matches!(
        LinearGaussianController::load(dir.join("missing.json")),
        Err(ControllerError::Io { .. })
    ));
    std::fs::remove_dir_all(&dir).ok();
    // The controller refuses another model.
    assert!(c.check_model(&project_model("cartpole")).is_err());
}

#[test]
fn samples_have_the_controller_covariance_and_smoothing_keeps_unit_variance() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    let r = swing_up(IlqgSettings {
        max_iterations: 40,
        ..IlqgSettings::default()
    });
    let mut c = r.controller.clone();
    // Widen the bounds so that clamping does not bias the samples.
    c.lower = vec![None];
    c.upper = vec![None];
    let model = project_model("pendulum");
    let t = 10;
    let (q, v) = (c.qpos[t..t + 1].to_vec(), c.qvel[t..t + 1].to_vec());
    let mut mean = [0.0];
    c.act(&model, t, &q, &v, &[], &mut mean).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let n = 20_000;
    let mut var = 0.0;
    let mut u = [0.0];
    for _ in 0..n {
        let eps: f64 = StandardNormal.sample(&mut rng);
        c.sample(&model, t, &q, &v, &[], &[eps], &mut u).unwrap();
        var += (u[0] - mean[0]).powi(2);
    }
    var /= n as f64;
    let expected = c.covariance(t)[0];
    assert!((var / expected - 1.0).abs() < 0.05, "{var} vs {expected}");

    let steps = 5000;
    let mut noise: Vec<f64> = (0..steps * 2)
        .map(|_| StandardNormal.sample(&mut rng))
        .collect();
    smooth_noise(&mut noise, steps, 2, 2.0);
    let col0: Vec<f64> = (0..steps).map(|t| noise[t * 2]).collect();
    let var0 = col0.iter().map(|x| x * x).sum::<f64>() / steps as f64;
    let lag1 = col0.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (steps - 1) as f64;
    assert!((var0 - 1.0).abs() < 0.1, "variance {var0}");
    assert!(
        lag1 / var0 > 0.8,
        "smoothed noise should be correlated in time: {lag1}"
    );
}

#[test]
fn cartpole_swings_up() {
    use apprentice::task::PlanningTask;
    use apprentice::task::cartpole::Cartpole;
    let mut task = Cartpole::new(project_model("cartpole")).unwrap();
    let result = apprentice::task::plan(
        &mut task,
        IlqgSettings {
            max_iterations: 300,
            ..IlqgSettings::default()
        },
        1.0,
    )
    .unwrap();
    let last = result.states.last().unwrap();
    eprintln!(
        "{:?}: x = {:?}, v = {:?}",
        result.outcome, last.qpos, last.qvel
    );
    assert!(task.success(last), "{:?}", result.measures);
    assert!(wrap(last.qpos[1] - std::f64::consts::PI).abs() < 0.05);
    assert!(last.qvel[1].abs() < 0.1 && last.qvel[0].abs() < 0.1);
    assert!(result.ctrls.iter().all(|u| (-1.0..=1.0).contains(u)));
}

#[test]
fn backward_pass_alongside_the_finite_differences_gives_the_sequential_numbers() {
    // The first backward pass of each iteration runs while the knots are being linearized,
    // on whichever thread is free; the sweep itself stays sequential, so one thread and two
    // give the same iterations bit for bit (ADROIT relocate, the benchmark's problem, short).
    let model = common::adroit_model("relocate");
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let problem = apprentice::perf::ilqg::relocate_problem(&model, 12, 1).unwrap();
            let settings = IlqgSettings {
                max_iterations: 3,
                line_search: LineSearch::Parallel { steps: 2 },
                tolerance_cost: 0.0,
                tolerance_gradient: 0.0,
                ..IlqgSettings::default()
            };
            let mut solver = Ilqg::new(problem, settings).unwrap();
            for _ in 0..3 {
                solver.iterate().unwrap();
            }
            let costs: Vec<f64> = solver.stats().iter().map(|s| s.cost).collect();
            (
                costs,
                solver.gains().to_vec(),
                solver.feedforward().to_vec(),
                solver.nominal().ctrls.clone(),
            )
        })
    };
    let one = run(1);
    let two = run(2);
    assert_eq!(one, two);
    assert_eq!(one.0.len(), 3);
    assert!(
        one.0[2] < one.0[0],
        "the iterations make progress: {:?}",
        one.0
    );
    assert!(one.1.iter().any(|k| k.abs() > 1e-6), "non-trivial gains");
}

#[test]
fn a_stopped_solve_keeps_the_best_plan_so_far() {
    use apprentice::task::PlanningTask;
    use apprentice::task::pendulum::Pendulum;
    use std::ops::ControlFlow;
    let mut task = Pendulum::new(project_model("pendulum")).unwrap();
    let settings = task.ilqg_settings();
    let plan = apprentice::task::plan_with_progress(&mut task, settings, 1.0, |_, s| {
        if s.iteration >= 3 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    assert_eq!(plan.outcome.status, IlqgStatus::Stopped);
    assert_eq!(plan.stats.len(), 3);
    assert_eq!(plan.outcome.cost, plan.stats[2].cost);
    assert!(plan.stats.windows(2).all(|w| w[1].cost <= w[0].cost));
}

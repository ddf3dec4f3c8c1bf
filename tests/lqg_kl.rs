//! The KL-constrained LQG step: it meets its KL target within 10 %, lowers the expected cost,
//! and as η grows it returns the reference controller.

use apprentice::control::dynamics::LinearGaussianDynamics;
use apprentice::control::lqg_kl::{
    LqgKlError, LqgKlSettings, QuadraticCost, add_limit_penalty, backward, expected_cost, forward,
    kl_divergence, step,
};
use apprentice::control::tvlg::{LinearGaussianController, Shape};
use nalgebra::{DMatrix, DVector};

const STEPS: usize = 20;

/// A double integrator (position, velocity; force), dt 0.1, small process noise, started at
/// position 1.
fn dynamics() -> LinearGaussianDynamics {
    let f = DMatrix::from_row_slice(2, 3, &[1.0, 0.1, 0.005, 0.0, 1.0, 0.1]);
    LinearGaussianDynamics::time_invariant(
        &f,
        &(DMatrix::identity(2, 2) * 1e-4),
        DVector::from_row_slice(&[1.0, 0.0]),
        DMatrix::identity(2, 2) * 0.01,
        STEPS,
    )
}

/// Position and velocity to zero, a small action cost; ten times heavier at the end.
fn cost() -> QuadraticCost {
    let h = |w: f64| DMatrix::from_diagonal(&DVector::from_row_slice(&[w, 0.1 * w, 0.01]));
    QuadraticCost {
        hessian: (0..STEPS)
            .map(|t| if t + 1 == STEPS { h(10.0) } else { h(1.0) })
            .collect(),
        gradient: vec![DVector::zeros(3); STEPS],
        constant: vec![0.0; STEPS],
    }
}

fn reference() -> LinearGaussianController {
    LinearGaussianController::zero(&Shape::unbounded(2, 1), STEPS, 1.0)
}

/// The affine controller `u ~ N(K x + k, Σ)` of the double integrator, the same at every step.
fn affine(steps: usize, gain: &[f64], bias: f64, cov: f64) -> LinearGaussianController {
    LinearGaussianController::affine(
        &Shape::unbounded(gain.len(), 1),
        &vec![DMatrix::from_row_slice(1, gain.len(), gain); steps],
        &vec![DVector::from_row_slice(&[bias]); steps],
        &vec![DMatrix::from_row_slice(1, 1, &[cov]); steps],
    )
    .unwrap()
}

#[test]
fn the_step_meets_its_kl_target_within_10_percent_and_lowers_the_cost() {
    let (d, c, p) = (dynamics(), cost(), reference());
    for target in [0.5, 2.0, 10.0] {
        let out = step(
            &d,
            &c,
            &p,
            &LqgKlSettings {
                kl_target: target,
                ..LqgKlSettings::default()
            },
        )
        .unwrap();
        assert!(out.status.is_converged(), "{target}: {:?}", out.status);
        assert!(
            (out.kl - target).abs() <= 0.1 * target,
            "target {target}: KL {} after {} passes (η {})",
            out.kl,
            out.iterations,
            out.eta
        );
        // The reported KL is the controller's.
        let kl = kl_divergence(&out.controller, &p, &d).unwrap();
        assert!((kl - out.kl).abs() < 1e-9);
        let (before, after) = (
            expected_cost(&p, &d, &c).unwrap(),
            expected_cost(&out.controller, &d, &c).unwrap(),
        );
        eprintln!(
            "target {target}: KL {:.3}, η {:.3e}, cost {before:.3} → {after:.3}",
            out.kl, out.eta
        );
        assert!(after < before, "target {target}: cost {before} → {after}");
    }
}

#[test]
fn as_eta_grows_the_step_returns_the_reference_controller() {
    let (d, c) = (dynamics(), cost());
    // A reference with some feedback, bias and its own covariance.
    let p = affine(STEPS, &[-0.5, -0.2], 0.1, 0.3);
    let mut previous = f64::INFINITY;
    for eta in [1.0, 1e2, 1e4, 1e6, 1e8] {
        let (new, used) = backward(&d, &c, &p, eta).unwrap();
        assert_eq!(used, eta);
        let kl = kl_divergence(&new, &p, &d).unwrap();
        assert!(kl <= previous + 1e-12, "η {eta}: KL {kl} after {previous}");
        previous = kl;
    }
    let (new, _) = backward(&d, &c, &p, 1e8).unwrap();
    for t in 0..STEPS {
        let gain = new.gain_matrix(t) - p.gain_matrix(t);
        assert!(gain.norm() < 1e-5, "gain {t}");
        let bias = new.affine_bias(t).unwrap() - p.affine_bias(t).unwrap();
        assert!(bias.norm() < 1e-5, "bias {t}");
        let cov = new.covariance_matrix(t) - p.covariance_matrix(t);
        assert!(cov.norm() < 1e-5, "cov {t}");
    }
    assert!(previous < 1e-8, "KL at η 1e8: {previous}");
}

#[test]
fn bad_input_is_an_error() {
    let (d, c, p) = (dynamics(), cost(), reference());
    let short = LinearGaussianController::zero(&Shape::unbounded(2, 1), STEPS - 1, 1.0);
    assert!(matches!(
        step(&d, &c, &short, &LqgKlSettings::default()),
        Err(LqgKlError::Dimension(_))
    ));
    let e = step(
        &d,
        &c,
        &p,
        &LqgKlSettings {
            kl_target: f64::NAN,
            ..LqgKlSettings::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("kl_target NaN"), "{e}");
    // A cost whose action block is NaN: no η repairs it.
    let mut bad = cost();
    bad.hessian[3][(2, 2)] = f64::NAN;
    assert!(matches!(
        step(&d, &bad, &p, &LqgKlSettings::default()),
        Err(LqgKlError::Diverged { .. })
    ));
}

#[test]
fn init_lqr_holds_the_start_with_about_its_variance_and_init_pd_servoes_to_it() {
    use apprentice::learn::gps::init::{InitLqrSettings, init_lqr, init_pd};
    let x0 = [0.3, -0.2, 0.0, 0.0, 5.0]; // two joints, their velocities, one other entry
    let shape = Shape::unbounded(5, 2);
    let c = init_lqr(&shape, &x0, 30, &InitLqrSettings::new(0.05)).unwrap();
    let u = |c: &LinearGaussianController, t: usize, x: &[f64]| {
        c.gain_matrix(t) * DVector::from_row_slice(x) + c.affine_bias(t).unwrap()
    };
    // At x0 the action is about zero, and the covariance ≈ init_var·I, slightly smaller.
    for t in 0..30 {
        let u = u(&c, t, &x0);
        assert!(u.norm() < 1e-9, "step {t}: u(x0) = {u}");
        for j in 0..2 {
            let v = c.covariance_matrix(t)[(j, j)];
            assert!(v > 0.9 && v <= 1.0, "step {t}: Σ[{j},{j}] = {v}");
        }
    }
    // Displaced from x0 it pushes back.
    assert!(u(&c, 0, &[0.8, -0.2, 0.0, 0.0, 5.0])[0] < 0.0);
    let pd = init_pd(&shape, &x0, 10, 10.0, 0.01, 10.0).unwrap();
    assert!(u(&pd, 0, &x0).norm() < 1e-12);
    assert_eq!(pd.covariance_matrix(0)[(1, 1)], 10.0);
    let three = Shape::unbounded(5, 3);
    assert!(
        init_pd(&three, &x0, 10, 10.0, 0.01, 10.0).is_err(),
        "dx < 2 du"
    );
    // A start state that is not the shape's is refused.
    assert!(init_pd(&Shape::unbounded(4, 2), &x0, 10, 10.0, 0.01, 10.0).is_err());
}

#[test]
fn the_step_size_rule() {
    use apprentice::control::lqg_kl::step_multiplier;
    // Actual as predicted: the model was right, grow (ratio I/(2·(I − I)) → clipped at 5).
    assert_eq!(step_multiplier(1.0, 1.0, 1.0, 0.01, 10.0), 5.0);
    // No actual improvement: ratio ½.
    assert!((step_multiplier(1.0, 1.0, 0.0, 0.01, 10.0) - 0.5).abs() < 1e-12);
    // Worse than before: shrink, at most ×0.1; never under the floor.
    assert!((step_multiplier(1.0, 1.0, -100.0, 0.01, 10.0) - 0.1).abs() < 1e-12);
    assert_eq!(step_multiplier(0.05, 1.0, -100.0, 0.01, 10.0), 0.01);
    assert_eq!(step_multiplier(4.0, 1.0, 1.0, 0.01, 10.0), 10.0);
}

#[test]
fn the_sample_cost_quadratization_reproduces_the_cost_at_the_samples() {
    use apprentice::control::lqg_kl::quadratize_samples;
    use apprentice::sim::linearize::{FdSettings, Linearization, Linearizer, Residual};
    use apprentice::sim::{Data, Model};
    use apprentice::task::PlanningTask;
    use apprentice::task::pendulum::Pendulum;
    let model = Model::from_xml_path(apprentice::models::path("pendulum")).unwrap();
    let task = Pendulum::new(model).unwrap();
    let problem = task.problem().unwrap();
    let steps = 15;
    // Two sampled trajectories under different constant torques.
    let (mut states, mut ctrls) = (Vec::new(), Vec::new());
    for torque in [0.5, -1.2] {
        let mut data = Data::new(problem.model).unwrap();
        data.restore_state(problem.model, &problem.initial_state)
            .unwrap();
        let (mut xs, mut us) = (Vec::new(), Vec::new());
        for _ in 0..steps {
            xs.push(data.state());
            us.push(torque);
            data.control_step(problem.model, &[torque], problem.substeps)
                .unwrap();
        }
        states.push(xs);
        ctrls.push(us);
    }
    let fd = FdSettings::default();
    let one = quadratize_samples(&problem, fd, &states[..1], &ctrls[..1]).unwrap();
    let both = quadratize_samples(&problem, fd, &states, &ctrls).unwrap();
    // The cost of sample 0 at its own points, from the residuals.
    let mut lin = Linearizer::new(problem.model, fd).unwrap();
    let mut running = Linearization::new(problem.model, problem.running_residual.dim());
    for t in 0..steps {
        let x = &states[0][t];
        let z = DVector::from_iterator(
            3,
            x.qpos.iter().chain(&x.qvel).copied().chain([ctrls[0][t]]),
        );
        lin.linearize(
            problem.model,
            x,
            &ctrls[0][t..t + 1],
            &problem.running_residual,
            &mut running,
        )
        .unwrap();
        let mut cost = problem.running.value(&running.residual);
        if t + 1 == steps {
            let mut terminal = Linearization::new(problem.model, problem.terminal_residual.dim());
            lin.linearize(
                problem.model,
                x,
                &ctrls[0][t..t + 1],
                &problem.terminal_residual,
                &mut terminal,
            )
            .unwrap();
            cost += problem.terminal.value(&terminal.residual);
        }
        let q = one.constant[t] + one.gradient[t].dot(&z) + 0.5 * z.dot(&(&one.hessian[t] * &z));
        assert!(
            (q - cost).abs() < 1e-9 * cost.abs().max(1.0),
            "step {t}: {q} against {cost}"
        );
        let h = &one.hessian[t];
        assert!((h - h.transpose()).norm() < 1e-12, "symmetric");
        assert!(
            h.clone().symmetric_eigenvalues().min() > -1e-9,
            "Gauss-Newton: PSD"
        );
    }
    // Averaging: the mean of the two single-sample quadratics.
    let other = quadratize_samples(&problem, fd, &states[1..], &ctrls[1..]).unwrap();
    for t in 0..steps {
        let mean = (&one.hessian[t] + &other.hessian[t]) * 0.5;
        assert!((&both.hessian[t] - mean).norm() < 1e-12);
        assert!((both.constant[t] - 0.5 * (one.constant[t] + other.constant[t])).abs() < 1e-9);
    }
    // Ragged samples are refused.
    assert!(quadratize_samples(&problem, fd, &states, &ctrls[..1]).is_err());
}

/// An unstable system (x' = 1.3 x per step on both coordinates, 100 steps) under a weak,
/// nearly deterministic reference controller (K̄ = −[2, 1], Σ̄ = 1e-6) whose closed loop is
/// unstable too (spectral radius 1.26): the fitted dynamics of samples that fall, as the
/// walker's on MuJoCo 4.0.1. Written with the penalty −log p̄(u|x) in absolute coordinates,
/// K̄ᵀΣ̄⁻¹K̄ enters Q_xx and cancels in V_xx; the rounding left over, grown by 1.58× a step
/// through the closed loop, broke Q_uu's definiteness at every η the target needs, the pass
/// raised η until it held, and the search ended `KlTooLow` (on the walker no η up to 1e16
/// held). Relative to the reference the large-η limit is exact, and the step goes through.
#[test]
fn a_reference_whose_closed_loop_is_unstable_still_steps() {
    const T: usize = 100;
    let f = DMatrix::from_row_slice(2, 3, &[1.3, 0.1, 0.0, 0.0, 1.3, 0.1]);
    let d = LinearGaussianDynamics::time_invariant(
        &f,
        &(DMatrix::identity(2, 2) * 1e-6),
        DVector::from_row_slice(&[0.1, 0.0]),
        DMatrix::identity(2, 2) * 1e-4,
        T,
    );
    let gain = DMatrix::from_row_slice(1, 2, &[-2.0, -1.0]);
    let closed = f.view((0, 0), (2, 2)) + f.view((0, 2), (2, 1)) * &gain;
    let radius = closed
        .complex_eigenvalues()
        .iter()
        .map(|e| e.norm())
        .fold(0.0, f64::max);
    assert!(
        radius > 1.2,
        "the reference's closed loop has radius {radius}"
    );
    let reference = affine(T, &[-2.0, -1.0], 0.01, 1e-6);
    let c = QuadraticCost {
        hessian: vec![DMatrix::from_diagonal(&DVector::from_row_slice(&[1.0, 0.1, 0.01])); T],
        gradient: vec![DVector::zeros(3); T],
        constant: vec![0.0; T],
    };
    // At a large η the step is the reference itself.
    let (back, eta) = backward(&d, &c, &reference, 1e15).unwrap();
    assert_eq!(eta, 1e15, "η was raised: a Q_uu failed");
    for t in 0..T {
        let k = back.gain_matrix(t);
        assert!((&k - &gain).amax() < 0.02, "step {t}: {k}");
        let v = back.covariance_matrix(t)[(0, 0)];
        assert!((v / 1e-6 - 1.0).abs() < 0.02, "step {t}");
    }
    // And the dual search meets a KL target, lowering the expected cost.
    let out = step(
        &d,
        &c,
        &reference,
        &LqgKlSettings {
            kl_target: 50.0,
            ..LqgKlSettings::default()
        },
    )
    .unwrap();
    assert!(out.status.is_converged(), "{:?}", out.status);
    assert!((out.kl - 50.0).abs() <= 5.0, "KL {}", out.kl);
    let (before, after) = (
        expected_cost(&reference, &d, &c).unwrap(),
        expected_cost(&out.controller, &d, &c).unwrap(),
    );
    assert!(after < before, "{before} → {after}");
}

/// The largest amount by which a controller's forward-pass mean actions leave [lo, hi].
fn max_violation(
    p: &LinearGaussianController,
    d: &LinearGaussianDynamics,
    lo: f64,
    hi: f64,
) -> f64 {
    forward(p, d)
        .unwrap()
        .iter()
        .map(|(mu, _)| (mu[2] - hi).max(lo - mu[2]).max(0.0))
        .fold(0.0, f64::max)
}

#[test]
fn the_limit_penalty_pulls_mean_actions_back_into_their_range() {
    let (d, c) = (dynamics(), cost());
    let settings = LqgKlSettings {
        kl_target: 20.0,
        ..LqgKlSettings::default()
    };
    // A free step drives the start hard: its mean force leaves ±0.2.
    let free = step(&d, &c, &reference(), &settings).unwrap().controller;
    let ranges = [Some((-0.2, 0.2))];
    let before = max_violation(&free, &d, -0.2, 0.2);
    assert!(
        before > 0.1,
        "the free step stays within the range ({before})"
    );

    // The penalty is zero at the bound and ½ w (u − b)² beyond it, on the violated steps only.
    let mut penalized = c.clone();
    let n = add_limit_penalty(&mut penalized, &free, &d, &ranges, 10.0).unwrap();
    let violated = forward(&free, &d)
        .unwrap()
        .iter()
        .filter(|(mu, _)| mu[2].abs() > 0.2)
        .count();
    assert_eq!(n, violated);
    assert!(n > 0 && n < STEPS, "{n} of {STEPS} steps penalized");
    let value = |q: &QuadraticCost, t: usize, z: &DVector<f64>| {
        q.constant[t] + q.gradient[t].dot(z) + 0.5 * z.dot(&(&q.hessian[t] * z))
    };
    let marginals = forward(&free, &d).unwrap();
    for (t, (mu, _)) in marginals.iter().enumerate() {
        let bound = mu[2].clamp(-0.2, 0.2);
        let at_bound = DVector::from_row_slice(&[0.3, -0.1, bound]);
        let beyond = DVector::from_row_slice(&[0.3, -0.1, bound + 0.5 * bound.signum()]);
        let extra = |z: &DVector<f64>| value(&penalized, t, z) - value(&c, t, z);
        if mu[2].abs() > 0.2 {
            assert!(extra(&at_bound).abs() < 1e-12, "step {t}");
            assert!(
                (extra(&beyond) - 0.5 * 10.0 * 0.5 * 0.5).abs() < 1e-9,
                "step {t}"
            );
        } else {
            assert_eq!(
                extra(&beyond),
                0.0,
                "step {t} within the range was penalized"
            );
        }
    }

    // The next step from the free controller: with the penalty its means stay nearer the range.
    let next_free = step(&d, &c, &free, &settings).unwrap().controller;
    let next_penalized = step(&d, &penalized, &free, &settings).unwrap().controller;
    let (a, b) = (
        max_violation(&next_free, &d, -0.2, 0.2),
        max_violation(&next_penalized, &d, -0.2, 0.2),
    );
    eprintln!("violation: free step {before:.3}, then {a:.3} free, {b:.3} penalized");
    assert!(b < 0.5 * a, "penalized {b} against free {a}");

    // No weight, no change; a bad weight or range list is an error.
    let mut same = c.clone();
    assert_eq!(
        add_limit_penalty(&mut same, &free, &d, &ranges, 0.0).unwrap(),
        0
    );
    assert_eq!(same, c);
    assert!(matches!(
        add_limit_penalty(&mut same, &free, &d, &ranges, f64::NAN),
        Err(LqgKlError::NonFinite(_))
    ));
    assert!(matches!(
        add_limit_penalty(&mut same, &free, &d, &ranges, -1.0),
        Err(LqgKlError::Settings(_))
    ));
    assert!(matches!(
        add_limit_penalty(&mut same, &free, &d, &[None, None], 1.0),
        Err(LqgKlError::Dimension(_))
    ));
}

#[test]
fn a_reference_whose_covariance_is_not_positive_definite_is_refused_by_name() {
    // Before: the backward pass replaced its precision by 1e12·I and stepped, while the KL
    // divergence to it was infinite, so the step's KL and its penalty disagreed.
    let (d, c) = (dynamics(), cost());
    let mut covs = vec![DMatrix::from_row_slice(1, 1, &[1.0]); STEPS];
    covs[4] = DMatrix::from_row_slice(1, 1, &[-0.5]);
    let bad = LinearGaussianController::affine(
        &Shape::unbounded(2, 1),
        &vec![DMatrix::zeros(1, 2); STEPS],
        &vec![DVector::zeros(1); STEPS],
        &covs,
    )
    .unwrap();
    for result in [
        step(&d, &c, &bad, &LqgKlSettings::default()).map(|o| o.controller),
        backward(&d, &c, &bad, 1.0).map(|(k, _)| k),
    ] {
        match result {
            Err(LqgKlError::NotPositiveDefinite { step: 4, what }) => {
                assert!(what.contains("reference"), "{what}")
            }
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn the_closed_loop_radius_of_the_double_integrator() {
    use apprentice::control::lqg_kl::closed_loop_radius;
    let d = dynamics();
    // Open loop: a double integrator's eigenvalues are 1 and 1.
    let open = closed_loop_radius(&affine(STEPS, &[0.0, 0.0], 0.0, 1.0), &d).unwrap();
    assert_eq!(open.len(), STEPS - 1);
    assert!(open.iter().all(|r| (r - 1.0).abs() < 1e-6), "{open:?}");
    // u = −x − v: A = [[0.995, 0.095], [−0.1, 0.9]], complex eigenvalues of modulus √det.
    let closed = closed_loop_radius(&affine(STEPS, &[-1.0, -1.0], 0.0, 1.0), &d).unwrap();
    let expected = (0.995_f64 * 0.9 + 0.095 * 0.1).sqrt();
    assert!(
        closed.iter().all(|r| (r - expected).abs() < 1e-9),
        "{closed:?}"
    );
}

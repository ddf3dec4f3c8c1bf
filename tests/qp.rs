//! The box QP against the KKT conditions and against Clarabel; the general QP trait.
use apprentice::control::boxqp::{BoxQp, BoxQpStatus};
use apprentice::control::qp::{ClarabelQp, QpProblem, QpSolver, QpStatus};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Random {
    n: usize,
    h: Vec<f64>,
    g: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

fn random_problem(rng: &mut ChaCha8Rng, n: usize) -> Random {
    let h = apprentice::perf::qp::random_hessian(rng, n);
    let g = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
    let mut lower = vec![0.0; n];
    let mut upper = vec![0.0; n];
    for i in 0..n {
        let a: f64 = rng.random_range(-2.0..0.5);
        let w: f64 = rng.random_range(0.1..2.0);
        lower[i] = if rng.random_bool(0.1) {
            f64::NEG_INFINITY
        } else {
            a
        };
        upper[i] = if rng.random_bool(0.1) {
            f64::INFINITY
        } else {
            a + w
        };
    }
    Random {
        n,
        h,
        g,
        lower,
        upper,
    }
}

/// The largest violation of the KKT conditions, scaled by the size of the data.
fn kkt_violation(p: &Random, x: &[f64]) -> f64 {
    let n = p.n;
    let mut worst: f64 = 0.0;
    for i in 0..n {
        let grad = p.g[i] + (0..n).map(|j| p.h[i * n + j] * x[j]).sum::<f64>();
        let feasibility = (p.lower[i] - x[i]).max(x[i] - p.upper[i]).max(0.0);
        // Within 1e-9 of a bound counts as at the bound (solvers return points that close).
        let stationarity = if x[i] <= p.lower[i] + 1e-9 {
            (-grad).max(0.0) // at the lower bound the gradient must push down (≥ 0)
        } else if x[i] >= p.upper[i] - 1e-9 {
            grad.max(0.0)
        } else {
            grad.abs()
        };
        worst = worst.max(feasibility).max(stationarity);
    }
    worst
}

#[test]
fn box_qp_satisfies_kkt_and_agrees_with_clarabel_on_random_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut clarabel = ClarabelQp::default();
    let mut worst_kkt: f64 = 0.0;
    let mut worst_gap: f64 = 0.0;
    let mut clamped_seen = 0;
    for trial in 0..300 {
        let n = [1, 2, 3, 5, 8, 13, 20, 30][trial % 8];
        let p = random_problem(&mut rng, n);
        let mut qp = BoxQp::new(n);
        let mut x: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let outcome = qp.solve(&p.h, &p.g, &p.lower, &p.upper, &mut x);
        assert!(outcome.status.is_solved(), "trial {trial}: {outcome:?}");
        worst_kkt = worst_kkt.max(kkt_violation(&p, &x));
        clamped_seen += n - outcome.n_free;

        let problem = QpProblem {
            n,
            h: &p.h,
            g: &p.g,
            c: &[],
            d: &[],
            lower: &p.lower,
            upper: &p.upper,
        };
        let mut y = vec![0.0; n];
        assert_eq!(clarabel.solve(&problem, &mut y), QpStatus::Solved);
        let gap = x
            .iter()
            .zip(&y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        worst_gap = worst_gap.max(gap);

        // The free-block factor reproduces H_FF.
        let free = qp.free_indices().to_vec();
        let l = qp.free_factor();
        let nf = free.len();
        for a in 0..nf {
            for b in 0..nf {
                let llt: f64 = (0..nf).map(|k| l[a * nf + k] * l[b * nf + k]).sum();
                assert!((llt - p.h[free[a] * n + free[b]]).abs() < 1e-9);
            }
        }
    }
    eprintln!("worst KKT violation {worst_kkt:e}, worst gap to Clarabel {worst_gap:e}");
    assert!(worst_kkt < 1e-8, "KKT violation {worst_kkt:e}");
    assert!(worst_gap < 1e-6, "gap to Clarabel {worst_gap:e}");
    assert!(
        clamped_seen > 100,
        "the problems should exercise active bounds"
    );
}

#[test]
fn unconstrained_box_qp_is_the_newton_point() {
    let h = [4.0, 1.0, 1.0, 3.0];
    let g = [1.0, -2.0];
    let inf = f64::INFINITY;
    let mut qp = BoxQp::new(2);
    let mut x = [0.0, 0.0];
    let out = qp.solve(&h, &g, &[-inf, -inf], &[inf, inf], &mut x);
    assert!(out.status.is_solved());
    assert_eq!(out.n_free, 2);
    // H x = -g: x = [-(3*1 + 2)/11, (2*4 + 1)/11] = [-5/11, 9/11]
    assert!((x[0] + 5.0 / 11.0).abs() < 1e-12 && (x[1] - 9.0 / 11.0).abs() < 1e-12);
    let mut rhs = [1.0, 0.0];
    qp.solve_free(&mut rhs);
    assert!((rhs[0] - 3.0 / 11.0).abs() < 1e-12);
}

#[test]
fn all_clamped_and_degenerate_boxes() {
    let h = [1.0, 0.0, 0.0, 1.0];
    let mut qp = BoxQp::new(2);
    let mut x = [0.5, 0.5];
    let out = qp.solve(&h, &[-10.0, 10.0], &[0.0, 0.0], &[1.0, 1.0], &mut x);
    assert_eq!(out.status, BoxQpStatus::AllClamped);
    assert_eq!(x, [1.0, 0.0]);
    assert_eq!(out.n_free, 0);
    assert!(qp.free_indices().is_empty());
    // lower == upper pins the variable.
    let mut x = [0.0, 0.0];
    let out = qp.solve(&h, &[1.0, 1.0], &[0.3, -5.0], &[0.3, 5.0], &mut x);
    assert!(out.status.is_solved());
    assert_eq!(x[0], 0.3);
    assert!((x[1] + 1.0).abs() < 1e-12);
}

#[test]
fn warm_start_at_the_solution_needs_one_factorization() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let p = random_problem(&mut rng, 12);
    let mut qp = BoxQp::new(12);
    let mut x = vec![0.0; 12];
    let cold = qp.solve(&p.h, &p.g, &p.lower, &p.upper, &mut x);
    let warm = qp.solve(&p.h, &p.g, &p.lower, &p.upper, &mut x);
    assert!(cold.status.is_solved() && warm.status.is_solved());
    assert!(warm.factorizations <= 1, "{warm:?} (cold {cold:?})");
    assert!(warm.iterations <= cold.iterations);
}

#[test]
fn bad_input_is_a_status() {
    let mut qp = BoxQp::new(2);
    let mut x = [0.0, 0.0];
    let inverted = qp.solve(
        &[1.0, 0.0, 0.0, 1.0],
        &[0.0, 0.0],
        &[1.0, 0.0],
        &[0.0, 1.0],
        &mut x,
    );
    assert_eq!(inverted.status, BoxQpStatus::InvalidInput);
    let nan = qp.solve(
        &[1.0, 0.0, 0.0, f64::NAN],
        &[0.0, 0.0],
        &[0.0, 0.0],
        &[1.0, 1.0],
        &mut x,
    );
    assert_eq!(nan.status, BoxQpStatus::InvalidInput);
    let indefinite = qp.solve(
        &[1.0, 3.0, 3.0, 1.0],
        &[0.0, 0.0],
        &[-1.0, -1.0],
        &[1.0, 1.0],
        &mut [0.1, 0.2],
    );
    assert_eq!(indefinite.status, BoxQpStatus::NotPositiveDefinite);
}

#[test]
fn clarabel_handles_polyhedral_constraints() {
    // min ½‖x‖² − (1, 1)·x  s.t. x0 + x1 ≤ 1: the solution is (0.5, 0.5).
    let inf = f64::INFINITY;
    let problem = QpProblem {
        n: 2,
        h: &[1.0, 0.0, 0.0, 1.0],
        g: &[-1.0, -1.0],
        c: &[1.0, 1.0],
        d: &[1.0],
        lower: &[-inf, -inf],
        upper: &[inf, inf],
    };
    let mut x = [0.0, 0.0];
    assert_eq!(
        ClarabelQp::default().solve(&problem, &mut x),
        QpStatus::Solved
    );
    assert!((x[0] - 0.5).abs() < 1e-8 && (x[1] - 0.5).abs() < 1e-8);
    // Infeasible: x0 + x1 ≤ -1 with x ≥ 0.
    let problem = QpProblem {
        d: &[-1.0],
        lower: &[0.0, 0.0],
        ..problem
    };
    assert_eq!(
        ClarabelQp::default().solve(&problem, &mut x),
        QpStatus::Infeasible
    );
}

#[cfg(feature = "osqp")]
#[test]
fn osqp_agrees_with_the_box_qp_and_with_clarabel_on_polyhedral_problems() {
    use apprentice::control::qp::OsqpQp;
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut osqp = OsqpQp::default();
    let mut clarabel = ClarabelQp::default();
    let (mut worst_box, mut worst_poly): (f64, f64) = (0.0, 0.0);
    for trial in 0..60 {
        let n = [2, 3, 5, 8, 13, 20][trial % 6];
        let p = random_problem(&mut rng, n);
        // Box problems: the native box QP against OSQP.
        let mut x = vec![0.0; n];
        let mut qp = BoxQp::new(n);
        assert!(
            qp.solve(&p.h, &p.g, &p.lower, &p.upper, &mut x)
                .status
                .is_solved()
        );
        let problem = QpProblem {
            n,
            h: &p.h,
            g: &p.g,
            c: &[],
            d: &[],
            lower: &p.lower,
            upper: &p.upper,
        };
        let mut y = vec![0.0; n];
        assert_eq!(osqp.solve(&problem, &mut y), QpStatus::Solved);
        worst_box = worst_box.max(
            x.iter()
                .zip(&y)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max),
        );
        assert!(
            kkt_violation(&p, &y) < 1e-8,
            "OSQP KKT {:e}",
            kkt_violation(&p, &y)
        );
        // Polyhedral: m random half-spaces that a point inside the box satisfies with slack.
        let m = 1 + trial % 4;
        let inside: Vec<f64> = (0..n)
            .map(|i| {
                let (lo, hi) = (p.lower[i].max(-3.0), p.upper[i].min(3.0));
                0.5 * (lo + hi)
            })
            .collect();
        let c: Vec<f64> = (0..m * n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let d: Vec<f64> = (0..m)
            .map(|r| {
                (0..n).map(|j| c[r * n + j] * inside[j]).sum::<f64>() + rng.random_range(0.0..0.5)
            })
            .collect();
        let poly = QpProblem {
            c: &c,
            d: &d,
            ..problem
        };
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        assert_eq!(clarabel.solve(&poly, &mut a), QpStatus::Solved);
        assert_eq!(osqp.solve(&poly, &mut b), QpStatus::Solved);
        worst_poly = worst_poly.max(
            a.iter()
                .zip(&b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max),
        );
    }
    eprintln!("box QP vs OSQP {worst_box:e}, Clarabel vs OSQP {worst_poly:e}");
    assert!(worst_box < 1e-6, "{worst_box:e}");
    assert!(worst_poly < 1e-6, "{worst_poly:e}");
}

//! `bench qp`: microseconds per solve of random box QPs (n = 2, 4, 8, 16, 30) for the native
//! box QP and Clarabel (and OSQP with the `osqp` feature), in the same run.

use super::{Figures, PerfError};

/// Options of `bench qp`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Random problems per size.
    #[arg(long, default_value_t = 200)]
    pub problems: usize,
}

/// A random positive-definite Hessian (n × n row-major): `M Mᵀ + 0.1 I` with M's entries
/// uniform in [−1, 1], drawn row by row from `rng` (the box QP's benchmark and tests).
pub fn random_hessian(rng: &mut impl rand::Rng, n: usize) -> Vec<f64> {
    let m: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut h = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            h[i * n + j] = (0..n).map(|k| m[i * n + k] * m[j * n + k]).sum::<f64>()
                + if i == j { 0.1 } else { 0.0 };
        }
    }
    h
}

/// (H, g, lower, upper) of a random box QP.
type BoxProblem = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

fn time_qp(
    solver: &mut dyn crate::control::qp::QpSolver,
    data: &[BoxProblem],
    n: usize,
    x: &mut [f64],
) -> f64 {
    super::time(|| {
        for (h, g, lo, hi) in data {
            let p = crate::control::qp::QpProblem {
                n,
                h,
                g,
                c: &[],
                d: &[],
                lower: lo,
                upper: hi,
            };
            solver.solve(&p, x);
        }
    })
    .0
}
/// Runs `bench qp` (see [`Args`]).
///
/// Errors: none in practice (the solvers report their status, not errors).
pub fn run(args: &Args) -> Result<Figures, PerfError> {
    let problems = args.problems;
    let mut out = Figures::new();
    use crate::control::boxqp::BoxQp;
    use crate::control::qp::ClarabelQp;
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for n in [2usize, 4, 8, 16, 30] {
        let data: Vec<BoxProblem> = (0..problems)
            .map(|_| {
                let h = random_hessian(&mut rng, n);
                let g: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
                let lo: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..0.0)).collect();
                let hi: Vec<f64> = lo.iter().map(|l| l + rng.random_range(0.5..2.0)).collect();
                (h, g, lo, hi)
            })
            .collect();
        let mut qp = BoxQp::new(n);
        let mut x = vec![0.0; n];
        let (box_secs, _) = super::time(|| {
            for (h, g, lo, hi) in &data {
                x.iter_mut().for_each(|v| *v = 0.0);
                qp.solve(h, g, lo, hi, &mut x);
            }
        });
        let clarabel_secs = time_qp(&mut ClarabelQp::default(), &data, n, &mut x);
        let per = |secs: f64| 1e6 * secs / problems as f64;
        out.line(format!("qp_boxqp_us_n{n}: {:.2}", per(box_secs)));
        out.line(format!("qp_clarabel_us_n{n}: {:.2}", per(clarabel_secs)));
        out.line(format!(
            "qp_clarabel_vs_boxqp_n{n}: {:.1}",
            clarabel_secs / box_secs
        ));
        #[cfg(feature = "osqp")]
        {
            let osqp_secs = time_qp(&mut crate::control::qp::OsqpQp::default(), &data, n, &mut x);
            out.line(format!("qp_osqp_us_n{n}: {:.2}", per(osqp_secs)));
            out.line(format!(
                "qp_osqp_vs_boxqp_n{n}: {:.1}",
                osqp_secs / box_secs
            ));
        }
    }
    Ok(out)
}

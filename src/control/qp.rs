//! General quadratic programs for a knot's controls, behind one trait:
//!
//! ```text
//! minimize ½ xᵀ H x + gᵀ x   subject to   C x ≤ d,   lower ≤ x ≤ upper
//! ```
//!
//! [`ClarabelQp`] (pure Rust, interior point) is the default backend; the box-only case has the
//! much faster native [`super::boxqp::BoxQp`], and the backends serve as its test oracles.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};

/// A dense QP; matrices are row-major. `c` is `m × n` (m may be 0); bounds may be ±∞.
#[derive(Debug, Clone, Copy)]
pub struct QpProblem<'a> {
    /// Number of variables.
    pub n: usize,
    /// Hessian, `n × n`, symmetric positive semidefinite.
    pub h: &'a [f64],
    /// Linear term, `n`.
    pub g: &'a [f64],
    /// Inequality matrix, `m × n`.
    pub c: &'a [f64],
    /// Inequality right-hand side, `m`.
    pub d: &'a [f64],
    /// Lower bounds, `n`.
    pub lower: &'a [f64],
    /// Upper bounds, `n`.
    pub upper: &'a [f64],
}

impl QpProblem<'_> {
    /// Whether every array has the length `n` and `m = d.len()` imply, and `x` has `n`.
    pub fn fits(&self, x: &[f64]) -> bool {
        let (n, m) = (self.n, self.d.len());
        self.h.len() == n * n
            && self.g.len() == n
            && self.c.len() == m * n
            && self.lower.len() == n
            && self.upper.len() == n
            && x.len() == n
    }
}

/// How a general QP solve ended (a status, not an error: Clarabel's convention).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// Solved to the backend's tolerances.
    Solved,
    /// Solved to reduced tolerances.
    AlmostSolved,
    /// The constraints admit no point.
    Infeasible,
    /// Anything else: iteration limit, numerical trouble, bad input.
    Failed,
}

/// A backend for [`QpProblem`]s.
pub trait QpSolver {
    /// Solves `problem`, writing the solution into `x` (its entry value may be used as a warm
    /// start). `x` is left unchanged unless the status is `Solved` or `AlmostSolved`.
    fn solve(&mut self, problem: &QpProblem<'_>, x: &mut [f64]) -> QpStatus;
}

/// Clarabel as a [`QpSolver`].
#[derive(Debug, Clone, Copy)]
pub struct ClarabelQp {
    /// Absolute and relative duality-gap and feasibility tolerance. Default 1e-10.
    pub tolerance: f64,
    /// Maximum interior-point iterations. Default 200.
    pub max_iterations: u32,
}

impl Default for ClarabelQp {
    fn default() -> Self {
        ClarabelQp {
            tolerance: 1e-10,
            max_iterations: 200,
        }
    }
}

/// Column-compressed matrix from a dense row-major one, keeping entries where `keep(r, c)`.
fn csc(
    rows: usize,
    cols: usize,
    at: impl Fn(usize, usize) -> f64,
    keep: impl Fn(usize, usize) -> bool,
) -> CscMatrix<f64> {
    let mut colptr = Vec::with_capacity(cols + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for c in 0..cols {
        for r in 0..rows {
            let v = at(r, c);
            if keep(r, c) && v != 0.0 {
                rowval.push(r);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

impl QpSolver for ClarabelQp {
    fn solve(&mut self, p: &QpProblem<'_>, x: &mut [f64]) -> QpStatus {
        let (n, m) = (p.n, p.d.len());
        if !p.fits(x) {
            return QpStatus::Failed;
        }
        // Clarabel reads the upper triangle of P.
        let hessian = csc(n, n, |r, c| p.h[r * n + c], |r, c| r <= c);
        // Rows: C x ≤ d, then x_i ≤ upper_i and −x_i ≤ −lower_i for finite bounds.
        let mut rows: Vec<(Vec<f64>, f64)> = Vec::with_capacity(m + 2 * n);
        for r in 0..m {
            rows.push((p.c[r * n..(r + 1) * n].to_vec(), p.d[r]));
        }
        for i in 0..n {
            if p.upper[i].is_finite() {
                let mut row = vec![0.0; n];
                row[i] = 1.0;
                rows.push((row, p.upper[i]));
            }
            if p.lower[i].is_finite() {
                let mut row = vec![0.0; n];
                row[i] = -1.0;
                rows.push((row, -p.lower[i]));
            }
        }
        let a = csc(rows.len(), n, |r, c| rows[r].0[c], |_, _| true);
        let b: Vec<f64> = rows.iter().map(|r| r.1).collect();
        let cones = [NonnegativeConeT(b.len())];
        let Ok(settings) = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(self.max_iterations)
            .tol_gap_abs(self.tolerance)
            .tol_gap_rel(self.tolerance)
            .tol_feas(self.tolerance)
            .build()
        else {
            return QpStatus::Failed;
        };
        let Ok(mut solver) = DefaultSolver::new(&hessian, p.g, &a, &b, &cones, settings) else {
            return QpStatus::Failed;
        };
        solver.solve();
        let status = match solver.solution.status {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                QpStatus::Infeasible
            }
            _ => QpStatus::Failed,
        };
        if matches!(status, QpStatus::Solved | QpStatus::AlmostSolved) {
            x.copy_from_slice(&solver.solution.x);
        }
        status
    }
}

/// OSQP (ADMM, osqp 0.6) as a [`QpSolver`]; behind the cargo feature `osqp`.
#[cfg(feature = "osqp")]
#[derive(Debug, Clone, Copy)]
pub struct OsqpQp {
    /// Absolute and relative tolerance. Default 1e-10 (with solution polishing).
    pub tolerance: f64,
    /// Maximum ADMM iterations. Default 100 000.
    pub max_iterations: u32,
}

#[cfg(feature = "osqp")]
impl Default for OsqpQp {
    fn default() -> Self {
        OsqpQp {
            tolerance: 1e-10,
            max_iterations: 100_000,
        }
    }
}

#[cfg(feature = "osqp")]
impl QpSolver for OsqpQp {
    fn solve(&mut self, p: &QpProblem<'_>, x: &mut [f64]) -> QpStatus {
        let (n, m) = (p.n, p.d.len());
        if !p.fits(x) {
            return QpStatus::Failed;
        }
        // OSQP's form: l ≤ A x ≤ u with A = [C; I].
        const INF: f64 = 1e30;
        let finite = |v: f64| v.clamp(-INF, INF);
        let mut a = Vec::with_capacity((m + n) * n);
        a.extend_from_slice(p.c);
        for i in 0..n {
            for j in 0..n {
                a.push(if i == j { 1.0 } else { 0.0 });
            }
        }
        let mut l = vec![-INF; m];
        let mut u: Vec<f64> = p.d.iter().map(|&v| finite(v)).collect();
        l.extend(p.lower.iter().map(|&v| finite(v)));
        u.extend(p.upper.iter().map(|&v| finite(v)));
        let hessian =
            osqp::CscMatrix::from_row_iter_dense(n, n, p.h.iter().copied()).into_upper_tri();
        let a = osqp::CscMatrix::from_row_iter_dense(m + n, n, a);
        let settings = osqp::Settings::default()
            .verbose(false)
            .eps_abs(self.tolerance)
            .eps_rel(self.tolerance)
            .max_iter(self.max_iterations)
            .polish(true);
        let Ok(mut problem) = osqp::Problem::new(hessian, p.g, a, &l, &u, &settings) else {
            return QpStatus::Failed;
        };
        match problem.solve() {
            osqp::Status::Solved(s) => {
                x.copy_from_slice(s.x());
                QpStatus::Solved
            }
            osqp::Status::SolvedInaccurate(s) => {
                x.copy_from_slice(s.x());
                QpStatus::AlmostSolved
            }
            osqp::Status::PrimalInfeasible(_) | osqp::Status::PrimalInfeasibleInaccurate(_) => {
                QpStatus::Infeasible
            }
            _ => QpStatus::Failed,
        }
    }
}

//! The backward pass: a Riccati sweep from the terminal knot, with the box QP at every knot.

use std::sync::Mutex;

use nalgebra::{DMatrix, DVector};

use crate::control::boxqp::BoxQp;
use crate::control::cost::Terms;
use crate::control::problem::CtrlConstraints;
use crate::control::qp::{ClarabelQp, QpProblem, QpSolver, QpStatus};
use crate::sim::linearize::Linearization;

/// Where the regularization μ enters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Regularization {
    /// `Quu + μI` (Levenberg-Marquardt on the controls).
    Control,
    /// `Vxx + μI` inside `Quu` and `Qux` (penalizes state deviations; Tassa 2012).
    Value,
}

/// Why a backward pass failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct BackwardFailure {
    pub knot: usize,
}

/// Buffers of the backward pass, allocated once per problem.
pub(crate) struct Backward {
    nx: usize,
    nu: usize,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    at: DMatrix<f64>,
    bt: DMatrix<f64>,
    gain_t: DMatrix<f64>,
    qux_t: DMatrix<f64>,
    vx: DVector<f64>,
    vxx: DMatrix<f64>,
    vxx_reg: DMatrix<f64>,
    qx: DVector<f64>,
    qu: DVector<f64>,
    qxx: DMatrix<f64>,
    quu: DMatrix<f64>,
    qux: DMatrix<f64>,
    quu_reg: DMatrix<f64>,
    qux_reg: DMatrix<f64>,
    va: DMatrix<f64>,
    vb: DMatrix<f64>,
    gain: DMatrix<f64>,
    quu_gain: DMatrix<f64>,
    k: DVector<f64>,
    tmp_u: DVector<f64>,
    lx: Vec<f64>,
    lu: Vec<f64>,
    lxx: Vec<f64>,
    luu: Vec<f64>,
    lux: Vec<f64>,
    h: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    x: Vec<f64>,
    rhs: Vec<f64>,
    pub qp: BoxQp,
    general: ClarabelQp,
    d_shift: Vec<f64>,
    /// Expected cost change coefficients: ΔJ(α) = α·dv[0] + α²·dv[1].
    pub dv: [f64; 2],
    /// Controls at an active bound, summed over knots.
    pub active: usize,
}

/// What a sweep reads besides the knots: the nominal controls (T × nu), the control bounds,
/// the regularization and the general constraints.
#[derive(Clone, Copy)]
pub(crate) struct SweepInputs<'a> {
    pub ctrls: &'a [f64],
    pub lower: &'a [f64],
    pub upper: &'a [f64],
    pub mu: f64,
    pub kind: Regularization,
    pub constraints: Option<&'a CtrlConstraints>,
}

/// Per-knot outputs of the backward pass (row-major).
pub(crate) struct Gains<'a> {
    /// T × nu × nx.
    pub gains: &'a mut [f64],
    /// T × nu.
    pub feedforward: &'a mut [f64],
    /// T × nu × nu: the regularized Quu.
    pub quu: &'a mut [f64],
}

impl Backward {
    pub fn new(nx: usize, nu: usize) -> Backward {
        let z = |r, c| DMatrix::<f64>::zeros(r, c);
        Backward {
            nx,
            nu,
            a: z(nx, nx),
            b: z(nx, nu),
            at: z(nx, nx),
            bt: z(nu, nx),
            gain_t: z(nx, nu),
            qux_t: z(nx, nu),
            vx: DVector::zeros(nx),
            vxx: z(nx, nx),
            vxx_reg: z(nx, nx),
            qx: DVector::zeros(nx),
            qu: DVector::zeros(nu),
            qxx: z(nx, nx),
            quu: z(nu, nu),
            qux: z(nu, nx),
            quu_reg: z(nu, nu),
            qux_reg: z(nu, nx),
            va: z(nx, nx),
            vb: z(nx, nu),
            gain: z(nu, nx),
            quu_gain: z(nu, nx),
            k: DVector::zeros(nu),
            tmp_u: DVector::zeros(nu),
            lx: vec![0.0; nx],
            lu: vec![0.0; nu],
            lxx: vec![0.0; nx * nx],
            luu: vec![0.0; nu * nu],
            lux: vec![0.0; nu * nx],
            h: vec![0.0; nu * nu],
            lo: vec![0.0; nu],
            hi: vec![0.0; nu],
            x: vec![0.0; nu],
            rhs: vec![0.0; nu],
            qp: BoxQp::new(nu),
            general: ClarabelQp::default(),
            d_shift: Vec::new(),
            dv: [0.0; 2],
            active: 0,
        }
    }

    /// Runs the whole sweep: [`Backward::begin`], then [`Backward::step`] from the last knot
    /// to the first. Returns the cost of the nominal trajectory (terminal plus running).
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &mut self,
        running: &mut Terms,
        terminal: &mut Terms,
        terminal_r: &[f64],
        terminal_rx: &[f64],
        lin: &[Mutex<Linearization>],
        inputs: &SweepInputs<'_>,
        out: &mut Gains<'_>,
    ) -> Result<f64, BackwardFailure> {
        let mut total = self.begin(terminal, terminal_r, terminal_rx);
        for t in (0..lin.len()).rev() {
            let l = lin[t].lock().unwrap_or_else(|e| e.into_inner());
            total += self.step(t, running, &l, inputs, out)?;
        }
        Ok(total)
    }

    /// Starts a sweep at the terminal knot: V = l_T from the terminal residual `terminal_r`
    /// and its Jacobian `terminal_rx`. Returns the terminal cost.
    pub fn begin(&mut self, terminal: &mut Terms, terminal_r: &[f64], terminal_rx: &[f64]) -> f64 {
        let nx = self.nx;
        self.dv = [0.0; 2];
        self.active = 0;
        let terminal_cost = terminal.quadratize(
            terminal_r,
            terminal_rx,
            &[],
            nx,
            0,
            &mut self.lx,
            &mut [],
            &mut self.lxx,
            &mut [],
            &mut [],
        );
        copy_vec(&mut self.vx, &self.lx);
        copy_mat_row_major(&mut self.vxx, &self.lxx);
        terminal_cost
    }

    /// One knot of the sweep, after knot `t + 1` (or [`Backward::begin`] for the last): the
    /// box QP for k (warm-started with the previous `k` in `out`), K, and the value update;
    /// writes knot t of `out`. Returns the running cost at knot t. Errors: the knot whose QP
    /// failed (Quu not positive definite at this μ).
    pub fn step(
        &mut self,
        t: usize,
        running: &mut Terms,
        l: &Linearization,
        inputs: &SweepInputs<'_>,
        out: &mut Gains<'_>,
    ) -> Result<f64, BackwardFailure> {
        let (nx, nu) = (self.nx, self.nu);
        let SweepInputs {
            ctrls,
            lower,
            upper,
            mu,
            kind,
            constraints,
        } = *inputs;
        let total = running.quadratize(
            &l.residual,
            &l.rx,
            &l.ru,
            nx,
            nu,
            &mut self.lx,
            &mut self.lu,
            &mut self.lxx,
            &mut self.luu,
            &mut self.lux,
        );
        // nalgebra is column-major: the row-major A and B are Aᵀ and Bᵀ as they lie.
        // (Products are all plain `gemm`s, which use matrixmultiply's blocked kernels;
        // nalgebra's `gemm_tr` is a loop of matrix-vector products.)
        self.at.as_mut_slice().copy_from_slice(&l.a);
        self.bt.as_mut_slice().copy_from_slice(&l.b);
        self.at.transpose_to(&mut self.a);
        self.bt.transpose_to(&mut self.b);
        // Qx = lx + Aᵀ Vx, Qu = lu + Bᵀ Vx
        copy_vec(&mut self.qx, &self.lx);
        self.qx.gemv(1.0, &self.at, &self.vx, 1.0);
        copy_vec(&mut self.qu, &self.lu);
        self.qu.gemv(1.0, &self.bt, &self.vx, 1.0);
        // Qxx = lxx + Aᵀ Vxx A, Quu = luu + Bᵀ Vxx B, Qux = lux + Bᵀ Vxx A
        self.va.gemm(1.0, &self.vxx, &self.a, 0.0);
        self.vb.gemm(1.0, &self.vxx, &self.b, 0.0);
        copy_mat_row_major(&mut self.qxx, &self.lxx);
        copy_mat_row_major(&mut self.quu, &self.luu);
        copy_mat_row_major(&mut self.qux, &self.lux);
        self.qxx.gemm(1.0, &self.at, &self.va, 1.0);
        self.quu.gemm(1.0, &self.bt, &self.vb, 1.0);
        self.qux.gemm(1.0, &self.bt, &self.va, 1.0);
        // Regularized Quu, Qux.
        match kind {
            Regularization::Control => {
                self.quu_reg.copy_from(&self.quu);
                for i in 0..nu {
                    self.quu_reg[(i, i)] += mu;
                }
                self.qux_reg.copy_from(&self.qux);
            }
            Regularization::Value => {
                self.vxx_reg.copy_from(&self.vxx);
                for i in 0..nx {
                    self.vxx_reg[(i, i)] += mu;
                }
                self.vb.gemm(1.0, &self.vxx_reg, &self.b, 0.0);
                self.va.gemm(1.0, &self.vxx_reg, &self.a, 0.0);
                copy_mat_row_major(&mut self.quu_reg, &self.luu);
                self.quu_reg.gemm(1.0, &self.bt, &self.vb, 1.0);
                copy_mat_row_major(&mut self.qux_reg, &self.lux);
                self.qux_reg.gemm(1.0, &self.bt, &self.va, 1.0);
            }
        }
        // Box QP for k: min ½ δuᵀ Quu_reg δu + Quᵀ δu, lower − ū ≤ δu ≤ upper − ū.
        for i in 0..nu {
            for j in 0..nu {
                // symmetrize against rounding
                self.h[i * nu + j] = 0.5 * (self.quu_reg[(i, j)] + self.quu_reg[(j, i)]);
            }
            let u = ctrls[t * nu + i];
            self.lo[i] = lower[i] - u;
            self.hi[i] = upper[i] - u;
            self.x[i] = out.feedforward[t * nu + i];
        }
        match constraints {
            None => self.box_step(nx, nu, t)?,
            Some(cons) => self.constrained_step(nx, nu, t, cons, &ctrls[t * nu..(t + 1) * nu])?,
        }
        for i in 0..nu {
            self.k[i] = self.x[i];
        }
        // Value update with the unregularized Q's:
        // Vx = Qx + Kᵀ(Quu k + Qu) + Quxᵀ k; Vxx = Qxx + KᵀQuuK + KᵀQux + QuxᵀK.
        self.tmp_u.copy_from(&self.qu);
        self.tmp_u.gemv(1.0, &self.quu, &self.k, 1.0);
        self.dv[0] += self.k.dot(&self.qu);
        self.dv[1] += 0.5 * (self.k.dot(&self.tmp_u) - self.k.dot(&self.qu));
        self.vx.copy_from(&self.qx);
        self.vx.gemv_tr(1.0, &self.gain, &self.tmp_u, 1.0);
        self.vx.gemv_tr(1.0, &self.qux, &self.k, 1.0);
        // Vxx = Qxx + Kᵀ (Quu K + Qux) + Quxᵀ K
        self.quu_gain.copy_from(&self.qux);
        self.quu_gain.gemm(1.0, &self.quu, &self.gain, 1.0);
        self.vxx.copy_from(&self.qxx);
        self.gain.transpose_to(&mut self.gain_t);
        self.qux.transpose_to(&mut self.qux_t);
        self.vxx.gemm(1.0, &self.gain_t, &self.quu_gain, 1.0);
        self.va.gemm(1.0, &self.qux_t, &self.gain, 0.0);
        self.vxx += &self.va;
        for i in 0..nx {
            for j in i + 1..nx {
                let m = 0.5 * (self.vxx[(i, j)] + self.vxx[(j, i)]);
                self.vxx[(i, j)] = m;
                self.vxx[(j, i)] = m;
            }
        }
        // Store K, k, Quu_reg (row-major).
        let gains = &mut out.gains[t * nu * nx..(t + 1) * nu * nx];
        for i in 0..nu {
            for c in 0..nx {
                gains[i * nx + c] = self.gain[(i, c)];
            }
            out.feedforward[t * nu + i] = self.k[i];
        }
        out.quu[t * nu * nu..(t + 1) * nu * nu].copy_from_slice(&self.h);
        Ok(total)
    }
}

impl Backward {
    /// k and K from the box QP: free rows of K solve with the free-block factor, clamped rows 0.
    fn box_step(&mut self, nx: usize, nu: usize, t: usize) -> Result<(), BackwardFailure> {
        let qu: &[f64] = self.qu.as_slice();
        let outcome = self.qp.solve(&self.h, qu, &self.lo, &self.hi, &mut self.x);
        if !outcome.status.is_solved() {
            return Err(BackwardFailure { knot: t });
        }
        self.active += nu - outcome.n_free;
        self.gain.fill(0.0);
        let free = self.qp.free_indices().len();
        for c in 0..nx {
            for (a, &i) in self.qp.free_indices().iter().enumerate() {
                self.rhs[a] = self.qux_reg[(i, c)];
            }
            self.qp.solve_free(&mut self.rhs[..free]);
            for (a, &i) in self.qp.free_indices().iter().enumerate() {
                self.gain[(i, c)] = -self.rhs[a];
            }
        }
        Ok(())
    }

    /// k from the general QP (`C (ū + δu) ≤ d` and the box); K from the equality-constrained
    /// LQR on the active set: `[Q̃uu Aᵀ; A 0] [K; Λ] = [−Q̃ux; 0]` with A the active rows
    /// (constraints within 1e-7 of their bound and controls at a bound). This path allocates
    /// per knot (a dense KKT solve); problems without general constraints never take it.
    fn constrained_step(
        &mut self,
        nx: usize,
        nu: usize,
        t: usize,
        cons: &CtrlConstraints,
        u_bar: &[f64],
    ) -> Result<(), BackwardFailure> {
        let m = cons.len();
        self.d_shift.clear();
        for r in 0..m {
            let cu: f64 = (0..nu).map(|j| cons.c[r * nu + j] * u_bar[j]).sum();
            self.d_shift.push(cons.d[r] - cu);
        }
        let problem = QpProblem {
            n: nu,
            h: &self.h,
            g: self.qu.as_slice(),
            c: &cons.c,
            d: &self.d_shift,
            lower: &self.lo,
            upper: &self.hi,
        };
        match self.general.solve(&problem, &mut self.x) {
            QpStatus::Solved | QpStatus::AlmostSolved => {}
            _ => return Err(BackwardFailure { knot: t }),
        }
        // Active rows.
        let tol = 1e-7;
        let mut rows: Vec<Vec<f64>> = Vec::new();
        for r in 0..m {
            let slack =
                self.d_shift[r] - (0..nu).map(|j| cons.c[r * nu + j] * self.x[j]).sum::<f64>();
            if slack < tol {
                rows.push(cons.c[r * nu..(r + 1) * nu].to_vec());
            }
        }
        for j in 0..nu {
            if self.x[j] <= self.lo[j] + tol || self.x[j] >= self.hi[j] - tol {
                let mut row = vec![0.0; nu];
                row[j] = 1.0;
                rows.push(row);
            }
        }
        self.active += rows.len();
        let na = rows.len().min(nu);
        let n = nu + na;
        let mut kkt = DMatrix::<f64>::zeros(n, n);
        for i in 0..nu {
            for j in 0..nu {
                kkt[(i, j)] = self.h[i * nu + j];
            }
        }
        for (a, row) in rows.iter().take(na).enumerate() {
            for j in 0..nu {
                kkt[(nu + a, j)] = row[j];
                kkt[(j, nu + a)] = row[j];
            }
        }
        let mut rhs = DMatrix::<f64>::zeros(n, nx);
        for i in 0..nu {
            for c in 0..nx {
                rhs[(i, c)] = -self.qux_reg[(i, c)];
            }
        }
        // A degenerate active set (dependent rows) makes the KKT matrix singular: fall back
        // to the least-squares solution of the same system.
        let solution = kkt
            .clone()
            .lu()
            .solve(&rhs)
            .or_else(|| kkt.svd(true, true).solve(&rhs, 1e-12).ok())
            .ok_or(BackwardFailure { knot: t })?;
        for i in 0..nu {
            for c in 0..nx {
                self.gain[(i, c)] = solution[(i, c)];
            }
        }
        Ok(())
    }
}

fn copy_vec(dst: &mut DVector<f64>, src: &[f64]) {
    dst.as_mut_slice().copy_from_slice(src);
}

/// Copies a row-major matrix into a column-major nalgebra matrix of the same shape.
fn copy_mat_row_major(dst: &mut DMatrix<f64>, src: &[f64]) {
    let (rows, cols) = dst.shape();
    for r in 0..rows {
        for c in 0..cols {
            dst[(r, c)] = src[r * cols + c];
        }
    }
}

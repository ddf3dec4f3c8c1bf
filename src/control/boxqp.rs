//! A projected-Newton solver for box-constrained quadratic programs (Tassa, Mansard & Todorov,
//! "Control-Limited Differential Dynamic Programming", ICRA 2014; Bertsekas 1982):
//!
//! ```text
//! minimize ½ xᵀ H x + gᵀ x   subject to   lower ≤ x ≤ upper
//! ```
//!
//! with `H` symmetric positive definite. Besides the solution it returns what iLQG's feedback
//! gains need: the free set (the components not at an active bound) and the Cholesky factor of
//! `H` restricted to it. It converges in a few factorizations when warm-started.

use super::linalg::{cholesky_in_place, cholesky_solve, dot};

/// Settings of [`BoxQp`]; the defaults are those of Tassa's reference implementation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxQpSettings {
    /// Maximum Newton iterations. Default 100.
    pub max_iterations: usize,
    /// Stop when the norm of the gradient on the free set falls below this. Default 1e-10.
    pub min_gradient: f64,
    /// Stop when an iteration improves the objective by less than this, relative. Default 1e-12.
    pub min_relative_improvement: f64,
    /// Backtracking factor of the projected line search. Default 0.6.
    pub step_decrease: f64,
    /// Smallest line-search step before giving up. Default 1e-22.
    pub min_step: f64,
    /// Armijo constant: accept a step whose improvement is this fraction of the predicted one.
    /// Default 0.1.
    pub armijo: f64,
}

impl Default for BoxQpSettings {
    fn default() -> Self {
        BoxQpSettings {
            max_iterations: 100,
            min_gradient: 1e-10,
            min_relative_improvement: 1e-12,
            step_decrease: 0.6,
            min_step: 1e-22,
            armijo: 0.1,
        }
    }
}

/// How a solve ended. The first four are solutions (KKT conditions hold to the tolerances);
/// the others are failures, with the iterate left at its last value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxQpStatus {
    /// The gradient on the free set is below `min_gradient`.
    Converged,
    /// The improvement of the last iteration was below `min_relative_improvement`.
    SmallImprovement,
    /// Every component is at a bound with the gradient pushing outward.
    AllClamped,
    /// `max_iterations` reached (the iterate is feasible but may not be optimal).
    MaxIterations,
    /// The free block of `H` is not positive definite (or not finite).
    NotPositiveDefinite,
    /// The line search found no step (numerical trouble).
    LineSearchFailed,
    /// Inputs of the wrong length, `lower > upper`, or NaN in the data.
    InvalidInput,
}

impl BoxQpStatus {
    /// True if the returned point is a solution.
    pub fn is_solved(self) -> bool {
        matches!(
            self,
            BoxQpStatus::Converged | BoxQpStatus::SmallImprovement | BoxQpStatus::AllClamped
        )
    }
}

/// Summary of a solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoxQpOutcome {
    /// How it ended.
    pub status: BoxQpStatus,
    /// Newton iterations taken.
    pub iterations: usize,
    /// Cholesky factorizations of the free block.
    pub factorizations: usize,
    /// Number of free components.
    pub n_free: usize,
}

/// A box-QP workspace for problems of up to `capacity` variables; solving allocates nothing.
#[derive(Debug, Clone)]
pub struct BoxQp {
    /// Settings used by [`BoxQp::solve`].
    pub settings: BoxQpSettings,
    n: usize,
    grad: Vec<f64>,
    search: Vec<f64>,
    candidate: Vec<f64>,
    clamped: Vec<bool>,
    free_index: Vec<usize>,
    n_free: usize,
    factor: Vec<f64>,
    rhs: Vec<f64>,
}

impl BoxQp {
    /// A workspace for `n` variables with default settings.
    pub fn new(n: usize) -> BoxQp {
        BoxQp {
            settings: BoxQpSettings::default(),
            n,
            grad: vec![0.0; n],
            search: vec![0.0; n],
            candidate: vec![0.0; n],
            clamped: vec![false; n],
            free_index: Vec::with_capacity(n),
            n_free: 0,
            factor: vec![0.0; n * n],
            rhs: vec![0.0; n],
        }
    }

    /// Number of variables.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Indices of the free components of the last solution, ascending.
    pub fn free_indices(&self) -> &[usize] {
        &self.free_index[..self.n_free]
    }

    /// Whether component `i` was free (not at an active bound) in the last solution.
    pub fn is_free(&self, i: usize) -> bool {
        !self.clamped[i]
    }

    /// The lower Cholesky factor `L` of the free block `H_FF = L Lᵀ` of the last solution
    /// (row-major, `n_free × n_free`).
    pub fn free_factor(&self) -> &[f64] {
        &self.factor[..self.n_free * self.n_free]
    }

    /// Solves `H_FF y = b` in place with the free-block factor (`b` has `n_free` entries).
    pub fn solve_free(&self, b: &mut [f64]) {
        cholesky_solve(self.free_factor(), self.n_free, b);
    }

    fn value(h: &[f64], g: &[f64], x: &[f64], n: usize) -> f64 {
        let mut v = 0.0;
        for i in 0..n {
            let hx: f64 = (0..n).map(|j| h[i * n + j] * x[j]).sum();
            v += x[i] * (0.5 * hx + g[i]);
        }
        v
    }

    /// Factorizes `H` on the current free set into `self.factor`.
    fn factorize(&mut self, h: &[f64]) -> bool {
        let n = self.n;
        self.free_index.clear();
        self.free_index.extend((0..n).filter(|&i| !self.clamped[i]));
        let nf = self.free_index.len();
        self.n_free = nf;
        for (a, &i) in self.free_index.iter().enumerate() {
            for (b, &j) in self.free_index.iter().enumerate() {
                self.factor[a * nf + b] = h[i * n + j];
            }
        }
        cholesky_in_place(&mut self.factor[..nf * nf], nf)
    }

    fn update_clamped(&mut self, x: &[f64], lower: &[f64], upper: &[f64]) -> bool {
        let mut changed = false;
        for i in 0..self.n {
            let c = (x[i] <= lower[i] && self.grad[i] > 0.0)
                || (x[i] >= upper[i] && self.grad[i] < 0.0);
            changed |= c != self.clamped[i];
            self.clamped[i] = c;
        }
        changed
    }

    fn gradient(&mut self, h: &[f64], g: &[f64], x: &[f64]) {
        let n = self.n;
        for i in 0..n {
            self.grad[i] = g[i] + (0..n).map(|j| h[i * n + j] * x[j]).sum::<f64>();
        }
    }

    /// Solves the box QP. `h` is the `n × n` row-major Hessian (symmetric), `g` the linear
    /// term; `lower`/`upper` may hold ±∞. `x` is the warm start on entry (clamped into the box)
    /// and the solution on exit.
    pub fn solve(
        &mut self,
        h: &[f64],
        g: &[f64],
        lower: &[f64],
        upper: &[f64],
        x: &mut [f64],
    ) -> BoxQpOutcome {
        let n = self.n;
        let mut outcome = BoxQpOutcome {
            status: BoxQpStatus::MaxIterations,
            iterations: 0,
            factorizations: 0,
            n_free: 0,
        };
        let valid = h.len() == n * n
            && g.len() == n
            && lower.len() == n
            && upper.len() == n
            && x.len() == n
            && (0..n).all(|i| lower[i] <= upper[i] && !lower[i].is_nan() && !upper[i].is_nan())
            && h.iter().chain(g).all(|v| v.is_finite());
        if !valid {
            outcome.status = BoxQpStatus::InvalidInput;
            return outcome;
        }
        for i in 0..n {
            if !x[i].is_finite() {
                x[i] = 0.0;
            }
            x[i] = x[i].clamp(lower[i], upper[i]);
        }
        self.clamped.iter_mut().for_each(|c| *c = false);
        let mut value = Self::value(h, g, x, n);
        let mut previous = value;
        let s = self.settings;
        for iteration in 0..s.max_iterations {
            outcome.iterations = iteration + 1;
            if iteration > 0 && previous - value < s.min_relative_improvement * previous.abs() {
                outcome.status = BoxQpStatus::SmallImprovement;
                break;
            }
            previous = value;
            self.gradient(h, g, x);
            let changed = self.update_clamped(x, lower, upper);
            if self.clamped.iter().all(|&c| c) {
                outcome.status = BoxQpStatus::AllClamped;
                self.n_free = 0;
                self.free_index.clear();
                break;
            }
            if iteration == 0 || changed {
                outcome.factorizations += 1;
                if !self.factorize(h) {
                    outcome.status = BoxQpStatus::NotPositiveDefinite;
                    outcome.n_free = self.n_free;
                    return outcome;
                }
            }
            let grad_norm = self
                .free_index
                .iter()
                .map(|&i| self.grad[i] * self.grad[i])
                .sum::<f64>()
                .sqrt();
            if grad_norm < s.min_gradient {
                outcome.status = BoxQpStatus::Converged;
                break;
            }
            // Newton point on the free subspace with the clamped components fixed:
            // x_F* = -H_FF⁻¹ (g_F + H_FC x_C); search = x* - x on F, 0 on C.
            let nf = self.n_free;
            for (a, &i) in self.free_index.iter().enumerate() {
                let mut r = g[i];
                for j in 0..n {
                    if self.clamped[j] {
                        r += h[i * n + j] * x[j];
                    }
                }
                self.rhs[a] = -r;
            }
            cholesky_solve(&self.factor[..nf * nf], nf, &mut self.rhs[..nf]);
            self.search.iter_mut().for_each(|v| *v = 0.0);
            for (a, &i) in self.free_index.iter().enumerate() {
                self.search[i] = self.rhs[a] - x[i];
            }
            let sdotg = dot(&self.search, &self.grad);
            if sdotg >= 0.0 {
                // Already at the free-subspace minimum up to rounding.
                outcome.status = BoxQpStatus::Converged;
                break;
            }
            // Projected backtracking line search.
            let mut step = 1.0;
            let accepted = loop {
                for i in 0..n {
                    self.candidate[i] = (x[i] + step * self.search[i]).clamp(lower[i], upper[i]);
                }
                let v = Self::value(h, g, &self.candidate, n);
                if (v - value) / (step * sdotg) >= s.armijo {
                    value = v;
                    break true;
                }
                step *= s.step_decrease;
                if step < s.min_step {
                    break false;
                }
            };
            if !accepted {
                outcome.status = BoxQpStatus::LineSearchFailed;
                break;
            }
            x.copy_from_slice(&self.candidate);
        }
        // Make the reported free set and factor those of the returned point.
        if outcome.status != BoxQpStatus::AllClamped {
            self.gradient(h, g, x);
            if self.update_clamped(x, lower, upper) || outcome.factorizations == 0 {
                if self.clamped.iter().all(|&c| c) {
                    self.n_free = 0;
                    self.free_index.clear();
                    outcome.status = BoxQpStatus::AllClamped;
                } else {
                    outcome.factorizations += 1;
                    if !self.factorize(h) {
                        outcome.status = BoxQpStatus::NotPositiveDefinite;
                    }
                }
            }
        }
        outcome.n_free = self.n_free;
        outcome
    }
}

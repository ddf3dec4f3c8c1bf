//! Costs as sums of named terms: each term is a slice of a residual vector `r(x, u)` (computed
//! from the simulation by a [`Residual`]) passed through a [`Norm`] and weighted. Derivatives are
//! Gauss-Newton: `l_x = Σ w Rxᵀ ∇n`, `l_xx = Σ w Rxᵀ ∇²n Rx`, … from the residual Jacobians that
//! the finite-difference sweep returns with A and B.

use nalgebra::{DMatrix, DVector};

use super::norm::Norm;

pub use crate::sim::linearize::Residual;

/// One named cost term: `weight · norm(r[offset .. offset + dim])`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Term {
    /// Name, for statistics and plots.
    pub name: String,
    /// Number of residual components the term reads.
    pub dim: usize,
    /// The norm.
    pub norm: Norm,
    /// Weight (≥ 0).
    pub weight: f64,
}

impl Term {
    /// A term over `dim` residual components.
    pub fn new(name: impl Into<String>, dim: usize, norm: Norm, weight: f64) -> Term {
        Term {
            name: name.into(),
            dim,
            norm,
            weight,
        }
    }
}

/// Errors in a cost definition.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum CostError {
    /// The terms read a different number of components than the residual provides.
    #[error("the cost terms read {terms} residual components, the residual provides {residual}")]
    DimensionMismatch {
        /// Sum of the terms' dims.
        terms: usize,
        /// The residual's dim.
        residual: usize,
    },
    /// A weight is negative or not finite, or a norm parameter is invalid.
    #[error("cost term {name:?}: {reason}")]
    InvalidTerm {
        /// The term.
        name: String,
        /// What is wrong.
        reason: String,
    },
}

/// The terms of one kind of knot (running or terminal), read from consecutive slices of the
/// residual vector, with the scratch buffers their derivatives need.
#[derive(Debug, Clone)]
pub struct Terms {
    terms: Vec<Term>,
    dim: usize,
    grad: Vec<f64>,
    hess: Vec<f64>,
    r_grad: Vec<f64>,
    weighted: Vec<f64>,
    scratch: Scratch,
}

/// Column-major work matrices of the quadratization, sized on first use.
#[derive(Debug, Clone, Default)]
struct Scratch {
    rx: DMatrix<f64>,
    ru: DMatrix<f64>,
    wrx: DMatrix<f64>,
    wru: DMatrix<f64>,
    wrx_t: DMatrix<f64>,
    wru_t: DMatrix<f64>,
    lxx: DMatrix<f64>,
    luu: DMatrix<f64>,
    lux: DMatrix<f64>,
    g: DVector<f64>,
    lx: DVector<f64>,
    lu: DVector<f64>,
}

impl Scratch {
    fn fit(&mut self, nr: usize, nx: usize, nu: usize) {
        if self.rx.shape() != (nr, nx) || self.ru.shape() != (nr, nu) {
            *self = Scratch {
                rx: DMatrix::zeros(nr, nx),
                ru: DMatrix::zeros(nr, nu),
                wrx: DMatrix::zeros(nr, nx),
                wru: DMatrix::zeros(nr, nu),
                wrx_t: DMatrix::zeros(nx, nr),
                wru_t: DMatrix::zeros(nu, nr),
                lxx: DMatrix::zeros(nx, nx),
                luu: DMatrix::zeros(nu, nu),
                lux: DMatrix::zeros(nu, nx),
                g: DVector::zeros(nr),
                lx: DVector::zeros(nx),
                lu: DVector::zeros(nu),
            };
        }
    }
}

impl Terms {
    /// Checks the terms against the residual dimension they will read.
    pub fn new(terms: Vec<Term>, residual_dim: usize) -> Result<Terms, CostError> {
        let dim: usize = terms.iter().map(|t| t.dim).sum();
        if dim != residual_dim {
            return Err(CostError::DimensionMismatch {
                terms: dim,
                residual: residual_dim,
            });
        }
        for t in &terms {
            if !(t.weight.is_finite() && t.weight >= 0.0) {
                return Err(CostError::InvalidTerm {
                    name: t.name.clone(),
                    reason: format!("weight {} must be finite and ≥ 0", t.weight),
                });
            }
            t.norm.validate().map_err(|e| CostError::InvalidTerm {
                name: t.name.clone(),
                reason: e.to_string(),
            })?;
        }
        let max_dim = terms.iter().map(|t| t.dim).max().unwrap_or(0);
        Ok(Terms {
            terms,
            dim,
            grad: vec![0.0; max_dim],
            hess: vec![0.0; max_dim * max_dim],
            r_grad: vec![0.0; dim],
            weighted: vec![0.0; dim * dim],
            scratch: Scratch::default(),
        })
    }

    /// The terms.
    pub fn terms(&self) -> &[Term] {
        &self.terms
    }

    /// Total residual dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The cost at residual `r`.
    pub fn value(&self, r: &[f64]) -> f64 {
        let mut offset = 0;
        let mut total = 0.0;
        for t in &self.terms {
            total += t.weight * t.norm.value(&r[offset..offset + t.dim]);
            offset += t.dim;
        }
        total
    }

    /// Each term's weighted value at `r`, in order.
    pub fn values<'a>(&'a self, r: &'a [f64]) -> impl Iterator<Item = (&'a str, f64)> + 'a {
        let mut offset = 0;
        self.terms.iter().map(move |t| {
            let v = t.weight * t.norm.value(&r[offset..offset + t.dim]);
            offset += t.dim;
            (t.name.as_str(), v)
        })
    }

    /// Gauss-Newton quadratization at residual `r` with Jacobians `rx` (dim × nx) and `ru`
    /// (dim × nu, may be empty with nu = 0): writes `lx` (nx), `lu` (nu), `lxx` (nx × nx), `luu`
    /// (nu × nu), `lux` (nu × nx), all row-major, and returns the value.
    #[allow(clippy::too_many_arguments)]
    pub fn quadratize(
        &mut self,
        r: &[f64],
        rx: &[f64],
        ru: &[f64],
        nx: usize,
        nu: usize,
        lx: &mut [f64],
        lu: &mut [f64],
        lxx: &mut [f64],
        luu: &mut [f64],
        lux: &mut [f64],
    ) -> f64 {
        let nr = self.dim;
        // Block-diagonal Hessian W (nr × nr) and gradient g (nr) of the weighted norms in r.
        let w = &mut self.weighted[..nr * nr];
        w.iter_mut().for_each(|v| *v = 0.0);
        let r_grad = &mut self.r_grad[..nr];
        let mut value = 0.0;
        let mut offset = 0;
        for t in &self.terms {
            let d = t.dim;
            let slice = &r[offset..offset + d];
            value += t.weight
                * t.norm
                    .derivatives(slice, &mut self.grad[..d], &mut self.hess[..d * d]);
            for i in 0..d {
                r_grad[offset + i] = t.weight * self.grad[i];
                for j in 0..d {
                    w[(offset + i) * nr + offset + j] = t.weight * self.hess[i * d + j];
                }
            }
            offset += d;
        }
        // With the residual Jacobians as matrices: lx = Rxᵀ g, lxx = Rxᵀ W Rx, luu = Ruᵀ W Ru,
        // lux = Ruᵀ W Rx, with W Rx formed block by block (W is block diagonal).
        let sc = &mut self.scratch;
        sc.fit(nr, nx, nu);
        for i in 0..nr {
            for c in 0..nx {
                sc.rx[(i, c)] = rx[i * nx + c];
            }
            for c in 0..nu {
                sc.ru[(i, c)] = ru[i * nu + c];
            }
            sc.g[i] = r_grad[i];
        }
        let mut offset = 0;
        for t in &self.terms {
            let d = t.dim;
            let diagonal = matches!(
                t.norm,
                Norm::Quadratic | Norm::SmoothAbs { .. } | Norm::Cosh { .. }
            );
            for i in offset..offset + d {
                if diagonal {
                    let wii = w[i * nr + i];
                    for c in 0..nx {
                        sc.wrx[(i, c)] = wii * sc.rx[(i, c)];
                    }
                    for c in 0..nu {
                        sc.wru[(i, c)] = wii * sc.ru[(i, c)];
                    }
                    continue;
                }
                for c in 0..nx {
                    sc.wrx[(i, c)] = (offset..offset + d)
                        .map(|j| w[i * nr + j] * sc.rx[(j, c)])
                        .sum();
                }
                for c in 0..nu {
                    sc.wru[(i, c)] = (offset..offset + d)
                        .map(|j| w[i * nr + j] * sc.ru[(j, c)])
                        .sum();
                }
            }
            offset += d;
        }
        sc.lx.gemv_tr(1.0, &sc.rx, &sc.g, 0.0);
        sc.lu.gemv_tr(1.0, &sc.ru, &sc.g, 0.0);
        // Plain gemms (blocked kernels) on explicit transposes.
        sc.wrx.transpose_to(&mut sc.wrx_t);
        sc.wru.transpose_to(&mut sc.wru_t);
        sc.lxx.gemm(1.0, &sc.wrx_t, &sc.rx, 0.0);
        sc.luu.gemm(1.0, &sc.wru_t, &sc.ru, 0.0);
        sc.lux.gemm(1.0, &sc.wru_t, &sc.rx, 0.0);
        lx[..nx].copy_from_slice(sc.lx.as_slice());
        lu[..nu].copy_from_slice(sc.lu.as_slice());
        for a in 0..nx {
            for b in 0..nx {
                lxx[a * nx + b] = sc.lxx[(a, b)];
            }
        }
        for a in 0..nu {
            for b in 0..nu {
                luu[a * nu + b] = sc.luu[(a, b)];
            }
            for b in 0..nx {
                lux[a * nx + b] = sc.lux[(a, b)];
            }
        }
        value
    }
}

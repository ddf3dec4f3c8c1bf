//! Costs as sums of named terms: each term is a slice of a residual vector `r(x, u)` (computed
//! from the simulation by a [`Residual`]) passed through a [`Norm`] and weighted. Derivatives are
//! Gauss-Newton: `l_x = Σ w Rxᵀ ∇n`, `l_xx = Σ w Rxᵀ ∇²n Rx`, … from the residual Jacobians that
//! the finite-difference sweep returns with A and B.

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
            t.norm.validate().map_err(|reason| CostError::InvalidTerm {
                name: t.name.clone(),
                reason,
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
        // lx = Rxᵀ g, lu = Ruᵀ g
        for c in 0..nx {
            lx[c] = (0..nr).map(|i| rx[i * nx + c] * r_grad[i]).sum();
        }
        for c in 0..nu {
            lu[c] = (0..nr).map(|i| ru[i * nu + c] * r_grad[i]).sum();
        }
        // lxx = Rxᵀ W Rx, luu = Ruᵀ W Ru, lux = Ruᵀ W Rx, exploiting W's block diagonal.
        lxx[..nx * nx].iter_mut().for_each(|v| *v = 0.0);
        luu[..nu * nu].iter_mut().for_each(|v| *v = 0.0);
        lux[..nu * nx].iter_mut().for_each(|v| *v = 0.0);
        let mut offset = 0;
        for t in &self.terms {
            for i in offset..offset + t.dim {
                for j in offset..offset + t.dim {
                    let wij = w[i * nr + j];
                    if wij == 0.0 {
                        continue;
                    }
                    for a in 0..nx {
                        let xa = rx[i * nx + a] * wij;
                        if xa != 0.0 {
                            for b in 0..nx {
                                lxx[a * nx + b] += xa * rx[j * nx + b];
                            }
                        }
                    }
                    for a in 0..nu {
                        let ua = ru[i * nu + a] * wij;
                        if ua != 0.0 {
                            for b in 0..nu {
                                luu[a * nu + b] += ua * ru[j * nu + b];
                            }
                            for b in 0..nx {
                                lux[a * nx + b] += ua * rx[j * nx + b];
                            }
                        }
                    }
                }
            }
            offset += t.dim;
        }
        value
    }
}

//! Norms that turn a residual vector `r` into a scalar cost, with analytic gradients and
//! positive-semidefinite Hessians (for Gauss-Newton: the Hessian of the norm in `r`, never the
//! second derivative of the residual).

/// A norm of a residual. Vector norms act on `s = ‖r‖²`; the others are sums over components.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Norm {
    /// `½‖r‖²`.
    Quadratic,
    /// `Σᵢ √(rᵢ² + α²) − α`: quadratic near 0, linear (|rᵢ|) far away, per component.
    SmoothAbs {
        /// Transition scale α > 0 (units of r).
        alpha: f64,
    },
    /// `√(‖r‖² + α²) − α`: the pseudo-Huber norm of the whole vector (a smooth distance).
    L2 {
        /// Transition scale α > 0 (units of r).
        alpha: f64,
    },
    /// `l2·‖r‖² + l1·log(‖r‖² + α)`: the GPS end-effector cost (sharp near 0).
    L1L2Log {
        /// Weight of the log term.
        l1: f64,
        /// Weight of the squared term.
        l2: f64,
        /// Offset α > 0 inside the log (units of r²).
        alpha: f64,
    },
    /// `l2·‖r‖² + l1·√(‖r‖² + α)`: the square-root variant of the GPS cost.
    L1L2Sqrt {
        /// Weight of the square-root term.
        l1: f64,
        /// Weight of the squared term.
        l2: f64,
        /// Offset α > 0 inside the root (units of r²).
        alpha: f64,
    },
    /// `Σᵢ α²(cosh(rᵢ/α) − 1)`: quadratic near 0, exponential far away.
    Cosh {
        /// Scale α > 0 (units of r).
        alpha: f64,
    },
}

impl Norm {
    /// Checks the parameters: α > 0 and finite; l1, l2 ≥ 0. Errors: a
    /// [`crate::settings::SettingError`] naming the norm and its parameters.
    pub fn validate(&self) -> Result<(), crate::settings::SettingError> {
        let ok = |alpha: f64| alpha.is_finite() && alpha > 0.0;
        let ok_weight = |w: f64| w.is_finite() && w >= 0.0;
        let valid = match *self {
            Norm::Quadratic => true,
            Norm::SmoothAbs { alpha } | Norm::L2 { alpha } | Norm::Cosh { alpha } => ok(alpha),
            Norm::L1L2Log { l1, l2, alpha } | Norm::L1L2Sqrt { l1, l2, alpha } => {
                ok(alpha) && ok_weight(l1) && ok_weight(l2)
            }
        };
        if valid {
            Ok(())
        } else {
            Err(crate::settings::SettingError::new(
                "norm",
                format!("{self:?}"),
                "needs α > 0 and finite, l1 and l2 finite and ≥ 0",
            ))
        }
    }

    /// `f(s)`, `f'(s)`, `f''(s)` of a vector norm written as a function of `s = ‖r‖²`.
    fn of_squared(&self, s: f64) -> Option<(f64, f64, f64)> {
        Some(match *self {
            Norm::Quadratic => (0.5 * s, 0.5, 0.0),
            Norm::L2 { alpha } => {
                let q = (s + alpha * alpha).sqrt();
                (q - alpha, 0.5 / q, -0.25 / (q * q * q))
            }
            Norm::L1L2Log { l1, l2, alpha } => {
                let t = s + alpha;
                (l2 * s + l1 * t.ln(), l2 + l1 / t, -l1 / (t * t))
            }
            Norm::L1L2Sqrt { l1, l2, alpha } => {
                let q = (s + alpha).sqrt();
                (l2 * s + l1 * q, l2 + 0.5 * l1 / q, -0.25 * l1 / (q * q * q))
            }
            Norm::SmoothAbs { .. } | Norm::Cosh { .. } => return None,
        })
    }

    /// Per-component value, first and second derivative of an elementwise norm.
    fn elementwise(&self, r: f64) -> (f64, f64, f64) {
        match *self {
            Norm::SmoothAbs { alpha } => {
                let q = (r * r + alpha * alpha).sqrt();
                (q - alpha, r / q, alpha * alpha / (q * q * q))
            }
            Norm::Cosh { alpha } => {
                let z = r / alpha;
                (alpha * alpha * (z.cosh() - 1.0), alpha * z.sinh(), z.cosh())
            }
            _ => unreachable!("vector norms go through of_squared"),
        }
    }

    /// The value at `r`.
    pub fn value(&self, r: &[f64]) -> f64 {
        match self.of_squared(r.iter().map(|v| v * v).sum()) {
            Some((f, _, _)) => f,
            None => r.iter().map(|&v| self.elementwise(v).0).sum(),
        }
    }

    /// Writes the gradient (length `r.len()`) and a positive-semidefinite Hessian (row-major,
    /// `r.len()²`) at `r`, and returns the value. For the non-convex GPS forms the Hessian's
    /// eigenvalue along `r` is clamped at 0 (the others are positive already).
    pub fn derivatives(&self, r: &[f64], grad: &mut [f64], hess: &mut [f64]) -> f64 {
        let n = r.len();
        hess[..n * n].iter_mut().for_each(|h| *h = 0.0);
        let s: f64 = r.iter().map(|v| v * v).sum();
        match self.of_squared(s) {
            Some((f, f1, f2)) => {
                // ∇ = 2 f' r, ∇² = a I + b r rᵀ with a = 2 f', b = 4 f''.
                for i in 0..n {
                    grad[i] = 2.0 * f1 * r[i];
                }
                let a = 2.0 * f1;
                let mut b = 4.0 * f2;
                if s > 0.0 {
                    b = b.max(-a / s);
                }
                for i in 0..n {
                    for j in 0..n {
                        hess[i * n + j] = b * r[i] * r[j];
                    }
                    hess[i * n + i] += a;
                }
                f
            }
            None => {
                let mut f = 0.0;
                for i in 0..n {
                    let (v, d1, d2) = self.elementwise(r[i]);
                    f += v;
                    grad[i] = d1;
                    hess[i * n + i] = d2;
                }
                f
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all_norms() -> Vec<Norm> {
        vec![
            Norm::Quadratic,
            Norm::SmoothAbs { alpha: 0.3 },
            Norm::L2 { alpha: 0.2 },
            Norm::L1L2Log {
                l1: 0.1,
                l2: 10.0,
                alpha: 1e-5,
            },
            Norm::L1L2Sqrt {
                l1: 1.0,
                l2: 0.5,
                alpha: 0.01,
            },
            Norm::Cosh { alpha: 0.7 },
        ]
    }

    #[test]
    fn gradients_match_finite_differences() {
        let r = [0.3, -0.8, 0.05];
        for norm in all_norms() {
            let mut grad = [0.0; 3];
            let mut hess = [0.0; 9];
            let f = norm.derivatives(&r, &mut grad, &mut hess);
            assert!((f - norm.value(&r)).abs() < 1e-14);
            for i in 0..3 {
                let h = 1e-6;
                let mut plus = r;
                let mut minus = r;
                plus[i] += h;
                minus[i] -= h;
                let fd = (norm.value(&plus) - norm.value(&minus)) / (2.0 * h);
                assert!(
                    (fd - grad[i]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "{norm:?} {i}"
                );
            }
        }
    }

    #[test]
    fn convex_norms_have_their_exact_hessian_and_all_are_psd() {
        let r = [0.3, -0.8, 0.05];
        for norm in all_norms() {
            let mut grad = [0.0; 3];
            let mut hess = [0.0; 9];
            norm.derivatives(&r, &mut grad, &mut hess);
            // PSD: vᵀ H v ≥ 0 for a few directions, including r itself.
            for v in [r, [1.0, 0.0, 0.0], [0.2, 0.5, -1.0]] {
                let q: f64 = (0..3)
                    .map(|i| (0..3).map(|j| v[i] * hess[i * 3 + j] * v[j]).sum::<f64>())
                    .sum();
                assert!(q >= -1e-12, "{norm:?}");
            }
            let convex = !matches!(norm, Norm::L1L2Log { .. } | Norm::L1L2Sqrt { .. });
            if convex {
                // Exact Hessian: central differences of the gradient.
                for j in 0..3 {
                    let h = 1e-5;
                    let (mut gp, mut gm) = ([0.0; 3], [0.0; 3]);
                    let mut scratch = [0.0; 9];
                    let mut plus = r;
                    let mut minus = r;
                    plus[j] += h;
                    minus[j] -= h;
                    norm.derivatives(&plus, &mut gp, &mut scratch);
                    norm.derivatives(&minus, &mut gm, &mut scratch);
                    for i in 0..3 {
                        let fd = (gp[i] - gm[i]) / (2.0 * h);
                        assert!(
                            (fd - hess[i * 3 + j]).abs() < 1e-5 * (1.0 + fd.abs()),
                            "{norm:?} ({i},{j}): {fd} vs {}",
                            hess[i * 3 + j]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn bad_parameters_are_rejected() {
        assert!(Norm::L2 { alpha: 0.0 }.validate().is_err());
        assert!(
            Norm::L1L2Log {
                l1: -1.0,
                l2: 1.0,
                alpha: 1.0
            }
            .validate()
            .is_err()
        );
        assert!(Norm::Cosh { alpha: 1.0 }.validate().is_ok());
    }
}

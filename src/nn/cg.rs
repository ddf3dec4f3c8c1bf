//! Conjugate gradient for `A x = b` with a symmetric positive-definite `A` given only as a
//! product `v ↦ A v` (a Fisher-vector product, for natural-gradient steps).

use super::scalar::Real;

/// How a conjugate-gradient solve ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CgReport {
    /// Iterations run.
    pub iterations: usize,
    /// `rᵀr` at the end.
    pub residual_norm2: f64,
    /// Whether `rᵀr` fell below the tolerance (otherwise the iteration limit stopped it, or
    /// the operator showed non-positive curvature, in which case `x` is the last good iterate).
    pub converged: bool,
}

/// Solves `A x = b` from `x = 0` (mjrl's choice), for at most `iterations` iterations or until
/// `rᵀr < residual_tolerance`. `product(v, out)` writes `A v` to `out`.
///
/// Panics if `x` and `b` have different lengths.
pub fn conjugate_gradient<T: Real>(
    mut product: impl FnMut(&[T], &mut [T]),
    b: &[T],
    x: &mut [T],
    iterations: usize,
    residual_tolerance: f64,
) -> CgReport {
    assert_eq!(x.len(), b.len(), "x and b lengths");
    let n = b.len();
    x.fill(T::zero());
    let mut r = b.to_vec();
    let mut p = b.to_vec();
    let mut ap = vec![T::zero(); n];
    let dot =
        |a: &[T], c: &[T]| -> f64 { a.iter().zip(c).map(|(u, v)| u.as_f64() * v.as_f64()).sum() };
    let mut rr = dot(&r, &r);
    let mut report = CgReport {
        iterations: 0,
        residual_norm2: rr,
        converged: rr < residual_tolerance,
    };
    for it in 0..iterations {
        if rr < residual_tolerance {
            report.converged = true;
            break;
        }
        product(&p, &mut ap);
        let pap = dot(&p, &ap);
        if pap.is_nan() || pap <= 0.0 {
            break;
        }
        let alpha = rr / pap;
        let a = T::lit(alpha);
        for i in 0..n {
            x[i] += a * p[i];
            r[i] -= a * ap[i];
        }
        let rr_new = dot(&r, &r);
        let beta = T::lit(rr_new / rr);
        for i in 0..n {
            p[i] = r[i] + beta * p[i];
        }
        rr = rr_new;
        report.iterations = it + 1;
        report.residual_norm2 = rr;
        report.converged = rr < residual_tolerance;
    }
    report
}

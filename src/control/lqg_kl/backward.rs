//! The backward pass of the LQG-KL step at a fixed η (max-entropy LQG relative to the
//! reference controller; the maths in the module's docs).

use nalgebra::{DMatrix, DVector};

use super::affine::Affine;
use super::{LqgKlError, QuadraticCost};
use crate::control::dynamics::LinearGaussianDynamics;
use crate::control::tvlg::LinearGaussianController;

/// The step's problem in coordinates relative to the reference controller, prepared once for
/// every η: with u = K̄x + k̄ + v and w = [x; v] (z = T w + s, T = [[I, 0], [K̄, I]],
/// s = [0; k̄]) the penalty −log p̄(u|x) is ½ vᵀP̄v, free of x, the cost is
/// ½ wᵀ(TᵀCT)w + (Tᵀ(Cs + c))ᵀw + const, and the dynamics x' = G w + g with G = F T (the
/// reference's closed loop) and g = F s + f. In absolute coordinates the penalty's
/// K̄ᵀP̄K̄ (large where Σ̄ is small and K̄ large) enters Q_xx and cancels against Q_xu K in V_xx,
/// and the rounding left over grows through unstable fitted dynamics until no η repairs it;
/// here at η → ∞ every Q is exactly the penalty and V stays 0.
pub(super) struct Relative {
    /// Per step: TᵀCT, Tᵀ(Cs + c), P̄.
    cost: Vec<(DMatrix<f64>, DVector<f64>, DMatrix<f64>)>,
    /// Per step but the last: G, g.
    dynamics: Vec<(DMatrix<f64>, DVector<f64>)>,
}

impl Relative {
    pub(super) fn new(
        dynamics: &LinearGaussianDynamics,
        cost: &QuadraticCost,
        reference: Option<&Affine>,
    ) -> Relative {
        let (dx, du) = (dynamics.dx, dynamics.du);
        let steps = cost.hessian.len();
        let transform = |t: usize| {
            let mut tm = DMatrix::identity(dx + du, dx + du);
            let mut s = DVector::zeros(dx + du);
            if let Some(r) = reference {
                tm.view_mut((dx, 0), (du, dx)).copy_from(&r.gain[t]);
                s.rows_mut(dx, du).copy_from(&r.bias[t]);
            }
            (tm, s)
        };
        let mut out = Relative {
            cost: Vec::with_capacity(steps),
            dynamics: Vec::with_capacity(steps.saturating_sub(1)),
        };
        for t in 0..steps {
            let (tm, s) = transform(t);
            let c = &cost.hessian[t];
            let cw = tm.transpose() * c * &tm;
            let cw = (&cw + cw.transpose()) * 0.5;
            let lw = tm.transpose() * (c * &s + &cost.gradient[t]);
            let p = match reference {
                // `check` refused a reference whose Σ is not positive definite.
                Some(r) => r.cov[t]
                    .clone()
                    .cholesky()
                    .map_or_else(|| DMatrix::zeros(du, du), |c| c.inverse()),
                None => DMatrix::zeros(du, du),
            };
            out.cost.push((cw, lw, p));
            if t + 1 < steps {
                let f = &dynamics.fm[t];
                out.dynamics.push((f * &tm, f * &s + &dynamics.fv[t]));
            }
        }
        out
    }
}

/// One backward pass at a fixed η (raised while Q_uu is not positive definite); returns the
/// controller and the η used.
///
/// Errors: [`LqgKlError::Diverged`]; [`LqgKlError::Dimension`] for sizes that do not fit or
/// a reference without an absolute linear form (nq ≠ nv).
pub fn backward(
    dynamics: &LinearGaussianDynamics,
    cost: &QuadraticCost,
    reference: &LinearGaussianController,
    eta: f64,
) -> Result<(LinearGaussianController, f64), LqgKlError> {
    let affine = Affine::of(reference)?;
    check(dynamics, cost, &affine)?;
    let (c, eta) = backward_relative(&Relative::new(dynamics, cost, Some(&affine)), &affine, eta)?;
    Ok((c.to_controller(&reference.shape())?, eta))
}

pub(super) fn backward_relative(
    problem: &Relative,
    reference: &Affine,
    eta: f64,
) -> Result<(Affine, f64), LqgKlError> {
    let (eta0, mut delta, mut eta) = (eta, 1e-4, eta);
    loop {
        match backward_once(problem, eta) {
            Ok(mut c) => {
                for t in 0..c.steps() {
                    c.gain[t] += &reference.gain[t];
                    c.bias[t] += &reference.bias[t];
                }
                return Ok((c, eta));
            }
            Err(step) => {
                eta = eta0 + delta;
                delta *= 2.0;
                if eta >= 1e16 || !eta.is_finite() {
                    return Err(LqgKlError::Diverged { step });
                }
            }
        }
    }
}

/// The backward pass in the coordinates of [`Relative`]: the gains and biases returned are
/// those of v (add the reference's for the absolute controller).
pub(super) fn backward_once(problem: &Relative, eta: f64) -> Result<Affine, usize> {
    let steps = problem.cost.len();
    let du = problem.cost[0].2.nrows();
    let dx = problem.cost[0].0.nrows() - du;
    let mut out = Affine::initial(dx, du, steps, 1.0);
    let mut v_xx = DMatrix::zeros(dx, dx);
    let mut v_x = DVector::zeros(dx);
    for t in (0..steps).rev() {
        let (cw, lw, p) = &problem.cost[t];
        let mut q_zz = cw / eta;
        let mut q_z = lw / eta;
        {
            let mut q_uu = q_zz.view_mut((dx, dx), (du, du));
            q_uu += p;
        }
        if t + 1 < steps {
            let (g, gv) = &problem.dynamics[t];
            q_zz += g.transpose() * &v_xx * g;
            q_z += g.transpose() * (&v_x + &v_xx * gv);
        }
        q_zz = (&q_zz + q_zz.transpose()) * 0.5;
        let q_uu = q_zz.view((dx, dx), (du, du)).into_owned();
        let q_ux = q_zz.view((dx, 0), (du, dx)).into_owned();
        let q_xx = q_zz.view((0, 0), (dx, dx)).into_owned();
        let q_u = q_z.rows(dx, du).into_owned();
        let q_x = q_z.rows(0, dx).into_owned();
        if q_uu.iter().any(|v| !v.is_finite()) {
            return Err(t);
        }
        let chol = q_uu.clone().cholesky().ok_or(t)?;
        let gain = -chol.solve(&q_ux);
        let bias = -chol.solve(&q_u);
        let cov = chol.inverse();
        v_xx = &q_xx + q_ux.transpose() * &gain;
        v_xx = (&v_xx + v_xx.transpose()) * 0.5;
        v_x = &q_x + q_ux.transpose() * &bias;
        out.gain[t] = gain;
        out.bias[t] = bias;
        out.cov[t] = (&cov + cov.transpose()) * 0.5;
    }
    Ok(out)
}

pub(super) fn check(
    dynamics: &LinearGaussianDynamics,
    cost: &QuadraticCost,
    reference: &Affine,
) -> Result<(), LqgKlError> {
    let steps = reference.steps();
    let (dx, du) = (dynamics.dx, dynamics.du);
    let fits = dynamics.fm.len() == steps
        && cost.hessian.len() == steps
        && cost.gradient.len() == steps
        && cost.constant.len() == steps
        && reference.bias.len() == steps
        && reference.cov.len() == steps
        && reference.gain.iter().all(|k| k.shape() == (du, dx))
        && cost.hessian.iter().all(|c| c.shape() == (dx + du, dx + du));
    if fits && steps > 0 {
        // A reference Σ that is not positive definite has no KL (the divergence is infinite)
        // and no penalty: refused, rather than replaced by a stand-in precision.
        if let Some(step) = reference
            .cov
            .iter()
            .position(|c| c.iter().any(|v| !v.is_finite()) || c.clone().cholesky().is_none())
        {
            return Err(LqgKlError::NotPositiveDefinite {
                what: "the reference controller's Σ",
                step,
            });
        }
        Ok(())
    } else {
        Err(LqgKlError::Dimension(format!(
            "dynamics of {} steps (dx {dx}, du {du}), a cost of {} steps, a reference controller \
             of {steps} steps: they must agree",
            dynamics.fm.len(),
            cost.hessian.len()
        )))
    }
}

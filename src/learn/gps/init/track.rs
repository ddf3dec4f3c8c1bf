//! GPS's initial controller as a stabilizing tracker of a demonstration (NIPS 2014 started
//! the walker "from a demonstration with a known stabilizing controller"): the task's iLQG
//! plan on the true model is the demonstration (x̄_t, ū_t), and time-varying LQR on the true
//! model linearized along it, with a cost on every coordinate's deviation, is the controller
//! that holds the system to it.
//!
//! The plan's own feedback (`init = "plan"`) comes from the task's cost, which on the walker
//! weighs only the torso's speed, height and pitch: the legs' deviations cost nothing, and its
//! gains let a small push grow. The tracker's cost, per step t (x = [qpos; qvel; act]):
//!
//! ```text
//!   ℓ_t(x, u) = ½ (x − x̄_t)ᵀ Q (x − x̄_t) + ½ (u − ū_t)ᵀ R (u − ū_t),   ℓ_{T−1} with w_T · Q
//!   Q = diag(q on positions, q · v on velocities, q on activations),    R = I
//!   x_{t+1} ≈ A_t x + B_t u + (x̄_{t+1} − A_t x̄_t − B_t ū_t)   (finite differences at (x̄_t, ū_t))
//! ```
//!
//! with q = `init_stiffness`, v = `init_stiffness_vel`, w_T = `init_final_weight`; the
//! finite-horizon LQR of that model and cost ([`lqg_kl::lqr`]) gives `u = ū_t + K_t (x − x̄_t)`
//! (its bias holds ū_t exactly: the model passes through the plan), and Σ_t = `init_var`·I.
//! Neither the plan's nor the linearization's simulator steps are GPS samples.

use nalgebra::{DMatrix, DVector};

use super::{LearnError, plan_task, task_problem};
use crate::control::dynamics::LinearGaussianDynamics;
use crate::control::lqg_kl::{self, LqgKlError, QuadraticCost};
use crate::control::tvlg::{LinearGaussianController, Shape};
use crate::sim::linearize::{FdSettings, Linearization, Linearizer, NoResidual};
use crate::task::PlanningTask;

/// The weights of the tracker's cost (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackWeights {
    /// q: weight on each position's (and activation's) deviation, per unit of control². > 0.
    pub position: f64,
    /// v: the velocities' weight relative to q. ≥ 0.
    pub velocity: f64,
    /// w_T: the last step's weight relative to the others. > 0.
    pub final_weight: f64,
}

impl TrackWeights {
    /// Errors: [`LqgKlError::Settings`] naming a weight or a `variance` out of range (or
    /// not finite).
    pub fn check(&self, variance: f64) -> Result<(), LqgKlError> {
        let ok = |v: f64, min_ok: bool| v.is_finite() && (v > 0.0 || (min_ok && v == 0.0));
        if ok(self.position, false)
            && ok(self.velocity, true)
            && ok(self.final_weight, false)
            && ok(variance, false)
        {
            Ok(())
        } else {
            Err(LqgKlError::Settings(format!(
                "tracking weights q {} > 0, v {} ≥ 0, w_T {} > 0 and variance {} > 0 expected",
                self.position, self.velocity, self.final_weight, variance
            )))
        }
    }
}

/// The tracking controller of the task's iLQG plan (module docs), with covariance
/// `variance`·I.
///
/// Errors: the plan's ([`LearnError::Plan`]); a model with nq ≠ nv or weights out of range
/// ([`LearnError::LqgKl`]); the simulator's while linearizing (an unstable perturbed run).
pub fn tracking_controller<T: PlanningTask>(
    task: &T,
    weights: TrackWeights,
    variance: f64,
) -> Result<LinearGaussianController, LearnError> {
    weights.check(variance)?;
    tracker_of_plan(task, &plan_task(task)?, weights, variance)
}

/// The tracking controller of `plan` (a plan of `task` from its start state: its states and
/// controls are the demonstration), with covariance `variance`·I; [`tracking_controller`]
/// without the planning.
///
/// Errors: as [`tracking_controller`]'s, and a plan of another horizon or control size.
pub fn tracker_of_plan<T: PlanningTask>(
    task: &T,
    plan: &crate::task::Plan,
    weights: TrackWeights,
    variance: f64,
) -> Result<LinearGaussianController, LearnError> {
    weights.check(variance)?;
    let w = weights;
    let problem = task_problem(task)?;
    let model = task.model();
    let sizes = model.sizes();
    if sizes.nq != sizes.nv {
        return Err(LqgKlError::Dimension(format!(
            "a tracker in absolute coordinates needs nq = nv; {} has nq {} and nv {}",
            task.name(),
            sizes.nq,
            sizes.nv
        ))
        .into());
    }
    let (dx, du, steps) = (sizes.nx(), sizes.nu, problem.horizon);
    if plan.states.len() < steps || plan.ctrls.len() != steps * du {
        return Err(LqgKlError::Dimension(format!(
            "a plan of {} states and {} controls; {steps} states and {} controls expected",
            plan.states.len(),
            plan.ctrls.len(),
            steps * du
        ))
        .into());
    }
    let ilqg = task.ilqg_settings();
    let mut linearizer = Linearizer::new(
        model,
        FdSettings {
            eps: ilqg.fd_eps,
            centered: ilqg.fd_centered,
            substeps: problem.substeps,
            separate_trees: ilqg.fd_separate_trees,
        },
    )?;
    let mut lin = Linearization::new(model, 0);
    let nominal: Vec<DVector<f64>> = plan.states[..steps]
        .iter()
        .map(|s| DVector::from_iterator(dx, s.stacked()))
        .collect();
    let mut fm = Vec::with_capacity(steps);
    let mut fv = Vec::with_capacity(steps);
    let knots = plan.states.iter().zip(&nominal).zip(plan.ctrls.chunks(du));
    for ((state, x), u) in knots.take(steps.saturating_sub(1)) {
        linearizer.linearize(model, state, u, &NoResidual, &mut lin)?;
        let a = DMatrix::from_row_slice(dx, dx, &lin.a);
        let b = DMatrix::from_row_slice(dx, du, &lin.b);
        let next = DVector::from_iterator(
            dx,
            lin.next_qpos
                .iter()
                .chain(&lin.next_qvel)
                .chain(&lin.next_act)
                .copied(),
        );
        let offset = next - &a * x - &b * DVector::from_column_slice(u);
        let mut f = DMatrix::zeros(dx, dx + du);
        f.view_mut((0, 0), (dx, dx)).copy_from(&a);
        f.view_mut((0, dx), (dx, du)).copy_from(&b);
        fm.push(f);
        fv.push(offset);
    }
    // The last step has no successor.
    fm.push(DMatrix::zeros(dx, dx + du));
    fv.push(DVector::zeros(dx));
    let dynamics = LinearGaussianDynamics {
        dx,
        du,
        fm,
        fv,
        cov: vec![DMatrix::zeros(dx, dx); steps],
        x0_mean: nominal[0].clone(),
        x0_cov: DMatrix::zeros(dx, dx),
    };
    let mut diag = DVector::from_element(dx + du, 1.0);
    for k in 0..dx {
        let is_velocity = k >= sizes.nq && k < sizes.nq + sizes.nv;
        diag[k] = if is_velocity {
            w.position * w.velocity
        } else {
            w.position
        };
    }
    let h = DMatrix::from_diagonal(&diag);
    let (mut hessian, mut gradient) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
    for (t, (x, u)) in nominal.iter().zip(plan.ctrls.chunks(du)).enumerate() {
        let scale = if t + 1 == steps { w.final_weight } else { 1.0 };
        let mut centre = DVector::zeros(dx + du);
        centre.rows_mut(0, dx).copy_from(x);
        centre.rows_mut(dx, du).copy_from_slice(u);
        gradient.push(-(&h * &centre) * scale);
        hessian.push(&h * scale);
    }
    let cost = QuadraticCost {
        hessian,
        gradient,
        constant: vec![0.0; steps],
    };
    let mut controller = lqg_kl::lqr(&dynamics, &cost, &Shape::of(model, problem.substeps))?;
    let identity = DMatrix::<f64>::identity(du, du) * variance;
    controller.covariance = crate::control::tvlg::Covariance::Full {
        covariance: (0..steps)
            .flat_map(|_| identity.transpose().iter().copied().collect::<Vec<_>>())
            .collect(),
    };
    Ok(controller)
}

#[cfg(test)]
mod tests {
    use super::TrackWeights;

    #[test]
    fn weights_out_of_range_are_refused_by_value() {
        let good = TrackWeights {
            position: 1.0,
            velocity: 0.0,
            final_weight: 1.0,
        };
        assert!(good.check(1e-3).is_ok());
        for (w, variance) in [
            (
                TrackWeights {
                    position: 0.0,
                    ..good
                },
                1e-3,
            ),
            (
                TrackWeights {
                    velocity: -1.0,
                    ..good
                },
                1e-3,
            ),
            (
                TrackWeights {
                    final_weight: f64::NAN,
                    ..good
                },
                1e-3,
            ),
            (good, f64::INFINITY),
        ] {
            let err = w.check(variance).unwrap_err().to_string();
            assert!(err.contains("tracking weights"), "{err}");
        }
    }
}

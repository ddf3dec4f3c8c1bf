//! The policy's local linearization (MDGPS's reference controller π̄ of the C-step), fitted
//! from samples: at each step t, the linear-Gaussian regression of the network's mean action
//! μ_θ(o_{i,t}) on the state x_{i,t} over the condition's samples i, under a normal-inverse-
//! Wishart prior from a mixture over all its [x; μ_θ] points (cbfinn/gps's policy prior, its
//! `replace` mode: the current samples only), and the network's own variance added:
//!
//! ```text
//! y_i = [x_{i,t}; μ_θ(o_{i,t})]   →   μ_θ ≈ K̄_t x + k̄_t,  conditional covariance W_t
//! Σ̄_t = W_t + Σ_π                  (Σ_π = diag σ², the network's state-independent variance)
//! ```
//! (facts: ../shared/specs/gps_plato.md §4.2).

use nalgebra::{DMatrix, DVector};

use crate::control::dynamics::{self, DynamicsError, MixturePrior, Samples};
use crate::control::tvlg::{LinearGaussianController, Shape};
use crate::learn::LearnError;

/// The point y = [x_t; μ_θ(o_t)] of trajectory `i` at step `t` of `samples` (whose actions
/// are the network's mean actions).
fn point(samples: &Samples<'_>, i: usize, t: usize) -> DVector<f64> {
    let (dx, du, s) = (samples.dx, samples.du, samples.steps);
    let x = &samples.x[(i * s + t) * dx..(i * s + t + 1) * dx];
    let mu = &samples.u[(i * s + t) * du..(i * s + t + 1) * du];
    DVector::from_iterator(dx + du, x.iter().chain(mu).copied())
}

/// The linearization of a policy from `samples` (a condition's states, and as its actions the
/// network's mean actions μ_θ(o) at them), with the network's variance `policy_var`
/// (du, control units²) added to each step's conditional covariance, as a controller of
/// `shape` in the affine form. `prior` (refitted here over the samples' points) shapes each
/// step's covariance; `ridge` is added to the state block's diagonal.
///
/// Errors: [`LearnError::Dynamics`] for fewer than 2 trajectories or steps, arrays that do not fit,
/// non-finite entries or a regression that is not positive definite;
/// [`LearnError::Controller`] for sizes that do not fit `shape`.
pub fn linearize_policy(
    samples: &Samples<'_>,
    policy_var: &[f64],
    prior: Option<&mut MixturePrior>,
    ridge: f64,
    shape: &Shape,
) -> Result<LinearGaussianController, LearnError> {
    let (dx, du, steps) = (samples.dx, samples.du, samples.steps);
    samples.check()?;
    let n = samples.count();
    if n < 2 {
        return Err(DynamicsError::TooFewSamples { got: n }.into());
    }
    if policy_var.len() != du {
        return Err(DynamicsError::Dimension {
            what: "the network's variance",
            expected: du,
            got: policy_var.len(),
        }
        .into());
    }
    let prior = match prior {
        Some(p) => {
            let all: Vec<DVector<f64>> = (0..n)
                .flat_map(|i| (0..steps).map(move |t| (i, t)))
                .map(|(i, t)| point(samples, i, t))
                .collect();
            p.fit(&all)?;
            Some(&*p)
        }
        None => None,
    };
    let sigma_pi = DMatrix::from_diagonal(&DVector::from_column_slice(policy_var));
    use rayon::prelude::*;
    let fitted = (0..steps)
        .into_par_iter()
        .map(|t| {
            let points: Vec<DVector<f64>> = (0..n).map(|i| point(samples, i, t)).collect();
            let niw = prior.and_then(|p| p.evaluate(&points));
            dynamics::regress(&points, dx, du, niw.as_ref(), ridge, t)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut gains = Vec::with_capacity(steps);
    let mut biases = Vec::with_capacity(steps);
    let mut covs = Vec::with_capacity(steps);
    for (k, b, w) in fitted {
        gains.push(k);
        biases.push(b);
        covs.push(w + &sigma_pi);
    }
    Ok(LinearGaussianController::affine(
        shape, &gains, &biases, &covs,
    )?)
}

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

use crate::control::dynamics::{self, DynamicsError, MixturePrior};
use crate::control::tvlg::{LinearGaussianController, Shape};
use crate::learn::LearnError;

/// A condition's samples as the linearization sees them: `count` trajectories of `steps`
/// states (dx each, row-major) and the network's mean actions at them (du each).
#[derive(Debug, Clone, Copy)]
pub struct PolicySamples<'a> {
    /// State dimension.
    pub dx: usize,
    /// Action dimension.
    pub du: usize,
    /// Time steps per trajectory.
    pub steps: usize,
    /// n × steps × dx states.
    pub x: &'a [f64],
    /// n × steps × du mean actions μ_θ(o).
    pub mu: &'a [f64],
}

impl PolicySamples<'_> {
    fn count(&self) -> usize {
        self.x.len() / (self.steps * self.dx).max(1)
    }

    fn point(&self, i: usize, t: usize) -> DVector<f64> {
        let (dx, du, s) = (self.dx, self.du, self.steps);
        let x = &self.x[(i * s + t) * dx..(i * s + t + 1) * dx];
        let mu = &self.mu[(i * s + t) * du..(i * s + t + 1) * du];
        DVector::from_iterator(dx + du, x.iter().chain(mu).copied())
    }
}

/// The linearization of a policy from `samples`, with the network's variance `policy_var`
/// (du, control units²) added to each step's conditional covariance, as a controller of
/// `shape` in the affine form. `prior` (refitted here over the samples' points) shapes each
/// step's covariance; `ridge` is added to the state block's diagonal.
///
/// Errors: [`LearnError::Dynamics`] for fewer than 2 trajectories, arrays that do not fit,
/// non-finite entries or a regression that is not positive definite;
/// [`LearnError::Controller`] for sizes that do not fit `shape`.
pub fn linearize_policy(
    samples: &PolicySamples<'_>,
    policy_var: &[f64],
    prior: Option<&mut MixturePrior>,
    ridge: f64,
    shape: &Shape,
) -> Result<LinearGaussianController, LearnError> {
    let (dx, du, steps) = (samples.dx, samples.du, samples.steps);
    let n = samples.count();
    if n < 2 {
        return Err(DynamicsError::TooFewSamples { got: n }.into());
    }
    if samples.x.len() != n * steps * dx
        || samples.mu.len() != n * steps * du
        || policy_var.len() != du
    {
        return Err(DynamicsError::Dimension {
            what: "policy samples (x, μ, variance)",
            expected: n * steps * (dx + du) + du,
            got: samples.x.len() + samples.mu.len() + policy_var.len(),
        }
        .into());
    }
    let prior = match prior {
        Some(p) => {
            let all: Vec<DVector<f64>> = (0..n)
                .flat_map(|i| (0..steps).map(move |t| (i, t)))
                .map(|(i, t)| samples.point(i, t))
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
            let points: Vec<DVector<f64>> = (0..n).map(|i| samples.point(i, t)).collect();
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

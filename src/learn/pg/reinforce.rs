//! REINFORCE (Williams 1992) with returns-to-go and a baseline: the vanilla gradient
//! `g = (1/N) Σ_i Σ_t ∇ log π(a_t|s_t) Â_t` (N trajectories), followed by an Adam step
//! (ascent). With standardized advantages the scale of g is immaterial to Adam.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::batch::Batch;
use super::parallel::{mean_kl, score_gradient};
use crate::learn::LearnError;
use crate::nn::{Adam, AdamSettings, GaussianPolicy, PolicyWorkspace};

/// Settings of REINFORCE.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReinforceSettings {
    /// Adam on the policy (default lr 1e-2).
    pub adam: AdamSettings,
}

impl Default for ReinforceSettings {
    fn default() -> Self {
        ReinforceSettings {
            adam: AdamSettings {
                learning_rate: 1e-2,
                ..AdamSettings::default()
            },
        }
    }
}

/// The REINFORCE gradient of a batch: `(1 / trajectories) Σ ∇ log π Â`.
pub fn gradient(
    policy: &GaussianPolicy<f32>,
    obs_normalized: &[f32],
    actions: &[f32],
    advantages: &[f64],
    trajectories: usize,
) -> Vec<f32> {
    let scale = 1.0 / trajectories.max(1) as f64;
    score_gradient(policy, obs_normalized, actions, advantages, scale).0
}

/// One REINFORCE step; returns the realized mean KL(old ‖ new) and the gradient norm.
///
/// Errors: [`LearnError::Nn`] for a non-finite gradient.
pub fn step(
    policy: &mut GaussianPolicy<f32>,
    adam: &mut Adam<f32>,
    obs_normalized: &[f32],
    actions: &[f32],
    advantages: &[f64],
    trajectories: usize,
) -> Result<(f64, f64), LearnError> {
    let mut g = gradient(policy, obs_normalized, actions, advantages, trajectories);
    let norm = g.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
    g.iter_mut().for_each(|v| *v = -*v);
    let old = policy.clone();
    adam.step(&mut policy.params, &mut g)?;
    policy.clamp_log_std();
    Ok((mean_kl(&old, policy, obs_normalized), norm))
}

/// The variance of the REINFORCE estimate `ĝ = (1/N) Σ_i g_i` of a batch, from its spread over
/// the trajectories: `tr Cov(g_i) / N`, with `g_i = Σ_t ∇ log π(a_t|s_t) Â_t` the gradient of
/// trajectory i (the figure a baseline lowers).
pub fn gradient_variance(policy: &GaussianPolicy<f32>, batch: &Batch, advantages: &[f64]) -> f64 {
    let (od, ad) = (batch.obs_dim, batch.act_dim);
    let n = batch.episodes.len();
    if n < 2 {
        return 0.0;
    }
    let per: Vec<Vec<f32>> = batch
        .episodes
        .par_iter()
        .map_init(PolicyWorkspace::default, |ws, r| {
            let mut g = vec![0.0f32; policy.num_params()];
            if !r.is_empty() {
                policy.weighted_log_prob_grad(
                    &batch.obs_normalized[r.start * od..r.end * od],
                    &batch.actions[r.start * ad..r.end * ad],
                    &advantages[r.clone()],
                    r.len(),
                    1.0,
                    ws,
                    &mut g,
                );
            }
            g
        })
        .collect();
    let dim = policy.num_params();
    let mut mean = vec![0.0f64; dim];
    for g in &per {
        for (m, v) in mean.iter_mut().zip(g) {
            *m += *v as f64 / n as f64;
        }
    }
    let mut trace = 0.0;
    for g in &per {
        for (m, v) in mean.iter().zip(g) {
            trace += (*v as f64 - m).powi(2);
        }
    }
    trace / (n - 1) as f64 / n as f64
}

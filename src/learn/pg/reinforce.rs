//! REINFORCE (Williams 1992) with returns-to-go and a baseline: the vanilla gradient
//! `g = (1/N) Σ_i Σ_t ∇ log π(a_t|s_t) Â_t` (N trajectories), followed by an Adam step
//! (ascent). With standardized advantages the scale of g is immaterial to Adam.

use serde::{Deserialize, Serialize};

use super::parallel::{mean_kl, score_gradient};
use crate::learn::LearnError;
use crate::nn::{Adam, AdamSettings, GaussianPolicy};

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

//! Proximal policy optimization (Schulman et al. 2017): minibatch Adam epochs on the clipped
//! surrogate
//!
//! ```text
//!   L(θ) = mean_b min(ρ_b Â_b, clip(ρ_b, 1 − ε, 1 + ε) Â_b),   ρ_b = π_θ(a_b|s_b) / π_old(a_b|s_b),
//! ```
//!
//! whose gradient is `Â ρ ∇ log π` where the unclipped term is the minimum and zero where the
//! clipped one is (ρ > 1 + ε with Â > 0, ρ < 1 − ε with Â < 0), with GAE advantages and the
//! value function fitted under PPO's value clipping.

use rand::Rng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use super::parallel::{log_probs, mean_kl, score_gradient};
use crate::learn::LearnError;
use crate::nn::{Adam, AdamSettings, GaussianPolicy};

/// Settings of PPO.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoSettings {
    /// Clip range ε. Default 0.2.
    pub clip: f64,
    /// Epochs over the batch per iteration. Default 10.
    pub epochs: usize,
    /// Minibatches per epoch. Default 32.
    pub minibatches: usize,
    /// Adam on the policy (default lr 3e-4).
    pub adam: AdamSettings,
    /// Value clipping range (in return units; 0: none). Default 0 (returns of the tasks
    /// span hundreds, where a fixed range would freeze the value function).
    pub value_clip: f64,
}

impl Default for PpoSettings {
    fn default() -> Self {
        PpoSettings {
            clip: 0.2,
            epochs: 10,
            minibatches: 32,
            adam: AdamSettings {
                learning_rate: 3e-4,
                ..AdamSettings::default()
            },
            value_clip: 0.0,
        }
    }
}

impl crate::settings::Validate for PpoSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{at_least, between, non_negative};
        between("clip", self.clip, 0.0, 1.0)?;
        at_least("epochs", self.epochs, 1)?;
        at_least("minibatches", self.minibatches, 1)?;
        non_negative("value_clip", self.value_clip)
    }
}

/// The surrogate's per-sample gradient weights `Â ρ` (zero where the clipped term is the
/// minimum) and the surrogate's mean.
pub fn clipped_weights(advantages: &[f64], ratios: &[f64], clip: f64) -> (Vec<f64>, f64) {
    let mut surrogate = 0.0;
    let w = advantages
        .iter()
        .zip(ratios)
        .map(|(&a, &r)| {
            let clipped = r.clamp(1.0 - clip, 1.0 + clip);
            surrogate += (r * a).min(clipped * a);
            let outside = (a > 0.0 && r > 1.0 + clip) || (a < 0.0 && r < 1.0 - clip);
            if outside { 0.0 } else { a * r }
        })
        .collect();
    (w, surrogate / advantages.len().max(1) as f64)
}

/// What one PPO iteration did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PpoReport {
    /// The surrogate on the last minibatch of the last epoch.
    pub surrogate: f64,
    /// Fraction of samples outside the clip range at the end (over the whole batch).
    pub clip_fraction: f64,
    /// Mean KL(old ‖ new) over the batch.
    pub kl: f64,
}

/// `settings.epochs` epochs of minibatch Adam on the clipped surrogate.
///
/// Errors: [`LearnError::Nn`] for a non-finite gradient.
pub fn update(
    policy: &mut GaussianPolicy<f32>,
    adam: &mut Adam<f32>,
    obs_normalized: &[f32],
    actions: &[f32],
    advantages: &[f64],
    settings: &PpoSettings,
    rng: &mut impl Rng,
) -> Result<PpoReport, LearnError> {
    let (od, ad) = (policy.obs_dim(), policy.act_dim());
    let rows = advantages.len();
    let old = policy.clone();
    let old_lp = log_probs(policy, obs_normalized, actions);
    let mut order: Vec<usize> = (0..rows).collect();
    let per = rows.div_ceil(settings.minibatches.max(1)).max(1);
    let (mut bo, mut ba, mut badv, mut blp) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut surrogate = 0.0;
    for _ in 0..settings.epochs {
        order.shuffle(rng);
        for idx in order.chunks(per) {
            bo.clear();
            ba.clear();
            badv.clear();
            blp.clear();
            for &i in idx {
                bo.extend_from_slice(&obs_normalized[i * od..(i + 1) * od]);
                ba.extend_from_slice(&actions[i * ad..(i + 1) * ad]);
                badv.push(advantages[i]);
                blp.push(old_lp[i]);
            }
            let lp = log_probs(policy, &bo, &ba);
            let ratios: Vec<f64> = lp.iter().zip(&blp).map(|(n, o)| (n - o).exp()).collect();
            let (w, s) = clipped_weights(&badv, &ratios, settings.clip);
            surrogate = s;
            let (mut g, _) = score_gradient(policy, &bo, &ba, &w, 1.0 / idx.len() as f64);
            g.iter_mut().for_each(|v| *v = -*v);
            adam.step(&mut policy.params, &mut g)?;
            policy.clamp_log_std();
        }
    }
    let lp = log_probs(policy, obs_normalized, actions);
    let outside = lp
        .iter()
        .zip(&old_lp)
        .filter(|(n, o)| ((*n - *o).exp() - 1.0).abs() > settings.clip)
        .count();
    Ok(PpoReport {
        surrogate,
        clip_fraction: outside as f64 / rows.max(1) as f64,
        kl: mean_kl(&old, policy, obs_normalized),
    })
}

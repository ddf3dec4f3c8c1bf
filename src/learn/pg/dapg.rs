//! Demo-augmented policy gradient (Rajeswaran et al. 2018; mjrl's `DAPG`, spec adroit.md
//! §2.5–§2.6): behaviour cloning on the demonstrations first (normalization and log σ from
//! the demonstrations, MSE, Adam lr 1e-3, batch 32, 5 epochs), then NPG steps on the augmented
//! gradient
//!
//! ```text
//!   g_aug = (1/N_rl) [ Σ_rl ∇ log π(a|s) Â  +  Σ_demo ∇ log π(a|s) w_k ],
//!   w_k = λ0 · λ1^k                      (the released code's variant)
//!   w_k = λ0 · λ1^k · max_rl Â           (the paper's variant),
//! ```
//!
//! k the number of DAPG updates so far, the Fisher on the RL samples only. With λ0 = 0 it is
//! NPG (the demonstration term is skipped, so the numbers are NPG's bit for bit).

use serde::{Deserialize, Serialize};

/// Which demonstration weight.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DapgVariant {
    /// `λ0 λ1^k` against standardized advantages (hand_dapg's code).
    Code,
    /// `λ0 λ1^k max Â` (the paper).
    Paper,
}

/// Settings of DAPG (hand_dapg's `dapg.txt`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DapgSettings {
    /// λ0. Default 0.01.
    pub lambda0: f64,
    /// λ1. Default 0.95.
    pub lambda1: f64,
    /// The weight's form. Default the code's.
    pub variant: DapgVariant,
    /// Behaviour-cloning epochs before RL. Default 5.
    pub bc_epochs: usize,
    /// Behaviour-cloning minibatch. Default 32.
    pub bc_batch_size: usize,
    /// Behaviour-cloning learning rate. Default 1e-3.
    pub bc_learning_rate: f64,
    /// The exploration σ after behaviour cloning, as a multiple of the demonstrations'
    /// per-dimension action standard deviation (mjrl's log σ = log std(demo actions) is 1).
    /// Default 1; must be finite and > 0.
    pub bc_std_scale: f64,
}

impl Default for DapgSettings {
    fn default() -> Self {
        DapgSettings {
            lambda0: 0.01,
            lambda1: 0.95,
            variant: DapgVariant::Code,
            bc_epochs: 5,
            bc_batch_size: 32,
            bc_learning_rate: 1e-3,
            bc_std_scale: 1.0,
        }
    }
}

impl crate::settings::Validate for DapgSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{at_least, non_negative, positive, within};
        non_negative("lambda0", self.lambda0)?;
        within("lambda1", self.lambda1, 0.0, 1.0)?;
        at_least("bc_batch_size", self.bc_batch_size, 1)?;
        positive("bc_learning_rate", self.bc_learning_rate)?;
        positive("bc_std_scale", self.bc_std_scale)
    }
}

/// The demonstration weight of update `k` given the batch's (standardized) advantages.
pub fn demo_weight(settings: &DapgSettings, k: usize, advantages: &[f64]) -> f64 {
    let base = settings.lambda0 * settings.lambda1.powi(k.min(i32::MAX as usize) as i32);
    match settings.variant {
        DapgVariant::Code => base,
        DapgVariant::Paper => {
            let max = advantages.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            base * max.max(0.0)
        }
    }
}

/// Multiplies the exploration σ of a behaviour-cloned policy by `scale` ([`DapgSettings::
/// bc_std_scale`]): log σ += ln scale in every action dimension, then the floor of log σ.
pub fn scale_exploration(policy: &mut crate::nn::GaussianPolicy<f32>, scale: f64) {
    if scale == 1.0 {
        return;
    }
    let shift = scale.ln() as f32;
    for l in policy.log_std_mut() {
        *l += shift;
    }
    policy.clamp_log_std();
}

#[cfg(test)]
mod scale_tests {
    use super::*;
    use crate::nn::{Activation, GaussianPolicy};
    use rand::SeedableRng;

    #[test]
    fn the_exploration_scale_multiplies_sigma_and_keeps_the_floor() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut p =
            GaussianPolicy::<f32>::new(3, 2, &[4], Activation::Tanh, -1.0, &mut rng).unwrap();
        let mean_before = p.params.clone();
        scale_exploration(&mut p, 0.5);
        for l in p.log_std() {
            assert!((l - (-1.0 + 0.5f32.ln())).abs() < 1e-6, "log σ {l}");
        }
        // Only log σ moved.
        let n = mean_before.len() - 2;
        assert_eq!(p.params[..n], mean_before[..n]);
        scale_exploration(&mut p, 1e-3);
        assert!(p.log_std().iter().all(|&l| l == -3.0), "{:?}", p.log_std());
    }
}

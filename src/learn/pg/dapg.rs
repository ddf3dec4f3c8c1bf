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
        }
    }
}

impl crate::settings::Validate for DapgSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{at_least, non_negative, positive, within};
        non_negative("lambda0", self.lambda0)?;
        within("lambda1", self.lambda1, 0.0, 1.0)?;
        at_least("bc_batch_size", self.bc_batch_size, 1)?;
        positive("bc_learning_rate", self.bc_learning_rate)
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

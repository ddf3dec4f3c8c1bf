//! Natural policy gradient (Kakade 2001; mjrl's `NPG`, spec adroit.md §2.4): the vanilla
//! gradient `g = (1/N) Σ ∇ log π(a|s) Â`, the natural direction `x ≈ F⁻¹ g` by conjugate
//! gradient on Fisher-vector products (the Hessian of the mean KL, plus damping), and the
//! normalized step
//!
//! ```text
//!   α = √(δ / (gᵀx + 1e-20)),   θ ← θ + α x,   then log σ clamped at its floor.
//! ```
//!
//! No line search and no KL check, as in mjrl. The quadratic model predicts
//! `KL ≈ ½ α² xᵀF x ≈ δ / 2`: mjrl's δ (`normalized_step_size`) is twice the KL it aims at;
//! both the predicted and the realized `KL(old ‖ new)` are reported.

use serde::{Deserialize, Serialize};

use super::parallel::{fisher_vector_product, mean_kl, score_gradient};
use crate::nn::{GaussianPolicy, conjugate_gradient};

/// Settings of the NPG step (mjrl's hand_dapg values).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NpgSettings {
    /// Normalized step size δ (twice the KL aimed at). Default 0.05.
    pub step_size: f64,
    /// Conjugate-gradient iterations. Default 10.
    pub cg_iterations: usize,
    /// Conjugate gradient stops when `rᵀr` falls below this. Default 1e-10.
    pub cg_tolerance: f64,
    /// Damping added to the Fisher-vector product. Default 1e-4.
    pub damping: f64,
}

impl Default for NpgSettings {
    fn default() -> Self {
        NpgSettings {
            step_size: 0.05,
            cg_iterations: 10,
            cg_tolerance: 1e-10,
            damping: 1e-4,
        }
    }
}

impl crate::settings::Validate for NpgSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{at_least, non_negative, positive};
        positive("step_size", self.step_size)?;
        at_least("cg_iterations", self.cg_iterations, 1)?;
        non_negative("cg_tolerance", self.cg_tolerance)?;
        non_negative("damping", self.damping)
    }
}

/// What one NPG step did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NpgStep {
    /// The step length α.
    pub alpha: f64,
    /// `gᵀx` (the squared natural-gradient norm).
    pub gx: f64,
    /// KL predicted by the quadratic model, `½ α² xᵀF x`.
    pub predicted_kl: f64,
    /// Realized mean `KL(old ‖ new)` over the batch.
    pub kl: f64,
    /// Conjugate-gradient iterations run.
    pub cg_iterations: usize,
    /// L2 norm of the vanilla gradient g.
    pub gradient_norm: f64,
}

/// Samples of the demonstrations with their weight (DAPG's augmented gradient).
#[derive(Debug, Clone, Copy)]
pub struct DemoTerm<'a> {
    /// Normalized demonstration observations (rows × obs_dim).
    pub obs_normalized: &'a [f32],
    /// Demonstration actions (rows × act_dim).
    pub actions: &'a [f32],
    /// The weight of every demonstration sample.
    pub weight: f64,
}

/// One NPG step on `policy` from the batch's normalized observations, actions and advantages;
/// with `demo`, DAPG's augmented gradient `(1/N_rl) [Σ_rl ∇log π Â + Σ_demo ∇log π w]` (the
/// Fisher stays on the RL samples).
pub fn npg_step(
    policy: &mut GaussianPolicy<f32>,
    obs_normalized: &[f32],
    actions: &[f32],
    advantages: &[f64],
    demo: Option<DemoTerm<'_>>,
    settings: &NpgSettings,
) -> NpgStep {
    let rows = advantages.len();
    let scale = 1.0 / rows.max(1) as f64;
    let (mut g, _) = score_gradient(policy, obs_normalized, actions, advantages, scale);
    if let Some(d) = demo {
        let n = d.actions.len() / policy.act_dim().max(1);
        let weights = vec![d.weight; n];
        let (gd, _) = score_gradient(policy, d.obs_normalized, d.actions, &weights, scale);
        for (a, b) in g.iter_mut().zip(&gd) {
            *a += b;
        }
    }
    let gradient_norm = g.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
    let mut x = vec![0.0f32; g.len()];
    let report = conjugate_gradient(
        |v, out| fisher_vector_product(policy, obs_normalized, v, settings.damping, out),
        &g,
        &mut x,
        settings.cg_iterations,
        settings.cg_tolerance,
    );
    let gx: f64 = g.iter().zip(&x).map(|(a, b)| *a as f64 * *b as f64).sum();
    let alpha = (settings.step_size / (gx + 1e-20)).abs().sqrt();
    let mut fx = vec![0.0f32; x.len()];
    fisher_vector_product(policy, obs_normalized, &x, 0.0, &mut fx);
    let xfx: f64 = x.iter().zip(&fx).map(|(a, b)| *a as f64 * *b as f64).sum();
    let old = policy.clone();
    for (p, xi) in policy.params.iter_mut().zip(&x) {
        *p += (alpha * *xi as f64) as f32;
    }
    policy.clamp_log_std();
    NpgStep {
        alpha,
        gx,
        predicted_kl: 0.5 * alpha * alpha * xfx,
        kl: mean_kl(&old, policy, obs_normalized),
        cg_iterations: report.iterations,
        gradient_norm,
    }
}

//! MDGPS's S-step: the network trained on every sample's observation toward the controllers'
//! mean actions, each point weighted by its controller's precision (the mean-dependent part
//! of Σ_i E_{p_i}[KL(p_i(u|x) ‖ π_θ(u|o))]), and the network's variance in closed form
//! (facts: ../shared/specs/gps_plato.md §4.3):
//!
//! ```text
//! loss = (1 / 2B) Σ_b (μ_θ(o_b) − μ*_b)ᵀ P_b (μ_θ(o_b) − μ*_b)   (+ Adam's coupled L2 decay)
//!   μ*_{i,t} = K_t x_{i,t} + k_t,  P_{i,t} = Σ_t⁻¹  of the new controller of sample i's condition
//! Σ_π = diag(1 / diag(mean_{i,t} P_{i,t}))
//! ```
//! The points are shuffled once per S-step and the minibatches cycle through them in that
//! order. MDGPS weights every point alike (cbfinn/gps's constant `init_pol_wt`), so the
//! weights' renormalization (mean 1, clipped at twice the median) leaves them at 1 and is not
//! computed. The input normalization (shift = mean, scale = std floored) is set at the first
//! S-step and frozen; so is an output normalization from the first targets (the network's
//! output is scaled to the actions' spread, which the reference does not do: torques of ±100
//! would otherwise need large output weights).

use rand::Rng;
use rand::seq::SliceRandom;

use crate::learn::LearnError;
use crate::nn::{BcTrainer, GaussianPolicy, NnError, Normalization};

/// The S-step's training points: observations (n × obs_dim), targets (n × du, control units)
/// and precisions (n × du², row-major, symmetric positive semi-definite).
#[derive(Debug, Clone, Default)]
pub struct SStepData {
    /// Observations.
    pub obs: Vec<f64>,
    /// The controllers' mean actions.
    pub targets: Vec<f64>,
    /// The controllers' precisions Σ⁻¹.
    pub precisions: Vec<f64>,
}

impl SStepData {
    /// Points held (of `du` actions).
    pub fn len(&self, du: usize) -> usize {
        self.targets.len() / du.max(1)
    }
}

/// What one S-step did.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SStepReport {
    /// Points trained on.
    pub points: usize,
    /// The mean minibatch loss over the first 1 % of the steps (at least one).
    pub loss_first: f64,
    /// The mean minibatch loss over the last 1 % of the steps.
    pub loss_last: f64,
    /// The network's action variance set after it (du, control units²).
    pub policy_var: Vec<f64>,
}

/// Sets `policy`'s input normalization from `obs` (scales floored at `scale_floor`) and its
/// output normalization from `targets` (floored at 1e-2 control units): once, before the
/// first S-step.
///
/// Errors: [`LearnError::Nn`] for empty or non-finite data.
pub fn set_normalization(
    policy: &mut GaussianPolicy<f32>,
    data: &SStepData,
    scale_floor: f64,
) -> Result<(), LearnError> {
    let (od, du) = (policy.obs_dim(), policy.act_dim());
    let input = Normalization::from_data(&data.obs, &data.targets, od, du, scale_floor)?;
    let output = Normalization::from_data(&data.obs, &data.targets, od, du, 1e-2)?;
    policy.set_normalization(Normalization {
        in_shift: input.in_shift,
        in_scale: input.in_scale,
        out_shift: output.out_shift,
        out_scale: output.out_scale,
    })?;
    Ok(())
}

/// One S-step: `iterations` Adam steps of `batch_size` points of `data` on `policy` through
/// `trainer` (its Adam state carried from the last S-step), then log σ from the mean
/// precision. The permutation draws from `rng`.
///
/// Errors: [`LearnError::Nn`] for data that does not fit the policy, non-finite data or a
/// non-finite gradient; a mean precision that is not positive on the diagonal.
pub fn s_step(
    policy: &mut GaussianPolicy<f32>,
    trainer: &mut BcTrainer,
    data: &SStepData,
    iterations: usize,
    batch_size: usize,
    rng: &mut impl Rng,
) -> Result<SStepReport, LearnError> {
    let (od, du) = (policy.obs_dim(), policy.act_dim());
    let n = data.len(du);
    if n == 0
        || data.obs.len() != n * od
        || data.targets.len() != n * du
        || data.precisions.len() != n * du * du
    {
        return Err(NnError::Dimension(format!(
            "S-step data of {} observation, {} target and {} precision values for obs_dim \
             {od}, act_dim {du}",
            data.obs.len(),
            data.targets.len(),
            data.precisions.len()
        ))
        .into());
    }
    if data
        .targets
        .iter()
        .chain(&data.precisions)
        .any(|v| !v.is_finite())
    {
        return Err(NnError::NotFinite("S-step targets or precisions").into());
    }
    let mut obs = Vec::new();
    policy.normalize_obs(&data.obs, &mut obs)?;
    let targets: Vec<f32> = data.targets.iter().map(|&v| v as f32).collect();
    let precisions: Vec<f32> = data.precisions.iter().map(|&v| v as f32).collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(rng);
    let batch = batch_size.min(n);
    let mut rows = Vec::with_capacity(batch);
    let window = (iterations / 100).max(1);
    let (mut first, mut last) = (0.0, 0.0);
    let mut cursor = 0;
    for k in 0..iterations {
        rows.clear();
        for _ in 0..batch {
            rows.push(order[cursor]);
            cursor = (cursor + 1) % n;
        }
        let loss = trainer.step_weighted(policy, &obs, &targets, &precisions, &rows)?;
        if k < window {
            first += loss / window as f64;
        }
        if k + window >= iterations {
            last += loss / window as f64;
        }
    }
    // Σ_π = diag(1 / diag(mean P)).
    let mut policy_var = vec![0.0; du];
    for (j, v) in policy_var.iter_mut().enumerate() {
        let mean = (0..n)
            .map(|i| data.precisions[i * du * du + j * du + j])
            .sum::<f64>()
            / n as f64;
        if !(mean > 0.0 && mean.is_finite()) {
            return Err(NnError::NotFinite("the S-step's mean precision").into());
        }
        *v = 1.0 / mean;
    }
    for (l, v) in policy.log_std_mut().iter_mut().zip(&policy_var) {
        *l = (0.5 * v.ln()) as f32;
    }
    Ok(SStepReport {
        points: n,
        loss_first: first,
        loss_last: last,
        policy_var,
    })
}

//! Baselines `b(s_t, t)` subtracted from the returns (they lower the variance of the gradient
//! estimate and, fitted on earlier data or a constant, add no bias):
//!
//! - [`BaselineKind::None`]: `A_t = G_t`;
//! - [`BaselineKind::Constant`]: one number, the batch's mean return-to-go (the average-reward
//!   baseline; the variance-optimal constant weights each return by its squared score norm,
//!   which for an MLP needs one backward pass per sample: not computed);
//! - [`BaselineKind::TimeVarying`]: the mean return-to-go at each step index over the batch's
//!   episodes;
//! - [`BaselineKind::Value`]: mjrl's learned value function (spec adroit.md §2.3): an MLP
//!   (128-128 ReLU) on `clip(obs, −10, 10) / 10 ⊕ [t/1000, (t/1000)², (t/1000)³, (t/1000)⁴]`,
//!   regressed on the discounted returns with Adam (lr 1e-3, weight decay 1e-3, batch 64,
//!   2 epochs), refitted after each policy update; the advantages are then GAE(γ, λ).

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::batch::Batch;
use crate::learn::LearnError;
use crate::nn::{Activation, AdamSettings, ValueFunction};

/// Which baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BaselineKind {
    /// No baseline.
    None,
    /// The batch's mean return-to-go.
    Constant,
    /// The batch's mean return-to-go per step index.
    TimeVarying,
    /// A learned value MLP (advantages by GAE).
    Value,
}

/// Settings of the learned value baseline (mjrl's defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ValueSettings {
    /// Hidden widths. Default [128, 128].
    pub hidden: Vec<usize>,
    /// Epochs per iteration. Default 2.
    pub epochs: usize,
    /// Minibatch size. Default 64.
    pub batch_size: usize,
    /// Adam (default lr 1e-3, weight decay 1e-3).
    pub adam: AdamSettings,
}

impl Default for ValueSettings {
    fn default() -> Self {
        ValueSettings {
            hidden: vec![128, 128],
            epochs: 2,
            batch_size: 64,
            adam: AdamSettings {
                learning_rate: 1e-3,
                weight_decay: 1e-3,
                ..AdamSettings::default()
            },
        }
    }
}

impl crate::settings::Validate for ValueSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{SettingError, at_least};
        crate::settings::network("hidden", &self.hidden, false)?;
        at_least("epochs", self.epochs, 1)?;
        at_least("batch_size", self.batch_size, 1)?;
        self.adam
            .validate()
            .map_err(|e| SettingError::new("adam", "", e.to_string()))
    }
}

/// mjrl's value features of an observation at step `t`, appended to `out`.
pub fn features(obs: &[f64], t: usize, out: &mut Vec<f32>) {
    out.extend(obs.iter().map(|o| (o.clamp(-10.0, 10.0) / 10.0) as f32));
    let s = t as f64 / 1000.0;
    out.extend([s, s * s, s * s * s, s * s * s * s].map(|v| v as f32));
}

/// The features of every row of a batch.
pub fn batch_features(batch: &Batch) -> Vec<f32> {
    let mut out = Vec::with_capacity(batch.len() * (batch.obs_dim + 4));
    for (row, &t) in batch
        .observations
        .chunks_exact(batch.obs_dim)
        .zip(&batch.steps)
    {
        features(row, t, &mut out);
    }
    out
}

/// Baseline values of every row for the non-learned kinds, from the batch's own returns.
pub fn fixed_values(kind: BaselineKind, batch: &Batch, returns: &[f64]) -> Vec<f64> {
    match kind {
        BaselineKind::None | BaselineKind::Value => vec![0.0; returns.len()],
        BaselineKind::Constant => {
            let mean = returns.iter().sum::<f64>() / returns.len().max(1) as f64;
            vec![mean; returns.len()]
        }
        BaselineKind::TimeVarying => {
            let horizon = batch.steps.iter().copied().max().map_or(0, |m| m + 1);
            let (mut sum, mut count) = (vec![0.0; horizon], vec![0usize; horizon]);
            for (&t, r) in batch.steps.iter().zip(returns) {
                sum[t] += r;
                count[t] += 1;
            }
            batch
                .steps
                .iter()
                .map(|&t| sum[t] / count[t].max(1) as f64)
                .collect()
        }
    }
}

/// The learned value baseline.
#[derive(Debug, Clone)]
pub struct ValueBaseline {
    /// The network.
    pub value: ValueFunction,
    settings: ValueSettings,
}

impl ValueBaseline {
    /// A fresh value function for observations of `obs_dim`.
    ///
    /// Errors: [`LearnError::Nn`] for a bad architecture or Adam setting.
    pub fn new(
        obs_dim: usize,
        settings: &ValueSettings,
        rng: &mut impl Rng,
    ) -> Result<ValueBaseline, LearnError> {
        Ok(ValueBaseline {
            value: ValueFunction::new(
                obs_dim + 4,
                &settings.hidden,
                Activation::Relu,
                settings.adam,
                rng,
            )?,
            settings: settings.clone(),
        })
    }

    /// Predictions for a batch's rows.
    ///
    /// Errors: [`LearnError::Nn`] for a batch of another observation size.
    pub fn predict(&mut self, features: &[f32], rows: usize) -> Result<Vec<f64>, LearnError> {
        let mut out = vec![0.0f32; rows];
        self.value.predict(features, &mut out)?;
        Ok(out.iter().map(|v| *v as f64).collect())
    }

    /// Fits the returns (mjrl: after the policy update, on the current batch). With `clip`,
    /// PPO's clipped value loss around `old`. Returns the relative squared error
    /// `Σ (V − G)² / Σ G²` before and after (mjrl's VF_error).
    ///
    /// Errors: [`LearnError::Nn`] (non-finite returns, shapes).
    pub fn fit(
        &mut self,
        features: &[f32],
        returns: &[f64],
        clip: Option<(&[f64], f64)>,
        rng: &mut impl Rng,
    ) -> Result<(f64, f64), LearnError> {
        let targets: Vec<f32> = returns.iter().map(|r| *r as f32).collect();
        let denom = returns.iter().map(|r| r * r).sum::<f64>().max(1e-12);
        let rows = returns.len();
        let before = self.value.mse(features, &targets)? * rows as f64 / denom;
        let s = &self.settings;
        let after = match clip {
            None => self
                .value
                .fit(features, &targets, s.epochs, s.batch_size, rng)?,
            Some((old, c)) => {
                let old: Vec<f32> = old.iter().map(|v| *v as f32).collect();
                self.value.fit_clipped(
                    features,
                    &targets,
                    &old,
                    c as f32,
                    s.epochs,
                    s.batch_size,
                    rng,
                )?
            }
        };
        Ok((before, after * rows as f64 / denom))
    }
}

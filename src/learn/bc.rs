//! Behaviour cloning: fit a Gaussian MLP policy to expert (observation, action) pairs, by MSE
//! on the mean or by Gaussian negative log-likelihood (mjrl's BC: normalization and log σ set
//! from the data first, Adam, minibatches).

use rand::Rng;

use super::LearnError;
use crate::nn::{
    Activation, AdamSettings, BcLoss, BcTrainer, GaussianPolicy, Normalization,
    gaussian::SCALE_FLOOR,
};

/// Settings of behaviour cloning. In a config file, missing fields take their defaults.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BcSettings {
    /// Hidden widths. Default [64, 64].
    pub hidden: Vec<usize>,
    /// Hidden activation. Default tanh.
    pub activation: Activation,
    /// Loss. Default MSE.
    pub loss: BcLoss,
    /// Epochs over the data. Default 100.
    pub epochs: usize,
    /// Minibatch size. Default 64.
    pub batch_size: usize,
    /// Adam (default lr 1e-3).
    pub adam: AdamSettings,
    /// Floor on the normalization scales. Default 1e-2.
    pub scale_floor: f64,
}

impl Default for BcSettings {
    fn default() -> Self {
        BcSettings {
            hidden: vec![64, 64],
            activation: Activation::Tanh,
            loss: BcLoss::Mse,
            epochs: 100,
            batch_size: 64,
            adam: AdamSettings::default(),
            scale_floor: SCALE_FLOOR,
        }
    }
}

/// A new policy for data of these dimensions: input/output normalization from the data, log σ
/// set to the log of the actions' standard deviation (floored), as mjrl's BC does.
///
/// Errors: [`LearnError::Nn`] for empty or non-finite data.
pub fn new_policy(
    observations: &[f64],
    actions: &[f64],
    obs_dim: usize,
    act_dim: usize,
    settings: &BcSettings,
    rng: &mut impl Rng,
) -> Result<GaussianPolicy<f32>, LearnError> {
    let normalization = Normalization::from_data(
        observations,
        actions,
        obs_dim,
        act_dim,
        settings.scale_floor,
    )?;
    let mut policy = GaussianPolicy::new(
        obs_dim,
        act_dim,
        &settings.hidden,
        settings.activation,
        0.0,
        rng,
    )?;
    for (l, s) in policy
        .log_std_mut()
        .iter_mut()
        .zip(&normalization.out_scale)
    {
        *l = s.ln() as f32;
    }
    policy.clamp_log_std();
    policy.set_normalization(normalization)?;
    Ok(policy)
}

/// The training pairs in the network's precision: normalized observations and raw actions.
///
/// Errors: [`LearnError::Nn`] for non-finite observations or wrong lengths.
pub fn training_arrays(
    policy: &GaussianPolicy<f32>,
    observations: &[f64],
    actions: &[f64],
) -> Result<(Vec<f32>, Vec<f32>), LearnError> {
    let mut normalized = Vec::new();
    policy.normalize_obs(observations, &mut normalized)?;
    Ok((normalized, actions.iter().map(|a| *a as f32).collect()))
}

/// `epochs` epochs of `trainer` on the pairs; returns the mean loss of each epoch.
///
/// Errors: [`LearnError::Nn`] (shapes, a non-finite gradient).
pub fn train(
    policy: &mut GaussianPolicy<f32>,
    trainer: &mut BcTrainer,
    obs_normalized: &[f32],
    actions: &[f32],
    epochs: usize,
    batch_size: usize,
    rng: &mut impl Rng,
) -> Result<Vec<f64>, LearnError> {
    let mut losses = Vec::with_capacity(epochs);
    for _ in 0..epochs {
        losses.push(trainer.epoch(policy, obs_normalized, actions, batch_size, rng)?);
    }
    Ok(losses)
}

/// Behaviour cloning from scratch on a dataset's pairs: a new policy ([`new_policy`]), then
/// `settings.epochs` epochs. Returns the policy and the per-epoch losses.
///
/// Errors: as [`new_policy`] and [`train`].
pub fn fit(
    observations: &[f64],
    actions: &[f64],
    obs_dim: usize,
    act_dim: usize,
    settings: &BcSettings,
    rng: &mut impl Rng,
) -> Result<(GaussianPolicy<f32>, Vec<f64>), LearnError> {
    let mut policy = new_policy(observations, actions, obs_dim, act_dim, settings, rng)?;
    let (obs, act) = training_arrays(&policy, observations, actions)?;
    let mut trainer = BcTrainer::new(&policy, settings.loss, settings.adam)?;
    let losses = train(
        &mut policy,
        &mut trainer,
        &obs,
        &act,
        settings.epochs,
        settings.batch_size,
        rng,
    )?;
    Ok((policy, losses))
}

impl crate::settings::Validate for BcSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{SettingError, at_least, positive};
        crate::settings::network("hidden", &self.hidden, false)?;
        at_least("epochs", self.epochs, 1)?;
        at_least("batch_size", self.batch_size, 1)?;
        positive("scale_floor", self.scale_floor)?;
        self.adam.validate().map_err(|e| match e {
            crate::nn::NnError::Setting { name, message } => {
                SettingError::new(format!("adam.{name}"), "", message)
            }
            other => SettingError::new("adam", "", other.to_string()),
        })
    }
}

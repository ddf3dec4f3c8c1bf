//! A batch of sampled trajectories as the learners read it, and the advantage estimators:
//! discounted returns-to-go, GAE(γ, λ) (Schulman et al. 2016) and batch standardization,
//! as mjrl computes them (spec adroit.md §2.2).
//!
//! Returns: `G_t = Σ_{k ≥ t} γ^{k−t} r_k`, no bootstrap at a truncation. GAE:
//! `δ_t = r_t + γ b_{t+1} − b_t`, `A_t = Σ_k (γλ)^k δ_{t+k}`, where the value after the last
//! step is 0 if the episode terminated and the last baseline value `b_{T−1}` repeated if it
//! was truncated. Standardization: `(A − mean) / (std + 1e-6)` over the whole batch.

use std::ops::Range;

use crate::env::EpisodeSummary;
use crate::nn::GaussianPolicy;

use super::super::LearnError;

/// Discounted returns-to-go of one episode's rewards.
pub fn discounted_returns(rewards: &[f64], gamma: f64) -> Vec<f64> {
    let mut out = vec![0.0; rewards.len()];
    let mut running = 0.0;
    for t in (0..rewards.len()).rev() {
        running = rewards[t] + gamma * running;
        out[t] = running;
    }
    out
}

/// GAE(γ, λ) advantages of one episode from its rewards and baseline values (same length);
/// `terminated`: the episode ended in a terminal state (value 0 after it) rather than being
/// truncated (the last value repeated).
pub fn gae(rewards: &[f64], values: &[f64], gamma: f64, lambda: f64, terminated: bool) -> Vec<f64> {
    let n = rewards.len();
    let mut out = vec![0.0; n];
    if n == 0 {
        return out;
    }
    let after = if terminated { 0.0 } else { values[n - 1] };
    let mut running = 0.0;
    for t in (0..n).rev() {
        let next = if t + 1 < n { values[t + 1] } else { after };
        let delta = rewards[t] + gamma * next - values[t];
        running = delta + gamma * lambda * running;
        out[t] = running;
    }
    out
}

/// Standardizes `values` in place: `(v − mean) / (std + 1e-6)` (population std).
pub fn standardize(values: &mut [f64]) {
    if values.is_empty() {
        return;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    let scale = 1.0 / (var.sqrt() + 1e-6);
    for v in values {
        *v = (*v - mean) * scale;
    }
}

/// The samples of one iteration, flattened over its episodes.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// Observation dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Raw observations (rows × obs_dim).
    pub observations: Vec<f64>,
    /// Observations normalized by the policy's frozen normalization (rows × obs_dim).
    pub obs_normalized: Vec<f32>,
    /// The sampled actions as the policy drew them, before any clipping by the task
    /// (rows × act_dim).
    pub actions: Vec<f32>,
    /// Rewards (rows).
    pub rewards: Vec<f64>,
    /// Step index within its episode (rows).
    pub steps: Vec<usize>,
    /// Each episode's rows.
    pub episodes: Vec<Range<usize>>,
    /// Whether each episode ended in a terminal state.
    pub terminated: Vec<bool>,
    /// Undiscounted return of each episode.
    pub episode_returns: Vec<f64>,
    /// Whether each episode met the task's success rule (stochastic rollouts).
    pub successes: Vec<bool>,
    /// Episodes that stopped on an error (their steps so far are kept, as a truncation).
    pub failed: usize,
}

impl Batch {
    /// Rows (samples).
    pub fn len(&self) -> usize {
        self.rewards.len()
    }
    /// Whether the batch has no samples.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// The batch of recorded episodes (`EpisodeOptions::recorded`), normalized for `policy`.
    ///
    /// Errors: [`LearnError::Nn`] for non-finite observations; [`LearnError::Corrupt`]-free:
    /// an episode without a record is an internal error reported as [`LearnError::Episode`].
    pub fn from_episodes(
        episodes: &[EpisodeSummary],
        policy: &GaussianPolicy<f32>,
    ) -> Result<Batch, LearnError> {
        let (od, ad) = (policy.obs_dim(), policy.act_dim());
        let mut b = Batch {
            obs_dim: od,
            act_dim: ad,
            ..Default::default()
        };
        for e in episodes {
            let record = e.record.as_ref().ok_or_else(|| LearnError::Episode {
                episode: e.episode,
                message: "the episode was not recorded".into(),
            })?;
            if e.error.is_some() {
                b.failed += 1;
            }
            let start = b.rewards.len();
            b.observations.extend_from_slice(&record.observations);
            b.actions.extend(record.actions.iter().map(|a| *a as f32));
            b.rewards.extend_from_slice(&record.rewards);
            b.steps.extend(0..record.rewards.len());
            b.episodes.push(start..b.rewards.len());
            b.terminated.push(record.terminated);
            b.episode_returns.push(e.episode_return);
            b.successes.push(e.success);
        }
        if !b.observations.is_empty() {
            policy.normalize_obs(&b.observations, &mut b.obs_normalized)?;
        }
        Ok(b)
    }

    /// Discounted returns-to-go of every row.
    pub fn returns(&self, gamma: f64) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.len());
        for r in &self.episodes {
            out.extend(discounted_returns(&self.rewards[r.clone()], gamma));
        }
        out
    }

    /// GAE(γ, λ) of every row given the baseline value of every row.
    pub fn gae(&self, values: &[f64], gamma: f64, lambda: f64) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.len());
        for (r, &term) in self.episodes.iter().zip(&self.terminated) {
            out.extend(gae(
                &self.rewards[r.clone()],
                &values[r.clone()],
                gamma,
                lambda,
                term,
            ));
        }
        out
    }

    /// Fraction of successful episodes (0 for an empty batch).
    pub fn success_rate(&self) -> f64 {
        if self.successes.is_empty() {
            0.0
        } else {
            self.successes.iter().filter(|s| **s).count() as f64 / self.successes.len() as f64
        }
    }
}

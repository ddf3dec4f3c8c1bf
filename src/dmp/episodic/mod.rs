//! Episodic reinforcement learning over DMP weights (Peters & Schaal 2008): every rollout of H
//! steps is one sample. Exploration is Gaussian noise `ε_t ~ N(0, σ²)` on the forcing term at
//! every step, so the score of weight i is `Σ_t ε_t φ_i(t) / σ²` with `φ` the forcing
//! regressor ([`super::discrete::DiscreteDmp::features`]).
//!
//! Gradient estimators (on the same kind of batch):
//! - [`Method::Fd`]: finite differences, `n + 1` noiseless rollouts of uniform parameter
//!   perturbations, least squares `[ΔΘ 1] [g; J_ref] ≈ J`;
//! - [`Method::Vpg`]: episodic REINFORCE with the optimal constant baseline per parameter,
//!   `b_h = ⟨ψ_h² R⟩ / ⟨ψ_h²⟩`;
//! - [`Method::VpgTv`]: the policy-gradient-theorem form (each reward credited to earlier
//!   actions) with the optimal time-variant baseline `b_{k,h}`;
//! - [`Method::Enac`]: episodic natural actor-critic, `[ψ_j 1] [w; J] ≈ R_j` by (ridge) least
//!   squares, natural gradient `w`;
//! - [`Method::Power`]: a reward-weighted black-box reference (parameter perturbations averaged
//!   with exponentiated, normalized returns, PoWER/PI^BB style).
//!
//! Each estimator has its own file: `finite_difference`, `vanilla_pg` (both baselines),
//! `enac`, `power`; this file holds the task interface, the batch sampler and the learning
//! loop that steps along whichever direction the method estimates.
//!
//! Gradient methods step a fixed distance in the policy's Fisher metric,
//! `Δθ = √(ε / (dᵀ F d)) d` with the exact Fisher `F = Σ_t φ_t φ_tᵀ / σ²` of the exploration
//! (for eNAC, `dᵀ F d ≈ gᵀ w`: the usual `α = √(ε / gᵀw)`), so the methods differ only in the
//! direction they estimate.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

mod enac;
mod finite_difference;
mod power;
mod vanilla_pg;

pub use enac::enac_gradient;
pub use finite_difference::fd_gradient;
pub use power::power_step;
pub use vanilla_pg::{vpg_gradient, vpg_tv_gradient};

use super::DmpError;
use super::discrete::{DiscreteDmp, StepInput};

/// A task over a parameter vector θ (the DMP weights) with per-step exploration noise.
pub trait EpisodicTask: Sync {
    /// Number of parameters.
    fn params(&self) -> usize;
    /// Steps per rollout H.
    fn steps(&self) -> usize;
    /// Noise channels per step (the DMP's dofs).
    fn dofs(&self) -> usize;
    /// Rolls out θ with forcing noise `noise` (steps × dofs, all zero for none). Writes the
    /// reward of every step to `rewards` (steps) and the per-step regressors to `features`
    /// (steps × params: `features[t][p] = ∂f_{t, dof(p)} / ∂θ_p`, zero for the other dofs).
    ///
    /// Errors: [`DmpError`] (a simulation failure is reported as `DmpError::Invalid`).
    fn rollout(
        &self,
        theta: &[f64],
        noise: &[f64],
        rewards: &mut [f64],
        features: &mut [f64],
    ) -> Result<(), DmpError>;
}

/// Which learning rule.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Finite-difference gradient.
    Fd,
    /// Vanilla PG with the optimal constant baseline.
    Vpg,
    /// Vanilla PG (policy-gradient theorem) with the optimal time-variant baseline.
    VpgTv,
    /// Episodic natural actor-critic with an offset.
    Enac,
    /// Reward-weighted parameter averaging (black-box reference).
    Power,
}

impl Method {
    /// All methods, in report order.
    pub const ALL: [Method; 5] = [
        Method::Fd,
        Method::Vpg,
        Method::VpgTv,
        Method::Enac,
        Method::Power,
    ];
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Fd => "fd",
            Method::Vpg => "vpg",
            Method::VpgTv => "vpg-tv",
            Method::Enac => "enac",
            Method::Power => "power",
        }
    }
}

/// The step rule of the vanilla gradient methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VanillaStep {
    /// `Δθ = α g` with α fixed for the run: the first update's `√(ε / gᵀ F g)` (default).
    FixedRate,
    /// `Δθ = √(ε / gᵀ F g) g` at every update.
    FisherNormalized,
}

/// Settings of [`learn`]. Missing fields in a config take their defaults.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnSettings {
    /// Rollout budget. Default 10 000.
    pub rollouts: usize,
    /// Rollouts per update (0: the method's default: FD n + 1, VPG/eNAC 2n, PoWER n).
    pub batch: usize,
    /// Exploration noise σ on the forcing term (its units: those of `τ ż`). Default 10.
    pub sigma: f64,
    /// Fisher-metric step ε (see [`VanillaStep`] for the vanilla methods). Default 10.
    pub step: f64,
    /// Half-width of FD's uniform parameter perturbations, in units of σ / √(F_ii) (the
    /// perturbation that changes the forcing as much as the noise). Default 0.5.
    pub fd_delta: f64,
    /// Ridge of the eNAC and FD regressions (relative to the trace). Default 1e-6.
    pub ridge: f64,
    /// Standard deviation of PoWER's parameter perturbations, in the same units as
    /// `fd_delta`. Default 0.5.
    pub power_sigma: f64,
    /// Temperature of PoWER's exponentiated normalized returns. Default 10.
    pub power_temperature: f64,
    /// Step rule of FD, VPG and VPG-TV. Default fixed rate.
    pub vanilla_step: VanillaStep,
}

impl Default for LearnSettings {
    fn default() -> Self {
        LearnSettings {
            rollouts: 10_000,
            batch: 0,
            sigma: 10.0,
            step: 10.0,
            fd_delta: 0.5,
            ridge: 1e-6,
            power_sigma: 0.5,
            power_temperature: 10.0,
            vanilla_step: VanillaStep::FixedRate,
        }
    }
}

/// A batch of noisy rollouts at one θ.
#[derive(Debug, Clone)]
pub struct Batch {
    /// Per rollout: per-step scores (steps × params), `ε_t φ_t / σ²`.
    pub scores: Vec<Vec<f64>>,
    /// Per rollout: per-step rewards (steps).
    pub rewards: Vec<Vec<f64>>,
    /// The per-step regressors of the first rollout (steps × params; the same for every
    /// rollout when they do not depend on the noise, as for the Ijspeert form).
    pub features: Vec<f64>,
}

impl Batch {
    /// Number of rollouts.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }
    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
    /// Episode returns.
    pub fn returns(&self) -> Vec<f64> {
        self.rewards.iter().map(|r| r.iter().sum()).collect()
    }
    /// Episode scores ψ_j = Σ_t score_t.
    pub fn episode_scores(&self, params: usize) -> Vec<Vec<f64>> {
        self.scores
            .iter()
            .map(|s| {
                let mut psi = vec![0.0; params];
                for row in s.chunks_exact(params) {
                    for (p, v) in psi.iter_mut().zip(row) {
                        *p += v;
                    }
                }
                psi
            })
            .collect()
    }
}

/// The exploration noise of rollout `index` in a run seeded `seed` ([`crate::seeds`]).
fn rollout_rng(seed: u64, index: u64) -> ChaCha8Rng {
    crate::seeds::rng(seed, crate::seeds::Stream::Exploration, index)
}

/// `count` noisy rollouts at `theta` (rollout indices `first..first + count` of the run
/// seeded `seed`), in parallel.
///
/// Errors: the task's.
pub fn sample_batch(
    task: &dyn EpisodicTask,
    theta: &[f64],
    sigma: f64,
    count: usize,
    seed: u64,
    first: u64,
) -> Result<Batch, DmpError> {
    let (h, n, dofs) = (task.steps(), task.params(), task.dofs());
    let normal =
        Normal::new(0.0, sigma.max(1e-300)).map_err(|e| DmpError::Invalid(e.to_string()))?;
    type Sample = (Vec<f64>, Vec<f64>, Vec<f64>);
    let results: Vec<Result<Sample, DmpError>> = (0..count)
        .into_par_iter()
        .map(|j| {
            let mut rng = rollout_rng(seed, first + j as u64);
            let noise: Vec<f64> = (0..h * dofs).map(|_| normal.sample(&mut rng)).collect();
            let mut rewards = vec![0.0; h];
            let mut features = vec![0.0; h * n];
            task.rollout(theta, &noise, &mut rewards, &mut features)?;
            // score_t,p = ε_t,dof(p) φ_t,p / σ²: the features are zero outside a parameter's dof.
            let mut scores = vec![0.0; h * n];
            let per_dof = n / dofs.max(1);
            for t in 0..h {
                for p in 0..n {
                    let d = (p / per_dof.max(1)).min(dofs - 1);
                    scores[t * n + p] = noise[t * dofs + d] * features[t * n + p] / (sigma * sigma);
                }
            }
            Ok((scores, rewards, features))
        })
        .collect();
    let mut batch = Batch {
        scores: Vec::with_capacity(count),
        rewards: Vec::with_capacity(count),
        features: Vec::new(),
    };
    for r in results {
        let (s, rw, f) = r?;
        if batch.features.is_empty() {
            batch.features = f;
        }
        batch.scores.push(s);
        batch.rewards.push(rw);
    }
    Ok(batch)
}

/// The exact Fisher information of the exploration, `F = Σ_t φ_t φ_tᵀ / σ²` (params ×
/// params, row-major), from per-step regressors (steps × params).
pub fn fisher_from_features(features: &[f64], params: usize, sigma: f64) -> Vec<f64> {
    let mut f = vec![0.0; params * params];
    for row in features.chunks_exact(params) {
        for i in 0..params {
            if row[i] == 0.0 {
                continue;
            }
            for j in 0..params {
                f[i * params + j] += row[i] * row[j];
            }
        }
    }
    f.iter_mut().for_each(|v| *v /= sigma * sigma);
    f
}

/// A learning curve: the noiseless return after every update against the rollouts used.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Curve {
    /// Rollouts used before each evaluation (0 first).
    pub rollouts: Vec<usize>,
    /// Noiseless return of θ at that point.
    pub returns: Vec<f64>,
    /// The final parameters.
    pub theta: Vec<f64>,
}

/// The noiseless return at `theta + Δθ` for every perturbation Δθ, in parallel (the samples of
/// the black-box estimators: finite differences and PoWER).
///
/// Errors: the task's.
pub(super) fn perturbed_returns(
    task: &dyn EpisodicTask,
    theta: &[f64],
    perturbations: &[Vec<f64>],
) -> Result<Vec<f64>, DmpError> {
    perturbations
        .par_iter()
        .map(|d| {
            let th: Vec<f64> = theta.iter().zip(d).map(|(a, b)| a + b).collect();
            noiseless_return(task, &th).map(|r| r.0)
        })
        .collect()
}

pub(super) fn noiseless_return(
    task: &dyn EpisodicTask,
    theta: &[f64],
) -> Result<(f64, Vec<f64>), DmpError> {
    let (h, n) = (task.steps(), task.params());
    let mut rewards = vec![0.0; h];
    let mut features = vec![0.0; h * n];
    task.rollout(
        theta,
        &vec![0.0; h * task.dofs()],
        &mut rewards,
        &mut features,
    )?;
    Ok((rewards.iter().sum(), features))
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn fisher_step(direction: &[f64], fisher: &[f64], epsilon: f64) -> Vec<f64> {
    let n = direction.len();
    let mut quad = 0.0;
    for i in 0..n {
        for j in 0..n {
            quad += direction[i] * fisher[i * n + j] * direction[j];
        }
    }
    let alpha = if quad > 0.0 {
        (epsilon / quad).sqrt()
    } else {
        0.0
    };
    direction.iter().map(|d| alpha * d).collect()
}

/// Runs `method` from `theta0` until the rollout budget is spent; seeded by `seed`.
///
/// Errors: the task's; [`DmpError::Invalid`] for a zero budget or a singular regression.
pub fn learn(
    task: &dyn EpisodicTask,
    theta0: &[f64],
    method: Method,
    settings: &LearnSettings,
    seed: u64,
) -> Result<Curve, DmpError> {
    let n = task.params();
    if theta0.len() != n {
        return Err(DmpError::Invalid(format!(
            "θ has {} values, the task {n}",
            theta0.len()
        )));
    }
    let batch = if settings.batch > 0 {
        settings.batch
    } else {
        match method {
            Method::Fd => n + 1,
            Method::Vpg | Method::VpgTv | Method::Enac => 2 * n,
            Method::Power => n,
        }
    };
    let mut theta = theta0.to_vec();
    let (r0, features) = noiseless_return(task, &theta)?;
    let mut curve = Curve {
        rollouts: vec![0],
        returns: vec![r0],
        theta: Vec::new(),
    };
    let mut used = 0usize;
    let mut rng = crate::seeds::rng(seed, crate::seeds::Stream::Perturbation, 0);
    let normal = Normal::new(0.0, 1.0).map_err(|e| DmpError::Invalid(e.to_string()))?;
    let mut fisher = fisher_from_features(&features, n, settings.sigma);
    let mut fixed_rate: Option<f64> = None;
    let vanilla = |dir: &[f64], fisher: &[f64], fixed_rate: &mut Option<f64>| -> Vec<f64> {
        match settings.vanilla_step {
            VanillaStep::FisherNormalized => fisher_step(dir, fisher, settings.step),
            VanillaStep::FixedRate => {
                let rate = *fixed_rate.get_or_insert_with(|| {
                    let s = fisher_step(dir, fisher, settings.step);
                    let (ns, nd) = (norm(&s), norm(dir));
                    if nd > 0.0 { ns / nd } else { 0.0 }
                });
                dir.iter().map(|d| rate * d).collect()
            }
        }
    };
    while used + batch <= settings.rollouts {
        // Parameter scale per weight: the perturbation that changes the forcing as much as σ.
        let scale: Vec<f64> = (0..n)
            .map(|i| {
                let fii = fisher[i * n + i].max(1e-300);
                1.0 / fii.sqrt()
            })
            .collect();
        let step = match method {
            Method::Vpg | Method::VpgTv | Method::Enac => {
                let b = sample_batch(task, &theta, settings.sigma, batch, seed, used as u64)?;
                fisher = fisher_from_features(&b.features, n, settings.sigma);
                match method {
                    Method::Vpg => vanilla(&vpg_gradient(&b, n), &fisher, &mut fixed_rate),
                    Method::VpgTv => vanilla(&vpg_tv_gradient(&b, n), &fisher, &mut fixed_rate),
                    _ => fisher_step(
                        &enac_gradient(&b, n, settings.ridge)?.0,
                        &fisher,
                        settings.step,
                    ),
                }
            }
            Method::Fd => {
                let perturbations: Vec<Vec<f64>> = (0..batch)
                    .map(|_| {
                        (0..n)
                            .map(|i| settings.fd_delta * scale[i] * rng.random_range(-1.0..1.0))
                            .collect()
                    })
                    .collect();
                let g = fd_gradient(task, &theta, &perturbations, settings.ridge)?;
                vanilla(&g, &fisher, &mut fixed_rate)
            }
            Method::Power => {
                let perturbations: Vec<Vec<f64>> = (0..batch)
                    .map(|_| {
                        (0..n)
                            .map(|i| settings.power_sigma * scale[i] * normal.sample(&mut rng))
                            .collect()
                    })
                    .collect();
                power_step(task, &theta, &perturbations, settings.power_temperature)?
            }
        };
        for (t, s) in theta.iter_mut().zip(&step) {
            *t += s;
        }
        used += batch;
        let (r, features) = noiseless_return(task, &theta)?;
        fisher = fisher_from_features(&features, n, settings.sigma);
        curve.rollouts.push(used);
        curve.returns.push(r);
    }
    if curve.rollouts.len() == 1 {
        return Err(DmpError::Invalid(format!(
            "a budget of {} rollouts is less than one batch of {batch}",
            settings.rollouts
        )));
    }
    curve.theta = theta;
    Ok(curve)
}

/// The reward of the Peters & Schaal motor-primitive benchmarks, per step, on a trajectory of
/// positions, velocities, accelerations (dofs per step, summed over dofs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// `−c1 ÿ²` in the first half, `−c2 ((y − g)² + ẏ²)` in the second (c1 = 0.01, c2 = 1000).
    MinimumMotorCommand,
    /// c1 = 1e-4, c2 = 200, plus `−c3 (y_F − via)²` at F = 0.35 T (c3 = 2e4, via 0.5).
    ViaPoint,
}

impl Objective {
    /// The reward of step `t` of `steps` for one dof.
    pub fn reward(self, t: usize, steps: usize, y: f64, yd: f64, ydd: f64, goal: f64) -> f64 {
        let (c1, c2) = match self {
            Objective::MinimumMotorCommand => (0.01, 1000.0),
            Objective::ViaPoint => (1e-4, 200.0),
        };
        let mut r = if 2 * t < steps {
            -c1 * ydd * ydd
        } else {
            -c2 * ((y - goal).powi(2) + yd * yd)
        };
        if self == Objective::ViaPoint && t == (steps as f64 * 0.35).round() as usize {
            r -= 2e4 * (y - 0.5).powi(2);
        }
        r
    }
}

/// A task on the DMP's own output (no simulator): 1 or more dofs from 0 to goal 1 over 1 s,
/// `steps` output steps; the reward of [`Objective`] on y, ẏ, ÿ.
#[derive(Debug, Clone)]
pub struct DmpTask {
    /// The primitive (start, goal, τ set).
    pub dmp: DiscreteDmp,
    /// Output steps.
    pub steps: usize,
    /// The objective.
    pub objective: Objective,
}

impl EpisodicTask for DmpTask {
    fn params(&self) -> usize {
        self.dmp.weights().len()
    }
    fn steps(&self) -> usize {
        self.steps
    }
    fn dofs(&self) -> usize {
        self.dmp.dofs()
    }
    fn rollout(
        &self,
        theta: &[f64],
        noise: &[f64],
        rewards: &mut [f64],
        features: &mut [f64],
    ) -> Result<(), DmpError> {
        let mut dmp = self.dmp.clone();
        dmp.set_weights(theta)?;
        let (y0, g, tau) = (dmp.start().to_vec(), dmp.goal().to_vec(), dmp.tau());
        dmp.reset(&y0, &g, tau)?;
        let dofs = dmp.dofs();
        let n = self.params();
        let k = dmp.kernels();
        let dt = tau / self.steps as f64;
        let mut phi = vec![0.0; k];
        for t in 0..self.steps {
            let x = dmp.state().x;
            let row = &mut features[t * n..(t + 1) * n];
            row.fill(0.0);
            for d in 0..dofs {
                dmp.features(d, x, &mut phi);
                row[d * k..(d + 1) * k].copy_from_slice(&phi);
            }
            let ydd = dmp.step(
                dt,
                StepInput {
                    noise: Some(&noise[t * dofs..(t + 1) * dofs]),
                    ..Default::default()
                },
            )?;
            let s = dmp.state();
            rewards[t] = (0..dofs)
                .map(|d| {
                    self.objective
                        .reward(t, self.steps, s.y[d], s.z[d] / tau, ydd[d], g[d])
                })
                .sum();
        }
        Ok(())
    }
}

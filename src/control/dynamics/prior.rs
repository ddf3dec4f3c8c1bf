//! The dynamics prior: a Gaussian mixture over the transitions y = [x_t; u_t; x_{t+1}] of the
//! most recent trajectories, turned into a normal-inverse-Wishart prior per time step.
//!
//! ```text
//! clusters K = clamp(⌊points / min_samples_per_cluster⌋, 2, max_clusters)
//! EM ≤ em_iterations: E: r_ik ∝ w_k N(y_i | μ_k, Σ_k);  M: w_k = mean_i r_ik, μ_k, Σ_k + 1e-6 I
//!   first fit (or K changed): random hard assignment, Σ_k = cov(all points) / K + 2e-6 I,
//!   equal masses; later fits warm-start from the previous clusters;
//!   a cluster whose mass falls under 1e-4 / K restarts from the data's mean and covariance;
//!   stop when the log-likelihood falls or changes by under 1e-5 of its magnitude.
//! prior at step t from the N query points y_i:  w_k = mean_i r_ik,  μ0 = Σ w_k μ_k,
//!   Σ0 = Σ w_k [Σ_k + (μ_k − μ0)(μ_k − μ0)ᵀ],  m = strength,
//!   n0 = strength · max(0, 1 − (D + 2) / N_gmm),  Φ = strength · Σ0
//! ```
//! (D = 2 dx + du; N_gmm the points at the last re-initialization.) Defaults are the MuJoCo peg
//! examples' of cbfinn/gps (its general defaults: 20 samples per cluster, 50 clusters).

use std::collections::VecDeque;

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

use super::{DynamicsError, Samples};

/// A normal-inverse-Wishart prior on one step's transition moments.
#[derive(Debug, Clone, PartialEq)]
pub struct NiwPrior {
    /// μ0 (D = 2 dx + du).
    pub mean: DVector<f64>,
    /// Φ (D × D).
    pub phi: DMatrix<f64>,
    /// Strength of the mean (pseudo-samples).
    pub m: f64,
    /// Strength of the covariance (pseudo-samples).
    pub n0: f64,
}

/// Settings of [`DynamicsPrior`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GmmSettings {
    /// Transition points per cluster (default 40).
    pub min_samples_per_cluster: usize,
    /// At most this many clusters (default 20; at least 2).
    pub max_clusters: usize,
    /// Trajectories kept, the most recent (default 20).
    pub max_trajectories: usize,
    /// Pseudo-samples the prior counts as (default 1).
    pub strength: f64,
    /// EM iterations at most (default 100).
    pub em_iterations: usize,
}

impl Default for GmmSettings {
    fn default() -> Self {
        GmmSettings {
            min_samples_per_cluster: 40,
            max_clusters: 20,
            max_trajectories: 20,
            strength: 1.0,
            em_iterations: 100,
        }
    }
}

impl GmmSettings {
    /// Errors: [`DynamicsError::Settings`] naming a zero count, fewer than 2 clusters or a
    /// non-positive strength.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        let bad = |m: String| Err(DynamicsError::Settings(m));
        if self.min_samples_per_cluster == 0 {
            return bad("min_samples_per_cluster 0 (expected at least 1)".into());
        }
        if self.max_clusters < 2 {
            return bad(format!(
                "max_clusters {} (expected at least 2)",
                self.max_clusters
            ));
        }
        if self.max_trajectories == 0 {
            return bad("max_trajectories 0 (expected at least 1)".into());
        }
        if !(self.strength.is_finite() && self.strength > 0.0) {
            return bad(format!(
                "strength {} (expected a finite value > 0)",
                self.strength
            ));
        }
        if self.em_iterations == 0 {
            return bad("em_iterations 0 (expected at least 1)".into());
        }
        Ok(())
    }
}

/// A Gaussian mixture with its covariances' Cholesky factors.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct Gmm {
    log_weights: Vec<f64>,
    means: Vec<DVector<f64>>,
    covs: Vec<DMatrix<f64>>,
    lowers: Vec<DMatrix<f64>>,
    log_dets: Vec<f64>,
}

fn log_sum_exp(v: &[f64]) -> f64 {
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return max;
    }
    max + v.iter().map(|x| (x - max).exp()).sum::<f64>().ln()
}

/// A cluster's covariance with its Cholesky factor and log-determinant.
type Factored = (DMatrix<f64>, DMatrix<f64>, f64);

/// The Cholesky factor of `cov`, adding to its diagonal (1e-9, then ten times more each time)
/// until it is positive definite, at most until the jitter exceeds the matrix's largest entry
/// times its size (a finite symmetric matrix is positive definite by then).
///
/// Errors: [`DynamicsError::NonFinite`] for a covariance with a NaN or an infinity (points so
/// large that their moments overflow), which no jitter repairs — it used to loop forever.
fn factor(mut cov: DMatrix<f64>) -> Result<Factored, DynamicsError> {
    if let Some(index) = cov.iter().position(|v| !v.is_finite()) {
        return Err(DynamicsError::NonFinite {
            what: "a mixture cluster's covariance (the points' moments overflow)",
            index,
        });
    }
    let bound = cov.amax().max(1.0) * cov.nrows().max(1) as f64 * 10.0;
    let mut jitter = 1e-9;
    loop {
        if let Some(c) = cov.clone().cholesky() {
            let l = c.l();
            let log_det = 2.0 * l.diagonal().iter().map(|d| d.ln()).sum::<f64>();
            return Ok((cov, l, log_det));
        }
        if jitter > bound {
            return Err(DynamicsError::NonFinite {
                what: "a mixture cluster's covariance (not symmetric positive semi-definite)",
                index: 0,
            });
        }
        for i in 0..cov.nrows() {
            cov[(i, i)] += jitter;
        }
        jitter *= 10.0;
    }
}

/// The weighted mean and covariance of the points, the columns of `points` (D × n), with
/// non-negative `weights` (n): one matrix product, no per-point allocation.
fn moments(points: &DMatrix<f64>, weights: &[f64]) -> (DVector<f64>, DMatrix<f64>) {
    let total: f64 = weights.iter().sum::<f64>().max(1e-300);
    let mean = points * DVector::from_column_slice(weights) / total;
    let mut scaled = points.clone();
    for (mut column, w) in scaled.column_iter_mut().zip(weights) {
        column -= &mean;
        column *= w.max(0.0).sqrt();
    }
    let cov = &scaled * scaled.transpose() / total;
    let cov = (&cov + cov.transpose()) * 0.5;
    (mean, cov)
}

impl Gmm {
    fn from_parts(
        weights: Vec<f64>,
        means: Vec<DVector<f64>>,
        covs: Vec<DMatrix<f64>>,
    ) -> Result<Gmm, DynamicsError> {
        let mut gmm = Gmm {
            log_weights: weights.iter().map(|w| w.max(1e-300).ln()).collect(),
            means,
            covs: Vec::new(),
            lowers: Vec::new(),
            log_dets: Vec::new(),
        };
        let factored: Vec<_> = covs.into_par_iter().map(factor).collect::<Result<_, _>>()?;
        for (cov, l, log_det) in factored {
            gmm.covs.push(cov);
            gmm.lowers.push(l);
            gmm.log_dets.push(log_det);
        }
        Ok(gmm)
    }

    fn clusters(&self) -> usize {
        self.means.len()
    }

    /// Responsibilities (one vector per cluster over the points, the columns of `points`) and
    /// the total log-likelihood: r_ik ∝ w_k N(y_i | μ_k, Σ_k).
    fn responsibilities(&self, points: &DMatrix<f64>) -> (Vec<Vec<f64>>, f64) {
        let (d, n) = points.shape();
        let constant = d as f64 * (2.0 * std::f64::consts::PI).ln();
        // joint[k][i] = log w_k + log N(y_i | μ_k, Σ_k).
        // (The clusters, then chunks of points, on the rayon pool: each number is computed as
        // alone, and the log-likelihood summed in point order: the same on any thread count.)
        let joint: Vec<Vec<f64>> = (0..self.clusters())
            .into_par_iter()
            .map(|k| {
                let mut diff = points.clone();
                for mut column in diff.column_iter_mut() {
                    column -= &self.means[k];
                }
                let base = self.log_weights[k] - 0.5 * (constant + self.log_dets[k]);
                if self.lowers[k].solve_lower_triangular_mut(&mut diff) {
                    diff.column_iter()
                        .map(|z| base - 0.5 * z.norm_squared())
                        .collect()
                } else {
                    vec![f64::NEG_INFINITY; n]
                }
            })
            .collect();
        let k = joint.len();
        const CHUNK: usize = 256;
        // Per chunk of points: the normalized responsibilities (point-major) and each point's
        // log normalizer.
        let chunks: Vec<(Vec<f64>, Vec<f64>)> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let points = c * CHUNK..((c + 1) * CHUNK).min(n);
                let mut r = Vec::with_capacity(points.len() * k);
                let mut norms = Vec::with_capacity(points.len());
                let mut j = vec![0.0; k];
                for i in points {
                    for (v, row) in j.iter_mut().zip(&joint) {
                        *v = row[i];
                    }
                    let norm = log_sum_exp(&j);
                    norms.push(norm);
                    r.extend(j.iter().map(|v| (v - norm).exp()));
                }
                (r, norms)
            })
            .collect();
        let mut ll = 0.0;
        let mut by_cluster = vec![Vec::with_capacity(n); k];
        for (r, norms) in &chunks {
            for (i, norm) in norms.iter().enumerate() {
                ll += norm;
                for (c, column) in by_cluster.iter_mut().enumerate() {
                    column.push(r[i * k + c]);
                }
            }
        }
        (by_cluster, ll)
    }

    /// EM from `init` (or a random hard assignment into `k` clusters).
    fn em(
        points: &DMatrix<f64>,
        k: usize,
        init: Option<Gmm>,
        iterations: usize,
        rng: &mut impl Rng,
    ) -> Result<Gmm, DynamicsError> {
        let (d, n) = points.shape();
        let (data_mean, data_cov) = moments(points, &vec![1.0; n]);
        let mut gmm = match init {
            Some(g) if g.clusters() == k => g,
            _ => {
                let assignment: Vec<usize> = (0..n).map(|_| rng.random_range(0..k)).collect();
                let base = &data_cov / k as f64 + DMatrix::identity(d, d) * 2e-6;
                let means = (0..k)
                    .map(|c| {
                        let w: Vec<f64> = assignment.iter().map(|&a| f64::from(a == c)).collect();
                        if w.iter().sum::<f64>() > 0.0 {
                            moments(points, &w).0
                        } else {
                            points.column(rng.random_range(0..n)).into_owned()
                        }
                    })
                    .collect();
                Gmm::from_parts(vec![1.0 / k as f64; k], means, vec![base; k])?
            }
        };
        let mut previous = f64::NEG_INFINITY;
        for _ in 0..iterations {
            let (r, ll) = gmm.responsibilities(points);
            if ll < previous || (ll - previous).abs() < 1e-5 * previous.abs() {
                break;
            }
            previous = ll;
            // The M-step, one cluster per task on the rayon pool (each computed as alone: the
            // same numbers on any thread count).
            let parts: Vec<(f64, DVector<f64>, DMatrix<f64>)> = (0..k)
                .into_par_iter()
                .map(|c| {
                    let w = &r[c];
                    let mass = w.iter().sum::<f64>() / n as f64;
                    if mass < 1e-4 / k as f64 {
                        // A starved cluster restarts from the whole data.
                        return (
                            1.0 / k as f64,
                            data_mean.clone(),
                            &data_cov + DMatrix::identity(d, d) * 1e-6,
                        );
                    }
                    let (mean, cov) = moments(points, w);
                    (mass, mean, cov + DMatrix::identity(d, d) * 1e-6)
                })
                .collect();
            let mut weights = Vec::with_capacity(k);
            let mut means = Vec::with_capacity(k);
            let mut covs = Vec::with_capacity(k);
            for (w, m, c) in parts {
                weights.push(w);
                means.push(m);
                covs.push(c);
            }
            let total: f64 = weights.iter().sum();
            let weights = weights.iter().map(|w| w / total).collect();
            gmm = Gmm::from_parts(weights, means, covs)?;
        }
        Ok(gmm)
    }
}

/// A Gaussian mixture over points of any one dimension D, refitted by EM (warm-started) each
/// time it is given points, turned into a normal-inverse-Wishart prior for the points of one
/// time step ([`MixturePrior::evaluate`]). [`DynamicsPrior`] is one over transitions; guided
/// policy search's policy prior is one over [x_t; μ_θ(o_t)].
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct MixturePrior {
    settings: GmmSettings,
    gmm: Option<Gmm>,
    points_at_init: usize,
    rng: rand_chacha::ChaCha8Rng,
}

impl MixturePrior {
    /// An empty mixture; its EM initializations draw from `seed`.
    ///
    /// Errors: [`GmmSettings::validate`]'s.
    pub fn new(settings: GmmSettings, seed: u64) -> Result<MixturePrior, DynamicsError> {
        settings.validate()?;
        Ok(MixturePrior {
            settings,
            gmm: None,
            points_at_init: 0,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed),
        })
    }

    /// Clusters of the current mixture (0 before the first fit).
    pub fn clusters(&self) -> usize {
        self.gmm.as_ref().map_or(0, Gmm::clusters)
    }

    /// Refits the mixture over `points` (all of one dimension): K = clamp(⌊points /
    /// min_samples_per_cluster⌋, 2, max_clusters), warm-started from the last fit when K is
    /// the same. No points: the mixture is left as it was.
    ///
    /// Errors: [`DynamicsError::Dimension`] for points of unequal dimensions;
    /// [`DynamicsError::NonFinite`] for a non-finite entry.
    pub fn fit(&mut self, points: &[DVector<f64>]) -> Result<(), DynamicsError> {
        let Some(d) = points.first().map(|p| p.len()) else {
            return Ok(());
        };
        if let Some(p) = points.iter().find(|p| p.len() != d) {
            return Err(DynamicsError::Dimension {
                what: "mixture points",
                expected: d,
                got: p.len(),
            });
        }
        if let Some(index) = points
            .iter()
            .flat_map(|p| p.iter())
            .position(|v| !v.is_finite())
        {
            return Err(DynamicsError::NonFinite {
                what: "mixture points",
                index,
            });
        }
        let k = (points.len() / self.settings.min_samples_per_cluster)
            .clamp(2, self.settings.max_clusters)
            .min(points.len().max(1));
        let points_len = points.len();
        let points = DMatrix::from_columns(points);
        let previous = self.gmm.take();
        if previous.as_ref().is_none_or(|g| g.clusters() != k) {
            self.points_at_init = points_len;
        }
        self.gmm = Some(Gmm::em(
            &points,
            k,
            previous,
            self.settings.em_iterations,
            &mut self.rng,
        )?);
        Ok(())
    }

    /// The prior for a step whose points are `points` (None before the first fit):
    /// the mixture weights from their mean responsibilities, the moments of the weighted
    /// mixture, strengths from the settings (module docs).
    pub fn evaluate(&self, points: &[DVector<f64>]) -> Option<NiwPrior> {
        let gmm = self.gmm.as_ref()?;
        if points.is_empty() {
            return None;
        }
        let (r, _) = gmm.responsibilities(&DMatrix::from_columns(points));
        let k = gmm.clusters();
        let mut w: Vec<f64> = (0..k)
            .map(|c| r[c].iter().sum::<f64>() / points.len() as f64)
            .collect();
        let total: f64 = w.iter().sum::<f64>().max(1e-300);
        w.iter_mut().for_each(|v| *v /= total);
        let d = points[0].len();
        let mean = (0..k).fold(DVector::zeros(d), |acc, c| acc + &gmm.means[c] * w[c]);
        let sigma = (0..k).fold(DMatrix::zeros(d, d), |acc, c| {
            let diff = &gmm.means[c] - &mean;
            acc + (&gmm.covs[c] + &diff * diff.transpose()) * w[c]
        });
        let s = self.settings.strength;
        let n_gmm = self.points_at_init.max(1) as f64;
        Some(NiwPrior {
            mean,
            phi: sigma * s,
            m: s,
            n0: s * (1.0 - (d as f64 + 2.0) / n_gmm).max(0.0),
        })
    }
}

/// The prior of one condition (or of several sharing it): the most recent trajectories and
/// the mixture over their transitions. Feed it every iteration's samples with
/// [`DynamicsPrior::update`]; fit with `dynamics::fit(samples, Some(&prior), …)`.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct DynamicsPrior {
    settings: GmmSettings,
    dx: usize,
    du: usize,
    steps: usize,
    trajectories: VecDeque<(Vec<f64>, Vec<f64>)>,
    mixture: MixturePrior,
}

impl DynamicsPrior {
    /// An empty prior for states of `dx`, actions of `du`, trajectories of `steps` steps; its
    /// EM initializations draw from `seed`.
    ///
    /// Errors: [`GmmSettings::validate`]'s; [`DynamicsError::Dimension`] for dx = 0 or fewer
    /// than 2 steps.
    pub fn new(
        dx: usize,
        du: usize,
        steps: usize,
        settings: GmmSettings,
        seed: u64,
    ) -> Result<DynamicsPrior, DynamicsError> {
        settings.validate()?;
        if dx == 0 || steps < 2 {
            return Err(DynamicsError::Dimension {
                what: "prior (dx, steps)",
                expected: 2,
                got: dx.min(steps),
            });
        }
        Ok(DynamicsPrior {
            settings,
            dx,
            du,
            steps,
            trajectories: VecDeque::new(),
            mixture: MixturePrior::new(settings, seed)?,
        })
    }

    /// Trajectories held.
    pub fn trajectories(&self) -> usize {
        self.trajectories.len()
    }

    /// Clusters of the current mixture (0 before the first update).
    pub fn clusters(&self) -> usize {
        self.mixture.clusters()
    }

    /// Adds `samples`' trajectories (dropping the oldest beyond the window) and refits the
    /// mixture over all their transitions.
    ///
    /// Errors: [`Samples::check`]'s; [`DynamicsError::Dimension`] for samples of other sizes.
    pub fn update(&mut self, samples: &Samples<'_>) -> Result<(), DynamicsError> {
        samples.check()?;
        if (samples.dx, samples.du, samples.steps) != (self.dx, self.du, self.steps) {
            return Err(DynamicsError::Dimension {
                what: "samples (dx, du, steps) against the prior's",
                expected: self.dx * 1_000_000 + self.du * 1000 + self.steps,
                got: samples.dx * 1_000_000 + samples.du * 1000 + samples.steps,
            });
        }
        let (sx, su) = (self.steps * self.dx, self.steps * self.du);
        for i in 0..samples.count() {
            self.trajectories.push_back((
                samples.x[i * sx..(i + 1) * sx].to_vec(),
                samples.u[i * su..(i + 1) * su].to_vec(),
            ));
            if self.trajectories.len() > self.settings.max_trajectories {
                self.trajectories.pop_front();
            }
        }
        let (xs, us): (Vec<f64>, Vec<f64>) = (
            self.trajectories
                .iter()
                .flat_map(|(x, _)| x.iter().copied())
                .collect(),
            self.trajectories
                .iter()
                .flat_map(|(_, u)| u.iter().copied())
                .collect(),
        );
        let all = Samples {
            dx: self.dx,
            du: self.du,
            steps: self.steps,
            x: &xs,
            u: &us,
        };
        let points: Vec<DVector<f64>> = (0..all.count())
            .flat_map(|i| (0..self.steps - 1).map(move |t| (i, t)))
            .map(|(i, t)| all.transition(i, t))
            .collect();
        self.mixture.fit(&points)
    }

    /// The prior for a step whose transitions are `points` (None before the first update).
    pub fn evaluate(&self, points: &[DVector<f64>]) -> Option<NiwPrior> {
        self.mixture.evaluate(points)
    }
}

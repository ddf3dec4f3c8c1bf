//! The Gaussian MLP policy of mjrl/DAPG: `a ~ N(μ(s), diag(σ²))` with
//! `μ(s) = out_scale ⊙ net((s − in_shift) / in_scale) + out_shift` and a state-independent,
//! learned `log σ` (floored). The normalization is frozen (set once from data). The flat
//! parameter buffer holds the network's parameters followed by `log σ` (act_dim values).

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use super::activation::Activation;
use super::error::NnError;
use super::mlp::{Mlp, Workspace};
use super::scalar::Real;

/// Frozen input and output normalization of a policy.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalization {
    /// Subtracted from observations (obs_dim).
    pub in_shift: Vec<f64>,
    /// Observations are divided by it (obs_dim, each ≥ the floor it was made with).
    pub in_scale: Vec<f64>,
    /// Added to the network's outputs after scaling (act_dim).
    pub out_shift: Vec<f64>,
    /// Multiplies the network's outputs (act_dim).
    pub out_scale: Vec<f64>,
}

/// Default floor on normalization scales: a dimension that is (nearly) constant in the data is
/// divided by this rather than by ~0 (mjrl's 1e-8 turns such a dimension into noise × 10⁸).
pub const SCALE_FLOOR: f64 = 1e-2;

/// ln(2π).
const LN_2PI: f64 = 1.837_877_066_409_345_5;

impl Normalization {
    /// The identity (shift 0, scale 1).
    pub fn identity(obs_dim: usize, act_dim: usize) -> Normalization {
        Normalization {
            in_shift: vec![0.0; obs_dim],
            in_scale: vec![1.0; obs_dim],
            out_shift: vec![0.0; act_dim],
            out_scale: vec![1.0; act_dim],
        }
    }

    /// Means and standard deviations of `observations` (n × obs_dim) and `actions`
    /// (n × act_dim), the scales floored at `scale_floor`.
    ///
    /// Errors: [`NnError::Dimension`] for no rows or mismatched shapes; [`NnError::NotFinite`].
    pub fn from_data(
        observations: &[f64],
        actions: &[f64],
        obs_dim: usize,
        act_dim: usize,
        scale_floor: f64,
    ) -> Result<Normalization, NnError> {
        let rows = observations.len() / obs_dim.max(1);
        if rows == 0 || observations.len() != rows * obs_dim || actions.len() != rows * act_dim {
            return Err(NnError::Dimension(format!(
                "normalization from {} observation values (obs_dim {obs_dim}) and {} action values (act_dim {act_dim})",
                observations.len(),
                actions.len()
            )));
        }
        let stats = |data: &[f64], dim: usize, what: &'static str| {
            let mut mean = vec![0.0; dim];
            let mut var = vec![0.0; dim];
            for row in data.chunks_exact(dim) {
                for (m, v) in mean.iter_mut().zip(row) {
                    *m += v;
                }
            }
            mean.iter_mut().for_each(|m| *m /= rows as f64);
            for row in data.chunks_exact(dim) {
                for ((s, v), m) in var.iter_mut().zip(row).zip(&mean) {
                    *s += (v - m) * (v - m);
                }
            }
            let scale: Vec<f64> = var
                .iter()
                .map(|s| (s / rows as f64).sqrt().max(scale_floor))
                .collect();
            if mean.iter().chain(&scale).any(|v| !v.is_finite()) {
                return Err(NnError::NotFinite(what));
            }
            Ok((mean, scale))
        };
        let (in_shift, in_scale) = stats(observations, obs_dim, "observations")?;
        let (out_shift, out_scale) = stats(actions, act_dim, "actions")?;
        Ok(Normalization {
            in_shift,
            in_scale,
            out_shift,
            out_scale,
        })
    }
}

/// Which behaviour-cloning loss.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BcLoss {
    /// Mean squared error of the mean action (over batch and action dimensions; log σ is not
    /// trained).
    Mse,
    /// Gaussian negative log-likelihood of the expert action (mean over the batch; trains the
    /// mean and log σ).
    Nll,
}

/// A Gaussian MLP policy.
#[derive(Debug, Clone)]
pub struct GaussianPolicy<T: Real = f32> {
    mlp: Mlp,
    /// Network parameters, then `log σ` (act_dim).
    pub params: Vec<T>,
    normalization: Normalization,
    in_shift: Vec<T>,
    in_inv_scale: Vec<T>,
    out_shift: Vec<T>,
    out_scale: Vec<T>,
    /// Lower bound on `log σ`, applied by [`GaussianPolicy::clamp_log_std`] (mjrl: −3).
    pub log_std_min: f64,
}

/// Reusable buffers of a [`GaussianPolicy`].
#[derive(Debug, Clone, Default)]
pub struct PolicyWorkspace<T> {
    /// The network's workspace.
    pub mlp: Workspace<T>,
    obs: Vec<T>,
    d_out: Vec<T>,
    /// One row's error μ − μ* (the weighted loss).
    error: Vec<T>,
}

impl<T: Real> GaussianPolicy<T> {
    /// A policy `obs_dim → hidden… → act_dim` with PyTorch-style initialization, the last
    /// layer scaled by 0.01 (mjrl), `log σ = init_log_std`, identity normalization, and
    /// `log_std_min = −3`.
    ///
    /// Errors: [`NnError::Architecture`] for zero widths.
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        activation: Activation,
        init_log_std: f64,
        rng: &mut impl Rng,
    ) -> Result<Self, NnError> {
        let mut sizes = vec![obs_dim];
        sizes.extend_from_slice(hidden);
        sizes.push(act_dim);
        let mlp = Mlp::new(&sizes, activation)?;
        let mut params = mlp.init::<T>(rng, 0.01);
        params.extend(std::iter::repeat_n(T::lit(init_log_std), act_dim));
        let mut policy = GaussianPolicy {
            mlp,
            params,
            normalization: Normalization::identity(obs_dim, act_dim),
            in_shift: Vec::new(),
            in_inv_scale: Vec::new(),
            out_shift: Vec::new(),
            out_scale: Vec::new(),
            log_std_min: -3.0,
        };
        policy.set_normalization(Normalization::identity(obs_dim, act_dim))?;
        Ok(policy)
    }

    /// The network architecture.
    pub fn mlp(&self) -> &Mlp {
        &self.mlp
    }
    /// Observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.mlp.input_dim()
    }
    /// Action dimension.
    pub fn act_dim(&self) -> usize {
        self.mlp.output_dim()
    }
    /// Length of the parameter buffer (network + log σ).
    pub fn num_params(&self) -> usize {
        self.params.len()
    }
    /// The network part of the parameters.
    pub fn network_params(&self) -> &[T] {
        &self.params[..self.mlp.num_params()]
    }
    /// `log σ` (act_dim).
    pub fn log_std(&self) -> &[T] {
        &self.params[self.mlp.num_params()..]
    }
    /// `log σ`, mutable.
    pub fn log_std_mut(&mut self) -> &mut [T] {
        let n = self.mlp.num_params();
        &mut self.params[n..]
    }
    /// Clamps `log σ` from below at `log_std_min` (after every update, as mjrl does).
    pub fn clamp_log_std(&mut self) {
        let min = T::lit(self.log_std_min);
        for l in self.log_std_mut() {
            if *l < min {
                *l = min;
            }
        }
    }
    /// The frozen normalization.
    pub fn normalization(&self) -> &Normalization {
        &self.normalization
    }

    /// Sets the normalization.
    ///
    /// Errors: [`NnError::Dimension`] for vectors of the wrong lengths; [`NnError::NotFinite`]
    /// for non-finite values or scales that are not positive.
    pub fn set_normalization(&mut self, n: Normalization) -> Result<(), NnError> {
        let (od, ad) = (self.obs_dim(), self.act_dim());
        if n.in_shift.len() != od
            || n.in_scale.len() != od
            || n.out_shift.len() != ad
            || n.out_scale.len() != ad
        {
            return Err(NnError::Dimension(format!(
                "normalization for obs_dim {} / act_dim {} on a policy with {od} / {ad}",
                n.in_shift.len(),
                n.out_shift.len()
            )));
        }
        let all = n
            .in_shift
            .iter()
            .chain(&n.in_scale)
            .chain(&n.out_shift)
            .chain(&n.out_scale);
        if all.clone().any(|v| !v.is_finite())
            || n.in_scale
                .iter()
                .chain(&n.out_scale)
                .any(|s| s.is_nan() || *s <= 0.0)
        {
            return Err(NnError::NotFinite("normalization"));
        }
        self.in_shift = n.in_shift.iter().map(|v| T::lit(*v)).collect();
        self.in_inv_scale = n.in_scale.iter().map(|v| T::lit(1.0 / v)).collect();
        self.out_shift = n.out_shift.iter().map(|v| T::lit(*v)).collect();
        self.out_scale = n.out_scale.iter().map(|v| T::lit(*v)).collect();
        self.normalization = n;
        Ok(())
    }

    /// Normalizes `obs` (batch × obs_dim, any float) into `out`.
    ///
    /// Errors: [`NnError::Dimension`] for a length that is not a multiple of obs_dim or a
    /// short `out`; [`NnError::NotFinite`] for NaN or infinite observations.
    pub fn normalize_obs(&self, obs: &[f64], out: &mut Vec<T>) -> Result<usize, NnError> {
        let od = self.obs_dim();
        if obs.is_empty() || obs.len() % od != 0 {
            return Err(NnError::Dimension(format!(
                "{} observation values for obs_dim {od}",
                obs.len()
            )));
        }
        if obs.iter().any(|v| !v.is_finite()) {
            return Err(NnError::NotFinite("observations"));
        }
        out.resize(obs.len(), T::zero());
        for (row_out, row) in out.chunks_exact_mut(od).zip(obs.chunks_exact(od)) {
            for j in 0..od {
                row_out[j] = (T::lit(row[j]) - self.in_shift[j]) * self.in_inv_scale[j];
            }
        }
        Ok(obs.len() / od)
    }

    /// The mean actions μ (batch × act_dim, in action units) for already-normalized
    /// observations, left in `ws` and returned.
    pub fn mean_normalized<'w>(
        &self,
        obs_normalized: &[T],
        batch: usize,
        ws: &'w mut PolicyWorkspace<T>,
    ) -> &'w [T] {
        let ad = self.act_dim();
        self.mlp
            .forward(self.network_params(), obs_normalized, batch, &mut ws.mlp);
        ws.d_out.resize(batch * ad, T::zero());
        let out = ws.mlp.layer_output(self.mlp.layers() - 1);
        for (o, y) in ws.d_out.chunks_exact_mut(ad).zip(out.chunks_exact(ad)) {
            for j in 0..ad {
                o[j] = y[j] * self.out_scale[j] + self.out_shift[j];
            }
        }
        &ws.d_out[..batch * ad]
    }

    /// The deterministic action μ(obs) for one observation, written to `action`.
    ///
    /// Errors: [`NnError::Dimension`] for wrong lengths; [`NnError::NotFinite`] for a NaN or
    /// infinite observation.
    pub fn act(
        &self,
        obs: &[f64],
        action: &mut [f64],
        ws: &mut PolicyWorkspace<T>,
    ) -> Result<(), NnError> {
        if obs.len() != self.obs_dim() || action.len() != self.act_dim() {
            return Err(NnError::Dimension(format!(
                "act: observation {} (expected {}), action {} (expected {})",
                obs.len(),
                self.obs_dim(),
                action.len(),
                self.act_dim()
            )));
        }
        let mut obs_buf = std::mem::take(&mut ws.obs);
        self.normalize_obs(obs, &mut obs_buf)?;
        let mean = self.mean_normalized(&obs_buf, 1, ws);
        for (a, m) in action.iter_mut().zip(mean) {
            *a = m.as_f64();
        }
        ws.obs = obs_buf;
        Ok(())
    }

    /// A sample `μ(obs) + σ ⊙ ε`, ε standard normal from `rng`, written to `action`.
    ///
    /// Errors: as [`GaussianPolicy::act`].
    pub fn sample(
        &self,
        obs: &[f64],
        rng: &mut impl Rng,
        action: &mut [f64],
        ws: &mut PolicyWorkspace<T>,
    ) -> Result<(), NnError> {
        self.act(obs, action, ws)?;
        for (a, l) in action.iter_mut().zip(self.log_std()) {
            let eps: f64 = StandardNormal.sample(rng);
            *a += l.as_f64().exp() * eps;
        }
        Ok(())
    }

    /// `log π(action | obs)` for one observation.
    ///
    /// Errors: as [`GaussianPolicy::act`].
    pub fn log_prob(
        &self,
        obs: &[f64],
        action: &[f64],
        ws: &mut PolicyWorkspace<T>,
    ) -> Result<f64, NnError> {
        let mut mean = vec![0.0; self.act_dim()];
        self.act(obs, &mut mean, ws)?;
        let half_ln_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        Ok(mean
            .iter()
            .zip(action)
            .zip(self.log_std())
            .map(|((m, a), l)| {
                let l = l.as_f64();
                let z = (a - m) / l.exp();
                -0.5 * z * z - l - half_ln_2pi
            })
            .sum())
    }

    /// Adds `scale ×` the gradient of the behaviour-cloning loss summed over this batch to
    /// `grad` and returns `scale ×` that sum: MSE `Σ_b Σ_j (μ − a)² / act_dim`, or NLL
    /// `Σ_b −log π(a|s)`. With `scale = 1/B_total`, chunks of one batch add up to the mean.
    ///
    /// Panics on buffer lengths that do not match (internal use by the trainers).
    #[allow(clippy::too_many_arguments)]
    pub fn bc_loss_grad(
        &self,
        obs_normalized: &[T],
        actions: &[T],
        batch: usize,
        loss: BcLoss,
        scale: f64,
        ws: &mut PolicyWorkspace<T>,
        grad: &mut [T],
    ) -> f64 {
        let ad = self.act_dim();
        assert_eq!(actions.len(), batch * ad, "action batch shape");
        assert_eq!(grad.len(), self.params.len(), "gradient length");
        self.mean_normalized(obs_normalized, batch, ws);
        let n_net = self.mlp.num_params();
        let mut total = 0.0;
        // d_out now holds μ; overwrite it in place with dLoss/dy (the network's output).
        match loss {
            BcLoss::Mse => {
                let c = T::lit(2.0 * scale / ad as f64);
                for (row, a) in ws.d_out.chunks_exact_mut(ad).zip(actions.chunks_exact(ad)) {
                    for j in 0..ad {
                        let e = row[j] - a[j];
                        total += e.as_f64() * e.as_f64();
                        row[j] = c * e * self.out_scale[j];
                    }
                }
                total *= scale / ad as f64;
            }
            BcLoss::Nll => {
                let half_ln_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
                let log_std: Vec<f64> = self.log_std().iter().map(|l| l.as_f64()).collect();
                let inv_var: Vec<T> = log_std.iter().map(|l| T::lit((-2.0 * l).exp())).collect();
                let sc = T::lit(scale);
                for (row, a) in ws.d_out.chunks_exact_mut(ad).zip(actions.chunks_exact(ad)) {
                    for j in 0..ad {
                        let e = row[j] - a[j];
                        let z2 = (e * e * inv_var[j]).as_f64();
                        total += 0.5 * z2 + log_std[j] + half_ln_2pi;
                        grad[n_net + j] += T::lit(scale * (1.0 - z2));
                        row[j] = sc * e * inv_var[j] * self.out_scale[j];
                    }
                }
                total *= scale;
            }
        }
        self.backward_d_out(obs_normalized, batch, ws, &mut grad[..n_net]);
        total
    }

    /// Adds `scale ×` the gradient of the precision-weighted loss summed over this batch to
    /// the network part of `grad` and returns `scale ×` that sum:
    /// `Σ_b ½ (μ_b − μ*_b)ᵀ W_b (μ_b − μ*_b)`, with μ* the `targets` (batch × act_dim, action
    /// units) and W_b the `precisions` (batch × act_dim², row-major, symmetric), guided policy
    /// search's S-step (the mean-dependent part of KL(p ‖ π_θ) under the teacher's precision).
    /// log σ gets no gradient. With `scale = 1/B` it is the minibatch mean.
    ///
    /// Panics on buffer lengths that do not match (internal use by the trainers).
    #[allow(clippy::too_many_arguments)]
    pub fn weighted_loss_grad(
        &self,
        obs_normalized: &[T],
        targets: &[T],
        precisions: &[T],
        batch: usize,
        scale: f64,
        ws: &mut PolicyWorkspace<T>,
        grad: &mut [T],
    ) -> f64 {
        let ad = self.act_dim();
        assert_eq!(targets.len(), batch * ad, "target batch shape");
        assert_eq!(precisions.len(), batch * ad * ad, "precision batch shape");
        assert_eq!(grad.len(), self.params.len(), "gradient length");
        self.mean_normalized(obs_normalized, batch, ws);
        let n_net = self.mlp.num_params();
        let mut total = 0.0;
        let mut e = std::mem::take(&mut ws.error);
        e.resize(ad, T::zero());
        for ((row, a), w) in ws
            .d_out
            .chunks_exact_mut(ad)
            .zip(targets.chunks_exact(ad))
            .zip(precisions.chunks_exact(ad * ad))
        {
            for j in 0..ad {
                e[j] = row[j] - a[j];
            }
            for j in 0..ad {
                // (W e)_j; the loss adds ½ e_j (W e)_j.
                let mut we = T::zero();
                for k in 0..ad {
                    we += w[j * ad + k] * e[k];
                }
                total += 0.5 * (e[j] * we).as_f64();
                row[j] = T::lit(scale) * we * self.out_scale[j];
            }
        }
        ws.error = e;
        self.backward_d_out(obs_normalized, batch, ws, &mut grad[..n_net]);
        total * scale
    }

    /// The log-likelihoods `log π(a_b | s_b)` of a batch (normalized observations, actions
    /// in action units), written to `out` (batch).
    ///
    /// Panics on buffer lengths that do not match (internal use by the learners).
    pub fn log_probs(
        &self,
        obs_normalized: &[T],
        actions: &[T],
        batch: usize,
        ws: &mut PolicyWorkspace<T>,
        out: &mut [f64],
    ) {
        let ad = self.act_dim();
        assert_eq!(actions.len(), batch * ad, "action batch shape");
        assert_eq!(out.len(), batch, "output length");
        let log_std: Vec<f64> = self.log_std().iter().map(|l| l.as_f64()).collect();
        let constant: f64 = log_std.iter().sum::<f64>() + 0.5 * ad as f64 * LN_2PI;
        let inv_std: Vec<f64> = log_std.iter().map(|l| (-l).exp()).collect();
        let mean = self.mean_normalized(obs_normalized, batch, ws);
        for ((o, m), a) in out
            .iter_mut()
            .zip(mean.chunks_exact(ad))
            .zip(actions.chunks_exact(ad))
        {
            let mut q = 0.0;
            for j in 0..ad {
                let z = (a[j].as_f64() - m[j].as_f64()) * inv_std[j];
                q += z * z;
            }
            *o = -0.5 * q - constant;
        }
    }

    /// Adds `scale × Σ_b w_b ∇_θ log π(a_b | s_b)` to `grad` (all parameters, log σ
    /// included) and returns `scale × Σ_b w_b log π(a_b | s_b)`: the score-function gradient
    /// every policy-gradient estimator is built from (REINFORCE, NPG's g, DAPG's demonstration
    /// term, PPO's surrogate with `w_b = Â_b ρ_b` where unclipped). `∂ log π / ∂μ_j =
    /// (a_j − μ_j) / σ_j²`, `∂ log π / ∂ log σ_j = z_j² − 1`.
    ///
    /// Panics on buffer lengths that do not match (internal use by the learners).
    #[allow(clippy::too_many_arguments)]
    pub fn weighted_log_prob_grad(
        &self,
        obs_normalized: &[T],
        actions: &[T],
        weights: &[f64],
        batch: usize,
        scale: f64,
        ws: &mut PolicyWorkspace<T>,
        grad: &mut [T],
    ) -> f64 {
        let ad = self.act_dim();
        assert_eq!(actions.len(), batch * ad, "action batch shape");
        assert_eq!(weights.len(), batch, "weights length");
        assert_eq!(grad.len(), self.params.len(), "gradient length");
        let n_net = self.mlp.num_params();
        let log_std: Vec<f64> = self.log_std().iter().map(|l| l.as_f64()).collect();
        let inv_var: Vec<f64> = log_std.iter().map(|l| (-2.0 * l).exp()).collect();
        let constant: f64 = log_std.iter().sum::<f64>() + 0.5 * ad as f64 * LN_2PI;
        self.mean_normalized(obs_normalized, batch, ws);
        let mut total = 0.0;
        let mut d_log_std = vec![0.0; ad];
        // d_out holds μ; overwrite it with −∂(Σ w log π)/∂y (the backward pass adds the
        // gradient of a loss, so the sign is flipped back below).
        for ((row, a), &w) in ws
            .d_out
            .chunks_exact_mut(ad)
            .zip(actions.chunks_exact(ad))
            .zip(weights)
        {
            let mut q = 0.0;
            for j in 0..ad {
                let e = a[j].as_f64() - row[j].as_f64();
                let z2 = e * e * inv_var[j];
                q += z2;
                d_log_std[j] += w * (z2 - 1.0);
                row[j] = T::lit(-scale * w * e * inv_var[j] * self.out_scale[j].as_f64());
            }
            total += w * (-0.5 * q - constant);
        }
        let mut net = vec![T::zero(); n_net];
        self.backward_d_out(obs_normalized, batch, ws, &mut net);
        for (g, d) in grad[..n_net].iter_mut().zip(&net) {
            *g -= *d;
        }
        for (g, d) in grad[n_net..].iter_mut().zip(&d_log_std) {
            *g += T::lit(scale * d);
        }
        scale * total
    }

    /// Adds `scale × Σ_b Jᵀ Σ⁻¹ J v` (the mean part of the Fisher-vector product, summed over
    /// this batch) to `out`; `J = ∂μ/∂θ_net`. The log σ block and damping are added by
    /// [`GaussianPolicy::fisher_vector_product`].
    pub fn fisher_mean_part(
        &self,
        obs_normalized: &[T],
        batch: usize,
        v: &[T],
        scale: f64,
        ws: &mut PolicyWorkspace<T>,
        out: &mut [T],
    ) {
        let n_net = self.mlp.num_params();
        let ad = self.act_dim();
        let jv = self.mlp.jvp(
            self.network_params(),
            obs_normalized,
            batch,
            &v[..n_net],
            &mut ws.mlp,
        );
        ws.d_out.resize(batch * ad, T::zero());
        // J = diag(out_scale) · J_net, so Jᵀ Σ⁻¹ J v = J_netᵀ (out_scale² / σ² ⊙ J_net v).
        let weights: Vec<T> = (0..ad)
            .map(|j| {
                let l = self.log_std()[j].as_f64();
                let s = self.out_scale[j].as_f64();
                T::lit(scale * s * s * (-2.0 * l).exp())
            })
            .collect();
        for (o, row) in ws.d_out.chunks_exact_mut(ad).zip(jv.chunks_exact(ad)) {
            for j in 0..ad {
                o[j] = row[j] * weights[j];
            }
        }
        self.backward_d_out(obs_normalized, batch, ws, &mut out[..n_net]);
    }

    /// Back-propagates the output gradient held in `ws.d_out` (batch × act_dim, for the
    /// network's last forward pass) into `grad_net` (the network parameters' gradient, added).
    fn backward_d_out(
        &self,
        obs_normalized: &[T],
        batch: usize,
        ws: &mut PolicyWorkspace<T>,
        grad_net: &mut [T],
    ) {
        let d_out = std::mem::take(&mut ws.d_out);
        self.mlp.backward(
            self.network_params(),
            obs_normalized,
            &mut ws.mlp,
            &d_out[..batch * self.act_dim()],
            grad_net,
            None,
        );
        ws.d_out = d_out;
    }

    /// The Fisher-vector product of the policy averaged over a batch of normalized
    /// observations, plus damping: `F v = (1/B) Σ_b Jᵀ Σ⁻¹ J v_net ⊕ 2 v_logσ, + damping · v`
    /// (the Hessian of the mean KL divergence, as mjrl's NPG uses). Written to `out`.
    ///
    /// Errors: [`NnError::Dimension`] for wrong lengths.
    pub fn fisher_vector_product(
        &self,
        obs_normalized: &[T],
        batch: usize,
        v: &[T],
        damping: f64,
        ws: &mut PolicyWorkspace<T>,
        out: &mut [T],
    ) -> Result<(), NnError> {
        let n = self.params.len();
        if v.len() != n
            || out.len() != n
            || obs_normalized.len() != batch * self.obs_dim()
            || batch == 0
        {
            return Err(NnError::Dimension(format!(
                "Fisher-vector product: v {} / out {} (expected {n}), observations {} for batch {batch}",
                v.len(),
                out.len(),
                obs_normalized.len()
            )));
        }
        out.fill(T::zero());
        self.fisher_mean_part(obs_normalized, batch, v, 1.0 / batch as f64, ws, out);
        let n_net = self.mlp.num_params();
        let two = T::lit(2.0);
        for j in n_net..n {
            out[j] = two * v[j];
        }
        let d = T::lit(damping);
        for (o, vi) in out.iter_mut().zip(v) {
            *o += d * *vi;
        }
        Ok(())
    }
}

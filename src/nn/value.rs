//! A value function `V(features)`: an MLP with one linear output, fitted by MSE regression with
//! Adam (mjrl's baseline: 128-128 ReLU, lr 1e-3, weight decay 1e-3, batch 64).

use rand::Rng;
use rand::seq::SliceRandom;

use super::activation::Activation;
use super::adam::{Adam, AdamSettings};
use super::error::NnError;
use super::mlp::{Mlp, Workspace};

/// A value function on `feature_dim` features.
#[derive(Debug, Clone)]
pub struct ValueFunction {
    mlp: Mlp,
    /// The network's parameters.
    pub params: Vec<f32>,
    adam: Adam<f32>,
    ws: Workspace<f32>,
    grad: Vec<f32>,
}

impl ValueFunction {
    /// A value function `feature_dim → hidden… → 1` with PyTorch-style initialization.
    ///
    /// Errors: [`NnError::Architecture`] for zero widths; [`NnError::Setting`] from Adam.
    pub fn new(
        feature_dim: usize,
        hidden: &[usize],
        activation: Activation,
        adam: AdamSettings,
        rng: &mut impl Rng,
    ) -> Result<Self, NnError> {
        let mut sizes = vec![feature_dim];
        sizes.extend_from_slice(hidden);
        sizes.push(1);
        let mlp = Mlp::new(&sizes, activation)?;
        let params = mlp.init(rng, 1.0);
        Ok(ValueFunction {
            adam: Adam::new(mlp.num_params(), adam)?,
            grad: vec![0.0; mlp.num_params()],
            mlp,
            params,
            ws: Workspace::default(),
        })
    }

    /// The architecture.
    pub fn mlp(&self) -> &Mlp {
        &self.mlp
    }

    /// Predictions for `features` (rows × feature_dim), written to `out` (rows).
    ///
    /// Errors: [`NnError::Dimension`] for mismatched lengths.
    pub fn predict(&mut self, features: &[f32], out: &mut [f32]) -> Result<(), NnError> {
        let d = self.mlp.input_dim();
        if features.len() != out.len() * d {
            return Err(NnError::Dimension(format!(
                "{} feature values for {} predictions of dimension {d}",
                features.len(),
                out.len()
            )));
        }
        if out.is_empty() {
            return Ok(());
        }
        let y = self
            .mlp
            .forward(&self.params, features, out.len(), &mut self.ws);
        out.copy_from_slice(y);
        Ok(())
    }

    /// Mean squared error of the predictions against `targets`.
    ///
    /// Errors: as [`ValueFunction::predict`].
    pub fn mse(&mut self, features: &[f32], targets: &[f32]) -> Result<f64, NnError> {
        let mut pred = vec![0.0; targets.len()];
        self.predict(features, &mut pred)?;
        Ok(pred
            .iter()
            .zip(targets)
            .map(|(p, t)| ((p - t) as f64).powi(2))
            .sum::<f64>()
            / targets.len().max(1) as f64)
    }

    /// `epochs` passes of minibatch Adam on the MSE against `targets`. Returns the MSE after
    /// fitting.
    ///
    /// Errors: [`NnError::Dimension`]; [`NnError::NotFinite`] for non-finite targets or
    /// gradients; [`NnError::Setting`] for a zero batch size.
    pub fn fit(
        &mut self,
        features: &[f32],
        targets: &[f32],
        epochs: usize,
        batch_size: usize,
        rng: &mut impl Rng,
    ) -> Result<f64, NnError> {
        self.fit_inner(features, targets, None, epochs, batch_size, rng)
    }

    /// [`ValueFunction::fit`] with PPO's value clipping: the loss of a row is
    /// `max((V − R)², (V_old + clip(V − V_old, ±clip) − R)²)`, `old` the predictions before
    /// the fit (rows), so a prediction moved more than `clip` from `V_old` gets no gradient
    /// from the clipped branch.
    ///
    /// Errors: as [`ValueFunction::fit`]; [`NnError::Dimension`] if `old` has another length
    /// than `targets`.
    #[allow(clippy::too_many_arguments)]
    pub fn fit_clipped(
        &mut self,
        features: &[f32],
        targets: &[f32],
        old: &[f32],
        clip: f32,
        epochs: usize,
        batch_size: usize,
        rng: &mut impl Rng,
    ) -> Result<f64, NnError> {
        if old.len() != targets.len() {
            return Err(NnError::Dimension(format!(
                "{} old predictions for {} targets",
                old.len(),
                targets.len()
            )));
        }
        self.fit_inner(
            features,
            targets,
            Some((old, clip)),
            epochs,
            batch_size,
            rng,
        )
    }

    /// The optimizer (its moments and step count are part of a resumable run's state).
    pub fn adam(&self) -> &Adam<f32> {
        &self.adam
    }

    /// The optimizer, mutable (to restore a saved state).
    pub fn adam_mut(&mut self) -> &mut Adam<f32> {
        &mut self.adam
    }

    fn fit_inner(
        &mut self,
        features: &[f32],
        targets: &[f32],
        clipping: Option<(&[f32], f32)>,
        epochs: usize,
        batch_size: usize,
        rng: &mut impl Rng,
    ) -> Result<f64, NnError> {
        let d = self.mlp.input_dim();
        let rows = targets.len();
        if features.len() != rows * d || rows == 0 {
            return Err(NnError::Dimension(format!(
                "{} feature values for {rows} targets of dimension {d}",
                features.len()
            )));
        }
        if batch_size == 0 {
            return Err(NnError::Setting {
                name: "batch_size",
                message: "must be positive".into(),
            });
        }
        if targets.iter().chain(features).any(|v| !v.is_finite()) {
            return Err(NnError::NotFinite("value targets or features"));
        }
        let mut order: Vec<usize> = (0..rows).collect();
        let mut bx = Vec::with_capacity(batch_size * d);
        let mut by = Vec::with_capacity(batch_size);
        let mut dy = Vec::with_capacity(batch_size);
        for _ in 0..epochs {
            order.shuffle(rng);
            for idx in order.chunks(batch_size) {
                bx.clear();
                by.clear();
                for &i in idx {
                    bx.extend_from_slice(&features[i * d..(i + 1) * d]);
                    by.push(targets[i]);
                }
                let n = idx.len();
                let pred = self.mlp.forward(&self.params, &bx, n, &mut self.ws);
                dy.clear();
                match clipping {
                    None => dy.extend(pred.iter().zip(&by).map(|(p, t)| 2.0 * (p - t) / n as f32)),
                    Some((old, clip)) => {
                        dy.extend(pred.iter().zip(&by).zip(idx).map(|((p, t), &i)| {
                            let v_old = old[i];
                            let clipped = v_old + (p - v_old).clamp(-clip, clip);
                            let (e, ec) = (p - t, clipped - t);
                            // The larger loss is the one differentiated; the clipped branch
                            // is constant in V once |V − V_old| > clip.
                            if e * e >= ec * ec || (p - v_old).abs() <= clip {
                                2.0 * e / n as f32
                            } else {
                                0.0
                            }
                        }))
                    }
                }
                self.grad.fill(0.0);
                self.mlp
                    .backward(&self.params, &bx, &mut self.ws, &dy, &mut self.grad, None);
                self.adam.step(&mut self.params, &mut self.grad)?;
            }
        }
        self.mse(features, targets)
    }
}

//! Adam (Kingma & Ba 2015) over a flat parameter buffer, with PyTorch's coupled weight decay
//! (`g ← g + λθ`, as `torch.optim.Adam(weight_decay=λ)`) and optional clipping of the
//! gradient's global norm.

use super::error::NnError;
use super::scalar::Real;

/// Settings of [`Adam`]. In a config file, missing fields take their defaults.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdamSettings {
    /// Step size. Default 1e-3.
    pub learning_rate: f64,
    /// First-moment decay. Default 0.9.
    pub beta1: f64,
    /// Second-moment decay. Default 0.999.
    pub beta2: f64,
    /// Added to √v̂. Default 1e-8.
    pub epsilon: f64,
    /// Coupled L2 weight decay λ. Default 0.
    pub weight_decay: f64,
    /// If set, gradients whose global L2 norm exceeds it are scaled down to it. Default none.
    pub max_grad_norm: Option<f64>,
}

impl Default for AdamSettings {
    fn default() -> Self {
        AdamSettings {
            learning_rate: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
            weight_decay: 0.0,
            max_grad_norm: None,
        }
    }
}

impl AdamSettings {
    /// Errors: [`NnError::Setting`] for a non-positive or non-finite learning rate, betas
    /// outside [0, 1), a negative epsilon or weight decay, a non-positive clipping norm.
    pub fn validate(&self) -> Result<(), NnError> {
        let bad = |name, message: &str| {
            Err(NnError::Setting {
                name,
                message: message.to_string(),
            })
        };
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return bad("learning_rate", "must be positive and finite");
        }
        if !(0.0..1.0).contains(&self.beta1) || !(0.0..1.0).contains(&self.beta2) {
            return bad("beta1/beta2", "must lie in [0, 1)");
        }
        if self.epsilon.is_nan()
            || self.epsilon < 0.0
            || self.weight_decay.is_nan()
            || self.weight_decay < 0.0
        {
            return bad("epsilon/weight_decay", "must be non-negative");
        }
        if let Some(n) = self.max_grad_norm {
            if n.is_nan() || n <= 0.0 {
                return bad("max_grad_norm", "must be positive");
            }
        }
        Ok(())
    }
}

/// Adam's state: the moment estimates and the step count.
#[derive(Debug, Clone)]
pub struct Adam<T> {
    /// The settings (may be changed between steps, e.g. for a learning-rate schedule).
    pub settings: AdamSettings,
    m: Vec<T>,
    v: Vec<T>,
    steps: u64,
}

impl<T: Real> Adam<T> {
    /// Adam for `params` parameters.
    ///
    /// Errors: [`NnError::Setting`] from [`AdamSettings::validate`].
    pub fn new(params: usize, settings: AdamSettings) -> Result<Adam<T>, NnError> {
        settings.validate()?;
        Ok(Adam {
            settings,
            m: vec![T::zero(); params],
            v: vec![T::zero(); params],
            steps: 0,
        })
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The first and second moment estimates (for saving a run).
    pub fn moments(&self) -> (&[T], &[T]) {
        (&self.m, &self.v)
    }

    /// Restores saved moments and the step count.
    ///
    /// Errors: [`NnError::Dimension`] if the moments do not have this optimizer's length;
    /// [`NnError::NotFinite`] for non-finite or negative second moments.
    pub fn restore(&mut self, m: Vec<T>, v: Vec<T>, steps: u64) -> Result<(), NnError> {
        if m.len() != self.m.len() || v.len() != self.v.len() {
            return Err(NnError::Dimension(format!(
                "Adam state of {} / {} values for {} parameters",
                m.len(),
                v.len(),
                self.m.len()
            )));
        }
        if m.iter().chain(&v).any(|x| !x.is_finite()) || v.iter().any(|x| *x < T::zero()) {
            return Err(NnError::NotFinite("Adam state"));
        }
        self.m = m;
        self.v = v;
        self.steps = steps;
        Ok(())
    }

    /// One update of `params` with `grad` (which is modified: decay added, clipped). Returns
    /// the gradient's global norm before clipping.
    ///
    /// Errors: [`NnError::Dimension`] for buffers of the wrong length; [`NnError::NotFinite`]
    /// for a NaN or infinite gradient (the parameters are then left unchanged).
    pub fn step(&mut self, params: &mut [T], grad: &mut [T]) -> Result<f64, NnError> {
        if params.len() != self.m.len() || grad.len() != self.m.len() {
            return Err(NnError::Dimension(format!(
                "Adam over {} parameters got {} parameters and {} gradients",
                self.m.len(),
                params.len(),
                grad.len()
            )));
        }
        let s = self.settings;
        if s.weight_decay > 0.0 {
            let wd = T::lit(s.weight_decay);
            for (g, p) in grad.iter_mut().zip(params.iter()) {
                *g += wd * *p;
            }
        }
        let norm = global_norm(grad);
        if !norm.is_finite() {
            return Err(NnError::NotFinite("gradient"));
        }
        if let Some(max) = s.max_grad_norm {
            if norm > max {
                let scale = T::lit(max / norm);
                for g in grad.iter_mut() {
                    *g *= scale;
                }
            }
        }
        self.steps += 1;
        let t = self.steps as f64;
        let (b1, b2) = (T::lit(s.beta1), T::lit(s.beta2));
        let (one_b1, one_b2) = (T::one() - b1, T::one() - b2);
        // Bias corrections folded into the step size and epsilon (as PyTorch does).
        let bc1 = 1.0 - s.beta1.powf(t);
        let bc2 = 1.0 - s.beta2.powf(t);
        let step = T::lit(s.learning_rate / bc1);
        let inv_sqrt_bc2 = T::lit(1.0 / bc2.sqrt());
        let eps = T::lit(s.epsilon);
        for i in 0..params.len() {
            let g = grad[i];
            let m = b1 * self.m[i] + one_b1 * g;
            let v = b2 * self.v[i] + one_b2 * g * g;
            self.m[i] = m;
            self.v[i] = v;
            params[i] -= step * m / (v.sqrt() * inv_sqrt_bc2 + eps);
        }
        Ok(norm)
    }
}

/// The L2 norm of a flat buffer, accumulated in `f64`.
pub fn global_norm<T: Real>(values: &[T]) -> f64 {
    values
        .iter()
        .map(|v| {
            let v = v.as_f64();
            v * v
        })
        .sum::<f64>()
        .sqrt()
}

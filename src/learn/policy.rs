//! The learners' actor as a [`Policy`]: the neural Gaussian policy (the experts are in
//! [`super::experts`]).

use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};

use crate::env::{Policy, PolicyError, PolicyInput};
use crate::nn::{GaussianPolicy, PolicyWorkspace};

/// A neural Gaussian policy as a [`Policy`] (acts on the observation; samples add
/// `σ ⊙ ε` with its learned log σ).
#[derive(Debug, Clone)]
pub struct NeuralPolicy {
    /// The network.
    pub policy: GaussianPolicy<f32>,
    ws: PolicyWorkspace<f32>,
}

impl NeuralPolicy {
    /// Wraps `policy`.
    pub fn new(policy: GaussianPolicy<f32>) -> Self {
        NeuralPolicy {
            policy,
            ws: PolicyWorkspace::default(),
        }
    }
}

impl Policy for NeuralPolicy {
    fn name(&self) -> String {
        let m = self.policy.mlp();
        let hidden: Vec<String> = m.hidden().iter().map(|h| h.to_string()).collect();
        format!("mlp {} {}", hidden.join("-"), m.activation().name())
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        Ok(self.policy.act(input.obs, action, &mut self.ws)?)
    }
    fn sample(
        &mut self,
        input: &PolicyInput<'_>,
        rng: &mut dyn RngCore,
        action: &mut [f64],
    ) -> Result<(), PolicyError> {
        self.policy.act(input.obs, action, &mut self.ws)?;
        for (a, l) in action.iter_mut().zip(self.policy.log_std()) {
            let eps: f64 = StandardNormal.sample(rng);
            *a += (*l as f64).exp() * eps;
        }
        Ok(())
    }
}

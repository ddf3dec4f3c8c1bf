//! Demonstrations with injected noise (DART: Laskey et al., "DART: Noise Injection for Robust
//! Imitation Learning", CoRL 2017): the expert's action is executed with added noise, and the
//! expert's own, noise-free action is recorded as the label. The demonstrations then visit
//! states off the expert's path — the ones a cloned policy drifts into — with the expert's
//! correction there as the label, which is what behaviour cloning on clean demonstrations
//! lacks (covariate shift).
//!
//! The noise is Gaussian and may be correlated in time (a first-order autoregressive process,
//! so that it pushes the state as a slowly drifting learner would):
//!
//! ```text
//! e_0 = σ ξ_0,   e_t = ρ e_{t−1} + sqrt(1 − ρ²) σ ξ_t,   ξ_t ~ N(0, I)
//! executed a_t = expert(s_t) + e_t,   label = expert(s_t)
//! ```
//!
//! so every e_t has standard deviation σ (in the task's action units: normalized [−1, 1] on
//! ADROIT, where the environment clips the executed action) and correlation ρ^k at lag k.
//! The noise is drawn from the episode runner's exploration generator, so it is the same on any
//! thread count; it acts only when the runner samples ([`crate::env::EpisodeOptions::sampled`]):
//! [`Policy::act`] stays the expert's.

use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::env::{EpisodeStart, Policy, PolicyError, PolicyInput};
use crate::settings::{SettingError, Validate};

/// The noise injected into demonstrations (`[learn.demo_noise]` in every task's config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DemoNoise {
    /// Standard deviation σ of the noise on every action component (action units). Default 0
    /// (clean demonstrations); must be finite and ≥ 0.
    pub std: f64,
    /// Correlation ρ of consecutive noise values, in [0, 1) (0: white noise). Default 0.
    pub correlation: f64,
}

impl Default for DemoNoise {
    fn default() -> Self {
        DemoNoise {
            std: 0.0,
            correlation: 0.0,
        }
    }
}

impl DemoNoise {
    /// Whether any noise is injected.
    pub fn is_active(&self) -> bool {
        self.std > 0.0
    }
}

impl Validate for DemoNoise {
    fn validate(&self) -> Result<(), SettingError> {
        crate::settings::non_negative("std", self.std)?;
        crate::settings::within("correlation", self.correlation, 0.0, 1.0)?;
        if self.correlation == 1.0 {
            return Err(SettingError::new(
                "correlation",
                self.correlation,
                "must lie in [0, 1) (at 1 the noise never changes)",
            ));
        }
        Ok(())
    }
}

/// An expert whose sampled actions carry [`DemoNoise`] and whose label is its clean action.
pub struct NoisyExpert<P> {
    inner: P,
    noise: DemoNoise,
    /// The current noise e_t.
    state: Vec<f64>,
    /// The clean action of the last step.
    clean: Vec<f64>,
}

impl<P: Policy> NoisyExpert<P> {
    /// Wraps `inner` with `noise` (validated).
    ///
    /// Errors: [`SettingError`] for a negative or non-finite σ or a ρ outside [0, 1).
    pub fn new(inner: P, noise: DemoNoise) -> Result<NoisyExpert<P>, SettingError> {
        noise.validate()?;
        Ok(NoisyExpert {
            inner,
            noise,
            state: Vec::new(),
            clean: Vec::new(),
        })
    }
}

impl<P: Policy> Policy for NoisyExpert<P> {
    fn name(&self) -> String {
        format!(
            "{} + noise σ {} ρ {}",
            self.inner.name(),
            self.noise.std,
            self.noise.correlation
        )
    }
    fn begin(&mut self, start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
        self.state.clear();
        self.inner.begin(start)
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        self.inner.act(input, action)?;
        self.clean.clear();
        self.clean
            .extend_from_slice(self.inner.label().unwrap_or(&*action));
        Ok(())
    }
    fn sample(
        &mut self,
        input: &PolicyInput<'_>,
        rng: &mut dyn RngCore,
        action: &mut [f64],
    ) -> Result<(), PolicyError> {
        self.act(input, action)?;
        let (sigma, rho) = (self.noise.std, self.noise.correlation);
        // The first step of an episode draws e_0 = σ ξ_0; later steps continue the AR(1).
        let (keep, scale) = if self.state.len() == action.len() {
            (rho, (1.0 - rho * rho).sqrt() * sigma)
        } else {
            self.state.clear();
            self.state.resize(action.len(), 0.0);
            (0.0, sigma)
        };
        for (e, a) in self.state.iter_mut().zip(action.iter_mut()) {
            let xi: f64 = StandardNormal.sample(rng);
            *e = keep * *e + scale * xi;
            *a += *e;
        }
        Ok(())
    }
    fn label(&self) -> Option<&[f64]> {
        Some(&self.clean)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::FnPolicy;
    use crate::sim::State;
    use rand::SeedableRng;

    fn input<'a>(obs: &'a [f64], state: &'a State) -> PolicyInput<'a> {
        PolicyInput {
            step: 0,
            obs,
            state,
        }
    }

    #[test]
    fn the_label_is_the_clean_action_and_the_noise_has_the_asked_statistics() {
        let expert = FnPolicy::new(|_, _, obs: &[f64], a: &mut [f64]| a[0] = obs[0]);
        let noise = DemoNoise {
            std: 0.5,
            correlation: 0.8,
        };
        let mut p = NoisyExpert::new(expert, noise).unwrap();
        let state = State::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut a = [0.0];
        let n = 20_000;
        let (mut sum2, mut lag) = (0.0, 0.0);
        let mut prev = 0.0;
        for t in 0..n {
            p.sample(&input(&[1.5], &state), &mut rng, &mut a).unwrap();
            assert_eq!(p.label(), Some(&[1.5][..]));
            let e = a[0] - 1.5;
            sum2 += e * e;
            if t > 0 {
                lag += e * prev;
            }
            prev = e;
        }
        let var = sum2 / n as f64;
        let corr = lag / (n - 1) as f64 / var;
        assert!((var.sqrt() - 0.5).abs() < 0.03, "std {}", var.sqrt());
        assert!((corr - 0.8).abs() < 0.03, "lag-1 correlation {corr}");
        // The deterministic action is the expert's.
        p.act(&input(&[1.5], &state), &mut a).unwrap();
        assert_eq!(a[0], 1.5);
    }

    #[test]
    fn bad_noise_settings_are_refused_by_name() {
        for (std, correlation, name) in [
            (-0.1, 0.0, "std"),
            (f64::NAN, 0.0, "std"),
            (0.1, 1.0, "correlation"),
            (0.1, -0.5, "correlation"),
        ] {
            let expert = FnPolicy::new(|_, _, _: &[f64], _: &mut [f64]| {});
            let Err(e) = NoisyExpert::new(expert, DemoNoise { std, correlation }) else {
                panic!("σ {std} ρ {correlation} accepted");
            };
            assert!(e.to_string().contains(name), "{e}");
        }
    }
}

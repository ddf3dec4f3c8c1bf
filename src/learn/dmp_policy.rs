//! A dynamic movement primitive as a [`Policy`] on the reach arm ([`DmpArmTask`]): the DMP
//! is integrated one control period per step and the arm tracks its output — the target
//! itself for position actuators, `u = kp (y − q) + kd (ẏ − q̇)` from the observed joints for
//! [`Tracking::Pd`]. The deterministic action is the noiseless DMP; the sampled action adds
//! Gaussian noise of standard deviation `sigma` to the forcing term at every step (the
//! exploration of [`crate::dmp::episodic`]), drawn from the episode's seed.
//!
//! On its task it gives exactly the rollout of [`DmpArmTask::simulate`] (`tests/dmp.rs`
//! checks the returns agree), so DMPs learned by the episodic methods run through the episode
//! runner like any other policy.

use rand::RngCore;
use rand_distr::{Distribution, Normal};

use crate::dmp::DmpError;
use crate::dmp::discrete::{DiscreteDmp, StepInput};
use crate::env::{EpisodeStart, Policy, PolicyError, PolicyInput};
use crate::task::reach::{DmpArmTask, Tracking};

/// A DMP with fixed weights tracked on a [`DmpArmTask`].
#[derive(Debug, Clone)]
pub struct DmpPolicy {
    dmp: DiscreteDmp,
    template: DiscreteDmp,
    tracking: Tracking,
    dt: f64,
    /// Standard deviation of the forcing noise of [`Policy::sample`] (0: none).
    pub sigma: f64,
    noise: Vec<f64>,
}

impl DmpPolicy {
    /// The task's DMP with weights `theta` (dofs × kernels).
    ///
    /// Errors: [`PolicyError::Dmp`] for weights of the wrong length or non-finite ones, or a
    /// `sigma` that is negative or not finite.
    pub fn new(task: &DmpArmTask, theta: &[f64], sigma: f64) -> Result<DmpPolicy, PolicyError> {
        if !(sigma.is_finite() && sigma >= 0.0) {
            return Err(DmpError::Invalid(format!(
                "DMP exploration sigma = {sigma}: must be finite and ≥ 0"
            ))
            .into());
        }
        let mut template = task.dmp.clone();
        template.set_weights(theta)?;
        Ok(DmpPolicy {
            dmp: template.clone(),
            noise: vec![0.0; template.dofs()],
            template,
            tracking: task.tracking,
            dt: task.control_period(),
            sigma,
        })
    }

    fn advance(
        &mut self,
        input: &PolicyInput<'_>,
        noisy: bool,
        action: &mut [f64],
    ) -> Result<(), PolicyError> {
        let dofs = self.dmp.dofs();
        if action.len() != dofs || input.obs.len() < 2 * dofs {
            return Err(PolicyError::Dimension {
                what: "DMP policy action",
                expected: dofs,
                got: action.len(),
            });
        }
        self.dmp.step(
            self.dt,
            StepInput {
                noise: noisy.then_some(self.noise.as_slice()),
                ..Default::default()
            },
        )?;
        let tau = self.dmp.tau();
        let state = self.dmp.state();
        for (d, a) in action.iter_mut().enumerate() {
            *a = match self.tracking {
                Tracking::PositionActuators => state.y[d],
                Tracking::Pd { kp, kd } => {
                    let (q, qd) = (input.obs[d], input.obs[dofs + d]);
                    kp * (state.y[d] - q) + kd * (state.z[d] / tau - qd)
                }
            };
        }
        Ok(())
    }
}

impl Policy for DmpPolicy {
    fn name(&self) -> String {
        format!(
            "dmp {} dofs × {} kernels",
            self.dmp.dofs(),
            self.dmp.kernels()
        )
    }
    fn begin(&mut self, _start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
        self.dmp = self.template.clone();
        let (y0, g, tau) = (
            self.dmp.start().to_vec(),
            self.dmp.goal().to_vec(),
            self.dmp.tau(),
        );
        self.dmp.reset(&y0, &g, tau)?;
        Ok(())
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        self.advance(input, false, action)
    }
    fn sample(
        &mut self,
        input: &PolicyInput<'_>,
        rng: &mut dyn RngCore,
        action: &mut [f64],
    ) -> Result<(), PolicyError> {
        if self.sigma > 0.0 {
            let normal = Normal::new(0.0, self.sigma)
                .map_err(|e| DmpError::Invalid(format!("DMP exploration sigma: {e}")))?;
            for e in &mut self.noise {
                *e = normal.sample(rng);
            }
            self.advance(input, true, action)
        } else {
            self.advance(input, false, action)
        }
    }
}

//! A dynamic movement primitive as a [`Policy`] on the reach arm ([`DmpArmTask`]): the DMP
//! is integrated one control period per step and the arm tracks its output — the target
//! itself for position actuators, `u = kp (y − q) + kd (ẏ − q̇)` from the observed joints for
//! [`Tracking::Pd`]. The deterministic action is the noiseless DMP; the sampled action adds
//! Gaussian noise of standard deviation `sigma` to the forcing term at every step (the
//! exploration of [`crate::dmp::episodic`]), drawn from the episode's seed.
//!
//! The episodic learners' rollouts ([`rollout`], the [`EpisodicTask`] of [`DmpArmTask`]) are
//! episodes of the task on the one episode function ([`crate::env::run_episode`]) with this
//! policy, its forcing noise given in advance and its output and features traced.

use rand::RngCore;
use rand_distr::{Distribution, Normal};

use crate::dmp::DmpError;
use crate::dmp::discrete::{DiscreteDmp, StepInput};
use crate::dmp::episodic::EpisodicTask;
use crate::env::{
    EpisodeBuffers, EpisodeHook, EpisodeSpec, EpisodeStart, Policy, PolicyError, PolicyInput, Seen,
    TaskEnv, Transition, run_episode,
};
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
    /// Forcing noise given in advance (steps × dofs; empty: none), used by every action.
    given: Vec<f64>,
    /// The trace of the episode, when kept ([`DmpPolicy::traced`]).
    trace: Option<DmpTrace>,
}

/// What a traced [`DmpPolicy`] keeps of its episode.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DmpTrace {
    /// The DMP's output at the start and after every step ((steps + 1) × dofs).
    pub y: Vec<f64>,
    /// The forcing term's features before every step (steps × dofs·kernels, dof-major:
    /// [`DiscreteDmp::features`] of each dof at the phase before the step).
    pub features: Vec<f64>,
    phi: Vec<f64>,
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
            given: Vec::new(),
            trace: None,
        })
    }

    /// The same policy with its forcing noise given in advance: step `t` of every episode adds
    /// `noise[t·dofs..(t+1)·dofs]` (empty: none), whether it acts or samples.
    ///
    /// Errors: [`PolicyError::Dimension`] for a length that is not a multiple of the dofs.
    pub fn with_noise(mut self, noise: &[f64]) -> Result<DmpPolicy, PolicyError> {
        let dofs = self.dmp.dofs();
        if noise.len() % dofs != 0 {
            return Err(PolicyError::Dimension {
                what: "DMP forcing noise (a multiple of the dofs)",
                expected: dofs * (noise.len() / dofs + 1),
                got: noise.len(),
            });
        }
        self.given = noise.to_vec();
        Ok(self)
    }

    /// The same policy keeping the trace of each episode ([`DmpPolicy::trace`]).
    pub fn traced(mut self) -> DmpPolicy {
        self.trace = Some(DmpTrace::default());
        self
    }

    /// The trace of the current (or last) episode, if kept.
    pub fn trace(&self) -> Option<&DmpTrace> {
        self.trace.as_ref()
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
        if let Some(trace) = self.trace.as_mut() {
            let k = self.dmp.kernels();
            trace.phi.resize(k, 0.0);
            let x = self.dmp.state().x;
            for d in 0..dofs {
                self.dmp.features(d, x, &mut trace.phi);
                trace.features.extend_from_slice(&trace.phi);
            }
        }
        let given = self.given.get(input.step * dofs..(input.step + 1) * dofs);
        let noise = match given {
            Some(row) => Some(row),
            None => noisy.then_some(self.noise.as_slice()),
        };
        self.dmp.step(
            self.dt,
            StepInput {
                noise,
                ..Default::default()
            },
        )?;
        let tau = self.dmp.tau();
        let state = self.dmp.state();
        if let Some(trace) = self.trace.as_mut() {
            trace.y.extend_from_slice(&state.y);
        }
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
        if let Some(trace) = self.trace.as_mut() {
            trace.y.clear();
            trace.features.clear();
            trace.y.extend_from_slice(&self.dmp.state().y);
        }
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

/// What [`rollout`] records of one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmRollout {
    /// The DMP's output ((steps + 1) × dofs).
    pub dmp_y: Vec<f64>,
    /// The simulated joint positions ((steps + 1) × dofs).
    pub q: Vec<f64>,
    /// Rewards (steps).
    pub rewards: Vec<f64>,
    /// The forcing term's features before every step (steps × dofs·kernels).
    pub features: Vec<f64>,
}

/// Keeps the joint positions (the observation's first `dofs` entries) at the start and after
/// every step, and the rewards.
struct Joints {
    dofs: usize,
    q: Vec<f64>,
    rewards: Vec<f64>,
}

impl EpisodeHook for Joints {
    fn before_act(
        &mut self,
        step: usize,
        _model: &crate::sim::Model,
        _data: &crate::sim::Data,
        seen: &mut Seen<'_>,
    ) -> std::ops::ControlFlow<()> {
        if step == 0 {
            self.q.extend_from_slice(&seen.obs[..self.dofs]);
        }
        std::ops::ControlFlow::Continue(())
    }
    fn after_step(
        &mut self,
        _step: usize,
        _model: &crate::sim::Model,
        _data: &crate::sim::Data,
        t: &Transition<'_>,
    ) {
        self.q.extend_from_slice(&t.obs[..self.dofs]);
        self.rewards.push(t.reward);
    }
}

/// One rollout of the DMP with weights `theta` on `task`, its forcing noise `noise` given in
/// advance (steps × dofs; empty: none): an episode of the task's environment on the one episode
/// function, the DMP as a [`DmpPolicy`]. The episodic learners' rollout
/// ([`EpisodicTask::rollout`]).
///
/// Errors: [`DmpError::Invalid`] for weights or noise of the wrong length, a simulation that
/// failed.
pub fn rollout(task: &DmpArmTask, theta: &[f64], noise: &[f64]) -> Result<ArmRollout, DmpError> {
    let invalid = |e: &dyn std::fmt::Display| DmpError::Invalid(format!("simulation: {e}"));
    let policy = |e: PolicyError| match e {
        PolicyError::Dmp(e) => e,
        other => invalid(&other),
    };
    let mut dmp = DmpPolicy::new(task, theta, 0.0)
        .and_then(|p| p.with_noise(noise))
        .map_err(policy)?
        .traced();
    let mut env = TaskEnv::new(task.clone()).map_err(|e| invalid(&e))?;
    let dofs = task.dmp.dofs();
    let mut joints = Joints {
        dofs,
        q: Vec::with_capacity((task.steps + 1) * dofs),
        rewards: Vec::with_capacity(task.steps),
    };
    let mut buffers = EpisodeBuffers::new(&env);
    run_episode(
        &mut env,
        &mut dmp,
        &EpisodeSpec::new(0, 0),
        &mut joints,
        &mut buffers,
    )
    .into_result()
    .map_err(|e| match e {
        crate::env::EpisodeError::Policy(p) => policy(p),
        other => invalid(&other),
    })?;
    let trace = dmp.trace.take().unwrap_or_default();
    Ok(ArmRollout {
        dmp_y: trace.y,
        q: joints.q,
        rewards: joints.rewards,
        features: trace.features,
    })
}

impl EpisodicTask for DmpArmTask {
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
        let r = rollout(self, theta, noise)?;
        rewards.copy_from_slice(&r.rewards);
        features.copy_from_slice(&r.features);
        Ok(())
    }
}

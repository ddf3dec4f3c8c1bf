//! One interface for everything that acts: experts (a time-varying linear-Gaussian controller
//! from offline iLQG, an MPC agent) and learners (a neural Gaussian policy).

use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};

use super::LearnError;
use crate::control::cost::Residual;
use crate::control::mpc::Mpc;
use crate::control::tvlg::LinearGaussianController;
use crate::nn::{GaussianPolicy, PolicyWorkspace};
use crate::sim::{Model, State};

/// What a policy sees at a control step: the step index within the episode, the learner's
/// observation vector and the full simulator state (experts plan from it).
#[derive(Debug, Clone, Copy)]
pub struct PolicyInput<'a> {
    /// Control step within the episode (0 at the start).
    pub step: usize,
    /// The observation (the task's obs_dim).
    pub obs: &'a [f64],
    /// The full simulator state.
    pub state: &'a State,
}

/// Something that maps what it sees to controls.
pub trait Policy {
    /// A short description (`tvlg`, `mpc`, `mlp 64-64 tanh` …).
    fn name(&self) -> String;
    /// The deterministic action (the mean), written to `action` (nu).
    ///
    /// Errors: [`LearnError`] for wrong dimensions or a failed simulation/plan.
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), LearnError>;
    /// A sampled action. Default: the deterministic one.
    ///
    /// Errors: as [`Policy::act`].
    fn sample(
        &mut self,
        input: &PolicyInput<'_>,
        _rng: &mut dyn RngCore,
        action: &mut [f64],
    ) -> Result<(), LearnError> {
        self.act(input, action)
    }
}

/// A neural Gaussian policy as a [`Policy`] (acts on the observation).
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
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), LearnError> {
        Ok(self.policy.act(input.obs, action, &mut self.ws)?)
    }
    fn sample(
        &mut self,
        input: &PolicyInput<'_>,
        rng: &mut dyn RngCore,
        action: &mut [f64],
    ) -> Result<(), LearnError> {
        self.policy.act(input.obs, action, &mut self.ws)?;
        for (a, l) in action.iter_mut().zip(self.policy.log_std()) {
            let eps: f64 = StandardNormal.sample(rng);
            *a += (*l as f64).exp() * eps;
        }
        Ok(())
    }
}

/// The offline iLQG expert: a linear-Gaussian controller indexed by the step, acting on the
/// state (`ū_t + K_t (x ⊖ x̄_t)`, clamped).
#[derive(Debug, Clone)]
pub struct TvlgExpert {
    /// The controller.
    pub controller: LinearGaussianController,
    model: Model,
}

impl TvlgExpert {
    /// The expert for `controller` on `model`.
    ///
    /// Errors: [`LearnError::Controller`] if the controller does not fit the model.
    pub fn new(controller: LinearGaussianController, model: &Model) -> Result<Self, LearnError> {
        controller.check_model(model)?;
        Ok(TvlgExpert {
            controller,
            model: model.clone(),
        })
    }
}

impl Policy for TvlgExpert {
    fn name(&self) -> String {
        "tvlg (offline iLQG)".into()
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), LearnError> {
        let s = input.state;
        Ok(self
            .controller
            .act(&self.model, input.step, &s.qpos, &s.qvel, &s.act, action)?)
    }
    fn sample(
        &mut self,
        input: &PolicyInput<'_>,
        rng: &mut dyn RngCore,
        action: &mut [f64],
    ) -> Result<(), LearnError> {
        let noise: Vec<f64> = (0..self.controller.nu)
            .map(|_| StandardNormal.sample(rng))
            .collect();
        let s = input.state;
        Ok(self.controller.sample(
            &self.model,
            input.step,
            &s.qpos,
            &s.qvel,
            &s.act,
            &noise,
            action,
        )?)
    }
}

/// The MPC expert: at step 0 it restarts from the given state with its initial controls and
/// warm-up iterations; at later steps it shifts, re-rolls and iterates from the state it is
/// shown (so it must see the states of one episode in order). Sampling is deterministic.
pub struct MpcExpert<'p, 'm, R: Residual, RT: Residual> {
    mpc: Mpc<'p, 'm, R, RT>,
    initial_ctrls: Vec<f64>,
}

impl<'p, 'm, R: Residual, RT: Residual> MpcExpert<'p, 'm, R, RT> {
    /// Wraps an MPC agent; `initial_ctrls` (T × nu) restart its plan at every episode start.
    pub fn new(mpc: Mpc<'p, 'm, R, RT>, initial_ctrls: Vec<f64>) -> Self {
        MpcExpert { mpc, initial_ctrls }
    }
}

impl<R: Residual, RT: Residual> Policy for MpcExpert<'_, '_, R, RT> {
    fn name(&self) -> String {
        "mpc (receding-horizon iLQG)".into()
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), LearnError> {
        if input.step == 0 {
            self.mpc.restart(input.state, &self.initial_ctrls)?;
        } else {
            self.mpc.plan(input.state)?;
        }
        let a = self.mpc.action();
        if a.len() != action.len() {
            return Err(LearnError::Invalid(format!(
                "MPC action has {} values, {} expected",
                a.len(),
                action.len()
            )));
        }
        action.copy_from_slice(a);
        Ok(())
    }
}

//! The ADROIT expert: receding-horizon predictive sampling ([`PredictiveSampler`]) on the
//! task's planning cost ([`crate::task::adroit::cost`]), replanning at every control step from
//! the environment's true state. It plans on its own copy of the task model (the episode's
//! reset parameters copied in at the start of every episode), optionally coarser in time than
//! the true simulation (default: two 5 ms steps per control step instead of five 2 ms steps,
//! 2.5× cheaper; the true simulation still decides what happens). [`ExpertSettings::for_task`]
//! holds each task's tuned noise and cost weights.

use serde::{Deserialize, Serialize};

use crate::control::cost::Terms;
use crate::control::sampling::{
    ControlSpace, PredictiveSampler, SamplingError, SamplingProblem, SamplingSettings,
};
use crate::env::{EpisodeStart, Policy, PolicyError, PolicyInput};
use crate::sim::hash_noise;
use crate::task::Task;
use crate::task::adroit::cost::{AdroitResidual, CostWeights};
use crate::task::adroit::{ActionMap, Adroit, AdroitKind, FRAME_SKIP, synergy};

/// Settings of [`SamplingExpert`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExpertSettings {
    /// The planner (candidates, horizon in planning steps, knots, noise).
    pub sampling: SamplingSettings,
    /// The planning cost's weights.
    pub weights: CostWeights,
    /// Timestep (s) of the planning model. Default 0.005 (the true model's is 0.002).
    pub plan_timestep: f64,
    /// Planning-model steps per control step. Default 2 (with `plan_timestep` 0.005 they span
    /// one 10 ms control step).
    pub plan_substeps: usize,
    /// Search the hand-synergy space ([`crate::task::adroit::synergy`]) instead of every
    /// actuator. Default `true`.
    pub synergies: bool,
}

impl Default for ExpertSettings {
    /// 16 candidates over 25 control steps (0.25 s) with 4 knots and noise 0.15, planned on
    /// the model at a 5 ms timestep (2 steps per control step: 2.5× cheaper than the true 2 ms
    /// model; at 10 ms the planner mispredicts grasps), over hand synergies, with the default
    /// cost weights.
    fn default() -> Self {
        ExpertSettings {
            sampling: SamplingSettings {
                samples: 16,
                horizon: 25,
                knots: 4,
                noise: 0.15,
            },
            weights: CostWeights::default(),
            plan_timestep: 0.005,
            plan_substeps: 2,
            synergies: true,
        }
    }
}

impl ExpertSettings {
    /// The defaults with the cost weights tuned for `kind` ([`CostWeights::for_task`]) and the
    /// sampling noise tuned per task (measured over 12–24 reset seeds each; the figures are in
    /// the README): door noise 0.4, hammer 0.6 (each doubled or more the successes of 0.15 on
    /// the seeds 0.15 failed), pen 32 candidates with noise 0.8 (16 at 0.15 solved 3 of 12,
    /// this 12 of 12); relocate keeps the defaults.
    pub fn for_task(kind: AdroitKind) -> ExpertSettings {
        let defaults = ExpertSettings::default();
        let sampling = match kind {
            AdroitKind::Door => SamplingSettings {
                noise: 0.4,
                ..defaults.sampling
            },
            AdroitKind::Hammer => SamplingSettings {
                noise: 0.6,
                ..defaults.sampling
            },
            AdroitKind::Pen => SamplingSettings {
                samples: 32,
                noise: 0.8,
                ..defaults.sampling
            },
            AdroitKind::Relocate => defaults.sampling,
        };
        ExpertSettings {
            sampling,
            weights: CostWeights::for_task(kind),
            ..defaults
        }
    }
}

/// The sampling-MPC expert of an ADROIT task, a [`Policy`] (one per worker).
#[derive(Debug)]
pub struct SamplingExpert {
    settings: ExpertSettings,
    plan_task: Adroit,
    residual: AdroitResidual,
    running: Terms,
    terminal: Terms,
    sampler: PredictiveSampler,
    space: ControlSpace,
    action_map: ActionMap,
    ctrl: Vec<f64>,
    seed: u64,
    /// Planning steps per control step of the true simulation.
    shift: f64,
    /// Sum of the chosen candidates' costs in the current episode (diagnostics).
    pub episode_plan_cost: f64,
}

impl SamplingExpert {
    /// The expert of `task` (its model is copied and coarsened for planning). Errors:
    /// settings out of range, a model without the cost's actuators.
    pub fn new(task: &Adroit, settings: ExpertSettings) -> Result<SamplingExpert, SamplingError> {
        if !(settings.plan_timestep.is_finite() && settings.plan_timestep > 0.0)
            || settings.plan_substeps == 0
        {
            return Err(SamplingError::Settings(format!(
                "plan_timestep {} must be > 0 and plan_substeps {} ≥ 1",
                settings.plan_timestep, settings.plan_substeps
            )));
        }
        let mut plan_task = task.clone();
        plan_task.model_mut().set_timestep(settings.plan_timestep)?;
        let residual = AdroitResidual::new(task, settings.weights)?;
        let terms = residual.terms();
        let dim = crate::control::cost::Residual::dim(&residual);
        let running = Terms::new(terms.clone(), dim)?;
        let terminal = Terms::new(terms, dim)?;
        let space = if settings.synergies {
            synergy::synergy_space(task)?
        } else {
            synergy::full_space(task)
        };
        let mid = task.action_map().mid.clone();
        let sampler = PredictiveSampler::new(
            plan_task.model(),
            settings.sampling,
            &space,
            &vec![0.0; space.dim],
        )?;
        let control_dt = task.model().timestep() * FRAME_SKIP as f64;
        Ok(SamplingExpert {
            shift: control_dt / (settings.plan_timestep * settings.plan_substeps as f64),
            settings,
            residual,
            running,
            terminal,
            sampler,
            space,
            ctrl: mid,
            action_map: task.action_map().clone(),
            seed: 0,
            plan_task,
            episode_plan_cost: 0.0,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &ExpertSettings {
        &self.settings
    }

    /// A one-line description of the planner, for reports.
    pub fn describe(&self) -> String {
        let s = &self.settings.sampling;
        format!(
            "predictive sampling over {} control parameters ({}): {} candidates, horizon {} × {} s, \
             {} knots, noise {}",
            self.space.dim,
            if self.settings.synergies {
                "hand synergies"
            } else {
                "every actuator"
            },
            s.samples,
            s.horizon,
            self.settings.plan_timestep,
            s.knots,
            s.noise
        )
    }
}

impl Policy for SamplingExpert {
    fn name(&self) -> String {
        format!("sampling mpc ({})", self.describe())
    }

    fn begin(&mut self, start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
        self.plan_task.set_params(start.params)?;
        // Start from the reset posture: every joint's target at zero (straight, open fingers).
        let mut rest = vec![0.0; self.space.dim];
        self.space.fit(&vec![0.0; self.ctrl.len()], &mut rest);
        self.sampler.reset(&rest);
        self.seed = start.seed;
        self.episode_plan_cost = 0.0;
        Ok(())
    }

    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        if action.len() != self.ctrl.len() {
            return Err(PolicyError::Dimension {
                what: "ADROIT action",
                expected: self.ctrl.len(),
                got: action.len(),
            });
        }
        let step = input.step;
        if step > 0 {
            self.sampler.shift(self.shift);
        }
        let problem = SamplingProblem {
            model: self.plan_task.model(),
            substeps: self.settings.plan_substeps,
            running: &self.running,
            running_residual: &self.residual,
            terminal: &self.terminal,
            terminal_residual: &self.residual,
            space: &self.space,
        };
        let seed = (hash_noise(self.seed, step as u64, 7, 11).to_bits()) ^ self.seed;
        let stats = self.sampler.replan(&problem, input.state, seed)?;
        self.episode_plan_cost += stats.best_cost;
        self.sampler.ctrl(&self.space, 0.0, &mut self.ctrl);
        self.action_map.to_action(&self.ctrl, action);
        Ok(())
    }
}

impl crate::settings::Validate for ExpertSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        self.sampling.validate().map_err(|e| e.within("sampling"))?;
        self.weights.validate().map_err(|e| e.within("weights"))?;
        crate::settings::positive("plan_timestep", self.plan_timestep)?;
        crate::settings::at_least("plan_substeps", self.plan_substeps, 1)
    }
}

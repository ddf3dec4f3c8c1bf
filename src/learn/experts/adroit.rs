//! The ADROIT expert: receding-horizon predictive sampling ([`SamplingPlanner`] under
//! [`MpcPolicy`]) on the task's planning cost ([`crate::task::adroit::cost`]), replanning at every control step from
//! the environment's true state. It plans on its own copy of the task model (the episode's
//! reset parameters copied in at the start of every episode), optionally coarser in time than
//! the true simulation (default: two 5 ms steps per control step instead of five 2 ms steps,
//! 2.5× cheaper; the true simulation still decides what happens). [`ExpertSettings::for_task`]
//! holds each task's tuned noise and cost weights.

use serde::{Deserialize, Serialize};

use crate::control::cost::Terms;
use crate::control::planner::Budget;
use crate::control::sampling::{SamplingError, SamplingPlanner, SamplingSettings};
use crate::env::{EpisodeStart, Policy, PolicyError, PolicyInput};
use crate::learn::mpc::MpcPolicy;
use crate::task::Task;
use crate::task::adroit::cost::{AdroitResidual, CostWeights};
use crate::task::adroit::{Adroit, AdroitKind, FRAME_SKIP, synergy};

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
    /// Low-pass filter on the executed action, in [0, 0.99]: each control step the expert
    /// executes (and a demonstration records) `ρ · previous + (1 − ρ) · planned` in the
    /// actuators' control space, the first step of an episode the plan's own action. 0 (the
    /// default) executes the plan's action. Larger ρ gives smoother labels that the hand's
    /// joint positions (what a policy sees) nearly determine, at some cost in the expert's
    /// own success.
    pub action_smoothing: f64,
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
            action_smoothing: 0.0,
        }
    }
}

impl ExpertSettings {
    /// The defaults with the task's own expert settings: the `[expert]` table of its settings
    /// file (`configs/<task>.toml`, [`crate::task::registry`]; door's and hammer's candidate
    /// noise, pen's 32 candidates, each task's cost weights in `[expert.weights]`, with the
    /// figures that chose them).
    pub fn for_task(kind: AdroitKind) -> ExpertSettings {
        crate::task::registry::table_or_default(kind.name(), "expert")
    }
}

/// The sampling-MPC expert of an ADROIT task, a [`Policy`] (one per worker): MPC
/// ([`MpcPolicy`]) over a [`SamplingPlanner`] on a coarser copy of the task model, one replan
/// per control step, the plan's controls mapped back to normalized actions.
#[derive(Debug)]
pub struct SamplingExpert {
    settings: ExpertSettings,
    task: Adroit,
    mpc: MpcPolicy<SamplingPlanner<AdroitResidual, AdroitResidual>>,
    dim: usize,
    ctrl: Vec<f64>,
    /// The control executed at the previous step (for `action_smoothing`), valid once
    /// `smoothing_started` (false at the start of an episode).
    previous: Vec<f64>,
    smoothing_started: bool,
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
        let mut plan_model = task.model().clone();
        plan_model.set_timestep(settings.plan_timestep)?;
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
        let control_dt = task.model().timestep() * FRAME_SKIP as f64;
        let steps_per_action =
            control_dt / (settings.plan_timestep * settings.plan_substeps as f64);
        let nu = task.model().nu();
        // The nominal of every episode: every joint's target at zero (straight, open fingers).
        let planner = SamplingPlanner::new(
            &plan_model,
            settings.plan_substeps,
            running,
            residual.clone(),
            terminal,
            residual,
            space,
            settings.sampling,
            steps_per_action,
            &vec![0.0; nu],
        )?;
        let one = Budget::iterations(1);
        Ok(SamplingExpert {
            dim: planner.space().dim,
            settings,
            task: task.clone(),
            mpc: MpcPolicy::new(planner, None, one, one),
            ctrl: vec![0.0; nu],
            previous: vec![0.0; nu],
            smoothing_started: false,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &ExpertSettings {
        &self.settings
    }

    /// The planner (its model, timings).
    pub fn planner(&self) -> &SamplingPlanner<AdroitResidual, AdroitResidual> {
        self.mpc.planner()
    }

    /// A one-line description of the planner, for reports.
    pub fn describe(&self) -> String {
        let s = &self.settings.sampling;
        format!(
            "predictive sampling over {} control parameters ({}): {} candidates, horizon {} × {} s, \
             {} knots, noise {}",
            self.dim,
            if self.settings.synergies {
                "hand synergies"
            } else {
                "every actuator"
            },
            s.samples,
            s.horizon,
            self.settings.plan_timestep * self.settings.plan_substeps as f64,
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
        let model = self.mpc.planner_mut().model_mut();
        self.task.write_params_into(model, start.params)?;
        self.smoothing_started = false;
        self.mpc.begin(start)
    }

    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        if action.len() != self.ctrl.len() {
            return Err(PolicyError::Dimension {
                what: "ADROIT action",
                expected: self.ctrl.len(),
                got: action.len(),
            });
        }
        self.mpc.act(input, &mut self.ctrl)?;
        let rho = self.settings.action_smoothing;
        if rho > 0.0 {
            for (c, p) in self.ctrl.iter_mut().zip(&mut self.previous) {
                if self.smoothing_started {
                    *c = rho * *p + (1.0 - rho) * *c;
                }
                *p = *c;
            }
            self.smoothing_started = true;
        }
        self.task.action_map().to_action(&self.ctrl, action);
        Ok(())
    }
}

impl crate::settings::Validate for ExpertSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        self.sampling.validate().map_err(|e| e.within("sampling"))?;
        self.weights.validate().map_err(|e| e.within("weights"))?;
        crate::settings::positive("plan_timestep", self.plan_timestep)?;
        crate::settings::at_least("plan_substeps", self.plan_substeps, 1)?;
        crate::settings::within("action_smoothing", self.action_smoothing, 0.0, 0.99)
    }
}

//! [`SamplingPlanner`]: predictive sampling behind the one [`Planner`] interface.

use super::{
    ControlSpace, PredictiveSampler, ReplanTimings, SamplingError, SamplingProblem,
    SamplingSettings,
};
use crate::control::cost::{Residual, Terms};
use crate::control::planner::Planner;
use crate::control::problem;
use crate::sim::{Data, Model, SimError, State};

/// Predictive sampling as a [`Planner`]: it owns its planning model (a copy the caller may
/// edit through [`SamplingPlanner::model_mut`], e.g. an episode's reset parameters, or a
/// coarser timestep), its costs and its control space. Replan `k` of an episode seeded `s`
/// draws its candidates from [`crate::seeds::derive`]`(s, Planner, k)`.
#[derive(Debug)]
pub struct SamplingPlanner<R: Residual, TR: Residual> {
    model: Model,
    substeps: usize,
    running: Terms,
    running_residual: R,
    terminal: Terms,
    terminal_residual: TR,
    space: ControlSpace,
    sampler: PredictiveSampler,
    state: State,
    seed: u64,
    replans: u64,
    steps_per_action: f64,
    rest: Vec<f64>,
    scratch_z: Vec<f64>,
    cost: f64,
}

impl<R: Residual, TR: Residual> SamplingPlanner<R, TR> {
    /// A planner on `model` (copied) with `substeps` physics steps per planning step, the
    /// costs, the searched `space`, and `steps_per_action` planning steps per control step of
    /// the system it acts on (1 when they are the same; 2.5 for a 5 ms plan of a 2 ms × 5
    /// control step). The default nominal is constant at the parameters whose controls come
    /// closest to `rest_ctrl` (nu).
    ///
    /// Errors: as [`PredictiveSampler::new`]; [`SamplingError::Settings`] for a non-positive
    /// `steps_per_action` or `substeps` 0.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        model: &Model,
        substeps: usize,
        running: Terms,
        running_residual: R,
        terminal: Terms,
        terminal_residual: TR,
        space: ControlSpace,
        settings: SamplingSettings,
        steps_per_action: f64,
        rest_ctrl: &[f64],
    ) -> Result<Self, SamplingError> {
        if substeps == 0 || !(steps_per_action.is_finite() && steps_per_action > 0.0) {
            return Err(SamplingError::Settings(format!(
                "substeps {substeps} must be ≥ 1 and steps_per_action {steps_per_action} > 0"
            )));
        }
        space
            .validate()
            .map_err(|e| SamplingError::Settings(e.to_string()))?;
        if rest_ctrl.len() != space.nu() {
            return Err(SimError::Dimension {
                what: "rest controls",
                expected: space.nu(),
                got: rest_ctrl.len(),
            }
            .into());
        }
        let mut rest = vec![0.0; space.dim];
        space.fit(rest_ctrl, &mut rest);
        let sampler = PredictiveSampler::new(model, settings, &space, &rest)?;
        Ok(SamplingPlanner {
            model: model.clone(),
            substeps,
            running,
            running_residual,
            terminal,
            terminal_residual,
            scratch_z: vec![0.0; space.dim],
            space,
            sampler,
            state: Data::new(model)?.state(),
            seed: 0,
            replans: 0,
            steps_per_action,
            rest,
            cost: f64::INFINITY,
        })
    }

    /// The planner of an iLQG problem's costs over every actuator (the identity space over
    /// the control ranges; the rest controls at the middle of each range), one planning step
    /// per control step.
    ///
    /// Errors: [`SamplingError::Settings`] for an actuator without a control range, else as
    /// [`SamplingPlanner::new`].
    pub fn for_problem(
        problem: problem::Problem<'_, R, TR>,
        settings: SamplingSettings,
    ) -> Result<Self, SamplingError> {
        let (lo, hi) = problem::ctrl_bounds(problem.model);
        if let Some(j) = lo
            .iter()
            .zip(&hi)
            .position(|(l, h)| !(l.is_finite() && h.is_finite()))
        {
            return Err(SamplingError::Settings(format!(
                "actuator {j} has no control range: sampling needs bounded controls"
            )));
        }
        let mid: Vec<f64> = lo.iter().zip(&hi).map(|(l, h)| 0.5 * (l + h)).collect();
        let space = ControlSpace::identity(&lo, &hi);
        SamplingPlanner::new(
            problem.model,
            problem.substeps,
            problem.running,
            problem.running_residual,
            problem.terminal,
            problem.terminal_residual,
            space,
            settings,
            1.0,
            &mid,
        )
    }

    /// The planning model, to edit between episodes (same sizes: the workers' Data were made
    /// for them).
    pub fn model_mut(&mut self) -> &mut Model {
        &mut self.model
    }

    /// The searched control space.
    pub fn space(&self) -> &ControlSpace {
        &self.space
    }

    /// The sampler's settings.
    pub fn settings(&self) -> &SamplingSettings {
        self.sampler.settings()
    }

    /// Where the time of the replans so far went.
    pub fn timings(&self) -> ReplanTimings {
        self.sampler.timings()
    }

    /// The controls of every candidate of the last replan (samples × horizon × nu planning
    /// steps), as its rollouts applied them.
    pub fn candidate_ctrls(&self, out: &mut Vec<f64>) {
        self.sampler.candidate_ctrls(&self.space, out);
    }

    /// The planning model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Physics steps per planning step.
    pub fn substeps(&self) -> usize {
        self.substeps
    }
}

impl<R: Residual + Send + Sync, TR: Residual + Send + Sync> Planner for SamplingPlanner<R, TR> {
    fn name(&self) -> String {
        let s = self.sampler.settings();
        format!(
            "predictive sampling over {} control parameters: {} candidates, horizon {} × {} s, \
             {} knots, noise {}",
            self.space.dim,
            s.samples,
            s.horizon,
            self.model.timestep() * self.substeps as f64,
            s.knots,
            s.noise
        )
    }

    fn nu(&self) -> usize {
        self.space.nu()
    }

    fn horizon(&self) -> usize {
        (self.sampler.settings().horizon as f64 / self.steps_per_action).ceil() as usize
    }

    fn reset(
        &mut self,
        state: &State,
        ctrls: Option<&[f64]>,
        seed: u64,
    ) -> Result<(), crate::control::planner::PlannerError> {
        state.check_sizes(&self.model.sizes())?;
        state.check_finite()?;
        self.state.copy_from(state);
        self.seed = seed;
        self.replans = 0;
        self.cost = f64::INFINITY;
        match ctrls {
            None => self.sampler.reset(&self.rest),
            Some(ctrls) => {
                let nu = self.space.nu();
                if ctrls.is_empty() || ctrls.len() % nu != 0 {
                    return Err(crate::control::planner::PlannerError::Dimension {
                        what: "sampling nominal controls (steps × nu)",
                        expected: nu,
                        got: ctrls.len(),
                    });
                }
                // Each knot takes the parameters of the control at its time.
                let steps = ctrls.len() / nu;
                let s = *self.sampler.settings();
                let mut knots = vec![0.0; s.knots * self.space.dim];
                for (k, knot) in knots.chunks_mut(self.space.dim).enumerate() {
                    let t = if s.knots == 1 {
                        0.0
                    } else {
                        k as f64 * (s.horizon - 1) as f64 / (s.knots - 1) as f64
                    };
                    let step = ((t / self.steps_per_action).round() as usize).min(steps - 1);
                    self.space.fit(&ctrls[step * nu..(step + 1) * nu], knot);
                }
                self.sampler.set_nominal(&knots);
            }
        }
        Ok(())
    }

    fn shift(&mut self, steps: usize) {
        self.sampler.shift(steps as f64 * self.steps_per_action);
    }

    fn set_state(&mut self, state: &State) -> Result<(), crate::control::planner::PlannerError> {
        state.check_sizes(&self.model.sizes())?;
        state.check_finite()?;
        self.state.copy_from(state);
        Ok(())
    }

    fn improve(
        &mut self,
        budget: crate::control::planner::Budget,
    ) -> Result<crate::control::planner::Improvement, crate::control::planner::PlannerError> {
        let start = std::time::Instant::now();
        let mut iterations = 0;
        while iterations < budget.iterations {
            if budget
                .seconds
                .is_some_and(|s| start.elapsed().as_secs_f64() >= s)
            {
                break;
            }
            let problem = SamplingProblem {
                model: &self.model,
                substeps: self.substeps,
                running: &self.running,
                running_residual: &self.running_residual,
                terminal: &self.terminal,
                terminal_residual: &self.terminal_residual,
                space: &self.space,
            };
            let seed = crate::seeds::derive(self.seed, crate::seeds::Stream::Planner, self.replans);
            let stats = self.sampler.replan(&problem, &self.state, seed)?;
            self.replans += 1;
            self.cost = stats.best_cost;
            iterations += 1;
        }
        Ok(crate::control::planner::Improvement {
            iterations,
            cost: self.cost,
            converged: false,
        })
    }

    fn action(&mut self, t: usize, ctrl: &mut [f64]) {
        let mut z = std::mem::take(&mut self.scratch_z);
        self.sampler
            .params(t as f64 * self.steps_per_action, &mut z);
        self.space.to_ctrl(&z, ctrl);
        self.scratch_z = z;
    }

    fn cost(&self) -> f64 {
        self.cost
    }
}

//! Predictive sampling (MJPC's sampling planner, Howell et al. 2022): a receding-horizon
//! planner that perturbs a nominal control spline with Gaussian noise, rolls every candidate
//! out on the model, and keeps the cheapest. It needs no derivatives, so it goes where
//! gradient-based planning stalls on contact (grasping, in-hand rotation). Costs are the same
//! residuals and named [`Terms`] as iLQG's, read at the same point of each control step
//! ([`Data::control_step_observed`]).
//!
//! Controls are a piecewise-linear spline of `knots` knots spread over the horizon, clamped to
//! the control bounds. Candidate 0 is always the (time-shifted) nominal, so a replan never
//! picks anything worse than keeping the current plan. Rollouts run in parallel in the
//! current rayon pool (one `Data` per chunk of candidates); the noise is drawn from a seed the
//! caller passes, so the plan is the same whatever the thread count.

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::cost::{Residual, Terms};
use crate::sim::{Data, Model, SimError, State};

/// Settings of [`PredictiveSampler`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SamplingSettings {
    /// Candidates per replan, the nominal included (≥ 1). Default 24.
    pub samples: usize,
    /// Control steps in the planning horizon (≥ 1). Default 25.
    pub horizon: usize,
    /// Spline knots over the horizon (≥ 1; 1 = a constant control). Default 4.
    pub knots: usize,
    /// Noise standard deviation, as a fraction of each actuator's half-range. Default 0.15.
    pub noise: f64,
}

impl Default for SamplingSettings {
    fn default() -> Self {
        SamplingSettings {
            samples: 24,
            horizon: 25,
            knots: 4,
            noise: 0.15,
        }
    }
}

/// Errors of the sampling planner.
#[derive(Debug, thiserror::Error)]
pub enum SamplingError {
    /// A setting is out of range.
    #[error("invalid sampling setting: {0}")]
    Settings(String),
    /// The cost terms do not fit the residuals.
    #[error(transparent)]
    Cost(#[from] super::cost::CostError),
    /// The simulator failed on set-up (a state of another model, a NaN state).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Every candidate's rollout failed (an unstable simulation, NaN costs).
    #[error("every sampled rollout failed from the state at t = {time} s")]
    AllFailed {
        /// Simulation time (s) of the state planned from.
        time: f64,
    },
}

/// The space the planner searches: controls are `ctrl = clamp(offset + basis · z)` for a
/// parameter vector `z` (dim) within its bounds. The identity space (`z` = ctrl) searches every
/// actuator independently; a low-dimensional space (synergies: one parameter closing all
/// fingers together) makes sampling far more efficient on a hand.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlSpace {
    /// Parameters.
    pub dim: usize,
    /// Control at z = 0 (nu).
    pub offset: Vec<f64>,
    /// nu × dim, row-major: d ctrl / d z.
    pub basis: Vec<f64>,
    /// Lower parameter bounds (dim).
    pub lo: Vec<f64>,
    /// Upper parameter bounds (dim).
    pub hi: Vec<f64>,
    /// Lower control bounds (nu); controls are clamped into them.
    pub ctrl_lo: Vec<f64>,
    /// Upper control bounds (nu).
    pub ctrl_hi: Vec<f64>,
}

impl ControlSpace {
    /// The identity space over the control bounds.
    pub fn identity(ctrl_lo: &[f64], ctrl_hi: &[f64]) -> ControlSpace {
        let nu = ctrl_lo.len();
        let mut basis = vec![0.0; nu * nu];
        for j in 0..nu {
            basis[j * nu + j] = 1.0;
        }
        ControlSpace {
            dim: nu,
            offset: vec![0.0; nu],
            basis,
            lo: ctrl_lo.to_vec(),
            hi: ctrl_hi.to_vec(),
            ctrl_lo: ctrl_lo.to_vec(),
            ctrl_hi: ctrl_hi.to_vec(),
        }
    }

    /// Number of controls.
    pub fn nu(&self) -> usize {
        self.offset.len()
    }

    /// Writes the controls (nu) of parameters `z` (dim).
    pub fn to_ctrl(&self, z: &[f64], ctrl: &mut [f64]) {
        for (j, c) in ctrl.iter_mut().enumerate() {
            let row = &self.basis[j * self.dim..(j + 1) * self.dim];
            let v = self.offset[j] + row.iter().zip(z).map(|(b, z)| b * z).sum::<f64>();
            *c = v.clamp(self.ctrl_lo[j], self.ctrl_hi[j]);
        }
    }

    /// The parameters (dim) whose controls come closest to `ctrl` (nu), clamped to the
    /// parameter bounds: per parameter, the least-squares fit over the actuators it moves
    /// (exact for spaces whose parameters move disjoint sets of actuators, as the identity and
    /// synergy spaces do).
    pub fn fit(&self, ctrl: &[f64], z: &mut [f64]) {
        for (k, zk) in z.iter_mut().enumerate() {
            let (mut num, mut den) = (0.0, 0.0);
            for (j, (c, offset)) in ctrl.iter().zip(&self.offset).enumerate() {
                let b = self.basis[j * self.dim + k];
                num += b * (c - offset);
                den += b * b;
            }
            *zk = if den > 0.0 { num / den } else { 0.0 }.clamp(self.lo[k], self.hi[k]);
        }
    }

    /// Checks the lengths and bounds. Errors: a [`crate::settings::SettingError`] describing
    /// the first mismatch.
    pub fn validate(&self) -> Result<(), crate::settings::SettingError> {
        let bad = |value: String, expected: &str| {
            Err(crate::settings::SettingError::new(
                "control space",
                value,
                expected,
            ))
        };
        let nu = self.nu();
        if self.basis.len() != nu * self.dim
            || self.lo.len() != self.dim
            || self.hi.len() != self.dim
            || self.ctrl_lo.len() != nu
            || self.ctrl_hi.len() != nu
        {
            return bad(
                format!(
                    "dim {}, nu {nu}, basis {}, bounds {}/{}, ctrl bounds {}/{}",
                    self.dim,
                    self.basis.len(),
                    self.lo.len(),
                    self.hi.len(),
                    self.ctrl_lo.len(),
                    self.ctrl_hi.len()
                ),
                "lengths must agree: basis nu × dim, bounds dim, ctrl bounds nu",
            );
        }
        if self
            .lo
            .iter()
            .zip(&self.hi)
            .any(|(l, h)| l.is_nan() || h.is_nan() || l > h)
        {
            return bad(
                format!("lo {:?}, hi {:?}", self.lo, self.hi),
                "every lower bound must be at most its upper bound",
            );
        }
        Ok(())
    }
}

/// What a sampling planner optimizes: a model, running and terminal costs from residuals,
/// the control space and the frame skip.
pub struct SamplingProblem<'a, R: Residual, TR: Residual> {
    /// The model rollouts run on (the planner's model, possibly coarser than the true one).
    pub model: &'a Model,
    /// Physics steps per control step.
    pub substeps: usize,
    /// Running cost terms over `running_residual`.
    pub running: &'a Terms,
    /// The running residual, read at every control step.
    pub running_residual: &'a R,
    /// Terminal cost terms over `terminal_residual`.
    pub terminal: &'a Terms,
    /// The terminal residual, read after the last step (after a forward pass).
    pub terminal_residual: &'a TR,
    /// The space searched.
    pub space: &'a ControlSpace,
}

/// The outcome of one replan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplanStats {
    /// Cost of the chosen candidate.
    pub best_cost: f64,
    /// Cost of the nominal (candidate 0).
    pub nominal_cost: f64,
    /// Index of the chosen candidate (0 = the nominal was kept).
    pub best: usize,
    /// Candidates whose rollout failed (cost +∞).
    pub failed: usize,
}

/// Where the planner's time went, summed over replans (seconds of wall time).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ReplanTimings {
    /// Replans counted.
    pub replans: u64,
    /// Drawing the candidates.
    pub candidates: f64,
    /// The parallel rollouts (physics, costs, and waiting for the slowest chunk).
    pub rollouts: f64,
    /// Choosing the best and copying it.
    pub select: f64,
}

/// The predictive-sampling planner. Allocates on construction only.
#[derive(Debug)]
pub struct PredictiveSampler {
    timings: ReplanTimings,
    settings: SamplingSettings,
    /// Parameters per knot (the control space's dim).
    dim: usize,
    /// The nominal spline (knots × dim).
    nominal: Vec<f64>,
    /// Candidate splines (samples × knots × dim).
    candidates: Vec<f64>,
    costs: Vec<f64>,
    /// One worker (Data and buffers) per parallel chunk.
    workers: Vec<Worker>,
    scratch_knots: Vec<f64>,
    scratch_z: Vec<f64>,
}

impl PredictiveSampler {
    /// A planner for `model` over `space` whose nominal starts constant at parameters `z`
    /// (dim). Errors: [`SamplingError::Settings`] (also for a malformed space),
    /// [`SamplingError::Sim`] if a `Data` cannot be made or the space does not fit the model.
    pub fn new(
        model: &Model,
        settings: SamplingSettings,
        space: &ControlSpace,
        z: &[f64],
    ) -> Result<PredictiveSampler, SamplingError> {
        if settings.samples == 0 || settings.horizon == 0 || settings.knots == 0 {
            return Err(SamplingError::Settings(
                "samples, horizon and knots must be at least 1".into(),
            ));
        }
        if !(settings.noise.is_finite() && settings.noise >= 0.0) {
            return Err(SamplingError::Settings(format!(
                "noise {} must be finite and ≥ 0",
                settings.noise
            )));
        }
        space
            .validate()
            .map_err(|e| SamplingError::Settings(e.to_string()))?;
        let nu = model.nu();
        if space.nu() != nu {
            return Err(SimError::Dimension {
                what: "control space controls",
                expected: nu,
                got: space.nu(),
            }
            .into());
        }
        let dim = space.dim;
        if z.len() != dim {
            return Err(SimError::Dimension {
                what: "control parameters",
                expected: dim,
                got: z.len(),
            }
            .into());
        }
        let chunks = 4 * rayon::current_num_threads().max(1);
        let workers = (0..chunks.min(settings.samples))
            .map(|_| {
                Ok(Worker {
                    data: Data::new(model)?,
                    z: vec![0.0; dim],
                    ctrl: vec![0.0; nu],
                    residual: Vec::new(),
                    terminal: Vec::new(),
                })
            })
            .collect::<Result<_, SimError>>()?;
        let mut sampler = PredictiveSampler {
            timings: ReplanTimings::default(),
            settings,
            dim,
            nominal: vec![0.0; settings.knots * dim],
            candidates: vec![0.0; settings.samples * settings.knots * dim],
            costs: vec![0.0; settings.samples],
            workers,
            scratch_knots: vec![0.0; settings.knots * dim],
            scratch_z: vec![0.0; dim],
        };
        sampler.reset(z);
        Ok(sampler)
    }

    /// The settings.
    pub fn settings(&self) -> &SamplingSettings {
        &self.settings
    }

    /// Where the time of the replans so far went.
    pub fn timings(&self) -> ReplanTimings {
        self.timings
    }

    /// The controls of every candidate of the last replan, as its rollouts applied them:
    /// samples × horizon × nu, written to `out` (for benchmarks: the same physics without the
    /// planner around it).
    pub fn candidate_ctrls(&self, space: &ControlSpace, out: &mut Vec<f64>) {
        let s = self.settings;
        let (dim, nu) = (self.dim, space.nu());
        let spline_len = s.knots * dim;
        out.clear();
        out.resize(s.samples * s.horizon * nu, 0.0);
        let mut z = vec![0.0; dim];
        for (c, rows) in out.chunks_mut(s.horizon * nu).enumerate() {
            let spline = &self.candidates[c * spline_len..(c + 1) * spline_len];
            for (t, row) in rows.chunks_mut(nu).enumerate() {
                interpolate(&s, dim, spline, t as f64, &mut z);
                space.to_ctrl(&z, row);
            }
        }
    }

    /// Makes the nominal constant at parameters `z` (dim).
    pub fn reset(&mut self, z: &[f64]) {
        for knot in self.nominal.chunks_mut(self.dim) {
            knot.copy_from_slice(z);
        }
    }

    /// The nominal spline (knots × dim).
    pub fn nominal(&self) -> &[f64] {
        &self.nominal
    }

    /// Replaces the nominal spline (knots × dim); e.g. a guide the task provides.
    pub fn set_nominal(&mut self, knots: &[f64]) {
        self.nominal.copy_from_slice(knots);
    }

    /// Control step of knot `k` (knots spread evenly over [0, horizon − 1]).
    fn knot_time(&self, k: usize) -> f64 {
        let s = &self.settings;
        if s.knots == 1 {
            0.0
        } else {
            k as f64 * (s.horizon - 1) as f64 / (s.knots - 1) as f64
        }
    }

    /// The nominal's parameters at control step `t` from now, written to `z` (dim).
    pub fn params(&self, t: f64, z: &mut [f64]) {
        interpolate(&self.settings, self.dim, &self.nominal, t, z);
    }

    /// The nominal's controls at control step `t` from now (0 = the control to apply now),
    /// written to `ctrl` (nu).
    pub fn ctrl(&mut self, space: &ControlSpace, t: f64, ctrl: &mut [f64]) {
        let mut z = std::mem::take(&mut self.scratch_z);
        self.params(t, &mut z);
        space.to_ctrl(&z, ctrl);
        self.scratch_z = z;
    }

    /// Shifts the nominal `steps` control steps forward in time (after applying that many
    /// of its controls).
    pub fn shift(&mut self, steps: f64) {
        let mut shifted = std::mem::take(&mut self.scratch_knots);
        for k in 0..self.settings.knots {
            let t = self.knot_time(k) + steps;
            let range = k * self.dim..(k + 1) * self.dim;
            interpolate(
                &self.settings,
                self.dim,
                &self.nominal,
                t,
                &mut shifted[range],
            );
        }
        self.nominal.copy_from_slice(&shifted);
        self.scratch_knots = shifted;
    }

    /// One replan from `state`: samples candidates around the nominal with noise from
    /// `seed` (standard deviation `noise` × half the parameter range), rolls them out, and
    /// makes the cheapest the new nominal. Errors: [`SamplingError::Sim`] for a state of
    /// another model or with NaN entries; [`SamplingError::AllFailed`] if no rollout
    /// succeeds (a failed rollout counts as infinitely costly).
    pub fn replan<R: Residual, TR: Residual>(
        &mut self,
        problem: &SamplingProblem<'_, R, TR>,
        state: &State,
        seed: u64,
    ) -> Result<ReplanStats, SamplingError> {
        state.check_sizes(&problem.model.sizes())?;
        state.check_finite()?;
        let dim = self.dim;
        let s = self.settings;
        let space = problem.space;
        let spline_len = s.knots * dim;
        // Candidate 0: the nominal; the others: nominal + noise, clamped.
        let t0 = std::time::Instant::now();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        for (c, candidate) in self.candidates.chunks_mut(spline_len).enumerate() {
            candidate.copy_from_slice(&self.nominal);
            if c == 0 {
                continue;
            }
            for knot in candidate.chunks_mut(dim) {
                for (j, z) in knot.iter_mut().enumerate() {
                    let (lo, hi) = (space.lo[j], space.hi[j]);
                    let noise: f64 = StandardNormal.sample(&mut rng);
                    *z = (*z + noise * s.noise * 0.5 * (hi - lo)).clamp(lo, hi);
                }
            }
        }
        let t1 = std::time::Instant::now();
        let per_chunk = s.samples.div_ceil(self.workers.len());
        let mut workers = std::mem::take(&mut self.workers);
        let mut costs = std::mem::take(&mut self.costs);
        let candidates = &self.candidates;
        workers
            .par_iter_mut()
            .zip(costs.par_chunks_mut(per_chunk))
            .enumerate()
            .for_each(|(chunk, (worker, chunk_costs))| {
                worker.residual.resize(problem.running_residual.dim(), 0.0);
                worker.terminal.resize(problem.terminal_residual.dim(), 0.0);
                for (i, cost) in chunk_costs.iter_mut().enumerate() {
                    let c = chunk * per_chunk + i;
                    let spline = &candidates[c * spline_len..(c + 1) * spline_len];
                    *cost = rollout_cost(&s, problem, worker, state, spline);
                }
            });
        self.workers = workers;
        self.costs = costs;
        let t2 = std::time::Instant::now();
        let failed = self.costs.iter().filter(|c| !c.is_finite()).count();
        if failed == s.samples {
            return Err(SamplingError::AllFailed { time: state.time });
        }
        let mut best = 0;
        for (c, cost) in self.costs.iter().enumerate() {
            if *cost < self.costs[best] {
                best = c;
            }
        }
        self.nominal
            .copy_from_slice(&self.candidates[best * spline_len..(best + 1) * spline_len]);
        let t3 = std::time::Instant::now();
        self.timings.replans += 1;
        self.timings.candidates += (t1 - t0).as_secs_f64();
        self.timings.rollouts += (t2 - t1).as_secs_f64();
        self.timings.select += (t3 - t2).as_secs_f64();
        Ok(ReplanStats {
            best_cost: self.costs[best],
            nominal_cost: self.costs[0],
            best,
            failed,
        })
    }
}

/// Writes the value of `spline` (knots × dim) at control step `t` (linear between knots,
/// held beyond the ends).
fn interpolate(s: &SamplingSettings, dim: usize, spline: &[f64], t: f64, out: &mut [f64]) {
    if s.knots == 1 || t <= 0.0 {
        out.copy_from_slice(&spline[..dim]);
        return;
    }
    let spacing = (s.horizon - 1).max(1) as f64 / (s.knots - 1) as f64;
    let x = t / spacing;
    let k = x.floor() as usize;
    if k + 1 >= s.knots {
        out.copy_from_slice(&spline[(s.knots - 1) * dim..]);
        return;
    }
    let w = x - k as f64;
    let (a, b) = (
        &spline[k * dim..(k + 1) * dim],
        &spline[(k + 1) * dim..(k + 2) * dim],
    );
    for ((o, a), b) in out.iter_mut().zip(a).zip(b) {
        *o = a + w * (b - a);
    }
}

/// The cost of one candidate rollout (+∞ if the simulation fails).
fn rollout_cost<R: Residual, TR: Residual>(
    settings: &SamplingSettings,
    problem: &SamplingProblem<'_, R, TR>,
    worker: &mut Worker,
    state: &State,
    spline: &[f64],
) -> f64 {
    let Worker {
        data,
        z,
        ctrl,
        residual: r,
        terminal: rt,
    } = worker;
    if data.restore_state(problem.model, state).is_err() {
        return f64::INFINITY;
    }
    let mut cost = 0.0;
    for t in 0..settings.horizon {
        interpolate(settings, z.len(), spline, t as f64, z);
        problem.space.to_ctrl(z, ctrl);
        let step = data.control_step_observed(problem.model, ctrl, problem.substeps, |m, d| {
            problem.running_residual.eval(m, d, r)
        });
        if step.is_err() {
            return f64::INFINITY;
        }
        cost += problem.running.value(r);
    }
    if data.forward(problem.model).is_err() {
        return f64::INFINITY;
    }
    problem.terminal_residual.eval(problem.model, data, rt);
    cost += problem.terminal.value(rt);
    if cost.is_nan() { f64::INFINITY } else { cost }
}

/// A rollout worker's Data and buffers (reused across replans).
#[derive(Debug)]
struct Worker {
    data: Data,
    z: Vec<f64>,
    ctrl: Vec<f64>,
    residual: Vec<f64>,
    terminal: Vec<f64>,
}

impl crate::settings::Validate for SamplingSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{at_least, non_negative};
        at_least("samples", self.samples, 1)?;
        at_least("horizon", self.horizon, 1)?;
        at_least("knots", self.knots, 1)?;
        non_negative("noise", self.noise)
    }
}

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
        problem: super::problem::Problem<'_, R, TR>,
        settings: SamplingSettings,
    ) -> Result<Self, SamplingError> {
        let (lo, hi) = super::problem::ctrl_bounds(problem.model);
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

impl<R: Residual + Send + Sync, TR: Residual + Send + Sync> super::planner::Planner
    for SamplingPlanner<R, TR>
{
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
    ) -> Result<(), super::planner::PlannerError> {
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
                    return Err(super::planner::PlannerError::Dimension {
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

    fn set_state(&mut self, state: &State) -> Result<(), super::planner::PlannerError> {
        state.check_sizes(&self.model.sizes())?;
        state.check_finite()?;
        self.state.copy_from(state);
        Ok(())
    }

    fn improve(
        &mut self,
        budget: super::planner::Budget,
    ) -> Result<super::planner::Improvement, super::planner::PlannerError> {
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
        Ok(super::planner::Improvement {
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

//! [`PredictiveSampler`]: one replan — perturb the nominal control spline, roll every
//! candidate out in parallel, keep the cheapest.

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use super::{ControlSpace, SamplingError, SamplingSettings};
use crate::control::cost::{Residual, Terms};
use crate::sim::{Data, Model, SimError, State};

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

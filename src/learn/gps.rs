//! Guided policy search with unknown dynamics, trajectory-centric (the linear-Gaussian
//! controller is the result): Levine & Abbeel, NIPS 2014. Per iteration, on one condition of
//! a planning task:
//!
//! 1. sample N trajectories with the controller, exploration noise smoothed in time
//!    (`tvlg::smooth_noise`, σ in steps), controls clamped to the actuator ranges;
//! 2. fit the dynamics (`control::dynamics::fit`), under the GMM prior over the last
//!    trajectories when one is used;
//! 3. quadratize the task's cost around the samples (`lqg_kl::quadratize_samples`);
//! 4. adapt the step: from the second iteration, the step multiplier from the predicted and
//!    the actual improvement (`lqg_kl::step_multiplier`; Laplace estimates under the previous
//!    and the new fit);
//! 5. the KL-constrained LQG step with ε = kl_step · multiplier · T from the current controller.
//!
//! The sample cost is the task's planning cost along the sample (running cost at every step,
//! the terminal cost at the last state), the quantity the LQG step minimizes.

use crate::control::dynamics::{self, DynamicsPrior, FitSettings, GmmSettings, Samples};
use crate::control::lqg_kl::{
    self, GaussianController, LqgKlSettings, LqgKlStatus, expected_cost, quadratize_samples,
};
use crate::sim::linearize::{FdSettings, Residual};
use crate::sim::{Data, State};
use crate::task::PlanningTask;

use super::LearnError;

/// Settings of [`train`].
#[derive(Debug, Clone, PartialEq)]
pub struct GpsSettings {
    /// Iterations (default 10).
    pub iterations: usize,
    /// Samples per iteration (default 5, the NIPS 2014 setting with the prior).
    pub samples: usize,
    /// KL step per time step (nats; default 0.2, cbfinn/gps's `kl_step`).
    pub kl_step: f64,
    /// Bounds of the step multiplier (defaults 0.01 and 10).
    pub min_step_mult: f64,
    /// See `min_step_mult`.
    pub max_step_mult: f64,
    /// Action variance of the initial controller (default 1).
    pub init_var: f64,
    /// Time smoothing of the exploration noise, σ in control steps (default 2; 0: white).
    pub smoothing: f64,
    /// The dynamics prior (default: GMM with the peg examples' settings); `None` fits each
    /// iteration's samples alone (needs more samples than dx + du).
    pub prior: Option<GmmSettings>,
    /// The dynamics regression.
    pub fit: FitSettings,
    /// Finite differences of the cost quadratization.
    pub fd: FdSettings,
}

impl Default for GpsSettings {
    fn default() -> Self {
        GpsSettings {
            iterations: 10,
            samples: 5,
            kl_step: 0.2,
            min_step_mult: 0.01,
            max_step_mult: 10.0,
            init_var: 1.0,
            smoothing: 2.0,
            prior: Some(GmmSettings::default()),
            fit: FitSettings::default(),
            fd: FdSettings::default(),
        }
    }
}

impl GpsSettings {
    /// Errors: [`LearnError::Setting`] naming a value out of range.
    pub fn validate(&self) -> Result<(), LearnError> {
        use crate::settings::{at_least, positive};
        at_least("gps.iterations", self.iterations, 1)?;
        at_least("gps.samples", self.samples, 2)?;
        positive("gps.kl_step", self.kl_step)?;
        positive("gps.min_step_mult", self.min_step_mult)?;
        positive("gps.max_step_mult", self.max_step_mult)?;
        positive("gps.init_var", self.init_var)?;
        Ok(())
    }
}

/// One iteration's figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GpsIteration {
    /// The iteration (0-based).
    pub iteration: usize,
    /// Samples drawn so far.
    pub samples: usize,
    /// The mean cost of this iteration's samples (before the update).
    pub mean_cost: f64,
    /// The KL of the update (nats, summed over steps).
    pub kl: f64,
    /// The final η of the dual search.
    pub eta: f64,
    /// The step multiplier used.
    pub step_mult: f64,
    /// Whether the dual search met its KL target.
    pub converged: bool,
    /// Whether the updated controller's noise-free rollout ends in success (the task's rule).
    pub success: bool,
    /// The task's measures of that rollout's final state (peg: distance to the slot floor, m).
    pub measures: Vec<(String, f64)>,
}

/// The result of [`train`].
#[derive(Debug, Clone)]
pub struct GpsRun {
    /// The last controller.
    pub controller: GaussianController,
    /// Per-iteration figures.
    pub history: Vec<GpsIteration>,
}

/// The state vector x = [qpos; qvel; act] of a Data.
fn state_vector(data: &Data) -> Vec<f64> {
    data.qpos()
        .iter()
        .chain(data.qvel())
        .chain(data.act())
        .copied()
        .collect()
}

/// GPS on `task`'s planning problem (its condition and start state), seeded `seed`.
///
/// Errors: the settings'; a model with quaternion joints (no absolute linear form); the
/// simulator's, the dynamics fit's and the LQG step's, as [`LearnError`].
pub fn train<T: PlanningTask>(
    task: &T,
    settings: &GpsSettings,
    seed: u64,
    mut progress: impl FnMut(&GpsIteration),
) -> Result<GpsRun, LearnError> {
    use rand_distr::{Distribution, StandardNormal};
    settings.validate()?;
    let mut problem = task.problem().map_err(|e| LearnError::Plan {
        condition: 0,
        source: crate::task::PlanError::Problem(e),
    })?;
    let model = problem.model;
    let sizes = model.sizes();
    let (dx, du, steps) = (sizes.nx(), sizes.nu, problem.horizon);
    if sizes.nq != sizes.nv {
        return Err(lqg_kl::LqgKlError::Dimension(format!(
            "GPS's linear-Gaussian models need nq = nv (no free or ball joints); {} has nq {} \
             and nv {}",
            task.name(),
            sizes.nq,
            sizes.nv
        ))
        .into());
    }
    let ranges = model.ctrl_ranges();
    let mut controller = GaussianController::initial(dx, du, steps, settings.init_var);
    for t in 0..steps {
        for j in 0..du {
            controller.bias[t][j] = problem.initial_ctrls[t * du + j];
        }
    }
    let mut prior = match settings.prior {
        Some(g) => Some(DynamicsPrior::new(
            dx,
            du,
            steps,
            g,
            crate::seeds::derive(seed, crate::seeds::Stream::Init, 1),
        )?),
        None => None,
    };
    let mut data = Data::new(model)?;
    let mut residual = vec![0.0; problem.running_residual.dim()];
    let mut terminal = vec![0.0; problem.terminal_residual.dim()];
    let mut step_mult = 1.0;
    let mut eta = 1.0;
    let mut previous: Option<(
        dynamics::LinearGaussianDynamics,
        lqg_kl::QuadraticCost,
        GaussianController,
    )> = None;
    let mut history = Vec::new();
    for iteration in 0..settings.iterations {
        // 1. Samples.
        let n = settings.samples;
        let (mut xs, mut us) = (Vec::new(), Vec::new());
        let (mut states, mut ctrls): (Vec<Vec<State>>, Vec<Vec<f64>>) = (Vec::new(), Vec::new());
        let mut total_cost = 0.0;
        let factors = controller.noise_factors()?;
        for i in 0..n {
            let mut rng = crate::seeds::rng(
                seed,
                crate::seeds::Stream::Exploration,
                (iteration * n + i) as u64,
            );
            let mut noise: Vec<f64> = (0..steps * du)
                .map(|_| StandardNormal.sample(&mut rng))
                .collect();
            crate::control::tvlg::smooth_noise(&mut noise, steps, du, settings.smoothing);
            data.restore_state(model, &problem.initial_state)?;
            let (mut sx, mut su) = (Vec::new(), Vec::new());
            for t in 0..steps {
                let x = state_vector(&data);
                let mut u = controller.act_with(t, &x, &noise[t * du..(t + 1) * du], &factors)?;
                for (j, v) in u.iter_mut().enumerate() {
                    if let Some((lo, hi)) = ranges[j] {
                        *v = v.clamp(lo, hi);
                    }
                }
                data.set_ctrl(&u)?;
                data.forward(model)?;
                problem.running_residual.eval(model, &data, &mut residual);
                total_cost += problem.running.value(&residual);
                if t + 1 == steps {
                    problem.terminal_residual.eval(model, &data, &mut terminal);
                    total_cost += problem.terminal.value(&terminal);
                }
                sx.push(data.state());
                xs.extend_from_slice(&x);
                us.extend_from_slice(&u);
                su.extend_from_slice(&u);
                data.control_step(model, &u, problem.substeps)?;
            }
            states.push(sx);
            ctrls.push(su);
        }
        let samples = Samples {
            dx,
            du,
            steps,
            x: &xs,
            u: &us,
        };
        // 2. Dynamics.
        if let Some(p) = prior.as_mut() {
            p.update(&samples)?;
        }
        let fitted = dynamics::fit(&samples, prior.as_ref(), &settings.fit)?;
        // 3. Cost.
        let cost = quadratize_samples(&mut problem, settings.fd, &states, &ctrls)?;
        // 4. Step size.
        if let Some((old_fit, old_cost, old_controller)) = &previous {
            let before = expected_cost(old_controller, old_fit, old_cost);
            let predicted = before - expected_cost(&controller, old_fit, old_cost);
            let actual = before - expected_cost(&controller, &fitted, &cost);
            step_mult = lqg_kl::step_multiplier(
                step_mult,
                predicted,
                actual,
                settings.min_step_mult,
                settings.max_step_mult,
            );
        }
        // 5. The LQG-KL step.
        let outcome = lqg_kl::step(
            &fitted,
            &cost,
            &controller,
            &LqgKlSettings {
                kl_target: settings.kl_step * step_mult * steps as f64,
                eta_initial: eta,
                ..LqgKlSettings::default()
            },
        )?;
        eta = outcome.eta;
        // The updated controller without noise.
        data.restore_state(model, &problem.initial_state)?;
        let zeros = vec![0.0; du];
        let factors = outcome.controller.noise_factors()?;
        for t in 0..steps {
            let mut u = outcome
                .controller
                .act_with(t, &state_vector(&data), &zeros, &factors)?;
            for (j, v) in u.iter_mut().enumerate() {
                if let Some((lo, hi)) = ranges[j] {
                    *v = v.clamp(lo, hi);
                }
            }
            data.control_step(model, &u, problem.substeps)?;
        }
        let final_state = data.state();
        let report = GpsIteration {
            iteration,
            samples: (iteration + 1) * n,
            mean_cost: total_cost / n as f64,
            kl: outcome.kl,
            eta,
            step_mult,
            converged: outcome.status == LqgKlStatus::Converged,
            success: task.success(&final_state),
            measures: task
                .measures(&final_state)
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
        };
        progress(&report);
        history.push(report);
        previous = Some((fitted, cost, controller));
        controller = outcome.controller;
    }
    Ok(GpsRun {
        controller,
        history,
    })
}

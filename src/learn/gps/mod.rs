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

pub mod compare;
pub mod demo;
pub mod track;

use crate::control::dynamics::{self, DynamicsPrior, FitSettings, GmmSettings, Samples};
use crate::control::lqg_kl::{
    self, GaussianController, LqgKlSettings, LqgKlStatus, expected_cost, quadratize_samples,
};
use std::ops::ControlFlow;

use crate::control::cost::Residual;
use crate::control::problem::Problem;
use crate::sim::linearize::FdSettings;
use crate::sim::{Data, SimError, State};
use crate::task::PlanningTask;

use super::LearnError;

/// Settings of [`train`] (`[gps]` in a config file: missing fields take their defaults,
/// unknown ones are refused).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GpsSettings {
    /// Iterations. Default 15 (peg3d inserts after 11).
    pub iterations: usize,
    /// Samples per iteration. Default 5, the NIPS 2014 setting with the prior (20 without).
    pub samples: usize,
    /// KL step per time step (nats). Default 0.2, cbfinn/gps's `kl_step`.
    pub kl_step: f64,
    /// Lower bound of the step multiplier. Default 0.01.
    pub min_step_mult: f64,
    /// Upper bound of the step multiplier. Default 10.
    pub max_step_mult: f64,
    /// Action variance of the initial controller (control units²). Default 1.
    pub init_var: f64,
    /// The initial controller. Default `zero`.
    pub init: InitKind,
    /// `init = "lqr"` and `"track"`: weight on the joint positions of its cost (default 1).
    pub init_stiffness: f64,
    /// `init = "lqr"` and `"track"`: weight on the velocities relative to the positions
    /// (default 0.5).
    pub init_stiffness_vel: f64,
    /// `init = "lqr"` and `"track"`: weight of the last step (default 1; cbfinn's peg
    /// examples 50).
    pub init_final_weight: f64,
    /// `init = "lqr"`: per-joint gain of the guessed double integrator (empty: ones; the peg
    /// examples 1 / PR2 gains).
    pub init_gains: Vec<f64>,
    /// `init = "pd"`: the position gain (default 10).
    pub init_pd_gain: f64,
    /// `init = "pd"`: the velocity gain relative to it (default 0.01).
    pub init_pd_vel_mult: f64,
    /// `init = "mpc"`: the MPC demonstrations the controller is fitted to (default 8).
    pub init_demos: usize,
    /// `init = "mpc"`: standard deviation of the white noise on the demonstrations' executed
    /// controls (control units; it excites the deviations the gains are read from). Default
    /// 0.05.
    pub init_demo_noise: f64,
    /// `init = "mpc"`: the fit pools the deviations over ±this many steps. Default 2.
    pub init_window: usize,
    /// `init = "mpc"`: ridge of the fit, relative to the state deviations' mean variance.
    /// Default 0.01.
    pub init_ridge: f64,
    /// Time smoothing of the exploration noise, σ in control steps (0: white). Default 2.
    pub smoothing: f64,
    /// Iterations on each of the task's planning stages before its last (the iLQG
    /// expert's curriculum: peg insertion hovers above the opening, then enters it, then
    /// reaches the floor); 0 minimizes the task's own cost from the start. Default 0.
    pub stage_iterations: usize,
    /// Fit the dynamics under the GMM prior (`gmm`) over the recent trajectories; false fits
    /// each iteration's samples alone (then give it more samples than dx + du). Default true.
    pub prior: bool,
    /// The GMM prior.
    pub gmm: GmmSettings,
    /// The dynamics regression.
    pub fit: FitSettings,
    /// Finite-difference step of the cost quadratization (units of each coordinate).
    /// Default 1e-6.
    pub fd_eps: f64,
    /// Consecutive failed LQG steps (no η up to 1e16 gave a positive-definite backward pass)
    /// after which the run stops, keeping what it has, with the error. A failed step keeps
    /// the controller, halves the step multiplier and samples again. Default 3.
    pub max_failed_steps: usize,
    /// Weight of the actuator-limit penalty (cost per control unit²; 0: none): where the
    /// controller's mean action under the fitted dynamics leaves its actuator's range, the
    /// LQG step's cost gains ½·weight·(u − bound)² ([`lqg_kl::add_limit_penalty`]); without
    /// it the octopus arm's muscle activations (clamped to [0, 1]) sat a third of the time
    /// outside their range, up to 3 beyond it, and GPS stalled 0.036 m from the target.
    /// Default 1.
    pub limit_penalty: f64,
}

impl Default for GpsSettings {
    fn default() -> Self {
        GpsSettings {
            iterations: 15,
            samples: 5,
            kl_step: 0.2,
            min_step_mult: 0.01,
            max_step_mult: 10.0,
            init_var: 1.0,
            init: InitKind::Zero,
            init_stiffness: 1.0,
            init_stiffness_vel: 0.5,
            init_final_weight: 1.0,
            init_gains: Vec::new(),
            init_pd_gain: 10.0,
            init_pd_vel_mult: 0.01,
            init_demos: 8,
            init_demo_noise: 0.05,
            init_window: 2,
            init_ridge: 0.01,
            smoothing: 2.0,
            stage_iterations: 0,
            prior: true,
            gmm: GmmSettings::default(),
            fit: FitSettings::default(),
            fd_eps: 1e-6,
            max_failed_steps: 3,
            limit_penalty: 1.0,
        }
    }
}

impl GpsSettings {
    /// The defaults with the task's own GPS settings: the `[gps]` table of its settings file
    /// (`configs/<task>.toml`, [`crate::task::registry`]; the swimmer's exploration, the
    /// walker's tracked start, the octopus arm's prior window, the pegs' `init_lqr` start,
    /// each with the figures that chose it); the defaults for a task that is not registered.
    pub fn for_task(task: &str) -> GpsSettings {
        crate::task::registry::table_or_default(task, "gps")
    }

    /// Errors: [`LearnError::Setting`] naming a value out of range; the prior's and the
    /// fit's settings as [`LearnError::Dynamics`].
    pub fn validate(&self) -> Result<(), LearnError> {
        use crate::settings::{count_within, non_negative, positive};
        count_within("gps.iterations", self.iterations, 1, 100_000)?;
        count_within("gps.samples", self.samples, 2, 100_000)?;
        positive("gps.kl_step", self.kl_step)?;
        positive("gps.min_step_mult", self.min_step_mult)?;
        positive("gps.max_step_mult", self.max_step_mult)?;
        if self.min_step_mult > self.max_step_mult {
            return Err(crate::settings::SettingError::new(
                "gps.min_step_mult",
                self.min_step_mult.to_string(),
                format!("at most gps.max_step_mult ({})", self.max_step_mult),
            )
            .into());
        }
        positive("gps.init_var", self.init_var)?;
        positive("gps.init_stiffness", self.init_stiffness)?;
        non_negative("gps.init_stiffness_vel", self.init_stiffness_vel)?;
        positive("gps.init_final_weight", self.init_final_weight)?;
        for g in &self.init_gains {
            positive("gps.init_gains", *g)?;
        }
        non_negative("gps.init_pd_gain", self.init_pd_gain)?;
        non_negative("gps.init_pd_vel_mult", self.init_pd_vel_mult)?;
        count_within("gps.init_demos", self.init_demos, 2, 10_000)?;
        non_negative("gps.init_demo_noise", self.init_demo_noise)?;
        count_within("gps.init_window", self.init_window, 0, 1_000)?;
        non_negative("gps.init_ridge", self.init_ridge)?;
        non_negative("gps.smoothing", self.smoothing)?;
        positive("gps.fd_eps", self.fd_eps)?;
        count_within("gps.max_failed_steps", self.max_failed_steps, 1, 1_000)?;
        non_negative("gps.limit_penalty", self.limit_penalty)?;
        if self.prior {
            self.gmm.validate()?;
        }
        self.fit.validate()?;
        Ok(())
    }
}

/// The initial controller of [`train`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitKind {
    /// Zero gains, the task's initial controls as the bias, `init_var`·I.
    Zero,
    /// `init_lqr`: LQR of a guessed double integrator holding the start state
    /// ([`lqg_kl::init_lqr`]) plus the initial controls.
    Lqr,
    /// `init_pd`: a PD servo to the start state ([`lqg_kl::init_pd`]) plus the initial controls.
    Pd,
    /// A demonstration: the feedback controller of an iLQG plan on the true model with the
    /// task's own iLQG settings ([`crate::task::plan`]), `u = ū_t + K_t (x − x̄_t)`, with
    /// `init_var`·I (NIPS 2014 started the walker from a demonstration with a stabilizing
    /// controller). The plan's model rollouts are not counted as samples.
    Plan,
    /// Demonstrations of a stabilizing controller: receding-horizon iLQG on the true model
    /// (warm-started by the task's plan) run `init_demos` times with noise `init_demo_noise`
    /// on its controls, and the time-varying linear controller fitted to them
    /// ([`demo::fit_controller`]), with `init_var`·I. The demonstrations are not counted as
    /// samples.
    Mpc,
    /// A stabilizing tracker of a demonstration: time-varying LQR on the true model
    /// linearized along the task's iLQG plan, with a cost on every coordinate's deviation
    /// from it (`init_stiffness` on positions, `init_stiffness_vel` relative on velocities,
    /// `init_final_weight` on the last step, 1 on the controls; [`track::tracking_controller`]),
    /// with `init_var`·I. The plan and the linearization are not counted as samples.
    Track,
}

impl InitKind {
    /// Its name in a config file (`init = "…"`).
    pub fn name(self) -> &'static str {
        match self {
            InitKind::Zero => "zero",
            InitKind::Lqr => "lqr",
            InitKind::Pd => "pd",
            InitKind::Plan => "plan",
            InitKind::Mpc => "mpc",
            InitKind::Track => "track",
        }
    }

    /// Whether the initial controller comes from a demonstration on the true model (plan,
    /// mpc, track): it already holds its controls, and its model rollouts are not samples.
    pub fn from_demonstration(self) -> bool {
        matches!(self, InitKind::Plan | InitKind::Mpc | InitKind::Track)
    }
}

/// One iteration's figures (a row of the `gps` run's `metrics.jsonl`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GpsIteration {
    /// The iteration (0-based).
    pub iteration: usize,
    /// The planning stage whose cost it minimized (see `stage_iterations`).
    pub stage: usize,
    /// Samples drawn so far.
    pub samples: usize,
    /// The last step's improvement of the expected cost as predicted under the previous
    /// fit (Laplace estimate; none on the first iteration and after a change of stage).
    pub predicted_improvement: Option<f64>,
    /// Its actual improvement: the previous controller under the previous fit against this
    /// iteration's controller under this fit.
    pub actual_improvement: Option<f64>,
    /// The expected cost of this iteration's controller under this iteration's fit.
    pub expected_cost_before: f64,
    /// The expected cost of the updated controller under it (the step's prediction).
    pub expected_cost_after: f64,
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
    /// The LQG step's error when it failed (the controller was kept: `kl` 0); none when it
    /// stepped.
    pub step_error: Option<String>,
    /// (Step, actuator) pairs whose mean action the step found out of range and penalized
    /// (`limit_penalty`; 0 without it).
    pub limit_penalized: usize,
    /// The planning cost of the updated controller's noise-free rollout.
    pub rollout_cost: f64,
    /// Its final state's distance to the target ([`PlanningTask::target_distance`]; none for
    /// a task without one).
    pub distance: Option<f64>,
    /// Whether that rollout ends in success (the task's rule).
    pub success: bool,
    /// The task's measures of that rollout's final state (peg: distance to the slot floor, m).
    pub measures: Vec<(String, f64)>,
    /// Seconds this iteration took.
    pub seconds: f64,
}

/// The result of [`train`].
#[derive(Debug, Clone)]
pub struct GpsRun {
    /// The last controller.
    pub controller: GaussianController,
    /// The dynamics fitted in the last iteration (around the samples of the controller that
    /// iteration stepped from).
    pub dynamics: Option<dynamics::LinearGaussianDynamics>,
    /// Per-iteration figures.
    pub history: Vec<GpsIteration>,
    /// Whether `progress` stopped the run early.
    pub stopped: bool,
    /// The error of the last LQG step when `max_failed_steps` consecutive steps failed and
    /// the run stopped there (`controller` is the one those steps kept).
    pub failure: Option<lqg_kl::LqgKlError>,
}

/// The LQG-KL step of one iteration, or, where the backward pass fails at every η
/// ([`lqg_kl::LqgKlError::Diverged`]), the reference kept (KL 0, status `KlTooLow`) with that
/// error beside it.
///
/// Errors: the step's other errors (sizes, settings).
fn step_or_keep(
    fitted: &dynamics::LinearGaussianDynamics,
    cost: &lqg_kl::QuadraticCost,
    reference: &GaussianController,
    settings: &LqgKlSettings,
) -> Result<(lqg_kl::LqgKlOutcome, Option<lqg_kl::LqgKlError>), lqg_kl::LqgKlError> {
    match lqg_kl::step(fitted, cost, reference, settings) {
        Ok(outcome) => Ok((outcome, None)),
        Err(e @ lqg_kl::LqgKlError::Diverged { .. }) => Ok((
            lqg_kl::LqgKlOutcome {
                controller: reference.clone(),
                eta: settings.eta_initial,
                kl: 0.0,
                iterations: 0,
                status: LqgKlStatus::KlTooLow,
            },
            Some(e),
        )),
        Err(e) => Err(e),
    }
}

/// The state vector x = [qpos; qvel; act] of a Data.
pub fn state_vector(data: &Data) -> Vec<f64> {
    data.qpos()
        .iter()
        .chain(data.qvel())
        .chain(data.act())
        .copied()
        .collect()
}

/// A rollout's figures: its planning cost and its final state.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// The planning cost: running cost at every step, the terminal cost at the last state.
    pub cost: f64,
    /// The controls applied (T × nu, clamped to the actuator ranges).
    pub ctrls: Vec<f64>,
    /// The state before each control (T).
    pub states: Vec<State>,
    /// The state after the last control.
    pub final_state: State,
}

/// Rolls out `law(t, x, data)` (x = [qpos; qvel; act] of `data`) on `problem` from its start state, each
/// control clamped to its actuator's range, for the problem's horizon.
///
/// Errors: the simulator's (an unstable state, a NaN control); the law's.
pub fn rollout<R: Residual, RT: Residual, E: From<SimError>>(
    problem: &mut Problem<'_, R, RT>,
    data: &mut Data,
    mut law: impl FnMut(usize, &[f64], &Data) -> Result<Vec<f64>, E>,
) -> Result<Rollout, E> {
    let model = problem.model;
    let ranges = model.ctrl_ranges();
    let mut residual = vec![0.0; problem.running_residual.dim()];
    let mut terminal = vec![0.0; problem.terminal_residual.dim()];
    data.restore_state(model, &problem.initial_state)?;
    let mut out = Rollout {
        cost: 0.0,
        ctrls: Vec::with_capacity(problem.horizon * model.nu()),
        states: Vec::with_capacity(problem.horizon),
        final_state: problem.initial_state.clone(),
    };
    for t in 0..problem.horizon {
        let x = state_vector(data);
        let mut u = law(t, &x, data)?;
        for (j, v) in u.iter_mut().enumerate() {
            if let Some((lo, hi)) = ranges[j] {
                *v = v.clamp(lo, hi);
            }
        }
        data.set_ctrl(&u)?;
        data.forward(model)?;
        problem.running_residual.eval(model, data, &mut residual);
        out.cost += problem.running.value(&residual);
        if t + 1 == problem.horizon {
            problem.terminal_residual.eval(model, data, &mut terminal);
            out.cost += problem.terminal.value(&terminal);
        }
        out.states.push(data.state());
        out.ctrls.extend_from_slice(&u);
        data.control_step(model, &u, problem.substeps)?;
    }
    out.final_state = data.state();
    Ok(out)
}

/// iLQG's plan of `task` from its start state with the task's own iLQG settings (the
/// demonstration of `init = "plan"`, `"mpc"` and `"track"`), its error as a [`LearnError`].
pub(crate) fn plan_task<T: PlanningTask>(task: &T) -> Result<crate::task::Plan, LearnError> {
    let mut planned = task.clone();
    crate::task::plan(&mut planned, task.ilqg_settings(), 1.0).map_err(|source| LearnError::Plan {
        condition: task.condition(),
        source,
    })
}

/// The problem of `task`, as a [`LearnError`].
pub(crate) fn task_problem<T: PlanningTask>(
    task: &T,
) -> Result<Problem<'_, T::Running, T::Terminal>, LearnError> {
    task.problem().map_err(|e| LearnError::Plan {
        condition: task.condition(),
        source: crate::task::PlanError::Problem(e),
    })
}

/// GPS on `task`'s planning problem (its current condition and start state), seeded `seed`.
/// `progress` sees every iteration and may stop the run after it (`ControlFlow::Break`).
///
/// Errors: the settings'; a model with quaternion joints (no absolute linear form); the
/// simulator's, the dynamics fit's and the LQG step's, as [`LearnError`].
pub fn train<T: PlanningTask>(
    task: &T,
    settings: &GpsSettings,
    seed: u64,
    mut progress: impl FnMut(&GpsIteration) -> ControlFlow<()>,
) -> Result<GpsRun, LearnError> {
    use rand_distr::{Distribution, StandardNormal};
    settings.validate()?;
    // The planning stages (peg: hover above the opening, enter, reach the floor): each of
    // the earlier ones for `stage_iterations` iterations, the task's own cost after them.
    let stages = if settings.stage_iterations > 0 {
        task.stages().max(1)
    } else {
        1
    };
    let stage_tasks: Vec<T> = (0..stages)
        .map(|s| {
            let mut t = task.clone();
            if stages > 1 {
                t.set_stage(s);
            }
            t
        })
        .collect();
    let mut problems = stage_tasks
        .iter()
        .map(task_problem)
        .collect::<Result<Vec<_>, _>>()?;
    let stage_of = |iteration: usize| {
        if stages > 1 {
            (iteration / settings.stage_iterations).min(stages - 1)
        } else {
            0
        }
    };
    let model = task.model();
    let problem = &problems[0];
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
    let x0: Vec<f64> = {
        let s = &problem.initial_state;
        s.qpos
            .iter()
            .chain(&s.qvel)
            .chain(&s.act)
            .copied()
            .collect()
    };
    let mut controller = match settings.init {
        InitKind::Zero => GaussianController::initial(dx, du, steps, settings.init_var),
        InitKind::Lqr => lqg_kl::init_lqr(
            &x0,
            du,
            steps,
            &lqg_kl::InitLqrSettings {
                init_var: settings.init_var,
                stiffness: settings.init_stiffness,
                stiffness_vel: settings.init_stiffness_vel,
                final_weight: settings.init_final_weight,
                gains: (!settings.init_gains.is_empty()).then(|| settings.init_gains.clone()),
                dt: model.timestep() * problem.substeps as f64,
            },
        )?,
        InitKind::Pd => lqg_kl::init_pd(
            &x0,
            du,
            steps,
            settings.init_pd_gain,
            settings.init_pd_vel_mult,
            settings.init_var,
        )?,
        InitKind::Plan => {
            let plan = plan_task(task)?;
            if plan.controller.horizon != steps || plan.controller.nq != sizes.nq {
                return Err(LearnError::Setting(crate::settings::SettingError::new(
                    "gps.init",
                    "plan",
                    format!(
                        "a plan of {steps} steps over nq {} (the plan has {} over nq {})",
                        sizes.nq, plan.controller.horizon, plan.controller.nq
                    ),
                )));
            }
            let mut c = GaussianController::from_tvlg(&plan.controller)?;
            for cov in &mut c.cov {
                *cov = nalgebra::DMatrix::identity(du, du) * settings.init_var;
            }
            c
        }
        InitKind::Track => track::tracking_controller(
            task,
            track::TrackWeights {
                position: settings.init_stiffness,
                velocity: settings.init_stiffness_vel,
                final_weight: settings.init_final_weight,
            },
            settings.init_var,
        )?,
        InitKind::Mpc => {
            let demos = demo::mpc_demonstrations(
                task,
                settings.init_demos,
                settings.init_demo_noise,
                seed,
            )?;
            if demos.steps != steps || demos.dx != dx {
                return Err(lqg_kl::LqgKlError::Dimension(format!(
                    "demonstrations of {} steps over dx {}; {steps} over {dx} expected",
                    demos.steps, demos.dx
                ))
                .into());
            }
            demo::fit_controller(
                &demos,
                settings.init_window,
                settings.init_ridge,
                settings.init_var,
            )?
        }
    };
    // The plan's and the demonstrations' controllers already hold their controls.
    if !settings.init.from_demonstration() {
        for (t, bias) in controller.bias.iter_mut().enumerate() {
            for j in 0..du {
                bias[j] += problem
                    .initial_ctrls
                    .get(t * du + j)
                    .copied()
                    .unwrap_or(0.0);
            }
        }
    }
    let mut prior = if settings.prior {
        Some(DynamicsPrior::new(
            dx,
            du,
            steps,
            settings.gmm,
            crate::seeds::derive(seed, crate::seeds::Stream::Init, 1),
        )?)
    } else {
        None
    };
    let fd = FdSettings {
        eps: settings.fd_eps,
        ..FdSettings::default()
    };
    let mut data = Data::new(model)?;
    let ranges = model.ctrl_ranges();
    let mut step_mult = 1.0;
    let mut eta = 1.0;
    // The last iteration's fit, and its cost and controller when it stepped (the step-size
    // rule checks that step's prediction).
    let mut last_fit: Option<dynamics::LinearGaussianDynamics> = None;
    let mut previous: Option<(lqg_kl::QuadraticCost, GaussianController)> = None;
    let mut history = Vec::new();
    let mut stopped = false;
    let mut previous_stage = 0;
    let (mut failed_steps, mut failure) = (0, None);
    for iteration in 0..settings.iterations {
        let started = std::time::Instant::now();
        let stage = stage_of(iteration);
        let problem = &mut problems[stage];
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
            let sample = rollout(problem, &mut data, |t, x, _| {
                controller
                    .act_with(t, x, &noise[t * du..(t + 1) * du], &factors)
                    .map_err(LearnError::from)
            })?;
            total_cost += sample.cost;
            for state in &sample.states {
                xs.extend(state.qpos.iter().chain(&state.qvel).chain(&state.act));
            }
            us.extend_from_slice(&sample.ctrls);
            states.push(sample.states);
            ctrls.push(sample.ctrls);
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
        let mut cost = quadratize_samples(problem, fd, &states, &ctrls)?;
        let penalized = lqg_kl::add_limit_penalty(
            &mut cost,
            &controller,
            &fitted,
            &ranges,
            settings.limit_penalty,
        )?;
        // 4. Step size.
        let mut step_error = None;
        let mut improvement = None;
        // (Not across a change of stage: the two costs differ.)
        if let (Some(old_fit), Some((old_cost, old_controller)), true) =
            (&last_fit, &previous, stage == previous_stage)
        {
            let before = expected_cost(old_controller, old_fit, old_cost);
            let predicted = before - expected_cost(&controller, old_fit, old_cost);
            let actual = before - expected_cost(&controller, &fitted, &cost);
            improvement = Some((predicted, actual));
            step_mult = lqg_kl::step_multiplier(
                step_mult,
                predicted,
                actual,
                settings.min_step_mult,
                settings.max_step_mult,
            );
        }
        // 5. The LQG-KL step (a failed one keeps the controller and samples again with half
        // the step).
        let (outcome, failed) = step_or_keep(
            &fitted,
            &cost,
            &controller,
            &LqgKlSettings {
                kl_target: settings.kl_step * step_mult * steps as f64,
                eta_initial: eta,
                ..LqgKlSettings::default()
            },
        )?;
        match failed {
            None => failed_steps = 0,
            Some(e) => {
                failed_steps += 1;
                step_error = Some(e.to_string());
                if failed_steps >= settings.max_failed_steps {
                    failure = Some(e);
                }
            }
        }
        eta = outcome.eta;
        // The updated controller without noise.
        let zeros = vec![0.0; du];
        let factors = outcome.controller.noise_factors()?;
        let noise_free = rollout(problem, &mut data, |t, x, _| {
            outcome
                .controller
                .act_with(t, x, &zeros, &factors)
                .map_err(LearnError::from)
        })?;
        let final_state = &noise_free.final_state;
        let report = GpsIteration {
            iteration,
            stage,
            samples: (iteration + 1) * n,
            predicted_improvement: improvement.map(|(p, _)| p),
            actual_improvement: improvement.map(|(_, a)| a),
            expected_cost_after: expected_cost(&outcome.controller, &fitted, &cost),
            expected_cost_before: expected_cost(&controller, &fitted, &cost),
            mean_cost: total_cost / n as f64,
            kl: outcome.kl,
            eta,
            step_mult,
            converged: outcome.status == LqgKlStatus::Converged,
            step_error: step_error.clone(),
            limit_penalized: penalized,
            rollout_cost: noise_free.cost,
            distance: task.target_distance(final_state),
            success: task.success(final_state),
            measures: task
                .measures(final_state)
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
            seconds: started.elapsed().as_secs_f64(),
        };
        previous_stage = stage;
        let flow = progress(&report);
        history.push(report);
        last_fit = Some(fitted);
        if step_error.is_some() {
            // No step was taken, so there is no prediction to check next time.
            step_mult = (0.5 * step_mult).max(settings.min_step_mult);
            previous = None;
        } else {
            previous = Some((cost, controller));
            controller = outcome.controller;
        }
        if failure.is_some() {
            break;
        }
        if flow.is_break() {
            stopped = iteration + 1 < settings.iterations;
            break;
        }
    }
    Ok(GpsRun {
        controller,
        dynamics: last_fit,
        history,
        stopped,
        failure,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    fn problem(hessian_scale: f64) -> (dynamics::LinearGaussianDynamics, lqg_kl::QuadraticCost) {
        let steps = 5;
        let f = DMatrix::from_row_slice(1, 2, &[1.0, 0.1]);
        let d = dynamics::LinearGaussianDynamics::time_invariant(
            &f,
            &(DMatrix::identity(1, 1) * 1e-4),
            DVector::from_element(1, 1.0),
            DMatrix::identity(1, 1) * 1e-2,
            steps,
        );
        let c = lqg_kl::QuadraticCost {
            hessian: vec![DMatrix::identity(2, 2) * hessian_scale; steps],
            gradient: vec![DVector::zeros(2); steps],
            constant: vec![0.0; steps],
        };
        (d, c)
    }

    #[test]
    fn a_step_that_fails_at_every_eta_keeps_the_controller_and_names_the_error() {
        let reference = GaussianController::initial(1, 1, 5, 0.5);
        let settings = LqgKlSettings {
            kl_target: 1.0,
            ..LqgKlSettings::default()
        };
        // A finite problem steps.
        let (d, c) = problem(1.0);
        let (out, failed) = step_or_keep(&d, &c, &reference, &settings).unwrap();
        assert!(failed.is_none());
        assert!(out.kl > 0.5, "KL {}", out.kl);
        assert_ne!(out.controller, reference);
        // An infinite cost curvature breaks Q_uu at every η: the reference is kept.
        let (d, c) = problem(f64::INFINITY);
        let (out, failed) = step_or_keep(&d, &c, &reference, &settings).unwrap();
        assert!(
            matches!(failed, Some(lqg_kl::LqgKlError::Diverged { .. })),
            "{failed:?}"
        );
        assert_eq!(out.controller, reference);
        assert_eq!(out.kl, 0.0);
        // Other errors stay errors.
        let mut short = c.clone();
        short.hessian.pop();
        assert!(matches!(
            step_or_keep(&d, &short, &reference, &settings),
            Err(lqg_kl::LqgKlError::Dimension(_))
        ));
    }

    #[test]
    fn init_names_are_the_config_files() {
        for kind in [
            InitKind::Zero,
            InitKind::Lqr,
            InitKind::Pd,
            InitKind::Plan,
            InitKind::Mpc,
            InitKind::Track,
        ] {
            assert_eq!(serde_json::to_value(kind).unwrap(), kind.name());
        }
    }

    #[test]
    fn max_failed_steps_is_validated() {
        let bad = GpsSettings {
            max_failed_steps: 0,
            ..GpsSettings::default()
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("gps.max_failed_steps"), "{e}");
    }
}

//! Guided policy search with unknown dynamics, trajectory-centric (the linear-Gaussian
//! controller is the result): Levine & Abbeel, NIPS 2014. Per iteration, on one condition of
//! a planning task:
//!
//! 1. sample N trajectories with the controller (a [`LinearGaussianPolicy`] on [`Sampler`]:
//!    the one runner, in parallel), exploration noise smoothed in time (`tvlg::smooth_noise`,
//!    σ in steps), the controls recorded as commanded (the simulator clamps them);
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
pub mod init;
pub mod mdgps;
mod rollout;
mod settings;

pub use init::{demo, track};
pub use rollout::{OpenLoop, Rollout, Sampler};
pub use settings::{GpsSettings, InitKind};

use crate::control::dynamics::{self, DynamicsPrior, Samples};
use crate::control::lqg_kl::{self, LqgKlSettings, LqgKlStatus, expected_cost, quadratize_samples};
use crate::control::tvlg::LinearGaussianController;
use crate::env::EpisodeOptions;
use crate::learn::experts::{ExplorationNoise, LinearGaussianPolicy};
use std::ops::ControlFlow;

use crate::control::problem::Problem;
use crate::sim::State;
use crate::sim::linearize::FdSettings;
use crate::task::PlanningTask;

use super::LearnError;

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
    /// Where they went.
    pub timing: GpsTiming,
}

/// Where an iteration's seconds went (wall time of each phase).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct GpsTiming {
    /// Drawing the samples (in parallel on the runner).
    pub sampling: f64,
    /// Updating the prior and fitting the dynamics.
    pub fit: f64,
    /// Quadratizing the cost at the samples (in parallel) and the limit penalty.
    pub cost: f64,
    /// The step-size rule and the LQG-KL step's dual search.
    pub step: f64,
    /// The updated controller's noise-free rollout.
    pub rollout: f64,
}

/// The result of [`train`].
#[derive(Debug, Clone)]
pub struct GpsRun {
    /// The last controller (affine form).
    pub controller: LinearGaussianController,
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
    reference: &LinearGaussianController,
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

/// One iteration's quadratic cost: the task's cost quadratized at the samples (`plain`), and
/// the same with the actuator-limit penalty at the sampling controller's active set
/// (`penalized`, what the LQG step minimizes).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub(crate) struct IterationCost {
    pub(crate) plain: lqg_kl::QuadraticCost,
    pub(crate) penalized: lqg_kl::QuadraticCost,
    /// (Step, actuator) pairs the penalty covers.
    pub(crate) penalized_pairs: usize,
}

impl IterationCost {
    /// `plain` with the limit penalty of `weight` where `controller`'s mean action under
    /// `fitted` leaves `ranges`.
    ///
    /// Errors: [`lqg_kl::add_limit_penalty`]'s.
    pub(crate) fn new(
        plain: lqg_kl::QuadraticCost,
        controller: &LinearGaussianController,
        fitted: &dynamics::LinearGaussianDynamics,
        ranges: &[Option<(f64, f64)>],
        weight: f64,
    ) -> Result<IterationCost, lqg_kl::LqgKlError> {
        let mut penalized = plain.clone();
        let penalized_pairs =
            lqg_kl::add_limit_penalty(&mut penalized, controller, fitted, ranges, weight)?;
        Ok(IterationCost {
            plain,
            penalized,
            penalized_pairs,
        })
    }
}

/// The step-size rule's (predicted, actual) improvements, Laplace estimates on the task's own
/// cost (`plain`: the limit penalty is left out, because its active set is each iteration's
/// own, and two penalties would make the two estimates measure different objectives):
/// `before = Ĵ_old(baseline)`, `predicted = before − Ĵ_old(stepped)`,
/// `actual = before − Ĵ_new(now)`. Trajectory GPS: baseline = the previous controller,
/// stepped = now = the controller its step made; MDGPS: baseline = the previous
/// linearization of the network, stepped = the controller, now = the new linearization.
///
/// Errors: [`lqg_kl::expected_cost`]'s.
pub(crate) fn improvements(
    old: (&dynamics::LinearGaussianDynamics, &IterationCost),
    baseline: &LinearGaussianController,
    stepped: &LinearGaussianController,
    new: (&dynamics::LinearGaussianDynamics, &IterationCost),
    now: &LinearGaussianController,
) -> Result<(f64, f64), lqg_kl::LqgKlError> {
    let before = expected_cost(baseline, old.0, &old.1.plain)?;
    let predicted = before - expected_cost(stepped, old.0, &old.1.plain)?;
    let actual = before - expected_cost(now, new.0, &new.1.plain)?;
    Ok((predicted, actual))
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
    let mut sampler = Sampler::new(task, 0)?;
    let mut controller = init::initial_controller(task, settings, seed, &mut sampler)?;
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
    let ranges = model.ctrl_ranges();
    let mut step_mult = 1.0;
    let mut eta = 1.0;
    // The last iteration's fit, and its cost and controller when it stepped (the step-size
    // rule checks that step's prediction).
    let mut last_fit: Option<dynamics::LinearGaussianDynamics> = None;
    let mut previous: Option<(IterationCost, LinearGaussianController)> = None;
    let mut history = Vec::new();
    let mut stopped = false;
    let mut previous_stage = 0;
    let (mut failed_steps, mut failure) = (0, None);
    for iteration in 0..settings.iterations {
        let started = std::time::Instant::now();
        let stage = stage_of(iteration);
        let problem = &mut problems[stage];
        // 1. Samples: episodes iteration·n … of the run, each drawing its smoothed noise
        // from its index (the same numbers on any thread count).
        let n = settings.samples;
        let noise = ExplorationNoise::Smoothed {
            seed,
            sigma: settings.smoothing,
        };
        let mut timing = GpsTiming::default();
        let mut phase = std::time::Instant::now();
        let mut lap = |t: &mut f64| {
            *t = phase.elapsed().as_secs_f64();
            phase = std::time::Instant::now();
        };
        let drawn = sampler.run(
            problem,
            seed,
            EpisodeOptions::new(n).starting_at(iteration * n).sampled(),
            |_| LinearGaussianPolicy::new(&controller, model, noise),
        )?;
        let (mut xs, mut us) = (Vec::new(), Vec::new());
        let (mut states, mut ctrls): (Vec<Vec<State>>, Vec<Vec<f64>>) = (Vec::new(), Vec::new());
        let mut total_cost = 0.0;
        for (sample, _) in drawn {
            total_cost += sample.cost;
            for state in &sample.states {
                xs.extend(state.stacked());
            }
            us.extend_from_slice(&sample.ctrls);
            states.push(sample.states);
            ctrls.push(sample.ctrls);
        }
        lap(&mut timing.sampling);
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
        lap(&mut timing.fit);
        // 3. Cost.
        let cost = IterationCost::new(
            quadratize_samples(problem, fd, &states, &ctrls)?,
            &controller,
            &fitted,
            &ranges,
            settings.limit_penalty,
        )?;
        let penalized = cost.penalized_pairs;
        lap(&mut timing.cost);
        // 4. Step size.
        let mut step_error = None;
        let mut improvement = None;
        // (Not across a change of stage: the two costs differ.)
        if let (Some(old_fit), Some((old_cost, old_controller)), true) =
            (&last_fit, &previous, stage == previous_stage)
        {
            let (predicted, actual) = improvements(
                (old_fit, old_cost),
                old_controller,
                &controller,
                (&fitted, &cost),
                &controller,
            )?;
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
            &cost.penalized,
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
        lap(&mut timing.step);
        // The updated controller without noise.
        let (noise_free, _) = sampler
            .run(problem, seed, EpisodeOptions::new(1), |_| {
                LinearGaussianPolicy::new(&outcome.controller, model, noise)
            })?
            .pop()
            .expect("one episode");
        lap(&mut timing.rollout);
        let final_state = &noise_free.final_state;
        let report = GpsIteration {
            iteration,
            stage,
            samples: (iteration + 1) * n,
            predicted_improvement: improvement.map(|(p, _)| p),
            actual_improvement: improvement.map(|(_, a)| a),
            expected_cost_after: expected_cost(&outcome.controller, &fitted, &cost.penalized)?,
            expected_cost_before: expected_cost(&controller, &fitted, &cost.penalized)?,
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
            timing,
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
        let reference =
            LinearGaussianController::zero(&crate::control::tvlg::Shape::unbounded(1, 1), 5, 0.5);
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
    fn the_step_size_rule_measures_both_improvements_on_the_task_cost_alone() {
        // The limit penalty's active set is each iteration's own: with it inside the Laplace
        // estimates, the predicted improvement (under the old penalty) and the actual one
        // (under the new) measured different objectives.
        let (d, _) = problem(1.0);
        let shape = crate::control::tvlg::Shape::unbounded(1, 1);
        let affine = |gain: f64, bias: f64| {
            LinearGaussianController::affine(
                &shape,
                &vec![DMatrix::from_element(1, 1, gain); 5],
                &vec![DVector::from_element(1, bias); 5],
                &vec![DMatrix::identity(1, 1) * 0.1; 5],
            )
            .unwrap()
        };
        let (old, new) = (affine(0.0, 0.0), affine(-0.5, 2.0));
        let plain = lqg_kl::QuadraticCost {
            hessian: vec![DMatrix::identity(2, 2); 5],
            gradient: vec![DVector::zeros(2); 5],
            constant: vec![0.0; 5],
        };
        let ranges = [Some((-1.0, 1.0))];
        let with = |weight: f64, c: &LinearGaussianController| {
            IterationCost::new(plain.clone(), c, &d, &ranges, weight).unwrap()
        };
        // The old controller stays in range, the new one leaves it: the active sets differ.
        assert_eq!(with(100.0, &old).penalized_pairs, 0);
        assert!(with(100.0, &new).penalized_pairs > 0);
        let a = improvements(
            (&d, &with(0.0, &old)),
            &old,
            &new,
            (&d, &with(0.0, &new)),
            &new,
        )
        .unwrap();
        let b = improvements(
            (&d, &with(100.0, &old)),
            &old,
            &new,
            (&d, &with(100.0, &new)),
            &new,
        )
        .unwrap();
        assert_eq!(a, b);
        // Under the same fit, both are the same number.
        assert_eq!(a.0, a.1);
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

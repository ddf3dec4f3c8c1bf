//! Guided policy search's policy half, in the mirror-descent form (MDGPS; Montgomery & Levine,
//! NIPS 2016; cbfinn/gps's `AlgorithmMDGPS`): one neural-network policy taught by a local
//! linear-Gaussian controller per condition (facts: ../shared/specs/gps_plato.md §3.8, §4.1 –
//! §4.4, §9.5). Per iteration:
//!
//! 1. sample N trajectories of every training condition with its controller (off-policy:
//!    [`LinearGaussianPolicy`] on the condition's [`Sampler`], smoothed exploration noise),
//!    or with `on_policy` from the second iteration with the network (its Gaussian noise);
//! 2. fit each condition's dynamics under **one** GMM prior shared by every condition
//!    (its window: `gps.gmm.max_trajectories` per condition), quadratize its cost around its
//!    samples, penalize its controller's actions beyond the actuator ranges;
//! 3. iteration 0 only: the S-step on the starting controllers (the network catches up);
//! 4. linearize the network per condition ([`linearize_policy`]: π̄_m, with its own mixture
//!    prior over [x; μ_θ(o)]);
//! 5. from the second iteration, the shared step multiplier from the predicted and actual
//!    improvements averaged over the conditions (Laplace estimates):
//!    `I_pred = Ĵ_prev(π̄_prev) − Ĵ_prev(p)`, `I_act = Ĵ_prev(π̄_prev) − Ĵ_cur(π̄_cur)` (p the
//!    controller the last C-step made, which drew this iteration's samples);
//! 6. the C-step: per condition, the LQG-KL step toward π̄_m (not toward the previous
//!    controller) with ε = kl_step · multiplier · T;
//! 7. the S-step ([`s_step`]) on every sample's observation with the new controllers' mean
//!    actions as targets, weighted by their precisions;
//! 8. the network alone evaluated on the training conditions and on the held-out positions
//!    (`mdgps.heldout`), `eval_episodes` each under the task's reset noise.
//!
//! `on_policy` samples the network instead of the controllers from the second iteration.
//! [`compare`] races the network against BC, DAgger and NPG. A run saves its state after
//! every iteration and resumes from it (`state`). Not yet: BADMM.

pub mod compare;
mod linearize;
mod settings;
mod sstep;
mod state;

pub use compare::{MdgpsCompareSettings, MdgpsComparison, Teacher, compare};
pub use linearize::linearize_policy;
pub use settings::{MdgpsSettings, StepRule};
pub use sstep::{SStepData, SStepReport, s_step, set_normalization};

use std::ops::ControlFlow;

use rand::SeedableRng;

use super::{GpsSettings, IterationCost, Sampler, improvements, init, step_or_keep, task_problem};
use crate::control::dynamics::{self, DynamicsPrior, MixturePrior, Samples};
use crate::control::lqg_kl::{self, LqgKlSettings, LqgKlStatus, expected_cost, quadratize_samples};
use crate::control::tvlg::LinearGaussianController;
use crate::env::{EpisodeOptions, Evaluation, VecEnv};
use crate::learn::LearnError;
use crate::learn::evaluate::evaluate;
use crate::learn::experts::{ExplorationNoise, LinearGaussianPolicy};
use crate::learn::policy::NeuralPolicy;
use crate::nn::{BcLoss, BcTrainer, GaussianPolicy, PolicyWorkspace};
use crate::seeds::{self, Stream};
use crate::sim::linearize::FdSettings;
use crate::task::{AtParams, PlanningTask, Task};

/// One condition's figures in an iteration.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConditionFigures {
    /// The condition.
    pub condition: usize,
    /// The mean planning cost of its samples.
    pub mean_cost: f64,
    /// The expected cost of its new controller under its fit (the C-step's prediction).
    pub expected_cost: f64,
    /// The expected cost of the network's linearization under its fit.
    pub policy_expected_cost: f64,
    /// The largest closed-loop spectral radius over the steps (max_t of the largest |λ| of
    /// F_x + F_u K_t under its fit) of the new controller, and of the network's
    /// linearization: above 1 the Laplace estimates grow along the horizon.
    pub closed_loop_radius: f64,
    /// See `closed_loop_radius`.
    pub policy_closed_loop_radius: f64,
    /// Σ_t ln ρ_t of the linearization's closed loop (ρ_t its spectral radius at step t): above
    /// 0 the fitted closed loop expands on balance over the horizon, and its Laplace estimate
    /// with it (e^{2 Σ ln ρ} bounds the growth of a quadratic cost's mode).
    pub policy_log_growth: f64,
    /// The KL of the new controller from the linearization (nats, summed over steps).
    pub kl: f64,
    /// The final η of its dual search.
    pub eta: f64,
    /// Whether the dual search met its KL target.
    pub converged: bool,
    /// The C-step's error when it failed (the linearization was kept); none when it stepped.
    pub step_error: Option<String>,
}

/// One iteration's figures (a row of the `mdgps` run's `metrics.jsonl`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MdgpsIteration {
    /// The iteration (0-based).
    pub iteration: usize,
    /// Trajectories simulated for training so far (samples of every condition; the
    /// evaluations are not counted).
    pub samples: usize,
    /// The step multiplier used.
    pub step_mult: f64,
    /// The improvements behind it (mean over the conditions; none on the first iteration).
    pub predicted_improvement: Option<f64>,
    /// See `predicted_improvement`.
    pub actual_improvement: Option<f64>,
    /// Per condition.
    pub conditions: Vec<ConditionFigures>,
    /// The catch-up S-step of iteration 0 (on the starting controllers).
    pub catch_up: Option<SStepReport>,
    /// The S-step.
    pub sstep: SStepReport,
    /// The network alone on the training conditions.
    pub train: Evaluation,
    /// The network alone on the held-out positions (none without any).
    pub heldout: Option<Evaluation>,
    /// Seconds this iteration took.
    pub seconds: f64,
}

/// A training condition's final distance to its target ([`PlanningTask::target_distance`],
/// m; none for a task without one) after the noise-free episode of its last controller and of
/// the network, from the condition's start state.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FinalDistance {
    /// The condition.
    pub condition: usize,
    /// Its controller's.
    pub controller: Option<f64>,
    /// The network's.
    pub network: Option<f64>,
}

/// The result of [`train`].
#[derive(Debug, Clone)]
pub struct MdgpsRun {
    /// The network.
    pub policy: GaussianPolicy<f32>,
    /// The last controller of each training condition (affine form).
    pub controllers: Vec<LinearGaussianController>,
    /// Per-iteration figures.
    pub history: Vec<MdgpsIteration>,
    /// The final distance to the target of each training condition's last controller and of
    /// the network, each acting on its mean from the condition's start state.
    pub final_distances: Vec<FinalDistance>,
    /// Iterations loaded from the state directory (0 for a fresh run).
    pub resumed_iterations: usize,
    /// Whether `progress` stopped the run early.
    pub stopped: bool,
}

/// One training condition's state across iterations.
struct Condition<T: PlanningTask> {
    sampler: Sampler<T>,
    controller: LinearGaussianController,
    eta: f64,
    policy_prior: MixturePrior,
    /// The last iteration's fit, cost and linearization (the step-size rule checks them).
    previous: Option<(
        dynamics::LinearGaussianDynamics,
        IterationCost,
        LinearGaussianController,
    )>,
}

/// MDGPS on the training conditions of `task` (every condition it has, or the positions of
/// `settings.conditions`), seeded `seed`: the sampling, the fit, the cost and the starting
/// controllers from `gps`, the rest from `settings`. `progress` sees the figures of every
/// iteration so far after each one and may stop the run then.
///
/// With `state_dir`, the run's state is saved there after every iteration ([`state`]'s
/// files), and a run started on a directory holding a saved state of the same task, seed and
/// settings (`iterations` aside: a run may be resumed to go further) continues after its last
/// complete iteration with the numbers an uninterrupted run gives.
///
/// Errors: the settings'; a model with quaternion joints; a training or held-out position
/// the task refuses; [`LearnError::ResumeMismatch`] for a saved state of another run and
/// [`LearnError::Corrupt`] for an unreadable one; the simulator's, the fits', the LQG step's
/// and the network's, as [`LearnError`].
pub fn train<T: PlanningTask>(
    task: &T,
    gps: &GpsSettings,
    settings: &MdgpsSettings,
    seed: u64,
    state_dir: Option<&std::path::Path>,
    mut progress: impl FnMut(&[MdgpsIteration]) -> ControlFlow<()>,
) -> Result<MdgpsRun, LearnError> {
    gps.validate()?;
    settings.check()?;
    let model = task.model();
    let sizes = model.sizes();
    if sizes.nq != sizes.nv {
        return Err(lqg_kl::LqgKlError::Dimension(format!(
            "MDGPS's linear-Gaussian models need nq = nv (no free or ball joints); {} has nq \
             {} and nv {}",
            task.name(),
            sizes.nq,
            sizes.nv
        ))
        .into());
    }
    let (dx, du) = (sizes.nx(), sizes.nu);
    let own_conditions = settings.conditions.is_empty();
    let m_count = if own_conditions {
        Task::conditions(task).max(1)
    } else {
        settings.conditions.len()
    };
    let tasks: Vec<T> = (0..m_count)
        .map(|m| {
            let mut t = task.clone();
            if own_conditions {
                t.set_condition(m)?;
            } else {
                t.set_condition(0)?;
                t.set_params(&settings.conditions[m])?;
            }
            Ok(t)
        })
        .collect::<Result<_, LearnError>>()?;
    let problems = tasks
        .iter()
        .map(task_problem)
        .collect::<Result<Vec<_>, _>>()?;
    let steps = problems[0].horizon;
    let mut conditions = Vec::with_capacity(m_count);
    for (m, t) in tasks.iter().enumerate() {
        let mut sampler = if settings.sample_reset_noise {
            Sampler::keeping_reset_noise(t, 0)?
        } else {
            Sampler::new(t, 0)?
        };
        let controller = init::initial_controller(t, gps, seed, &mut sampler)?;
        conditions.push(Condition {
            sampler,
            controller,
            eta: 1.0,
            policy_prior: MixturePrior::new(
                settings.policy_prior,
                seeds::derive(seed, Stream::Init, 100 + m as u64),
            )?,
            previous: None,
        });
    }
    let shape = conditions[0].controller.shape();
    let mut prior = if gps.prior {
        let mut shared = gps.gmm;
        shared.max_trajectories = gps.gmm.max_trajectories.saturating_mul(m_count);
        Some(DynamicsPrior::new(
            dx,
            du,
            steps,
            shared,
            seeds::derive(seed, Stream::Init, 1),
        )?)
    } else {
        None
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seeds::derive(seed, Stream::Init, 2));
    let mut policy = GaussianPolicy::<f32>::new(
        task.obs_dim(),
        du,
        &settings.hidden,
        settings.activation,
        0.5 * settings.init_policy_var.ln(),
        &mut rng,
    )?;
    policy.log_std_min = -20.0;
    let mut trainer = BcTrainer::new(&policy, BcLoss::Mse, settings.adam)?;
    let mut ws = PolicyWorkspace::default();
    let fd = FdSettings {
        eps: gps.fd_eps,
        ..FdSettings::default()
    };
    let ranges = model.ctrl_ranges();
    let noise = ExplorationNoise::Smoothed {
        seed,
        sigma: gps.smoothing,
    };
    let mut train_envs = if own_conditions {
        EvalEnvs::Own(VecEnv::new(task, rayon::current_num_threads())?)
    } else {
        let at = AtParams::new(task.clone(), settings.conditions.clone())?;
        EvalEnvs::At(VecEnv::new(&at, rayon::current_num_threads())?)
    };
    let mut heldout_envs = if settings.heldout.is_empty() {
        None
    } else {
        let at = AtParams::new(task.clone(), settings.heldout.clone())?;
        Some(VecEnv::new(&at, rayon::current_num_threads())?)
    };
    let n = gps.samples;
    let mut step_mult = 1.0;
    // The last `replay_iterations` iterations' samples, oldest first.
    let mut replay: std::collections::VecDeque<Vec<Pool>> = std::collections::VecDeque::new();
    let mut history = Vec::new();
    let identity = state::Identity {
        task: task.name().to_string(),
        seed,
        gps: gps.clone(),
        settings: MdgpsSettings {
            iterations: 0,
            ..settings.clone()
        },
    };
    if let Some(dir) = state_dir {
        if let Some((saved, saved_policy)) = state::load(dir, &identity, m_count, &mut trainer)? {
            for (c, s) in conditions.iter_mut().zip(saved.conditions) {
                c.controller = s.controller;
                c.eta = s.eta;
                c.policy_prior = s.policy_prior;
                c.previous = s.previous;
            }
            prior = saved.prior;
            step_mult = saved.step_mult;
            replay = saved.replay;
            history = saved.history;
            policy = saved_policy;
        }
    }
    let resumed_iterations = history.len();
    let mut stopped = false;
    for iteration in resumed_iterations..settings.iterations {
        let started = std::time::Instant::now();
        // 1. Samples of every condition.
        let mut drawn = Vec::with_capacity(m_count);
        for (m, c) in conditions.iter_mut().enumerate() {
            let controller = &c.controller;
            let options = EpisodeOptions::new(n)
                .starting_at((iteration * m_count + m) * n)
                .sampled();
            let rollouts = if settings.on_policy && iteration > 0 {
                let actor = NeuralPolicy::new(policy.clone());
                c.sampler
                    .run(&problems[m], seed, options, |_| Ok(actor.clone()))?
            } else {
                c.sampler.run(&problems[m], seed, options, |_| {
                    LinearGaussianPolicy::new(controller, model, noise)
                })?
            };
            drawn.push(rollouts.into_iter().map(|(r, _)| r).collect::<Vec<_>>());
        }
        // 2. The shared prior over every condition's samples, then each condition's fit and
        // cost.
        let flat: Vec<(Vec<f64>, Vec<f64>)> = drawn
            .iter()
            .map(|rollouts| {
                let mut xs = Vec::with_capacity(n * steps * dx);
                let mut us = Vec::with_capacity(n * steps * du);
                for r in rollouts {
                    for s in &r.states {
                        xs.extend(s.stacked());
                    }
                    us.extend_from_slice(&r.ctrls);
                }
                (xs, us)
            })
            .collect();
        let pools: Vec<Pool> = (0..m_count)
            .map(|m| Pool {
                obs: drawn[m]
                    .iter()
                    .flat_map(|r| r.observations.iter().copied())
                    .collect(),
                x: flat[m].0.clone(),
            })
            .collect();
        let samples_of = |m: usize| Samples {
            dx,
            du,
            steps,
            x: &flat[m].0,
            u: &flat[m].1,
        };
        if let Some(p) = prior.as_mut() {
            for m in 0..m_count {
                p.update(&samples_of(m))?;
            }
        }
        let mut fits = Vec::with_capacity(m_count);
        let mut costs = Vec::with_capacity(m_count);
        let mut mean_costs = Vec::with_capacity(m_count);
        for (m, c) in conditions.iter().enumerate() {
            let fitted = dynamics::fit(&samples_of(m), prior.as_ref(), &gps.fit)?;
            let states: Vec<_> = drawn[m].iter().map(|r| r.states.clone()).collect();
            let ctrls: Vec<_> = drawn[m].iter().map(|r| r.ctrls.clone()).collect();
            let cost = IterationCost::new(
                quadratize_samples(&problems[m], fd, &states, &ctrls)?,
                &c.controller,
                &fitted,
                &ranges,
                gps.limit_penalty,
            )?;
            mean_costs.push(drawn[m].iter().map(|r| r.cost).sum::<f64>() / n as f64);
            fits.push(fitted);
            costs.push(cost);
        }
        // 3. Iteration 0: the network catches up with the starting controllers.
        let catch_up = if iteration == 0 {
            let targets: Vec<&LinearGaussianController> =
                conditions.iter().map(|c| &c.controller).collect();
            let pooled: Vec<Vec<&Pool>> = pools.iter().map(|p| vec![p]).collect();
            let data = sstep_data(&pooled, &targets)?;
            set_normalization(&mut policy, &data, settings.obs_scale_floor)?;
            Some(run_sstep(
                &mut policy,
                &mut trainer,
                &data,
                settings,
                seed,
                2 * iteration,
            )?)
        } else {
            None
        };
        // 4. The network's linearization per condition.
        let policy_var: Vec<f64> = policy
            .log_std()
            .iter()
            .map(|l| (2.0 * f64::from(*l)).exp())
            .collect();
        let mut linearizations = Vec::with_capacity(m_count);
        for (m, c) in conditions.iter_mut().enumerate() {
            let mut mu = Vec::with_capacity(n * steps * du);
            let mut action = vec![0.0; du];
            let od = task.obs_dim();
            for r in &drawn[m] {
                for o in r.observations.chunks_exact(od) {
                    policy.act(o, &mut action, &mut ws)?;
                    mu.extend_from_slice(&action);
                }
            }
            let lin = linearize_policy(
                &Samples {
                    dx,
                    du,
                    steps,
                    x: &flat[m].0,
                    u: &mu,
                },
                &policy_var,
                Some(&mut c.policy_prior),
                settings.policy_ridge,
                &shape,
            )?;
            linearizations.push(lin);
        }
        // 5. The shared step size.
        let mut improvement = None;
        if conditions.iter().all(|c| c.previous.is_some()) {
            let (mut predicted, mut actual) = (0.0, 0.0);
            for (m, c) in conditions.iter().enumerate() {
                let (old_fit, old_cost, old_lin) = c.previous.as_ref().expect("checked");
                let (p, a) = match settings.step_rule {
                    StepRule::Laplace => improvements(
                        (old_fit, old_cost),
                        old_lin,
                        &c.controller,
                        (&fits[m], &costs[m]),
                        &linearizations[m],
                    )?,
                    StepRule::Mc => {
                        let before = history
                            .last()
                            .map(|h: &MdgpsIteration| h.conditions[m].mean_cost)
                            .expect("a previous iteration");
                        let stepped = expected_cost(&c.controller, old_fit, &old_cost.plain)?;
                        (before - stepped, before - mean_costs[m])
                    }
                };
                predicted += p;
                actual += a;
            }
            let (predicted, actual) = (predicted / m_count as f64, actual / m_count as f64);
            improvement = Some((predicted, actual));
            step_mult = lqg_kl::step_multiplier(
                step_mult,
                predicted,
                actual,
                settings.min_step_mult,
                settings.max_step_mult,
            );
        }
        // 6. The C-step toward the network's linearization.
        let mut figures = Vec::with_capacity(m_count);
        for (m, c) in conditions.iter_mut().enumerate() {
            let (outcome, failed) = step_or_keep(
                &fits[m],
                &costs[m].penalized,
                &linearizations[m],
                &LqgKlSettings {
                    kl_target: settings.kl_step * step_mult * steps as f64,
                    eta_initial: c.eta,
                    ..LqgKlSettings::default()
                },
            )?;
            c.eta = outcome.eta;
            figures.push(ConditionFigures {
                condition: m,
                mean_cost: mean_costs[m],
                expected_cost: expected_cost(&outcome.controller, &fits[m], &costs[m].plain)?,
                policy_expected_cost: expected_cost(&linearizations[m], &fits[m], &costs[m].plain)?,
                closed_loop_radius: max_radius(&outcome.controller, &fits[m])?,
                policy_closed_loop_radius: max_radius(&linearizations[m], &fits[m])?,
                policy_log_growth: lqg_kl::closed_loop_radius(&linearizations[m], &fits[m])?
                    .iter()
                    .map(|r| r.max(1e-300).ln())
                    .sum(),
                kl: outcome.kl,
                eta: outcome.eta,
                converged: outcome.status == LqgKlStatus::Converged,
                step_error: failed.map(|e| e.to_string()),
            });
            c.controller = outcome.controller;
        }
        // 7. The S-step on the new controllers.
        let targets: Vec<&LinearGaussianController> =
            conditions.iter().map(|c| &c.controller).collect();
        // This iteration's samples, then the replayed ones (newest first).
        let pooled: Vec<Vec<&Pool>> = (0..m_count)
            .map(|m| {
                std::iter::once(&pools[m])
                    .chain(replay.iter().rev().map(|past| &past[m]))
                    .collect()
            })
            .collect();
        let data = sstep_data(&pooled, &targets)?;
        let sstep = run_sstep(
            &mut policy,
            &mut trainer,
            &data,
            settings,
            seed,
            2 * iteration + 1,
        )?;
        if settings.replay_iterations > 0 {
            replay.push_back(pools.clone());
            if replay.len() > settings.replay_iterations {
                replay.pop_front();
            }
        }
        for (m, c) in conditions.iter_mut().enumerate() {
            c.previous = Some((fits[m].clone(), costs[m].clone(), linearizations[m].clone()));
        }
        // 8. The network alone.
        let actor = NeuralPolicy::new(policy.clone());
        let train_eval = train_envs.evaluate(&actor, settings.eval_episodes * m_count, seed)?;
        let heldout = match heldout_envs.as_mut() {
            Some(envs) => Some(evaluate(
                envs,
                &actor,
                settings.eval_episodes * settings.heldout.len(),
                seed,
            )?),
            None => None,
        };
        let report = MdgpsIteration {
            iteration,
            samples: (iteration + 1) * m_count * n,
            step_mult,
            predicted_improvement: improvement.map(|(p, _)| p),
            actual_improvement: improvement.map(|(_, a)| a),
            conditions: figures,
            catch_up,
            sstep,
            train: train_eval,
            heldout,
            seconds: started.elapsed().as_secs_f64(),
        };
        history.push(report);
        if let Some(dir) = state_dir {
            let run_state = state::RunState {
                conditions: conditions
                    .iter()
                    .map(|c| state::ConditionState {
                        controller: c.controller.clone(),
                        eta: c.eta,
                        policy_prior: c.policy_prior.clone(),
                        previous: c.previous.clone(),
                    })
                    .collect(),
                prior: prior.clone(),
                step_mult,
                replay: replay.clone(),
                history: history.clone(),
            };
            state::save(dir, &identity, &run_state, &policy, &trainer)?;
        }
        let flow = progress(&history);
        if flow.is_break() {
            stopped = iteration + 1 < settings.iterations;
            break;
        }
    }
    // The controllers' and the network's noise-free episodes from each start state.
    let next_episode = history.len() * m_count * n;
    let actor = NeuralPolicy::new(policy.clone());
    let mut final_distances = Vec::with_capacity(m_count);
    for (m, c) in conditions.iter_mut().enumerate() {
        let options = EpisodeOptions::new(1).starting_at(next_episode + m);
        let controller = &c.controller;
        let by_controller = c.sampler.run(&problems[m], seed, options, |_| {
            LinearGaussianPolicy::new(controller, model, noise)
        })?;
        let by_network = c
            .sampler
            .run(&problems[m], seed, options, |_| Ok(actor.clone()))?;
        let distance = |rollouts: &[(super::Rollout, _)]| {
            rollouts
                .first()
                .and_then(|(r, _)| r.states.last())
                .and_then(|x| tasks[m].target_distance(x))
        };
        final_distances.push(FinalDistance {
            condition: m,
            controller: distance(&by_controller),
            network: distance(&by_network),
        });
    }
    Ok(MdgpsRun {
        policy,
        controllers: conditions.into_iter().map(|c| c.controller).collect(),
        history,
        final_distances,
        resumed_iterations,
        stopped,
    })
}

/// The evaluation environments of the training conditions: the task's own, or the positions
/// of `mdgps.conditions`.
enum EvalEnvs<T: Task> {
    Own(VecEnv<T>),
    At(VecEnv<AtParams<T>>),
}

impl<T: Task> EvalEnvs<T> {
    fn evaluate(
        &mut self,
        actor: &NeuralPolicy,
        episodes: usize,
        seed: u64,
    ) -> Result<Evaluation, crate::env::PolicyError> {
        match self {
            EvalEnvs::Own(envs) => evaluate(envs, actor, episodes, seed),
            EvalEnvs::At(envs) => evaluate(envs, actor, episodes, seed),
        }
    }
}

/// The largest closed-loop spectral radius of `controller` under `fitted` over its steps.
fn max_radius(
    controller: &LinearGaussianController,
    fitted: &dynamics::LinearGaussianDynamics,
) -> Result<f64, LearnError> {
    Ok(lqg_kl::closed_loop_radius(controller, fitted)?
        .into_iter()
        .fold(0.0, f64::max))
}

/// One condition's samples as the S-step sees them: each step's observation and stacked
/// state, rollout after rollout (`steps` rows each).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct Pool {
    obs: Vec<f64>,
    x: Vec<f64>,
}

/// The S-step's points: every pooled step's observation with, as targets, the mean action of
/// its condition's controller in `controllers` at its state, and its precision.
///
/// Errors: [`LearnError::Controller`] for a covariance that is not positive definite.
fn sstep_data(
    pools: &[Vec<&Pool>],
    controllers: &[&LinearGaussianController],
) -> Result<SStepData, LearnError> {
    let mut data = SStepData::default();
    for (pooled, controller) in pools.iter().zip(controllers) {
        let steps = controller.horizon;
        let mut gains = Vec::with_capacity(steps);
        let mut biases = Vec::with_capacity(steps);
        let mut precisions = Vec::with_capacity(steps);
        for t in 0..steps {
            gains.push(controller.gain_matrix(t));
            biases.push(controller.affine_bias(t)?);
            let cov = controller.covariance_matrix(t);
            let precision = cov.cholesky().map(|c| c.inverse()).ok_or(
                crate::control::tvlg::ControllerError::NotPositiveDefinite {
                    what: "Σ", knot: t
                },
            )?;
            precisions.push(precision);
        }
        let dx = gains[0].ncols();
        for pool in pooled {
            data.obs.extend_from_slice(&pool.obs);
            for (i, row) in pool.x.chunks_exact(dx).enumerate() {
                let t = i % steps;
                let mu = &gains[t] * nalgebra::DVector::from_column_slice(row) + &biases[t];
                data.targets.extend(mu.iter());
                // Row-major (the matrix is symmetric, so column-major is the same).
                data.precisions.extend(precisions[t].iter());
            }
        }
    }
    Ok(data)
}

/// An S-step with its permutation drawn from the run's training stream (`index`: twice the
/// iteration, plus one for the step after the C-step).
fn run_sstep(
    policy: &mut GaussianPolicy<f32>,
    trainer: &mut BcTrainer,
    data: &SStepData,
    settings: &MdgpsSettings,
    seed: u64,
    index: usize,
) -> Result<SStepReport, LearnError> {
    let mut rng =
        rand_chacha::ChaCha8Rng::seed_from_u64(seeds::derive(seed, Stream::Training, index as u64));
    s_step(
        policy,
        trainer,
        data,
        settings.sstep_iterations,
        settings.batch_size,
        &mut rng,
    )
}

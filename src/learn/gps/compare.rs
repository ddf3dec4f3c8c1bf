//! The NIPS 2014 comparison (Levine & Abbeel, "Learning neural network policies with guided
//! policy search under unknown dynamics", Fig. 4) on one condition of a planning task: the
//! distance to the target of each method's current controller against the samples of the
//! system it has drawn.
//!
//! | method | what it is | samples |
//! |---|---|---|
//! | `gps_prior` | [`super::train`] with the GMM prior | `gps.samples` per iteration (5) |
//! | `gps_no_prior` | the same without the prior | `no_prior_samples` per iteration (20) |
//! | `ilqg` | iLQG on the true model ([`crate::task::plan`]) | none: it has the model |
//! | `cem` | the cross-entropy method over open-loop controls ([`crate::control::cem`]) | `cem.population` per iteration, up to `budget` |
//! | `npg` | NPG on a 32×32 neural policy from scratch ([`crate::learn::pg`]) | `npg_trajectories` per iteration, up to `budget` |
//!
//! The figure of a controller is [`PlanningTask::target_distance`] of its noise-free rollout's
//! final state (the planning cost of that rollout for a task without one). A method **reaches**
//! when its figure is at most
//!
//! ```text
//!   reach = start − reach_fraction · (start − ilqg)
//! ```
//!
//! where `start` is the figure of the initial controls and `ilqg` iLQG's with the true model
//! (`reach_fraction` 0.99: all but a hundredth of the way iLQG goes; on peg2d that is
//! within 1.2 cm of the slot floor's centre, the peg in its slot). `samples_to_reach` is the samples
//! drawn when that first happens; `gps_vs_model_free` divides the best model-free method's by
//! GPS-with-prior's (a lower bound when no model-free method reached within `budget`).

use std::ops::ControlFlow;
use std::time::Instant;

use crate::control::cem::{Cem, CemSettings};
use crate::control::ilqg::IlqgSettings;
use crate::env::{Env, PolicyInput, TaskEnv, VecEnv};
use crate::learn::LearnError;
use crate::learn::pg::{self, Algorithm, PgSettings};
use crate::learn::policy::NeuralPolicy;
use crate::task::{OneCondition, PlanningTask, ResetNoise};

use super::{GpsSettings, OpenLoop, Rollout, Sampler, task_problem};
use crate::control::problem::Problem;
use crate::env::EpisodeOptions;
use crate::sim::linearize::Residual;

/// Settings of [`compare`] (`[gps.compare]` in a config file; missing fields take their
/// defaults, unknown ones are refused).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompareSettings {
    /// Samples each model-free method may draw. Default 2000.
    pub budget: usize,
    /// Samples per iteration of GPS without the prior. Default 20 (the paper's).
    pub no_prior_samples: usize,
    /// The fraction of iLQG's improvement from the start that counts as reaching it. Default
    /// 0.99 (peg2d: within 1.2 cm of the slot floor's centre, the peg in).
    pub reach_fraction: f64,
    /// The cross-entropy method.
    pub cem: CemSettings,
    /// Trajectories per NPG iteration. Default 20 (the paper's smaller per-iteration budget
    /// of the model-free methods).
    pub npg_trajectories: usize,
}

impl Default for CompareSettings {
    fn default() -> Self {
        CompareSettings {
            budget: 2000,
            no_prior_samples: 20,
            reach_fraction: 0.99,
            cem: CemSettings::default(),
            npg_trajectories: 20,
        }
    }
}

impl crate::settings::Validate for CompareSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{count_within, within};
        count_within("budget", self.budget, 1, 100_000_000)?;
        count_within("no_prior_samples", self.no_prior_samples, 2, 100_000)?;
        within("reach_fraction", self.reach_fraction, 0.0, 1.0)?;
        self.cem.validate().map_err(|e| e.within("cem"))?;
        count_within("npg_trajectories", self.npg_trajectories, 2, 100_000)?;
        if self.cem.population > self.budget || self.npg_trajectories > self.budget {
            return Err(crate::settings::SettingError::new(
                "budget",
                self.budget,
                "at least cem.population and npg_trajectories (one iteration of each)",
            ));
        }
        Ok(())
    }
}

/// One method's curve.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MethodResult {
    /// `gps_prior`, `gps_no_prior`, `ilqg`, `cem`, `npg`.
    pub method: &'static str,
    /// Whether it learns from samples alone (CEM, NPG).
    pub model_free: bool,
    /// (samples drawn, figure of the controller then), from (0, start).
    pub curve: Vec<(usize, f64)>,
    /// Samples drawn when the figure first reached [`Comparison::reach`] (none: it did not).
    pub samples_to_reach: Option<usize>,
    /// Samples drawn in all (iLQG: its true-model trajectory equivalents, see
    /// [`Comparison::ilqg_model_rollouts`]).
    pub samples: usize,
    /// The last figure.
    pub final_figure: f64,
    /// Seconds it took.
    pub seconds: f64,
}

/// The result of [`compare`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Comparison {
    /// What the figure is: `target_distance` or `cost`.
    pub figure: &'static str,
    /// The figure of the initial controls.
    pub start: f64,
    /// iLQG's with the true model.
    pub ilqg: f64,
    /// The figure a method must reach.
    pub reach: f64,
    /// Trajectories of the true model iLQG's derivatives and rollouts cost, counted as
    /// iterations × (finite-difference runs per knot + 1): a lower bound (line-search
    /// rollouts beyond the first are not counted).
    pub ilqg_model_rollouts: usize,
    /// Every method, `ilqg` included.
    pub methods: Vec<MethodResult>,
}

/// A ratio that may be a lower bound.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Ratio {
    /// Its value.
    pub value: f64,
    /// Whether the true ratio is at least `value` (the numerator's method did not reach).
    pub lower_bound: bool,
}

impl std::fmt::Display for Ratio {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.lower_bound {
            write!(f, ">{:.1}", self.value)
        } else {
            write!(f, "{:.1}", self.value)
        }
    }
}

impl Comparison {
    /// The method named `name`.
    pub fn method(&self, name: &str) -> Option<&MethodResult> {
        self.methods.iter().find(|m| m.method == name)
    }

    /// The best model-free method's samples to reach over GPS-with-prior's; none when GPS
    /// with the prior did not reach. When no model-free method reached, their largest budget
    /// over GPS's, as a lower bound.
    pub fn gps_vs_model_free(&self) -> Option<Ratio> {
        let gps = self.method("gps_prior")?.samples_to_reach? as f64;
        let free: Vec<&MethodResult> = self.methods.iter().filter(|m| m.model_free).collect();
        let best = free.iter().filter_map(|m| m.samples_to_reach).min();
        Some(match best {
            Some(s) => Ratio {
                value: s as f64 / gps,
                lower_bound: false,
            },
            None => Ratio {
                value: free.iter().map(|m| m.samples).max().unwrap_or(0) as f64 / gps,
                lower_bound: true,
            },
        })
    }
}

/// What [`compare`] reports as it goes: a method's figure after `samples` samples.
#[derive(Debug, Clone, Copy)]
pub struct Progress<'a> {
    /// The method.
    pub method: &'a str,
    /// Samples drawn so far.
    pub samples: usize,
    /// The figure of its controller now.
    pub figure: f64,
}

fn figure_of<T: PlanningTask>(task: &T, final_state: &crate::sim::State, cost: f64) -> f64 {
    task.target_distance(final_state).unwrap_or(cost)
}

fn finish(
    method: &'static str,
    model_free: bool,
    curve: Vec<(usize, f64)>,
    reach: f64,
    started: Instant,
) -> MethodResult {
    let samples_to_reach = curve
        .iter()
        .find(|(n, f)| *n > 0 && *f <= reach)
        .map(|(n, _)| *n);
    let (samples, final_figure) = curve.last().copied().unwrap_or((0, f64::NAN));
    MethodResult {
        method,
        model_free,
        curve,
        samples_to_reach,
        samples,
        final_figure,
        seconds: started.elapsed().as_secs_f64(),
    }
}

/// Runs the comparison on `task`'s current condition, seeded `seed`: GPS with and without
/// the prior (`gps` with `samples` 5 and `settings.no_prior_samples`), iLQG with `ilqg` on the
/// true model, CEM and NPG up to `settings.budget` samples, on `threads` workers (NPG's
/// sampling). `progress` sees every point of every curve and may stop the run
/// (`ControlFlow::Break`: the methods not yet run are left out).
///
/// Errors: the settings'; the task's, the planners' and the learners' as [`LearnError`].
pub fn compare<T: PlanningTask>(
    task: &T,
    gps: &GpsSettings,
    ilqg: IlqgSettings,
    settings: &CompareSettings,
    seed: u64,
    threads: usize,
    mut progress: impl FnMut(Progress<'_>) -> ControlFlow<()>,
) -> Result<Comparison, LearnError> {
    crate::settings::Validate::validate(settings).map_err(|e| e.within("gps.compare"))?;
    gps.validate()?;
    let mut task = task.clone();
    task.set_reset_noise(ResetNoise {
        qpos_std: 0.0,
        qvel_std: 0.0,
    })?;
    let model = task.model();
    let sizes = model.sizes();
    let (steps, nu) = (task.horizon(), sizes.nu);

    // The start: the initial controls, open loop.
    let mut sampler = Sampler::new(&task, 0)?;
    let initial_ctrls = {
        let p = task_problem(&task)?;
        if p.initial_ctrls.is_empty() {
            vec![0.0; steps * nu]
        } else {
            p.initial_ctrls.clone()
        }
    };
    let start = {
        let problem = task_problem(&task)?;
        let r = open_loop(
            &mut sampler,
            &problem,
            seed,
            std::slice::from_ref(&initial_ctrls),
        )?;
        figure_of(&task, &r[0].final_state, r[0].cost)
    };
    let mut stop = false;
    let mut report = |method: &str, samples: usize, figure: f64, stop: &mut bool| {
        if progress(Progress {
            method,
            samples,
            figure,
        })
        .is_break()
        {
            *stop = true;
        }
    };

    // iLQG on the true model: the line to reach.
    let started = Instant::now();
    let mut planned = task.clone();
    let plan = crate::task::plan(&mut planned, ilqg, 1.0).map_err(|source| LearnError::Plan {
        condition: task.condition(),
        source,
    })?;
    let ilqg_figure = figure_of(
        &planned,
        plan.states.last().expect("T + 1 states"),
        plan.outcome.cost,
    );
    let ilqg_model_rollouts = ilqg_model_rollouts(plan.stats.len(), &sizes, &ilqg);
    let reach = start - settings.reach_fraction * (start - ilqg_figure);
    report("ilqg", ilqg_model_rollouts, ilqg_figure, &mut stop);
    let mut methods = vec![MethodResult {
        method: "ilqg",
        model_free: false,
        curve: vec![(0, start), (ilqg_model_rollouts, ilqg_figure)],
        samples_to_reach: Some(ilqg_model_rollouts),
        samples: ilqg_model_rollouts,
        final_figure: ilqg_figure,
        seconds: started.elapsed().as_secs_f64(),
    }];

    // GPS with and without the prior.
    for (method, prior, samples) in [
        ("gps_prior", true, gps.samples),
        ("gps_no_prior", false, settings.no_prior_samples),
    ] {
        if stop {
            break;
        }
        let started = Instant::now();
        let mut curve = vec![(0, start)];
        let run_settings = GpsSettings {
            prior,
            samples,
            ..gps.clone()
        };
        super::train(&task, &run_settings, seed, |it| {
            let f = it.distance.unwrap_or(it.rollout_cost);
            curve.push((it.samples, f));
            report(method, it.samples, f, &mut stop);
            if stop {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })?;
        methods.push(finish(method, false, curve, reach, started));
    }

    // CEM over the open-loop controls.
    if !stop {
        let started = Instant::now();
        let mut curve = vec![(0, start)];
        let mut cem = Cem::new(
            initial_ctrls.clone(),
            steps,
            nu,
            settings.cem,
            &task.model().ctrl_ranges(),
        );
        let problem = task_problem(&task)?;
        let mut drawn = 0;
        let mut iteration = 0u64;
        while drawn + settings.cem.population <= settings.budget && !stop {
            let mut rng = crate::seeds::rng(seed, crate::seeds::Stream::Perturbation, iteration);
            let candidates = cem.candidates(&mut rng);
            // A candidate the simulation cannot run (unstable) costs NaN: it ranks last.
            let costs: Vec<f64> = sampler
                .run_each(
                    &problem,
                    seed,
                    EpisodeOptions::new(candidates.len()),
                    |_| Ok(OpenLoop::new(&candidates, 0)),
                )?
                .into_iter()
                .map(|r| r.map_or(f64::NAN, |(r, _)| r.cost))
                .collect();
            drawn += candidates.len();
            cem.update(&candidates, &costs);
            let mean = sampler
                .run_each(&problem, seed, EpisodeOptions::new(1), |_| {
                    Ok(OpenLoop::new(std::slice::from_ref(&cem.mean), 0))
                })?
                .pop()
                .expect("one rollout");
            // A mean that blows up makes no progress on the curve.
            let f = match mean {
                Ok((mean, _)) => figure_of(&task, &mean.final_state, mean.cost),
                Err(_) => curve.last().map_or(start, |&(_, f)| f),
            };
            curve.push((drawn, f));
            report("cem", drawn, f, &mut stop);
            iteration += 1;
        }
        methods.push(finish("cem", true, curve, reach, started));
    }

    // NPG on a neural policy, this condition only.
    if !stop {
        let started = Instant::now();
        let one = OneCondition::new(task.clone(), task.condition())?;
        let pg_settings = PgSettings {
            trajectories: settings.npg_trajectories,
            iterations: settings.budget / settings.npg_trajectories,
            eval_episodes: 0,
            ..PgSettings::default()
        };
        let initial = pg::new_policy(&one, &pg_settings, seed)?;
        let mut envs = VecEnv::new(&one, threads.max(1))?;
        let mut eval_env = TaskEnv::new(one.clone())?;
        let mut curve = vec![(0, start)];
        let mut failure = None;
        pg::train(
            &mut envs,
            Algorithm::Npg,
            &pg_settings,
            initial,
            None,
            seed,
            None,
            &|_| {},
            |m, policy| {
                let drawn = m.iteration * settings.npg_trajectories;
                match deterministic_figure(&mut eval_env, policy) {
                    Ok(f) => {
                        curve.push((drawn, f));
                        report("npg", drawn, f, &mut stop);
                    }
                    Err(e) => {
                        failure = Some(e);
                        stop = true;
                    }
                }
                if stop {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            },
        )?;
        if let Some(e) = failure {
            return Err(e);
        }
        methods.push(finish("npg", true, curve, reach, started));
    }
    Ok(Comparison {
        figure: if task.target_distance(&task.initial_state()).is_some() {
            "target_distance"
        } else {
            "cost"
        },
        start,
        ilqg: ilqg_figure,
        reach,
        ilqg_model_rollouts,
        methods,
    })
}

/// The trajectories of the true model that `iterations` iLQG iterations cost on a model of
/// `sizes`: iterations × (finite-difference runs per knot + 1), a lower bound (line-search
/// rollouts beyond the first are not counted).
pub(crate) fn ilqg_model_rollouts(
    iterations: usize,
    sizes: &crate::sim::Sizes,
    ilqg: &IlqgSettings,
) -> usize {
    let fd_runs = if ilqg.fd_centered {
        2 * (sizes.nx() + sizes.nu) + 1
    } else {
        sizes.nx() + sizes.nu + 1
    };
    iterations * (fd_runs + 1)
}

/// The figure of the mean-action policy's episode from the condition's start state.
fn deterministic_figure<T: PlanningTask>(
    env: &mut TaskEnv<OneCondition<T>>,
    policy: &crate::nn::GaussianPolicy<f32>,
) -> Result<f64, LearnError> {
    use crate::env::Policy;
    let mut actor = NeuralPolicy::new(policy.clone());
    let mut obs = env.reset(0)?.to_vec();
    let mut action = vec![0.0; env.action_dim()];
    let mut episode_return = 0.0;
    for step in 0.. {
        let state = env.data().state();
        actor.act(
            &PolicyInput {
                step,
                obs: &obs,
                state: &state,
            },
            &mut action,
        )?;
        let t = env.step(&action)?;
        episode_return += t.reward;
        obs.copy_from_slice(t.obs);
        if t.terminated || t.truncated {
            break;
        }
    }
    let final_state = env.data().state();
    Ok(figure_of(&env.task().task, &final_state, -episode_return))
}

/// The rollouts of open-loop `plans` (T × nu controls each) on `sampler`, in parallel, in
/// order.
fn open_loop<T: PlanningTask, R: Residual, RT: Residual>(
    sampler: &mut Sampler<T>,
    problem: &Problem<'_, R, RT>,
    seed: u64,
    plans: &[Vec<f64>],
) -> Result<Vec<Rollout>, LearnError> {
    Ok(sampler
        .run(problem, seed, EpisodeOptions::new(plans.len()), |_| {
            Ok(OpenLoop::new(plans, 0))
        })?
        .into_iter()
        .map(|(r, _)| r)
        .collect())
}

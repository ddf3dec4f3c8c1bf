//! `mdgps --compare`: the network MDGPS trained, against the same network trained by behaviour
//! cloning and by DAgger from the iLQG expert, and by NPG from scratch, each tested on the
//! held-out positions after every `episodes_per_iteration` simulated episodes, up to
//! `budget_factor` × MDGPS's samples (facts: ../shared/specs/gps_plato.md §6).
//!
//! | method | what it is | its samples |
//! | --- | --- | --- |
//! | `bc` | [`dagger`] with β ≡ 1: the expert's episodes only, aggregated | the expert's episodes |
//! | `dagger` | [`dagger`]: β-mixed episodes, the expert's labels | the mixed episodes |
//! | `npg` | [`pg::train`] with [`Algorithm::Npg`] from a fresh network | its trajectories |
//!
//! The expert is the time-varying linear-Gaussian controller of an offline iLQG plan per
//! training condition ([`ExpertKind::Tvlg`]): its labels cost nothing to simulate, but its plans
//! cost [`MdgpsComparison::expert_planning_rollouts`] trajectories of the true model (iLQG's
//! iterations × its finite-difference runs per knot, a lower bound; see
//! [`crate::learn::gps::compare`]), which `mdgps_vs_dagger_samples` counts. Every network has
//! MDGPS's hidden widths and activation; BC and DAgger train it by `bc`'s defaults otherwise
//! (MSE, batch 64, Adam 1e-3, `epochs_per_iteration` over the aggregated data). A method
//! **reaches** when its held-out success is at least MDGPS's final held-out success.

use std::ops::ControlFlow;
use std::time::Instant;

use super::{MdgpsRun, MdgpsSettings};
use crate::env::{Evaluation, VecEnv};
use crate::learn::LearnError;
use crate::learn::bc::BcSettings;
use crate::learn::dagger::{DaggerSettings, dagger};
use crate::learn::evaluate::evaluate;
use crate::learn::experts::{ExpertKind, PlannedExperts};
use crate::learn::gps::compare::{Ratio, ilqg_model_rollouts};
use crate::learn::pg::{self, Algorithm, PgSettings, PolicySettings};
use crate::learn::policy::NeuralPolicy;
use crate::settings::{SettingError, Validate};
use crate::task::{AtParams, PlanningTask, Task};

/// Settings of [`compare`] (`[mdgps_compare]` in a config file: missing fields take their
/// defaults, unknown ones are refused).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MdgpsCompareSettings {
    /// Each method runs up to this many times MDGPS's samples. Default 4.
    pub budget_factor: usize,
    /// Episodes (BC, DAgger) or trajectories (NPG) per iteration, the curve's spacing.
    /// Default 20 (an MDGPS iteration's on the pegs: 4 conditions × 5 samples).
    pub episodes_per_iteration: usize,
    /// Training epochs over the aggregated data after each BC or DAgger iteration. Default
    /// 40 (DAgger's).
    pub epochs_per_iteration: usize,
    /// DAgger's β decay per iteration (β₀ = 1). Default 0.5.
    pub beta_decay: f64,
}

impl Default for MdgpsCompareSettings {
    fn default() -> Self {
        MdgpsCompareSettings {
            budget_factor: 4,
            episodes_per_iteration: 20,
            epochs_per_iteration: 40,
            beta_decay: 0.5,
        }
    }
}

impl Validate for MdgpsCompareSettings {
    fn validate(&self) -> Result<(), SettingError> {
        use crate::settings::{count_within, within};
        count_within("budget_factor", self.budget_factor, 1, 1_000)?;
        count_within(
            "episodes_per_iteration",
            self.episodes_per_iteration,
            1,
            100_000,
        )?;
        count_within(
            "epochs_per_iteration",
            self.epochs_per_iteration,
            1,
            100_000,
        )?;
        within("beta_decay", self.beta_decay, 0.0, 1.0)
    }
}

/// One method's figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ComparedMethod {
    /// `bc`, `dagger` or `npg`.
    pub method: &'static str,
    /// (episodes simulated, held-out success of the network then), one point per iteration.
    pub curve: Vec<(usize, f64)>,
    /// Its held-out success at MDGPS's samples (the last point at or below them; 0 before
    /// its first).
    pub heldout_at_mdgps_samples: f64,
    /// Its success on the training conditions at the end.
    pub final_train_success: f64,
    /// Episodes simulated when its held-out success first reached MDGPS's (none: it did not).
    pub samples_to_reach: Option<usize>,
    /// Episodes simulated in all.
    pub samples: usize,
    /// Seconds it took.
    pub seconds: f64,
}

/// The result of [`compare`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MdgpsComparison {
    /// MDGPS's final held-out success: the line to reach.
    pub target: f64,
    /// MDGPS's training samples.
    pub mdgps_samples: usize,
    /// Trajectories of the true model the expert's offline plans cost (all training
    /// conditions; a lower bound).
    pub expert_planning_rollouts: usize,
    /// The expert's own success on the training conditions under the task's reset noise
    /// (`eval_episodes` a condition).
    pub expert_success_rate: f64,
    /// `bc`, `dagger`, `npg`, in that order (fewer when stopped).
    pub methods: Vec<ComparedMethod>,
}

impl MdgpsComparison {
    /// A method by name.
    pub fn method(&self, name: &str) -> Option<&ComparedMethod> {
        self.methods.iter().find(|m| m.method == name)
    }

    /// The samples DAgger needs for MDGPS's held-out success, its expert's planning rollouts
    /// counted, over MDGPS's samples; a lower bound (its whole budget) where it never got
    /// there. None without a DAgger result.
    pub fn mdgps_vs_dagger_samples(&self) -> Option<Ratio> {
        let d = self.method("dagger")?;
        let mdgps = self.mdgps_samples.max(1) as f64;
        Some(match d.samples_to_reach {
            Some(s) => Ratio {
                value: (s + self.expert_planning_rollouts) as f64 / mdgps,
                lower_bound: false,
            },
            None => Ratio {
                value: (d.samples + self.expert_planning_rollouts) as f64 / mdgps,
                lower_bound: true,
            },
        })
    }
}

/// The comparison's expert: the offline plans of every training condition and the iLQG
/// settings they were planned with (their finite differences set what the plans cost).
pub struct Teacher<'a, T: PlanningTask> {
    /// The plans.
    pub experts: &'a PlannedExperts<T>,
    /// Their iLQG settings.
    pub ilqg: &'a crate::control::ilqg::IlqgSettings,
}

impl<T: PlanningTask> Clone for Teacher<'_, T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T: PlanningTask> Copy for Teacher<'_, T> {}

/// What [`compare`] reports as it goes: a method's held-out success after `samples` episodes.
#[derive(Debug, Clone, Copy)]
pub struct ComparePoint {
    /// The method.
    pub method: &'static str,
    /// Episodes simulated so far.
    pub samples: usize,
    /// Its held-out success then.
    pub heldout: f64,
}

/// Compares `run` (MDGPS on `task` with `settings`, seeded `seed`) with BC, DAgger and NPG
/// (see the module's table), the expert `teacher` (planned for every training condition of
/// `task`). `progress` sees every point and may stop
/// the comparison (the methods finished are returned).
///
/// Errors: the settings'; no held-out positions in `settings`, training positions of its own
/// (`mdgps.conditions`) or no history in `run` ([`LearnError::Setting`]); the learners', the experts' and the evaluations'.
pub fn compare<T: PlanningTask>(
    task: &T,
    settings: &MdgpsSettings,
    compare: &MdgpsCompareSettings,
    run: &MdgpsRun,
    teacher: Teacher<'_, T>,
    seed: u64,
    progress: impl FnMut(ComparePoint) -> ControlFlow<()>,
) -> Result<MdgpsComparison, LearnError> {
    compare
        .validate()
        .map_err(|e| LearnError::from(e.within("mdgps_compare")))?;
    if settings.heldout.is_empty() {
        return Err(SettingError::new(
            "mdgps.heldout",
            "[]",
            "the comparison tests every method on the held-out positions: give some",
        )
        .into());
    }
    if !settings.conditions.is_empty() {
        return Err(SettingError::new(
            "mdgps.conditions",
            format!("{:?}", settings.conditions),
            "the comparison's experts are planned for the task's own conditions: leave it empty",
        )
        .into());
    }
    let Some(last) = run.history.last() else {
        return Err(SettingError::new("mdgps.iterations", 0, "MDGPS ran no iteration").into());
    };
    let target = last.heldout.as_ref().map_or(0.0, |h| h.success_rate);
    let mdgps_samples = last.samples;
    let Teacher { experts, ilqg } = teacher;
    let sizes = task.model().sizes();
    let expert_planning_rollouts = experts
        .plan_iterations
        .iter()
        .map(|&i| ilqg_model_rollouts(i, &sizes, ilqg))
        .sum();
    let per = compare.episodes_per_iteration;
    let iterations = (compare.budget_factor * mdgps_samples).div_ceil(per).max(1);
    let threads = rayon::current_num_threads();
    let at = AtParams::new(task.clone(), settings.heldout.clone())?;
    let heldout_envs = VecEnv::new(&at, threads)?;
    let mut envs = VecEnv::new(task, threads)?;
    let heldout_episodes = settings.eval_episodes * settings.heldout.len();
    let train_episodes = settings.eval_episodes * crate::task::Task::conditions(task).max(1);
    let mut methods = Vec::new();
    let mut held = HeldOut {
        envs: heldout_envs,
        episodes: heldout_episodes,
        seed,
        progress,
        stop: false,
        failure: None,
    };

    let dagger_settings = DaggerSettings {
        iterations,
        episodes_per_iteration: per,
        beta0: 1.0,
        beta_decay: compare.beta_decay,
        epochs_per_iteration: compare.epochs_per_iteration,
        eval_episodes: train_episodes,
        bc: BcSettings {
            hidden: settings.hidden.clone(),
            activation: settings.activation,
            ..BcSettings::default()
        },
    };
    let make_expert = || experts.policy(ExpertKind::Tvlg);
    // The teacher's own success under the reset noise the learners see.
    let expert_success_rate = Evaluation::of(&envs.run_episodes(
        crate::learn::evaluate::evaluation_seed(seed),
        crate::env::EpisodeOptions::new(train_episodes),
        |_| make_expert(),
        &|_| {},
    )?)
    .success_rate;
    for (method, s) in [
        ("bc", dagger_settings.as_bc()),
        ("dagger", dagger_settings.clone()),
    ] {
        if held.stop {
            break;
        }
        let started = Instant::now();
        let mut curve = Vec::new();
        let mut last_train = 0.0;
        dagger(&mut envs, &make_expert, &s, seed, None, |r, policy| {
            last_train = r.success_rate;
            held.test(method, (r.iteration + 1) * per, policy, &mut curve)
        })?;
        held.check()?;
        methods.push(finish(
            method,
            curve,
            last_train,
            target,
            mdgps_samples,
            started,
        ));
    }

    if !held.stop {
        let started = Instant::now();
        let pg_settings = PgSettings {
            trajectories: per,
            iterations,
            eval_episodes: 0,
            policy: PolicySettings {
                hidden: settings.hidden.clone(),
                activation: settings.activation,
                ..PolicySettings::default()
            },
            ..PgSettings::default()
        };
        let initial = pg::new_policy(task, &pg_settings, seed)?;
        let mut curve = Vec::new();
        let mut last_policy = None;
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
                let actor = NeuralPolicy::new(policy.clone());
                // `iteration` counts from 1: the trajectories drawn so far.
                let flow = held.test("npg", m.iteration * per, &actor, &mut curve);
                last_policy = Some(actor);
                flow
            },
        )?;
        held.check()?;
        let last_train = match last_policy {
            Some(actor) => train_success(&mut envs, &actor, train_episodes, seed)?,
            None => 0.0,
        };
        methods.push(finish(
            "npg",
            curve,
            last_train,
            target,
            mdgps_samples,
            started,
        ));
    }
    Ok(MdgpsComparison {
        target,
        mdgps_samples,
        expert_planning_rollouts,
        expert_success_rate,
        methods,
    })
}

/// The held-out test every method's network takes after each of its iterations, and the
/// comparison's stop: `progress` or a failed evaluation stops it.
struct HeldOut<A: Task, F> {
    envs: VecEnv<A>,
    episodes: usize,
    seed: u64,
    progress: F,
    stop: bool,
    failure: Option<crate::env::PolicyError>,
}

impl<A: Task, F: FnMut(ComparePoint) -> ControlFlow<()>> HeldOut<A, F> {
    /// Tests `actor` after `samples` episodes of `method`, onto `curve`; Break once stopped.
    fn test(
        &mut self,
        method: &'static str,
        samples: usize,
        actor: &NeuralPolicy,
        curve: &mut Vec<(usize, f64)>,
    ) -> ControlFlow<()> {
        match evaluate(&mut self.envs, actor, self.episodes, self.seed) {
            Ok(e) => {
                curve.push((samples, e.success_rate));
                self.stop |= (self.progress)(ComparePoint {
                    method,
                    samples,
                    heldout: e.success_rate,
                })
                .is_break();
            }
            Err(e) => {
                self.failure = Some(e);
                self.stop = true;
            }
        }
        if self.stop {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }

    /// The failed evaluation that stopped the comparison, if one did.
    fn check(&mut self) -> Result<(), LearnError> {
        self.failure.take().map_or(Ok(()), |e| Err(e.into()))
    }
}

/// The training conditions' success of `actor`.
fn train_success<T: PlanningTask>(
    envs: &mut VecEnv<T>,
    actor: &NeuralPolicy,
    episodes: usize,
    seed: u64,
) -> Result<f64, LearnError> {
    let e: Evaluation = evaluate(envs, actor, episodes, seed)?;
    Ok(e.success_rate)
}

/// A method's figures from its curve.
fn finish(
    method: &'static str,
    curve: Vec<(usize, f64)>,
    final_train_success: f64,
    target: f64,
    mdgps_samples: usize,
    started: Instant,
) -> ComparedMethod {
    let samples_to_reach = curve.iter().find(|(_, h)| *h >= target).map(|(s, _)| *s);
    let heldout_at_mdgps_samples = curve
        .iter()
        .rfind(|(s, _)| *s <= mdgps_samples)
        .map_or(0.0, |(_, h)| *h);
    ComparedMethod {
        method,
        samples: curve.last().map_or(0, |(s, _)| *s),
        curve,
        heldout_at_mdgps_samples,
        final_train_success,
        samples_to_reach,
        seconds: started.elapsed().as_secs_f64(),
    }
}

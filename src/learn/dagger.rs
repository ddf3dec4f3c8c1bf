//! DAgger (Ross, Gordon & Bagnell 2011): roll out a mixture that executes the expert's action
//! with probability β and the learner's otherwise, label every visited state with the expert's
//! action, aggregate, retrain; β follows a geometric schedule `β_i = β₀ · decay^i` (applied
//! correctly, unlike the reference code, which kept β₀). Behaviour cloning with the same budget
//! of expert labels is the same loop with β ≡ 1 ([`DaggerSettings::as_bc`]).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::LearnError;
use super::bc::{BcSettings, new_policy, train, training_arrays};
use super::episode::{TaskSet, run_episode};
use super::policy::{NeuralPolicy, Policy};
use crate::io::dataset::Dataset;
use crate::nn::BcTrainer;
use crate::task::PlanningTask;

/// Settings of DAgger. In a config file, missing fields take their defaults.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DaggerSettings {
    /// DAgger iterations (data collection + training). Default 6.
    pub iterations: usize,
    /// Episodes collected per iteration (cycling through the conditions). Default 4.
    pub episodes_per_iteration: usize,
    /// β at iteration 0 (1 = the first iteration is pure expert demonstrations). Default 1.
    pub beta0: f64,
    /// Geometric decay of β per iteration. Default 0.5 (1 gives behaviour cloning).
    pub beta_decay: f64,
    /// Training epochs over the aggregated data after each iteration. Default 40.
    pub epochs_per_iteration: usize,
    /// Evaluation episodes after each iteration (deterministic learner). Default 20.
    pub eval_episodes: usize,
    /// Network, loss and optimizer (its `epochs` is not used here).
    pub bc: BcSettings,
}

impl Default for DaggerSettings {
    fn default() -> Self {
        DaggerSettings {
            iterations: 6,
            episodes_per_iteration: 4,
            beta0: 1.0,
            beta_decay: 0.5,
            epochs_per_iteration: 40,
            eval_episodes: 20,
            bc: BcSettings::default(),
        }
    }
}

impl DaggerSettings {
    /// The same budget of expert labels and training as behaviour cloning: β ≡ 1.
    pub fn as_bc(&self) -> DaggerSettings {
        DaggerSettings {
            beta0: 1.0,
            beta_decay: 1.0,
            ..self.clone()
        }
    }
    /// β at iteration `i`.
    pub fn beta(&self, i: usize) -> f64 {
        (self.beta0 * self.beta_decay.powi(i as i32)).clamp(0.0, 1.0)
    }
}

/// One DAgger iteration's figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IterationReport {
    /// Iteration index.
    pub iteration: usize,
    /// β used for the collection.
    pub beta: f64,
    /// Expert labels in the aggregated data so far.
    pub labels: usize,
    /// Mean training loss of the last epoch.
    pub train_loss: f64,
    /// Success rate of the deterministic learner over the evaluation episodes.
    pub success_rate: f64,
    /// Its mean return.
    pub mean_return: f64,
}

/// Success rate and return of a policy over evaluation episodes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Evaluation {
    /// Episodes run.
    pub episodes: usize,
    /// Fraction that met the task's success rule.
    pub success_rate: f64,
    /// Mean return.
    pub mean_return: f64,
    /// Per-episode success.
    pub successes: Vec<bool>,
    /// Per-episode return.
    pub returns: Vec<f64>,
}

/// Runs `policy` deterministically on evaluation episodes `0..episodes` of a run seeded
/// `seed` (conditions cycle; see [`TaskSet::episode_start`]). A simulation failure (e.g. a
/// policy that drives the model unstable) counts as a failed episode with the return so far
/// unknown (−∞ is not used; the episode's return is recorded as NaN and excluded from the mean).
///
/// Errors: [`LearnError::Invalid`] for an empty task set.
pub fn evaluate<T: PlanningTask>(
    tasks: &TaskSet<T>,
    policy: &mut dyn Policy,
    episodes: usize,
    seed: u64,
) -> Result<Evaluation, LearnError> {
    let mut successes = Vec::with_capacity(episodes);
    let mut returns = Vec::with_capacity(episodes);
    for k in 0..episodes {
        let (condition, init) = tasks.episode_start(seed, k)?;
        let outcome = run_episode(
            &tasks.tasks[condition],
            condition,
            &init,
            |input, exec, label| {
                policy.act(input, exec)?;
                label.copy_from_slice(exec);
                Ok(())
            },
        );
        match outcome {
            Ok(o) => {
                successes.push(o.record.success);
                returns.push(o.ret);
            }
            Err(LearnError::Sim(_)) => {
                successes.push(false);
                returns.push(f64::NAN);
            }
            Err(e) => return Err(e),
        }
    }
    let finite: Vec<f64> = returns.iter().copied().filter(|r| r.is_finite()).collect();
    Ok(Evaluation {
        episodes,
        success_rate: successes.iter().filter(|s| **s).count() as f64 / episodes.max(1) as f64,
        mean_return: finite.iter().sum::<f64>() / finite.len().max(1) as f64,
        successes,
        returns,
    })
}

/// The seed offset of evaluation episodes (so they never coincide with training episodes).
pub const EVAL_SEED_OFFSET: u64 = 1_000_003;

/// The result of [`dagger`].
pub struct DaggerResult {
    /// The final learner.
    pub policy: NeuralPolicy,
    /// The aggregated, expert-labelled data.
    pub dataset: Dataset,
    /// One report per iteration.
    pub reports: Vec<IterationReport>,
    /// Iterations taken over from a saved state (0 for a fresh run).
    pub resumed_iterations: usize,
    /// Whether every iteration of the settings ran (false if `progress` stopped the run).
    pub complete: bool,
}

/// The random generator of iteration `iteration` (`usize::MAX`: the policy's initialization),
/// derived from the run's seed so that a resumed run draws exactly what an uninterrupted one
/// would.
fn iteration_rng(seed: u64, iteration: usize) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(
        seed ^ (iteration as u64)
            .wrapping_add(1)
            .wrapping_mul(0xD134_2543_DE82_EF95),
    )
}

/// What a DAgger run saves after every iteration in its state directory.
#[derive(serde::Serialize, serde::Deserialize)]
struct SavedProgress {
    seed: u64,
    settings: DaggerSettings,
    reports: Vec<IterationReport>,
    adam_steps: u64,
}

const PROGRESS_FILE: &str = "progress.json";
const POLICY_FILE: &str = "policy.safetensors";
const ADAM_FILE: &str = "adam.safetensors";
const DATA_FILE: &str = "data.npz";

fn save_progress(
    dir: &std::path::Path,
    seed: u64,
    settings: &DaggerSettings,
    reports: &[IterationReport],
    learner: &(NeuralPolicy, BcTrainer),
    dataset: &Dataset,
) -> Result<(), LearnError> {
    let io =
        |e: String| LearnError::Invalid(format!("saving DAgger state in {}: {e}", dir.display()));
    std::fs::create_dir_all(dir).map_err(|e| io(e.to_string()))?;
    let (policy, trainer) = learner;
    crate::io::checkpoint::save_policy(
        &dir.join(POLICY_FILE),
        &policy.policy,
        None,
        serde_json::Value::Null,
    )
    .map_err(|e| io(e.to_string()))?;
    crate::io::checkpoint::save_vectors(
        &dir.join(ADAM_FILE),
        &[
            ("adam.m", trainer.adam.moments().0),
            ("adam.v", trainer.adam.moments().1),
        ],
    )
    .map_err(|e| io(e.to_string()))?;
    dataset.save(&dir.join(DATA_FILE))?;
    // The progress file goes last: it marks the iteration as complete.
    let progress = SavedProgress {
        seed,
        settings: settings.clone(),
        reports: reports.to_vec(),
        adam_steps: trainer.adam.steps(),
    };
    let json = serde_json::to_vec_pretty(&progress).map_err(|e| io(e.to_string()))?;
    crate::io::run_dir::write_atomic(&dir.join(PROGRESS_FILE), &json)
        .map_err(|e| io(e.to_string()))?;
    Ok(())
}

type Resumed = (Vec<IterationReport>, (NeuralPolicy, BcTrainer), Dataset);

fn load_progress(
    dir: &std::path::Path,
    seed: u64,
    settings: &DaggerSettings,
) -> Result<Option<Resumed>, LearnError> {
    let path = dir.join(PROGRESS_FILE);
    if !path.is_file() {
        return Ok(None);
    }
    let bad = |e: String| LearnError::Invalid(format!("resuming from {}: {e}", dir.display()));
    let text = std::fs::read(&path).map_err(|e| bad(e.to_string()))?;
    let saved: SavedProgress = serde_json::from_slice(&text).map_err(|e| bad(e.to_string()))?;
    if saved.seed != seed || saved.settings != *settings {
        return Err(bad(format!(
            "the saved run used seed {} and other settings; resume with the same seed and config, or use a new --out directory",
            saved.seed
        )));
    }
    let (policy, _) = crate::io::checkpoint::load_policy(&dir.join(POLICY_FILE))
        .map_err(|e| bad(e.to_string()))?;
    let mut trainer = BcTrainer::new(&policy, settings.bc.loss, settings.bc.adam)?;
    let vectors = crate::io::checkpoint::load_vectors(&dir.join(ADAM_FILE))
        .map_err(|e| bad(e.to_string()))?;
    let get = |name: &str| {
        vectors
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.clone())
            .ok_or_else(|| bad(format!("{ADAM_FILE} has no {name}")))
    };
    trainer
        .adam
        .restore(get("adam.m")?, get("adam.v")?, saved.adam_steps)?;
    let dataset = Dataset::load(&dir.join(DATA_FILE))?;
    Ok(Some((
        saved.reports,
        (NeuralPolicy::new(policy), trainer),
        dataset,
    )))
}

/// DAgger on `tasks` with one expert per condition (`experts[c]` labels condition `c`),
/// seeded `seed`; `progress` sees every iteration's report and may stop the run after it
/// (`ControlFlow::Break`, e.g. on an interrupt; the state is saved first). With `state_dir`, the learner, the
/// optimizer, the aggregated data and the reports are saved there after every iteration, and a
/// run started on a directory holding a saved state (same seed and settings) continues after
/// its last complete iteration with the same numbers an uninterrupted run would produce.
///
/// Errors: [`LearnError::Invalid`] if the experts do not match the conditions, a setting is
/// out of range, or a saved state does not match; [`LearnError::Sim`] if the expert itself
/// fails during collection; training and file errors.
pub fn dagger<T: PlanningTask>(
    tasks: &TaskSet<T>,
    experts: &mut [Box<dyn Policy + '_>],
    settings: &DaggerSettings,
    seed: u64,
    state_dir: Option<&std::path::Path>,
    mut progress: impl FnMut(&IterationReport) -> std::ops::ControlFlow<()>,
) -> Result<DaggerResult, LearnError> {
    if experts.len() != tasks.conditions() {
        return Err(LearnError::Invalid(format!(
            "{} experts for {} conditions",
            experts.len(),
            tasks.conditions()
        )));
    }
    if settings.iterations == 0 || settings.episodes_per_iteration == 0 {
        return Err(LearnError::Invalid(
            "DAgger needs at least one iteration and one episode per iteration".into(),
        ));
    }
    let (od, ad) = (tasks.obs_dim(), tasks.act_dim());
    let metadata = serde_json::json!({
        "task": tasks.tasks[0].name(),
        "expert": experts[0].name(),
        "collection": if settings.beta_decay == 1.0 && settings.beta0 == 1.0 { "bc" } else { "dagger" },
        "settings": settings,
        "seed": seed,
    });
    let mut dataset = Dataset::new(od, ad, tasks.state_dim(), metadata);
    let mut learner: Option<(NeuralPolicy, BcTrainer)> = None;
    let mut reports = Vec::with_capacity(settings.iterations);
    if let Some(dir) = state_dir {
        if let Some((saved_reports, saved_learner, saved_data)) =
            load_progress(dir, seed, settings)?
        {
            reports = saved_reports;
            learner = Some(saved_learner);
            dataset = saved_data;
        }
    }
    let resumed_iterations = reports.len();
    for iteration in resumed_iterations..settings.iterations {
        let mut rng = iteration_rng(seed, iteration);
        let beta = settings.beta(iteration);
        for k in 0..settings.episodes_per_iteration {
            let episode_index = iteration * settings.episodes_per_iteration + k;
            let (condition, init) = tasks.episode_start(seed, episode_index)?;
            let expert = &mut experts[condition];
            let mut learner_action = vec![0.0; ad];
            let mut mix_rng = ChaCha8Rng::seed_from_u64(rng.random());
            let outcome = run_episode(
                &tasks.tasks[condition],
                condition,
                &init,
                |input, exec, label| {
                    expert.act(input, label)?;
                    let use_expert = learner.is_none() || mix_rng.random::<f64>() < beta;
                    if use_expert {
                        exec.copy_from_slice(label);
                    } else if let Some((policy, _)) = learner.as_mut() {
                        policy.act(input, &mut learner_action)?;
                        exec.copy_from_slice(&learner_action);
                    }
                    Ok(())
                },
            );
            match outcome {
                Ok(o) => dataset.push(o.record)?,
                // The learner drove the simulation unstable: the labels so far are lost with
                // the episode; collection goes on.
                Err(LearnError::Sim(e)) if learner.is_some() && beta < 1.0 => {
                    tracing::warn!("DAgger episode {episode_index} failed: {e}");
                }
                Err(e) => return Err(e),
            }
        }
        let (obs, act) = dataset.flat();
        if learner.is_none() {
            let mut init_rng = iteration_rng(seed, usize::MAX);
            let policy = new_policy(&obs, &act, od, ad, &settings.bc, &mut init_rng)?;
            let trainer = BcTrainer::new(&policy, settings.bc.loss, settings.bc.adam)?;
            learner = Some((NeuralPolicy::new(policy), trainer));
        }
        let (neural, trainer) = learner.as_mut().expect("learner exists");
        let (obs_n, act_f) = training_arrays(&neural.policy, &obs, &act)?;
        let losses = train(
            &mut neural.policy,
            trainer,
            &obs_n,
            &act_f,
            settings.epochs_per_iteration,
            settings.bc.batch_size,
            &mut rng,
        )?;
        let eval = evaluate(
            tasks,
            neural,
            settings.eval_episodes,
            seed.wrapping_add(EVAL_SEED_OFFSET),
        )?;
        let report = IterationReport {
            iteration,
            beta,
            labels: dataset.steps(),
            train_loss: losses.last().copied().unwrap_or(f64::NAN),
            success_rate: eval.success_rate,
            mean_return: eval.mean_return,
        };
        let flow = progress(&report);
        reports.push(report);
        if let Some(dir) = state_dir {
            save_progress(
                dir,
                seed,
                settings,
                &reports,
                learner.as_ref().expect("learner"),
                &dataset,
            )?;
        }
        if flow.is_break() {
            break;
        }
    }
    let (policy, _) = learner.expect("at least one iteration");
    Ok(DaggerResult {
        policy,
        dataset,
        complete: reports.len() == settings.iterations,
        reports,
        resumed_iterations,
    })
}

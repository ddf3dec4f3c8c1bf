//! DAgger (Ross, Gordon & Bagnell 2011): roll out a mixture that executes the expert's action
//! with probability β and the learner's otherwise, label every visited state with the expert's
//! action, aggregate, retrain; β follows a geometric schedule `β_i = β₀ · decay^i` (applied
//! correctly, unlike the reference code, which kept β₀). Behaviour cloning with the same budget
//! of expert labels is the same loop with β ≡ 1 ([`DaggerSettings::as_bc`]).

//!
//! Collection runs on the episode runner ([`VecEnv::run_episodes`]) over any [`Task`], with
//! any expert ([`Policy`]): each worker gets its own expert from a factory, and the mixture
//! ([`Mixture`]) records the expert's label at every step while executing the chosen action.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::LearnError;
use super::bc::{BcSettings, new_policy, train, training_arrays};
use super::evaluate::evaluate;
use super::policy::NeuralPolicy;
use crate::env::{EpisodeOptions, EpisodeStart, Policy, PolicyError, PolicyInput, VecEnv};
use crate::io::dataset::Dataset;
use crate::nn::BcTrainer;
use crate::seeds::{self, Stream};
use crate::sim::State;
use crate::task::Task;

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

/// The DAgger roll-out policy: at every step the expert labels the state; the executed
/// action is the expert's with probability β (always, before there is a learner) and the
/// learner's otherwise, the choice drawn from the episode's seed
/// ([`crate::seeds::Stream::Mixture`]). [`Policy::label`] gives the expert's action.
pub struct Mixture<E: Policy> {
    expert: E,
    learner: Option<NeuralPolicy>,
    beta: f64,
    label: Vec<f64>,
    rng: ChaCha8Rng,
}

impl<E: Policy> Mixture<E> {
    /// The mixture of `expert` and `learner` (None: the expert alone) with expert
    /// probability `beta`, for actions of `action_dim`.
    pub fn new(expert: E, learner: Option<NeuralPolicy>, beta: f64, action_dim: usize) -> Self {
        Mixture {
            expert,
            learner,
            beta,
            label: vec![0.0; action_dim],
            rng: seeds::rng(0, Stream::Mixture, 0),
        }
    }
}

impl<E: Policy> Policy for Mixture<E> {
    fn name(&self) -> String {
        format!(
            "dagger mixture (beta {}) of {}",
            self.beta,
            self.expert.name()
        )
    }
    fn begin(&mut self, start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
        self.rng = seeds::rng(start.seed, Stream::Mixture, 0);
        self.expert.begin(start)?;
        if let Some(l) = self.learner.as_mut() {
            l.begin(start)?;
        }
        Ok(())
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        self.expert.act(input, &mut self.label)?;
        let draw: f64 = self.rng.random();
        match self.learner.as_mut() {
            Some(learner) if draw >= self.beta => learner.act(input, action)?,
            _ => action.copy_from_slice(&self.label),
        }
        Ok(())
    }
    fn label(&self) -> Option<&[f64]> {
        Some(&self.label)
    }
}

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

/// What a DAgger run saves after every iteration in its state directory.
#[derive(serde::Serialize, serde::Deserialize)]
struct SavedProgress {
    seed: u64,
    task: String,
    expert: String,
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
    identity: (&str, &str),
    settings: &DaggerSettings,
    reports: &[IterationReport],
    learner: &(NeuralPolicy, BcTrainer),
    dataset: &Dataset,
) -> Result<(), LearnError> {
    let staging = crate::io::state_dir::StateDir::new(dir)
        .begin(&format!("iteration-{:06}", reports.len()))?;
    let snap = staging.path();
    let (policy, trainer) = learner;
    crate::io::checkpoint::save_policy(
        &snap.join(POLICY_FILE),
        &policy.policy,
        None,
        serde_json::Value::Null,
    )?;
    crate::io::checkpoint::save_vectors(
        &snap.join(ADAM_FILE),
        &[
            ("adam.m", trainer.adam.moments().0),
            ("adam.v", trainer.adam.moments().1),
        ],
    )?;
    dataset.save(&snap.join(DATA_FILE))?;
    let progress = SavedProgress {
        seed,
        task: identity.0.to_string(),
        expert: identity.1.to_string(),
        settings: settings.clone(),
        reports: reports.to_vec(),
        adam_steps: trainer.adam.steps(),
    };
    super::write_progress(&snap.join(PROGRESS_FILE), &progress)?;
    // The commit point: the iteration is saved as a whole or not at all.
    staging.commit()?;
    Ok(())
}

type Resumed = (Vec<IterationReport>, (NeuralPolicy, BcTrainer), Dataset);

fn load_progress(
    dir: &std::path::Path,
    seed: u64,
    identity: (&str, &str),
    settings: &DaggerSettings,
) -> Result<Option<Resumed>, LearnError> {
    let Some(snap) = crate::io::state_dir::StateDir::new(dir).committed(PROGRESS_FILE)? else {
        return Ok(None);
    };
    let saved: SavedProgress = super::read_progress(&snap.join(PROGRESS_FILE))?;
    if saved.seed != seed
        || saved.settings != *settings
        || (saved.task.as_str(), saved.expert.as_str()) != identity
    {
        let differs = super::settings_note(&saved.settings, settings);
        return Err(LearnError::ResumeMismatch {
            dir: dir.to_path_buf(),
            saved: format!(
                "of task {} with expert {}, seed {}{differs}",
                saved.task, saved.expert, saved.seed
            ),
            current: format!("of {} with {}, seed {seed}", identity.0, identity.1),
        });
    }
    let (policy, _) = crate::io::checkpoint::load_policy(&snap.join(POLICY_FILE))?;
    let mut trainer = BcTrainer::new(&policy, settings.bc.loss, settings.bc.adam)?;
    let adam_path = snap.join(ADAM_FILE);
    let vectors = crate::io::checkpoint::load_vectors(&adam_path)?;
    let get = |name: &str| super::saved_vector(&vectors, name, None, &adam_path);
    trainer
        .adam
        .restore(get("adam.m")?, get("adam.v")?, saved.adam_steps)?;
    let dataset = Dataset::load(&snap.join(DATA_FILE))?;
    Ok(Some((
        saved.reports,
        (NeuralPolicy::new(policy), trainer),
        dataset,
    )))
}

/// DAgger on the environments `envs` with experts from `make_expert` (one per worker; it
/// must label any condition of the task), seeded `seed`; `progress` sees every iteration's
/// report and the learner after it, and may stop the run after it (`ControlFlow::Break`, e.g. on an interrupt; the
/// state is saved first). With `state_dir`, the learner, the optimizer, the aggregated data and
/// the reports are saved there after every iteration, and a run started on a directory holding
/// a saved state (same task, expert, seed and settings) continues after its last complete
/// iteration with the same numbers an uninterrupted run would produce.
///
/// Episodes in which the learner drove the simulation unstable are dropped with their labels
/// (a warning is logged); an expert that fails on its own is an error.
///
/// Errors: [`LearnError::Setting`] if a setting is out of range;
/// [`LearnError::ResumeMismatch`] if a saved state is of another run; [`LearnError::Policy`] if an expert cannot be made; [`LearnError::Episode`] if the
/// expert alone fails an episode; training and file errors.
pub fn dagger<'e, T: Task>(
    envs: &mut VecEnv<T>,
    make_expert: &(dyn Fn() -> Result<Box<dyn Policy + Send + 'e>, PolicyError> + Sync),
    settings: &DaggerSettings,
    seed: u64,
    state_dir: Option<&std::path::Path>,
    mut progress: impl FnMut(&IterationReport, &NeuralPolicy) -> std::ops::ControlFlow<()>,
) -> Result<DaggerResult, LearnError> {
    crate::settings::Validate::validate(settings)?;
    let task = envs.task();
    let (od, ad) = (task.obs_dim(), task.action_dim());
    let task_name = task.name().to_string();
    let state_dim = State::flat_len(&task.model().sizes()) + task.params().len();
    let expert_name = make_expert()?.name();
    let identity = (task_name.as_str(), expert_name.as_str());
    let metadata = serde_json::json!({
        "task": task_name,
        "expert": expert_name,
        "collection": if settings.beta_decay == 1.0 && settings.beta0 == 1.0 { "bc" } else { "dagger" },
        "settings": settings,
        "seed": seed,
        "initial_state_layout": "State::to_flat followed by the task's reset parameters",
    });
    let mut dataset = Dataset::new(od, ad, state_dim, metadata);
    let mut learner: Option<(NeuralPolicy, BcTrainer)> = None;
    let mut reports = Vec::with_capacity(settings.iterations);
    if let Some(dir) = state_dir {
        if let Some((saved_reports, saved_learner, saved_data)) =
            load_progress(dir, seed, identity, settings)?
        {
            reports = saved_reports;
            learner = Some(saved_learner);
            dataset = saved_data;
        }
    }
    let resumed_iterations = reports.len();
    for iteration in resumed_iterations..settings.iterations {
        let mut rng = seeds::rng(seed, Stream::Training, iteration as u64);
        let beta = settings.beta(iteration);
        let current = learner.as_ref().map(|(p, _)| p.clone());
        let options = EpisodeOptions::new(settings.episodes_per_iteration)
            .starting_at(iteration * settings.episodes_per_iteration)
            .recorded();
        let summaries = envs.run_episodes(
            seed,
            options,
            |_| Ok(Mixture::new(make_expert()?, current.clone(), beta, ad)),
            &|_| {},
        )?;
        for s in summaries {
            match (&s.error, s.record) {
                (None, Some(record)) => dataset.push(record)?,
                // The learner drove the simulation unstable: the labels so far are lost with
                // the episode; collection goes on.
                (Some(e), _) if current.is_some() && beta < 1.0 => {
                    tracing::warn!("DAgger episode {} failed: {e}", s.episode);
                }
                (Some(e), _) => {
                    return Err(LearnError::Episode {
                        episode: s.episode,
                        message: e.clone(),
                    });
                }
                (None, None) => unreachable!("episodes are recorded"),
            }
        }
        let (obs, act) = dataset.flat();
        if learner.is_none() {
            let mut init_rng = seeds::rng(seed, Stream::Init, 0);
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
        let eval = evaluate(envs, &*neural, settings.eval_episodes, seed)?;
        let report = IterationReport {
            iteration,
            beta,
            labels: dataset.steps(),
            train_loss: losses.last().copied().unwrap_or(f64::NAN),
            success_rate: eval.success_rate,
            mean_return: eval.mean_return,
        };
        let flow = progress(&report, neural);
        reports.push(report);
        if let Some(dir) = state_dir {
            save_progress(
                dir,
                seed,
                identity,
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

impl crate::settings::Validate for DaggerSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{at_least, within};
        at_least("iterations", self.iterations, 1)?;
        at_least("episodes_per_iteration", self.episodes_per_iteration, 1)?;
        within("beta0", self.beta0, 0.0, 1.0)?;
        within("beta_decay", self.beta_decay, 0.0, 1.0)?;
        at_least("epochs_per_iteration", self.epochs_per_iteration, 1)?;
        at_least("eval_episodes", self.eval_episodes, 1)?;
        self.bc.validate().map_err(|e| e.within("bc"))
    }
}

//! Policy gradients on the neural Gaussian policy, on any [`Task`] through the episode runner:
//! REINFORCE, NPG, DAPG and PPO (spec adroit.md §2, dmp_mimic_pg.md §5).
//!
//! One iteration k:
//! 1. **sample** N trajectories with the stochastic policy on the [`VecEnv`] (episode i of
//!    iteration k seeded from `(seed, k, i)`: the same numbers on any thread count);
//! 2. **advantages**: discounted returns-to-go minus the baseline, or GAE(γ, λ) with the
//!    learned value baseline, standardized over the batch ([`batch`], [`baseline`]);
//! 3. **update** the policy ([`reinforce`], [`npg`], [`dapg`], [`ppo`]);
//! 4. **refit** the value baseline on the batch's returns (after the update, as mjrl);
//! 5. **evaluate** the mean-action policy on `eval_episodes` episodes.
//!
//! [`train`] runs the iterations, saving the learner after each one into a state directory
//! (policy, value function, optimizer moments, metrics; `progress.json` written last marks
//! the iteration complete), and a run started on a directory with a saved state of the same
//! run continues after its last complete iteration with the numbers an uninterrupted run
//! gives. The iteration budget and the success to stop at may differ on the rerun (a larger
//! budget extends the run); every other setting must match.
//!
//! Files: `batch` (samples, returns, GAE), `baseline`, `parallel` (batch sums in fixed
//! chunks), one per learner.

pub mod baseline;
pub mod batch;
pub mod dapg;
pub mod npg;
pub mod parallel;
pub mod ppo;
pub mod reinforce;

use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};

pub use baseline::{BaselineKind, ValueBaseline, ValueSettings};
pub use batch::{Batch, discounted_returns, gae, standardize};
pub use dapg::{DapgSettings, DapgVariant};
pub use npg::{NpgSettings, NpgStep};
pub use ppo::PpoSettings;
pub use reinforce::ReinforceSettings;

use super::LearnError;
use super::policy::NeuralPolicy;
use crate::env::{EpisodeOptions, VecEnv};
use crate::nn::{Activation, Adam, GaussianPolicy};
use crate::seeds::{self, Stream};
use crate::settings::{SettingError, Validate};
use crate::task::Task;

/// Which learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// REINFORCE with a baseline and Adam.
    Reinforce,
    /// Natural policy gradient.
    Npg,
    /// Demo-augmented NPG.
    Dapg,
    /// PPO.
    Ppo,
}

impl Algorithm {
    /// The command's name.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Reinforce => "reinforce",
            Algorithm::Npg => "npg",
            Algorithm::Dapg => "dapg",
            Algorithm::Ppo => "ppo",
        }
    }
}

/// The policy a run starts from when it is not behaviour-cloned (mjrl's defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolicySettings {
    /// Hidden widths. Default [32, 32].
    pub hidden: Vec<usize>,
    /// Hidden activation. Default tanh.
    pub activation: Activation,
    /// Initial log σ (from scratch). Default 0.
    pub init_log_std: f64,
}

impl Default for PolicySettings {
    fn default() -> Self {
        PolicySettings {
            hidden: vec![32, 32],
            activation: Activation::Tanh,
            init_log_std: 0.0,
        }
    }
}

/// Settings of a policy-gradient run. In a config file (`[pg]`), missing fields take their
/// defaults and unknown ones are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PgSettings {
    /// Iterations at most. Default 100.
    pub iterations: usize,
    /// Trajectories sampled per iteration. Default 200.
    pub trajectories: usize,
    /// Discount γ. Default 0.995.
    pub gamma: f64,
    /// GAE λ (with the value baseline). Default 0.97.
    pub gae_lambda: f64,
    /// The baseline. Default the learned value function.
    pub baseline: BaselineKind,
    /// Standardize the advantages over the batch. Default true.
    pub standardize: bool,
    /// Mean-action evaluation episodes after every iteration (0: none). Default 10.
    pub eval_episodes: usize,
    /// Stop once the sampled (stochastic) success rate reaches this (the DAPG table's 0.9);
    /// none: run every iteration. Default none.
    pub stop_at_success: Option<f64>,
    /// The policy started from scratch.
    pub policy: PolicySettings,
    /// The value baseline.
    pub value: ValueSettings,
    /// REINFORCE.
    pub reinforce: ReinforceSettings,
    /// NPG (and DAPG's step).
    pub npg: NpgSettings,
    /// DAPG.
    pub dapg: DapgSettings,
    /// PPO.
    pub ppo: PpoSettings,
}

impl Default for PgSettings {
    fn default() -> Self {
        PgSettings {
            iterations: 100,
            trajectories: 200,
            gamma: 0.995,
            gae_lambda: 0.97,
            baseline: BaselineKind::Value,
            standardize: true,
            eval_episodes: 10,
            stop_at_success: None,
            policy: PolicySettings::default(),
            value: ValueSettings::default(),
            reinforce: ReinforceSettings::default(),
            npg: NpgSettings::default(),
            dapg: DapgSettings::default(),
            ppo: PpoSettings::default(),
        }
    }
}

impl Validate for PgSettings {
    fn validate(&self) -> Result<(), SettingError> {
        use crate::settings::count_within;
        use crate::settings::within;
        count_within("iterations", self.iterations, 1, 1_000_000)?;
        count_within("trajectories", self.trajectories, 1, 1_000_000)?;
        count_within("eval_episodes", self.eval_episodes, 0, 1_000_000)?;
        within("gamma", self.gamma, 0.0, 1.0)?;
        within("gae_lambda", self.gae_lambda, 0.0, 1.0)?;
        if let Some(s) = self.stop_at_success {
            within("stop_at_success", s, 0.0, 1.0)?;
        }
        crate::settings::network("policy.hidden", &self.policy.hidden, true)?;
        crate::settings::finite("policy.init_log_std", self.policy.init_log_std)?;
        self.value.validate().map_err(|e| e.within("value"))?;
        self.reinforce
            .adam
            .validate()
            .map_err(|e| SettingError::new("reinforce.adam", "", e.to_string()))?;
        self.npg.validate().map_err(|e| e.within("npg"))?;
        self.dapg.validate().map_err(|e| e.within("dapg"))?;
        self.ppo.validate().map_err(|e| e.within("ppo"))?;
        self.ppo
            .adam
            .validate()
            .map_err(|e| SettingError::new("ppo.adam", "", e.to_string()))
    }
}

/// One iteration's figures (a row of `metrics.jsonl`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationMetrics {
    /// Iteration (from 1): the policy was updated this many times after it.
    pub iteration: usize,
    /// Mean undiscounted return of the sampled trajectories.
    pub return_mean: f64,
    /// Smallest.
    pub return_min: f64,
    /// Largest.
    pub return_max: f64,
    /// Success rate of the sampled (stochastic) trajectories: the policy before this update.
    pub success_stochastic: f64,
    /// Success rate of the mean-action policy after this update (none without evaluation).
    pub success_deterministic: Option<f64>,
    /// Its mean return (none without evaluation, or if no evaluation episode ran to its end).
    pub eval_return: Option<f64>,
    /// Realized mean KL(old ‖ new) of the update.
    pub kl: f64,
    /// KL the update aimed at (NPG/DAPG: the quadratic model's; none otherwise).
    pub predicted_kl: Option<f64>,
    /// Entropy of the policy after the update (nats).
    pub entropy: f64,
    /// Value function's relative squared error before its refit (none without one).
    pub value_error_before: Option<f64>,
    /// After.
    pub value_error_after: Option<f64>,
    /// DAPG's demonstration weight (0 otherwise).
    pub demo_weight: f64,
    /// REINFORCE: the variance of this batch's gradient estimate, `tr Cov(g_i) / N` over the
    /// trajectories' gradients (none for the other learners).
    pub gradient_variance: Option<f64>,
    /// Samples (control steps) so far.
    pub samples: usize,
    /// Episodes of this batch that stopped on an error.
    pub failed_episodes: usize,
    /// Seconds sampling.
    pub time_sampling: f64,
    /// Seconds fitting the value function.
    pub time_value: f64,
    /// Seconds in the policy update.
    pub time_update: f64,
    /// Seconds evaluating.
    pub time_eval: f64,
}

/// Demonstrations for DAPG: raw observations and actions (rows × dims).
#[derive(Debug, Clone, Default)]
pub struct Demos {
    /// Observations (rows × obs_dim).
    pub observations: Vec<f64>,
    /// Actions (rows × act_dim).
    pub actions: Vec<f64>,
}

/// The result of [`train`].
#[derive(Debug, Clone)]
pub struct PgResult {
    /// The final policy.
    pub policy: GaussianPolicy<f32>,
    /// Every iteration's metrics (resumed ones included).
    pub history: Vec<IterationMetrics>,
    /// Policy updates after which the sampled success first reached the target of
    /// `stop_at_success` (or 0.9 when it is unset), if it did.
    pub iterations_to_target: Option<usize>,
    /// Iterations taken from a saved state.
    pub resumed_iterations: usize,
}

/// A fresh policy for `task` from `settings.policy` (seeded by `seed`, identity
/// normalization).
///
/// Errors: [`LearnError::Nn`] for a bad architecture.
pub fn new_policy<T: Task>(
    task: &T,
    settings: &PgSettings,
    seed: u64,
) -> Result<GaussianPolicy<f32>, LearnError> {
    let mut rng = seeds::rng(seed, Stream::Init, 0);
    Ok(GaussianPolicy::new(
        task.obs_dim(),
        task.action_dim(),
        &settings.policy.hidden,
        settings.policy.activation,
        settings.policy.init_log_std,
        &mut rng,
    )?)
}

/// The learner between iterations: everything a resumed run needs.
struct Learner {
    policy: GaussianPolicy<f32>,
    value: Option<ValueBaseline>,
    adam: Option<Adam<f32>>,
    history: Vec<IterationMetrics>,
}

/// Samples iteration `iteration`'s trajectories.
///
/// Errors: [`LearnError::Policy`] if the episodes cannot run.
pub fn sample<T: Task>(
    envs: &mut VecEnv<T>,
    policy: &GaussianPolicy<f32>,
    trajectories: usize,
    seed: u64,
    iteration: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Batch, LearnError> {
    let actor = NeuralPolicy::new(policy.clone());
    let episodes = envs.run_episodes(
        seeds::derive(seed, Stream::Sampling, iteration as u64),
        EpisodeOptions::new(trajectories).recorded().sampled(),
        |_| Ok(actor.clone()),
        progress,
    )?;
    Batch::from_episodes(&episodes, policy)
}

/// A batch's advantages, its returns-to-go and (with the learned baseline) the values the
/// advantages were computed from.
#[derive(Debug, Clone, PartialEq)]
pub struct Advantages {
    /// Advantages of every row (standardized if the settings say so).
    pub advantages: Vec<f64>,
    /// Discounted returns-to-go of every row.
    pub returns: Vec<f64>,
    /// The value baseline's predictions (none for the other baselines).
    pub values: Option<Vec<f64>>,
}

/// Advantages of a batch under the settings' baseline, and the returns-to-go.
///
/// Errors: [`LearnError::Nn`] from the value function.
pub fn advantages(
    batch: &Batch,
    settings: &PgSettings,
    value: Option<&mut ValueBaseline>,
) -> Result<Advantages, LearnError> {
    let returns = batch.returns(settings.gamma);
    let mut values = None;
    let mut adv = match (settings.baseline, value) {
        (BaselineKind::Value, Some(v)) => {
            let features = baseline::batch_features(batch);
            let b = v.predict(&features, batch.len())?;
            let a = batch.gae(&b, settings.gamma, settings.gae_lambda);
            values = Some(b);
            a
        }
        (kind, _) => {
            let b = baseline::fixed_values(kind, batch, &returns);
            returns.iter().zip(&b).map(|(r, b)| r - b).collect()
        }
    };
    if settings.standardize {
        standardize(&mut adv);
    }
    Ok(Advantages {
        advantages: adv,
        returns,
        values,
    })
}

const PROGRESS_FILE: &str = "progress.json";
const POLICY_FILE: &str = "policy.safetensors";
const VECTORS_FILE: &str = "learner.safetensors";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct SavedProgress {
    task: String,
    algorithm: Algorithm,
    seed: u64,
    settings: PgSettings,
    history: Vec<IterationMetrics>,
    value_adam_steps: u64,
    policy_adam_steps: u64,
}

fn save(
    dir: &Path,
    identity: (&str, Algorithm, u64),
    settings: &PgSettings,
    learner: &Learner,
) -> Result<(), LearnError> {
    let staging = crate::io::state_dir::StateDir::new(dir)
        .begin(&format!("iteration-{:06}", learner.history.len()))?;
    let snap = staging.path();
    crate::io::checkpoint::save_policy(
        &snap.join(POLICY_FILE),
        &learner.policy,
        Some(identity.0),
        serde_json::Value::Null,
    )?;
    let mut vectors: Vec<(&str, &[f32])> = Vec::new();
    if let Some(v) = &learner.value {
        vectors.push(("value.params", &v.value.params));
        vectors.push(("value.adam.m", v.value.adam().moments().0));
        vectors.push(("value.adam.v", v.value.adam().moments().1));
    }
    if let Some(a) = &learner.adam {
        vectors.push(("policy.adam.m", a.moments().0));
        vectors.push(("policy.adam.v", a.moments().1));
    }
    if !vectors.is_empty() {
        crate::io::checkpoint::save_vectors(&snap.join(VECTORS_FILE), &vectors)?;
    }
    let progress = SavedProgress {
        task: identity.0.to_string(),
        algorithm: identity.1,
        seed: identity.2,
        settings: settings.clone(),
        history: learner.history.clone(),
        value_adam_steps: learner.value.as_ref().map_or(0, |v| v.value.adam().steps()),
        policy_adam_steps: learner.adam.as_ref().map_or(0, |a| a.steps()),
    };
    super::write_progress(&snap.join(PROGRESS_FILE), &progress)?;
    // The commit point: the iteration is saved as a whole or not at all.
    staging.commit()?;
    Ok(())
}

/// Loads a saved learner into `learner` (whose value function and optimizer have the run's
/// shapes). Returns false if the directory holds no saved state.
fn load(
    dir: &Path,
    identity: (&str, Algorithm, u64),
    settings: &PgSettings,
    learner: &mut Learner,
) -> Result<bool, LearnError> {
    let Some(snap) = crate::io::state_dir::StateDir::new(dir).committed(PROGRESS_FILE)? else {
        return Ok(false);
    };
    let saved: SavedProgress = super::read_progress(&snap.join(PROGRESS_FILE))?;
    // The budget (iterations, the success to stop at) may grow on a rerun: the iterations
    // already run do not depend on it.
    let mut comparable = saved.settings.clone();
    comparable.iterations = settings.iterations;
    comparable.stop_at_success = settings.stop_at_success;
    if (saved.task.as_str(), saved.algorithm, saved.seed) != identity || comparable != *settings {
        let differs = super::settings_note(&comparable, settings);
        return Err(LearnError::ResumeMismatch {
            dir: dir.to_path_buf(),
            saved: format!(
                "{} on {} with seed {}{differs}",
                saved.algorithm.name(),
                saved.task,
                saved.seed
            ),
            current: format!(
                "{} on {} with seed {}",
                identity.1.name(),
                identity.0,
                identity.2
            ),
        });
    }
    let expected = crate::io::checkpoint::Architecture {
        obs_dim: learner.policy.obs_dim(),
        act_dim: learner.policy.act_dim(),
        hidden: learner.policy.mlp().hidden().to_vec(),
        activation: learner.policy.mlp().activation(),
    };
    let (policy, _) =
        crate::io::checkpoint::load_policy_expecting(&snap.join(POLICY_FILE), &expected)?;
    learner.policy = policy;
    if learner.value.is_some() || learner.adam.is_some() {
        let vpath = snap.join(VECTORS_FILE);
        let vectors = crate::io::checkpoint::load_vectors(&vpath)?;
        let get = |name: &str, len: usize| super::saved_vector(&vectors, name, Some(len), &vpath);
        if let Some(v) = &mut learner.value {
            let n = v.value.params.len();
            v.value.params = get("value.params", n)?;
            let (m, s) = (get("value.adam.m", n)?, get("value.adam.v", n)?);
            v.value.adam_mut().restore(m, s, saved.value_adam_steps)?;
        }
        if let Some(a) = &mut learner.adam {
            let n = a.moments().0.len();
            let (m, s) = (get("policy.adam.m", n)?, get("policy.adam.v", n)?);
            a.restore(m, s, saved.policy_adam_steps)?;
        }
    }
    learner.history = saved.history;
    Ok(true)
}

/// Trains `initial` with `algorithm` on `envs`, seeded `seed`: see the module's docs.
/// `demos` (DAPG) are normalized by the policy's own normalization (set by behaviour cloning).
/// `progress` sees every iteration's metrics and the updated policy, and may stop the run after it
/// (`ControlFlow::Break`; the state is saved first); `episode_progress` is told of every
/// finished sampled episode.
///
/// Errors: [`LearnError::Setting`]; [`LearnError::Corrupt`] for DAPG without demonstrations;
/// [`LearnError::ResumeMismatch`] for a saved state of another run; sampling, training and
/// file errors.
#[allow(clippy::too_many_arguments)]
pub fn train<T: Task>(
    envs: &mut VecEnv<T>,
    algorithm: Algorithm,
    settings: &PgSettings,
    initial: GaussianPolicy<f32>,
    demos: Option<&Demos>,
    seed: u64,
    state_dir: Option<&Path>,
    episode_progress: &(dyn Fn(usize) + Sync),
    mut progress: impl FnMut(&IterationMetrics, &GaussianPolicy<f32>) -> ControlFlow<()>,
) -> Result<PgResult, LearnError> {
    settings.validate()?;
    let task_name = envs.task().name();
    let identity = (task_name, algorithm, seed);
    let mut learner = Learner {
        value: match settings.baseline {
            BaselineKind::Value => Some(ValueBaseline::new(
                initial.obs_dim(),
                &settings.value,
                &mut seeds::rng(seed, Stream::Init, 1),
            )?),
            _ => None,
        },
        adam: match algorithm {
            Algorithm::Reinforce => Some(Adam::new(initial.num_params(), settings.reinforce.adam)?),
            Algorithm::Ppo => Some(Adam::new(initial.num_params(), settings.ppo.adam)?),
            Algorithm::Npg | Algorithm::Dapg => None,
        },
        policy: initial,
        history: Vec::new(),
    };
    let resumed = match state_dir {
        Some(dir) => load(dir, identity, settings, &mut learner)?,
        None => false,
    };
    let resumed_iterations = if resumed { learner.history.len() } else { 0 };
    let demo_arrays = match (algorithm, demos) {
        (Algorithm::Dapg, Some(d)) if settings.dapg.lambda0 > 0.0 => {
            let mut obs = Vec::new();
            learner.policy.normalize_obs(&d.observations, &mut obs)?;
            Some((
                obs,
                d.actions.iter().map(|a| *a as f32).collect::<Vec<f32>>(),
            ))
        }
        (Algorithm::Dapg, None) if settings.dapg.lambda0 > 0.0 => {
            return Err(LearnError::Corrupt {
                path: std::path::PathBuf::from("<demonstrations>"),
                reason: "DAPG with lambda0 > 0 needs demonstrations".into(),
            });
        }
        _ => None,
    };
    let target = settings.stop_at_success.unwrap_or(0.9);
    let reached = |h: &[IterationMetrics]| {
        h.iter()
            .find(|m| m.success_stochastic >= target)
            .map(|m| m.iteration - 1)
    };
    let mut samples = learner.history.last().map_or(0, |m| m.samples);
    for k in learner.history.len()..settings.iterations {
        if settings.stop_at_success.is_some() && reached(&learner.history).is_some() {
            break;
        }
        let t0 = Instant::now();
        let batch = sample(
            envs,
            &learner.policy,
            settings.trajectories,
            seed,
            k,
            episode_progress,
        )?;
        let time_sampling = t0.elapsed().as_secs_f64();
        samples += batch.len();
        let t1 = Instant::now();
        let Advantages {
            advantages: adv,
            returns,
            values,
        } = advantages(&batch, settings, learner.value.as_mut())?;
        let mut demo_weight = 0.0;
        let mut gradient_variance = None;
        let (kl, predicted_kl) = match algorithm {
            Algorithm::Npg | Algorithm::Dapg => {
                let demo = match &demo_arrays {
                    Some((o, a)) => {
                        demo_weight = dapg::demo_weight(&settings.dapg, k, &adv);
                        Some(npg::DemoTerm {
                            obs_normalized: o,
                            actions: a,
                            weight: demo_weight,
                        })
                    }
                    None => None,
                };
                let step = npg::npg_step(
                    &mut learner.policy,
                    &batch.obs_normalized,
                    &batch.actions,
                    &adv,
                    demo,
                    &settings.npg,
                );
                (step.kl, Some(step.predicted_kl))
            }
            Algorithm::Reinforce => {
                gradient_variance =
                    Some(reinforce::gradient_variance(&learner.policy, &batch, &adv));
                let adam = learner.adam.as_mut().expect("REINFORCE has an optimizer");
                let (kl, _) = reinforce::step(
                    &mut learner.policy,
                    adam,
                    &batch.obs_normalized,
                    &batch.actions,
                    &adv,
                    batch.episodes.len(),
                )?;
                (kl, None)
            }
            Algorithm::Ppo => {
                let adam = learner.adam.as_mut().expect("PPO has an optimizer");
                let report = ppo::update(
                    &mut learner.policy,
                    adam,
                    &batch.obs_normalized,
                    &batch.actions,
                    &adv,
                    &settings.ppo,
                    &mut seeds::rng(seed, Stream::Training, 2 * k as u64 + 1),
                )?;
                (report.kl, None)
            }
        };
        let time_update = t1.elapsed().as_secs_f64();
        let t2 = Instant::now();
        let (value_error_before, value_error_after) = match &mut learner.value {
            Some(v) => {
                let features = baseline::batch_features(&batch);
                let clip = (algorithm == Algorithm::Ppo && settings.ppo.value_clip > 0.0)
                    .then(|| values.as_deref().map(|o| (o, settings.ppo.value_clip)))
                    .flatten();
                let (a, b) = v.fit(
                    &features,
                    &returns,
                    clip,
                    &mut seeds::rng(seed, Stream::Training, 2 * k as u64),
                )?;
                (Some(a), Some(b))
            }
            None => (None, None),
        };
        let time_value = t2.elapsed().as_secs_f64();
        let t3 = Instant::now();
        let (success_deterministic, eval_return) = if settings.eval_episodes > 0 {
            let e = envs.run_episodes(
                seeds::derive(seed, Stream::Evaluation, k as u64 + 1),
                EpisodeOptions::new(settings.eval_episodes),
                |_| Ok(NeuralPolicy::new(learner.policy.clone())),
                &|_| {},
            )?;
            let ev = crate::env::Evaluation::of(&e);
            (
                Some(ev.success_rate),
                ev.mean_return.is_finite().then_some(ev.mean_return),
            )
        } else {
            (None, None)
        };
        let time_eval = t3.elapsed().as_secs_f64();
        let r = &batch.episode_returns;
        let metrics = IterationMetrics {
            iteration: k + 1,
            return_mean: r.iter().sum::<f64>() / r.len().max(1) as f64,
            return_min: r.iter().copied().fold(f64::INFINITY, f64::min),
            return_max: r.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            success_stochastic: batch.success_rate(),
            success_deterministic,
            eval_return,
            kl,
            predicted_kl,
            entropy: parallel::entropy(&learner.policy),
            value_error_before,
            value_error_after,
            demo_weight,
            gradient_variance,
            samples,
            failed_episodes: batch.failed,
            time_sampling,
            time_value,
            time_update,
            time_eval,
        };
        learner.history.push(metrics);
        if let Some(dir) = state_dir {
            save(dir, identity, settings, &learner)?;
        }
        if let Some(m) = learner.history.last() {
            if progress(m, &learner.policy).is_break() {
                break;
            }
        }
    }
    Ok(PgResult {
        iterations_to_target: reached(&learner.history),
        policy: learner.policy,
        history: learner.history,
        resumed_iterations,
    })
}

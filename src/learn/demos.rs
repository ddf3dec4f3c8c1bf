//! Expert demonstrations recorded into a dataset file: the expert's episodes on the episode
//! runner ([`VecEnv`]), its clean actions the labels — under DART noise on its executed actions
//! when asked ([`NoisyExpert`]) —, appended to an existing file with the episode numbering (and
//! so the seeds) continuing after its episodes, saved after every batch (an interrupted
//! recording keeps its complete batches and a rerun adds the rest), and with `successful_only`
//! only the episodes that met the task's success rule, run until that many succeeded (at most
//! [`ATTEMPTS_PER_DEMO`] × as many in all).

use std::path::Path;

use super::LearnError;
use super::experts::{DemoNoise, NoisyExpert};
use crate::env::{EpisodeOptions, EpisodeSummary, Policy, PolicyError, VecEnv};
use crate::io::dataset::Dataset;
use crate::task::Task;

/// Makes one expert (called once per worker of the episode runner).
pub type ExpertFactory<'e> =
    dyn Fn() -> Result<Box<dyn Policy + Send + 'e>, PolicyError> + Sync + 'e;

/// The dataset metadata key holding the number of the next episode a recording appends.
pub const NEXT_EPISODE: &str = "next_episode";

/// The dataset metadata key holding the [`DemoNoise`] the demonstrations were recorded with.
pub const DEMO_NOISE: &str = "demo_noise";

/// The dataset metadata key saying whether only the expert's successful episodes were kept.
pub const SUCCESSFUL_ONLY: &str = "successful_only";

/// With `successful_only`, how many episodes [`record`] tries per demonstration asked for
/// before it gives up on an expert that rarely succeeds.
pub const ATTEMPTS_PER_DEMO: usize = 4;

/// How the expert's demonstrations are recorded: the noise on its executed actions, and
/// whether only its successful episodes are kept.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DemoRecording {
    /// Noise injected into the executed actions (the labels stay clean).
    pub noise: DemoNoise,
    /// Keep only the episodes that met the task's success rule.
    pub successful_only: bool,
}

impl DemoRecording {
    /// How the demonstrations in `data` (loaded from `path`) were recorded, from its metadata
    /// (`demo_noise`, `successful_only`; a file without them was recorded clean, every
    /// episode kept).
    ///
    /// Errors: [`LearnError::Demos`] for a `demo_noise` entry that is not a noise setting.
    pub fn of(data: &Dataset, path: &Path) -> Result<DemoRecording, LearnError> {
        let noise = match data.metadata.get(DEMO_NOISE) {
            Some(v) => serde_json::from_value(v.clone()).map_err(|e| LearnError::Demos {
                path: path.to_path_buf(),
                message: format!("metadata {DEMO_NOISE}: {e}"),
            })?,
            None => DemoNoise::default(),
        };
        let successful_only = data
            .metadata
            .get(SUCCESSFUL_ONLY)
            .and_then(serde_json::Value::as_bool)
            .unwrap_or(false);
        Ok(DemoRecording {
            noise,
            successful_only,
        })
    }
}

/// The expert as it records: `make_expert`'s, wrapped in a [`NoisyExpert`] (noisy executed
/// actions, clean labels) when `noise` is active.
///
/// Errors: the expert's; a noise setting [`NoisyExpert`] refuses.
pub fn recording_expert<'e>(
    make_expert: &ExpertFactory<'e>,
    noise: DemoNoise,
) -> Result<Box<dyn Policy + Send + 'e>, PolicyError> {
    let expert = make_expert()?;
    Ok(if noise.is_active() {
        Box::new(
            NoisyExpert::new(expert, noise)
                .map_err(|e| PolicyError::Unavailable(format!("learn.demo_noise: {e}")))?,
        )
    } else {
        expert
    })
}

/// What [`record`] records.
#[derive(Debug, Clone)]
pub struct RecordSpec {
    /// Demonstrations to add (≥ 1): episodes run, or with `successful_only` successful ones.
    pub episodes: usize,
    /// The run's seed (episode `i` is reset with [`crate::env::episode_seed`]`(seed, i)`).
    pub seed: u64,
    /// The noise and the successful-only rule.
    pub recording: DemoRecording,
    /// The dataset's metadata (task, expert, seed …; the recording's keys [`DEMO_NOISE`] and
    /// [`SUCCESSFUL_ONLY`] are set from `recording`).
    pub metadata: serde_json::Value,
}

/// Why an episode was not recorded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Skipped {
    /// It stopped with an error (its summary says which).
    Failed,
    /// It did not meet the task's success rule (with `successful_only`).
    Unsuccessful,
}

/// What [`record`] did.
#[derive(Debug, Clone)]
pub struct Recorded {
    /// The whole file as saved (the episodes it held and those added).
    pub dataset: Dataset,
    /// Every episode run this time, recorded or not, in order.
    pub summaries: Vec<EpisodeSummary>,
    /// Episodes added to the file.
    pub kept: usize,
    /// Whether `stop` ended the recording before it had the episodes asked for.
    pub interrupted: bool,
}

/// Records `spec.episodes` demonstrations of the expert `make_expert` makes on `envs` into the
/// dataset file `path` (extending it if it exists; saved after every batch), the episodes
/// numbered on from the file's [`NEXT_EPISODE`]. With noise, the expert's sampled (noisy)
/// action is executed and its clean action recorded. `skipped(summary, why)` is told of every
/// episode not recorded, `progress(kept)` after every episode, and `stop()` ends the recording
/// after the running episodes (their batch is saved). With `successful_only`, a recording
/// that ran [`ATTEMPTS_PER_DEMO`] × `episodes` episodes without as many successes stops there
/// ([`Recorded::kept`] says how many it has).
///
/// Errors: [`LearnError::Demos`] for zero episodes or a file recorded with other noise or
/// another successful-only rule (nothing is run then); the dataset's, the expert's.
#[allow(clippy::too_many_arguments)]
pub fn record<T: Task>(
    envs: &mut VecEnv<T>,
    make_expert: &ExpertFactory<'_>,
    path: &Path,
    spec: &RecordSpec,
    state_dim: usize,
    skipped: &mut dyn FnMut(&EpisodeSummary, Skipped),
    progress: &(dyn Fn(usize) + Sync),
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Recorded, LearnError> {
    let DemoRecording {
        noise,
        successful_only,
    } = spec.recording;
    let refuse = |message: String| LearnError::Demos {
        path: path.to_path_buf(),
        message,
    };
    if spec.episodes == 0 {
        return Err(refuse("the episodes to record must be at least 1".into()));
    }
    let make = || recording_expert(make_expert, noise);
    // Appending continues the episode numbering from the file's `next_episode` (episodes
    // that failed or were not kept are not recorded but their numbers are used), so a rerun
    // adds new episodes, never the same ones twice. (A failed episode is not retried: with
    // the same seed and expert it fails again.)
    let mut total = if path.exists() {
        Some(Dataset::load(path)?)
    } else {
        None
    };
    if let Some(d) = &total {
        let saved = DemoRecording::of(d, path)?;
        if saved.noise != noise {
            return Err(refuse(format!(
                "recorded with demo noise σ {} ρ {}, this run asks for σ {} ρ {}: give \
                 another --dataset, or the same noise",
                saved.noise.std, saved.noise.correlation, noise.std, noise.correlation
            )));
        }
        if saved.successful_only != successful_only {
            return Err(refuse(format!(
                "recorded {} the expert's unsuccessful episodes, this run asks {}: give \
                 another --dataset, or {} --successful-only",
                if saved.successful_only {
                    "without"
                } else {
                    "with"
                },
                if successful_only {
                    "for successful ones only"
                } else {
                    "for all"
                },
                if saved.successful_only {
                    "pass"
                } else {
                    "drop"
                }
            )));
        }
    }
    let mut next = total.as_ref().map_or(0, |d| {
        d.metadata
            .get(NEXT_EPISODE)
            .and_then(serde_json::Value::as_u64)
            .map_or(d.episodes().len(), |n| n as usize)
    });
    let mut meta = spec.metadata.clone();
    if let Some(m) = meta.as_object_mut() {
        m.insert(
            DEMO_NOISE.into(),
            serde_json::to_value(noise).unwrap_or_default(),
        );
        m.insert(SUCCESSFUL_ONLY.into(), successful_only.into());
    }
    let episodes = spec.episodes;
    let max_attempts = if successful_only {
        ATTEMPTS_PER_DEMO * episodes
    } else {
        episodes
    };
    let task = envs.task().clone();
    let mut summaries: Vec<EpisodeSummary> = Vec::new();
    let mut kept = 0;
    let mut interrupted = false;
    while kept < episodes && summaries.len() < max_attempts && !interrupted {
        let batch = (episodes - kept).min(max_attempts - summaries.len());
        let options = EpisodeOptions::new(batch).starting_at(next).recorded();
        let done = envs.run_episodes_until(
            spec.seed,
            if noise.is_active() {
                options.sampled()
            } else {
                options
            },
            |_| make(),
            &|done| progress(kept + done),
            stop,
        )?;
        interrupted = done.len() < batch;
        let mut data = Dataset::new(task.obs_dim(), task.action_dim(), state_dim, meta.clone());
        for s in &done {
            match (&s.error, &s.record) {
                (Some(_), _) => skipped(s, Skipped::Failed),
                (None, Some(_)) if successful_only && !s.success => {
                    skipped(s, Skipped::Unsuccessful)
                }
                (None, Some(r)) => {
                    data.push(r.clone())?;
                    kept += 1;
                }
                (None, None) => unreachable!("the episodes are recorded"),
            }
        }
        next += done.len();
        summaries.extend(done);
        let mut file = match total.take() {
            Some(mut file) => {
                file.append(&data, path)?;
                file
            }
            None => data,
        };
        if let Some(m) = file.metadata.as_object_mut() {
            m.insert(NEXT_EPISODE.into(), next.into());
        }
        file.save(path)?;
        total = Some(file);
    }
    Ok(Recorded {
        dataset: total.expect("at least one batch ran"),
        summaries,
        kept,
        interrupted,
    })
}

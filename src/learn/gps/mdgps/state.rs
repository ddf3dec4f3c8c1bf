//! An MDGPS run's state after an iteration, saved so that a run resumes where it stopped with
//! the numbers an uninterrupted run gives. One snapshot of the state directory
//! ([`crate::io::state_dir::StateDir`]) holds:
//!
//! - `progress.json`: what the run is (task, seed, settings) and its iterations done;
//! - `state.bin`: everything else the next iteration reads — every condition's controller, η,
//!   policy prior and last fit, cost and linearization; the shared dynamics prior (its
//!   window and mixture, with their generators' positions); the step multiplier; the replayed
//!   samples; the per-iteration figures (CBOR, a binary form of the same types that keeps
//!   every f64 exactly, NaN and infinities too);
//! - `policy.safetensors` (the network) and `adam.safetensors` (its optimizer's moments).
//!
//! The snapshot is written whole or not at all (its directory is committed last).

use std::collections::VecDeque;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{MdgpsIteration, MdgpsSettings, Pool};
use crate::control::dynamics::{DynamicsPrior, LinearGaussianDynamics, MixturePrior};
use crate::control::tvlg::LinearGaussianController;
use crate::learn::LearnError;
use crate::learn::gps::{GpsSettings, IterationCost};
use crate::nn::{BcTrainer, GaussianPolicy};

const PROGRESS_FILE: &str = "progress.json";
const STATE_FILE: &str = "state.bin";
const POLICY_FILE: &str = "policy.safetensors";
const ADAM_FILE: &str = "adam.safetensors";

/// What the run is: compared with the resumed run's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct Identity {
    pub task: String,
    pub seed: u64,
    pub gps: GpsSettings,
    /// The settings, `iterations` aside (a resumed run may ask for more).
    pub settings: MdgpsSettings,
}

#[derive(Serialize, Deserialize)]
struct Progress {
    identity: Identity,
    iterations: usize,
    adam_steps: u64,
}

/// A condition's state between iterations.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct ConditionState {
    pub controller: LinearGaussianController,
    pub eta: f64,
    pub policy_prior: MixturePrior,
    pub previous: Option<(
        LinearGaussianDynamics,
        IterationCost,
        LinearGaussianController,
    )>,
}

/// The run's state between iterations, the network and its optimizer aside.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct RunState {
    pub conditions: Vec<ConditionState>,
    pub prior: Option<DynamicsPrior>,
    pub step_mult: f64,
    pub replay: VecDeque<Vec<Pool>>,
    pub history: Vec<MdgpsIteration>,
}

/// Saves a snapshot after `state.history.len()` iterations into `dir`.
///
/// Errors: [`LearnError::RunDir`], [`LearnError::Checkpoint`], [`LearnError::Corrupt`].
pub(super) fn save(
    dir: &Path,
    identity: &Identity,
    state: &RunState,
    policy: &GaussianPolicy<f32>,
    trainer: &BcTrainer,
) -> Result<(), LearnError> {
    let staging = crate::io::state_dir::StateDir::new(dir)
        .begin(&format!("iteration-{:06}", state.history.len()))?;
    let snap = staging.path();
    crate::io::checkpoint::save_policy(
        &snap.join(POLICY_FILE),
        policy,
        None,
        serde_json::Value::Null,
    )?;
    let (m, v) = trainer.adam.moments();
    crate::io::checkpoint::save_vectors(&snap.join(ADAM_FILE), &[("adam.m", m), ("adam.v", v)])?;
    let path = snap.join(STATE_FILE);
    let mut bytes = Vec::new();
    ciborium::into_writer(state, &mut bytes).map_err(|e| LearnError::Corrupt {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    crate::io::run_dir::write_atomic(&path, &bytes)?;
    let progress = Progress {
        identity: identity.clone(),
        iterations: state.history.len(),
        adam_steps: trainer.adam.steps(),
    };
    crate::learn::write_progress(&snap.join(PROGRESS_FILE), &progress)?;
    staging.commit()?;
    Ok(())
}

/// The last snapshot in `dir` (none in an empty or missing directory): the run state, the
/// network and `trainer` restored to the saved optimizer state.
///
/// Errors: [`LearnError::ResumeMismatch`] for a snapshot of another task, seed or settings;
/// [`LearnError::Corrupt`] for an unreadable, truncated or inconsistent file (its path named);
/// [`LearnError::Io`], [`LearnError::Checkpoint`].
pub(super) fn load(
    dir: &Path,
    identity: &Identity,
    conditions: usize,
    trainer: &mut BcTrainer,
) -> Result<Option<(RunState, GaussianPolicy<f32>)>, LearnError> {
    let Some(snap) = crate::io::state_dir::StateDir::new(dir).committed(PROGRESS_FILE)? else {
        return Ok(None);
    };
    let progress: Progress = crate::learn::read_progress(&snap.join(PROGRESS_FILE))?;
    if progress.identity != *identity {
        let saved = &progress.identity;
        return Err(LearnError::ResumeMismatch {
            dir: dir.to_path_buf(),
            saved: format!(
                "MDGPS on {}, seed {}{}{}",
                saved.task,
                saved.seed,
                crate::learn::settings_note(&saved.settings, &identity.settings),
                crate::learn::settings_note(&saved.gps, &identity.gps)
            ),
            current: format!("MDGPS on {}, seed {}", identity.task, identity.seed),
        });
    }
    let path = snap.join(STATE_FILE);
    let corrupt = |reason: String| LearnError::Corrupt {
        path: path.clone(),
        reason,
    };
    let bytes = std::fs::read(&path).map_err(|source| LearnError::Io {
        path: path.clone(),
        source,
    })?;
    let state: RunState =
        ciborium::from_reader(bytes.as_slice()).map_err(|e| corrupt(e.to_string()))?;
    if state.history.len() != progress.iterations || state.conditions.len() != conditions {
        return Err(corrupt(format!(
            "{} iterations and {} conditions, where progress.json says {} and the task has {}",
            state.history.len(),
            state.conditions.len(),
            progress.iterations,
            conditions
        )));
    }
    let (policy, _) = crate::io::checkpoint::load_policy(&snap.join(POLICY_FILE))?;
    if policy.num_params() != trainer.adam.moments().0.len() {
        return Err(LearnError::Corrupt {
            path: snap.join(POLICY_FILE),
            reason: format!(
                "{} parameters, where the settings' network has {}",
                policy.num_params(),
                trainer.adam.moments().0.len()
            ),
        });
    }
    let adam_path = snap.join(ADAM_FILE);
    let vectors = crate::io::checkpoint::load_vectors(&adam_path)?;
    let n = Some(policy.num_params());
    let get = |name: &str| crate::learn::saved_vector(&vectors, name, n, &adam_path);
    trainer
        .adam
        .restore(get("adam.m")?, get("adam.v")?, progress.adam_steps)?;
    Ok(Some((state, policy)))
}

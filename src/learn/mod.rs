//! Experts label, learners fit, through the one [`crate::env::Policy`] interface and the one
//! episode runner ([`crate::env::VecEnv`]):
//!
//! - [`policy`]: the neural policy;
//! - [`experts`]: the experts as policies: the planning tasks' (TVLG, MPC, planned once per
//!   task condition) and the ADROIT sampling-MPC expert;
//! - [`mpc`]: MPC over any planner as a policy;
//! - [`dmp_policy`]: a movement primitive as a policy on the reach arm;
//! - [`pg`]: policy gradients (REINFORCE, NPG, DAPG, PPO) with baselines and GAE;
//! - [`bc`]: behaviour cloning; [`dagger`]: DAgger (and BC at the same label budget);
//! - [`evaluate`]: success rate and return of a policy over evaluation episodes;
//! - [`gps`]: guided policy search with unknown dynamics (trajectory-centric).

pub mod bc;
pub mod dagger;
pub mod demos;
pub mod dmp_policy;
pub mod evaluate;
pub mod experts;
pub mod gps;
pub mod mpc;
pub mod pg;
pub mod policy;

/// Errors of the learning layer.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// The simulator failed.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// A network operation failed.
    #[error(transparent)]
    Nn(#[from] crate::nn::NnError),
    /// A policy (an expert, the learner) failed or could not be made.
    #[error(transparent)]
    Policy(#[from] crate::env::PolicyError),
    /// An environment could not be made.
    #[error(transparent)]
    Env(#[from] crate::env::EnvError),
    /// The task refused a condition or setting.
    #[error(transparent)]
    Task(#[from] crate::task::TaskError),
    /// Planning an expert failed.
    #[error("planning the expert of condition {condition}: {source}")]
    Plan {
        /// The condition.
        condition: usize,
        /// Why.
        source: crate::task::PlanError,
    },
    /// An episode the expert ran alone failed (nothing to learn from).
    #[error("episode {episode} failed: {message}")]
    Episode {
        /// The episode's index.
        episode: usize,
        /// What stopped it.
        message: String,
    },
    /// A dataset operation failed.
    #[error(transparent)]
    Dataset(#[from] crate::io::dataset::DatasetError),
    /// A demonstration file cannot take this recording (other noise, another rule), or the
    /// recording asks for nothing.
    #[error("{}: {message}", path.display())]
    Demos {
        /// The dataset file.
        path: std::path::PathBuf,
        /// Why.
        message: String,
    },
    /// A run-directory file could not be written.
    #[error(transparent)]
    RunDir(#[from] crate::io::run_dir::RunDirError),
    /// A checkpoint could not be written or read.
    #[error(transparent)]
    Checkpoint(#[from] crate::io::checkpoint::CheckpointError),
    /// A setting is out of range (it names the setting and the value).
    #[error(transparent)]
    Setting(#[from] crate::settings::SettingError),
    /// Fitting the dynamics failed (guided policy search).
    #[error(transparent)]
    Dynamics(#[from] crate::control::dynamics::DynamicsError),
    /// The KL-constrained LQG step failed (guided policy search).
    #[error(transparent)]
    LqgKl(#[from] crate::control::lqg_kl::LqgKlError),
    /// A linear-Gaussian controller refused its inputs (sizes, a Σ that is not positive
    /// definite).
    #[error(transparent)]
    Controller(#[from] crate::control::tvlg::ControllerError),
    /// A file of a saved run could not be written or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A saved run's file is unreadable (bad JSON, a missing entry).
    #[error("{}: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The saved run in `dir` was made by another command: resuming it would mix two runs.
    #[error(
        "{}: the saved run is {saved}; this run is {current}: resume with the same task, \
         expert, seed and config, or use a new --out directory",
        dir.display()
    )]
    ResumeMismatch {
        /// The run's state directory.
        dir: std::path::PathBuf,
        /// What the saved run was (task, expert, seed).
        saved: String,
        /// What this run is.
        current: String,
    },
}

/// `" (settings differ: name: saved …, this run …; …)"` naming every setting in which `saved`
/// and `current` differ, or `""`: the detail of a [`LearnError::ResumeMismatch`].
pub(crate) fn settings_note<S: serde::Serialize>(saved: &S, current: &S) -> String {
    let diff = crate::settings::differences_of(saved, current);
    if diff.is_empty() {
        String::new()
    } else {
        format!(" (settings differ: {})", diff.join("; "))
    }
}

/// Reads a saved run's JSON progress file. Errors: [`LearnError::Io`],
/// [`LearnError::Corrupt`] (not JSON of the expected shape).
pub(crate) fn read_progress<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
) -> Result<T, LearnError> {
    let text = std::fs::read(path).map_err(|source| LearnError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_slice(&text).map_err(|e| LearnError::Corrupt {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// Writes a run's JSON progress file atomically (the commit point of a saved iteration).
/// Errors: [`LearnError::Corrupt`] (unserializable), [`LearnError::RunDir`].
pub(crate) fn write_progress<T: serde::Serialize>(
    path: &std::path::Path,
    progress: &T,
) -> Result<(), LearnError> {
    let json = serde_json::to_vec_pretty(progress).map_err(|e| LearnError::Corrupt {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    Ok(crate::io::run_dir::write_atomic(path, &json)?)
}

/// The vector `name` of a saved vectors file (from [`crate::io::checkpoint::load_vectors`]
/// of `path`), checked to hold `len` values when given. Errors: [`LearnError::Corrupt`].
pub(crate) fn saved_vector(
    vectors: &[(String, Vec<f32>)],
    name: &str,
    len: Option<usize>,
    path: &std::path::Path,
) -> Result<Vec<f32>, LearnError> {
    let corrupt = |reason: String| LearnError::Corrupt {
        path: path.to_path_buf(),
        reason,
    };
    let v = vectors
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, v)| v.clone())
        .ok_or_else(|| corrupt(format!("no vector {name}")))?;
    match len {
        Some(len) if v.len() != len => Err(corrupt(format!(
            "{name} has {} values, {len} expected",
            v.len()
        ))),
        _ => Ok(v),
    }
}

impl From<crate::env::EpisodeError> for LearnError {
    fn from(e: crate::env::EpisodeError) -> LearnError {
        match e {
            crate::env::EpisodeError::Reset(e) | crate::env::EpisodeError::Step(e) => {
                LearnError::Env(e)
            }
            crate::env::EpisodeError::Policy(e) => LearnError::Policy(e),
        }
    }
}

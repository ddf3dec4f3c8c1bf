//! Demonstration datasets as `.npz` archives that numpy opens with `np.load(path)` (no
//! pickle). Arrays, with N steps over E episodes:
//!
//! | name | dtype | shape | meaning |
//! |---|---|---|---|
//! | `observations` | float64 | N × obs_dim | the observation each action answered |
//! | `actions` | float64 | N × act_dim | the expert's action (the label) |
//! | `rewards` | float64 | N | reward of the step |
//! | `terminated` | bool | N | the episode ended in a terminal state at this step |
//! | `truncated` | bool | N | the episode was cut at this step (time limit) |
//! | `episode_starts` | int64 | E | index of each episode's first step |
//! | `episode_lengths` | int64 | E | steps per episode |
//! | `initial_states` | float64 | E × state_dim | each episode's full initial task state |
//! | `conditions` | int64 | E | the task condition (e.g. hole offset index) of each episode |
//! | `success` | bool | E | whether the episode met the task's success rule |
//! | `metadata_json` | uint8 | bytes | UTF-8 JSON: task, expert, dimensions, state layout |
//!
//! Read the metadata in Python with `json.loads(d["metadata_json"].tobytes())`.
//! Files are written to a temporary file and renamed, so adding episodes never leaves a
//! half-written archive; a truncated or corrupt file is an error naming what is wrong.

use std::path::{Path, PathBuf};

use npyz::WriterBuilder;

/// Errors reading or writing datasets.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file system operation failed.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// The file is not a valid dataset (truncated, corrupt, wrong shapes, missing arrays).
    #[error("{path} is not a valid dataset: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An episode or dataset with inconsistent dimensions.
    #[error("dataset dimensions: {0}")]
    Dimension(String),
}

/// One episode of demonstrations.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EpisodeRecord {
    /// Observations (steps × obs_dim).
    pub observations: Vec<f64>,
    /// Expert actions (steps × act_dim).
    pub actions: Vec<f64>,
    /// Rewards (steps).
    pub rewards: Vec<f64>,
    /// Whether the last step ended in a terminal state (otherwise it was truncated).
    pub terminated: bool,
    /// The full task state the episode started from (state_dim).
    pub initial_state: Vec<f64>,
    /// The task condition.
    pub condition: usize,
    /// Whether the episode succeeded.
    pub success: bool,
}

impl EpisodeRecord {
    /// Steps in the episode (rewards recorded).
    pub fn len(&self) -> usize {
        self.rewards.len()
    }
    /// Whether the episode has no steps.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

/// A dataset of demonstration episodes held in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// Observation dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Length of a full task state.
    pub state_dim: usize,
    /// Free-form JSON metadata (task, expert, …); `obs_dim`, `act_dim`, `state_dim` and
    /// `format` are added on save.
    pub metadata: serde_json::Value,
    episodes: Vec<EpisodeRecord>,
}

/// The format tag in the metadata.
pub const FORMAT: &str = "apprentice.demos.v1";

impl Dataset {
    /// An empty dataset.
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        state_dim: usize,
        metadata: serde_json::Value,
    ) -> Self {
        Dataset {
            obs_dim,
            act_dim,
            state_dim,
            metadata,
            episodes: Vec::new(),
        }
    }

    /// The episodes.
    pub fn episodes(&self) -> &[EpisodeRecord] {
        &self.episodes
    }
    /// Total steps.
    pub fn steps(&self) -> usize {
        self.episodes.iter().map(EpisodeRecord::len).sum()
    }

    /// Adds an episode.
    ///
    /// Errors: [`DatasetError::Dimension`] if its arrays do not fit the dataset's dimensions,
    /// it is empty, or it holds non-finite numbers.
    pub fn push(&mut self, episode: EpisodeRecord) -> Result<(), DatasetError> {
        let n = episode.rewards.len();
        if n == 0
            || episode.observations.len() != n * self.obs_dim
            || episode.actions.len() != n * self.act_dim
            || episode.initial_state.len() != self.state_dim
        {
            return Err(DatasetError::Dimension(format!(
                "episode with {n} rewards, {} observation values, {} action values and a state of {}; \
                 the dataset has obs_dim {}, act_dim {}, state_dim {}",
                episode.observations.len(),
                episode.actions.len(),
                episode.initial_state.len(),
                self.obs_dim,
                self.act_dim,
                self.state_dim
            )));
        }
        let values = episode
            .observations
            .iter()
            .chain(&episode.actions)
            .chain(&episode.rewards)
            .chain(&episode.initial_state);
        if values.clone().any(|v| !v.is_finite()) {
            return Err(DatasetError::Dimension(
                "episode has non-finite values".into(),
            ));
        }
        self.episodes.push(episode);
        Ok(())
    }

    /// All observations (steps × obs_dim) and actions (steps × act_dim), concatenated.
    pub fn flat(&self) -> (Vec<f64>, Vec<f64>) {
        let obs = self
            .episodes
            .iter()
            .flat_map(|e| e.observations.iter().copied())
            .collect();
        let act = self
            .episodes
            .iter()
            .flat_map(|e| e.actions.iter().copied())
            .collect();
        (obs, act)
    }

    /// Writes the dataset to `path` atomically (temporary file in the same directory, then
    /// rename).
    ///
    /// Errors: [`DatasetError::Io`].
    pub fn save(&self, path: &Path) -> Result<(), DatasetError> {
        let io = |e: std::io::Error| DatasetError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let mut meta = self.metadata.clone();
        if !meta.is_object() {
            meta = serde_json::json!({ "user": meta });
        }
        meta["format"] = FORMAT.into();
        meta["obs_dim"] = self.obs_dim.into();
        meta["act_dim"] = self.act_dim.into();
        meta["state_dim"] = self.state_dim.into();
        let json = serde_json::to_vec_pretty(&meta).map_err(|e| DatasetError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let n = self.steps() as u64;
        let e = self.episodes.len() as u64;
        let tmp = super::run_dir::temp_path(path);
        let file = std::fs::File::create(&tmp).map_err(io)?;
        let mut npz = npyz::npz::NpzWriter::new(std::io::BufWriter::new(file));
        let opts = || {
            zip::write::FileOptions::default().compression_method(zip::CompressionMethod::Stored)
        };
        let eps = &self.episodes;
        let result = (|| -> std::io::Result<()> {
            write_array(
                &mut npz,
                "observations",
                &[n, self.obs_dim as u64],
                eps.iter().flat_map(|x| x.observations.iter().copied()),
                opts(),
            )?;
            write_array(
                &mut npz,
                "actions",
                &[n, self.act_dim as u64],
                eps.iter().flat_map(|x| x.actions.iter().copied()),
                opts(),
            )?;
            write_array(
                &mut npz,
                "rewards",
                &[n],
                eps.iter().flat_map(|x| x.rewards.iter().copied()),
                opts(),
            )?;
            write_array(
                &mut npz,
                "terminated",
                &[n],
                eps.iter()
                    .flat_map(|x| (0..x.len()).map(move |t| x.terminated && t + 1 == x.len())),
                opts(),
            )?;
            write_array(
                &mut npz,
                "truncated",
                &[n],
                eps.iter()
                    .flat_map(|x| (0..x.len()).map(move |t| !x.terminated && t + 1 == x.len())),
                opts(),
            )?;
            let mut start = 0i64;
            let starts: Vec<i64> = eps
                .iter()
                .map(|x| {
                    let s = start;
                    start += x.len() as i64;
                    s
                })
                .collect();
            write_array(&mut npz, "episode_starts", &[e], starts.into_iter(), opts())?;
            write_array(
                &mut npz,
                "episode_lengths",
                &[e],
                eps.iter().map(|x| x.len() as i64),
                opts(),
            )?;
            write_array(
                &mut npz,
                "initial_states",
                &[e, self.state_dim as u64],
                eps.iter().flat_map(|x| x.initial_state.iter().copied()),
                opts(),
            )?;
            write_array(
                &mut npz,
                "conditions",
                &[e],
                eps.iter().map(|x| x.condition as i64),
                opts(),
            )?;
            write_array(
                &mut npz,
                "success",
                &[e],
                eps.iter().map(|x| x.success),
                opts(),
            )?;
            write_array(
                &mut npz,
                "metadata_json",
                &[json.len() as u64],
                json.iter().copied(),
                opts(),
            )?;
            let mut inner = npz.zip_writer().finish()?;
            use std::io::Write;
            inner.flush()?;
            inner.get_ref().sync_all()?;
            Ok(())
        })();
        if let Err(err) = result {
            let _ = std::fs::remove_file(&tmp);
            return Err(io(err));
        }
        super::run_dir::commit_temp(&tmp, path).map_err(io)
    }

    /// Reads a dataset written by [`Dataset::save`].
    ///
    /// Errors: [`DatasetError::Io`] if the file cannot be opened; [`DatasetError::Corrupt`] for
    /// a truncated or corrupt archive, a missing array, shapes that do not agree with each
    /// other or the metadata, or non-finite numbers.
    pub fn load(path: &Path) -> Result<Dataset, DatasetError> {
        let corrupt = |m: String| DatasetError::Corrupt {
            path: path.to_path_buf(),
            message: m,
        };
        if !path.is_file() {
            return Err(DatasetError::Io {
                path: path.to_path_buf(),
                message: "no such file".into(),
            });
        }
        let mut npz = npyz::npz::NpzArchive::open(path).map_err(|e| corrupt(e.to_string()))?;
        let bytes: Vec<u8> = read_array(&mut npz, "metadata_json", &corrupt)?.1;
        let metadata: serde_json::Value =
            serde_json::from_slice(&bytes).map_err(|e| corrupt(format!("metadata_json: {e}")))?;
        let dim = |key: &str| {
            metadata[key]
                .as_u64()
                .map(|v| v as usize)
                .ok_or_else(|| corrupt(format!("metadata has no {key}")))
        };
        let (obs_dim, act_dim, state_dim) = (dim("obs_dim")?, dim("act_dim")?, dim("state_dim")?);
        // A dataset may hold no initial states (state_dim 0); observations and actions may not
        // be empty.
        if [obs_dim, act_dim].iter().any(|&d| d == 0 || d > MAX_DIM) || state_dim > MAX_DIM {
            return Err(corrupt(format!(
                "metadata dimensions obs_dim {obs_dim}, act_dim {act_dim}, state_dim {state_dim} \
                 (obs_dim and act_dim must be 1 to {MAX_DIM}, state_dim 0 to {MAX_DIM})"
            )));
        }
        let (obs_shape, observations) = read_array::<f64>(&mut npz, "observations", &corrupt)?;
        let (_, actions) = read_array::<f64>(&mut npz, "actions", &corrupt)?;
        let (_, rewards) = read_array::<f64>(&mut npz, "rewards", &corrupt)?;
        let (_, terminated) = read_array::<bool>(&mut npz, "terminated", &corrupt)?;
        let (_, starts) = read_array::<i64>(&mut npz, "episode_starts", &corrupt)?;
        let (_, lengths) = read_array::<i64>(&mut npz, "episode_lengths", &corrupt)?;
        let (_, initial) = read_array::<f64>(&mut npz, "initial_states", &corrupt)?;
        let (_, conditions) = read_array::<i64>(&mut npz, "conditions", &corrupt)?;
        let (_, success) = read_array::<bool>(&mut npz, "success", &corrupt)?;
        let n = rewards.len();
        let e = lengths.len();
        if obs_shape.first().copied() != Some(n as u64)
            || observations.len() != n * obs_dim
            || actions.len() != n * act_dim
            || terminated.len() != n
            || starts.len() != e
            || initial.len() != e * state_dim
            || conditions.len() != e
            || success.len() != e
        {
            return Err(corrupt(format!(
                "array shapes disagree: {n} rewards, {} observation values (obs_dim {obs_dim}), \
                 {} action values (act_dim {act_dim}), {e} episodes, {} initial-state values (state_dim {state_dim})",
                observations.len(),
                actions.len(),
                initial.len()
            )));
        }
        let mut data = Dataset::new(obs_dim, act_dim, state_dim, metadata);
        let mut expected_start = 0i64;
        for i in 0..e {
            let (s, l) = (starts[i], lengths[i]);
            if s != expected_start || l <= 0 || s.checked_add(l).is_none_or(|end| end as usize > n)
            {
                return Err(corrupt(format!("episode {i} has start {s} and length {l}")));
            }
            expected_start += l;
            let (a, b) = (s as usize, (s + l) as usize);
            let episode = EpisodeRecord {
                observations: observations[a * obs_dim..b * obs_dim].to_vec(),
                actions: actions[a * act_dim..b * act_dim].to_vec(),
                rewards: rewards[a..b].to_vec(),
                terminated: terminated[b - 1],
                initial_state: initial[i * state_dim..(i + 1) * state_dim].to_vec(),
                condition: conditions[i].max(0) as usize,
                success: success[i],
            };
            data.push(episode)
                .map_err(|err| corrupt(format!("episode {i}: {err}")))?;
        }
        if expected_start as usize != n {
            return Err(corrupt(format!(
                "episodes cover {expected_start} of {n} steps"
            )));
        }
        Ok(data)
    }

    /// Appends `episodes` to the dataset file at `path` (creating it if missing): loads it,
    /// adds, writes a new file and renames it over the old one, so the old file stays intact
    /// until the new one is complete.
    ///
    /// Errors: as [`Dataset::load`] and [`Dataset::save`]; [`DatasetError::Dimension`] if the
    /// episodes do not fit the file's dimensions.
    pub fn append_to_file(&self, path: &Path) -> Result<Dataset, DatasetError> {
        let mut existing = if path.exists() {
            Dataset::load(path)?
        } else {
            Dataset::new(
                self.obs_dim,
                self.act_dim,
                self.state_dim,
                self.metadata.clone(),
            )
        };
        existing.append(self, path)?;
        existing.save(path)?;
        Ok(existing)
    }

    /// Adds the episodes of `other` (read from `source`, for the message).
    ///
    /// Errors: [`DatasetError::Dimension`] if `other`'s dimensions are not these.
    pub fn append(&mut self, other: &Dataset, source: &Path) -> Result<(), DatasetError> {
        if (self.obs_dim, self.act_dim, self.state_dim)
            != (other.obs_dim, other.act_dim, other.state_dim)
        {
            return Err(DatasetError::Dimension(format!(
                "{} holds obs_dim {} / act_dim {} / state_dim {}, the new episodes have {} / {} / {}",
                source.display(),
                self.obs_dim,
                self.act_dim,
                self.state_dim,
                other.obs_dim,
                other.act_dim,
                other.state_dim
            )));
        }
        for ep in &other.episodes {
            self.push(ep.clone())?;
        }
        Ok(())
    }
}

fn write_array<T: npyz::Serialize + npyz::AutoSerialize, W: std::io::Write + std::io::Seek>(
    npz: &mut npyz::npz::NpzWriter<W>,
    name: &str,
    shape: &[u64],
    values: impl Iterator<Item = T>,
    options: zip::write::FileOptions,
) -> std::io::Result<()> {
    let mut writer = npz
        .array::<T>(name, options)?
        .default_dtype()
        .shape(shape)
        .begin_nd()?;
    writer.extend(values)?;
    writer.finish()
}

/// The largest observation, action or state dimension a dataset file may declare.
pub const MAX_DIM: usize = 1 << 20;

fn read_array<T: npyz::Deserialize>(
    npz: &mut npyz::npz::NpzArchive<std::io::BufReader<std::fs::File>>,
    name: &str,
    corrupt: &dyn Fn(String) -> DatasetError,
) -> Result<(Vec<u64>, Vec<T>), DatasetError> {
    // What the archive holds for the array bounds what its header may ask for: a shape is
    // checked against it before anything is allocated (deflate expands at most ~1032×).
    let entry = npyz::npz::file_name_from_array_name(name);
    let holds = match npz.zip_archive().by_name(&entry) {
        Ok(f) => f.size().min(
            f.compressed_size()
                .saturating_mul(1100)
                .saturating_add(4096),
        ),
        Err(zip::result::ZipError::FileNotFound) => {
            return Err(corrupt(format!("array {name} is missing")));
        }
        Err(e) => return Err(corrupt(format!("{name}: {e}"))),
    };
    let file = npz
        .by_name(name)
        .map_err(|e| corrupt(format!("{name}: {e}")))?
        .ok_or_else(|| corrupt(format!("array {name} is missing")))?;
    let shape = file.shape().to_vec();
    let asks = shape
        .iter()
        .try_fold(std::mem::size_of::<T>() as u64, |a, &d| a.checked_mul(d));
    if asks.is_none_or(|bytes| bytes > holds) {
        return Err(corrupt(format!(
            "{name}: the header's shape {shape:?} needs more bytes than the archive holds for it ({holds})"
        )));
    }
    let values = file
        .into_vec::<T>()
        .map_err(|e| corrupt(format!("{name}: {e}")))?;
    let expected: u64 = shape.iter().product();
    if values.len() as u64 != expected {
        return Err(corrupt(format!(
            "{name}: {} values for shape {shape:?}",
            values.len()
        )));
    }
    Ok((shape, values))
}

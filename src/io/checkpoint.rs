//! Policy checkpoints: the weights as safetensors (one `F32` tensor per layer, named
//! `pi.l{i}.weight` `[out, in]` and `pi.l{i}.bias` `[out]`, plus `pi.log_std`; the
//! normalization `pi.in_shift`, `pi.in_scale`, `pi.out_shift`, `pi.out_scale` as `F64`), and the metadata as JSON, both inside the
//! safetensors header (`__metadata__["apprentice"]`) and beside it (`<stem>.json`, for people).
//! Python reads the weights with `safetensors.numpy.load_file`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, TensorView};

use super::run_dir::write_atomic;
use crate::nn::{Activation, GaussianPolicy, Normalization};

/// The format tag written into every checkpoint.
pub const FORMAT: &str = "apprentice.gaussian_mlp";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// Errors reading or writing checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// A file system operation failed.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// The file is not a valid checkpoint (truncated, corrupt, another format).
    #[error("{path} is not a valid policy checkpoint: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The checkpoint's architecture differs from the one expected.
    #[error("{path}: checkpoint {field} is {found}, expected {expected}")]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// Which property differs (`obs_dim`, `hidden`, …).
        field: &'static str,
        /// The checkpoint's value.
        found: String,
        /// The expected value.
        expected: String,
    },
}

/// What a checkpoint says about its policy (the JSON metadata).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CheckpointMeta {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// The apprentice version that wrote it.
    pub apprentice_version: String,
    /// Observation dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// Floor of log σ.
    pub log_std_min: f64,
    /// The task it was trained on, if any.
    pub task: Option<String>,
    /// Free-form details (algorithm, iteration, data size …).
    #[serde(default)]
    pub extra: serde_json::Value,
}

/// The architecture a loader expects (see [`load_policy_expecting`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Architecture {
    /// Observation dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
}

/// The JSON sidecar path of a checkpoint: `<stem>.json` beside `<stem>.safetensors`.
pub fn sidecar_path(path: &Path) -> PathBuf {
    path.with_extension("json")
}

/// Little-endian `f32` values of a tensor's bytes.
fn f32_values(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

fn f32_bytes(values: impl Iterator<Item = f32>) -> Vec<u8> {
    values.flat_map(|v| v.to_le_bytes()).collect()
}

/// Writes `policy` to `path` (a `.safetensors` file) and its metadata to the JSON sidecar,
/// each atomically. Returns the metadata written.
///
/// Errors: [`CheckpointError::Io`] if a file cannot be written.
pub fn save_policy(
    path: &Path,
    policy: &GaussianPolicy<f32>,
    task: Option<&str>,
    extra: serde_json::Value,
) -> Result<CheckpointMeta, CheckpointError> {
    let mlp = policy.mlp();
    let meta = CheckpointMeta {
        format: FORMAT.to_string(),
        format_version: FORMAT_VERSION,
        apprentice_version: env!("CARGO_PKG_VERSION").to_string(),
        obs_dim: policy.obs_dim(),
        act_dim: policy.act_dim(),
        hidden: mlp.hidden().to_vec(),
        activation: mlp.activation(),
        log_std_min: policy.log_std_min,
        task: task.map(str::to_string),
        extra,
    };
    let io_err = |e: String| CheckpointError::Io {
        path: path.to_path_buf(),
        message: e,
    };
    let mut buffers: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for layer in 0..mlp.layers() {
        let (w, b) = mlp.layer_ranges(layer);
        let (inputs, outputs) = (mlp.sizes()[layer], mlp.sizes()[layer + 1]);
        buffers.push((
            format!("pi.l{layer}.weight"),
            vec![outputs, inputs],
            f32_bytes(policy.params[w].iter().copied()),
        ));
        buffers.push((
            format!("pi.l{layer}.bias"),
            vec![outputs],
            f32_bytes(policy.params[b].iter().copied()),
        ));
    }
    buffers.push((
        "pi.log_std".to_string(),
        vec![policy.act_dim()],
        f32_bytes(policy.log_std().iter().copied()),
    ));
    // The normalization stays in f64 (as the policy holds it), so a reload is exact.
    let n = policy.normalization();
    let vectors: [(&str, &Vec<f64>); 4] = [
        ("pi.in_shift", &n.in_shift),
        ("pi.in_scale", &n.in_scale),
        ("pi.out_shift", &n.out_shift),
        ("pi.out_scale", &n.out_scale),
    ];
    for (name, v) in vectors {
        let bytes = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        buffers.push((name.to_string(), vec![v.len()], bytes));
    }
    let views: Vec<(String, TensorView<'_>)> = buffers
        .iter()
        .map(|(name, shape, bytes)| {
            let dtype = if name.starts_with("pi.in_") || name.starts_with("pi.out_") {
                Dtype::F64
            } else {
                Dtype::F32
            };
            TensorView::new(dtype, shape.clone(), bytes)
                .map(|v| (name.clone(), v))
                .map_err(|e| io_err(e.to_string()))
        })
        .collect::<Result<_, _>>()?;
    let json = serde_json::to_string_pretty(&meta).map_err(|e| io_err(e.to_string()))?;
    let header = HashMap::from([("apprentice".to_string(), json.clone())]);
    let bytes = safetensors::serialize(views, Some(header)).map_err(|e| io_err(e.to_string()))?;
    write_atomic(path, &bytes).map_err(|e| io_err(e.to_string()))?;
    write_atomic(&sidecar_path(path), json.as_bytes()).map_err(|e| io_err(e.to_string()))?;
    Ok(meta)
}

/// Reads a checkpoint written by [`save_policy`] (the metadata comes from the safetensors
/// header; the sidecar is not needed). Weights, log σ and normalization are restored bit for bit.
///
/// Errors: [`CheckpointError::Io`] if the file cannot be read; [`CheckpointError::Corrupt`]
/// for a truncated or malformed file, a missing tensor, a shape that contradicts the metadata,
/// or non-finite weights.
pub fn load_policy(path: &Path) -> Result<(GaussianPolicy<f32>, CheckpointMeta), CheckpointError> {
    let bytes = std::fs::read(path).map_err(|e| CheckpointError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let corrupt = |m: String| CheckpointError::Corrupt {
        path: path.to_path_buf(),
        message: m,
    };
    let (_, header) =
        safetensors::SafeTensors::read_metadata(&bytes).map_err(|e| corrupt(e.to_string()))?;
    let tensors =
        safetensors::SafeTensors::deserialize(&bytes).map_err(|e| corrupt(e.to_string()))?;
    let json = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get("apprentice"))
        .ok_or_else(|| corrupt("no apprentice metadata in the header".into()))?;
    let meta: CheckpointMeta =
        serde_json::from_str(json).map_err(|e| corrupt(format!("metadata: {e}")))?;
    if meta.format != FORMAT || meta.format_version != FORMAT_VERSION {
        return Err(corrupt(format!(
            "format {} version {} (this build reads {FORMAT} version {FORMAT_VERSION})",
            meta.format, meta.format_version
        )));
    }
    // The metadata's sizes are checked against the tensors the file holds before anything
    // is allocated from them (a 1 KB file must not ask for terabytes).
    let mut sizes = vec![meta.obs_dim];
    sizes.extend_from_slice(&meta.hidden);
    sizes.push(meta.act_dim);
    if sizes.len() > crate::settings::MAX_LAYERS + 2 {
        return Err(corrupt(format!(
            "the metadata lists {} hidden layers (at most {})",
            meta.hidden.len(),
            crate::settings::MAX_LAYERS
        )));
    }
    for (layer, pair) in sizes.windows(2).enumerate() {
        let (inputs, outputs) = (pair[0], pair[1]);
        for (name, shape) in [
            (format!("pi.l{layer}.weight"), vec![outputs, inputs]),
            (format!("pi.l{layer}.bias"), vec![outputs]),
        ] {
            let t = tensors
                .tensor(&name)
                .map_err(|_| corrupt(format!("tensor {name} is missing")))?;
            if t.shape() != shape.as_slice() {
                return Err(corrupt(format!(
                    "tensor {name} has shape {:?}, the metadata (obs_dim {}, hidden {:?}, act_dim {}) implies {shape:?}",
                    t.shape(),
                    meta.obs_dim,
                    meta.hidden,
                    meta.act_dim
                )));
            }
        }
    }
    if sizes.contains(&0) {
        return Err(corrupt(format!("a layer of width 0 in {sizes:?}")));
    }
    // Every parameter is overwritten below; the initialization only fixes the shapes.
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    let mut policy = GaussianPolicy::<f32>::new(
        meta.obs_dim,
        meta.act_dim,
        &meta.hidden,
        meta.activation,
        0.0,
        &mut rng,
    )
    .map_err(|e| corrupt(e.to_string()))?;
    let read = |name: &str, shape: &[usize]| -> Result<Vec<f32>, CheckpointError> {
        let t = tensors
            .tensor(name)
            .map_err(|_| corrupt(format!("tensor {name} is missing")))?;
        if t.dtype() != Dtype::F32 || t.shape() != shape {
            return Err(corrupt(format!(
                "tensor {name} is {:?} {:?}, the metadata implies F32 {shape:?}",
                t.dtype(),
                t.shape()
            )));
        }
        let values = f32_values(t.data());
        if values.iter().any(|v| !v.is_finite()) {
            return Err(corrupt(format!("tensor {name} has non-finite values")));
        }
        Ok(values)
    };
    let mlp = policy.mlp().clone();
    for layer in 0..mlp.layers() {
        let (w, b) = mlp.layer_ranges(layer);
        let (inputs, outputs) = (mlp.sizes()[layer], mlp.sizes()[layer + 1]);
        let weight = read(&format!("pi.l{layer}.weight"), &[outputs, inputs])?;
        policy.params[w].copy_from_slice(&weight);
        let bias = read(&format!("pi.l{layer}.bias"), &[outputs])?;
        policy.params[b].copy_from_slice(&bias);
    }
    let (od, ad) = (meta.obs_dim, meta.act_dim);
    let log_std = read("pi.log_std", &[ad])?;
    policy.log_std_mut().copy_from_slice(&log_std);
    let read64 = |name: &str, len: usize| -> Result<Vec<f64>, CheckpointError> {
        let t = tensors
            .tensor(name)
            .map_err(|_| corrupt(format!("tensor {name} is missing")))?;
        if t.dtype() != Dtype::F64 || t.shape() != [len] {
            return Err(corrupt(format!(
                "tensor {name} is {:?} {:?}, the metadata implies F64 [{len}]",
                t.dtype(),
                t.shape()
            )));
        }
        Ok(t.data()
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect())
    };
    let normalization = Normalization {
        in_shift: read64("pi.in_shift", od)?,
        in_scale: read64("pi.in_scale", od)?,
        out_shift: read64("pi.out_shift", ad)?,
        out_scale: read64("pi.out_scale", ad)?,
    };
    policy
        .set_normalization(normalization)
        .map_err(|e| corrupt(e.to_string()))?;
    policy.log_std_min = meta.log_std_min;
    Ok((policy, meta))
}

/// [`load_policy`], then checks the architecture against `expected`.
///
/// Errors: as [`load_policy`]; [`CheckpointError::Mismatch`] naming the first property that
/// differs (obs_dim, act_dim, hidden, activation).
pub fn load_policy_expecting(
    path: &Path,
    expected: &Architecture,
) -> Result<(GaussianPolicy<f32>, CheckpointMeta), CheckpointError> {
    let (policy, meta) = load_policy(path)?;
    let mismatch = |field, found: String, expected: String| CheckpointError::Mismatch {
        path: path.to_path_buf(),
        field,
        found,
        expected,
    };
    if meta.obs_dim != expected.obs_dim {
        return Err(mismatch(
            "obs_dim",
            meta.obs_dim.to_string(),
            expected.obs_dim.to_string(),
        ));
    }
    if meta.act_dim != expected.act_dim {
        return Err(mismatch(
            "act_dim",
            meta.act_dim.to_string(),
            expected.act_dim.to_string(),
        ));
    }
    if meta.hidden != expected.hidden {
        return Err(mismatch(
            "hidden",
            format!("{:?}", meta.hidden),
            format!("{:?}", expected.hidden),
        ));
    }
    if meta.activation != expected.activation {
        return Err(mismatch(
            "activation",
            meta.activation.name().into(),
            expected.activation.name().into(),
        ));
    }
    Ok((policy, meta))
}

/// Writes named `f32` vectors as a safetensors file, atomically (optimizer state and the like).
///
/// Errors: [`CheckpointError::Io`].
pub fn save_vectors(path: &Path, vectors: &[(&str, &[f32])]) -> Result<(), CheckpointError> {
    let io_err = |e: String| CheckpointError::Io {
        path: path.to_path_buf(),
        message: e,
    };
    let buffers: Vec<(String, Vec<usize>, Vec<u8>)> = vectors
        .iter()
        .map(|(n, v)| (n.to_string(), vec![v.len()], f32_bytes(v.iter().copied())))
        .collect();
    let views: Vec<(String, TensorView<'_>)> = buffers
        .iter()
        .map(|(name, shape, bytes)| {
            TensorView::new(Dtype::F32, shape.clone(), bytes)
                .map(|v| (name.clone(), v))
                .map_err(|e| io_err(e.to_string()))
        })
        .collect::<Result<_, _>>()?;
    let bytes = safetensors::serialize(views, None).map_err(|e| io_err(e.to_string()))?;
    write_atomic(path, &bytes).map_err(|e| io_err(e.to_string()))
}

/// Reads the `F32` vectors of a safetensors file written by [`save_vectors`].
///
/// Errors: [`CheckpointError::Io`]; [`CheckpointError::Corrupt`] for a malformed file or a
/// tensor that is not `F32`.
pub fn load_vectors(path: &Path) -> Result<Vec<(String, Vec<f32>)>, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|e| CheckpointError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let corrupt = |m: String| CheckpointError::Corrupt {
        path: path.to_path_buf(),
        message: m,
    };
    let tensors =
        safetensors::SafeTensors::deserialize(&bytes).map_err(|e| corrupt(e.to_string()))?;
    let mut out = Vec::new();
    for (name, t) in tensors.iter() {
        if t.dtype() != Dtype::F32 {
            return Err(corrupt(format!(
                "tensor {name} is {:?}, not F32",
                t.dtype()
            )));
        }
        let values = f32_values(t.data());
        out.push((name.to_string(), values));
    }
    Ok(out)
}

//! The one config loader: a TOML file merged over the defaults at every depth (a partial
//! nested table keeps every default it does not name), unknown keys refused with their name
//! and the valid ones (`deny_unknown_fields` on every settings table), non-finite numbers
//! refused with the setting's full name, then the whole config's own validation
//! ([`crate::settings::Validate`]).

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::settings::{SettingError, Validate};

/// Errors loading a config.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not TOML, or a value has the wrong type or an unknown key.
    #[error("config {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message (it names the key, and for an unknown key the valid ones).
        message: String,
    },
    /// A setting is out of range or not finite.
    #[error("config {path}: {source}")]
    Setting {
        /// The file (or `<flags>` for a value from the command line).
        path: PathBuf,
        /// Which setting and why.
        source: SettingError,
    },
}

pub use crate::settings::merge_tables as merge;

/// The first non-finite float in `table` (TOML allows `nan` and `inf`), by its dotted name.
fn non_finite(table: &toml::Table, prefix: &str) -> Option<(String, f64)> {
    fn walk(value: &toml::Value, name: String) -> Option<(String, f64)> {
        match value {
            toml::Value::Float(f) if !f.is_finite() => Some((name, *f)),
            toml::Value::Table(t) => non_finite(t, &name),
            toml::Value::Array(a) => a
                .iter()
                .enumerate()
                .find_map(|(i, v)| walk(v, format!("{name}[{i}]"))),
            _ => None,
        }
    }
    table.iter().find_map(|(k, v)| {
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        walk(v, name)
    })
}

/// `defaults` with the TOML text `text` (from `path`, for messages) merged over them.
///
/// Errors: [`ConfigError::Parse`] for bad TOML, a wrong type or an unknown key;
/// [`ConfigError::Setting`] for a non-finite number or a value [`Validate`] refuses.
pub fn merge_text<C: Serialize + DeserializeOwned + Validate>(
    defaults: &C,
    text: &str,
    path: &Path,
) -> Result<C, ConfigError> {
    let file: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    if let Some((setting, value)) = non_finite(&file, "") {
        return Err(ConfigError::Setting {
            path: path.to_path_buf(),
            source: SettingError::new(setting, value, "must be finite"),
        });
    }
    merge_layer(defaults, file, path)
}

/// `defaults`, or the file at `path` merged over them (see [`merge_text`]). The defaults are
/// validated too.
///
/// Errors: [`ConfigError::Read`], and as [`merge_text`].
pub fn load<C: Serialize + DeserializeOwned + Validate>(
    defaults: &C,
    path: Option<&Path>,
) -> Result<C, ConfigError> {
    let Some(path) = path else {
        return merge_layer(defaults, toml::Table::new(), Path::new("<defaults>"));
    };
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    merge_text(defaults, &text, path)
}

pub use crate::settings::differences;

/// `defaults` with a layer merged over them (the task's file, a command's own choices, a saved
/// run's config), validated; `name` names the layer in messages.
///
/// Errors: [`ConfigError::Parse`] for a key or type that does not fit, [`ConfigError::Setting`]
/// for a value [`Validate`] refuses.
pub fn merge_layer<C: Serialize + DeserializeOwned + Validate>(
    defaults: &C,
    layer: toml::Table,
    name: &Path,
) -> Result<C, ConfigError> {
    let parse = |message: String| ConfigError::Parse {
        path: name.to_path_buf(),
        message,
    };
    let mut base = toml::Table::try_from(defaults).map_err(|e| parse(e.to_string()))?;
    crate::settings::merge_tables(&mut base, layer);
    let config: C = base
        .try_into()
        .map_err(|e: toml::de::Error| parse(e.to_string()))?;
    config.validate().map_err(|source| ConfigError::Setting {
        path: name.to_path_buf(),
        source,
    })?;
    Ok(config)
}

/// The layers under a user's `--config`, lowest first: `generic` (the generic defaults), the
/// task's settings file (`configs/<task>.toml`, built in: [`crate::task::registry`]), the
/// command's own choices (`[command.<command>]` of that file; the main job's, say), and — for
/// a resumable command rerun on a run directory that holds a `config.toml` — that saved config,
/// so that a run made before a task file changed resumes with the settings it recorded.
///
/// Errors: as [`merge_layer`] and [`load`] (the saved config unreadable or not fitting).
pub fn task_layers<C: Serialize + DeserializeOwned + Validate>(
    generic: &C,
    task: &crate::task::registry::TaskInfo,
    command: Option<&str>,
    saved: Option<&Path>,
) -> Result<C, ConfigError> {
    let file = PathBuf::from(format!("configs/{}.toml (built in)", task.name));
    let mut config = merge_layer(generic, task.base_layer(), &file)?;
    if let Some(command) = command {
        let layer = task.command_layer(command);
        if !layer.is_empty() {
            let name = PathBuf::from(format!(
                "configs/{}.toml [command.{command}] (built in)",
                task.name
            ));
            config = merge_layer(&config, layer, &name)?;
        }
    }
    match saved {
        Some(path) if path.is_file() => load(&config, Some(path)),
        _ => Ok(config),
    }
}

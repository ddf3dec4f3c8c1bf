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

/// Merges `over` into `base` at every depth: tables merge key by key, anything else (numbers,
/// strings, arrays) replaces.
pub fn merge(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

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
    let parse = |message: String| ConfigError::Parse {
        path: path.to_path_buf(),
        message,
    };
    let mut base = toml::Table::try_from(defaults).map_err(|e| parse(e.to_string()))?;
    let file: toml::Table = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
    if let Some((setting, value)) = non_finite(&file, "") {
        return Err(ConfigError::Setting {
            path: path.to_path_buf(),
            source: SettingError::new(setting, value, "must be finite"),
        });
    }
    merge(&mut base, file);
    let config: C = base
        .try_into()
        .map_err(|e: toml::de::Error| parse(e.to_string()))?;
    config.validate().map_err(|source| ConfigError::Setting {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(config)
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
        let parse = |message: String| ConfigError::Parse {
            path: PathBuf::from("<defaults>"),
            message,
        };
        let table = toml::Table::try_from(defaults).map_err(|e| parse(e.to_string()))?;
        let config: C = table
            .try_into()
            .map_err(|e: toml::de::Error| parse(e.to_string()))?;
        config.validate().map_err(|source| ConfigError::Setting {
            path: PathBuf::from("<defaults>"),
            source,
        })?;
        return Ok(config);
    };
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    merge_text(defaults, &text, path)
}

pub use crate::settings::differences;

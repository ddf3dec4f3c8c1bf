//! Settings that validate themselves (Clarabel's manner): every settings table implements
//! [`Validate`], which names the first setting out of range ([`SettingError`]: its dotted name,
//! its value, what it must be). The config loader ([`crate::cli::config`]) calls it on every
//! config it loads, the flags' values included, so that no run starts with a value that would
//! panic later or be silently replaced.

use std::fmt::Display;

/// A setting out of range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{setting} = {value}: {expected}")]
pub struct SettingError {
    /// The setting's dotted name (`mpc.ilqg.max_iterations`).
    pub setting: String,
    /// Its value, printed.
    pub value: String,
    /// What it must be.
    pub expected: String,
}

impl SettingError {
    /// The error of `setting` with `value`, which must be `expected`.
    pub fn new(
        setting: impl Into<String>,
        value: impl Display,
        expected: impl Into<String>,
    ) -> SettingError {
        SettingError {
            setting: setting.into(),
            value: value.to_string(),
            expected: expected.into(),
        }
    }

    /// The same error inside the table `prefix` (`ilqg` + `max_iterations` →
    /// `ilqg.max_iterations`).
    pub fn within(mut self, prefix: &str) -> SettingError {
        self.setting = format!("{prefix}.{}", self.setting);
        self
    }
}

/// Settings that can check themselves.
pub trait Validate {
    /// Errors: the first setting out of range.
    fn validate(&self) -> Result<(), SettingError>;
}

/// `value` ≥ `min`.
pub fn at_least(setting: &str, value: usize, min: usize) -> Result<(), SettingError> {
    if value >= min {
        Ok(())
    } else {
        Err(SettingError::new(
            setting,
            value,
            format!("must be at least {min}"),
        ))
    }
}

/// `min` ≤ `value` ≤ `max` (counts and sizes: a bound keeps an absurd value from asking
/// for more memory than the machine has).
pub fn count_within(
    setting: &str,
    value: usize,
    min: usize,
    max: usize,
) -> Result<(), SettingError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(SettingError::new(
            setting,
            value,
            format!("must be {min} to {max}"),
        ))
    }
}

/// The widest hidden layer a network setting accepts.
pub const MAX_WIDTH: usize = 1 << 14;
/// The most hidden layers a network setting accepts.
pub const MAX_LAYERS: usize = 16;

/// A network's hidden widths: at most [`MAX_LAYERS`] layers (at least one unless
/// `allow_empty`) of 1 to [`MAX_WIDTH`] units.
pub fn network(setting: &str, hidden: &[usize], allow_empty: bool) -> Result<(), SettingError> {
    let ok = (allow_empty || !hidden.is_empty())
        && hidden.len() <= MAX_LAYERS
        && hidden.iter().all(|h| (1..=MAX_WIDTH).contains(h));
    if ok {
        Ok(())
    } else {
        Err(SettingError::new(
            setting,
            format!("{hidden:?}"),
            format!(
                "must list {} to {MAX_LAYERS} layers of 1 to {MAX_WIDTH} units",
                if allow_empty { 0 } else { 1 }
            ),
        ))
    }
}

/// A seed that a TOML file can hold (at most `i64::MAX`).
pub fn toml_seed(setting: &str, value: u64) -> Result<(), SettingError> {
    if value <= i64::MAX as u64 {
        Ok(())
    } else {
        Err(SettingError::new(
            setting,
            value,
            format!("must be at most {} (TOML integers)", i64::MAX),
        ))
    }
}

/// `value` finite.
pub fn finite(setting: &str, value: f64) -> Result<(), SettingError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(SettingError::new(setting, value, "must be finite"))
    }
}

/// `value` finite and > 0.
pub fn positive(setting: &str, value: f64) -> Result<(), SettingError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SettingError::new(setting, value, "must be finite and > 0"))
    }
}

/// `value` finite and ≥ 0.
pub fn non_negative(setting: &str, value: f64) -> Result<(), SettingError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SettingError::new(setting, value, "must be finite and ≥ 0"))
    }
}

/// `value` in [lo, hi].
pub fn within(setting: &str, value: f64, lo: f64, hi: f64) -> Result<(), SettingError> {
    if value >= lo && value <= hi {
        Ok(())
    } else {
        Err(SettingError::new(
            setting,
            value,
            format!("must lie in [{lo}, {hi}]"),
        ))
    }
}

/// `value` in the open interval (lo, hi).
pub fn between(setting: &str, value: f64, lo: f64, hi: f64) -> Result<(), SettingError> {
    if value > lo && value < hi {
        Ok(())
    } else {
        Err(SettingError::new(
            setting,
            value,
            format!("must lie in ({lo}, {hi})"),
        ))
    }
}

/// The settings that differ between `saved` and `current`, each as
/// `name: saved <value>, this run <value>` by its dotted name (`learn.dagger.iterations`),
/// leaving out the names in `allowed` (and everything under them).
pub fn differences(saved: &toml::Table, current: &toml::Table, allowed: &[&str]) -> Vec<String> {
    fn walk(
        saved: Option<&toml::Value>,
        current: Option<&toml::Value>,
        name: String,
        allowed: &[&str],
        out: &mut Vec<String>,
    ) {
        if allowed.contains(&name.as_str()) {
            return;
        }
        match (saved, current) {
            (Some(toml::Value::Table(s)), Some(toml::Value::Table(c))) => {
                let mut keys: Vec<&String> = s.keys().chain(c.keys()).collect();
                keys.sort();
                keys.dedup();
                for k in keys {
                    let child = if name.is_empty() {
                        k.clone()
                    } else {
                        format!("{name}.{k}")
                    };
                    walk(s.get(k), c.get(k), child, allowed, out);
                }
            }
            (s, c) if s != c => {
                let show =
                    |v: Option<&toml::Value>| v.map_or("(absent)".to_string(), |v| v.to_string());
                out.push(format!("{name}: saved {}, this run {}", show(s), show(c)));
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(
        Some(&toml::Value::Table(saved.clone())),
        Some(&toml::Value::Table(current.clone())),
        String::new(),
        allowed,
        &mut out,
    );
    out
}

/// [`differences`] between two settings values of one type (serialized as TOML tables; a
/// value that does not serialize as a table compares as empty).
pub fn differences_of<S: serde::Serialize>(saved: &S, current: &S) -> Vec<String> {
    let table = |s: &S| toml::Table::try_from(s).unwrap_or_default();
    differences(&table(saved), &table(current), &[])
}

/// Merges `over` into `base` at every depth: tables merge key by key, anything else (numbers,
/// strings, arrays) replaces. The one rule of every config layer (`cli::config`, the task
/// files of [`crate::task::registry`]).
pub fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_name_the_setting_and_refuse_nan() {
        assert!(positive("x", 1.0).is_ok());
        let e = positive("x", f64::NAN).unwrap_err().within("table");
        assert_eq!(e.setting, "table.x");
        assert!(e.to_string().contains("table.x = NaN"), "{e}");
        assert!(non_negative("y", -1.0).is_err());
        assert!(non_negative("y", f64::INFINITY).is_err());
        assert!(at_least("n", 0, 1).is_err());
        assert!(within("p", 1.5, 0.0, 1.0).is_err());
        assert!(between("p", 1.0, 0.0, 1.0).is_err());
    }
}

//! The `[run]` table of every task binary: what the flags set (each flag overrides its entry),
//! one type for the planning and the ADROIT families.
//!
//! A few entries exist for the planning tasks only (a condition, a horizon, the expert's kind,
//! MPC's steps, pushes and sensor noise, GPS's comparison). The ADROIT binaries refuse a
//! non-default value of one by its dotted name ([`RunSettings::validate_adroit`]), so that a
//! setting that would do nothing there is an error, as an unknown key is.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::Common;
use crate::learn::experts::ExpertKind;
use crate::settings::{SettingError, Validate};

/// Episodes of `demos` on the planning tasks (and the `[run]` default).
pub const PLANNING_EPISODES: usize = 8;
/// Episodes of `mpc`, `demos` and `eval` on the ADROIT tasks.
pub const ADROIT_EPISODES: usize = 10;

/// The `[run]` table: what the flags set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSettings {
    /// Seed of everything random. Default 0.
    pub seed: u64,
    /// Condition of `plan` and `mpc` (planning tasks). Default 0.
    pub condition: usize,
    /// Control steps in a plan and an episode (0: the task's own; planning tasks). Default 0.
    pub horizon: usize,
    /// The expert of the learning commands (planning tasks; the ADROIT tasks have one, the
    /// sampling MPC). Default `mpc`.
    pub expert: ExpertKind,
    /// Episodes of `demos` (the ADROIT tasks': also of `mpc` and `eval`). Default 8 on the
    /// planning tasks ([`PLANNING_EPISODES`]), 10 on the ADROIT tasks ([`ADROIT_EPISODES`]).
    pub episodes: usize,
    /// MPC: control steps to simulate (0: 1.5 × the horizon; planning tasks). Default 0.
    pub steps: usize,
    /// MPC: push magnitude (N or N·m; planning tasks). Default 0.
    pub push: f64,
    /// MPC: sensor noise standard deviation (planning tasks). Default 0.
    pub noise: f64,
    /// DAgger: also run BC at the same label budget. Default false.
    pub compare_bc: bool,
    /// GPS: also run the NIPS 2014 comparison (planning tasks). Default false.
    pub compare: bool,
    /// The model file (default: the task's own).
    pub model: Option<PathBuf>,
    /// The dataset of `bc` (input) or `demos` (file to extend).
    pub dataset: Option<PathBuf>,
    /// The checkpoint of `eval`.
    pub checkpoint: Option<PathBuf>,
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            seed: 0,
            condition: 0,
            horizon: 0,
            expert: ExpertKind::Mpc,
            episodes: PLANNING_EPISODES,
            steps: 0,
            push: 0.0,
            noise: 0.0,
            compare_bc: false,
            compare: false,
            model: None,
            dataset: None,
            checkpoint: None,
        }
    }
}

impl RunSettings {
    /// The defaults of the ADROIT binaries: [`ADROIT_EPISODES`] episodes, the rest as
    /// [`RunSettings::default`].
    pub fn adroit() -> RunSettings {
        RunSettings {
            episodes: ADROIT_EPISODES,
            ..RunSettings::default()
        }
    }

    /// Applies the flags every binary shares (`--seed`, `--model`).
    pub fn apply_common(&mut self, common: &Common) {
        if let Some(s) = common.seed {
            self.seed = s;
        }
        if let Some(m) = &common.model {
            self.model = Some(m.clone());
        }
    }

    /// Refuses an entry the ADROIT tasks do not use set to anything but its default (by its
    /// name; the caller puts it `within("run")`).
    ///
    /// Errors: the first such entry, with what it is for.
    pub fn validate_adroit(&self) -> Result<(), SettingError> {
        let planning = RunSettings::default();
        let refused = [
            (
                "condition",
                self.condition.to_string(),
                self.condition != planning.condition,
            ),
            (
                "horizon",
                self.horizon.to_string(),
                self.horizon != planning.horizon,
            ),
            (
                "expert",
                self.expert.name().to_string(),
                self.expert != planning.expert,
            ),
            (
                "steps",
                self.steps.to_string(),
                self.steps != planning.steps,
            ),
            ("push", self.push.to_string(), self.push != planning.push),
            (
                "noise",
                self.noise.to_string(),
                self.noise != planning.noise,
            ),
            (
                "compare",
                self.compare.to_string(),
                self.compare != planning.compare,
            ),
        ];
        match refused.into_iter().find(|(_, _, set)| *set) {
            Some((name, value, _)) => Err(SettingError::new(
                name,
                value,
                "is a planning task's setting: the ADROIT tasks have no conditions, no \
                 horizon in steps (see `[task] horizon`), one expert (the sampling MPC), no \
                 pushes or sensor noise and no GPS; leave it out",
            )),
            None => Ok(()),
        }
    }
}

impl Validate for RunSettings {
    fn validate(&self) -> Result<(), SettingError> {
        use crate::settings::{at_least, finite, non_negative, toml_seed};
        toml_seed("seed", self.seed)?;
        at_least("episodes", self.episodes, 1)?;
        finite("push", self.push)?;
        non_negative("noise", self.noise)
    }
}

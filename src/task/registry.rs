//! The registry: every task by name, with its constructor, its model file and its settings
//! file — what the binaries, the benchmarks and the Python package resolve names against, so a
//! task is named in one place.
//!
//! Each task's tuning is data, in the manner of MJPC's task files holding their own
//! parameters: `configs/<task>.toml` (built into the library, so installed binaries and the
//! Python package find it wherever they run) holds the settings that differ from the generic
//! defaults, with the keys of a run's `config.toml`. It is the base layer of a run's config;
//! the layers, lowest first:
//!
//! ```text
//! generic defaults  <  the task's file  <  the command's own choices ([command.<name>] of the
//! task's file: the main job's, say)  <  the user's --config  <  flags
//! ```
//!
//! The library reads its own tables of the same file: [`super::PlanningTask::ilqg_settings`]
//! (`[ilqg]`), [`super::PlanningTask::sampling_settings`] (`[mpc.sampling]`),
//! `GpsSettings::for_task` (`[gps]`), `ExpertSettings::for_task` (`[expert]`, with
//! `[expert.weights]` for `CostWeights::for_task`).

use std::path::PathBuf;
use std::sync::OnceLock;

use serde::Serialize;
use serde::de::DeserializeOwned;

use super::adroit::{Adroit, AdroitKind, AdroitSettings};
use super::cartpole::Cartpole;
use super::octopus::Octopus;
use super::peg::{Peg, PegKind};
use super::pendulum::Pendulum;
use super::reach::DmpArmTask;
use super::swimmer::Swimmer;
use super::walker::Walker;
use super::{Task, TaskError};
use crate::models::{self, ModelPathError};
use crate::sim::Model;

/// Which family a task belongs to: the commands its binary has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// A [`super::PlanningTask`] on our own MJCF: `plan`, `mpc`, `gps` and the learners.
    Planning,
    /// An ADROIT hand task: the sampling expert's `mpc` and the learners.
    Adroit(AdroitKind),
    /// The DMP arm: the reach binary's movement-primitive commands.
    Dmp,
}

/// One registered task.
#[derive(Debug)]
pub struct TaskInfo {
    /// Its name (the binary's, the Python environment's, `--task`'s).
    pub name: &'static str,
    /// What it is, in a line.
    pub about: &'static str,
    /// Its family.
    pub family: Family,
    /// The text of its settings file (`configs/<name>.toml`).
    pub settings_text: &'static str,
    settings: OnceLock<toml::Table>,
}

macro_rules! entry {
    ($name:literal, $family:expr, $about:literal) => {
        TaskInfo {
            name: $name,
            about: $about,
            family: $family,
            settings_text: include_str!(concat!("../../configs/", $name, ".toml")),
            settings: OnceLock::new(),
        }
    };
}

/// Every task, in the order the docs list them.
pub static TASKS: [TaskInfo; 12] = [
    entry!("pendulum", Family::Planning, "pendulum swing-up"),
    entry!(
        "cartpole",
        Family::Planning,
        "cart-pole swing-up and balance"
    ),
    entry!(
        "peg2d",
        Family::Planning,
        "planar peg insertion (4 hole offsets)"
    ),
    entry!(
        "peg3d",
        Family::Planning,
        "peg insertion by a 7-joint arm (4 hole offsets)"
    ),
    entry!("swimmer", Family::Planning, "GPS's 3-link swimmer"),
    entry!("walker", Family::Planning, "GPS's planar walker"),
    entry!("octopus", Family::Planning, "GPS's octopus arm reaching"),
    entry!("reach", Family::Dmp, "DMP tracking on a 2-link arm"),
    entry!(
        "relocate",
        Family::Adroit(AdroitKind::Relocate),
        "ADROIT: move the ball to the target"
    ),
    entry!(
        "door",
        Family::Adroit(AdroitKind::Door),
        "ADROIT: unlatch and open the door"
    ),
    entry!(
        "hammer",
        Family::Adroit(AdroitKind::Hammer),
        "ADROIT: hammer the nail in"
    ),
    entry!(
        "pen",
        Family::Adroit(AdroitKind::Pen),
        "ADROIT: turn the pen to the target orientation"
    ),
];

/// The names of every task, in registry order.
pub fn names() -> Vec<&'static str> {
    TASKS.iter().map(|t| t.name).collect()
}

/// The task named `name`.
///
/// Errors: [`TaskError::UnknownTask`] listing the known names.
pub fn find(name: &str) -> Result<&'static TaskInfo, TaskError> {
    TASKS
        .iter()
        .find(|t| t.name == name)
        .ok_or_else(|| TaskError::UnknownTask {
            name: name.to_string(),
            known: names().join(", "),
        })
}

impl TaskInfo {
    /// The task's default model file: `models/<name>.xml`, or for ADROIT the fetched
    /// gymnasium-robotics model.
    ///
    /// Errors: [`ModelPathError::AdroitMissing`] (says how to fetch the models).
    pub fn model_path(&self) -> Result<PathBuf, ModelPathError> {
        match self.family {
            Family::Adroit(kind) => models::adroit_path(kind.name()),
            Family::Planning | Family::Dmp => Ok(models::path(self.name)),
        }
    }

    /// The task's settings file, parsed (every table; `[command.*]` included).
    pub fn settings(&self) -> &toml::Table {
        self.settings.get_or_init(|| {
            // The files are built in and parsed by the registry's tests.
            toml::from_str(self.settings_text).unwrap_or_else(|e| {
                panic!(
                    "configs/{}.toml (built in) is not valid TOML: {e}",
                    self.name
                )
            })
        })
    }

    /// The task's layer of a run's config: its settings file without the commands' own
    /// tables.
    pub fn base_layer(&self) -> toml::Table {
        let mut table = self.settings().clone();
        table.remove("command");
        table
    }

    /// The layer of `command`'s own choices (`[command.<command>]` of the settings file;
    /// empty if it has none).
    pub fn command_layer(&self, command: &str) -> toml::Table {
        self.settings()
            .get("command")
            .and_then(|c| c.get(command))
            .and_then(|c| c.as_table())
            .cloned()
            .unwrap_or_default()
    }

    /// The settings at the dotted `path` of the task's file (`ilqg`, `mpc.sampling`, `gps`)
    /// merged over `T::default()`: a table the file does not have gives the defaults.
    ///
    /// Panics if the built-in file's table does not fit `T` (the registry's tests read every
    /// table of every file).
    pub fn table<T: Serialize + DeserializeOwned + Default>(&self, path: &str) -> T {
        self.try_table(path).unwrap_or_else(|e| panic!("{e}"))
    }

    /// [`TaskInfo::table`], its error a message naming the file and the table.
    ///
    /// Errors: the table does not fit `T` (an unknown key, a wrong type).
    pub fn try_table<T: Serialize + DeserializeOwned + Default>(
        &self,
        path: &str,
    ) -> Result<T, String> {
        let mut value = Some(self.settings());
        for key in path.split('.') {
            value = value.and_then(|t| t.get(key)).and_then(|v| v.as_table());
        }
        let defaults = T::default();
        let Some(table) = value else {
            return Ok(defaults);
        };
        let mut base = toml::Table::try_from(&defaults).map_err(|e| e.to_string())?;
        crate::settings::merge_tables(&mut base, table.clone());
        base.try_into()
            .map_err(|e| format!("configs/{}.toml [{path}]: {e}", self.name))
    }

    /// Builds the task on `model` (its own, or a swapped-in MJCF file of the same task).
    /// ADROIT tasks take `adroit` (horizon mode, reward); the others ignore it.
    ///
    /// Errors: the task's constructor's (a model without the task's joints, sites or
    /// actuators).
    pub fn build(&self, model: Model, adroit: AdroitSettings) -> Result<AnyTask, TaskError> {
        Ok(match (self.name, self.family) {
            (_, Family::Adroit(kind)) => AnyTask::Adroit(Adroit::new(kind, model, adroit)?),
            ("pendulum", _) => AnyTask::Pendulum(Pendulum::new(model)?),
            ("cartpole", _) => AnyTask::Cartpole(Cartpole::new(model)?),
            ("peg2d", _) => AnyTask::Peg(Peg::new(PegKind::Planar, model)?),
            ("peg3d", _) => AnyTask::Peg(Peg::new(PegKind::Arm3d, model)?),
            ("swimmer", _) => AnyTask::Swimmer(Swimmer::new(model)?),
            ("walker", _) => AnyTask::Walker(Walker::new(model)?),
            ("octopus", _) => AnyTask::Octopus(Octopus::new(model)?),
            ("reach", _) => AnyTask::Reach(DmpArmTask::standard(model)?),
            (name, _) => unreachable!("registered task {name} has no constructor"),
        })
    }

    /// Builds the task on its own model ([`TaskInfo::model_path`]).
    ///
    /// Errors: the model file is missing or invalid; as [`TaskInfo::build`].
    pub fn load(&self, adroit: AdroitSettings) -> Result<AnyTask, TaskError> {
        let model = Model::from_xml_path(self.model_path()?)?;
        self.build(model, adroit)
    }
}

/// A model argument: a registered task's name (its model path), or an MJCF path (named by
/// its file stem).
///
/// Errors: [`ModelPathError`] for a task whose model is not installed (ADROIT's).
pub fn resolve_model(arg: &str) -> Result<(String, PathBuf), ModelPathError> {
    if let Ok(info) = find(arg) {
        return Ok((arg.to_string(), info.model_path()?));
    }
    let path = PathBuf::from(arg);
    let name = path
        .file_stem()
        .map_or_else(|| arg.to_string(), |s| s.to_string_lossy().into_owned());
    Ok((name, path))
}

/// The registered task `name`'s settings table at `path` over `T`'s defaults, or the defaults
/// for a task that is not registered (a user's own).
pub fn table_or_default<T: Serialize + DeserializeOwned + Default>(name: &str, path: &str) -> T {
    find(name).map_or_else(|_| T::default(), |info| info.table(path))
}

/// One task of any registered type.
#[derive(Debug, Clone)]
// One per binary or environment object: the size of the largest task is no concern.
#[allow(clippy::large_enum_variant)]
pub enum AnyTask {
    /// `pendulum`.
    Pendulum(Pendulum),
    /// `cartpole`.
    Cartpole(Cartpole),
    /// `peg2d`, `peg3d`.
    Peg(Peg),
    /// `swimmer`.
    Swimmer(Swimmer),
    /// `walker`.
    Walker(Walker),
    /// `octopus`.
    Octopus(Octopus),
    /// `reach`.
    Reach(DmpArmTask),
    /// `relocate`, `door`, `hammer`, `pen`.
    Adroit(Adroit),
}

/// Runs `$body` with `$t` bound to the concrete task inside an [`AnyTask`] (or an enum of the
/// same variants over other types: the Python package's vectorized environments).
#[macro_export]
macro_rules! dispatch_task {
    ($value:expr, $enum:ident, $t:ident => $body:expr) => {
        match $value {
            $enum::Pendulum($t) => $body,
            $enum::Cartpole($t) => $body,
            $enum::Peg($t) => $body,
            $enum::Swimmer($t) => $body,
            $enum::Walker($t) => $body,
            $enum::Octopus($t) => $body,
            $enum::Reach($t) => $body,
            $enum::Adroit($t) => $body,
        }
    };
}

impl AnyTask {
    /// The task's registered name.
    pub fn name(&self) -> &'static str {
        dispatch_task!(self, AnyTask, t => t.name())
    }
}

/// A concrete task type that an [`AnyTask`] may hold (the binaries take theirs out).
pub trait FromAny: Sized {
    /// The task inside `any`, or `None` if it holds another type.
    fn from_any(any: AnyTask) -> Option<Self>;
}

macro_rules! from_any {
    ($variant:ident, $ty:ty) => {
        impl FromAny for $ty {
            fn from_any(any: AnyTask) -> Option<Self> {
                match any {
                    AnyTask::$variant(t) => Some(t),
                    _ => None,
                }
            }
        }
    };
}

/// Builds the registered task `name` as the type `T` on `model` (ADROIT tasks with `adroit`).
///
/// Errors: [`TaskError::UnknownTask`]; [`TaskError::Setting`] if `name` is a task of another
/// type; the task's constructor's.
pub fn build_as<T: FromAny>(
    name: &str,
    model: Model,
    adroit: AdroitSettings,
) -> Result<T, TaskError> {
    let info = find(name)?;
    T::from_any(info.build(model, adroit)?).ok_or_else(|| TaskError::Setting {
        task: info.name,
        setting: "task type",
        value: std::any::type_name::<T>().to_string(),
        expected: "the registered task's own type",
    })
}

from_any!(Pendulum, Pendulum);
from_any!(Cartpole, Cartpole);
from_any!(Peg, Peg);
from_any!(Swimmer, Swimmer);
from_any!(Walker, Walker);
from_any!(Octopus, Octopus);
from_any!(Reach, DmpArmTask);
from_any!(Adroit, Adroit);

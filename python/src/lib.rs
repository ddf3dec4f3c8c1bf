//! The native core of the `apprentice` Python package (`apprentice._apprentice`): every task
//! as a vectorized environment stepped by the library's `Lockstep` (the calling thread and
//! workers that spin between calls) with the GIL released, the experts as label functions, and the readers of our datasets and
//! checkpoints. The Gymnasium classes are written in Python on top (`python/apprentice`).
//!
//! Arrays cross as numpy float64 (observations, actions, states) and bool; errors are Python
//! exceptions (`ValueError` for bad input, `RuntimeError` for a simulation that failed) with
//! the library's message.

use std::path::PathBuf;
use std::sync::Mutex;

use apprentice::cli::adroit::AdroitConfig;
use apprentice::cli::planning::PlanningConfig;
use apprentice::env::{
    Env, EnvError, EnvState, EpisodeStart, Lockstep, Policy, PolicyError, PolicyInput, TaskEnv,
    TeamSettings,
};
use apprentice::learn::experts::{ExpertKind, PlannedExperts, SamplingExpert, TvlgExpert};
use apprentice::nn::{GaussianPolicy, PolicyWorkspace};
use apprentice::sim::Model;
use apprentice::task::Task;
use apprentice::task::adroit::Adroit;
use apprentice::task::cartpole::Cartpole;
use apprentice::task::octopus::Octopus;
use apprentice::task::peg::Peg;
use apprentice::task::pendulum::Pendulum;
use apprentice::task::reach::DmpArmTask;
use apprentice::task::registry::{self, AnyTask};
use apprentice::task::swimmer::Swimmer;
use apprentice::task::walker::Walker;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn runtime_error(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

fn env_error(e: EnvError) -> PyErr {
    match e {
        EnvError::Sim(_) | EnvError::Team(_) => runtime_error(e),
        _ => value_error(e),
    }
}

/// The task `name` from the registry, on its own model or on `model` (an MJCF file of the
/// same task); ADROIT tasks with their default task settings.
fn load_task(name: &str, model: Option<PathBuf>) -> PyResult<AnyTask> {
    let info = registry::find(name).map_err(value_error)?;
    let settings = AdroitConfig::default().task;
    match model {
        Some(path) => {
            let m = Model::from_xml_path(&path).map_err(value_error)?;
            info.build(m, settings).map_err(value_error)
        }
        None => info.load(settings).map_err(value_error),
    }
}

/// Runs `$body` with `$t` bound to the concrete value inside any of the `Any*` enums.
macro_rules! dispatch {
    ($value:expr, $enum:ident, $t:ident => $body:expr) => {
        apprentice::dispatch_task!($value, $enum, $t => $body)
    };
}

/// Vectorized environments of any task.
enum AnyVec {
    Pendulum(Lockstep<Pendulum>),
    Cartpole(Lockstep<Cartpole>),
    Peg(Lockstep<Peg>),
    Swimmer(Lockstep<Swimmer>),
    Walker(Lockstep<Walker>),
    Octopus(Lockstep<Octopus>),
    Reach(Lockstep<DmpArmTask>),
    Adroit(Lockstep<Adroit>),
}

impl AnyVec {
    fn new(task: &AnyTask, count: usize, settings: TeamSettings) -> Result<AnyVec, EnvError> {
        Ok(match task {
            AnyTask::Pendulum(t) => AnyVec::Pendulum(Lockstep::new(t, count, settings)?),
            AnyTask::Cartpole(t) => AnyVec::Cartpole(Lockstep::new(t, count, settings)?),
            AnyTask::Peg(t) => AnyVec::Peg(Lockstep::new(t, count, settings)?),
            AnyTask::Swimmer(t) => AnyVec::Swimmer(Lockstep::new(t, count, settings)?),
            AnyTask::Walker(t) => AnyVec::Walker(Lockstep::new(t, count, settings)?),
            AnyTask::Octopus(t) => AnyVec::Octopus(Lockstep::new(t, count, settings)?),
            AnyTask::Reach(t) => AnyVec::Reach(Lockstep::new(t, count, settings)?),
            AnyTask::Adroit(t) => AnyVec::Adroit(Lockstep::new(t, count, settings)?),
        })
    }
}

/// What a batched step returns.
struct Stepped {
    obs: Vec<f64>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    success: Vec<bool>,
    episode_success: Vec<bool>,
}

/// `num_envs` environments of one task, stepped together in parallel by `threads` threads
/// (the calling thread and `threads − 1` workers of their own that spin for about 2 ms
/// between calls, then park; the GIL released while they step). Episodes do not reset themselves: after an
/// episode ends, call `reset_one` (the Python `VectorEnv` does, as Gymnasium's next-step
/// autoreset).
#[pyclass(name = "VecEnv", module = "apprentice._apprentice")]
struct PyVecEnv {
    inner: Mutex<AnyVec>,
    task: AnyTask,
    #[pyo3(get)]
    name: String,
    #[pyo3(get)]
    num_envs: usize,
    #[pyo3(get)]
    obs_dim: usize,
    #[pyo3(get)]
    action_dim: usize,
    #[pyo3(get)]
    horizon: usize,
    #[pyo3(get)]
    conditions: usize,
    #[pyo3(get)]
    state_dim: usize,
    /// Seconds of simulated time per control step.
    #[pyo3(get)]
    control_dt: f64,
    low: Vec<f64>,
    high: Vec<f64>,
}

impl PyVecEnv {
    fn run<R: Send>(&self, py: Python<'_>, f: impl FnOnce(&mut AnyVec) -> R + Send) -> R {
        let inner = &self.inner;
        py.detach(|| {
            let mut guard = inner
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner());
            f(&mut guard)
        })
    }
}

#[pymethods]
impl PyVecEnv {
    /// `VecEnv(task, num_envs=1, threads=None, model=None)`: `task` one of pendulum,
    /// cartpole, peg2d, peg3d, swimmer, walker, octopus, reach, relocate, door, hammer, pen;
    /// `threads` worker threads (default: min(num_envs, cores)); `model` an MJCF file of the
    /// same task to swap in.
    #[new]
    #[pyo3(signature = (task, num_envs = 1, threads = None, model = None))]
    fn new(
        task: &str,
        num_envs: usize,
        threads: Option<usize>,
        model: Option<PathBuf>,
    ) -> PyResult<PyVecEnv> {
        if !(1..=4096).contains(&num_envs) {
            return Err(value_error(format!(
                "num_envs {num_envs} (expected 1 to 4096)"
            )));
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let settings = TeamSettings {
            threads: threads.unwrap_or(num_envs.min(cores)),
            ..TeamSettings::default()
        };
        settings.validate().map_err(value_error)?;
        let any = load_task(task, model)?;
        let inner = AnyVec::new(&any, num_envs, settings).map_err(env_error)?;
        let (obs_dim, action_dim, horizon, conditions, (low, high), state_dim, control_dt) = dispatch!(&any, AnyTask, t => (
            t.obs_dim(),
            t.action_dim(),
            t.horizon(),
            t.conditions(),
            t.action_bounds(),
            apprentice::sim::State::flat_len(&t.model().sizes()) + t.params().len(),
            t.model().timestep() * t.frame_skip() as f64,
        ));
        Ok(PyVecEnv {
            inner: Mutex::new(inner),
            task: any,
            name: task.to_string(),
            num_envs,
            obs_dim,
            action_dim,
            horizon,
            conditions,
            state_dim,
            control_dt,
            low,
            high,
        })
    }

    /// The lower bounds of the actions (action_dim).
    #[getter]
    fn action_low<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.low)
    }

    /// The upper bounds of the actions (action_dim).
    #[getter]
    fn action_high<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.high)
    }

    /// Resets environment k with `seeds[k]` (one seed each, 0 ≤ seed < 2⁶⁴; the condition is
    /// drawn from the seed); returns the observations, (num_envs, obs_dim).
    fn reset<'py>(&self, py: Python<'py>, seeds: Vec<u64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        if seeds.len() != self.num_envs {
            return Err(value_error(format!(
                "{} seeds for {} environments",
                seeds.len(),
                self.num_envs
            )));
        }
        let n = self.num_envs * self.obs_dim;
        let obs = self
            .run(py, |v| {
                let mut obs = vec![0.0; n];
                dispatch!(v, AnyVec, e => e.reset_all(&seeds, &mut obs)).map(|()| obs)
            })
            .map_err(env_error)?;
        PyArray1::from_vec(py, obs).reshape([self.num_envs, self.obs_dim])
    }

    /// Resets environment `index` with `seed`; returns its observation (obs_dim).
    fn reset_one<'py>(
        &self,
        py: Python<'py>,
        index: usize,
        seed: u64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let obs = self
            .run(py, |v| {
                let mut obs = vec![0.0; self.obs_dim];
                dispatch!(v, AnyVec, e => e.reset_one(index, seed, &mut obs)).map(|()| obs)
            })
            .map_err(env_error)?;
        Ok(PyArray1::from_vec(py, obs))
    }

    /// Steps every environment (or those whose `active` entry is true: the others keep their
    /// state and get zero rows) with its row of `actions` (num_envs, action_dim), in
    /// parallel; returns (obs, rewards, terminated, truncated, success, episode_success):
    /// observations (num_envs, obs_dim) and one entry per environment. An environment whose
    /// episode ended must be reset first (`ValueError` otherwise); NaN actions are a
    /// `ValueError`; a simulation that went unstable is a `RuntimeError`.
    #[allow(clippy::type_complexity)]
    #[pyo3(signature = (actions, active = None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
        active: Option<Vec<bool>>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let shape = actions.as_array().dim();
        if shape != (self.num_envs, self.action_dim) {
            return Err(value_error(format!(
                "actions of shape {shape:?}, expected ({}, {})",
                self.num_envs, self.action_dim
            )));
        }
        let actions: Vec<f64> = actions.as_array().iter().copied().collect();
        let n = self.num_envs * self.obs_dim;
        let stepped = self
            .run(py, |v| {
                let mut obs = vec![0.0; n];
                let rows =
                    dispatch!(v, AnyVec, e => e.step_where(&actions, active.as_deref(), &mut obs))?;
                Ok::<_, EnvError>(Stepped {
                    obs,
                    rewards: rows.iter().map(|r| r.0).collect(),
                    terminated: rows.iter().map(|r| r.1).collect(),
                    truncated: rows.iter().map(|r| r.2).collect(),
                    success: rows.iter().map(|r| r.3.success).collect(),
                    episode_success: rows.iter().map(|r| r.3.episode_success).collect(),
                })
            })
            .map_err(env_error)?;
        Ok((
            PyArray1::from_vec(py, stepped.obs).reshape([self.num_envs, self.obs_dim])?,
            PyArray1::from_vec(py, stepped.rewards),
            PyArray1::from_vec(py, stepped.terminated),
            PyArray1::from_vec(py, stepped.truncated),
            PyArray1::from_vec(py, stepped.success),
            PyArray1::from_vec(py, stepped.episode_success),
        ))
    }

    /// The full state of environment `index` as one flat vector (state_dim: the physics
    /// state, then the task's reset parameters; the layout of a dataset's initial_states).
    fn get_state<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let flat = self.run(
            py,
            |v| dispatch!(v, AnyVec, e => e.state(index).map(|state| state.to_flat())),
        );
        let flat = flat
            .ok_or_else(|| value_error(format!("no environment {index} of {}", self.num_envs)))?;
        Ok(PyArray1::from_vec(py, flat))
    }

    /// The steps taken in environment `index`'s episode.
    fn steps_taken(&self, py: Python<'_>, index: usize) -> PyResult<usize> {
        self.run(
            py,
            |v| dispatch!(v, AnyVec, e => e.with_env(index, TaskEnv::steps_taken)),
        )
        .ok_or_else(|| value_error(format!("no environment {index} of {}", self.num_envs)))
    }

    /// An expert of this task (see `Expert`).
    #[pyo3(signature = (kind = None, seed = 0))]
    fn expert(&self, py: Python<'_>, kind: Option<&str>, seed: u64) -> PyResult<PyExpert> {
        PyExpert::build(py, &self.task, &self.name, kind, seed)
    }
}

/// An expert as a label function: `act(state, step)` is the action the expert takes in that
/// full state (a flat state from `VecEnv.get_state`, at control step `step` of its episode).
#[pyclass(name = "Expert", module = "apprentice._apprentice")]
struct PyExpert {
    inner: Mutex<ExpertInner>,
    #[pyo3(get)]
    name: String,
    #[pyo3(get)]
    kind: String,
}

struct ExpertInner {
    env: AnyEnv,
    policy: Box<dyn Policy + Send>,
    seed: u64,
    started: Option<(usize, Vec<f64>)>,
    action: Vec<f64>,
}

// One per expert: the size of the largest environment is no concern.
#[allow(clippy::large_enum_variant)]
enum AnyEnv {
    Pendulum(TaskEnv<Pendulum>),
    Cartpole(TaskEnv<Cartpole>),
    Peg(TaskEnv<Peg>),
    Swimmer(TaskEnv<Swimmer>),
    Walker(TaskEnv<Walker>),
    Octopus(TaskEnv<Octopus>),
    // Reach has no expert, so this is never built; `dispatch!` names every task's variant.
    #[allow(dead_code)]
    Reach(TaskEnv<DmpArmTask>),
    Adroit(TaskEnv<Adroit>),
}

/// A boxed policy borrowing for `'a` (what `PlannedExperts::policy` returns).
type PolicyBox<'a> = Box<dyn Policy + Send + 'a>;

/// The MPC expert of a planning task held together with the experts (plans, tasks) it
/// borrows: one self-referential cell per task type (`self_cell` takes no generics).
macro_rules! mpc_cell {
    ($cell:ident, $task:ty) => {
        self_cell::self_cell!(
            struct $cell {
                owner: PlannedExperts<$task>,
                #[covariant]
                dependent: PolicyBox,
            }
        );

        impl Policy for $cell {
            fn name(&self) -> String {
                self.borrow_dependent().name()
            }
            fn begin(&mut self, start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
                self.with_dependent_mut(|_, p| p.begin(start))
            }
            fn act(
                &mut self,
                input: &PolicyInput<'_>,
                action: &mut [f64],
            ) -> Result<(), PolicyError> {
                self.with_dependent_mut(|_, p| p.act(input, action))
            }
        }
    };
}

mpc_cell!(PendulumMpc, Pendulum);
mpc_cell!(CartpoleMpc, Cartpole);
mpc_cell!(PegMpc, Peg);
mpc_cell!(SwimmerMpc, Swimmer);
mpc_cell!(WalkerMpc, Walker);
mpc_cell!(OctopusMpc, Octopus);

/// The planned experts of a planning task (iLQG plans per condition, planned now).
fn planned<T: apprentice::task::PlanningTask>(task: &T) -> Result<PlannedExperts<T>, String> {
    let config = PlanningConfig::defaults_for(task);
    PlannedExperts::plan(
        task,
        config.ilqg,
        config.covariance_scale,
        config.mpc,
        |_, _| {},
    )
    .map_err(|e| e.to_string())
}

/// The TVLG expert (owns its controllers and a model copy).
fn planned_tvlg<T: apprentice::task::PlanningTask>(
    task: &T,
) -> Result<Box<dyn Policy + Send>, String> {
    let experts = planned(task)?;
    let controllers = experts.controllers().to_vec();
    Ok(Box::new(
        TvlgExpert::new(controllers, task.model()).map_err(|e| e.to_string())?,
    ))
}

/// The MPC expert (iLQG MPC from every state, warm-started by the offline plans).
fn planned_mpc(task: &AnyTask) -> Result<Box<dyn Policy + Send>, String> {
    let mpc = |e: &PolicyError| e.to_string();
    Ok(match task {
        AnyTask::Pendulum(t) => Box::new(
            PendulumMpc::try_new(planned(t)?, |e| e.policy(ExpertKind::Mpc))
                .map_err(|e| mpc(&e))?,
        ),
        AnyTask::Cartpole(t) => Box::new(
            CartpoleMpc::try_new(planned(t)?, |e| e.policy(ExpertKind::Mpc))
                .map_err(|e| mpc(&e))?,
        ),
        AnyTask::Peg(t) => Box::new(
            PegMpc::try_new(planned(t)?, |e| e.policy(ExpertKind::Mpc)).map_err(|e| mpc(&e))?,
        ),
        AnyTask::Swimmer(t) => Box::new(
            SwimmerMpc::try_new(planned(t)?, |e| e.policy(ExpertKind::Mpc)).map_err(|e| mpc(&e))?,
        ),
        AnyTask::Walker(t) => Box::new(
            WalkerMpc::try_new(planned(t)?, |e| e.policy(ExpertKind::Mpc)).map_err(|e| mpc(&e))?,
        ),
        AnyTask::Octopus(t) => Box::new(
            OctopusMpc::try_new(planned(t)?, |e| e.policy(ExpertKind::Mpc)).map_err(|e| mpc(&e))?,
        ),
        AnyTask::Reach(_) | AnyTask::Adroit(_) => {
            return Err("not a planning task".into());
        }
    })
}

impl PyExpert {
    fn build(
        py: Python<'_>,
        task: &AnyTask,
        name: &str,
        kind: Option<&str>,
        seed: u64,
    ) -> PyResult<PyExpert> {
        let task = task.clone();
        let name = name.to_string();
        let kind_name = kind.map(str::to_string);
        py.detach(move || -> PyResult<PyExpert> {
            let (env, policy, kind): (AnyEnv, Box<dyn Policy + Send>, &str) = match task {
                AnyTask::Adroit(t) => {
                    if kind_name.as_deref().is_some_and(|k| k != "sampling") {
                        return Err(value_error(format!(
                            "the {name} expert is `sampling` (predictive-sampling MPC), not {:?}",
                            kind_name.unwrap_or_default()
                        )));
                    }
                    let settings = AdroitConfig::defaults_for(t.kind()).expert;
                    let expert = SamplingExpert::new(&t, settings).map_err(value_error)?;
                    (
                        AnyEnv::Adroit(TaskEnv::new(t).map_err(env_error)?),
                        Box::new(expert),
                        "sampling",
                    )
                }
                AnyTask::Reach(_) => {
                    return Err(value_error(
                        "reach has no expert: its learners are the DMP methods (`reach dmp-learn`)",
                    ));
                }
                other => {
                    let kind = match kind_name.as_deref() {
                        None | Some("tvlg") => "tvlg",
                        Some("mpc") => "mpc",
                        Some(other) => {
                            return Err(value_error(format!(
                                "the {name} experts are `tvlg` (the offline iLQG plans' \
                                 linear-Gaussian controllers, the default) and `mpc` (iLQG MPC \
                                 from every state), not {other:?}"
                            )));
                        }
                    };
                    let policy = if kind == "mpc" {
                        planned_mpc(&other)
                    } else {
                        match &other {
                            AnyTask::Pendulum(t) => planned_tvlg(t),
                            AnyTask::Cartpole(t) => planned_tvlg(t),
                            AnyTask::Peg(t) => planned_tvlg(t),
                            AnyTask::Swimmer(t) => planned_tvlg(t),
                            AnyTask::Walker(t) => planned_tvlg(t),
                            AnyTask::Octopus(t) => planned_tvlg(t),
                            AnyTask::Reach(_) | AnyTask::Adroit(_) => {
                                unreachable!("handled above")
                            }
                        }
                    }
                    .map_err(runtime_error)?;
                    let env = match other {
                        AnyTask::Pendulum(t) => {
                            AnyEnv::Pendulum(TaskEnv::new(t).map_err(env_error)?)
                        }
                        AnyTask::Cartpole(t) => {
                            AnyEnv::Cartpole(TaskEnv::new(t).map_err(env_error)?)
                        }
                        AnyTask::Peg(t) => AnyEnv::Peg(TaskEnv::new(t).map_err(env_error)?),
                        AnyTask::Swimmer(t) => AnyEnv::Swimmer(TaskEnv::new(t).map_err(env_error)?),
                        AnyTask::Walker(t) => AnyEnv::Walker(TaskEnv::new(t).map_err(env_error)?),
                        AnyTask::Octopus(t) => AnyEnv::Octopus(TaskEnv::new(t).map_err(env_error)?),
                        AnyTask::Reach(_) | AnyTask::Adroit(_) => unreachable!("handled above"),
                    };
                    (env, policy, kind)
                }
            };
            let action_dim = dispatch!(&env, AnyEnv, e => e.action_dim());
            Ok(PyExpert {
                inner: Mutex::new(ExpertInner {
                    env,
                    policy,
                    seed,
                    started: None,
                    action: vec![0.0; action_dim],
                }),
                name,
                kind: kind.to_string(),
            })
        })
    }
}

/// Where an expert is asked for a label: a flat state at a control step of an episode in a
/// condition.
struct Query<'a> {
    flat: &'a [f64],
    step: usize,
    condition: usize,
}

fn label<T: Task>(
    env: &mut TaskEnv<T>,
    policy: &mut dyn Policy,
    seed: u64,
    started: &mut Option<(usize, Vec<f64>)>,
    query: Query<'_>,
    action: &mut [f64],
) -> Result<(), String> {
    let Query {
        flat,
        step,
        condition,
    } = query;
    let params_len = env.task().params().len();
    let mut state =
        EnvState::from_flat(env.task().model(), params_len, flat).map_err(|e| e.to_string())?;
    state.step = step;
    state.condition = condition;
    env.set_state(&state).map_err(|e| e.to_string())?;
    // A new episode for the expert when its condition or parameters change, or at step 0.
    let fresh = step == 0
        || started
            .as_ref()
            .is_none_or(|(c, p)| *c != condition || *p != state.params);
    if fresh {
        policy
            .begin(&EpisodeStart {
                episode: 0,
                seed,
                condition,
                params: &state.params,
                state: &state.physics,
            })
            .map_err(|e: PolicyError| e.to_string())?;
        *started = Some((condition, state.params.clone()));
    }
    policy
        .act(
            &PolicyInput {
                step,
                obs: env.observation(),
                state: &state.physics,
            },
            action,
        )
        .map_err(|e| e.to_string())
}

#[pymethods]
impl PyExpert {
    /// `Expert(task, kind=None, seed=0)`: the task's expert — ADROIT: `sampling`
    /// (predictive-sampling MPC, ~60 ms a label on 2 cores); planning tasks: `tvlg` (the
    /// linear-Gaussian controllers of an offline iLQG plan per condition, planned now).
    #[new]
    #[pyo3(signature = (task, kind = None, seed = 0, model = None))]
    fn new(
        py: Python<'_>,
        task: &str,
        kind: Option<&str>,
        seed: u64,
        model: Option<PathBuf>,
    ) -> PyResult<PyExpert> {
        let any = load_task(task, model)?;
        PyExpert::build(py, &any, task, kind, seed)
    }

    /// The expert's action (action_dim) in `state` (a flat state, as `VecEnv.get_state`
    /// returns) at control step `step` of an episode in `condition`. An MPC expert keeps its
    /// plan between calls of one episode: label an episode's states in order.
    #[pyo3(signature = (state, step = 0, condition = 0))]
    fn act<'py>(
        &self,
        py: Python<'py>,
        state: PyReadonlyArray1<'py, f64>,
        step: usize,
        condition: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let flat: Vec<f64> = state.as_array().iter().copied().collect();
        let inner = &self.inner;
        let action = py
            .detach(|| {
                let mut guard = inner.lock().unwrap_or_else(|p| p.into_inner());
                let ExpertInner {
                    env,
                    policy,
                    seed,
                    started,
                    action,
                } = &mut *guard;
                dispatch!(env, AnyEnv, e => label(
                    e,
                    policy.as_mut(),
                    *seed,
                    started,
                    Query {
                        flat: &flat,
                        step,
                        condition,
                    },
                    action,
                ))
                .map(|()| action.clone())
            })
            .map_err(value_error)?;
        Ok(PyArray1::from_vec(py, action))
    }
}

/// A policy checkpoint (policy.safetensors): `act(obs)` is its mean action.
#[pyclass(name = "Policy", module = "apprentice._apprentice")]
struct PyPolicy {
    policy: GaussianPolicy<f32>,
    #[pyo3(get)]
    obs_dim: usize,
    #[pyo3(get)]
    act_dim: usize,
    #[pyo3(get)]
    task: Option<String>,
    #[pyo3(get)]
    hidden: Vec<usize>,
}

#[pymethods]
impl PyPolicy {
    /// Loads a checkpoint (validated: sizes against the tensors, before allocation).
    #[new]
    fn new(path: PathBuf) -> PyResult<PyPolicy> {
        let (policy, meta) = apprentice::io::checkpoint::load_policy(&path).map_err(value_error)?;
        Ok(PyPolicy {
            obs_dim: policy.obs_dim(),
            act_dim: policy.act_dim(),
            task: meta.task,
            hidden: meta.hidden,
            policy,
        })
    }

    /// The mean action (act_dim) for `obs` (obs_dim).
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let obs: Vec<f64> = obs.as_array().iter().copied().collect();
        let mut action = vec![0.0; self.act_dim];
        let mut ws = PolicyWorkspace::default();
        self.policy
            .act(&obs, &mut action, &mut ws)
            .map_err(value_error)?;
        Ok(PyArray1::from_vec(py, action))
    }
}

/// Reads a dataset (.npz, validated) into a dict: observations (N, obs_dim), actions
/// (N, act_dim), rewards (N), terminated (E), initial_states (E, state_dim), conditions (E),
/// success (E), episode_starts (E), episode_lengths (E), metadata (dict).
#[pyfunction]
fn load_dataset<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let data = apprentice::io::dataset::Dataset::load(&path).map_err(value_error)?;
    let eps = data.episodes();
    let (obs, act) = data.flat();
    let n = obs.len() / data.obs_dim.max(1);
    let dict = PyDict::new(py);
    dict.set_item(
        "observations",
        PyArray1::from_vec(py, obs).reshape([n, data.obs_dim])?,
    )?;
    dict.set_item(
        "actions",
        PyArray1::from_vec(py, act).reshape([n, data.act_dim])?,
    )?;
    let rewards: Vec<f64> = eps.iter().flat_map(|e| e.rewards.iter().copied()).collect();
    dict.set_item("rewards", PyArray1::from_vec(py, rewards))?;
    let mut starts = Vec::with_capacity(eps.len());
    let mut at = 0i64;
    for e in eps {
        starts.push(at);
        at += e.rewards.len() as i64;
    }
    dict.set_item("episode_starts", PyArray1::from_vec(py, starts))?;
    let lengths: Vec<i64> = eps.iter().map(|e| e.rewards.len() as i64).collect();
    dict.set_item("episode_lengths", PyArray1::from_vec(py, lengths))?;
    let terminated: Vec<bool> = eps.iter().map(|e| e.terminated).collect();
    dict.set_item("terminated", PyArray1::from_vec(py, terminated))?;
    let initial: Vec<f64> = eps
        .iter()
        .flat_map(|e| e.initial_state.iter().copied())
        .collect();
    dict.set_item(
        "initial_states",
        PyArray1::from_vec(py, initial).reshape([eps.len(), data.state_dim])?,
    )?;
    let conditions: Vec<i64> = eps.iter().map(|e| e.condition as i64).collect();
    dict.set_item("conditions", PyArray1::from_vec(py, conditions))?;
    let success: Vec<bool> = eps.iter().map(|e| e.success).collect();
    dict.set_item("success", PyArray1::from_vec(py, success))?;
    let json = py.import("json")?;
    dict.set_item(
        "metadata",
        json.call_method1("loads", (data.metadata.to_string(),))?,
    )?;
    Ok(dict)
}

/// The library's seed of episode `index` of a run seeded `seed` (the seeds the Rust
/// commands' episodes start from: `VecEnv.reset([episode_seed(s, i)])` starts as episode i
/// of a Rust run seeded s, for a task with one condition).
#[pyfunction]
fn episode_seed(seed: u64, index: usize) -> u64 {
    apprentice::env::episode_seed(seed, index)
}

/// The task names.
#[pyfunction]
fn tasks() -> Vec<&'static str> {
    registry::names()
}

/// The MuJoCo version in use (e.g. "2.2.2").
#[pyfunction]
fn mujoco_version() -> String {
    apprentice::sim::mujoco_version()
}

#[pymodule]
fn _apprentice(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyVecEnv>()?;
    m.add_class::<PyExpert>()?;
    m.add_class::<PyPolicy>()?;
    m.add_function(wrap_pyfunction!(load_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(tasks, m)?)?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add_function(wrap_pyfunction!(mujoco_version, m)?)?;
    Ok(())
}

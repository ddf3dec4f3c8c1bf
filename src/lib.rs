//! apprentice: optimal-control experts teach neural-network policies to control robots simulated
//! in MuJoCo.
//!
//! Layers (dependencies point down only):
//! - [`cli`]: what the binaries share (logging, `--model` resolution).
//! - [`sim`]: the safe simulation layer over MuJoCo 2.2.2 (`mujoco-sys`): models, data, states,
//!   stepping with typed errors, finite-difference linearization, parallel rollouts.
//! - [`control`]: optimal control (box QP, iLQG, …) over the simulation layer.
//! - [`task`]: planning tasks (model + residuals + horizon + success): pendulum, cartpole, pegs.
//! - [`io`]: run directories (configs, metrics, results) and plots.
//! - [`models`]: where the project's MJCF files and the fetched ADROIT models live.
//! - [`perf`]: the workloads and timers behind the benchmarks.

pub mod cli;
pub mod control;
pub mod dmp;
pub mod env;
pub mod io;
pub mod learn;
pub mod models;
pub mod nn;
pub mod perf;
pub mod seeds;
pub mod settings;
pub mod sim;
pub mod task;

//! apprentice: optimal-control experts teach neural-network policies to control robots simulated
//! in MuJoCo.
//!
//! Layers (dependencies point down only; docs/architecture.md has the map):
//! - [`cli`]: what the binaries share, as library code: flags, the one config loader, the
//!   subcommands of the planning and ADROIT binaries and the learning commands.
//! - [`learn`]: experts and learners as policies (TVLG, MPC over any planner, the ADROIT
//!   sampling expert, neural policies), behaviour cloning, DAgger, evaluation.
//! - [`env`]: environments over any task, the [`env::Policy`] trait and the one episode runner
//!   ([`env::VecEnv`]).
//! - [`task`]: every task an environment ([`task::Task`]); planning tasks add their cost
//!   ([`task::PlanningTask`]): pendulum, cartpole, pegs, reach, the ADROIT hand.
//! - [`control`]: costs, box QP and QP backends, iLQG, predictive sampling, the one
//!   [`control::planner::Planner`] interface, MPC settings and disturbances, linear-Gaussian
//!   controllers.
//! - [`io`]: run directories, datasets (.npz), checkpoints (safetensors), plots.
//! - [`sim`]: the safe simulation layer over MuJoCo (`mujoco-sys`): models, data, states,
//!   stepping with typed errors, finite-difference linearization, parallel rollouts.
//! - [`nn`], [`dmp`]: networks and movement primitives, independent of MuJoCo.
//! - Leaf modules: [`seeds`] (every seed derived from the run's), [`settings`] (settings that
//!   validate themselves), [`models`] (where the MJCF files live), [`perf`] (benchmark
//!   workloads).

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

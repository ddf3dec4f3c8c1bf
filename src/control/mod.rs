//! Optimal control: the experts every learner imitates.
//!
//! - [`boxqp`]: projected-Newton box QP (solution, free set, free-block Cholesky);
//! - [`qp`]: general QPs (linear inequalities on a knot's controls) behind a trait, Clarabel first;
//! - [`cost`]: costs as named terms over residuals, Gauss-Newton quadratization;
//! - [`problem`]: a trajectory-optimization problem on a MuJoCo model;
//! - [`ilqg`]: iLQG with box-constrained controls and parallel line search;
//! - [`planner`]: the one planner interface (set state, improve, action, shift), implemented
//!   by iLQG and predictive sampling;
//! - [`mpc`]: MPC settings and the disturbance schedule (pushes, sensor noise);
//! - [`sampling`]: predictive sampling over control spaces (hand synergies);
//! - [`tvlg`]: time-varying linear-Gaussian controllers (act, sample, save, load);
//! - [`dynamics`]: fitted time-varying linear-Gaussian dynamics under a GMM prior (GPS);
//! - [`lqg_kl`]: the KL-constrained LQG step of guided policy search (dual search on η);
//! - [`cem`]: the cross-entropy method over open-loop controls (GPS's model-free baseline);
//! - [`norm`]: norms of residuals with analytic gradients and PSD Hessians;
//! - [`linalg`]: the small dense kernels the per-knot problems use.

pub mod boxqp;
pub mod cem;
pub mod cost;
pub mod dynamics;
pub mod ilqg;
pub mod linalg;
pub mod lqg_kl;
pub mod mpc;
pub mod norm;
pub mod planner;
pub mod problem;
pub mod qp;
pub mod sampling;
pub mod tvlg;

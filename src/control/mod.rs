//! Optimal control: the experts every learner imitates.
//!
//! - [`boxqp`]: projected-Newton box QP (solution, free set, free-block Cholesky);
//! - [`qp`]: general QPs (linear inequalities on a knot's controls) behind a trait, Clarabel first;
//! - [`linalg`]: the small dense kernels the per-knot problems use.

pub mod boxqp;
pub mod linalg;
pub mod qp;

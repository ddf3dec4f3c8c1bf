//! Neural networks, natively in Rust (no MuJoCo in here): an MLP on one flat parameter buffer
//! with forward, backward and forward-mode (JVP) passes; a fast `tanh`; Adam; the Gaussian
//! policy of mjrl with frozen normalization and its Fisher-vector product; conjugate gradient;
//! a value function; data-parallel behaviour-cloning steps.
//!
//! Matrix products use matrixmultiply's kernels through nalgebra; parallelism is over the
//! batch (rayon), never inside a product (too little work per call at these sizes).

pub mod activation;
pub mod adam;
pub mod cg;
pub mod error;
pub mod gaussian;
pub mod mlp;
pub mod scalar;
pub mod train;
pub mod value;

pub use activation::Activation;
pub use adam::{Adam, AdamSettings};
pub use cg::{CgReport, conjugate_gradient};
pub use error::NnError;
pub use gaussian::{BcLoss, GaussianPolicy, Normalization, PolicyWorkspace};
pub use mlp::{Mlp, Workspace};
pub use scalar::{Real, fast_tanh};
pub use train::BcTrainer;
pub use value::ValueFunction;

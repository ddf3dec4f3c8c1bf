//! Time-varying linear-Gaussian controllers: the one controller type of the house, what the
//! optimal-control expert hands to learners and what guided policy search improves.
//!
//! At knot t, `u ~ N(ū_t + K_t (x ⊖ x̄_t), Σ_t)`, clamped to the control bounds. The state
//! difference is taken in tangent space (`dq` by `mj_differentiatePos`, then `qvel`, `act`),
//! which free and ball joints need. Two covariance forms ([`Covariance`]):
//!
//! - iLQG's output ([`LinearGaussianController::from_ilqg`]): `Σ_t = scale · Q̃uu,t⁻¹` from
//!   the Cholesky factors of the regularized control Hessian of the last backward pass;
//! - guided policy search's controllers (its starting controllers and every LQG-KL step):
//!   `Σ_t` itself, in absolute form — nominal x̄ = 0 and ū = k, so that the action is
//!   `K_t x + k_t` on x = [qpos; qvel; act], valid where positions are their own tangent
//!   (nq = nv; [`LinearGaussianController::affine`]).
//!
//! One concept per file: `error.rs` ([`ControllerError`]), `covariance.rs` ([`Covariance`],
//! [`NoiseFactors`]), `controller.rs` ([`LinearGaussianController`], [`Shape`]: act, sample,
//! the affine form), `file.rs` (save, load), `noise.rs` ([`smooth_noise`]). The controller acts
//! as an [`crate::env::Policy`] through [`crate::learn::experts::TvlgExpert`].

mod controller;
mod covariance;
mod error;
mod file;
mod noise;

pub use controller::{LinearGaussianController, Shape};
pub use covariance::{Covariance, NoiseFactors};
pub use error::ControllerError;
pub use noise::smooth_noise;

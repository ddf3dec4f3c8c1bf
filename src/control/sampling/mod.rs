//! Predictive sampling (MJPC's sampling planner, Howell et al. 2022): a receding-horizon
//! planner that perturbs a nominal control spline with Gaussian noise, rolls every candidate
//! out on the model, and keeps the cheapest. It needs no derivatives, so it goes where
//! gradient-based planning stalls on contact (grasping, in-hand rotation). Costs are the same
//! residuals and named [`Terms`] as iLQG's, read at the same point of each control step
//! ([`Data::control_step_observed`]).
//!
//! Controls are a piecewise-linear spline of `knots` knots spread over the horizon, clamped to
//! the control bounds. Candidate 0 is always the (time-shifted) nominal, so a replan never
//! picks anything worse than keeping the current plan. Rollouts run in parallel in the
//! current rayon pool (one `Data` per chunk of candidates); the noise is drawn from a seed the
//! caller passes, so the plan is the same whatever the thread count.
//!
//! One concept per file, as `control/ilqg/`: `settings.rs` ([`SamplingSettings`]), `error.rs`
//! ([`SamplingError`]), `space.rs` ([`ControlSpace`]), `sampler.rs` ([`PredictiveSampler`]: one
//! replan) and `planner.rs` ([`SamplingPlanner`]: the sampler behind the
//! [`crate::control::planner::Planner`] interface).

mod error;
mod planner;
mod sampler;
mod settings;
mod space;

pub use error::SamplingError;
pub use planner::SamplingPlanner;
pub use sampler::{PredictiveSampler, ReplanStats, ReplanTimings, SamplingProblem};
pub use settings::SamplingSettings;
pub use space::ControlSpace;

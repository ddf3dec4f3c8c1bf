//! The safe simulation layer over MuJoCo 2.2.2: the only module besides `mujoco-sys` that
//! contains `unsafe` code.
//!
//! - [`Model`]: a compiled MJCF model (immutable when shared; editable on an owned copy);
//! - [`Data`]: one simulation's state and workspace; stepping with typed errors;
//! - [`State`]: the full physical state, saved and restored bit-exactly;
//! - [`linearize`]: finite-difference linearization (MuJoCo's and ours) of single knots and
//!   whole trajectories;
//! - [`rollout()`]: many rollouts in parallel, deterministic whatever the thread count;
//! - [`render`]: offscreen frames with MuJoCo's renderer in a headless EGL context.
//!
//! ```no_run
//! use apprentice::sim::{Data, Model};
//! let model = Model::from_xml_path("models/pendulum.xml")?;
//! let mut data = Data::new(&model)?;
//! data.set_ctrl(&[0.5])?;
//! data.step_n(&model, 10)?;
//! println!("angle after 10 steps: {} rad", data.qpos()[0]);
//! # Ok::<(), apprentice::sim::SimError>(())
//! ```

mod data;
mod engine;
mod error;
pub mod linearize;
mod model;
mod names;
mod object;
pub mod raw;
pub mod render;
mod rollout;
mod state;

pub use data::{Contact, Data};
pub use error::{SimError, SimResult, Warning};
pub use model::{Integrator, JointType, Model, Sizes};
pub use object::ObjectKind;
pub use rollout::{ControlLaw, Rollout, RolloutSettings, replicate, rollout, rollout_sequential};
pub use state::State;

/// The version of the MuJoCo library in use, e.g. `"2.2.2"`.
pub fn mujoco_version() -> String {
    // SAFETY: mj_versionString returns a static NUL-terminated string.
    unsafe { std::ffi::CStr::from_ptr(mujoco_sys::mj_versionString()) }
        .to_string_lossy()
        .into_owned()
}

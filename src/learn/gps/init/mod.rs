//! Guided policy search's starting controllers, all in one place and all the one controller
//! type ([`LinearGaussianController`], affine form): [`initial_controller`] makes the one
//! `gps.init` names.
//!
//! - `zero`, `lqr`, `pd` (`simple.rs`: [`init_lqr`], [`init_pd`]): no demonstration; the
//!   task's initial controls are added to their bias;
//! - `plan`: the feedback controller of the task's iLQG plan ([`crate::task::plan`]), in
//!   affine form with `init_var`·I;
//! - `track` (`track.rs`): time-varying LQR tracking that plan;
//! - `mpc` (`demo.rs`): a controller fitted to noisy MPC demonstrations, recorded on the one
//!   runner (MPC as a policy, the noisy-expert wrapper, the episode's record).

pub mod demo;
mod simple;
pub mod track;

pub use simple::{InitLqrSettings, init_lqr, init_pd};

use super::{GpsSettings, InitKind, LearnError, Sampler};
pub(crate) use super::{plan_task, task_problem};
use crate::control::lqg_kl::LqgKlError;
use crate::control::tvlg::{LinearGaussianController, Shape};
use crate::task::PlanningTask;

/// The starting controller `settings.init` names for `task` (its current condition, start
/// state and first stage), seeded `seed` (the MPC demonstrations' noise), with demonstrations
/// sampled on `sampler`.
///
/// Errors: the settings'; a plan or demonstrations of another horizon or state size; the
/// planner's, the simulator's and the fits' errors as [`LearnError`].
pub fn initial_controller<T: PlanningTask>(
    task: &T,
    settings: &GpsSettings,
    seed: u64,
    sampler: &mut Sampler<T>,
) -> Result<LinearGaussianController, LearnError> {
    let problem = task_problem(task)?;
    let model = task.model();
    let sizes = model.sizes();
    let shape = Shape::of(model, problem.substeps);
    let (dx, du, steps) = (sizes.nx(), sizes.nu, problem.horizon);
    let x0: Vec<f64> = problem.initial_state.stacked().collect();
    let mut controller = match settings.init {
        InitKind::Zero => LinearGaussianController::zero(&shape, steps, settings.init_var),
        InitKind::Lqr => init_lqr(
            &shape,
            &x0,
            steps,
            &InitLqrSettings {
                init_var: settings.init_var,
                stiffness: settings.init_stiffness,
                stiffness_vel: settings.init_stiffness_vel,
                final_weight: settings.init_final_weight,
                gains: (!settings.init_gains.is_empty()).then(|| settings.init_gains.clone()),
                dt: model.timestep() * problem.substeps as f64,
            },
        )?,
        InitKind::Pd => init_pd(
            &shape,
            &x0,
            steps,
            settings.init_pd_gain,
            settings.init_pd_vel_mult,
            settings.init_var,
        )?,
        InitKind::Plan => {
            let plan = plan_task(task)?;
            if plan.controller.horizon != steps || plan.controller.nq != sizes.nq {
                return Err(LearnError::Setting(crate::settings::SettingError::new(
                    "gps.init",
                    "plan",
                    format!(
                        "a plan of {steps} steps over nq {} (the plan has {} over nq {})",
                        sizes.nq, plan.controller.horizon, plan.controller.nq
                    ),
                )));
            }
            let plan = &plan.controller;
            let gain: Vec<_> = (0..steps).map(|t| plan.gain_matrix(t)).collect();
            let bias = (0..steps)
                .map(|t| plan.affine_bias(t))
                .collect::<Result<Vec<_>, _>>()?;
            let cov = vec![nalgebra::DMatrix::identity(du, du) * settings.init_var; steps];
            LinearGaussianController::affine(&shape, &gain, &bias, &cov)?
        }
        InitKind::Track => track::tracking_controller(
            task,
            track::TrackWeights {
                position: settings.init_stiffness,
                velocity: settings.init_stiffness_vel,
                final_weight: settings.init_final_weight,
            },
            settings.init_var,
        )?,
        InitKind::Mpc => {
            let demos = demo::mpc_demonstrations(
                task,
                sampler,
                settings.init_demos,
                settings.init_demo_noise,
                seed,
            )?;
            if demos.steps != steps || demos.dx != dx {
                return Err(LqgKlError::Dimension(format!(
                    "demonstrations of {} steps over dx {}; {steps} over {dx} expected",
                    demos.steps, demos.dx
                ))
                .into());
            }
            demo::fit_controller(
                &shape,
                &demos,
                settings.init_window,
                settings.init_ridge,
                settings.init_var,
            )?
        }
    };
    // The plan's and the demonstrations' controllers already hold their controls.
    if !settings.init.from_demonstration() {
        for (k, u) in controller.ctrl.iter_mut().enumerate() {
            *u += problem.initial_ctrls.get(k).copied().unwrap_or(0.0);
        }
    }
    Ok(controller)
}

//! The experts every learner imitates, as [`Policy`]s.
//!
//! - this file: the planning tasks' experts planned once per task condition (offline iLQG
//!   through the task's planning stages gives each condition a plan and its linear-Gaussian
//!   controller); [`PlannedExperts::policy`] makes a fresh expert of either kind (one per
//!   worker of the episode runner);
//! - [`planned`]: those experts as policies ([`TvlgExpert`], [`MpcExpert`]);
//! - [`adroit`]: the ADROIT hand's sampling-MPC expert ([`SamplingExpert`]);
//! - [`noisy`]: any expert with noise injected into its executed actions and its clean action
//!   as the label (DART demonstrations, [`NoisyExpert`], [`DemoNoise`]).
//!
//! The ADROIT expert lives here, beside the other experts, rather than beside its tasks in
//! `task::adroit`: an expert is a [`Policy`] over MPC ([`super::mpc::MpcPolicy`]), both in
//! layers above the tasks. Its task-specific parts (the planning cost, the hand synergies)
//! are in `task::adroit`.

pub mod adroit;
pub mod noisy;
pub mod planned;

pub use adroit::{ExpertSettings, SamplingExpert};
pub use noisy::{DemoNoise, NoisyExpert};
pub use planned::{ExplorationNoise, LinearGaussianPolicy, MpcExpert, TvlgExpert};

use crate::control::ilqg::IlqgSettings;
use crate::control::mpc::MpcSettings;
use crate::control::tvlg::LinearGaussianController;
use crate::env::{Policy, PolicyError};
use crate::task::{PlanningTask, plan};

use super::LearnError;

/// Which expert labels.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum ExpertKind {
    /// The time-varying linear-Gaussian controller of an offline iLQG plan per condition
    /// (fast; weak away from its nominal trajectory).
    Tvlg,
    /// Receding-horizon iLQG from every visited state, seeded by the offline plan.
    Mpc,
}

impl ExpertKind {
    /// The name used on the command line and in configs.
    pub fn name(self) -> &'static str {
        match self {
            ExpertKind::Tvlg => "tvlg",
            ExpertKind::Mpc => "mpc",
        }
    }
}

/// One offline plan per condition of a planning task.
pub struct PlannedExperts<T: PlanningTask> {
    /// The task in each condition (at its last planning stage).
    pub tasks: Vec<T>,
    /// The planned controls of each condition (T × nu).
    pub plans: Vec<Vec<f64>>,
    /// The linear-Gaussian controller of each plan.
    pub controllers: Vec<LinearGaussianController>,
    /// Whether each plan's final state is a success.
    pub plan_success: Vec<bool>,
    /// The iLQG iterations of each plan, every stage counted.
    pub plan_iterations: Vec<usize>,
    /// Settings of the MPC experts.
    pub mpc: MpcSettings,
}

impl<T: PlanningTask> PlannedExperts<T> {
    /// Plans every condition of `task` (copies of it moved to each condition) with `ilqg`;
    /// `progress(c)` after each condition's plan.
    ///
    /// Errors: [`LearnError::Task`] for a condition the task refuses, [`LearnError::Plan`]
    /// if a plan fails.
    pub fn plan(
        task: &T,
        ilqg: IlqgSettings,
        covariance_scale: f64,
        mpc: MpcSettings,
        mut progress: impl FnMut(usize, bool),
    ) -> Result<PlannedExperts<T>, LearnError> {
        let mut experts = PlannedExperts {
            tasks: Vec::new(),
            plans: Vec::new(),
            controllers: Vec::new(),
            plan_success: Vec::new(),
            plan_iterations: Vec::new(),
            mpc,
        };
        for c in 0..task.conditions() {
            let mut t = task.clone();
            t.set_condition(c)?;
            let p = plan(&mut t, ilqg, covariance_scale).map_err(|source| LearnError::Plan {
                condition: c,
                source,
            })?;
            progress(c, p.success);
            experts.plans.push(p.ctrls);
            experts.controllers.push(p.controller);
            experts.plan_success.push(p.success);
            experts.plan_iterations.push(p.stats.len());
            experts.tasks.push(t);
        }
        Ok(experts)
    }

    /// The linear-Gaussian controllers of the offline plans, one per condition.
    pub fn controllers(&self) -> &[LinearGaussianController] {
        &self.controllers
    }

    /// A fresh expert of `kind` over every condition.
    ///
    /// Errors: as [`TvlgExpert::new`] and [`MpcExpert::new`].
    pub fn policy(&self, kind: ExpertKind) -> Result<Box<dyn Policy + Send + '_>, PolicyError> {
        Ok(match kind {
            ExpertKind::Tvlg => Box::new(TvlgExpert::new(
                self.controllers.clone(),
                self.tasks[0].model(),
            )?),
            ExpertKind::Mpc => Box::new(MpcExpert::new(&self.tasks, &self.plans, self.mpc)?),
        })
    }
}

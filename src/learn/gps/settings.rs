//! [`GpsSettings`] (`[gps]` of a config file) with their defaults, the task's own from its
//! settings file, and their validation; [`InitKind`], the starting controller.

use crate::control::dynamics::{FitSettings, GmmSettings};
use crate::learn::LearnError;

/// Settings of [`super::train`] (`[gps]` in a config file: missing fields take their defaults,
/// unknown ones are refused).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GpsSettings {
    /// Iterations. Default 15 (peg3d inserts after 11).
    pub iterations: usize,
    /// Samples per iteration. Default 5, the NIPS 2014 setting with the prior (20 without).
    pub samples: usize,
    /// KL step per time step (nats). Default 0.2, cbfinn/gps's `kl_step`.
    pub kl_step: f64,
    /// Lower bound of the step multiplier. Default 0.01.
    pub min_step_mult: f64,
    /// Upper bound of the step multiplier. Default 10.
    pub max_step_mult: f64,
    /// Action variance of the initial controller (control units²). Default 1.
    pub init_var: f64,
    /// The initial controller. Default `zero`.
    pub init: InitKind,
    /// `init = "lqr"` and `"track"`: weight on the joint positions of its cost (default 1).
    pub init_stiffness: f64,
    /// `init = "lqr"` and `"track"`: weight on the velocities relative to the positions
    /// (default 0.5).
    pub init_stiffness_vel: f64,
    /// `init = "lqr"` and `"track"`: weight of the last step (default 1; cbfinn's peg
    /// examples 50).
    pub init_final_weight: f64,
    /// `init = "lqr"`: per-joint gain of the guessed double integrator (empty: ones; the peg
    /// examples 1 / PR2 gains).
    pub init_gains: Vec<f64>,
    /// `init = "pd"`: the position gain (default 10).
    pub init_pd_gain: f64,
    /// `init = "pd"`: the velocity gain relative to it (default 0.01).
    pub init_pd_vel_mult: f64,
    /// `init = "mpc"`: the MPC demonstrations the controller is fitted to (default 8).
    pub init_demos: usize,
    /// `init = "mpc"`: standard deviation of the white noise on the demonstrations' executed
    /// controls (control units; it excites the deviations the gains are read from). Default
    /// 0.05.
    pub init_demo_noise: f64,
    /// `init = "mpc"`: the fit pools the deviations over ±this many steps. Default 2.
    pub init_window: usize,
    /// `init = "mpc"`: ridge of the fit, relative to the state deviations' mean variance.
    /// Default 0.01.
    pub init_ridge: f64,
    /// Time smoothing of the exploration noise, σ in control steps (0: white). Default 2.
    pub smoothing: f64,
    /// Iterations on each of the task's planning stages before its last (the iLQG
    /// expert's curriculum: peg insertion hovers above the opening, then enters it, then
    /// reaches the floor); 0 minimizes the task's own cost from the start. Default 0.
    pub stage_iterations: usize,
    /// Fit the dynamics under the GMM prior (`gmm`) over the recent trajectories; false fits
    /// each iteration's samples alone (then give it more samples than dx + du). Default true.
    pub prior: bool,
    /// The GMM prior.
    pub gmm: GmmSettings,
    /// The dynamics regression.
    pub fit: FitSettings,
    /// Finite-difference step of the cost quadratization (units of each coordinate).
    /// Default 1e-6.
    pub fd_eps: f64,
    /// Consecutive failed LQG steps (no η up to 1e16 gave a positive-definite backward pass)
    /// after which the run stops, keeping what it has, with the error. A failed step keeps
    /// the controller, halves the step multiplier and samples again. Default 3.
    pub max_failed_steps: usize,
    /// Weight of the actuator-limit penalty (cost per control unit²; 0: none): where the
    /// controller's mean action under the fitted dynamics leaves its actuator's range, the
    /// LQG step's cost gains ½·weight·(u − bound)² ([`lqg_kl::add_limit_penalty`]); without
    /// it the octopus arm's muscle activations (clamped to [0, 1]) sat a third of the time
    /// outside their range, up to 3 beyond it, and GPS stalled 0.036 m from the target.
    /// Default 1.
    pub limit_penalty: f64,
}

impl Default for GpsSettings {
    fn default() -> Self {
        GpsSettings {
            iterations: 15,
            samples: 5,
            kl_step: 0.2,
            min_step_mult: 0.01,
            max_step_mult: 10.0,
            init_var: 1.0,
            init: InitKind::Zero,
            init_stiffness: 1.0,
            init_stiffness_vel: 0.5,
            init_final_weight: 1.0,
            init_gains: Vec::new(),
            init_pd_gain: 10.0,
            init_pd_vel_mult: 0.01,
            init_demos: 8,
            init_demo_noise: 0.05,
            init_window: 2,
            init_ridge: 0.01,
            smoothing: 2.0,
            stage_iterations: 0,
            prior: true,
            gmm: GmmSettings::default(),
            fit: FitSettings::default(),
            fd_eps: 1e-6,
            max_failed_steps: 3,
            limit_penalty: 1.0,
        }
    }
}

impl GpsSettings {
    /// The defaults with the task's own GPS settings: the `[gps]` table of its settings file
    /// (`configs/<task>.toml`, [`crate::task::registry`]; the swimmer's exploration, the
    /// walker's tracked start, the octopus arm's prior window, the pegs' `init_lqr` start,
    /// each with the figures that chose it); the defaults for a task that is not registered.
    pub fn for_task(task: &str) -> GpsSettings {
        crate::task::registry::table_or_default(task, "gps")
    }

    /// Errors: [`LearnError::Setting`] naming a value out of range; the prior's and the
    /// fit's settings as [`LearnError::Dynamics`].
    pub fn validate(&self) -> Result<(), LearnError> {
        use crate::settings::{count_within, non_negative, positive};
        count_within("gps.iterations", self.iterations, 1, 100_000)?;
        count_within("gps.samples", self.samples, 2, 100_000)?;
        positive("gps.kl_step", self.kl_step)?;
        positive("gps.min_step_mult", self.min_step_mult)?;
        positive("gps.max_step_mult", self.max_step_mult)?;
        if self.min_step_mult > self.max_step_mult {
            return Err(crate::settings::SettingError::new(
                "gps.min_step_mult",
                self.min_step_mult.to_string(),
                format!("at most gps.max_step_mult ({})", self.max_step_mult),
            )
            .into());
        }
        positive("gps.init_var", self.init_var)?;
        positive("gps.init_stiffness", self.init_stiffness)?;
        non_negative("gps.init_stiffness_vel", self.init_stiffness_vel)?;
        positive("gps.init_final_weight", self.init_final_weight)?;
        for g in &self.init_gains {
            positive("gps.init_gains", *g)?;
        }
        non_negative("gps.init_pd_gain", self.init_pd_gain)?;
        non_negative("gps.init_pd_vel_mult", self.init_pd_vel_mult)?;
        count_within("gps.init_demos", self.init_demos, 2, 10_000)?;
        non_negative("gps.init_demo_noise", self.init_demo_noise)?;
        count_within("gps.init_window", self.init_window, 0, 1_000)?;
        non_negative("gps.init_ridge", self.init_ridge)?;
        non_negative("gps.smoothing", self.smoothing)?;
        positive("gps.fd_eps", self.fd_eps)?;
        count_within("gps.max_failed_steps", self.max_failed_steps, 1, 1_000)?;
        non_negative("gps.limit_penalty", self.limit_penalty)?;
        if self.prior {
            self.gmm.validate()?;
        }
        self.fit.validate()?;
        Ok(())
    }
}

/// The initial controller of [`train`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitKind {
    /// Zero gains, the task's initial controls as the bias, `init_var`·I.
    Zero,
    /// `init_lqr`: LQR of a guessed double integrator holding the start state
    /// ([`crate::learn::gps::init::init_lqr`]) plus the initial controls.
    Lqr,
    /// `init_pd`: a PD servo to the start state ([`crate::learn::gps::init::init_pd`]) plus the initial controls.
    Pd,
    /// A demonstration: the feedback controller of an iLQG plan on the true model with the
    /// task's own iLQG settings ([`crate::task::plan`]), `u = ū_t + K_t (x − x̄_t)`, with
    /// `init_var`·I (NIPS 2014 started the walker from a demonstration with a stabilizing
    /// controller). The plan's model rollouts are not counted as samples.
    Plan,
    /// Demonstrations of a stabilizing controller: receding-horizon iLQG on the true model
    /// (warm-started by the task's plan) run `init_demos` times with noise `init_demo_noise`
    /// on its controls, and the time-varying linear controller fitted to them
    /// ([`demo::fit_controller`]), with `init_var`·I. The demonstrations are not counted as
    /// samples.
    Mpc,
    /// A stabilizing tracker of a demonstration: time-varying LQR on the true model
    /// linearized along the task's iLQG plan, with a cost on every coordinate's deviation
    /// from it (`init_stiffness` on positions, `init_stiffness_vel` relative on velocities,
    /// `init_final_weight` on the last step, 1 on the controls; [`track::tracking_controller`]),
    /// with `init_var`·I. The plan and the linearization are not counted as samples.
    Track,
}

impl InitKind {
    /// Its name in a config file (`init = "…"`).
    pub fn name(self) -> &'static str {
        match self {
            InitKind::Zero => "zero",
            InitKind::Lqr => "lqr",
            InitKind::Pd => "pd",
            InitKind::Plan => "plan",
            InitKind::Mpc => "mpc",
            InitKind::Track => "track",
        }
    }

    /// Whether the initial controller comes from a demonstration on the true model (plan,
    /// mpc, track): it already holds its controls, and its model rollouts are not samples.
    pub fn from_demonstration(self) -> bool {
        matches!(self, InitKind::Plan | InitKind::Mpc | InitKind::Track)
    }
}

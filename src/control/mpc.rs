//! MPC's settings (which planner, its budgets), the planner of an iLQG problem
//! ([`planner_for`]), and the disturbance schedule (pushes and sensor noise) the binaries and
//! the tests share. The receding-horizon loop itself is [`crate::learn::mpc::MpcPolicy`], over
//! the one [`Planner`] interface.

use super::cost::Residual;
use super::ilqg::{Ilqg, IlqgPlanner, IlqgSettings};
use super::planner::{Budget, Planner, PlannerError, PlannerKind};
use super::problem::Problem;
use super::sampling::{SamplingPlanner, SamplingSettings};
use crate::sim::{Data, State};

/// Settings of MPC. In a config file, missing fields take their defaults.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MpcSettings {
    /// Which planner. Default `ilqg`.
    pub planner: PlannerKind,
    /// Planner iterations per control step (iLQG iterations, sampling replans). Default 1
    /// (MJPC's choice).
    pub iterations_per_step: usize,
    /// Iterations of an episode's first plan. Default 20.
    pub warmup_iterations: usize,
    /// iLQG settings (its `max_iterations` is not used: the budgets above are).
    pub ilqg: IlqgSettings,
    /// Predictive-sampling settings (its `horizon` in control steps).
    pub sampling: SamplingSettings,
}

impl Default for MpcSettings {
    fn default() -> Self {
        MpcSettings {
            planner: PlannerKind::Ilqg,
            iterations_per_step: 1,
            warmup_iterations: 20,
            ilqg: IlqgSettings::default(),
            sampling: SamplingSettings::default(),
        }
    }
}

impl MpcSettings {
    /// The warm-up budget.
    pub fn warmup(&self) -> Budget {
        Budget::iterations(self.warmup_iterations)
    }
    /// The per-step budget.
    pub fn per_step(&self) -> Budget {
        Budget::iterations(self.iterations_per_step)
    }
}

/// The planner `settings.planner` names for `problem`: iLQG on the problem (its horizon), or
/// predictive sampling on the problem's costs over every actuator (the sampling settings'
/// horizon).
///
/// Errors: the planner's construction (a failed initial rollout, unbounded controls for
/// sampling).
pub fn planner_for<'m, R, RT>(
    problem: Problem<'m, R, RT>,
    settings: &MpcSettings,
) -> Result<Box<dyn Planner + 'm>, PlannerError>
where
    R: Residual + Send + Sync + 'm,
    RT: Residual + Send + Sync + 'm,
{
    Ok(match settings.planner {
        PlannerKind::Ilqg => Box::new(IlqgPlanner::new(Ilqg::new(problem, settings.ilqg)?)),
        PlannerKind::Sampling => {
            Box::new(SamplingPlanner::for_problem(problem, settings.sampling)?)
        }
    })
}

/// The MPC disturbance schedule the binaries and the tests share: [`Pushes`] on the simulated
/// system and [`SensorNoise`] on the state the planner sees, both drawn from one seed
/// ([`crate::seeds::Stream::Disturbance`]).
#[derive(Debug, Clone)]
pub struct Disturbances {
    /// The pushes.
    pub pushes: Pushes,
    /// The sensor noise.
    pub noise: SensorNoise,
}

impl Disturbances {
    /// Pushes of magnitude `push` on any of the `nv` dofs over `steps` control steps, and
    /// sensor noise of standard deviation `noise`.
    pub fn new(seed: u64, steps: usize, nv: usize, push: f64, noise: f64) -> Disturbances {
        let dofs: Vec<usize> = (0..nv).collect();
        Disturbances::on_dofs(seed, steps, &dofs, push, noise)
    }

    /// The same with pushes only on `dofs` (none if empty).
    pub fn on_dofs(seed: u64, steps: usize, dofs: &[usize], push: f64, noise: f64) -> Disturbances {
        Disturbances {
            pushes: Pushes::new(seed, steps, dofs, push),
            noise: SensorNoise::new(seed, noise),
        }
    }
}

/// Pushes: a generalized force of magnitude `push` (N or N·m, random sign) on one of the
/// candidate dofs (drawn at random) for [`Pushes::DURATION`] control steps every
/// [`Pushes::PERIOD`] steps, the first at step 100.
#[derive(Debug, Clone, PartialEq)]
pub struct Pushes {
    /// (first step, dof, generalized force) of every push.
    pub pushes: Vec<(usize, usize, f64)>,
}

impl Pushes {
    /// Control steps between the starts of two pushes.
    pub const PERIOD: usize = 100;
    /// Control steps a push lasts.
    pub const DURATION: usize = 5;

    /// The pushes of a run seeded `seed` over `steps` control steps.
    pub fn new(seed: u64, steps: usize, dofs: &[usize], push: f64) -> Pushes {
        use rand::Rng;
        let mut rng = crate::seeds::rng(seed, crate::seeds::Stream::Disturbance, 0);
        let pushes = if dofs.is_empty() || push == 0.0 {
            Vec::new()
        } else {
            (1..=steps / Self::PERIOD)
                .map(|k| {
                    let dof = dofs[rng.random_range(0..dofs.len())];
                    let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                    (k * Self::PERIOD, dof, sign * push)
                })
                .collect()
        };
        Pushes { pushes }
    }

    /// Writes the push of control step `step` into `data`'s `qfrc_applied` (which the caller
    /// cleared).
    pub fn apply(&self, step: usize, data: &mut Data) {
        for &(at, dof, f) in &self.pushes {
            if (at..at + Self::DURATION).contains(&step) {
                data.qfrc_applied_mut()[dof] = f;
            }
        }
    }
}

/// Gaussian sensor noise added to every qpos and qvel entry of the planner's state.
#[derive(Debug, Clone)]
pub struct SensorNoise {
    normal: Option<rand_distr::Normal<f64>>,
    rng: rand_chacha::ChaCha8Rng,
}

impl SensorNoise {
    /// Noise of standard deviation `std` (no noise unless finite and > 0; the config loader
    /// refuses a negative or non-finite value before it gets here).
    pub fn new(seed: u64, std: f64) -> SensorNoise {
        SensorNoise {
            normal: (std.is_finite() && std > 0.0)
                .then(|| rand_distr::Normal::new(0.0, std).expect("finite, > 0")),
            rng: crate::seeds::rng(seed, crate::seeds::Stream::Disturbance, 1),
        }
    }

    /// Adds the noise to `state`.
    pub fn apply(&mut self, state: &mut State) {
        use rand_distr::Distribution;
        if let Some(normal) = &self.normal {
            for v in state.qpos.iter_mut().chain(state.qvel.iter_mut()) {
                *v += normal.sample(&mut self.rng);
            }
        }
    }
}

impl crate::settings::Validate for MpcSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        crate::settings::at_least("iterations_per_step", self.iterations_per_step, 1)?;
        self.ilqg.validate().map_err(|e| e.within("ilqg"))?;
        self.sampling.validate().map_err(|e| e.within("sampling"))
    }
}

//! The planning tasks' experts as [`Policy`]s: the offline iLQG expert (one linear-Gaussian
//! controller per task condition) and the MPC expert (MPC with either planner from every
//! visited state, warm-started from each condition's offline plan).

use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};

use crate::control::mpc::{MpcSettings, planner_for};
use crate::control::planner::Planner;
use crate::control::tvlg::{LinearGaussianController, NoiseFactors, smooth_noise};
use crate::env::{EpisodeStart, Policy, PolicyError, PolicyInput};
use crate::learn::mpc::MpcPolicy;
use crate::sim::Model;
use crate::task::PlanningTask;

/// Where [`LinearGaussianPolicy`]'s sampled actions draw their standard-normal noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExplorationNoise {
    /// White, a fresh draw per step from the runner's generator (seeded by the episode's seed).
    White,
    /// Guided policy search's: the whole episode's noise drawn at its start from
    /// [`crate::seeds::rng`]`(seed, Exploration, episode index)` and smoothed in time with a
    /// Gaussian of `sigma` steps ([`smooth_noise`]; 0 leaves it white), so that sample i of a
    /// run is the same whichever worker draws it.
    Smoothed {
        /// The run's seed.
        seed: u64,
        /// The smoothing's standard deviation, in control steps.
        sigma: f64,
    },
}

/// `controller`'s action at the input's step for the input's state: its mean, clamped, or with
/// `noise` (nu standard-normal draws, under `factors`) a sample.
fn controller_action(
    controller: &LinearGaussianController,
    factors: &NoiseFactors,
    model: &Model,
    input: &PolicyInput<'_>,
    noise: Option<&[f64]>,
    action: &mut [f64],
) -> Result<(), PolicyError> {
    let s = input.state;
    let t = input.step;
    match noise {
        None => controller.act(model, t, &s.qpos, &s.qvel, &s.act, action)?,
        Some(noise) => {
            controller.sample_with(factors, model, t, &s.qpos, &s.qvel, &s.act, noise, action)?
        }
    }
    Ok(())
}

/// One linear-Gaussian controller as a [`Policy`], in whatever condition the episode is:
/// `act` is `clamp(ū_t + K_t (x ⊖ x̄_t))` at the episode's step t, `sample` adds the
/// controller's noise (`F_t ε`, F F ᵀ = Σ_t) before the clamp. Guided policy search samples
/// through it; it borrows the controller and the model, so a worker makes one cheaply.
#[derive(Debug, Clone)]
pub struct LinearGaussianPolicy<'c> {
    controller: &'c LinearGaussianController,
    model: &'c Model,
    factors: NoiseFactors,
    noise: ExplorationNoise,
    /// The episode's noise (T × nu) under [`ExplorationNoise::Smoothed`]; one step's otherwise.
    drawn: Vec<f64>,
}

impl<'c> LinearGaussianPolicy<'c> {
    /// `controller` acting on `model`'s states, sampling with `noise`.
    ///
    /// Errors: [`PolicyError::Controller`] if the controller does not fit the model or a Σ_t
    /// has no Cholesky factor.
    pub fn new(
        controller: &'c LinearGaussianController,
        model: &'c Model,
        noise: ExplorationNoise,
    ) -> Result<Self, PolicyError> {
        controller.check_model(model)?;
        Ok(LinearGaussianPolicy {
            factors: controller.noise_factors()?,
            controller,
            model,
            noise,
            drawn: Vec::new(),
        })
    }
}

impl Policy for LinearGaussianPolicy<'_> {
    fn name(&self) -> String {
        "linear-Gaussian controller".into()
    }
    fn begin(&mut self, start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
        let (steps, nu) = (self.controller.horizon, self.controller.nu);
        self.drawn.clear();
        match self.noise {
            ExplorationNoise::White => self.drawn.resize(nu, 0.0),
            ExplorationNoise::Smoothed { seed, sigma } => {
                let mut rng = crate::seeds::rng(
                    seed,
                    crate::seeds::Stream::Exploration,
                    start.episode as u64,
                );
                self.drawn
                    .extend((0..steps * nu).map(|_| -> f64 { StandardNormal.sample(&mut rng) }));
                smooth_noise(&mut self.drawn, steps, nu, sigma);
            }
        }
        Ok(())
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        let s = input.state;
        Ok(self
            .controller
            .act(self.model, input.step, &s.qpos, &s.qvel, &s.act, action)?)
    }
    fn sample(
        &mut self,
        input: &PolicyInput<'_>,
        rng: &mut dyn RngCore,
        action: &mut [f64],
    ) -> Result<(), PolicyError> {
        let nu = self.controller.nu;
        let t = input.step.min(self.controller.horizon.saturating_sub(1));
        let noise = match self.noise {
            ExplorationNoise::White => {
                self.drawn.resize(nu, 0.0);
                for n in &mut self.drawn {
                    *n = StandardNormal.sample(rng);
                }
                &self.drawn[..]
            }
            ExplorationNoise::Smoothed { .. } => {
                self.drawn.get(t * nu..(t + 1) * nu).ok_or_else(|| {
                    PolicyError::Unavailable("the controller's noise: begin was not called".into())
                })?
            }
        };
        controller_action(
            self.controller,
            &self.factors,
            self.model,
            input,
            Some(noise),
            action,
        )
    }
}

/// The offline iLQG expert: one linear-Gaussian controller per task condition, indexed by the
/// step, acting on the state (`ū_t + K_t (x ⊖ x̄_t)`, clamped).
#[derive(Debug, Clone)]
pub struct TvlgExpert {
    /// The controllers, one per condition.
    controllers: Vec<LinearGaussianController>,
    /// Their noise factors, made once.
    factors: Vec<NoiseFactors>,
    model: Model,
    condition: usize,
    noise: Vec<f64>,
}

impl TvlgExpert {
    /// The expert with `controllers[c]` for condition `c`, on `model` (any condition's: the
    /// conditions differ in positions, not in sizes).
    ///
    /// Errors: [`PolicyError::Controller`] if a controller does not fit the model,
    /// [`PolicyError::Unavailable`] for no controllers.
    pub fn new(
        controllers: Vec<LinearGaussianController>,
        model: &Model,
    ) -> Result<Self, PolicyError> {
        if controllers.is_empty() {
            return Err(PolicyError::Unavailable(
                "a TVLG expert needs at least one controller".into(),
            ));
        }
        for c in &controllers {
            c.check_model(model)?;
        }
        Ok(TvlgExpert {
            noise: vec![0.0; controllers[0].nu],
            factors: controllers
                .iter()
                .map(LinearGaussianController::noise_factors)
                .collect::<Result<_, _>>()?,
            controllers,
            model: model.clone(),
            condition: 0,
        })
    }
}

impl TvlgExpert {
    /// The controllers, one per condition.
    pub fn controllers(&self) -> &[LinearGaussianController] {
        &self.controllers
    }
}

impl Policy for TvlgExpert {
    fn name(&self) -> String {
        "tvlg (offline iLQG)".into()
    }
    fn begin(&mut self, start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
        if start.condition >= self.controllers.len() {
            return Err(PolicyError::Unavailable(format!(
                "no TVLG controller for condition {} (there are {})",
                start.condition,
                self.controllers.len()
            )));
        }
        self.condition = start.condition;
        Ok(())
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        let c = self.condition;
        controller_action(
            &self.controllers[c],
            &self.factors[c],
            &self.model,
            input,
            None,
            action,
        )
    }
    fn sample(
        &mut self,
        input: &PolicyInput<'_>,
        rng: &mut dyn RngCore,
        action: &mut [f64],
    ) -> Result<(), PolicyError> {
        for n in &mut self.noise {
            *n = StandardNormal.sample(rng);
        }
        let c = self.condition;
        controller_action(
            &self.controllers[c],
            &self.factors[c],
            &self.model,
            input,
            Some(&self.noise),
            action,
        )
    }
}

/// The MPC expert: MPC ([`MpcPolicy`]) with the planner `settings.planner` names on the
/// planning task of the episode's condition, restarted at every episode from that condition's
/// offline plan (it must see the states of one episode in order). Sampling is deterministic.
/// The per-condition planners are built at their first episode.
pub struct MpcExpert<'m, T: PlanningTask> {
    tasks: &'m [T],
    plans: &'m [Vec<f64>],
    settings: MpcSettings,
    mpcs: Vec<Option<MpcPolicy<Box<dyn Planner + 'm>>>>,
    condition: usize,
}

impl<'m, T: PlanningTask> MpcExpert<'m, T> {
    /// The expert over `tasks[c]` (the planning task in condition `c`) warm-started with
    /// `plans[c]` (T × nu controls).
    ///
    /// Errors: [`PolicyError::Dimension`] if there are not as many plans as tasks.
    pub fn new(
        tasks: &'m [T],
        plans: &'m [Vec<f64>],
        settings: MpcSettings,
    ) -> Result<Self, PolicyError> {
        if tasks.len() != plans.len() {
            return Err(PolicyError::Dimension {
                what: "MPC expert plans (one per condition)",
                expected: tasks.len(),
                got: plans.len(),
            });
        }
        Ok(MpcExpert {
            tasks,
            plans,
            settings,
            mpcs: (0..tasks.len()).map(|_| None).collect(),
            condition: 0,
        })
    }
}

impl<T: PlanningTask> Policy for MpcExpert<'_, T> {
    fn name(&self) -> String {
        format!(
            "mpc ({} from the offline plan)",
            self.settings.planner.name()
        )
    }
    fn begin(&mut self, start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
        let c = start.condition;
        if c >= self.tasks.len() {
            return Err(PolicyError::Unavailable(format!(
                "no MPC expert for condition {c} (there are {})",
                self.tasks.len()
            )));
        }
        if self.mpcs[c].is_none() {
            let problem = self.tasks[c]
                .problem()
                .map_err(|e| PolicyError::Unavailable(format!("MPC expert problem: {e}")))?;
            let planner = planner_for(problem, &self.settings)?;
            self.mpcs[c] = Some(MpcPolicy::new(
                planner,
                Some(self.plans[c].clone()),
                self.settings.warmup(),
                self.settings.per_step(),
            ));
        }
        self.condition = c;
        self.mpcs[c].as_mut().expect("built above").begin(start)
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        self.mpcs[self.condition]
            .as_mut()
            .ok_or_else(|| PolicyError::Unavailable("MPC expert: begin was not called".into()))?
            .act(input, action)
    }
}

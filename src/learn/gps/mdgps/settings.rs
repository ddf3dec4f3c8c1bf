//! [`MdgpsSettings`] (`[mdgps]` of a config file) with their defaults and validation. The
//! sampling, the dynamics fit, the cost and the starting controllers are `[gps]`'s
//! ([`crate::learn::gps::GpsSettings`]).

use crate::control::dynamics::GmmSettings;
use crate::learn::LearnError;
use crate::nn::{Activation, AdamSettings};
use crate::settings::{SettingError, Validate};

/// Settings of [`super::train`] (`[mdgps]` in a config file: missing fields take their
/// defaults, unknown ones are refused). Defaults: cbfinn/gps's MDGPS peg example (facts:
/// ../shared/specs/gps_plato.md §4.3, §4.4, §9.9).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MdgpsSettings {
    /// Iterations (each: samples of every condition, C-step, S-step). Default 12.
    pub iterations: usize,
    /// KL step per time step (nats) of the C-step toward the policy. Default 1.
    pub kl_step: f64,
    /// Lower bound of the shared step multiplier. Default 0.5.
    pub min_step_mult: f64,
    /// Upper bound of the shared step multiplier. Default 3.
    pub max_step_mult: f64,
    /// What the step-size rule compares (cbfinn/gps's `step_rule`). Default laplace.
    pub step_rule: StepRule,
    /// Hidden widths of the network. Default [42, 42].
    pub hidden: Vec<usize>,
    /// Hidden activation. Default relu.
    pub activation: Activation,
    /// The network's action variance before the first S-step sets it (control units²).
    /// Default 0.1.
    pub init_policy_var: f64,
    /// Adam steps per S-step. Default 4000.
    pub sstep_iterations: usize,
    /// Minibatch size of the S-step. Default 25.
    pub batch_size: usize,
    /// Adam of the S-step (default lr 1e-3, coupled weight decay 0.005).
    pub adam: AdamSettings,
    /// Floor of the input normalization's scales (observation units). Default 1e-3.
    pub obs_scale_floor: f64,
    /// The policy prior: a mixture over [x_t; μ_θ(o_t)] of each condition's current samples
    /// (default: 40 points per cluster, at most 20 clusters, strength 1).
    pub policy_prior: GmmSettings,
    /// Ridge of the policy's linearization (added to the state block's diagonal). Default
    /// 1e-6.
    pub policy_ridge: f64,
    /// Evaluation episodes of the network per position (under the task's reset noise).
    /// Default 10.
    pub eval_episodes: usize,
    /// Sample from the network (its mean plus its Gaussian noise, white) from the second
    /// iteration on, instead of from the controllers: on-policy MDGPS, the linearization then
    /// fitted at the network's own states. Default false (off-policy, cbfinn/gps's default;
    /// its authors found on-policy sampling weak with only 4 conditions).
    pub on_policy: bool,
    /// The S-step also trains on this many earlier iterations' samples (their observations
    /// and states, the targets and precisions from the current controllers; the JMLR paper:
    /// "beneficial to include sampled observations from previous iterations"). Default 0.
    pub replay_iterations: usize,
    /// Draw the controllers' samples under the task's reset noise (`[reset]`), as the
    /// network is evaluated; false starts them all from the condition's start state, as
    /// trajectory GPS and cbfinn/gps do. Default false (on peg2d over seeds 0 – 2 it
    /// printed 0.175 / 0.750 / 0.925 against 0.900 / 0.500 / 0.875 without: a steadier climb,
    /// slower controllers, docs/results.md).
    pub sample_reset_noise: bool,
    /// Training positions: reset parameters ([`crate::task::Task::params`]; the swimmer's and
    /// the octopus arm's target, m), one condition each, every one reset from the task's
    /// condition 0. Default none: the task's own conditions (the pegs' four hole offsets).
    pub conditions: Vec<Vec<f64>>,
    /// Held-out positions: reset parameters ([`crate::task::Task::params`]; the pegs' hole
    /// offsets, m) between the training conditions, on which the network alone is tested.
    /// Default none (the pegs' task files list theirs).
    pub heldout: Vec<Vec<f64>>,
}

/// The estimates behind MDGPS's step-size rule (facts: ../shared/specs/gps_plato.md §3.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StepRule {
    /// Laplace estimates under the fitted dynamics: `I_pred = Ĵ_prev(π̄_prev) − Ĵ_prev(p)`,
    /// `I_act = Ĵ_prev(π̄_prev) − Ĵ_cur(π̄_cur)` (π̄ the network's linearization, p the
    /// controller the last C-step made).
    Laplace,
    /// The samples' mean cost for the previous and the current terms: `I_pred = J_prev −
    /// Ĵ_prev(p)`, `I_act = J_prev − J_cur` (J the mean planning cost of an iteration's
    /// samples, which p drew in the current one).
    Mc,
}

impl Default for MdgpsSettings {
    fn default() -> Self {
        MdgpsSettings {
            iterations: 12,
            kl_step: 1.0,
            min_step_mult: 0.5,
            max_step_mult: 3.0,
            step_rule: StepRule::Laplace,
            hidden: vec![42, 42],
            activation: Activation::Relu,
            init_policy_var: 0.1,
            sstep_iterations: 4000,
            batch_size: 25,
            adam: AdamSettings {
                weight_decay: 0.005,
                ..AdamSettings::default()
            },
            obs_scale_floor: 1e-3,
            policy_prior: GmmSettings::default(),
            policy_ridge: 1e-6,
            eval_episodes: 10,
            on_policy: false,
            replay_iterations: 0,
            sample_reset_noise: false,
            conditions: Vec::new(),
            heldout: Vec::new(),
        }
    }
}

impl MdgpsSettings {
    /// The defaults with the task's `[mdgps]` table from its settings file (the pegs'
    /// held-out positions).
    pub fn for_task(task: &str) -> MdgpsSettings {
        crate::task::registry::table_or_default(task, "mdgps")
    }

    /// Errors: [`LearnError::Setting`] naming the first setting out of range
    /// (`mdgps.<name>`).
    pub fn check(&self) -> Result<(), LearnError> {
        Ok(self.validate().map_err(|e| e.within("mdgps"))?)
    }
}

impl Validate for MdgpsSettings {
    fn validate(&self) -> Result<(), SettingError> {
        use crate::settings::{count_within, network, non_negative, positive};
        count_within("iterations", self.iterations, 1, 100_000)?;
        positive("kl_step", self.kl_step)?;
        positive("min_step_mult", self.min_step_mult)?;
        positive("max_step_mult", self.max_step_mult)?;
        if self.max_step_mult < self.min_step_mult {
            return Err(SettingError::new(
                "max_step_mult",
                self.max_step_mult,
                format!("must be at least min_step_mult ({})", self.min_step_mult),
            ));
        }
        network("hidden", &self.hidden, false)?;
        positive("init_policy_var", self.init_policy_var)?;
        count_within("sstep_iterations", self.sstep_iterations, 1, 10_000_000)?;
        count_within("batch_size", self.batch_size, 1, 1_000_000)?;
        self.adam
            .validate()
            .map_err(|e| SettingError::new("adam", "", e.to_string()))?;
        positive("obs_scale_floor", self.obs_scale_floor)?;
        self.policy_prior
            .validate()
            .map_err(|e| SettingError::new("policy_prior", "", e.to_string()))?;
        non_negative("policy_ridge", self.policy_ridge)?;
        count_within("eval_episodes", self.eval_episodes, 1, 100_000)?;
        count_within("replay_iterations", self.replay_iterations, 0, 1_000)?;
        for (name, positions) in [("conditions", &self.conditions), ("heldout", &self.heldout)] {
            if let Some(i) = positions
                .iter()
                .position(|p| p.iter().any(|v| !v.is_finite()))
            {
                return Err(SettingError::new(
                    format!("{name}[{i}]"),
                    format!("{:?}", positions[i]),
                    "must be finite",
                ));
            }
        }
        Ok(())
    }
}

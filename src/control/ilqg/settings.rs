//! Settings of iLQG: the line search, the regularization schedule, the finite differences.

use super::Regularization;

/// How the step size is chosen.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LineSearch {
    /// `steps` step sizes log-spaced from 1 down to `min_step`, rolled out in parallel; the
    /// cheapest wins (ties go to the larger step). MJPC's choice; uses every core.
    Parallel {
        /// Number of step sizes. Default 10.
        steps: usize,
    },
    /// Backtracking from α = 1 by `factor` until the actual improvement is at least `armijo`
    /// times the expected one (one rollout at a time; cheap when α = 1 is usually accepted).
    Armijo {
        /// Backtracking factor in (0, 1). Default 0.5.
        factor: f64,
        /// Required fraction of the expected improvement. Default 0.1.
        armijo: f64,
    },
}

/// Settings of [`Ilqg`]; defaults after MJPC and Tassa's `iLQG.m`. In a config file, missing
/// fields take their defaults and unknown fields are an error.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IlqgSettings {
    /// Maximum iterations. Default 100.
    pub max_iterations: usize,
    /// Converged when an accepted step improves the cost by less than this, relative. Default
    /// 1e-7.
    pub tolerance_cost: f64,
    /// Converged when the mean over knots of `max_i |k_i| / (|ū_i| + 1)` is below this while
    /// μ ≤ 10 · `regularization_min`. Default 1e-4.
    pub tolerance_gradient: f64,
    /// Line-search mode. Default parallel with 10 steps.
    pub line_search: LineSearch,
    /// Smallest step size. Default 1e-3.
    pub min_step: f64,
    /// Initial regularization μ. Default 1.
    pub regularization_initial: f64,
    /// Multiplicative change of μ. Default 2.
    pub regularization_factor: f64,
    /// Smallest non-zero μ (a decrease below it sets μ = 0). Default 1e-6.
    pub regularization_min: f64,
    /// Largest μ before giving up. Default 1e10.
    pub regularization_max: f64,
    /// Where μ enters. Default [`Regularization::Control`].
    pub regularization: Regularization,
    /// Finite-difference step (tangent units). Default 1e-6.
    pub fd_eps: f64,
    /// Centered finite differences. Default false.
    pub fd_centered: bool,
    /// Let kinematic trees that nothing couples at a knot share finite-difference runs
    /// ([`crate::sim::linearize::FdSettings::separate_trees`]). Default true.
    pub fd_separate_trees: bool,
}

impl Default for IlqgSettings {
    fn default() -> Self {
        IlqgSettings {
            max_iterations: 100,
            tolerance_cost: 1e-7,
            tolerance_gradient: 1e-4,
            line_search: LineSearch::Parallel { steps: 10 },
            min_step: 1e-3,
            regularization_initial: 1.0,
            regularization_factor: 2.0,
            regularization_min: 1e-6,
            regularization_max: 1e10,
            regularization: Regularization::Control,
            fd_eps: 1e-6,
            fd_centered: false,
            fd_separate_trees: true,
        }
    }
}

impl crate::settings::Validate for IlqgSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{at_least, between, non_negative, positive};
        at_least("max_iterations", self.max_iterations, 1)?;
        non_negative("tolerance_cost", self.tolerance_cost)?;
        non_negative("tolerance_gradient", self.tolerance_gradient)?;
        match self.line_search {
            LineSearch::Parallel { steps } => at_least("line_search.steps", steps, 1)?,
            LineSearch::Armijo { factor, armijo } => {
                between("line_search.factor", factor, 0.0, 1.0)?;
                between("line_search.armijo", armijo, 0.0, 1.0)?;
            }
        }
        between("min_step", self.min_step, 0.0, 1.0 + f64::EPSILON)?;
        non_negative("regularization_initial", self.regularization_initial)?;
        if !(self.regularization_factor.is_finite() && self.regularization_factor > 1.0) {
            return Err(crate::settings::SettingError::new(
                "regularization_factor",
                self.regularization_factor,
                "must be finite and > 1",
            ));
        }
        positive("regularization_min", self.regularization_min)?;
        positive("regularization_max", self.regularization_max)?;
        if self.regularization_max < self.regularization_min {
            return Err(crate::settings::SettingError::new(
                "regularization_max",
                self.regularization_max,
                format!("must be ≥ regularization_min ({})", self.regularization_min),
            ));
        }
        positive("fd_eps", self.fd_eps)
    }
}

//! [`LqgKlSettings`] with their defaults and validation, and the step's outcome
//! ([`LqgKlStatus`], [`LqgKlOutcome`]).

use super::LqgKlError;
use crate::control::tvlg::LinearGaussianController;

/// Settings of [`step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqgKlSettings {
    /// The KL bound ε summed over the steps (nats; > 0).
    pub kl_target: f64,
    /// η to start the dual search from (the last iteration's; default 1).
    pub eta_initial: f64,
    /// Dual iterations at most (default 50).
    pub max_iterations: usize,
    /// The KL is accepted within this fraction of the target (default 0.1).
    pub tolerance: f64,
}

impl Default for LqgKlSettings {
    fn default() -> Self {
        LqgKlSettings {
            kl_target: 1.0,
            eta_initial: 1.0,
            max_iterations: 50,
            tolerance: 0.1,
        }
    }
}

impl LqgKlSettings {
    /// Errors: [`LqgKlError::Settings`] naming a non-positive or non-finite value.
    pub fn validate(&self) -> Result<(), LqgKlError> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(LqgKlError::Settings(format!(
                    "{name} {v} (expected a finite value > 0)"
                )))
            }
        };
        positive("kl_target", self.kl_target)?;
        positive("eta_initial", self.eta_initial)?;
        positive("tolerance", self.tolerance)?;
        if self.max_iterations == 0 {
            return Err(LqgKlError::Settings(
                "max_iterations 0 (expected at least 1)".into(),
            ));
        }
        Ok(())
    }
}

/// How the dual search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LqgKlStatus {
    /// The KL is within the tolerance of the target.
    Converged,
    /// The iterations ran out with the KL above the bound (cbfinn/gps's "final KL divergence
    /// after DGD convergence is too high").
    KlTooHigh,
    /// The iterations ran out with the KL below the bound (a smaller step than allowed).
    KlTooLow,
}

impl LqgKlStatus {
    /// Whether the KL ended within the tolerance.
    pub fn is_converged(self) -> bool {
        self == LqgKlStatus::Converged
    }
}

/// The result of [`step`].
#[derive(Debug, Clone, PartialEq)]
pub struct LqgKlOutcome {
    /// The new controller.
    pub controller: LinearGaussianController,
    /// The final η (start the next iteration's search from it).
    pub eta: f64,
    /// Its KL from the reference, summed over steps (nats).
    pub kl: f64,
    /// Backward passes run.
    pub iterations: usize,
    /// How the search ended.
    pub status: LqgKlStatus,
}

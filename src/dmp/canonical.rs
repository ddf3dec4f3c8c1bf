//! The canonical system: the phase that drives a movement primitive instead of time.

/// How the phase evolves.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum CanonicalSystem {
    /// `τ ẋ = −α_x x`, `x(0) = 1`: `x(t) = exp(−α_x t / τ)`. Default `α_x = ln 100` (x(τ) = 0.01).
    Exponential {
        /// Decay rate α_x (1/s at τ = 1).
        alpha_x: f64,
    },
    /// `τ ẋ = −1` from 1, clamped at 0: the phase falls linearly to 0 over τ.
    ConstantVelocity,
}

impl Default for CanonicalSystem {
    fn default() -> Self {
        CanonicalSystem::Exponential {
            alpha_x: 100f64.ln(),
        }
    }
}

impl CanonicalSystem {
    /// The phase at time `t` (s) of a movement of duration `tau` (s), without phase stopping.
    pub fn phase(&self, t: f64, tau: f64) -> f64 {
        match *self {
            CanonicalSystem::Exponential { alpha_x } => (-alpha_x * t / tau).exp(),
            CanonicalSystem::ConstantVelocity => (1.0 - t / tau).max(0.0),
        }
    }

    /// `dx/dt` at phase `x`, slowed by `slowdown ≥ 1` (phase stopping: `1 + α_px e²`).
    pub fn rate(&self, x: f64, tau: f64, slowdown: f64) -> f64 {
        match *self {
            CanonicalSystem::Exponential { alpha_x } => -alpha_x * x / (tau * slowdown),
            CanonicalSystem::ConstantVelocity => {
                if x > 0.0 {
                    -1.0 / (tau * slowdown)
                } else {
                    0.0
                }
            }
        }
    }

    /// The forcing-term gate: `x` for the exponential system (so f dies with the phase),
    /// `x` as well for the constant-velocity one.
    pub fn gate(&self, x: f64) -> f64 {
        x.max(0.0)
    }
}

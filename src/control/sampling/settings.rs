//! [`SamplingSettings`]: the predictive sampler's candidates, horizon, knots and noise, with
//! their defaults and their validation.

use serde::{Deserialize, Serialize};

/// Settings of [`super::PredictiveSampler`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SamplingSettings {
    /// Candidates per replan, the nominal included (≥ 1). Default 24.
    pub samples: usize,
    /// Control steps in the planning horizon (≥ 1). Default 25.
    pub horizon: usize,
    /// Spline knots over the horizon (≥ 1; 1 = a constant control). Default 4.
    pub knots: usize,
    /// Noise standard deviation, as a fraction of each actuator's half-range. Default 0.15.
    pub noise: f64,
}

impl Default for SamplingSettings {
    fn default() -> Self {
        SamplingSettings {
            samples: 24,
            horizon: 25,
            knots: 4,
            noise: 0.15,
        }
    }
}

impl crate::settings::Validate for SamplingSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{at_least, non_negative};
        at_least("samples", self.samples, 1)?;
        at_least("horizon", self.horizon, 1)?;
        at_least("knots", self.knots, 1)?;
        non_negative("noise", self.noise)
    }
}

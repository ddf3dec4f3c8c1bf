//! The cross-entropy method over a sequence of open-loop controls: a model-free baseline of
//! guided policy search (Levine & Abbeel, NIPS 2014, §6, after Mannor, Rubinstein & Gat,
//! ICML 2003).
//!
//! The controls u_{0..T−1} are drawn from a diagonal Gaussian N(μ, diag σ²); each iteration
//! draws `population` candidates (the noise smoothed in time like GPS's exploration), the caller
//! rolls each one out on the system and reports its cost, and the `elites` cheapest set the
//! next distribution:
//!
//! ```text
//!   μ ← (1 − α) · mean(elites) + α · μ
//!   σ ← (1 − α) · std(elites)  + α · σ,   then σ ≥ min_std
//! ```
//!
//! Nothing here knows the model: each candidate is one sample of the real system.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Settings of [`Cem`]. In a config file (`[gps.compare.cem]`), missing fields take their
/// defaults and unknown ones are refused.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CemSettings {
    /// Candidates per iteration (samples of the system). Default 20, the NIPS 2014 baselines'
    /// smaller budget.
    pub population: usize,
    /// Candidates kept to refit the distribution (at most `population`). Default 4.
    pub elites: usize,
    /// Initial standard deviation of an unbounded actuator's control (control units).
    /// Default 1.
    pub init_std: f64,
    /// Initial standard deviation of a bounded actuator's control, as a fraction of half its
    /// range: σ_j = fraction · (hi_j − lo_j) / 2. Default 0.2. (One σ of 1 for every actuator
    /// was 1 % of peg3d's ±100 N·m and twice the octopus arm's [0, 1] half-range: a baseline
    /// that explored the torque arm far less, and the muscles far more, than GPS did.)
    pub init_std_fraction: f64,
    /// Time smoothing of the candidates' noise, σ in control steps (0: white). Default 2.
    pub smoothing: f64,
    /// Weight α of the old distribution in the update (0: none). Default 0.
    pub momentum: f64,
    /// Floor of every standard deviation after an update (control units). Default 1e-3.
    pub min_std: f64,
}

impl Default for CemSettings {
    fn default() -> Self {
        CemSettings {
            population: 20,
            elites: 4,
            init_std: 1.0,
            init_std_fraction: 0.2,
            smoothing: 2.0,
            momentum: 0.0,
            min_std: 1e-3,
        }
    }
}

impl crate::settings::Validate for CemSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        use crate::settings::{count_within, non_negative, positive, within};
        count_within("population", self.population, 2, 1_000_000)?;
        count_within("elites", self.elites, 1, self.population)?;
        positive("init_std", self.init_std)?;
        positive("init_std_fraction", self.init_std_fraction)?;
        non_negative("smoothing", self.smoothing)?;
        within("momentum", self.momentum, 0.0, 0.999)?;
        positive("min_std", self.min_std)
    }
}

/// The distribution of the cross-entropy method over T × nu open-loop controls.
#[derive(Debug, Clone, PartialEq)]
pub struct Cem {
    /// μ (T × nu, row-major by time).
    pub mean: Vec<f64>,
    /// σ (T × nu).
    pub std: Vec<f64>,
    steps: usize,
    nu: usize,
    settings: CemSettings,
}

impl Cem {
    /// The distribution around `mean` (T × nu): σ of actuator j `settings.init_std_fraction`
    /// of half its range where `ranges[j]` bounds it, `settings.init_std` where it is `None`
    /// (or `ranges` is shorter than nu).
    pub fn new(
        mean: Vec<f64>,
        steps: usize,
        nu: usize,
        settings: CemSettings,
        ranges: &[Option<(f64, f64)>],
    ) -> Cem {
        debug_assert_eq!(mean.len(), steps * nu);
        let per_actuator: Vec<f64> = (0..nu)
            .map(|j| match ranges.get(j).copied().flatten() {
                Some((lo, hi)) if hi > lo => settings.init_std_fraction * 0.5 * (hi - lo),
                _ => settings.init_std,
            })
            .collect();
        Cem {
            std: (0..mean.len())
                .map(|i| per_actuator[i % nu.max(1)])
                .collect(),
            mean,
            steps,
            nu,
            settings,
        }
    }

    /// Draws this iteration's candidates (`population` sequences of T × nu controls).
    pub fn candidates(&self, rng: &mut impl Rng) -> Vec<Vec<f64>> {
        (0..self.settings.population)
            .map(|_| {
                let mut noise: Vec<f64> = (0..self.mean.len())
                    .map(|_| StandardNormal.sample(rng))
                    .collect();
                super::tvlg::smooth_noise(&mut noise, self.steps, self.nu, self.settings.smoothing);
                noise
                    .iter()
                    .zip(self.mean.iter().zip(&self.std))
                    .map(|(e, (m, s))| m + s * e)
                    .collect()
            })
            .collect()
    }

    /// Refits the distribution to the `elites` cheapest candidates (`costs[i]` of
    /// `candidates[i]`; a NaN cost ranks last).
    pub fn update(&mut self, candidates: &[Vec<f64>], costs: &[f64]) {
        let mut order: Vec<usize> = (0..candidates.len().min(costs.len())).collect();
        order.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]));
        order.retain(|&i| !costs[i].is_nan());
        let elites = &order[..self.settings.elites.min(order.len())];
        if elites.is_empty() {
            return;
        }
        let n = elites.len() as f64;
        let a = self.settings.momentum;
        let floor = self.settings.min_std;
        for (j, (mean, std)) in self.mean.iter_mut().zip(&mut self.std).enumerate() {
            let m = elites.iter().map(|&i| candidates[i][j]).sum::<f64>() / n;
            let v = elites
                .iter()
                .map(|&i| (candidates[i][j] - m).powi(2))
                .sum::<f64>()
                / n;
            *mean = (1.0 - a) * m + a * *mean;
            *std = ((1.0 - a) * v.sqrt() + a * *std).max(floor);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::Validate;
    use rand::SeedableRng;

    #[test]
    fn settings_validate_themselves() {
        assert!(CemSettings::default().validate().is_ok());
        let bad = CemSettings {
            elites: 30,
            ..CemSettings::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("elites"));
        let bad = CemSettings {
            init_std: f64::NAN,
            ..CemSettings::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn the_initial_spread_follows_each_actuators_range() {
        // peg3d's ±100 N·m motor, an octopus muscle's [0, 1], an unbounded actuator: σ is a
        // fifth of the half-range of each bounded one (it was 1 for all three).
        let ranges = [Some((-100.0, 100.0)), Some((0.0, 1.0)), None];
        let cem = Cem::new(vec![0.0; 6], 2, 3, CemSettings::default(), &ranges);
        assert_eq!(cem.std, vec![20.0, 0.1, 1.0, 20.0, 0.1, 1.0]);
        let bad = CemSettings {
            init_std_fraction: 0.0,
            ..CemSettings::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("init_std_fraction")
        );
    }

    #[test]
    fn minimizes_a_quadratic() {
        // f(u) = Σ (u_j − j/10)²: the mean goes to the minimizer.
        let target: Vec<f64> = (0..6).map(|j| j as f64 / 10.0).collect();
        let mut cem = Cem::new(
            vec![0.0; 6],
            3,
            2,
            CemSettings {
                population: 40,
                elites: 8,
                smoothing: 0.0,
                ..CemSettings::default()
            },
            &[],
        );
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let f = |u: &[f64]| -> f64 { u.iter().zip(&target).map(|(a, b)| (a - b).powi(2)).sum() };
        let before = f(&cem.mean);
        for _ in 0..40 {
            let c = cem.candidates(&mut rng);
            let costs: Vec<f64> = c.iter().map(|u| f(u)).collect();
            cem.update(&c, &costs);
        }
        assert!(f(&cem.mean) < 1e-3 * before, "{:?}", cem.mean);
        assert!(cem.std.iter().all(|s| *s < 0.5), "{:?}", cem.std);
    }
}

//! Rhythmic DMPs: `τ φ̇ = 1` (phase modulo 2π), von Mises kernels
//! `ψ_i = exp(h (cos(φ − c_i) − 1))`, `τ ż = α_z (β_z (g − y) − z) + r Σ w ψ / Σ ψ`, `τ ẏ = z`;
//! `g` is the anchor of the oscillation, `r` its amplitude. One period of the limit cycle lasts
//! `2π τ`.

use super::{DmpError, central_differences};

/// A rhythmic DMP over `dofs` degrees of freedom.
#[derive(Debug, Clone)]
pub struct RhythmicDmp {
    /// α_z (default 25).
    pub alpha_z: f64,
    /// β_z (default α_z/4).
    pub beta_z: f64,
    centers: Vec<f64>,
    width: f64,
    dofs: usize,
    weights: Vec<f64>,
    /// Anchor (dofs).
    pub anchor: Vec<f64>,
    /// Amplitude r (default 1).
    pub amplitude: f64,
    /// τ (s/rad): the period is 2π τ.
    pub tau: f64,
    /// Internal integration step (s), RK4. Default 1 ms.
    pub integration_dt: f64,
    /// Position.
    pub y: Vec<f64>,
    /// Scaled velocity τ ẏ.
    pub z: Vec<f64>,
    /// Phase (rad, in [0, 2π)).
    pub phi: f64,
}

impl RhythmicDmp {
    /// `kernels` kernels equally spaced on [0, 2π) with `h = kernels`, zero weights.
    pub fn new(dofs: usize, kernels: usize, tau: f64) -> Self {
        let n = kernels.max(1);
        RhythmicDmp {
            alpha_z: 25.0,
            beta_z: 6.25,
            centers: (0..n)
                .map(|i| std::f64::consts::TAU * i as f64 / n as f64)
                .collect(),
            width: n as f64,
            dofs,
            weights: vec![0.0; dofs * n],
            anchor: vec![0.0; dofs],
            amplitude: 1.0,
            tau,
            integration_dt: 1e-3,
            y: vec![0.0; dofs],
            z: vec![0.0; dofs],
            phi: 0.0,
        }
    }

    fn psi(&self, phi: f64, out: &mut [f64]) {
        let mut sum = 0.0;
        for (o, c) in out.iter_mut().zip(&self.centers) {
            *o = (self.width * ((phi - c).cos() - 1.0)).exp();
            sum += *o;
        }
        out.iter_mut().for_each(|o| *o /= sum.max(1e-300));
    }

    /// Fits one period of a demonstration (`times` spanning exactly one period, positions steps
    /// × dofs): τ = period / 2π, anchor = (min + max) / 2, amplitude 1. Returns the RMS fit
    /// residual of the forcing term.
    ///
    /// Errors: [`DmpError::Invalid`] for fewer than 3 samples or mismatched lengths.
    pub fn learn_period(&mut self, times: &[f64], pos: &[f64]) -> Result<f64, DmpError> {
        let (steps, dofs, n) = (times.len(), self.dofs, self.centers.len());
        if steps < 3 || pos.len() != steps * dofs {
            return Err(DmpError::Invalid(
                "a period needs ≥ 3 samples of every dof".into(),
            ));
        }
        let period = times[steps - 1] - times[0];
        self.tau = period / std::f64::consts::TAU;
        for d in 0..dofs {
            let col = (0..steps).map(|k| pos[k * dofs + d]);
            let (lo, hi) = col.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
            self.anchor[d] = 0.5 * (lo + hi);
        }
        // Periodic differences: the demo's last sample equals its first.
        let (vel, acc) = central_differences(times, pos, dofs, true);
        let tau = self.tau;
        let mut psi = vec![0.0; n];
        let mut sq = 0.0;
        for d in 0..dofs {
            let mut ata = nalgebra::DMatrix::<f64>::zeros(n, n);
            let mut atb = nalgebra::DVector::<f64>::zeros(n);
            let mut rows = Vec::with_capacity(steps);
            for k in 0..steps {
                let phi = (times[k] - times[0]) / tau;
                self.psi(phi, &mut psi);
                let f = tau * tau * acc[k * dofs + d]
                    - self.alpha_z
                        * (self.beta_z * (self.anchor[d] - pos[k * dofs + d])
                            - tau * vel[k * dofs + d]);
                for i in 0..n {
                    atb[i] += psi[i] * f;
                    for j in 0..n {
                        ata[(i, j)] += psi[i] * psi[j];
                    }
                }
                rows.push((psi.clone(), f));
            }
            for i in 0..n {
                ata[(i, i)] += 1e-9;
            }
            let w = ata
                .cholesky()
                .map(|c| c.solve(&atb))
                .ok_or_else(|| DmpError::Invalid("singular fit".into()))?;
            self.weights[d * n..(d + 1) * n].copy_from_slice(w.as_slice());
            for (p, f) in rows {
                let pred: f64 = p.iter().zip(w.iter()).map(|(a, b)| a * b).sum();
                sq += (pred - f).powi(2);
            }
        }
        Ok((sq / (steps * dofs) as f64).sqrt())
    }

    /// Restarts at `y` at rest, phase 0.
    pub fn reset(&mut self, y: &[f64]) {
        self.y.copy_from_slice(y);
        self.z.fill(0.0);
        self.phi = 0.0;
    }

    /// `(ẏ, ż)` of dof `d` at phase `phi`.
    fn deriv(&self, d: usize, phi: f64, y: f64, z: f64, psi: &mut [f64]) -> (f64, f64) {
        let n = self.centers.len();
        self.psi(phi, psi);
        let f: f64 = self.weights[d * n..(d + 1) * n]
            .iter()
            .zip(psi.iter())
            .map(|(a, b)| a * b)
            .sum();
        let dz = (self.alpha_z * (self.beta_z * (self.anchor[d] - y) - z) + self.amplitude * f)
            / self.tau;
        (z / self.tau, dz)
    }

    /// Advances `dt` seconds (RK4 at `integration_dt`).
    pub fn step(&mut self, dt: f64) {
        let steps = (dt / self.integration_dt).ceil().max(1.0) as usize;
        let h = dt / steps as f64;
        let mut psi = vec![0.0; self.centers.len()];
        for _ in 0..steps {
            let dphi = h / self.tau;
            for d in 0..self.dofs {
                let (y, z, p) = (self.y[d], self.z[d], self.phi);
                let k1 = self.deriv(d, p, y, z, &mut psi);
                let k2 = self.deriv(
                    d,
                    p + 0.5 * dphi,
                    y + 0.5 * h * k1.0,
                    z + 0.5 * h * k1.1,
                    &mut psi,
                );
                let k3 = self.deriv(
                    d,
                    p + 0.5 * dphi,
                    y + 0.5 * h * k2.0,
                    z + 0.5 * h * k2.1,
                    &mut psi,
                );
                let k4 = self.deriv(d, p + dphi, y + h * k3.0, z + h * k3.1, &mut psi);
                self.y[d] += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
                self.z[d] += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
            }
            self.phi = (self.phi + dphi).rem_euclid(std::f64::consts::TAU);
        }
    }
}

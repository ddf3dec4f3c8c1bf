//! Discrete DMPs (Ijspeert et al. 2013), in the original form and in the Pastor/Hoffmann form
//! that handles goal changes, with an optional goal filter, coupling accelerations, phase
//! stopping and per-step exploration noise on the forcing term.
//!
//! Per degree of freedom, with `x` the phase and `ψ̂_i = ψ_i / Σψ`:
//! - Ijspeert: `τ ż = α_z (β_z (g − y) − z) + f`, `f = Σ w_i ψ̂_i · x · (g − y₀)`;
//! - Pastor: `τ ż = K (g − y) − D z − K (g − y₀) x + K f`, `f = Σ w_i ψ̂_i · x`;
//! - `τ ẏ = z` in both; `τ ġ = α_g (G − g)` with the goal filter; coupling accelerations are
//!   added to `τ ż`.
//!
//! Integration: fixed internal steps (default 1 ms), RK4 (or Euler).

use super::basis::{BasisSet, Widths};
use super::canonical::CanonicalSystem;
use super::{DmpError, Integrator, central_differences};

/// Which transformation system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Formulation {
    /// Ijspeert et al. 2013: the forcing term scales with `g − y₀` (spatial scaling; degenerate
    /// at `g = y₀`, mirrored when the sign of `g − y₀` flips).
    Ijspeert,
    /// Pastor et al. 2009 / Hoffmann et al. 2009: `−K (g − y₀) x` cancels the goal jump; the
    /// shape translates instead of scaling; no degeneracy at `g = y₀`.
    Pastor,
}

/// How weights are fitted to demonstrations.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Regression {
    /// Per-kernel locally weighted regression (the paper's formulation).
    Lwr,
    /// One global least-squares fit on the normalized basis with ridge `λ ≥ 0`.
    Ridge(f64),
}

/// Settings of a discrete DMP. Defaults: α_z = 25, β_z = α_z/4, α_x = ln 100, 10 kernels with
/// neighbour overlap 0.8, Ijspeert form, no goal filter, RK4 at 1 ms.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DmpSettings {
    /// Spring gain α_z.
    pub alpha_z: f64,
    /// β_z (α_z/4: critical damping).
    pub beta_z: f64,
    /// The phase.
    pub canonical: CanonicalSystem,
    /// Kernels per degree of freedom.
    pub kernels: usize,
    /// Kernel widths.
    pub widths: Widths,
    /// Transformation system.
    pub formulation: Formulation,
    /// Goal filter rate α_g (none: the goal jumps).
    pub goal_filter: Option<f64>,
    /// Phase-stopping gain α_px: `τ ẋ = −α_x x / (1 + α_px ‖e‖²)` with the tracking error e.
    pub phase_stop_gain: f64,
    /// Internal integration step (s).
    pub integration_dt: f64,
    /// Integration scheme.
    pub integrator: Integrator,
}

impl Default for DmpSettings {
    fn default() -> Self {
        DmpSettings {
            alpha_z: 25.0,
            beta_z: 6.25,
            canonical: CanonicalSystem::default(),
            kernels: 10,
            widths: Widths::Overlap(0.8),
            formulation: Formulation::Ijspeert,
            goal_filter: None,
            phase_stop_gain: 0.0,
            integration_dt: 1e-3,
            integrator: Integrator::Rk4,
        }
    }
}

/// What [`DiscreteDmp::step`] may add at a step.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepInput<'a> {
    /// Coupling accelerations added to `τ ż` (dofs), e.g. from [`super::coupling`].
    pub coupling: Option<&'a [f64]>,
    /// Exploration noise added to the forcing term f (dofs).
    pub noise: Option<&'a [f64]>,
    /// Tracking error `ỹ − y` of the system following the DMP (dofs), for phase stopping.
    pub tracking_error: Option<&'a [f64]>,
}

/// The integrated state of a DMP.
#[derive(Debug, Clone, PartialEq)]
pub struct DmpState {
    /// Time since reset (s).
    pub t: f64,
    /// Position (dofs).
    pub y: Vec<f64>,
    /// Scaled velocity `z = τ ẏ` (dofs).
    pub z: Vec<f64>,
    /// Phase.
    pub x: f64,
    /// Current (filtered) goal (dofs).
    pub g: Vec<f64>,
}

/// A discrete DMP over `dofs` degrees of freedom.
#[derive(Debug, Clone)]
pub struct DiscreteDmp {
    /// Settings.
    pub settings: DmpSettings,
    basis: BasisSet,
    dofs: usize,
    /// Weights, dof-major (dofs × kernels).
    weights: Vec<f64>,
    y0: Vec<f64>,
    /// The commanded goal G (dofs).
    goal: Vec<f64>,
    tau: f64,
    state: DmpState,
    psi: Vec<f64>,
    /// Set when the Ijspeert form met `g = y₀` in some dof (its forcing term is zero there).
    pub degenerate_goal: bool,
    scratch: Scratch,
}

/// Integration buffers of [`DiscreteDmp::step`]: the substep's start state, the stage state and
/// the four stage derivatives of (y, z, g).
#[derive(Debug, Clone, Default)]
struct Scratch {
    y: Vec<f64>,
    z: Vec<f64>,
    g: Vec<f64>,
    yt: Vec<f64>,
    zt: Vec<f64>,
    gt: Vec<f64>,
    ky: [Vec<f64>; 4],
    kz: [Vec<f64>; 4],
    kg: [Vec<f64>; 4],
}

impl Scratch {
    fn resize(&mut self, dofs: usize) {
        let all = [
            &mut self.y,
            &mut self.z,
            &mut self.g,
            &mut self.yt,
            &mut self.zt,
            &mut self.gt,
        ]
        .into_iter()
        .chain(self.ky.iter_mut())
        .chain(self.kz.iter_mut())
        .chain(self.kg.iter_mut());
        for v in all {
            v.resize(dofs, 0.0);
        }
    }
}

/// One rollout of a DMP: positions, velocities, accelerations at every output step.
#[derive(Debug, Clone, PartialEq)]
pub struct Rollout {
    /// Times (s), steps + 1 values from 0.
    pub t: Vec<f64>,
    /// Positions ((steps + 1) × dofs).
    pub y: Vec<f64>,
    /// Velocities.
    pub yd: Vec<f64>,
    /// Accelerations.
    pub ydd: Vec<f64>,
}

impl DiscreteDmp {
    /// A DMP with zero weights from `y0` to `goal` over `tau` seconds.
    ///
    /// Errors: [`DmpError::Invalid`] for mismatched lengths, no dofs, `tau ≤ 0`, non-finite
    /// values or a non-positive integration step.
    pub fn new(
        settings: DmpSettings,
        y0: &[f64],
        goal: &[f64],
        tau: f64,
    ) -> Result<Self, DmpError> {
        let dofs = y0.len();
        if dofs == 0 || goal.len() != dofs {
            return Err(DmpError::Invalid(format!(
                "start has {dofs} dofs, goal {}",
                goal.len()
            )));
        }
        if settings.integration_dt.is_nan()
            || settings.integration_dt <= 0.0
            || !settings.alpha_z.is_finite()
        {
            return Err(DmpError::Invalid("integration_dt must be positive".into()));
        }
        let basis = BasisSet::new(settings.kernels, settings.canonical, settings.widths);
        let n = basis.len();
        let mut dmp = DiscreteDmp {
            settings,
            basis,
            dofs,
            weights: vec![0.0; dofs * n],
            y0: y0.to_vec(),
            goal: goal.to_vec(),
            tau,
            state: DmpState {
                t: 0.0,
                y: y0.to_vec(),
                z: vec![0.0; dofs],
                x: 1.0,
                g: goal.to_vec(),
            },
            psi: vec![0.0; n],
            degenerate_goal: false,
            scratch: Scratch::default(),
        };
        dmp.reset(y0, goal, tau)?;
        Ok(dmp)
    }

    /// Degrees of freedom.
    pub fn dofs(&self) -> usize {
        self.dofs
    }
    /// Kernels per dof.
    pub fn kernels(&self) -> usize {
        self.basis.len()
    }
    /// The basis.
    pub fn basis(&self) -> &BasisSet {
        &self.basis
    }
    /// The weights as one flat vector (dof-major), for learning.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
    /// Sets the flat weights.
    ///
    /// Errors: [`DmpError::Invalid`] for a wrong length or non-finite values.
    pub fn set_weights(&mut self, w: &[f64]) -> Result<(), DmpError> {
        if w.len() != self.weights.len() || w.iter().any(|v| !v.is_finite()) {
            return Err(DmpError::Invalid(format!(
                "{} weights (expected {}, all finite)",
                w.len(),
                self.weights.len()
            )));
        }
        self.weights.copy_from_slice(w);
        Ok(())
    }
    /// The movement duration τ (s).
    pub fn tau(&self) -> f64 {
        self.tau
    }
    /// The start y₀.
    pub fn start(&self) -> &[f64] {
        &self.y0
    }
    /// The commanded goal.
    pub fn goal(&self) -> &[f64] {
        &self.goal
    }
    /// The current state.
    pub fn state(&self) -> &DmpState {
        &self.state
    }

    /// Restarts at rest at `y0` with goal `goal` and duration `tau`.
    ///
    /// Errors: [`DmpError::Invalid`] for wrong lengths, non-finite values or `tau ≤ 0`.
    pub fn reset(&mut self, y0: &[f64], goal: &[f64], tau: f64) -> Result<(), DmpError> {
        if y0.len() != self.dofs || goal.len() != self.dofs {
            return Err(DmpError::Invalid("start/goal length".into()));
        }
        if !(tau > 0.0 && tau.is_finite()) || y0.iter().chain(goal).any(|v| !v.is_finite()) {
            return Err(DmpError::Invalid(format!(
                "tau {tau} or start/goal not finite"
            )));
        }
        self.y0.copy_from_slice(y0);
        self.goal.copy_from_slice(goal);
        self.tau = tau;
        self.state = DmpState {
            t: 0.0,
            y: y0.to_vec(),
            z: vec![0.0; self.dofs],
            x: 1.0,
            g: if self.settings.goal_filter.is_some() {
                y0.to_vec()
            } else {
                goal.to_vec()
            },
        };
        self.degenerate_goal = self.settings.formulation == Formulation::Ijspeert
            && y0.iter().zip(goal).any(|(a, b)| (a - b).abs() < 1e-12);
        if self.degenerate_goal {
            tracing::warn!("DMP: g = y0 in some dof; the Ijspeert forcing term vanishes there");
        }
        Ok(())
    }

    /// Changes the commanded goal mid-movement (with the goal filter the current goal follows
    /// it smoothly).
    pub fn set_goal(&mut self, goal: &[f64]) {
        self.goal.copy_from_slice(goal);
        if self.settings.goal_filter.is_none() {
            self.state.g.copy_from_slice(goal);
        }
    }
    /// Changes τ mid-movement (s).
    pub fn set_tau(&mut self, tau: f64) {
        if tau > 0.0 && tau.is_finite() {
            self.tau = tau;
        }
    }

    /// The forcing regressor of dof `d` at phase `x`: `ψ̂_i · x · (g − y₀)` (Ijspeert) or
    /// `ψ̂_i · x` (Pastor), written to `out` (kernels). The score of per-step forcing noise
    /// `ε` on weight `i` is `ε · out[i] / σ²`.
    pub fn features(&self, d: usize, x: f64, out: &mut [f64]) {
        self.basis.normalized(x, out);
        let scale = self.settings.canonical.gate(x)
            * match self.settings.formulation {
                Formulation::Ijspeert => self.state.g[d] - self.y0[d],
                Formulation::Pastor => 1.0,
            };
        out.iter_mut().for_each(|o| *o *= scale);
    }

    /// Time derivatives of (y, z, x, g) at the given values; `noise` is added to f.
    #[allow(clippy::too_many_arguments)]
    fn derivatives(
        &mut self,
        y: &[f64],
        z: &[f64],
        x: f64,
        g: &[f64],
        input: &StepInput<'_>,
        slowdown: f64,
        dy: &mut [f64],
        dz: &mut [f64],
        dg: &mut [f64],
    ) -> f64 {
        let s = self.settings;
        let tau = self.tau;
        let n = self.basis.len();
        let mut psi = std::mem::take(&mut self.psi);
        self.basis.normalized(x, &mut psi);
        let gate = s.canonical.gate(x);
        for d in 0..self.dofs {
            let w = &self.weights[d * n..(d + 1) * n];
            let shape: f64 = w.iter().zip(&psi).map(|(a, b)| a * b).sum();
            let noise = input.noise.map_or(0.0, |e| e[d]);
            let coupling = input.coupling.map_or(0.0, |c| c[d]);
            let tz = match s.formulation {
                Formulation::Ijspeert => {
                    let f = shape * gate * (g[d] - self.y0[d]) + noise;
                    s.alpha_z * (s.beta_z * (g[d] - y[d]) - z[d]) + f
                }
                Formulation::Pastor => {
                    let k = s.alpha_z * s.beta_z;
                    let f = shape * gate + noise;
                    k * (g[d] - y[d]) - s.alpha_z * z[d] - k * (g[d] - self.y0[d]) * x + k * f
                }
            };
            dz[d] = (tz + coupling) / tau;
            dy[d] = z[d] / tau;
            dg[d] = s
                .goal_filter
                .map_or(0.0, |ag| ag * (self.goal[d] - g[d]) / tau);
        }
        self.psi = psi;
        s.canonical.rate(x, tau, slowdown)
    }

    /// Advances by `dt` seconds (internal steps of `integration_dt`), holding the inputs
    /// constant; returns the acceleration ÿ at the end (dofs).
    ///
    /// Errors: [`DmpError::Invalid`] for inputs of the wrong length or a non-positive `dt`.
    pub fn step(&mut self, dt: f64, input: StepInput<'_>) -> Result<Vec<f64>, DmpError> {
        let dofs = self.dofs;
        for (name, v) in [
            ("coupling", input.coupling),
            ("noise", input.noise),
            ("tracking_error", input.tracking_error),
        ] {
            if let Some(v) = v {
                if v.len() != dofs {
                    return Err(DmpError::Invalid(format!(
                        "{name} has {} values for {dofs} dofs",
                        v.len()
                    )));
                }
            }
        }
        if dt.is_nan() || dt <= 0.0 {
            return Err(DmpError::Invalid(format!("dt {dt}")));
        }
        let slowdown = 1.0
            + self.settings.phase_stop_gain
                * input
                    .tracking_error
                    .map_or(0.0, |e| e.iter().map(|v| v * v).sum());
        let substeps = (dt / self.settings.integration_dt).ceil().max(1.0) as usize;
        let h = dt / substeps as f64;
        let mut ydd = vec![0.0; dofs];
        // Buffers reused across steps (no allocation per substep once sized).
        let mut sc = std::mem::take(&mut self.scratch);
        sc.resize(dofs);
        let mut k_x = [0.0; 4];
        for _ in 0..substeps {
            sc.y.copy_from_slice(&self.state.y);
            sc.z.copy_from_slice(&self.state.z);
            sc.g.copy_from_slice(&self.state.g);
            let x = self.state.x;
            let stages = match self.settings.integrator {
                Integrator::Euler => 1,
                Integrator::Rk4 => 4,
            };
            let coef = [0.0, 0.5, 0.5, 1.0];
            for s in 0..stages {
                let c = coef[s] * h;
                let xt = if s == 0 { x } else { x + c * k_x[s - 1] };
                for d in 0..dofs {
                    let (py, pz, pg) = if s == 0 {
                        (0.0, 0.0, 0.0)
                    } else {
                        (sc.ky[s - 1][d], sc.kz[s - 1][d], sc.kg[s - 1][d])
                    };
                    sc.yt[d] = sc.y[d] + c * py;
                    sc.zt[d] = sc.z[d] + c * pz;
                    sc.gt[d] = sc.g[d] + c * pg;
                }
                let Scratch {
                    yt,
                    zt,
                    gt,
                    ky,
                    kz,
                    kg,
                    ..
                } = &mut sc;
                k_x[s] = self.derivatives(
                    yt, zt, xt, gt, &input, slowdown, &mut ky[s], &mut kz[s], &mut kg[s],
                );
            }
            let combine = |k: &[f64; 4]| match stages {
                1 => h * k[0],
                _ => h / 6.0 * (k[0] + 2.0 * k[1] + 2.0 * k[2] + k[3]),
            };
            for d in 0..dofs {
                let at = |k: &[Vec<f64>; 4]| [k[0][d], k[1][d], k[2][d], k[3][d]];
                self.state.y[d] += combine(&at(&sc.ky));
                self.state.z[d] += combine(&at(&sc.kz));
                self.state.g[d] += combine(&at(&sc.kg));
            }
            self.state.x += combine(&k_x);
            self.state.x = self.state.x.max(0.0);
            self.state.t += h;
        }
        self.scratch = sc;
        // ÿ = ż / τ at the new state.
        let (y, z, x, g) = (
            self.state.y.clone(),
            self.state.z.clone(),
            self.state.x,
            self.state.g.clone(),
        );
        let (mut dy, mut dg) = (vec![0.0; dofs], vec![0.0; dofs]);
        self.derivatives(&y, &z, x, &g, &input, slowdown, &mut dy, &mut ydd, &mut dg);
        for v in ydd.iter_mut() {
            *v /= self.tau;
        }
        Ok(ydd)
    }

    /// Rolls out from the current reset state for `steps` output steps of `dt` (no coupling or
    /// noise).
    ///
    /// Errors: as [`DiscreteDmp::step`].
    pub fn rollout(&mut self, dt: f64, steps: usize) -> Result<Rollout, DmpError> {
        let dofs = self.dofs;
        let mut out = Rollout {
            t: Vec::with_capacity(steps + 1),
            y: Vec::with_capacity((steps + 1) * dofs),
            yd: Vec::with_capacity((steps + 1) * dofs),
            ydd: Vec::with_capacity((steps + 1) * dofs),
        };
        let record = |dmp: &DiscreteDmp, ydd: &[f64], out: &mut Rollout| {
            out.t.push(dmp.state.t);
            out.y.extend_from_slice(&dmp.state.y);
            out.yd.extend(dmp.state.z.iter().map(|z| z / dmp.tau));
            out.ydd.extend_from_slice(ydd);
        };
        let ydd0 = self.step_preview()?;
        record(self, &ydd0, &mut out);
        for _ in 0..steps {
            let ydd = self.step(dt, StepInput::default())?;
            record(self, &ydd, &mut out);
        }
        Ok(out)
    }

    /// ÿ at the current state without advancing.
    fn step_preview(&mut self) -> Result<Vec<f64>, DmpError> {
        let dofs = self.dofs;
        let (y, z, x, g) = (
            self.state.y.clone(),
            self.state.z.clone(),
            self.state.x,
            self.state.g.clone(),
        );
        let (mut dy, mut dz, mut dg) = (vec![0.0; dofs], vec![0.0; dofs], vec![0.0; dofs]);
        self.derivatives(
            &y,
            &z,
            x,
            &g,
            &StepInput::default(),
            1.0,
            &mut dy,
            &mut dz,
            &mut dg,
        );
        Ok(dz.iter().map(|v| v / self.tau).collect())
    }

    /// Fits the weights to one or several demonstrations (`times` in s, `positions` steps ×
    /// dofs each) and sets start, goal and τ from the first. Velocities and accelerations come
    /// from central differences, the final ones zeroed unless `allow_final_velocity`.
    /// Returns the RMS of the forcing-term fit residual.
    ///
    /// Errors: [`DmpError::Invalid`] for fewer than 3 samples, mismatched lengths,
    /// non-increasing times or non-finite values.
    pub fn learn(
        &mut self,
        demos: &[(&[f64], &[f64])],
        regression: Regression,
        allow_final_velocity: bool,
    ) -> Result<f64, DmpError> {
        let dofs = self.dofs;
        let n = self.basis.len();
        if demos.is_empty() {
            return Err(DmpError::Invalid("no demonstrations".into()));
        }
        // Rows of (regressor features, target) per dof across demos.
        let mut rows: Vec<Vec<(Vec<f64>, f64)>> = vec![Vec::new(); dofs];
        let s = self.settings;
        let mut first = None;
        for &(times, pos) in demos {
            let steps = times.len();
            if steps < 3 || pos.len() != steps * dofs {
                return Err(DmpError::Invalid(format!(
                    "a demonstration needs ≥ 3 samples of {dofs} dofs; got {} times and {} values",
                    steps,
                    pos.len()
                )));
            }
            if times.windows(2).any(|w| w[1].is_nan() || w[1] <= w[0])
                || pos.iter().any(|v| !v.is_finite())
            {
                return Err(DmpError::Invalid(
                    "times must increase and positions be finite".into(),
                ));
            }
            let tau = times[steps - 1] - times[0];
            let y0: Vec<f64> = pos[..dofs].to_vec();
            let g: Vec<f64> = pos[(steps - 1) * dofs..].to_vec();
            let (vel, acc) = central_differences(times, pos, dofs, allow_final_velocity);
            for (k, &t) in times.iter().enumerate() {
                let x = s.canonical.phase(t - times[0], tau);
                let mut psi = vec![0.0; n];
                self.basis.normalized(x, &mut psi);
                let gate = s.canonical.gate(x);
                for d in 0..dofs {
                    let (y, yd, ydd) = (pos[k * dofs + d], vel[k * dofs + d], acc[k * dofs + d]);
                    let (target, xi) = match s.formulation {
                        Formulation::Ijspeert => (
                            tau * tau * ydd - s.alpha_z * (s.beta_z * (g[d] - y) - tau * yd),
                            gate * (g[d] - y0[d]),
                        ),
                        Formulation::Pastor => {
                            let kk = s.alpha_z * s.beta_z;
                            (
                                (tau * tau * ydd + s.alpha_z * tau * yd) / kk - (g[d] - y)
                                    + (g[d] - y0[d]) * x,
                                gate,
                            )
                        }
                    };
                    rows[d].push((psi.iter().map(|p| p * xi).collect(), target));
                }
            }
            if first.is_none() {
                first = Some((y0, g, tau));
            }
        }
        let (y0, g, tau) = first.expect("at least one demo");
        let mut sq = 0.0;
        let mut count = 0usize;
        for (d, r) in rows.iter().enumerate() {
            let w = &mut self.weights[d * n..(d + 1) * n];
            if r.iter()
                .all(|(phi, _)| phi.iter().all(|v| v.abs() < 1e-300))
            {
                // g = y₀ in the Ijspeert form: nothing to fit.
                w.fill(0.0);
            } else {
                match regression {
                    Regression::Lwr => {
                        // w_i = Σ ψ_i ξ f / Σ ψ_i ξ², with ψ_i ξ = phi_i (normalized basis).
                        for i in 0..n {
                            let (mut num, mut den) = (0.0, 0.0);
                            for (phi, f) in r {
                                // phi_i = ψ̂_i ξ: ψ̂_i ξ f and ψ̂_i ξ² = phi_i · ξ with ξ = Σ phi.
                                let xi: f64 = phi.iter().sum();
                                num += phi[i] * f;
                                den += phi[i] * xi;
                            }
                            w[i] = if den.abs() > 1e-300 { num / den } else { 0.0 };
                        }
                    }
                    Regression::Ridge(lambda) => {
                        let mut ata = nalgebra::DMatrix::<f64>::zeros(n, n);
                        let mut atb = nalgebra::DVector::<f64>::zeros(n);
                        for (phi, f) in r {
                            for i in 0..n {
                                atb[i] += phi[i] * f;
                                for j in 0..n {
                                    ata[(i, j)] += phi[i] * phi[j];
                                }
                            }
                        }
                        for i in 0..n {
                            ata[(i, i)] += lambda.max(0.0) + 1e-12;
                        }
                        let sol = ata
                            .cholesky()
                            .map(|c| c.solve(&atb))
                            .ok_or_else(|| DmpError::Invalid("ridge system is singular".into()))?;
                        w.copy_from_slice(sol.as_slice());
                    }
                }
            }
            for (phi, f) in r {
                let pred: f64 = phi.iter().zip(w.iter()).map(|(a, b)| a * b).sum();
                sq += (pred - f) * (pred - f);
                count += 1;
            }
        }
        self.reset(&y0, &g, tau)?;
        Ok((sq / count.max(1) as f64).sqrt())
    }
}

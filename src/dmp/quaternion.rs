//! Orientation DMPs on unit quaternions (Ude et al. 2014) and Cartesian DMPs (a 3-dof position
//! DMP and an orientation DMP sharing one phase).
//!
//! `τ η̇ = α_z (β_z · r(g q̄) − η) + f(x)`, `ω = η / τ`, `q ← exp(h ω / 2) ∗ q`, where `r(·)` is
//! the rotation vector (twice the quaternion logarithm, shortest arc, so `q` and `−q` give the
//! same motion) and `f_j = Σ w_ji ψ̂_i x` (not scaled by the initial rotation error, which is
//! fragile).

use nalgebra::{UnitQuaternion, Vector3};

use super::DmpError;
use super::basis::{BasisSet, Widths};
use super::canonical::CanonicalSystem;
use super::discrete::{DiscreteDmp, DmpSettings, StepInput};

/// An orientation DMP.
#[derive(Debug, Clone)]
pub struct QuaternionDmp {
    /// α_z (default 25).
    pub alpha_z: f64,
    /// β_z (default α_z/4).
    pub beta_z: f64,
    /// The phase.
    pub canonical: CanonicalSystem,
    basis: BasisSet,
    /// Weights (3 × kernels).
    weights: Vec<f64>,
    /// Goal orientation.
    pub goal: UnitQuaternion<f64>,
    /// τ (s).
    pub tau: f64,
    /// Internal integration step (s). Default 1 ms.
    pub integration_dt: f64,
    /// Orientation.
    pub q: UnitQuaternion<f64>,
    /// Scaled angular velocity η = τ ω (rad).
    pub eta: Vector3<f64>,
    /// Phase.
    pub x: f64,
}

impl QuaternionDmp {
    /// Zero weights from `q0` to `goal` over `tau`.
    pub fn new(
        kernels: usize,
        q0: UnitQuaternion<f64>,
        goal: UnitQuaternion<f64>,
        tau: f64,
    ) -> Self {
        let canonical = CanonicalSystem::default();
        let basis = BasisSet::new(kernels, canonical, Widths::Overlap(0.8));
        QuaternionDmp {
            alpha_z: 25.0,
            beta_z: 6.25,
            canonical,
            weights: vec![0.0; 3 * basis.len()],
            basis,
            goal,
            tau,
            integration_dt: 1e-3,
            q: q0,
            eta: Vector3::zeros(),
            x: 1.0,
        }
    }

    /// The flat weights (3 × kernels).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Restarts at rest at `q0`.
    pub fn reset(&mut self, q0: UnitQuaternion<f64>) {
        self.q = q0;
        self.eta = Vector3::zeros();
        self.x = 1.0;
    }

    fn forcing(&self, x: f64) -> Vector3<f64> {
        let n = self.basis.len();
        let mut psi = vec![0.0; n];
        self.basis.normalized(x, &mut psi);
        let gate = self.canonical.gate(x);
        Vector3::from_fn(|j, _| {
            self.weights[j * n..(j + 1) * n]
                .iter()
                .zip(&psi)
                .map(|(w, p)| w * p)
                .sum::<f64>()
                * gate
        })
    }

    /// Advances `dt` seconds (semi-implicit Euler on the manifold at `integration_dt`). If
    /// `phase` is given, it replaces the internal phase first (a shared canonical system).
    pub fn step(&mut self, dt: f64, phase: Option<f64>) {
        if let Some(p) = phase {
            self.x = p;
        }
        let steps = (dt / self.integration_dt).ceil().max(1.0) as usize;
        let h = dt / steps as f64;
        for _ in 0..steps {
            let err = (self.goal * self.q.inverse()).scaled_axis();
            let deta =
                (self.alpha_z * (self.beta_z * err - self.eta) + self.forcing(self.x)) / self.tau;
            self.eta += h * deta;
            let omega = self.eta / self.tau;
            self.q = UnitQuaternion::from_scaled_axis(h * omega) * self.q;
            self.x += h * self.canonical.rate(self.x, self.tau, 1.0);
            self.x = self.x.max(0.0);
        }
    }

    /// The angular velocity ω (rad/s).
    pub fn omega(&self) -> Vector3<f64> {
        self.eta / self.tau
    }

    /// Fits the weights to a demonstration of orientations (signs are unwrapped first) and
    /// sets start, goal and τ from it. Returns the RMS forcing-fit residual.
    ///
    /// Errors: [`DmpError::Invalid`] for fewer than 3 samples or mismatched lengths.
    pub fn learn(&mut self, times: &[f64], demo: &[UnitQuaternion<f64>]) -> Result<f64, DmpError> {
        let steps = times.len();
        if steps < 3 || demo.len() != steps {
            return Err(DmpError::Invalid(
                "a demonstration needs ≥ 3 orientations and times".into(),
            ));
        }
        // Sign unwrapping: consecutive quaternions on the same hemisphere.
        let mut q: Vec<UnitQuaternion<f64>> = Vec::with_capacity(steps);
        for d in demo {
            let mut c = *d;
            if let Some(prev) = q.last() {
                if prev.coords.dot(&c.coords) < 0.0 {
                    c = UnitQuaternion::new_unchecked(-c.into_inner());
                }
            }
            q.push(c);
        }
        let mut omega = vec![Vector3::zeros(); steps];
        for k in 0..steps - 1 {
            omega[k] = (q[k + 1] * q[k].inverse()).scaled_axis() / (times[k + 1] - times[k]);
        }
        // Zero final velocity (a discrete movement ends at rest).
        let mut domega = vec![Vector3::zeros(); steps];
        for k in 0..steps - 1 {
            domega[k] = (omega[k + 1] - omega[k]) / (times[k + 1] - times[k]);
        }
        let tau = times[steps - 1] - times[0];
        let goal = q[steps - 1];
        let n = self.basis.len();
        let mut ata = nalgebra::DMatrix::<f64>::zeros(n, n);
        let mut atb = nalgebra::DMatrix::<f64>::zeros(n, 3);
        let mut rows = Vec::with_capacity(steps);
        let mut psi = vec![0.0; n];
        for k in 0..steps {
            let x = self.canonical.phase(times[k] - times[0], tau);
            self.basis.normalized(x, &mut psi);
            let gate = self.canonical.gate(x);
            let phi: Vec<f64> = psi.iter().map(|p| p * gate).collect();
            let err = (goal * q[k].inverse()).scaled_axis();
            let f = tau * tau * domega[k] - self.alpha_z * (self.beta_z * err - tau * omega[k]);
            for i in 0..n {
                for j in 0..3 {
                    atb[(i, j)] += phi[i] * f[j];
                }
                for l in 0..n {
                    ata[(i, l)] += phi[i] * phi[l];
                }
            }
            rows.push((phi, f));
        }
        for i in 0..n {
            ata[(i, i)] += 1e-10;
        }
        let w = ata
            .cholesky()
            .map(|c| c.solve(&atb))
            .ok_or_else(|| DmpError::Invalid("singular fit".into()))?;
        for j in 0..3 {
            for i in 0..n {
                self.weights[j * n + i] = w[(i, j)];
            }
        }
        let mut sq = 0.0;
        for (phi, f) in &rows {
            for j in 0..3 {
                let pred: f64 = (0..n).map(|i| phi[i] * w[(i, j)]).sum();
                sq += (pred - f[j]).powi(2);
            }
        }
        self.goal = goal;
        self.tau = tau;
        self.reset(q[0]);
        Ok((sq / (3 * steps) as f64).sqrt())
    }
}

/// A Cartesian DMP: position (3 dofs, a [`DiscreteDmp`]) and orientation sharing one phase.
#[derive(Debug, Clone)]
pub struct CartesianDmp {
    /// The position part.
    pub position: DiscreteDmp,
    /// The orientation part (its phase is overwritten with the position's at every step).
    pub orientation: QuaternionDmp,
}

impl CartesianDmp {
    /// A Cartesian DMP from (`p0`, `q0`) to (`p_goal`, `q_goal`) over `tau`.
    ///
    /// Errors: [`DmpError::Invalid`] as [`DiscreteDmp::new`].
    pub fn new(
        settings: DmpSettings,
        p0: [f64; 3],
        q0: UnitQuaternion<f64>,
        p_goal: [f64; 3],
        q_goal: UnitQuaternion<f64>,
        tau: f64,
    ) -> Result<Self, DmpError> {
        let position = DiscreteDmp::new(settings, &p0, &p_goal, tau)?;
        let mut orientation = QuaternionDmp::new(settings.kernels, q0, q_goal, tau);
        orientation.canonical = settings.canonical;
        orientation.alpha_z = settings.alpha_z;
        orientation.beta_z = settings.beta_z;
        Ok(CartesianDmp {
            position,
            orientation,
        })
    }

    /// Advances both parts by `dt` on the position's phase.
    ///
    /// Errors: as [`DiscreteDmp::step`].
    pub fn step(&mut self, dt: f64) -> Result<(), DmpError> {
        let x = self.position.state().x;
        self.position.step(dt, StepInput::default())?;
        self.orientation.step(dt, Some(x));
        self.orientation.x = self.position.state().x;
        Ok(())
    }
}

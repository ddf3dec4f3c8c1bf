//! [`QuadraticCost`]: the per-step quadratic cost of the LQG-KL step — quadratized at the
//! samples ([`quadratize_samples`]) and penalized where the controller leaves the actuator
//! ranges ([`add_limit_penalty`]).

use nalgebra::{DMatrix, DVector};

use rayon::prelude::*;

use super::LqgKlError;
use super::forward;
use crate::control::dynamics::LinearGaussianDynamics;
use crate::control::tvlg::LinearGaussianController;

/// A quadratic cost per step in absolute form: ℓ_t(z) = c0_t + c_tᵀ z + ½ zᵀ C_t z, z = [x; u].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QuadraticCost {
    /// C_t ((dx + du)²).
    pub hessian: Vec<DMatrix<f64>>,
    /// c_t (dx + du).
    pub gradient: Vec<DVector<f64>>,
    /// c0_t.
    pub constant: Vec<f64>,
}

/// Adds an actuator-limit penalty to `cost` where `controller`'s mean action under
/// `dynamics` leaves its range, and returns how many (step, actuator) pairs it penalized.
///
/// The LQG step knows nothing of the actuator ranges, while the simulator clamps every
/// control: a mean action beyond a bound acts as the bound does, but the fitted linear
/// dynamics extrapolate it, so the step predicts improvements the samples never show. For
/// each step t and bounded actuator j whose forward-pass mean ū_tj lies outside [lo_j, hi_j],
/// the cost gains `½ weight (u_j − b)²` with b the violated bound (the clamped action costs
/// nothing more, an action beyond it is pulled back). The active set is the reference
/// controller's, so the next step keeps its means near the ranges; `weight` is in cost per
/// control unit² (0 adds nothing). `ranges[j]` is `None` for an unbounded actuator.
///
/// Errors: [`LqgKlError::Dimension`] when `ranges` or the cost does not fit the dynamics;
/// [`LqgKlError::NonFinite`] for a non-finite weight, [`LqgKlError::Settings`] for a
/// negative one.
pub fn add_limit_penalty(
    cost: &mut QuadraticCost,
    controller: &LinearGaussianController,
    dynamics: &LinearGaussianDynamics,
    ranges: &[Option<(f64, f64)>],
    weight: f64,
) -> Result<usize, LqgKlError> {
    let (dx, du) = (dynamics.dx, dynamics.du);
    if !weight.is_finite() {
        return Err(LqgKlError::NonFinite(format!(
            "the actuator-limit penalty weight ({weight})"
        )));
    }
    if weight < 0.0 {
        return Err(LqgKlError::Settings(format!(
            "actuator-limit penalty weight {weight} (expected ≥ 0)"
        )));
    }
    if ranges.len() != du || cost.hessian.len() != controller.horizon {
        return Err(LqgKlError::Dimension(format!(
            "{} actuator ranges and {} cost steps for du {du} and {} controller steps",
            ranges.len(),
            cost.hessian.len(),
            controller.horizon
        )));
    }
    if weight == 0.0 {
        return Ok(0);
    }
    let mut penalized = 0;
    for (t, (mu, _)) in forward(controller, dynamics)?.iter().enumerate() {
        for (j, range) in ranges.iter().enumerate() {
            let Some((lo, hi)) = *range else { continue };
            let u = mu[dx + j];
            let bound = if u > hi {
                hi
            } else if u < lo {
                lo
            } else {
                continue;
            };
            let i = dx + j;
            cost.hessian[t][(i, i)] += weight;
            cost.gradient[t][i] -= weight * bound;
            cost.constant[t] += 0.5 * weight * bound * bound;
            penalized += 1;
        }
    }
    Ok(penalized)
}

/// The quadratic cost of a [`crate::control::problem::Problem`] around sampled trajectories,
/// in absolute form and averaged over the samples: at each sample's (x̂, û) the Gauss-Newton
/// quadratization ℓ, ℓ_z, ℓ_zz (residual Jacobians by finite differences) becomes
/// `C = ℓ_zz, c = ℓ_z − ℓ_zz ẑ, c0 = ℓ − ℓ_zᵀ ẑ + ½ ẑᵀ ℓ_zz ẑ`. Step t < T − 1 carries the
/// running cost; the last step the running cost plus the terminal cost of its state (the
/// samples hold no state after it). The state is z's x = [qpos; qvel; act], which is the
/// linearization's tangent state only without free or ball joints (nq = nv).
///
/// `states[i][t]` and `ctrls[i]` (T × nu) are sample i's states and controls.
///
/// Errors: [`LqgKlError::Dimension`] for nq ≠ nv, no samples or ragged samples; the
/// simulation's errors as [`LqgKlError::Sim`].
pub fn quadratize_samples<
    R: crate::sim::linearize::Residual,
    RT: crate::sim::linearize::Residual,
>(
    problem: &crate::control::problem::Problem<'_, R, RT>,
    fd: crate::sim::linearize::FdSettings,
    states: &[Vec<crate::sim::State>],
    ctrls: &[Vec<f64>],
) -> Result<QuadraticCost, LqgKlError> {
    let model = problem.model;
    let s = model.sizes();
    if s.nq != s.nv {
        return Err(LqgKlError::Dimension(format!(
            "nq {} ≠ nv {}: quaternion joints have no absolute linear form",
            s.nq, s.nv
        )));
    }
    let (nx, nu) = (s.nx(), s.nu);
    let steps = states.first().map_or(0, Vec::len);
    if steps == 0
        || states.len() != ctrls.len()
        || states.iter().any(|x| x.len() != steps)
        || ctrls.iter().any(|u| u.len() != steps * nu)
    {
        return Err(LqgKlError::Dimension(format!(
            "{} state trajectories and {} control trajectories of unequal lengths (or none)",
            states.len(),
            ctrls.len()
        )));
    }
    let nz = nx + nu;
    let weight = 1.0 / states.len() as f64;
    let mut out = QuadraticCost {
        hessian: vec![DMatrix::zeros(nz, nz); steps],
        gradient: vec![DVector::zeros(nz); steps],
        constant: vec![0.0; steps],
    };
    // The time steps on whichever worker is free (each worker with its own linearizer and
    // buffers), each summing its samples' weighted terms in sample order: the same numbers on
    // any thread count.
    out.hessian
        .par_iter_mut()
        .zip(out.gradient.par_iter_mut())
        .zip(out.constant.par_iter_mut())
        .enumerate()
        .try_for_each_init(
            || KnotWorkspace::new(problem, fd),
            |workspace, (t, ((hessian, gradient), constant))| {
                let workspace = workspace.as_mut().map_err(|e| LqgKlError::Sim(e.clone()))?;
                for (xs, us) in states.iter().zip(ctrls) {
                    workspace.add_terms(problem, xs, us, t, weight, hessian, gradient, constant)?;
                }
                Ok::<(), LqgKlError>(())
            },
        )?;
    Ok(out)
}

/// A worker's buffers for [`quadratize_samples`].
struct KnotWorkspace {
    linearizer: crate::sim::linearize::Linearizer,
    running: crate::sim::linearize::Linearization,
    terminal: crate::sim::linearize::Linearization,
    running_terms: crate::control::cost::Terms,
    terminal_terms: crate::control::cost::Terms,
    lx: Vec<f64>,
    lu: Vec<f64>,
    lxx: Vec<f64>,
    luu: Vec<f64>,
    lux: Vec<f64>,
    /// One knot's ℓ_zz and ℓ_z before the weighting.
    h: DMatrix<f64>,
    g: DVector<f64>,
}

impl KnotWorkspace {
    fn new<R: crate::sim::linearize::Residual, RT: crate::sim::linearize::Residual>(
        problem: &crate::control::problem::Problem<'_, R, RT>,
        fd: crate::sim::linearize::FdSettings,
    ) -> Result<KnotWorkspace, crate::sim::SimError> {
        use crate::sim::linearize::{Linearization, Linearizer};
        let model = problem.model;
        let s = model.sizes();
        let (nx, nu) = (s.nx(), s.nu);
        Ok(KnotWorkspace {
            linearizer: Linearizer::new(model, fd)?,
            running: Linearization::new(model, problem.running_residual.dim()),
            terminal: Linearization::new(model, problem.terminal_residual.dim()),
            running_terms: problem.running.clone(),
            terminal_terms: problem.terminal.clone(),
            lx: vec![0.0; nx],
            lu: vec![0.0; nu],
            lxx: vec![0.0; nx * nx],
            luu: vec![0.0; nu * nu],
            lux: vec![0.0; nu * nx],
            h: DMatrix::zeros(nx + nu, nx + nu),
            g: DVector::zeros(nx + nu),
        })
    }

    /// The residual's value and Jacobians at (`x`, `u`) into `self.terminal` (`terminal`) or
    /// `self.running`: from kinematics-only passes for a kinematic residual (the same numbers
    /// as a step's linearization without its A and B), else from the linearized step.
    fn residual_jacobians<R: crate::sim::linearize::Residual>(
        &mut self,
        model: &crate::sim::Model,
        x: &crate::sim::State,
        u: &[f64],
        residual: &R,
        terminal: bool,
    ) -> Result<(), crate::sim::SimError> {
        let out = if terminal {
            &mut self.terminal
        } else {
            &mut self.running
        };
        if residual.kinematic() {
            self.linearizer.kinematic_residual_jacobians(
                model,
                x,
                u,
                residual,
                &mut out.rx,
                &mut out.ru,
                &mut out.residual,
            )
        } else {
            self.linearizer.linearize(model, x, u, residual, out)
        }
    }

    /// Adds step `t` of one sample (`xs`, `us`: its states and T × nu controls), weighted, to
    /// the step's sums: `weight·C` to `hessian`, `weight·c` to `gradient`, `weight·c0` to
    /// `constant`; the last step adds the terminal cost.
    #[allow(clippy::too_many_arguments)]
    fn add_terms<R: crate::sim::linearize::Residual, RT: crate::sim::linearize::Residual>(
        &mut self,
        problem: &crate::control::problem::Problem<'_, R, RT>,
        xs: &[crate::sim::State],
        us: &[f64],
        t: usize,
        weight: f64,
        hessian: &mut DMatrix<f64>,
        gradient: &mut DVector<f64>,
        constant: &mut f64,
    ) -> Result<(), LqgKlError> {
        let model = problem.model;
        let s = model.sizes();
        let (nx, nu) = (s.nx(), s.nu);
        let u = &us[t * nu..(t + 1) * nu];
        self.residual_jacobians(model, &xs[t], u, &problem.running_residual, false)?;
        let mut value = self.running_terms.quadratize(
            &self.running.residual,
            &self.running.rx,
            &self.running.ru,
            nx,
            nu,
            &mut self.lx,
            &mut self.lu,
            &mut self.lxx,
            &mut self.luu,
            &mut self.lux,
        );
        let (h, g) = (&mut self.h, &mut self.g);
        for i in 0..nx {
            g[i] = self.lx[i];
            for j in 0..nx {
                h[(i, j)] = self.lxx[i * nx + j];
            }
        }
        for a in 0..nu {
            g[nx + a] = self.lu[a];
            for b in 0..nu {
                h[(nx + a, nx + b)] = self.luu[a * nu + b];
            }
            for j in 0..nx {
                h[(nx + a, j)] = self.lux[a * nx + j];
                h[(j, nx + a)] = self.lux[a * nx + j];
            }
        }
        if t + 1 == xs.len() {
            self.residual_jacobians(model, &xs[t], u, &problem.terminal_residual, true)?;
            value += self.terminal_terms.quadratize(
                &self.terminal.residual,
                &self.terminal.rx,
                &[],
                nx,
                0,
                &mut self.lx,
                &mut [],
                &mut self.lxx,
                &mut [],
                &mut [],
            );
            let (h, g) = (&mut self.h, &mut self.g);
            for i in 0..nx {
                g[i] += self.lx[i];
                for j in 0..nx {
                    h[(i, j)] += self.lxx[i * nx + j];
                }
            }
        }
        let (h, g) = (&self.h, &self.g);
        let x = &xs[t];
        let z = DVector::from_iterator(h.nrows(), x.stacked().chain(u.iter().copied()));
        let hz = h * &z;
        *constant += weight * (value - g.dot(&z) + 0.5 * z.dot(&hz));
        *gradient += (g - &hz) * weight;
        *hessian += h * weight;
        Ok(())
    }
}

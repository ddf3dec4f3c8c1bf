//! Our finite differences of the control step, in tangent space.

use mujoco_sys as ffi;

use super::{FdSettings, Linearization, Residual};
use crate::sim::data::{Data, WarmStarts};
use crate::sim::error::{SimError, SimResult};
use crate::sim::model::{Model, check_finite, check_len};
use crate::sim::state::State;

/// Which coordinate a finite-difference run perturbs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Perturb {
    None,
    Ctrl(usize),
    Act(usize),
    Qvel(usize),
    /// Tangent direction `j` of the configuration.
    Qpos(usize),
}

/// The next state (and residual) of one run.
#[derive(Debug, Clone)]
struct Outcome {
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    act: Vec<f64>,
    residual: Vec<f64>,
}

impl Outcome {
    fn new(nq: usize, nv: usize, na: usize, nr: usize) -> Outcome {
        Outcome {
            qpos: vec![0.0; nq],
            qvel: vec![0.0; nv],
            act: vec![0.0; na],
            residual: vec![0.0; nr],
        }
    }
}

/// A finite-difference workspace for one thread: its own [`Data`] and every buffer the sweep
/// needs, allocated once; [`Linearizer::linearize`] allocates nothing.
///
/// Cost of one knot with `k` substeps: `1 + nu + na + 2·nv` runs of k steps one-sided, twice
/// that (less one) centered. With `k = 1` the control and activation columns skip the position
/// and velocity stages and the velocity columns skip the position stage, as `mjd_transitionFD`
/// does. Unlike `mjd_transitionFD`, each perturbed run starts its constraint solver at every
/// substep from the unperturbed run's solution there rather than from the knot's warm start:
/// the same derivatives to within the solver's tolerance, ~30% less time on contact-rich models
/// (`WarmStarts` in `sim::data`). Controls at a `ctrllimited` bound are perturbed inward (one-sided
/// there).
pub struct Linearizer {
    settings: FdSettings,
    data: Data,
    nominal: State,
    dq: Vec<f64>,
    base: Outcome,
    plus: Outcome,
    minus: Outcome,
    column: Vec<f64>,
    ctrl_ranges: Vec<Option<(f64, f64)>>,
    /// The unperturbed run's solver solution at each substep (substeps × nv): every perturbed
    /// run starts its substeps' solvers there (see `WarmStarts`).
    warmstarts: Vec<f64>,
}

impl Linearizer {
    /// A workspace for `model`. Errors: [`SimError::InvalidArgument`] for bad settings;
    /// [`SimError::Engine`] if the Data cannot be made.
    pub fn new(model: &Model, settings: FdSettings) -> SimResult<Linearizer> {
        settings.validate()?;
        let s = model.sizes();
        let data = Data::new(model)?;
        let nominal = data.state();
        Ok(Linearizer {
            settings,
            data,
            nominal,
            dq: vec![0.0; s.nv],
            base: Outcome::new(s.nq, s.nv, s.na, 0),
            plus: Outcome::new(s.nq, s.nv, s.na, 0),
            minus: Outcome::new(s.nq, s.nv, s.na, 0),
            column: vec![0.0; s.nx()],
            ctrl_ranges: model.ctrl_ranges(),
            warmstarts: vec![0.0; settings.substeps * s.nv],
        })
    }

    /// The settings this workspace was made with.
    pub fn settings(&self) -> &FdSettings {
        &self.settings
    }

    fn resize_residual(&mut self, nr: usize) {
        for o in [&mut self.base, &mut self.plus, &mut self.minus] {
            if o.residual.len() != nr {
                o.residual.resize(nr, 0.0);
            }
        }
    }

    /// The Jacobian of `residual` alone at `state` (no dynamics: for terminal costs), by finite
    /// differences in tangent space with this workspace's eps and mode: `rx` (nr × nx,
    /// row-major) and the value `r` (nr). The residual is read after a forward pass at each
    /// perturbed state. Errors: as [`Linearizer::linearize`], and [`SimError::Dimension`] for
    /// buffers of the wrong length.
    pub fn residual_jacobian<R: Residual + ?Sized>(
        &mut self,
        model: &Model,
        state: &State,
        residual: &R,
        rx: &mut [f64],
        r: &mut [f64],
    ) -> SimResult<()> {
        self.data.ensure_ready(model)?;
        state.check_sizes(self.data.sizes())?;
        state.check_finite()?;
        let s = model.sizes();
        let (nv, nx) = (s.nv, s.nx());
        let nr = residual.dim();
        check_len("residual", nr, r.len())?;
        check_len("residual jacobian", nr * nx, rx.len())?;
        self.resize_residual(nr);
        self.nominal.copy_from(state);
        let eps = self.settings.eps;
        let centered = self.settings.centered;
        let result = (|| -> SimResult<()> {
            self.data.restore_state_unchecked(&self.nominal);
            self.data.forward(model)?;
            residual.eval(model, &self.data, r);
            // Perturbed passes start their solvers from this solution (see `WarmStarts`).
            self.nominal
                .qacc_warmstart
                .copy_from_slice(self.data.qacc());
            for col in 0..nx {
                for (sign, slot) in [(1.0, 0), (-1.0, 1)] {
                    if slot == 1 && !centered {
                        break;
                    }
                    self.data.restore_state_unchecked(&self.nominal);
                    let h = sign * eps;
                    if col < nv {
                        self.dq.fill(0.0);
                        self.dq[col] = h;
                        model.integrate_pos(self.data.qpos_mut(), &self.dq, 1.0)?;
                    } else if col < 2 * nv {
                        self.data.qvel_mut()[col - nv] += h;
                    } else {
                        self.data.act_mut()[col - 2 * nv] += h;
                    }
                    self.data.forward(model)?;
                    let out = if slot == 0 {
                        &mut self.plus.residual
                    } else {
                        &mut self.minus.residual
                    };
                    residual.eval(model, &self.data, out);
                }
                let (reference, span) = if centered {
                    (&self.minus.residual[..], 2.0 * eps)
                } else {
                    (&*r, eps)
                };
                for i in 0..nr {
                    rx[i * nx + col] = (self.plus.residual[i] - reference[i]) / span;
                }
            }
            Ok(())
        })();
        if let Err(SimError::Engine { .. }) = &result {
            let _ = self.data.reset(model);
        }
        result
    }

    /// Linearizes the control step at `state` under control `ctrl` (nu; it replaces
    /// `state.ctrl`), writing A, B, the residual Jacobians and the unperturbed next state into
    /// `out` (make it with [`Linearization::new`] for this model and residual).
    ///
    /// Errors: [`SimError::Dimension`] / [`SimError::NonFinite`] for a bad state or control;
    /// [`SimError::ModelMismatch`] for buffers of another shape; [`SimError::Unstable`] if a
    /// perturbed run diverges; [`SimError::Engine`] for an engine error (the workspace resets
    /// itself and stays usable).
    pub fn linearize<R: Residual + ?Sized>(
        &mut self,
        model: &Model,
        state: &State,
        ctrl: &[f64],
        residual: &R,
        out: &mut Linearization,
    ) -> SimResult<()> {
        self.data.ensure_ready(model)?;
        state.check_sizes(self.data.sizes())?;
        state.check_finite()?;
        check_len("ctrl", model.nu(), ctrl.len())?;
        check_finite("ctrl", ctrl)?;
        let nr = residual.dim();
        out.check_shape(model, nr)?;
        self.resize_residual(nr);
        self.nominal.copy_from(state);
        self.nominal.ctrl.copy_from_slice(ctrl);
        let result = self.sweep(model, residual, out);
        if let Err(SimError::Engine { .. }) = &result {
            // The jump out of the engine left the Data's stack mark behind: reset it so the
            // workspace stays usable.
            let _ = self.data.reset(model);
        }
        result
    }

    fn sweep<R: Residual + ?Sized>(
        &mut self,
        model: &Model,
        residual: &R,
        out: &mut Linearization,
    ) -> SimResult<()> {
        let s = model.sizes();
        let (nv, na, nu, nx) = (s.nv, s.na, s.nu, s.nx());
        let eps = self.settings.eps;
        let centered = self.settings.centered;
        // Stage skipping is only valid when the Data's stage results are those of the
        // unperturbed knot state, i.e. with a single substep, and when the step can be split.
        let single = self.settings.substeps == 1 && model.step_split_supported();
        let skip_vel = if single {
            ffi::mjSTAGE_VEL
        } else {
            ffi::mjSTAGE_NONE
        };
        let skip_pos = if single {
            ffi::mjSTAGE_POS
        } else {
            ffi::mjSTAGE_NONE
        };

        // Nominal run (full stages; later runs rely on its stage results).
        self.run(
            model,
            Perturb::None,
            0.0,
            ffi::mjSTAGE_NONE,
            residual,
            Slot::Base,
        )?;
        out.next_qpos.copy_from_slice(&self.base.qpos);
        out.next_qvel.copy_from_slice(&self.base.qvel);
        out.next_act.copy_from_slice(&self.base.act);
        out.residual.copy_from_slice(&self.base.residual);

        // Controls: B and Ru.
        for j in 0..nu {
            let u = self.nominal.ctrl[j];
            let (room_up, room_down) = match self.ctrl_ranges[j] {
                Some((lo, hi)) => (u + eps <= hi, u - eps >= lo),
                None => (true, true),
            };
            self.column_fd(
                model,
                Perturb::Ctrl(j),
                eps,
                centered && room_up && room_down,
                !room_up && room_down,
                skip_vel,
                residual,
            )?;
            scatter_column(&mut out.b, nu, j, &self.column);
            scatter_column(&mut out.ru, nu, j, &self.plus.residual);
        }
        // Activations, velocities, positions: A and Rx.
        let columns = (0..na)
            .map(|j| (Perturb::Act(j), 2 * nv + j, skip_vel))
            .chain((0..nv).map(|j| (Perturb::Qvel(j), nv + j, skip_pos)))
            .chain((0..nv).map(|j| (Perturb::Qpos(j), j, ffi::mjSTAGE_NONE)));
        for (perturb, col, skip) in columns {
            self.column_fd(model, perturb, eps, centered, false, skip, residual)?;
            scatter_column(&mut out.a, nx, col, &self.column);
            scatter_column(&mut out.rx, nx, col, &self.plus.residual);
        }
        Ok(())
    }

    /// Computes one column into `self.column` (and the residual difference, left in
    /// `self.plus.residual` as `(r⁺ − r_ref) / span`). `downward` perturbs by `−eps` (a control
    /// at its upper bound).
    #[allow(clippy::too_many_arguments)]
    fn column_fd<R: Residual + ?Sized>(
        &mut self,
        model: &Model,
        perturb: Perturb,
        eps: f64,
        centered: bool,
        downward: bool,
        skip: u32,
        residual: &R,
    ) -> SimResult<()> {
        let h = if downward { -eps } else { eps };
        self.run(model, perturb, h, skip, residual, Slot::Plus)?;
        let (reference, span) = if centered {
            self.run(model, perturb, -h, skip, residual, Slot::Minus)?;
            (&self.minus, 2.0 * h)
        } else {
            (&self.base, h)
        };
        let s = model.sizes();
        let (nv, na) = (s.nv, s.na);
        // dq = (q⁺ ⊖ q_ref) with dt = 1, then divided by the span.
        model.differentiate_pos(
            &mut self.column[..nv],
            1.0,
            &reference.qpos,
            &self.plus.qpos,
        )?;
        let inv = 1.0 / span;
        for v in &mut self.column[..nv] {
            *v *= inv;
        }
        for i in 0..nv {
            self.column[nv + i] = (self.plus.qvel[i] - reference.qvel[i]) * inv;
        }
        for i in 0..na {
            self.column[2 * nv + i] = (self.plus.act[i] - reference.act[i]) * inv;
        }
        for (p, r) in self.plus.residual.iter_mut().zip(&reference.residual) {
            *p = (*p - r) * inv;
        }
        Ok(())
    }

    /// One run from the nominal state with one coordinate perturbed by `h`.
    fn run<R: Residual + ?Sized>(
        &mut self,
        model: &Model,
        perturb: Perturb,
        h: f64,
        skip: u32,
        residual: &R,
        slot: Slot,
    ) -> SimResult<()> {
        self.data.restore_state_unchecked(&self.nominal);
        match perturb {
            Perturb::None => {}
            Perturb::Ctrl(j) => self.data.ctrl_mut()[j] += h,
            Perturb::Act(j) => self.data.act_mut()[j] += h,
            Perturb::Qvel(j) => self.data.qvel_mut()[j] += h,
            Perturb::Qpos(j) => {
                self.dq.fill(0.0);
                self.dq[j] = h;
                model.integrate_pos(self.data.qpos_mut(), &self.dq, 1.0)?;
            }
        }
        let nr = residual.dim();
        let skip_sensors = !(nr > 0 && residual.needs_sensors());
        let outcome = match slot {
            Slot::Base => &mut self.base,
            Slot::Plus => &mut self.plus,
            Slot::Minus => &mut self.minus,
        };
        let observe = (nr > 0).then_some(|model: &Model, data: &Data| {
            residual.eval(model, data, &mut outcome.residual)
        });
        let warm = match slot {
            Slot::Base => WarmStarts::Record(&mut self.warmstarts),
            Slot::Plus | Slot::Minus => WarmStarts::Use(&self.warmstarts),
        };
        self.data.step_observed_warm(
            model,
            skip,
            skip_sensors,
            self.settings.substeps,
            observe,
            warm,
        )?;
        outcome.qpos.copy_from_slice(self.data.qpos());
        outcome.qvel.copy_from_slice(self.data.qvel());
        outcome.act.copy_from_slice(self.data.act());
        Ok(())
    }
}

#[derive(Debug, Clone, Copy)]
enum Slot {
    Base,
    Plus,
    Minus,
}

/// Writes `column` into column `col` of a row-major matrix with `ncols` columns.
fn scatter_column(matrix: &mut [f64], ncols: usize, col: usize, column: &[f64]) {
    for (row, v) in column.iter().enumerate() {
        matrix[row * ncols + col] = *v;
    }
}

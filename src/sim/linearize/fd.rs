//! Our finite differences of the control step, in tangent space.

use mujoco_sys as ffi;

use super::coloring::TreeColoring;
use super::{FdSettings, Linearization, Residual};
use crate::sim::data::{Data, SubstepHooks};
use crate::sim::engine;
use crate::sim::error::{SimError, SimResult};
use crate::sim::model::{Integrator, Model, check_finite, check_len};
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
    /// The velocities of every member of run `c` of the tree grouping.
    QvelGroup(usize),
    /// The tangent directions of every member of run `c` of the tree grouping.
    QposGroup(usize),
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
/// Cost of one knot with `k` substeps: `1 + nu + na + 2·nv` runs of k steps one-sided (one
/// more on MuJoCo 2.2.2, below), `1 + 2·(nu + na + 2·nv)` centered. With `k = 1` the control
/// and activation columns skip the position and velocity stages and the velocity columns skip
/// the position stage, as `mjd_transitionFD` does. On MuJoCo 2.2.2 with the Euler or implicit
/// integrator, unlike `mjd_transitionFD`, each perturbed run starts its constraint solver at
/// every substep from the unperturbed run's solution there rather than from the knot's warm
/// start (and one-sided differences are taken against the unperturbed run repeated that way):
/// the same derivatives to within the solver's tolerance from fewer solver iterations, ~15%
/// less time on ADROIT relocate. MuJoCo 4.0.1's solver does not move from such a start, so there every run starts
/// from the knot's warm start.
/// With [`FdSettings::separate_trees`], kinematic trees that nothing couples at the knot share
/// runs (one dof of each per run; see `coloring.rs`): the ADROIT hand apart from the ball needs
/// 30 position and 30 velocity runs instead of 36 each. Controls at a `ctrllimited` bound are
/// perturbed inward (one-sided there).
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
    /// run starts its substeps' solvers there.
    warmstarts: Vec<f64>,
    /// The islands of independent kinematic trees at the current knot.
    coloring: TreeColoring,
    /// Residual scratch for the kinematics-only evaluations of grouped columns (nr each).
    kin_plus: Vec<f64>,
    kin_minus: Vec<f64>,
    /// Runs of the dynamics in the last linearization.
    runs: usize,
    /// Whether perturbed runs of the current sweep start from the unperturbed run's
    /// solutions rather than from the knot's warm start (see `solution_warm_starts`).
    warm_from_solution: bool,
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
            coloring: TreeColoring::new(model),
            kin_plus: Vec::new(),
            kin_minus: Vec::new(),
            runs: 0,
            warm_from_solution: false,
        })
    }

    /// The settings this workspace was made with.
    pub fn settings(&self) -> &FdSettings {
        &self.settings
    }

    /// How many runs of the control step (of `substeps` steps each) the last
    /// [`Linearizer::linearize`] made, the unperturbed ones included: `1 + nu + na + 2·nv`
    /// one-sided without grouping (one more on MuJoCo 2.2.2: the reference run), fewer when
    /// independent trees share runs.
    pub fn last_runs(&self) -> usize {
        self.runs
    }

    fn resize_residual(&mut self, nr: usize) {
        for o in [&mut self.base, &mut self.plus, &mut self.minus] {
            if o.residual.len() != nr {
                o.residual.resize(nr, 0.0);
            }
        }
        for v in [&mut self.kin_plus, &mut self.kin_minus] {
            if v.len() != nr {
                v.resize(nr, 0.0);
            }
        }
    }

    /// The Jacobian of `residual` alone at `state` (no dynamics: for terminal costs), by finite
    /// differences in tangent space with this workspace's eps and mode: `rx` (nr × nx,
    /// row-major) and the value `r` (nr). The residual is read after a forward pass at each
    /// perturbed state (a kinematics-only pass for a [`Residual::kinematic`] one). Errors: as [`Linearizer::linearize`], and [`SimError::Dimension`] for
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
        let nx = s.nx();
        let nr = residual.dim();
        check_len("residual", nr, r.len())?;
        check_len("residual jacobian", nr * nx, rx.len())?;
        self.resize_residual(nr);
        self.nominal.copy_from(state);
        // A kinematic residual needs only the kinematics at each perturbed state.
        let kinematic = residual.kinematic();
        self.warm_from_solution = solution_warm_starts(model);
        let result = (|| -> SimResult<()> {
            self.data.restore_state_unchecked(&self.nominal);
            if kinematic {
                self.data.kinematics_unchecked(model)?;
            } else {
                self.data.forward(model)?;
            }
            residual.eval(model, &self.data, r);
            if self.warm_from_solution && !kinematic {
                // Perturbed passes start their solvers from this solution.
                self.nominal
                    .qacc_warmstart
                    .copy_from_slice(self.data.qacc());
            }
            self.state_columns(model, residual, !kinematic, Quotient::Divide, rx, r)
        })();
        if let Err(SimError::Engine { .. }) = &result {
            let _ = self.data.reset(model);
        }
        result
    }

    /// The Jacobians of a [`Residual::kinematic`] residual alone at `state` under `ctrl`,
    /// without the dynamics: `rx` (nr × nx) and `ru` (nr × nu), row-major, and the value `r`
    /// (nr). The perturbations, the rule at a control bound and the difference quotients are
    /// those of [`Linearizer::linearize`], so these equal its `rx`, `ru` and `residual` bit for
    /// bit wherever it does not group independent trees ([`FdSettings::separate_trees`]; where
    /// it does, its `rx` differs from these by rounding). Each perturbed state costs one
    /// kinematics-only pass (a perturbed control none), not a step: a cost quadratized around
    /// many states (guided policy search's samples) needs no A or B.
    ///
    /// Errors: [`SimError::InvalidArgument`] for a residual that is not kinematic;
    /// [`SimError::Dimension`] / [`SimError::NonFinite`] for a bad state, control or buffer;
    /// [`SimError::Engine`] for an engine error (the workspace resets itself).
    #[allow(clippy::too_many_arguments)]
    pub fn kinematic_residual_jacobians<R: Residual + ?Sized>(
        &mut self,
        model: &Model,
        state: &State,
        ctrl: &[f64],
        residual: &R,
        rx: &mut [f64],
        ru: &mut [f64],
        r: &mut [f64],
    ) -> SimResult<()> {
        if !residual.kinematic() {
            return Err(SimError::InvalidArgument(
                "kinematic_residual_jacobians needs a residual that declares itself kinematic \
                 (Residual::kinematic); linearize any other"
                    .into(),
            ));
        }
        self.data.ensure_ready(model)?;
        state.check_sizes(self.data.sizes())?;
        state.check_finite()?;
        check_len("ctrl", model.nu(), ctrl.len())?;
        check_finite("ctrl", ctrl)?;
        let s = model.sizes();
        let (nu, nx) = (s.nu, s.nx());
        let nr = residual.dim();
        check_len("residual", nr, r.len())?;
        check_len("residual state jacobian", nr * nx, rx.len())?;
        check_len("residual control jacobian", nr * nu, ru.len())?;
        self.resize_residual(nr);
        self.nominal.copy_from(state);
        self.nominal.ctrl.copy_from_slice(ctrl);
        let eps = self.settings.eps;
        let result = (|| -> SimResult<()> {
            self.data.restore_state_unchecked(&self.nominal);
            self.data.kinematics_unchecked(model)?;
            residual.eval(model, &self.data, r);
            // Controls (the kinematics do not depend on them), with linearize's bound rule.
            for j in 0..nu {
                let u = self.nominal.ctrl[j];
                let (both, downward) = self.ctrl_difference(j);
                let h = if downward { -eps } else { eps };
                self.data.ctrl_mut()[j] = u + h;
                residual.eval(model, &self.data, &mut self.plus.residual);
                let (reference, span) = if both {
                    self.data.ctrl_mut()[j] = u + -h;
                    residual.eval(model, &self.data, &mut self.minus.residual);
                    (&self.minus.residual[..], 2.0 * h)
                } else {
                    (&*r, h)
                };
                self.data.ctrl_mut()[j] = u;
                let inv = 1.0 / span;
                for i in 0..nr {
                    ru[i * nu + j] = (self.plus.residual[i] - reference[i]) * inv;
                }
            }
            // Positions, velocities, activations, each from its own kinematics-only passes.
            self.state_columns(model, residual, false, Quotient::MultiplyInverse, rx, r)
        })();
        if let Err(SimError::Engine { .. }) = &result {
            let _ = self.data.reset(model);
        }
        result
    }

    /// How control `j` of `self.nominal` is differenced: (centered, downward). Centered when
    /// the settings ask for it and both sides stay within the actuator's range; one-sided
    /// downward at an upper bound (when there is room below); upward otherwise.
    fn ctrl_difference(&self, j: usize) -> (bool, bool) {
        let (u, eps) = (self.nominal.ctrl[j], self.settings.eps);
        let (room_up, room_down) = match self.ctrl_ranges[j] {
            Some((lo, hi)) => (u + eps <= hi, u - eps >= lo),
            None => (true, true),
        };
        (
            self.settings.centered && room_up && room_down,
            !room_up && room_down,
        )
    }

    /// The state columns of a residual's Jacobian at `self.nominal` into `rx` (nr × nx,
    /// row-major): each tangent direction perturbed by ±eps (one-sided against `r`, the
    /// nominal value, or centered), the residual read after a forward pass (`forward`) or a
    /// kinematics-only one, the difference divided by the span or multiplied by its inverse
    /// (`quotient`: the two callers' rounding, each kept as its results were measured).
    fn state_columns<R: Residual + ?Sized>(
        &mut self,
        model: &Model,
        residual: &R,
        forward: bool,
        quotient: Quotient,
        rx: &mut [f64],
        r: &[f64],
    ) -> SimResult<()> {
        let s = model.sizes();
        let (nv, nx) = (s.nv, s.nx());
        let (eps, centered) = (self.settings.eps, self.settings.centered);
        for col in 0..nx {
            for (sign, plus) in [(1.0, true), (-1.0, false)] {
                if !plus && !centered {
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
                if forward {
                    self.data.forward(model)?;
                } else {
                    self.data.kinematics_unchecked(model)?;
                }
                let out = if plus {
                    &mut self.plus.residual
                } else {
                    &mut self.minus.residual
                };
                residual.eval(model, &self.data, out);
            }
            let (reference, span) = if centered {
                (&self.minus.residual[..], 2.0 * eps)
            } else {
                (r, eps)
            };
            let nr = reference.len();
            match quotient {
                Quotient::Divide => {
                    for i in 0..nr {
                        rx[i * nx + col] = (self.plus.residual[i] - reference[i]) / span;
                    }
                }
                Quotient::MultiplyInverse => {
                    let inv = 1.0 / span;
                    for i in 0..nr {
                        rx[i * nx + col] = (self.plus.residual[i] - reference[i]) * inv;
                    }
                }
            }
        }
        Ok(())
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
        self.warm_from_solution = solution_warm_starts(model);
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
        // unperturbed knot state, i.e. with a single substep, when the step can be split, and
        // when the integrator leaves them alone: RK4 recomputes the kinematics at its
        // intermediate stages, so after a run they belong to another state (skipping there
        // gave residual Jacobians off by orders of magnitude).
        let single = self.settings.substeps == 1
            && model.step_split_supported()
            && model.integrator() != Integrator::Rk4;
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

        self.runs = 0;
        let nr = residual.dim();
        let group = self.settings.separate_trees
            && na == 0
            && self.coloring.possible()
            && (nr == 0 || residual.kinematic());
        if group {
            self.coloring.begin();
        }
        // Nominal run (full stages; later runs rely on its stage results). It also joins the
        // trees its constraint rows couple, at every substep.
        self.run(
            model,
            Perturb::None,
            0.0,
            ffi::mjSTAGE_NONE,
            residual,
            if group {
                Slot::BaseGrouping
            } else {
                Slot::Base
            },
        )?;
        let grouped = group && self.coloring.finish();
        out.next_qpos.copy_from_slice(&self.base.qpos);
        out.next_qvel.copy_from_slice(&self.base.qvel);
        out.next_act.copy_from_slice(&self.base.act);
        out.residual.copy_from_slice(&self.base.residual);
        if self.warm_from_solution && !centered {
            // The reference of one-sided differences: the unperturbed run again, started like
            // every perturbed run from the solutions just recorded, so that what the solver
            // leaves unconverged is common to both sides of every difference (against the
            // first run, started elsewhere, that residue would be divided by eps).
            self.run(
                model,
                Perturb::None,
                0.0,
                skip_vel,
                residual,
                Slot::Reference,
            )?;
        }

        // Controls: B and Ru.
        for j in 0..nu {
            let (both, downward) = self.ctrl_difference(j);
            self.column_fd(
                model,
                Perturb::Ctrl(j),
                eps,
                both,
                downward,
                skip_vel,
                residual,
            )?;
            scatter_column(&mut out.b, nu, j, &self.column);
            scatter_column(&mut out.ru, nu, j, &self.plus.residual);
        }
        if grouped {
            return self.grouped_state_columns(model, residual, skip_pos, out);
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

    /// The velocity and position columns of A and Rx when the knot has several islands of
    /// trees (`self.coloring`, with na = 0 and a kinematic or no residual): one run per color,
    /// each row read into the column of its island's member; entries between islands are 0.
    /// The residual's difference of a run mixes its members' columns: every member but the
    /// first gets its own kinematics-only difference, and the first the remainder.
    fn grouped_state_columns<R: Residual + ?Sized>(
        &mut self,
        model: &Model,
        residual: &R,
        skip_pos: u32,
        out: &mut Linearization,
    ) -> SimResult<()> {
        let nv = model.nv();
        let nx = 2 * nv;
        let nr = residual.dim();
        let (eps, centered) = (self.settings.eps, self.settings.centered);
        for row in 0..nx {
            out.a[row * nx..(row + 1) * nx].fill(0.0);
        }
        for (velocity, offset, skip) in [(true, nv, skip_pos), (false, 0, ffi::mjSTAGE_NONE)] {
            for color in 0..self.coloring.colors() {
                let perturb = if velocity {
                    Perturb::QvelGroup(color)
                } else {
                    Perturb::QposGroup(color)
                };
                self.column_fd(model, perturb, eps, centered, false, skip, residual)?;
                for row in 0..nx {
                    if let Some(dof) = self.coloring.column_of(row % nv, color) {
                        out.a[row * nx + offset + dof] = self.column[row];
                    }
                }
                if nr == 0 {
                    continue;
                }
                let mut carrier = None;
                for i in 0..self.coloring.islands() {
                    let Some(dof) = self.coloring.member(i, color) else {
                        continue;
                    };
                    if carrier.is_none() {
                        carrier = Some(dof);
                        continue;
                    }
                    self.kinematic_difference(model, velocity, dof, residual)?;
                    for r in 0..nr {
                        out.rx[r * nx + offset + dof] = self.kin_plus[r];
                        self.plus.residual[r] -= self.kin_plus[r];
                    }
                }
                if let Some(dof) = carrier {
                    for r in 0..nr {
                        out.rx[r * nx + offset + dof] = self.plus.residual[r];
                    }
                }
            }
        }
        Ok(())
    }

    /// The difference quotient of a [`Residual::kinematic`] residual for one velocity or
    /// tangent-position direction `dof` alone, from kinematics-only passes (one-sided against
    /// the nominal residual, or centered), into `self.kin_plus`. Leaves the Data's kinematics
    /// at the perturbed configuration for position directions (a later run recomputes them:
    /// position runs skip no stage); velocity directions keep the nominal configuration, whose
    /// kinematics are recomputed bit for bit.
    fn kinematic_difference<R: Residual + ?Sized>(
        &mut self,
        model: &Model,
        velocity: bool,
        dof: usize,
        residual: &R,
    ) -> SimResult<()> {
        let (eps, centered) = (self.settings.eps, self.settings.centered);
        for (sign, plus) in [(1.0, true), (-1.0, false)] {
            if !plus && !centered {
                break;
            }
            self.data.restore_state_unchecked(&self.nominal);
            if velocity {
                self.data.qvel_mut()[dof] += sign * eps;
            } else {
                self.dq.fill(0.0);
                self.dq[dof] = sign * eps;
                model.integrate_pos(self.data.qpos_mut(), &self.dq, 1.0)?;
            }
            self.data.kinematics_unchecked(model)?;
            let out = if plus {
                &mut self.kin_plus
            } else {
                &mut self.kin_minus
            };
            residual.eval(model, &self.data, out);
        }
        let (reference, span) = if centered {
            (&self.kin_minus, 2.0 * eps)
        } else {
            (&self.base.residual, eps)
        };
        for (p, r) in self.kin_plus.iter_mut().zip(reference) {
            *p = (*p - r) / span;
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
        self.runs += 1;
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
            Perturb::QvelGroup(c) => {
                for dof in self.coloring.members(c) {
                    self.data.qvel_mut()[dof] += h;
                }
            }
            Perturb::QposGroup(c) => {
                self.dq.fill(0.0);
                for dof in self.coloring.members(c) {
                    self.dq[dof] = h;
                }
                model.integrate_pos(self.data.qpos_mut(), &self.dq, 1.0)?;
            }
        }
        let nr = residual.dim();
        let skip_sensors = !(nr > 0 && residual.needs_sensors());
        let outcome = match slot {
            Slot::Base | Slot::BaseGrouping | Slot::Reference => &mut self.base,
            Slot::Plus => &mut self.plus,
            Slot::Minus => &mut self.minus,
        };
        let observe = (nr > 0).then_some(|model: &Model, data: &Data| {
            residual.eval(model, data, &mut outcome.residual)
        });
        let mut nominal_hooks;
        let mut perturbed_hooks;
        let hooks: &mut dyn SubstepHooks = match slot {
            Slot::Base | Slot::BaseGrouping => {
                nominal_hooks = Nominal {
                    warmstarts: &mut self.warmstarts,
                    coloring: (slot == Slot::BaseGrouping).then_some(&mut self.coloring),
                };
                &mut nominal_hooks
            }
            Slot::Reference | Slot::Plus | Slot::Minus if self.warm_from_solution => {
                perturbed_hooks = Perturbed {
                    warmstarts: &self.warmstarts,
                };
                &mut perturbed_hooks
            }
            Slot::Reference | Slot::Plus | Slot::Minus => &mut (),
        };
        self.data.step_observed_with(
            model,
            skip,
            skip_sensors,
            self.settings.substeps,
            observe,
            hooks,
        )?;
        outcome.qpos.copy_from_slice(self.data.qpos());
        outcome.qvel.copy_from_slice(self.data.qvel());
        outcome.act.copy_from_slice(self.data.act());
        Ok(())
    }
}

/// Whether a sweep on `model` starts perturbed runs from the unperturbed run's solutions:
/// MuJoCo 2.2.2 (`engine::SOLVER_STEPS_FROM_WARM_START`) with an integrator that solves once
/// per step. RK4 solves at its intermediate stages too: started from the recorded solutions,
/// peg3d's plans lost insertions, so it keeps the knot's warm start.
fn solution_warm_starts(model: &Model) -> bool {
    engine::SOLVER_STEPS_FROM_WARM_START && model.integrator() != Integrator::Rk4
}

/// How a difference becomes a quotient (two roundings of the same number).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Quotient {
    /// `(r⁺ − r_ref) / span`.
    Divide,
    /// `(r⁺ − r_ref) · (1 / span)`, as [`Linearizer::linearize`]'s columns.
    MultiplyInverse,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Base,
    /// The unperturbed run, also joining the trees its constraint rows couple.
    BaseGrouping,
    /// The unperturbed run again, warm-started like the perturbed ones (into `base`).
    Reference,
    Plus,
    Minus,
}

/// The unperturbed run: records each substep's solver solution (the warm start it leaves)
/// and, when grouping, joins the trees that substep's constraint rows couple.
struct Nominal<'a> {
    warmstarts: &'a mut [f64],
    coloring: Option<&'a mut TreeColoring>,
}

impl SubstepHooks for Nominal<'_> {
    fn after(&mut self, substep: usize, model: &Model, data: &Data) {
        let nv = data.sizes().nv;
        self.warmstarts[substep * nv..(substep + 1) * nv].copy_from_slice(data.qacc_warmstart());
        if let Some(coloring) = self.coloring.as_deref_mut() {
            coloring.join(model, data);
        }
    }
}

/// A perturbed run: every substep's solver starts from the unperturbed run's solution of that
/// substep. A perturbed run is O(eps) away from the unperturbed one, so this saves most of
/// the solver's iterations (relocate on MuJoCo 2.2.2: Newton from 2.2 iterations to 1) and
/// gives the same accelerations to within the solver's tolerance.
struct Perturbed<'a> {
    warmstarts: &'a [f64],
}

impl SubstepHooks for Perturbed<'_> {
    fn before(&mut self, substep: usize, data: &mut Data) {
        let nv = data.sizes().nv;
        data.qacc_warmstart_mut()
            .copy_from_slice(&self.warmstarts[substep * nv..(substep + 1) * nv]);
    }
}

/// Writes `column` into column `col` of a row-major matrix with `ncols` columns.
fn scatter_column(matrix: &mut [f64], ncols: usize, col: usize, column: &[f64]) {
    for (row, v) in column.iter().enumerate() {
        matrix[row * ncols + col] = *v;
    }
}

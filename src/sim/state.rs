//! `State`: the full physical state of a simulation, saved from and restored into a [`Data`].

use super::data::Data;
use super::error::{SimError, SimResult};
use super::model::{Model, Sizes, check_finite, check_len};

/// Everything that determines the future of a simulation under given controls (MuJoCo 2.2.2 has
/// no `mj_getState`, so this is written out): restoring a `State` and replaying the same
/// controls reproduces the trajectory bit for bit.
///
/// Lengths follow the model: `qpos` nq, `qvel` nv, `act` na, `ctrl` nu, `qacc_warmstart` nv,
/// `mocap_pos` 3·nmocap, `mocap_quat` 4·nmocap, `userdata` nuserdata, `qfrc_applied` nv,
/// `xfrc_applied` 6·nbody, `extra` [`Sizes::nextra`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct State {
    /// Simulation time (s).
    pub time: f64,
    /// Generalized coordinates (nq).
    pub qpos: Vec<f64>,
    /// Generalized velocities (nv).
    pub qvel: Vec<f64>,
    /// Actuator activations (na).
    pub act: Vec<f64>,
    /// Controls (nu), as commanded.
    pub ctrl: Vec<f64>,
    /// Constraint solver warm start (nv): without it a replay differs in the last bits.
    pub qacc_warmstart: Vec<f64>,
    /// Mocap body positions (3·nmocap, m).
    pub mocap_pos: Vec<f64>,
    /// Mocap body orientations (4·nmocap, unit quaternions).
    pub mocap_quat: Vec<f64>,
    /// User data (nuserdata).
    pub userdata: Vec<f64>,
    /// Applied generalized forces (nv).
    pub qfrc_applied: Vec<f64>,
    /// Applied Cartesian forces and torques (6·nbody).
    pub xfrc_applied: Vec<f64>,
    /// Engine-specific state beyond the fields above, opaque (MuJoCo 4: history buffers,
    /// equality-constraint activation, plugin and plastic state; empty on MuJoCo 2.2.2).
    pub extra: Vec<f64>,
}

impl State {
    /// The stacked state vector `x = [qpos; qvel; act]` (nq + nv + na values): the state of
    /// fitted linear dynamics and of linear-Gaussian controllers in absolute form (a tangent
    /// state only without free or ball joints, nq = nv).
    pub fn stacked(&self) -> impl Iterator<Item = f64> + '_ {
        self.qpos.iter().chain(&self.qvel).chain(&self.act).copied()
    }

    /// A zero state with the lengths `model` requires (not a valid configuration if the model
    /// has quaternions: take [`Data::state`] of a reset `Data` for that).
    pub fn zeros(model: &Model) -> State {
        let s = model.sizes();
        State {
            time: 0.0,
            qpos: vec![0.0; s.nq],
            qvel: vec![0.0; s.nv],
            act: vec![0.0; s.na],
            ctrl: vec![0.0; s.nu],
            qacc_warmstart: vec![0.0; s.nv],
            mocap_pos: vec![0.0; 3 * s.nmocap],
            mocap_quat: vec![0.0; 4 * s.nmocap],
            userdata: vec![0.0; s.nuserdata],
            qfrc_applied: vec![0.0; s.nv],
            xfrc_applied: vec![0.0; 6 * s.nbody],
            extra: vec![0.0; s.nextra],
        }
    }

    /// Length of [`State::to_flat`] for a model of sizes `s`: 1 (time) + all field lengths.
    pub fn flat_len(s: &Sizes) -> usize {
        1 + s.nq + 3 * s.nv + s.na + s.nu + 7 * s.nmocap + s.nuserdata + 6 * s.nbody + s.nextra
    }

    /// The state as one vector, in field order: time, qpos, qvel, act, ctrl, qacc_warmstart,
    /// mocap_pos, mocap_quat, userdata, qfrc_applied, xfrc_applied, extra (what datasets store
    /// as an episode's initial state).
    pub fn to_flat(&self) -> Vec<f64> {
        let mut out = vec![self.time];
        for part in [
            &self.qpos,
            &self.qvel,
            &self.act,
            &self.ctrl,
            &self.qacc_warmstart,
            &self.mocap_pos,
            &self.mocap_quat,
            &self.userdata,
            &self.qfrc_applied,
            &self.xfrc_applied,
            &self.extra,
        ] {
            out.extend_from_slice(part);
        }
        out
    }

    /// The inverse of [`State::to_flat`] for `model`.
    ///
    /// Errors: [`SimError::Dimension`] if `flat` does not have [`State::flat_len`] values.
    pub fn from_flat(model: &Model, flat: &[f64]) -> SimResult<State> {
        let s = model.sizes();
        if flat.len() != State::flat_len(&s) {
            return Err(SimError::Dimension {
                what: "flat state",
                expected: State::flat_len(&s),
                got: flat.len(),
            });
        }
        let mut state = State::zeros(model);
        state.time = flat[0];
        let mut at = 1;
        for part in [
            &mut state.qpos,
            &mut state.qvel,
            &mut state.act,
            &mut state.ctrl,
            &mut state.qacc_warmstart,
            &mut state.mocap_pos,
            &mut state.mocap_quat,
            &mut state.userdata,
            &mut state.qfrc_applied,
            &mut state.xfrc_applied,
            &mut state.extra,
        ] {
            let n = part.len();
            part.copy_from_slice(&flat[at..at + n]);
            at += n;
        }
        Ok(state)
    }

    /// Makes `self` a copy of `other`, reusing its buffers (no allocation once the lengths
    /// match; `clone_from` of a derived `Clone` would allocate).
    pub fn copy_from(&mut self, other: &State) {
        self.time = other.time;
        copy_into(&mut self.qpos, &other.qpos);
        copy_into(&mut self.qvel, &other.qvel);
        copy_into(&mut self.act, &other.act);
        copy_into(&mut self.ctrl, &other.ctrl);
        copy_into(&mut self.qacc_warmstart, &other.qacc_warmstart);
        copy_into(&mut self.mocap_pos, &other.mocap_pos);
        copy_into(&mut self.mocap_quat, &other.mocap_quat);
        copy_into(&mut self.userdata, &other.userdata);
        copy_into(&mut self.qfrc_applied, &other.qfrc_applied);
        copy_into(&mut self.xfrc_applied, &other.xfrc_applied);
        copy_into(&mut self.extra, &other.extra);
    }

    /// Checks every length against the model sizes. Errors: [`SimError::Dimension`] naming the
    /// first field that does not fit.
    pub fn check_sizes(&self, s: &Sizes) -> SimResult<()> {
        check_len("state.qpos", s.nq, self.qpos.len())?;
        check_len("state.qvel", s.nv, self.qvel.len())?;
        check_len("state.act", s.na, self.act.len())?;
        check_len("state.ctrl", s.nu, self.ctrl.len())?;
        check_len("state.qacc_warmstart", s.nv, self.qacc_warmstart.len())?;
        check_len("state.mocap_pos", 3 * s.nmocap, self.mocap_pos.len())?;
        check_len("state.mocap_quat", 4 * s.nmocap, self.mocap_quat.len())?;
        check_len("state.userdata", s.nuserdata, self.userdata.len())?;
        check_len("state.qfrc_applied", s.nv, self.qfrc_applied.len())?;
        check_len("state.xfrc_applied", 6 * s.nbody, self.xfrc_applied.len())?;
        check_len("state.extra", s.nextra, self.extra.len())
    }

    /// Checks that the dynamic fields are finite. Errors: [`SimError::NonFinite`].
    pub fn check_finite(&self) -> SimResult<()> {
        if !self.time.is_finite() {
            return Err(SimError::NonFinite {
                what: "state.time",
                index: 0,
                value: self.time,
            });
        }
        check_finite("state.qpos", &self.qpos)?;
        check_finite("state.qvel", &self.qvel)?;
        check_finite("state.act", &self.act)?;
        check_finite("state.ctrl", &self.ctrl)?;
        check_finite("state.qacc_warmstart", &self.qacc_warmstart)?;
        check_finite("state.qfrc_applied", &self.qfrc_applied)?;
        check_finite("state.xfrc_applied", &self.xfrc_applied)?;
        check_finite("state.extra", &self.extra)
    }
}

fn copy_into(dst: &mut Vec<f64>, src: &[f64]) {
    dst.clear();
    dst.extend_from_slice(src);
}

impl Data {
    /// The stacked state vector `x = [qpos; qvel; act]` of the current state (as
    /// [`State::stacked`], without saving a state).
    pub fn stacked_state(&self) -> impl Iterator<Item = f64> + '_ {
        self.qpos()
            .iter()
            .chain(self.qvel())
            .chain(self.act())
            .copied()
    }

    /// The full physical state (allocates; see [`Data::save_state`] to reuse a buffer).
    pub fn state(&self) -> State {
        let mut state = State::default();
        self.save_state(&mut state);
        state
    }

    /// Copies the full physical state into `state`, reusing its buffers (no allocation once the
    /// buffers have the model's lengths).
    pub fn save_state(&self, state: &mut State) {
        state.time = self.time();
        copy_into(&mut state.qpos, self.qpos());
        copy_into(&mut state.qvel, self.qvel());
        copy_into(&mut state.act, self.act());
        copy_into(&mut state.ctrl, self.ctrl());
        copy_into(&mut state.qacc_warmstart, self.qacc_warmstart());
        copy_into(&mut state.mocap_pos, self.mocap_pos());
        copy_into(&mut state.mocap_quat, self.mocap_quat());
        copy_into(&mut state.userdata, self.userdata());
        copy_into(&mut state.qfrc_applied, self.qfrc_applied());
        copy_into(&mut state.xfrc_applied, self.xfrc_applied());
        self.save_extra_state(&mut state.extra);
    }

    /// Restores a full physical state. Derived quantities (xpos, contacts, sensors) are not
    /// recomputed: call [`Data::forward`] to read them, or step (a step recomputes everything
    /// from the state, so restore + step reproduces the original step bit for bit).
    ///
    /// Errors: [`SimError::Dimension`] for a state of another model; [`SimError::NonFinite`]
    /// for NaN entries (nothing is written then); [`SimError::NeedsReset`] after an engine
    /// error.
    pub fn restore_state(&mut self, model: &Model, state: &State) -> SimResult<()> {
        self.ensure_restorable(model)?;
        state.check_sizes(self.sizes())?;
        state.check_finite()?;
        self.restore_state_unchecked(state);
        Ok(())
    }

    /// Restores a full physical state and runs the forward dynamics, so that kinematics
    /// (xpos, site_xpos), contacts and sensors are those of the restored state, without changing
    /// the state itself: `mj_forward` overwrites the solver warm start with the new qacc, which
    /// would make the next step differ in the last bits, so the warm start is put back.
    /// Restoring this way and stepping reproduces the original trajectory bit for bit.
    ///
    /// Errors: as [`Data::restore_state`] and [`Data::forward`].
    pub fn restore_state_and_forward(&mut self, model: &Model, state: &State) -> SimResult<()> {
        self.restore_state(model, state)?;
        self.forward(model)?;
        self.qacc_warmstart_mut()
            .copy_from_slice(&state.qacc_warmstart);
        Ok(())
    }

    /// [`Data::restore_state`] without the checks, for hot loops that checked once.
    pub(crate) fn restore_state_unchecked(&mut self, state: &State) {
        self.clear_unstable();
        self.set_time(state.time);
        self.qpos_mut().copy_from_slice(&state.qpos);
        self.qvel_mut().copy_from_slice(&state.qvel);
        self.act_mut().copy_from_slice(&state.act);
        self.ctrl_mut().copy_from_slice(&state.ctrl);
        self.qacc_warmstart_mut()
            .copy_from_slice(&state.qacc_warmstart);
        self.mocap_pos_mut().copy_from_slice(&state.mocap_pos);
        self.mocap_quat_mut().copy_from_slice(&state.mocap_quat);
        self.userdata_mut().copy_from_slice(&state.userdata);
        self.qfrc_applied_mut().copy_from_slice(&state.qfrc_applied);
        self.xfrc_applied_mut().copy_from_slice(&state.xfrc_applied);
        self.restore_extra_state(&state.extra);
    }
}

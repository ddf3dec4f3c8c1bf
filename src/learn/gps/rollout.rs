//! GPS's rollouts on a planning problem: a control law from the stacked state, its controls
//! clamped to the actuator ranges, the planning cost along the way.

use crate::control::cost::Residual;
use crate::control::problem::Problem;
use crate::sim::{Data, SimError, State};

/// The state vector x = [qpos; qvel; act] of a Data.
pub fn state_vector(data: &Data) -> Vec<f64> {
    data.stacked_state().collect()
}

/// A rollout's figures: its planning cost and its final state.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// The planning cost: running cost at every step, the terminal cost at the last state.
    pub cost: f64,
    /// The controls applied (T × nu, clamped to the actuator ranges).
    pub ctrls: Vec<f64>,
    /// The state before each control (T).
    pub states: Vec<State>,
    /// The state after the last control.
    pub final_state: State,
}

/// Rolls out `law(t, x, data)` (x = [qpos; qvel; act] of `data`) on `problem` from its start state, each
/// control clamped to its actuator's range, for the problem's horizon.
///
/// Errors: the simulator's (an unstable state, a NaN control); the law's.
pub fn rollout<R: Residual, RT: Residual, E: From<SimError>>(
    problem: &mut Problem<'_, R, RT>,
    data: &mut Data,
    mut law: impl FnMut(usize, &[f64], &Data) -> Result<Vec<f64>, E>,
) -> Result<Rollout, E> {
    let model = problem.model;
    let ranges = model.ctrl_ranges();
    let mut residual = vec![0.0; problem.running_residual.dim()];
    let mut terminal = vec![0.0; problem.terminal_residual.dim()];
    data.restore_state(model, &problem.initial_state)?;
    let mut out = Rollout {
        cost: 0.0,
        ctrls: Vec::with_capacity(problem.horizon * model.nu()),
        states: Vec::with_capacity(problem.horizon),
        final_state: problem.initial_state.clone(),
    };
    for t in 0..problem.horizon {
        let x = state_vector(data);
        let mut u = law(t, &x, data)?;
        for (j, v) in u.iter_mut().enumerate() {
            if let Some((lo, hi)) = ranges[j] {
                *v = v.clamp(lo, hi);
            }
        }
        data.set_ctrl(&u)?;
        data.forward(model)?;
        problem.running_residual.eval(model, data, &mut residual);
        out.cost += problem.running.value(&residual);
        if t + 1 == problem.horizon {
            problem.terminal_residual.eval(model, data, &mut terminal);
            out.cost += problem.terminal.value(&terminal);
        }
        out.states.push(data.state());
        out.ctrls.extend_from_slice(&u);
        data.control_step(model, &u, problem.substeps)?;
    }
    out.final_state = data.state();
    Ok(out)
}

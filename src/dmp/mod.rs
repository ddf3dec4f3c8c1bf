//! Dynamic movement primitives (Ijspeert et al. 2013) and episodic reinforcement learning over
//! their weights (Peters & Schaal 2008).
//!
//! - [`canonical`], [`basis`]: the phase and the Gaussian kernels over it;
//! - [`discrete`]: discrete DMPs (Ijspeert and Pastor forms), learning from demonstrations
//!   (LWR and ridge), temporal and spatial scaling, goal changes, coupling, phase stopping;
//! - [`rhythmic`]: periodic DMPs;
//! - [`quaternion`]: orientation DMPs on unit quaternions and Cartesian (position +
//!   orientation) DMPs sharing one phase;
//! - [`coupling`]: obstacle avoidance;
//! - [`episodic`]: finite differences, vanilla policy gradients with optimal constant and
//!   time-variant baselines, episodic natural actor-critic, PoWER.

pub mod basis;
pub mod canonical;
pub mod coupling;
pub mod discrete;
pub mod episodic;
pub mod quaternion;
pub mod rhythmic;

/// Errors of the DMP layer.
#[derive(Debug, thiserror::Error)]
pub enum DmpError {
    /// Invalid input: lengths, non-finite values, durations.
    #[error("{0}")]
    Invalid(String),
}

/// Integration scheme of the DMP ODEs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Integrator {
    /// Explicit Euler.
    Euler,
    /// Classical fourth-order Runge–Kutta (default).
    Rk4,
}

/// Velocities and accelerations of sampled positions (steps × dofs) by central differences
/// (one-sided at the ends); with `allow_final_velocity` false the last velocity and
/// acceleration are zero.
pub fn central_differences(
    times: &[f64],
    pos: &[f64],
    dofs: usize,
    allow_final_velocity: bool,
) -> (Vec<f64>, Vec<f64>) {
    let diff = |values: &[f64]| -> Vec<f64> {
        let steps = times.len();
        let mut out = vec![0.0; values.len()];
        for k in 0..steps {
            let (a, b) = if k == 0 {
                (0, 1)
            } else if k + 1 == steps {
                (steps - 2, steps - 1)
            } else {
                (k - 1, k + 1)
            };
            let dt = times[b] - times[a];
            for d in 0..dofs {
                out[k * dofs + d] = (values[b * dofs + d] - values[a * dofs + d]) / dt;
            }
        }
        out
    };
    let mut vel = diff(pos);
    if !allow_final_velocity {
        let last = times.len() - 1;
        vel[last * dofs..].fill(0.0);
    }
    let mut acc = diff(&vel);
    if !allow_final_velocity {
        let last = times.len() - 1;
        acc[last * dofs..].fill(0.0);
    }
    (vel, acc)
}

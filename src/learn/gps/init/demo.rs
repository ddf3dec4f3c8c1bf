//! GPS's initial controller from demonstrations of a stabilizing controller (NIPS 2014 started
//! the walker "from a demonstration with a known stabilizing controller"): receding-horizon
//! iLQG on the true model ([`crate::learn::mpc::MpcPolicy`], warm-started by the task's offline
//! plan, with the noisy-expert wrapper, recorded on the one runner) run `demos` times from the
//! start state with Gaussian noise on the executed controls, then a time-varying linear
//! controller fitted to what MPC asked for.
//!
//! The fit, per time step t (x = [qpos; qvel; act], u the MPC's own control before the noise):
//!
//! ```text
//!   x̄_t, ū_t      the means over the demonstrations at t
//!   δx, δu        each demonstration's deviation from the means at τ, pooled over
//!                 τ ∈ [t − window, t + window] (deviations, so that the trajectory's own
//!                 drift within the window is not read as feedback)
//!   K_t = Σ_ux (Σ_xx + λ I)⁻¹,   λ = ridge · tr(Σ_xx) / dx + 1e-12
//!   k_t = ū_t − K_t x̄_t,        Σ_t = init_var · I
//! ```
//!
//! so that `u = ū_t + K_t (x − x̄_t)` + noise: MPC's mean path with its local feedback. The
//! noise on the executed controls is what excites the deviations the gains are read from; the
//! demonstrations' simulator steps are not counted as GPS samples (they are the
//! demonstration, as the iLQG plan of `init = "plan"` is).

use nalgebra::{DMatrix, DVector};

use super::{LearnError, Sampler, plan_task, task_problem};
use crate::control::lqg_kl::LqgKlError;
use crate::control::mpc::{MpcSettings, planner_for};
use crate::control::planner::PlannerKind;
use crate::control::tvlg::{LinearGaussianController, Shape};
use crate::env::{EpisodeOptions, PolicyError};
use crate::learn::experts::{DemoNoise, NoisyExpert};
use crate::learn::gps::rollout::Clamped;
use crate::learn::mpc::MpcPolicy;
use crate::task::PlanningTask;

/// Demonstrations (per demonstration: the states, steps × dx, and MPC's controls before the
/// noise, steps × du) and how they ended.
#[derive(Debug, Clone)]
pub struct Demonstrations {
    /// State dimension.
    pub dx: usize,
    /// Control dimension.
    pub du: usize,
    /// Time steps.
    pub steps: usize,
    /// The states before each control, one vector of steps × dx per demonstration.
    pub x: Vec<Vec<f64>>,
    /// MPC's controls (clamped to the actuator ranges, before the noise), steps × du each.
    pub u: Vec<Vec<f64>>,
    /// Whether each demonstration ended in the task's success.
    pub success: Vec<bool>,
    /// The planning cost of each (the executed, noisy controls).
    pub cost: Vec<f64>,
}

/// Runs `demos` MPC demonstrations of `task` from its start state on `sampler` (in parallel),
/// Gaussian noise of standard deviation `noise` (control units, white) added to every
/// executed control ([`NoisyExpert`] over MPC's clamped action, which is the label); MPC
/// ([`MpcPolicy`]) is iLQG with the task's iLQG settings, one iteration per control step,
/// warm-started by the task's offline plan (as `<task> mpc` runs it). Seeds: the episodes of a
/// run seeded (seed, Init stream, 100): the noise from each episode's exploration generator.
///
/// Errors: the plan's, the planner's, the simulator's (a demonstration that goes unstable).
pub fn mpc_demonstrations<T: PlanningTask>(
    task: &T,
    sampler: &mut Sampler<T>,
    demos: usize,
    noise: f64,
    seed: u64,
) -> Result<Demonstrations, LearnError> {
    let plan = plan_task(task)?;
    let settings = MpcSettings {
        planner: PlannerKind::Ilqg,
        iterations_per_step: 1,
        warmup_iterations: 0,
        ilqg: task.ilqg_settings(),
        sampling: task.sampling_settings(),
    };
    let problem = task_problem(task)?;
    let sizes = task.model().sizes();
    let (dx, du, steps) = (sizes.nx(), sizes.nu, problem.horizon);
    let ranges = task.model().ctrl_ranges();
    let noise = DemoNoise {
        std: noise,
        correlation: 0.0,
    };
    crate::settings::Validate::validate(&noise).map_err(|e| e.within("gps.init_demo_noise"))?;
    let make = |_| -> Result<_, PolicyError> {
        let planner = planner_for(task_problem(task).map_err(unavailable)?, &settings)?;
        let mpc = MpcPolicy::new(
            planner,
            Some(plan.ctrls.clone()),
            settings.warmup(),
            settings.per_step(),
        );
        NoisyExpert::new(
            Clamped {
                inner: mpc,
                ranges: ranges.clone(),
            },
            noise,
        )
        .map_err(unavailable)
    };
    let run_seed = crate::seeds::derive(seed, crate::seeds::Stream::Init, 100);
    let options = EpisodeOptions::new(demos).recorded();
    let options = if noise.is_active() {
        options.sampled()
    } else {
        options
    };
    let episodes = sampler.run(&problem, run_seed, options, make)?;
    let mut out = Demonstrations {
        dx,
        du,
        steps,
        x: Vec::with_capacity(demos),
        u: Vec::with_capacity(demos),
        success: Vec::with_capacity(demos),
        cost: Vec::with_capacity(demos),
    };
    for (rollout, summary) in episodes {
        let labels = summary.record.map(|r| r.actions).unwrap_or_default();
        out.success.push(task.success(&rollout.final_state));
        out.cost.push(rollout.cost);
        out.x
            .push(rollout.states.iter().flat_map(|s| s.stacked()).collect());
        out.u.push(labels);
    }
    Ok(out)
}

fn unavailable(e: impl std::fmt::Display) -> PolicyError {
    PolicyError::Unavailable(format!("MPC demonstrations: {e}"))
}

/// The controller `u = ū_t + K_t (x − x̄_t)` with covariance `variance`·I fitted to `demos` (the
/// module's equations), deviations pooled over ±`window` steps, ridge `ridge` (relative to
/// the deviations' mean variance).
///
/// Errors: fewer than 2 demonstrations; vectors of the wrong length; a non-finite value.
pub fn fit_controller(
    shape: &Shape,
    demos: &Demonstrations,
    window: usize,
    ridge: f64,
    variance: f64,
) -> Result<LinearGaussianController, LqgKlError> {
    let (dx, du, steps) = (demos.dx, demos.du, demos.steps);
    let n = demos.x.len();
    if n < 2 || demos.u.len() != n {
        return Err(LqgKlError::Dimension(format!(
            "fitting a controller needs at least 2 demonstrations with states and controls \
             ({} and {} given)",
            n,
            demos.u.len()
        )));
    }
    for (x, u) in demos.x.iter().zip(&demos.u) {
        if x.len() != steps * dx || u.len() != steps * du {
            return Err(LqgKlError::Dimension(format!(
                "a demonstration of {} states and {} controls; {steps} × {dx} and {steps} × {du} \
                 expected",
                x.len(),
                u.len()
            )));
        }
        if x.iter().chain(u).any(|v| !v.is_finite()) {
            return Err(LqgKlError::NonFinite(
                "a demonstration's states or controls".into(),
            ));
        }
    }
    let mean_x: Vec<DVector<f64>> = (0..steps)
        .map(|t| {
            DVector::from_fn(dx, |k, _| {
                demos.x.iter().map(|x| x[t * dx + k]).sum::<f64>() / n as f64
            })
        })
        .collect();
    let mean_u: Vec<DVector<f64>> = (0..steps)
        .map(|t| {
            DVector::from_fn(du, |k, _| {
                demos.u.iter().map(|u| u[t * du + k]).sum::<f64>() / n as f64
            })
        })
        .collect();
    if shape.nx() != dx || shape.nu != du {
        return Err(LqgKlError::Dimension(format!(
            "demonstrations over dx {dx} and du {du} for controllers of {} and {}",
            shape.nx(),
            shape.nu
        )));
    }
    let (mut gains, mut biases) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
    for t in 0..steps {
        let lo = t.saturating_sub(window);
        let hi = (t + window).min(steps - 1);
        let mut sxx = DMatrix::<f64>::zeros(dx, dx);
        let mut sux = DMatrix::<f64>::zeros(du, dx);
        let mut count = 0usize;
        for tau in lo..=hi {
            for (x, u) in demos.x.iter().zip(&demos.u) {
                let ddx = DVector::from_fn(dx, |k, _| x[tau * dx + k] - mean_x[tau][k]);
                let ddu = DVector::from_fn(du, |k, _| u[tau * du + k] - mean_u[tau][k]);
                sxx += &ddx * ddx.transpose();
                sux += &ddu * ddx.transpose();
                count += 1;
            }
        }
        sxx /= count as f64;
        sux /= count as f64;
        let lambda = ridge * sxx.trace() / dx as f64 + 1e-12;
        for k in 0..dx {
            sxx[(k, k)] += lambda;
        }
        let chol = sxx
            .clone()
            .cholesky()
            .ok_or(LqgKlError::NotPositiveDefinite {
                what: "the demonstrations' state-deviation covariance",
                step: t,
            })?;
        // K = Σ_ux Σ_xx⁻¹: solve Σ_xx Kᵀ = Σ_xuᵀ (Σ_xx symmetric).
        let gain = chol.solve(&sux.transpose()).transpose();
        biases.push(&mean_u[t] - &gain * &mean_x[t]);
        gains.push(gain);
    }
    LinearGaussianController::affine(
        shape,
        &gains,
        &biases,
        &vec![DMatrix::identity(du, du) * variance; steps],
    )
    .map_err(|e| LqgKlError::Dimension(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Demonstrations of a known time-varying linear law u = K_t x + k_t, states scattered
    /// around a drifting mean: the fit recovers K_t and k_t.
    #[test]
    fn fit_recovers_a_known_linear_law() {
        let (dx, du, steps, n) = (3, 2, 6, 40);
        let gain = |t: usize| {
            DMatrix::from_fn(du, dx, |i, j| {
                0.5 * (i as f64 + 1.0) - 0.3 * j as f64 + 0.01 * t as f64
            })
        };
        let bias = |t: usize| DVector::from_fn(du, |i, _| 0.1 * i as f64 - 0.02 * t as f64);
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let mut demos = Demonstrations {
            dx,
            du,
            steps,
            x: Vec::new(),
            u: Vec::new(),
            success: vec![true; n],
            cost: vec![0.0; n],
        };
        for _ in 0..n {
            let (mut xs, mut us) = (Vec::new(), Vec::new());
            for t in 0..steps {
                let x = DVector::from_fn(dx, |k, _| {
                    t as f64 * (k as f64 + 1.0) + rng.random_range(-1.0..1.0)
                });
                let u = gain(t) * &x + bias(t);
                xs.extend(x.iter());
                us.extend(u.iter());
            }
            demos.x.push(xs);
            demos.u.push(us);
        }
        let shape = Shape::unbounded(dx, du);
        let c = fit_controller(&shape, &demos, 0, 1e-9, 0.1).unwrap();
        for t in 0..steps {
            let k = c.gain_matrix(t);
            assert!((&k - gain(t)).abs().max() < 1e-5, "K_{t}: {k}");
            let b = c.affine_bias(t).unwrap();
            assert!((&b - bias(t)).abs().max() < 1e-4, "k_{t}: {b}");
            assert!((c.covariance(t)[0] - 0.1).abs() < 1e-12);
        }
        // Pooling over a window of a slowly varying law stays close.
        let pooled = fit_controller(&shape, &demos, 1, 1e-9, 0.1).unwrap();
        assert!((&pooled.gain_matrix(3) - gain(3)).abs().max() < 0.02);
    }

    #[test]
    fn fit_refuses_too_few_or_malformed_demonstrations() {
        let demos = Demonstrations {
            dx: 1,
            du: 1,
            steps: 2,
            x: vec![vec![0.0, 1.0]],
            u: vec![vec![0.0, 1.0]],
            success: vec![true],
            cost: vec![0.0],
        };
        assert!(matches!(
            fit_controller(&Shape::unbounded(1, 1), &demos, 0, 1e-3, 1.0),
            Err(LqgKlError::Dimension(_))
        ));
        let mut two = demos.clone();
        two.x.push(vec![0.0]);
        two.u.push(vec![0.0, 1.0]);
        assert!(matches!(
            fit_controller(&Shape::unbounded(1, 1), &two, 0, 1e-3, 1.0),
            Err(LqgKlError::Dimension(_))
        ));
        let mut nan = demos.clone();
        nan.x.push(vec![f64::NAN, 1.0]);
        nan.u.push(vec![0.0, 1.0]);
        let e = fit_controller(&Shape::unbounded(1, 1), &nan, 0, 1e-3, 1.0).unwrap_err();
        assert!(matches!(e, LqgKlError::NonFinite(_)), "{e:?}");
        assert!(e.to_string().contains("demonstration"), "{e}");
    }
}

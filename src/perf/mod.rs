//! Workloads and timers shared by the `bench` and `apprentice` binaries: step throughput
//! (ours against a raw FFI loop), parallel rollout throughput, trajectory linearization.
//!
//! Figures are ratios measured in one run, A/B interleaved in rounds, because these shared
//! machines drift by 10-30 % between minutes.

pub mod batched;
pub mod env;
pub mod expert;
mod figures;
pub mod gps;
pub mod ilqg;
pub mod nn;
pub mod peers;
pub mod pg;
pub mod py;
pub mod qp;
pub mod sim;
pub mod throughput;

pub use figures::{Figures, PerfError};

use std::time::Instant;

use crate::sim::linearize::{
    FdSettings, Linearization, NoResidual, TrajectoryLinearizer, TransitionMatrices, transition_fd,
};
use crate::sim::{Data, Model, RolloutSettings, SimResult, State, raw::raw_step_loop, rollout};

/// The control pattern of MuJoCo's `testspeed`: the centre of each actuator's range plus
/// `scale` × half-range × noise, deterministic in (step, actuator).
pub fn noise_ctrl(
    model: &Model,
    ranges: &[Option<(f64, f64)>],
    step: usize,
    scale: f64,
    ctrl: &mut [f64],
) {
    debug_assert_eq!(ranges.len(), model.nu());
    for (j, c) in ctrl.iter_mut().enumerate() {
        let (mid, half) = match ranges[j] {
            Some((lo, hi)) => (0.5 * (lo + hi), 0.5 * (hi - lo)),
            None => (0.0, 1.0),
        };
        *c = mid + scale * half * crate::seeds::uniform(17, step as u64, j as u64, 0);
    }
}

/// Seconds taken by `f`.
pub fn time<T>(f: impl FnOnce() -> T) -> (f64, T) {
    let start = Instant::now();
    let out = f();
    (start.elapsed().as_secs_f64(), out)
}

/// Step throughput of [`Data::step`] against a raw `mj_step` FFI loop on the same model and
/// controls, interleaved over `rounds` rounds of `steps` steps each (one thread).
#[derive(Debug, Clone, Copy)]
pub struct StepComparison {
    /// Raw FFI loop, steps per second.
    pub raw_steps_per_s: f64,
    /// Our checked `Data::step`, steps per second.
    pub ours_steps_per_s: f64,
}

impl StepComparison {
    /// ours / raw.
    pub fn ratio(&self) -> f64 {
        self.ours_steps_per_s / self.raw_steps_per_s
    }
}

/// Measures [`StepComparison`]. Errors: any engine error of our loop.
pub fn compare_step(model: &Model, steps: usize, rounds: usize) -> SimResult<StepComparison> {
    let ranges = model.ctrl_ranges();
    let mut raw_data = Data::new(model)?;
    let mut our_data = Data::new(model)?;
    let (mut raw_s, mut our_s) = (0.0, 0.0);
    for round in 0..rounds {
        // Alternate which goes first to cancel drift.
        let raw_first = round % 2 == 0;
        for pass in 0..2 {
            if (pass == 0) == raw_first {
                raw_data.reset(model)?;
                let (t, r) = time(|| {
                    raw_step_loop(model, &mut raw_data, steps, |s, ctrl| {
                        noise_ctrl(model, &ranges, s, 0.01, ctrl)
                    })
                });
                r?;
                raw_s += t;
            } else {
                our_data.reset(model)?;
                let (t, r) = time(|| -> SimResult<()> {
                    for s in 0..steps {
                        noise_ctrl(model, &ranges, s, 0.01, our_data.ctrl_mut());
                        our_data.step(model)?;
                    }
                    Ok(())
                });
                r?;
                our_s += t;
            }
        }
    }
    let total = (steps * rounds) as f64;
    Ok(StepComparison {
        raw_steps_per_s: total / raw_s,
        ours_steps_per_s: total / our_s,
    })
}

/// Rollout throughput (physics steps per second) of `rollouts` random-action rollouts of
/// `steps` control steps × `substeps`, in the current rayon pool. Returns (steps/s, failed
/// rollouts).
pub fn rollout_throughput(
    model: &Model,
    rollouts: usize,
    steps: usize,
    substeps: usize,
    seed: u64,
) -> SimResult<(f64, usize)> {
    let data = Data::new(model)?;
    let initial = vec![data.state(); rollouts];
    let ranges = model.ctrl_ranges();
    let law = |r: usize, t: usize, _: &Model, _: &Data, ctrl: &mut [f64]| {
        for (j, c) in ctrl.iter_mut().enumerate() {
            let (lo, hi) = ranges[j].unwrap_or((-1.0, 1.0));
            let z = crate::seeds::uniform(seed, r as u64, t as u64, j as u64);
            *c = 0.5 * (lo + hi) + 0.5 * (hi - lo) * z;
        }
    };
    let settings = RolloutSettings {
        steps,
        substeps,
        record: false,
    };
    let (secs, out) = time(|| rollout(model, &initial, &law, settings));
    let out = out?;
    let failed = out.iter().filter(|r| r.error.is_some()).count();
    let physics_steps: usize = out.iter().map(|r| r.steps_done * substeps).sum();
    Ok((physics_steps as f64 / secs, failed))
}

/// A trajectory of `knots` states under small noisy controls held for `substeps` steps each:
/// the knots to linearize. Returns (states, ctrls as knots × nu).
pub fn noisy_trajectory(
    model: &Model,
    knots: usize,
    substeps: usize,
    warmup_steps: usize,
) -> SimResult<(Vec<State>, Vec<f64>)> {
    let ranges = model.ctrl_ranges();
    let mut data = Data::new(model)?;
    let mut ctrl = vec![0.0; model.nu()];
    for s in 0..warmup_steps {
        noise_ctrl(model, &ranges, s, 0.01, &mut ctrl);
        data.control_step(model, &ctrl, 1)?;
    }
    let mut states = Vec::with_capacity(knots);
    let mut ctrls = Vec::with_capacity(knots * model.nu());
    for t in 0..knots {
        noise_ctrl(model, &ranges, warmup_steps + t, 0.01, &mut ctrl);
        data.set_ctrl(&ctrl)?;
        states.push(data.state());
        ctrls.extend_from_slice(&ctrl);
        data.step_n(model, substeps)?;
    }
    Ok((states, ctrls))
}

/// Seconds for one linearization of the whole trajectory with `linearizer` (after one warm-up
/// call), the best of `repeats`.
pub fn time_trajectory_fd(
    model: &Model,
    linearizer: &mut TrajectoryLinearizer,
    states: &[State],
    ctrls: &[f64],
    repeats: usize,
) -> SimResult<f64> {
    let mut out = vec![Linearization::new(model, 0); states.len()];
    linearizer.linearize(model, states, ctrls, &NoResidual, &mut out)?;
    let mut best = f64::INFINITY;
    for _ in 0..repeats.max(1) {
        let (t, r) = time(|| linearizer.linearize(model, states, ctrls, &NoResidual, &mut out));
        r?;
        best = best.min(t);
    }
    Ok(best)
}

/// Seconds for `mjd_transitionFD` (one-sided, eps 1e-6) at every knot on one thread, the best of
/// `repeats`.
pub fn time_mjd_per_knot(model: &Model, states: &[State], repeats: usize) -> SimResult<f64> {
    let mut data = Data::new(model)?;
    let mut out = TransitionMatrices::new(model, false);
    let mut best = f64::INFINITY;
    for _ in 0..repeats.max(1) {
        let (t, r) = time(|| -> SimResult<()> {
            for state in states {
                data.restore_state(model, state)?;
                transition_fd(model, &mut data, 1e-6, false, &mut out)?;
            }
            Ok(())
        });
        r?;
        best = best.min(t);
    }
    Ok(best)
}

/// Makes a [`TrajectoryLinearizer`] with one worker per thread of the current pool.
pub fn trajectory_linearizer(model: &Model, substeps: usize) -> SimResult<TrajectoryLinearizer> {
    TrajectoryLinearizer::new(
        model,
        FdSettings {
            eps: 1e-6,
            centered: false,
            substeps,
            ..FdSettings::default()
        },
        rayon::current_num_threads(),
    )
}

//! Linearization of a whole trajectory in parallel over knots.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;

use super::{FdSettings, Linearization, Linearizer, Residual};
use crate::sim::error::{SimError, SimResult};
use crate::sim::model::{Model, check_len};
use crate::sim::state::State;

/// Linearizes trajectories of T knots in parallel (rayon, in the current thread pool).
///
/// Holds one [`Linearizer`] (one `Data` and its buffers) per worker, made once: repeated calls,
/// one per iLQG iteration say, allocate nothing. Knots are split into one contiguous chunk per
/// worker. Every knot is computed from its own state alone, so the results are identical
/// whatever the number of workers or threads.
pub struct TrajectoryLinearizer {
    workers: Vec<Linearizer>,
    /// One result slot per worker (reused: no allocation per call).
    results: Vec<SimResult<()>>,
}

impl TrajectoryLinearizer {
    /// Workspaces for `workers` parallel workers (use `rayon::current_num_threads()`).
    /// Errors: as [`Linearizer::new`]; [`SimError::InvalidArgument`] for 0 workers.
    pub fn new(
        model: &Model,
        settings: FdSettings,
        workers: usize,
    ) -> SimResult<TrajectoryLinearizer> {
        if workers == 0 {
            return Err(SimError::InvalidArgument("0 workers".to_string()));
        }
        let results = (0..workers).map(|_| Ok(())).collect();
        let workers = (0..workers)
            .map(|_| Linearizer::new(model, settings))
            .collect::<SimResult<Vec<_>>>()?;
        Ok(TrajectoryLinearizer { workers, results })
    }

    /// Number of workers.
    pub fn workers(&self) -> usize {
        self.workers.len()
    }

    /// Linearizes knot `t` at `states[t]` under `ctrls[t·nu .. (t+1)·nu]` into `out[t]`, for
    /// every t in parallel.
    ///
    /// Errors: [`SimError::Dimension`] if `states`, `ctrls` and `out` disagree on T; the error
    /// of the earliest failing knot otherwise (as [`Linearizer::linearize`]).
    pub fn linearize<R: Residual + ?Sized>(
        &mut self,
        model: &Model,
        states: &[State],
        ctrls: &[f64],
        residual: &R,
        out: &mut [Linearization],
    ) -> SimResult<()> {
        let knots = states.len();
        let nu = model.nu();
        check_len("linearization outputs", knots, out.len())?;
        check_len("ctrls (T·nu)", knots * nu, ctrls.len())?;
        if knots == 0 {
            return Ok(());
        }
        let chunk = knots.div_ceil(self.workers.len());
        self.results.iter_mut().for_each(|r| *r = Ok(()));
        self.workers
            .par_iter_mut()
            .zip(self.results.par_iter_mut())
            .zip(out.par_chunks_mut(chunk))
            .zip(states.par_chunks(chunk))
            .enumerate()
            .for_each(|(c, (((worker, result), outs), states))| {
                for (i, (out, state)) in outs.iter_mut().zip(states).enumerate() {
                    let t = c * chunk + i;
                    let ctrl = if nu == 0 {
                        &[][..]
                    } else {
                        &ctrls[t * nu..(t + 1) * nu]
                    };
                    if let Err(e) = worker.linearize(model, state, ctrl, residual, out) {
                        *result = Err(e);
                        return;
                    }
                }
            });
        // The earliest failing chunk's error (chunks are in knot order).
        self.first_error()
    }

    /// Like [`TrajectoryLinearizer::linearize`], but knots are handed out one at a time from
    /// the last to the first (whichever worker is free takes the next), each output sits
    /// behind its own mutex, and `finished(t)` is called on the worker's thread as soon as
    /// knot t is written (its lock released): a consumer that needs the knots from the end,
    /// like a backward pass, can run while earlier knots are still being computed. The
    /// outputs are the same numbers as `linearize`'s, whatever the threads.
    ///
    /// Errors: as [`TrajectoryLinearizer::linearize`] (the error of a knot that failed;
    /// workers stop taking knots after an error, so `finished` is not called for every knot
    /// then).
    pub fn linearize_from_the_end<R: Residual + ?Sized, F: Fn(usize) + Sync>(
        &mut self,
        model: &Model,
        states: &[State],
        ctrls: &[f64],
        residual: &R,
        out: &[Mutex<Linearization>],
        finished: F,
    ) -> SimResult<()> {
        let knots = states.len();
        let nu = model.nu();
        check_len("linearization outputs", knots, out.len())?;
        check_len("ctrls (T·nu)", knots * nu, ctrls.len())?;
        let taken = AtomicUsize::new(0);
        let failed = AtomicBool::new(false);
        self.results.iter_mut().for_each(|r| *r = Ok(()));
        self.workers
            .par_iter_mut()
            .zip(self.results.par_iter_mut())
            .for_each(|(worker, result)| {
                while !failed.load(Ordering::Relaxed) {
                    let i = taken.fetch_add(1, Ordering::Relaxed);
                    if i >= knots {
                        break;
                    }
                    let t = knots - 1 - i;
                    let ctrl = &ctrls[t * nu..(t + 1) * nu];
                    let outcome = {
                        // Each knot is locked by the one worker that takes it, then by the
                        // consumer after `finished(t)`: never contended.
                        let mut slot = out[t].lock().unwrap_or_else(|e| e.into_inner());
                        worker.linearize(model, &states[t], ctrl, residual, &mut slot)
                    };
                    match outcome {
                        Ok(()) => finished(t),
                        Err(e) => {
                            *result = Err(e);
                            failed.store(true, Ordering::Relaxed);
                            return;
                        }
                    }
                }
            });
        self.first_error()
    }

    /// The first error in worker order, if any.
    fn first_error(&self) -> SimResult<()> {
        match self.results.iter().find_map(|r| r.as_ref().err()) {
            Some(e) => Err(e.clone()),
            None => Ok(()),
        }
    }
}

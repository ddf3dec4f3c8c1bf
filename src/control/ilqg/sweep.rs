//! One iteration's linearization and backward pass: the knots linearized from the end in
//! parallel, each swept as soon as it and every later knot are done.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use super::backward::{Backward, BackwardFailure, Gains, SweepInputs};
use super::{Ilqg, IlqgSettings};
use crate::control::cost::Residual;
use crate::sim::SimResult;
use crate::sim::linearize::Linearization;

impl<R: Residual, RT: Residual> Ilqg<'_, R, RT> {
    /// Linearizes the nominal trajectory (the terminal residual, then the knots from the last
    /// to the first) and runs the first backward pass at the current μ alongside: knot t
    /// enters the sweep as soon as it and every later knot are linearized, on whichever worker
    /// is free (the sweep is sequential and its numbers are those of [`Backward::run`]).
    /// Returns that pass's outcome and its thread-seconds during the finite differences.
    /// Errors: a finite-difference error.
    pub(super) fn linearize_and_backward(
        &mut self,
    ) -> SimResult<(Result<f64, BackwardFailure>, f64)> {
        let p = &mut self.problem;
        let horizon = p.horizon;
        self.terminal_linearizer.residual_jacobian(
            p.model,
            &self.nominal.states[horizon],
            &p.terminal_residual,
            &mut self.terminal_rx,
            &mut self.terminal_r,
        )?;
        for r in &self.ready {
            r.store(false, Ordering::Relaxed);
        }
        let total = self
            .backward
            .begin(&mut p.terminal, &self.terminal_r, &self.terminal_rx);
        let inputs = sweep_inputs(
            &self.nominal.ctrls,
            (&self.lower, &self.upper),
            self.mu,
            &self.settings,
            p.ctrl_constraints.as_ref(),
        );
        let job = Mutex::new(SweepJob {
            backward: &mut self.backward,
            running: &mut p.running,
            out: Gains {
                gains: &mut self.gains,
                feedforward: &mut self.feedforward,
                quu: &mut self.quu,
            },
            remaining: horizon,
            total,
            failure: None,
            seconds: 0.0,
        });
        let (lin, ready) = (&self.lin, &self.ready);
        // Called by a worker that just finished a knot: advance the sweep as far as the
        // finished knots allow, unless another worker is at it (then that one will).
        let advance = || {
            loop {
                let Ok(mut sweep) = job.try_lock() else {
                    return;
                };
                sweep.advance(lin, ready, &inputs);
                let waiting = sweep.waiting_on();
                drop(sweep);
                // A knot that finished while this worker held the sweep: take it too.
                match waiting {
                    Some(t) if ready[t].load(Ordering::Acquire) => continue,
                    _ => return,
                }
            }
        };
        self.linearizer.linearize_from_the_end(
            p.model,
            &self.nominal.states[..horizon],
            &self.nominal.ctrls,
            &p.running_residual,
            lin,
            |t| {
                ready[t].store(true, Ordering::Release);
                advance();
            },
        )?;
        let mut sweep = job.into_inner().unwrap_or_else(|e| e.into_inner());
        let overlapped = sweep.seconds;
        // The knots no worker got to (all are finished now).
        sweep.advance(lin, ready, &inputs);
        let outcome = match sweep.failure {
            Some(failure) => Err(failure),
            None => Ok(sweep.total),
        };
        Ok((outcome, overlapped))
    }

    pub(super) fn backward_pass(&mut self) -> Result<f64, BackwardFailure> {
        let p = &mut self.problem;
        let mut out = Gains {
            gains: &mut self.gains,
            feedforward: &mut self.feedforward,
            quu: &mut self.quu,
        };
        let inputs = sweep_inputs(
            &self.nominal.ctrls,
            (&self.lower, &self.upper),
            self.mu,
            &self.settings,
            p.ctrl_constraints.as_ref(),
        );
        self.backward.run(
            &mut p.running,
            &mut p.terminal,
            &self.terminal_r,
            &self.terminal_rx,
            &self.lin,
            &inputs,
            &mut out,
        )
    }
}

/// What a backward pass reads besides the knots, from the solver's parts (a function, not a
/// method: the callers hold the problem's cost terms mutably at the same time).
fn sweep_inputs<'a>(
    ctrls: &'a [f64],
    (lower, upper): (&'a [f64], &'a [f64]),
    mu: f64,
    settings: &IlqgSettings,
    constraints: Option<&'a crate::control::problem::CtrlConstraints>,
) -> SweepInputs<'a> {
    SweepInputs {
        ctrls,
        lower,
        upper,
        mu,
        kind: settings.regularization,
        constraints,
    }
}

/// The first backward pass of an iteration while the finite differences run: the sweep's
/// state, advanced knot by knot by whichever worker holds it.
struct SweepJob<'a> {
    backward: &'a mut Backward,
    running: &'a mut crate::control::cost::Terms,
    out: Gains<'a>,
    /// Knots not yet swept: the next is `remaining − 1`.
    remaining: usize,
    total: f64,
    failure: Option<BackwardFailure>,
    /// Seconds spent in `advance`.
    seconds: f64,
}

impl SweepJob<'_> {
    /// Sweeps every knot whose linearization (and every later one) is finished.
    fn advance(
        &mut self,
        lin: &[Mutex<Linearization>],
        ready: &[AtomicBool],
        inputs: &SweepInputs<'_>,
    ) {
        let start = Instant::now();
        while let Some(t) = self.waiting_on() {
            if !ready[t].load(Ordering::Acquire) {
                break;
            }
            let l = lin[t].lock().unwrap_or_else(|e| e.into_inner());
            match self
                .backward
                .step(t, self.running, &l, inputs, &mut self.out)
            {
                Ok(cost) => self.total += cost,
                Err(failure) => self.failure = Some(failure),
            }
            self.remaining -= 1;
        }
        self.seconds += start.elapsed().as_secs_f64();
    }

    /// The knot the sweep needs next, if it is not done or failed.
    fn waiting_on(&self) -> Option<usize> {
        (self.failure.is_none() && self.remaining > 0).then(|| self.remaining - 1)
    }
}

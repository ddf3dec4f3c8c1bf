//! The line search: step sizes α rolled out in parallel (MJPC) or Armijo backtracking.

use rayon::prelude::*;

use super::rollout::Policy;
use super::{Ilqg, LineSearch};
use crate::control::cost::Residual;

impl<R: Residual, RT: Residual> Ilqg<'_, R, RT> {
    pub(super) fn set_alphas(&mut self) {
        self.alphas.clear();
        let n = self.rollouts.len();
        let min = self.settings.min_step.clamp(1e-12, 1.0);
        for i in 0..n {
            let f = if n > 1 {
                i as f64 / (n - 1) as f64
            } else {
                0.0
            };
            self.alphas.push(min.powf(f));
        }
    }

    /// Rolls out rollout `i` with step `alpha`; `open_loop` ignores the gains.
    pub(super) fn roll(&mut self, i: usize, alpha: f64, open_loop: bool) {
        let p = &self.problem;
        let zero_gains;
        let gains: &[f64] = if open_loop {
            zero_gains = vec![0.0; self.gains.len()];
            &zero_gains
        } else {
            &self.gains
        };
        let policy = Policy {
            nominal: &self.nominal,
            gains,
            feedforward: &self.feedforward,
            alpha,
            lower: &self.lower,
            upper: &self.upper,
            constraints: p.ctrl_constraints.as_ref(),
        };
        self.rollouts[i].run(p, &policy);
    }

    /// Line search: returns (index of the chosen rollout, step) or None.
    pub(super) fn line_search(&mut self) -> Option<(usize, f64)> {
        let cost = self.nominal.cost;
        match self.settings.line_search {
            LineSearch::Parallel { .. } => {
                let p = &self.problem;
                let policy_parts = (&self.nominal, &self.gains, &self.feedforward);
                let (lower, upper) = (&self.lower, &self.upper);
                self.rollouts
                    .par_iter_mut()
                    .zip(self.alphas.par_iter())
                    .for_each(|(r, &alpha)| {
                        let policy = Policy {
                            nominal: policy_parts.0,
                            gains: policy_parts.1,
                            feedforward: policy_parts.2,
                            alpha,
                            lower,
                            upper,
                            constraints: p.ctrl_constraints.as_ref(),
                        };
                        r.run(p, &policy);
                    });
                let mut best: Option<(usize, f64)> = None;
                for (i, r) in self.rollouts.iter().enumerate() {
                    let c = r.trajectory.cost;
                    if c < cost && best.is_none_or(|(_, b)| c < b) {
                        best = Some((i, c));
                    }
                }
                best.map(|(i, _)| (i, self.alphas[i]))
            }
            LineSearch::Armijo { factor, armijo } => {
                let mut alpha = 1.0;
                while alpha >= self.settings.min_step {
                    self.roll(0, alpha, false);
                    let new = self.rollouts[0].trajectory.cost;
                    let expected =
                        -(alpha * self.backward.dv[0] + alpha * alpha * self.backward.dv[1]);
                    let actual = cost - new;
                    if actual > 0.0 && (expected <= 0.0 || actual >= armijo * expected) {
                        return Some((0, alpha));
                    }
                    alpha *= factor;
                }
                None
            }
        }
    }
}

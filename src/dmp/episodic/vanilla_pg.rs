//! Vanilla policy gradients over an episodic batch (Peters & Schaal 2008 §3.2): episodic
//! REINFORCE with the optimal constant baseline per parameter, and the policy-gradient-theorem
//! form (each reward credited to earlier actions) with the optimal time-variant baseline.

use super::Batch;

/// Vanilla PG with the optimal constant baseline per parameter.
pub fn vpg_gradient(batch: &Batch, params: usize) -> Vec<f64> {
    let psi = batch.episode_scores(params);
    let ret = batch.returns();
    let m = batch.len() as f64;
    (0..params)
        .map(|h| {
            let (mut num, mut den) = (0.0, 0.0);
            for (p, r) in psi.iter().zip(&ret) {
                num += p[h] * p[h] * r;
                den += p[h] * p[h];
            }
            let b = if den > 0.0 { num / den } else { 0.0 };
            psi.iter()
                .zip(&ret)
                .map(|(p, r)| p[h] * (r - b))
                .sum::<f64>()
                / m
        })
        .collect()
}

/// Vanilla PG in the policy-gradient-theorem form with the optimal time-variant baseline.
pub fn vpg_tv_gradient(batch: &Batch, params: usize) -> Vec<f64> {
    let h_steps = batch.rewards.first().map_or(0, Vec::len);
    let m = batch.len() as f64;
    let mut grad = vec![0.0; params];
    // Cumulative scores Ψ_{k} per rollout.
    let cumulative: Vec<Vec<f64>> = batch
        .scores
        .iter()
        .map(|s| {
            let mut c = s.clone();
            for t in 1..h_steps {
                for p in 0..params {
                    c[t * params + p] += c[(t - 1) * params + p];
                }
            }
            c
        })
        .collect();
    for k in 0..h_steps {
        for p in 0..params {
            let (mut num, mut den) = (0.0, 0.0);
            for (c, r) in cumulative.iter().zip(&batch.rewards) {
                let psi = c[k * params + p];
                num += psi * psi * r[k];
                den += psi * psi;
            }
            let b = if den > 0.0 { num / den } else { 0.0 };
            grad[p] += cumulative
                .iter()
                .zip(&batch.rewards)
                .map(|(c, r)| c[k * params + p] * (r[k] - b))
                .sum::<f64>()
                / m;
        }
    }
    grad
}

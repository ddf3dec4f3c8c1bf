//! The batch sums of the policy-gradient updates, data-parallel over fixed-size chunks of
//! rows: every chunk writes its own partial sum and the partials are added in chunk order, so
//! the numbers depend on the batch, never on the thread count.

use rayon::prelude::*;

use crate::nn::{GaussianPolicy, PolicyWorkspace};

/// Rows per chunk.
pub const CHUNK_ROWS: usize = 512;

/// `Σ_chunks f(rows, ws, partial)` into a zeroed vector of `len`, with a fresh partial per
/// chunk; returns the sum and the sum of `f`'s scalar results.
pub fn chunked_sum<F>(rows: usize, len: usize, f: F) -> (Vec<f32>, f64)
where
    F: Fn(std::ops::Range<usize>, &mut PolicyWorkspace<f32>, &mut [f32]) -> f64 + Sync,
{
    let chunks: Vec<std::ops::Range<usize>> = (0..rows.div_ceil(CHUNK_ROWS))
        .map(|c| c * CHUNK_ROWS..((c + 1) * CHUNK_ROWS).min(rows))
        .collect();
    let partials: Vec<(Vec<f32>, f64)> = chunks
        .into_par_iter()
        .map_init(PolicyWorkspace::default, |ws, r| {
            let mut out = vec![0.0f32; len];
            let s = f(r, ws, &mut out);
            (out, s)
        })
        .collect();
    let mut total = vec![0.0f32; len];
    let mut scalar = 0.0;
    for (p, s) in partials {
        for (t, v) in total.iter_mut().zip(&p) {
            *t += v;
        }
        scalar += s;
    }
    (total, scalar)
}

/// `(1/scale_rows) Σ_b w_b ∇ log π(a_b | s_b)` over the batch; returns it and the weighted
/// log-likelihood sum (same scale).
pub fn score_gradient(
    policy: &GaussianPolicy<f32>,
    obs_normalized: &[f32],
    actions: &[f32],
    weights: &[f64],
    scale: f64,
) -> (Vec<f32>, f64) {
    let (od, ad) = (policy.obs_dim(), policy.act_dim());
    chunked_sum(weights.len(), policy.num_params(), |r, ws, out| {
        policy.weighted_log_prob_grad(
            &obs_normalized[r.start * od..r.end * od],
            &actions[r.start * ad..r.end * ad],
            &weights[r.clone()],
            r.len(),
            scale,
            ws,
            out,
        )
    })
}

/// The Fisher-vector product `F v + damping v` averaged over the batch's rows (the mean part
/// in chunks, then the log σ block `2 v` and the damping).
pub fn fisher_vector_product(
    policy: &GaussianPolicy<f32>,
    obs_normalized: &[f32],
    v: &[f32],
    damping: f64,
    out: &mut [f32],
) {
    let od = policy.obs_dim();
    let rows = obs_normalized.len() / od;
    let (sum, _) = chunked_sum(rows, policy.num_params(), |r, ws, part| {
        policy.fisher_mean_part(
            &obs_normalized[r.start * od..r.end * od],
            r.len(),
            v,
            1.0 / rows as f64,
            ws,
            part,
        );
        0.0
    });
    out.copy_from_slice(&sum);
    let n_net = policy.mlp().num_params();
    for j in n_net..out.len() {
        out[j] = 2.0 * v[j];
    }
    let d = damping as f32;
    for (o, vi) in out.iter_mut().zip(v) {
        *o += d * vi;
    }
}

/// Log-likelihoods of every row under `policy`.
pub fn log_probs(
    policy: &GaussianPolicy<f32>,
    obs_normalized: &[f32],
    actions: &[f32],
) -> Vec<f64> {
    let (od, ad) = (policy.obs_dim(), policy.act_dim());
    let rows = obs_normalized.len() / od;
    let chunks: Vec<std::ops::Range<usize>> = (0..rows.div_ceil(CHUNK_ROWS))
        .map(|c| c * CHUNK_ROWS..((c + 1) * CHUNK_ROWS).min(rows))
        .collect();
    let parts: Vec<Vec<f64>> = chunks
        .into_par_iter()
        .map_init(PolicyWorkspace::default, |ws, r| {
            let mut out = vec![0.0; r.len()];
            policy.log_probs(
                &obs_normalized[r.start * od..r.end * od],
                &actions[r.start * ad..r.end * ad],
                r.len(),
                ws,
                &mut out,
            );
            out
        })
        .collect();
    parts.concat()
}

/// Mean actions of every row (rows × act_dim).
pub fn means(policy: &GaussianPolicy<f32>, obs_normalized: &[f32]) -> Vec<f32> {
    let od = policy.obs_dim();
    let rows = obs_normalized.len() / od;
    let chunks: Vec<std::ops::Range<usize>> = (0..rows.div_ceil(CHUNK_ROWS))
        .map(|c| c * CHUNK_ROWS..((c + 1) * CHUNK_ROWS).min(rows))
        .collect();
    let parts: Vec<Vec<f32>> = chunks
        .into_par_iter()
        .map_init(PolicyWorkspace::default, |ws, r| {
            policy
                .mean_normalized(&obs_normalized[r.start * od..r.end * od], r.len(), ws)
                .to_vec()
        })
        .collect();
    parts.concat()
}

/// The mean KL divergence `KL(old ‖ new)` over the rows, for diagonal Gaussians summed over
/// action dimensions: `[(μ_o − μ_n)² + σ_o² − σ_n²] / (2σ_n²) + log σ_n − log σ_o`.
pub fn mean_kl(
    old: &GaussianPolicy<f32>,
    new: &GaussianPolicy<f32>,
    obs_normalized: &[f32],
) -> f64 {
    let ad = old.act_dim();
    let (mo, mn) = (means(old, obs_normalized), means(new, obs_normalized));
    let lo: Vec<f64> = old.log_std().iter().map(|l| *l as f64).collect();
    let ln: Vec<f64> = new.log_std().iter().map(|l| *l as f64).collect();
    let rows = mo.len() / ad.max(1);
    let mut total = 0.0;
    for (a, b) in mo.chunks_exact(ad).zip(mn.chunks_exact(ad)) {
        for j in 0..ad {
            let (vo, vn) = ((2.0 * lo[j]).exp(), (2.0 * ln[j]).exp());
            let d = a[j] as f64 - b[j] as f64;
            total += (d * d + vo - vn) / (2.0 * vn) + ln[j] - lo[j];
        }
    }
    total / rows.max(1) as f64
}

/// Entropy of the policy's Gaussian (nats; state-independent: `Σ_j log σ_j + ½ log 2πe`).
pub fn entropy(policy: &GaussianPolicy<f32>) -> f64 {
    let c = 0.5 * (2.0 * std::f64::consts::PI * std::f64::consts::E).ln();
    policy.log_std().iter().map(|l| *l as f64 + c).sum()
}

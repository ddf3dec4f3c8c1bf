//! Episodic natural actor-critic (Peters & Schaal 2008 §3.3): the natural gradient w from the
//! regression `[ψ_j 1] [w; J] ≈ R_j` of the returns on the episodes' summed scores.

use super::Batch;
use crate::dmp::DmpError;

/// eNAC with an offset: least squares `[ψ_j 1] [w; J] ≈ R_j` (ridge `ridge × trace/n` on the
/// w block). Returns `(w, J)`.
///
/// Errors: [`DmpError::Invalid`] if the regression is singular.
pub fn enac_gradient(
    batch: &Batch,
    params: usize,
    ridge: f64,
) -> Result<(Vec<f64>, f64), DmpError> {
    let psi = batch.episode_scores(params);
    regression_with_offset(&psi, &batch.returns(), ridge)
        .ok_or_else(|| DmpError::Invalid("eNAC regression is singular (too few rollouts?)".into()))
}

/// Least squares `[x_j 1] [w; c] ≈ y_j` with ridge `ridge × trace / n` on the w block (the
/// regression of eNAC and of FD). Returns `(w, c)`, or None if the system is singular.
pub(super) fn regression_with_offset(
    rows: &[Vec<f64>],
    targets: &[f64],
    ridge: f64,
) -> Option<(Vec<f64>, f64)> {
    let n = rows.first().map_or(0, Vec::len);
    let k = n + 1;
    let mut ata = nalgebra::DMatrix::<f64>::zeros(k, k);
    let mut atb = nalgebra::DVector::<f64>::zeros(k);
    for (x, y) in rows.iter().zip(targets) {
        let row: Vec<f64> = x.iter().copied().chain(std::iter::once(1.0)).collect();
        for a in 0..k {
            atb[a] += row[a] * y;
            for b in 0..k {
                ata[(a, b)] += row[a] * row[b];
            }
        }
    }
    let trace: f64 = (0..n).map(|i| ata[(i, i)]).sum::<f64>() / n.max(1) as f64;
    for i in 0..n {
        ata[(i, i)] += ridge * trace;
    }
    let sol = ata.lu().solve(&atb)?;
    Some((sol.as_slice()[..n].to_vec(), sol[n]))
}

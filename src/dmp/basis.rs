//! Gaussian basis functions over the phase: centres uniform in time mapped through the
//! canonical system (equal spacing in phase would bunch them at the start), widths from a
//! neighbour overlap or Schaal's rule.

use super::canonical::CanonicalSystem;

/// How the basis widths are chosen.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Widths {
    /// Each kernel has height `overlap` at the next centre: `h_i = −ln(overlap) / (c_{i+1} − c_i)²`
    /// (default 0.8).
    Overlap(f64),
    /// Schaal's `dcp.m`: `ψ = exp(−½ D (x − c)²)`, `D_i = 1 / (0.55 (c_{i+1} − c_i))²`.
    Schaal,
}

/// A set of Gaussian kernels `ψ_i(x) = exp(−h_i (x − c_i)²)` on the phase.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BasisSet {
    /// Centres in phase.
    pub centers: Vec<f64>,
    /// Inverse widths h_i.
    pub widths: Vec<f64>,
}

impl BasisSet {
    /// `n` kernels for a movement of duration `tau` under `canonical` (at least 1).
    pub fn new(n: usize, canonical: CanonicalSystem, widths: Widths) -> BasisSet {
        let n = n.max(1);
        let tau = 1.0;
        let centers: Vec<f64> = (0..n)
            .map(|i| {
                let t = if n == 1 {
                    0.0
                } else {
                    tau * i as f64 / (n - 1) as f64
                };
                canonical.phase(t, tau)
            })
            .collect();
        let mut h = Vec::with_capacity(n);
        for i in 0..n {
            let d = if n == 1 {
                1.0
            } else if i + 1 < n {
                (centers[i + 1] - centers[i]).abs()
            } else {
                (centers[i] - centers[i - 1]).abs()
            }
            .max(1e-6);
            h.push(match widths {
                Widths::Overlap(o) => -o.clamp(1e-6, 1.0 - 1e-9).ln() / (d * d),
                Widths::Schaal => 0.5 / (0.55 * d).powi(2),
            });
        }
        BasisSet { centers, widths: h }
    }

    /// Number of kernels.
    pub fn len(&self) -> usize {
        self.centers.len()
    }
    /// Whether there are no kernels.
    pub fn is_empty(&self) -> bool {
        self.centers.is_empty()
    }

    /// The normalized activations `ψ_i(x) / Σ_j ψ_j(x)` written to `out` (len n).
    pub fn normalized(&self, x: f64, out: &mut [f64]) {
        let mut sum = 0.0;
        for ((o, c), h) in out.iter_mut().zip(&self.centers).zip(&self.widths) {
            *o = (-h * (x - c) * (x - c)).exp();
            sum += *o;
        }
        let sum = sum.max(1e-300);
        out.iter_mut().for_each(|o| *o /= sum);
    }
}

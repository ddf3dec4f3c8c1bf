//! [`smooth_noise`]: time-correlated exploration noise.

/// Smooths white noise along time in place (GPS's time-correlated exploration): each of the
/// `width` columns of the `steps × width` row-major array is convolved with a Gaussian of
/// standard deviation `sigma` steps (truncated at 4σ, edges clamped) and rescaled so that each
/// sample keeps unit variance. `sigma <= 0` leaves the noise white.
pub fn smooth_noise(noise: &mut [f64], steps: usize, width: usize, sigma: f64) {
    if sigma <= 0.0 || steps == 0 || noise.len() != steps * width {
        return;
    }
    let radius = (4.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-radius..=radius)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let norm = kernel.iter().map(|w| w * w).sum::<f64>().sqrt();
    let mut column = vec![0.0; steps];
    for j in 0..width {
        for t in 0..steps {
            column[t] = noise[t * width + j];
        }
        for t in 0..steps {
            let mut s = 0.0;
            for (i, w) in kernel.iter().enumerate() {
                let tt = (t as isize + i as isize - radius).clamp(0, steps as isize - 1) as usize;
                s += w * column[tt];
            }
            noise[t * width + j] = s / norm;
        }
    }
}

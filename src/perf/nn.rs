//! Workloads of `bench nn`: behaviour-cloning throughput and single-observation inference of
//! the 39 → 64 → 64 → 30 tanh Gaussian policy, on the same synthetic data as the PyTorch peer
//! (../shared/peers/torch_bc_train.py): 39-dimensional standard-normal observations, actions
//! `tanh(obs · W) + 0.05 ε` with `W ~ N(0, 1/39)`, MSE, Adam 1e-3, log σ initialized at −1.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::nn::{
    Activation, AdamSettings, BcLoss, BcTrainer, GaussianPolicy, NnError, PolicyWorkspace,
};

/// Observation and action dimensions of the benchmark policy (relocate-sized).
pub const OBS_DIM: usize = 39;
/// Action dimension of the benchmark policy.
pub const ACT_DIM: usize = 30;

fn policy(rng: &mut ChaCha8Rng) -> Result<GaussianPolicy<f32>, NnError> {
    GaussianPolicy::new(OBS_DIM, ACT_DIM, &[64, 64], Activation::Tanh, -1.0, rng)
}

/// The synthetic data set: `samples` rows of observations and actions (f32, row-major).
pub fn synthetic_data(samples: usize, seed: u64) -> (Vec<f32>, Vec<f32>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut normal = || -> f32 { StandardNormal.sample(&mut rng) };
    let w: Vec<f32> = (0..OBS_DIM * ACT_DIM)
        .map(|_| normal() / (OBS_DIM as f32).sqrt())
        .collect();
    let obs: Vec<f32> = (0..samples * OBS_DIM).map(|_| normal()).collect();
    let mut act = vec![0.0f32; samples * ACT_DIM];
    for (a, o) in act.chunks_exact_mut(ACT_DIM).zip(obs.chunks_exact(OBS_DIM)) {
        for (j, aj) in a.iter_mut().enumerate() {
            let z: f32 = (0..OBS_DIM).map(|i| o[i] * w[i * ACT_DIM + j]).sum();
            *aj = z.tanh() + 0.05 * normal();
        }
    }
    (obs, act)
}

/// Behaviour-cloning throughput (samples per second) at minibatch `batch` on the current
/// rayon pool: one untimed warm-up epoch, then `epochs` timed epochs over the data.
///
/// Errors: [`NnError`] from training (not expected on this data).
pub fn bc_samples_per_second(
    obs: &[f32],
    act: &[f32],
    batch: usize,
    epochs: usize,
) -> Result<f64, NnError> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut policy = policy(&mut rng)?;
    let mut trainer = BcTrainer::new(&policy, BcLoss::Mse, AdamSettings::default())?;
    let first = trainer.epoch(&mut policy, obs, act, batch, &mut rng)?;
    let start = std::time::Instant::now();
    let mut last = first;
    for _ in 0..epochs {
        last = trainer.epoch(&mut policy, obs, act, batch, &mut rng)?;
    }
    let seconds = start.elapsed().as_secs_f64();
    if last.is_nan() || last >= first + 1e-3 {
        return Err(NnError::NotFinite("benchmark loss did not decrease"));
    }
    Ok((epochs * act.len() / ACT_DIM) as f64 / seconds)
}

/// Microseconds per deterministic action for one `f64` observation (normalization, forward,
/// conversion back to `f64`, as a rollout loop pays it), over `calls` calls after 500 warm-up
/// calls.
///
/// Errors: [`NnError`] (not expected).
pub fn inference_us(calls: usize) -> Result<f64, NnError> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let policy = policy(&mut rng)?;
    let mut ws = PolicyWorkspace::default();
    let obs: Vec<f64> = (0..OBS_DIM)
        .map(|_| StandardNormal.sample(&mut rng))
        .collect();
    let mut action = vec![0.0; ACT_DIM];
    for _ in 0..500 {
        policy.act(&obs, &mut action, &mut ws)?;
    }
    let start = std::time::Instant::now();
    for _ in 0..calls {
        policy.act(std::hint::black_box(&obs), &mut action, &mut ws)?;
        std::hint::black_box(&action);
    }
    Ok(start.elapsed().as_secs_f64() * 1e6 / calls as f64)
}

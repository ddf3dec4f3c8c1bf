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

/// Options of `bench nn`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Samples in the synthetic training set.
    #[arg(long, default_value_t = 100_000)]
    pub samples: usize,
    /// Timed epochs per configuration (after one warm-up epoch).
    #[arg(long, default_value_t = 3)]
    pub epochs: usize,
    /// Timed epochs of the PyTorch peer.
    #[arg(long, default_value_t = 4)]
    pub torch_epochs: usize,
    /// Interleaved rounds: ours then the peer's at every configuration, the best of each
    /// compared.
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Single-observation inferences timed per round.
    #[arg(long, default_value_t = 200_000)]
    pub inferences: usize,
    /// The peers (their Python, their scripts).
    #[command(flatten)]
    pub peers: super::peers::PeerArgs,
}

/// Runs `bench nn`: in every round, for batch 64 and 1024 on one and two threads, our
/// behaviour-cloning throughput then PyTorch's (torch_bc_train.py), and our single-observation
/// inference then PyTorch's (torch_infer.py); each figure is the median over the rounds of that
/// round's ratio (`bc_b64_vs_torch`, `bc_b1024_vs_torch`: ours over PyTorch, each at its faster
/// thread setting; `infer_vs_torch`: PyTorch's latency over ours), the per-round ratios printed
/// beside it.
///
/// Errors: the network's; a peer that fails mid-run (after it ran once) is an error, a peer
/// that is not set up a note.
pub fn run(args: &Args) -> Result<crate::perf::Figures, crate::perf::PerfError> {
    use crate::perf::peers::{self, PeerRounds};
    use std::collections::BTreeMap;
    let mut out = crate::perf::Figures::new();
    let (obs, act) = synthetic_data(args.samples, 1);
    let python = peers::python(args.peers.python.as_ref());
    let torch =
        peers::imports(&python, "torch") && args.peers.dir.join("torch_bc_train.py").is_file();
    let pools = [
        rayon::ThreadPoolBuilder::new().num_threads(1).build()?,
        rayon::ThreadPoolBuilder::new().num_threads(2).build()?,
    ];
    let mut ours: BTreeMap<(usize, usize), f64> = BTreeMap::new();
    let mut ours_rounds: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    let mut infer_rounds = Vec::new();
    let mut theirs: BTreeMap<(usize, usize), PeerRounds> = BTreeMap::new();
    let (mut infer, mut torch_infer) = (f64::INFINITY, BTreeMap::<usize, PeerRounds>::new());
    let (n, e) = (args.samples.to_string(), args.torch_epochs.to_string());
    let setup = "bash ../shared/peers/setup.sh torch";
    for _ in 0..args.rounds.max(1) {
        for batch in [64usize, 1024] {
            for (k, threads) in [1usize, 2].into_iter().enumerate() {
                let rate =
                    pools[k].install(|| bc_samples_per_second(&obs, &act, batch, args.epochs))?;
                let best = ours.entry((batch, threads)).or_insert(0.0);
                *best = best.max(rate);
                ours_rounds.entry((batch, threads)).or_default().push(rate);
                if torch {
                    let (b, t) = (batch.to_string(), threads.to_string());
                    let peer = peers::run(
                        &python,
                        &args.peers.dir.join("torch_bc_train.py"),
                        &[
                            "--batch",
                            &b,
                            "--threads",
                            &t,
                            "--epochs",
                            &e,
                            "--nsamples",
                            &n,
                        ],
                    );
                    theirs
                        .entry((batch, threads))
                        .or_default()
                        .record(peer, setup);
                }
            }
        }
        let us = inference_us(args.inferences)?;
        infer_rounds.push(us);
        infer = infer.min(us);
        if torch {
            for threads in [1usize, 2] {
                let peer = peers::run(
                    &python,
                    &args.peers.dir.join("torch_infer.py"),
                    &["--threads", &threads.to_string(), "--mode", "numpy"],
                );
                torch_infer.entry(threads).or_default().record(peer, setup);
            }
        }
    }
    for ((batch, threads), rate) in &ours {
        out.line(format!("bc_b{batch}_t{threads}_samples_per_s: {rate:.0}"));
    }
    out.line(format!("infer_us: {infer:.3}"));
    if !torch {
        out.line(format!("# PyTorch peer not set up ({setup}): no ratios"));
        return Ok(out);
    }
    if let Some(note) = theirs
        .values()
        .chain(torch_infer.values())
        .find_map(|r| r.note.clone())
    {
        out.line(format!("bc_vs_torch: {note}"));
        return Ok(out);
    }
    // Each figure is the median over rounds of that round's ratio (ours and the peer's run
    // side by side), each side at its faster thread count.
    let rounds = infer_rounds.len();
    for batch in [64usize, 1024] {
        for threads in [1usize, 2] {
            let rate = theirs[&(batch, threads)].max().unwrap_or(0.0);
            out.line(format!(
                "torch_bc_b{batch}_t{threads}_samples_per_s: {rate:.0}"
            ));
        }
        let ratios: Vec<f64> = (0..rounds)
            .map(|r| {
                let best = |m: &dyn Fn(usize) -> f64| m(1).max(m(2));
                best(&|t| ours_rounds[&(batch, t)][r]) / best(&|t| theirs[&(batch, t)].values[r])
            })
            .collect();
        out.line(format!(
            "bc_b{batch}_vs_torch_rounds: {}",
            peers::joined(&ratios)
        ));
        out.line(format!(
            "bc_b{batch}_vs_torch: {:.2}",
            peers::median(&ratios)
        ));
    }
    for threads in [1usize, 2] {
        let us = torch_infer[&threads].min().unwrap_or(f64::INFINITY);
        out.line(format!("torch_infer_t{threads}_us: {us:.1}"));
    }
    let ratios: Vec<f64> = (0..rounds)
        .map(|r| torch_infer[&1].values[r].min(torch_infer[&2].values[r]) / infer_rounds[r])
        .collect();
    out.line(format!("infer_vs_torch_rounds: {}", peers::joined(&ratios)));
    out.line(format!("infer_vs_torch: {:.1}", peers::median(&ratios)));
    Ok(out)
}

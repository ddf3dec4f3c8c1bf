//! Open a dataset and a checkpoint: writes a tiny behaviour-cloning dataset and a policy into a
//! temporary directory, reads both back and checks that the policy acts the same after the
//! round trip. (Python opens the same files with `np.load` and
//! `safetensors.numpy.load_file`; see docs/formats.md.)
//!
//! `cargo run --release --example open_files`
use apprentice::io::checkpoint::{load_policy, save_policy};
use apprentice::io::dataset::{Dataset, EpisodeRecord};
use apprentice::learn::bc::{BcSettings, fit};
use apprentice::nn::PolicyWorkspace;
use apprentice::seeds::{self, Stream};

fn main() -> anyhow::Result<()> {
    let dir = std::env::temp_dir().join(format!("apprentice-open-files-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    // A dataset of two episodes: obs (2) → action (1) = obs[0] − obs[1].
    let mut data = Dataset::new(2, 1, 0, serde_json::json!({"task": "toy"}));
    for e in 0..2 {
        let obs: Vec<f64> = (0..20).map(|i| ((i + 7 * e) as f64 * 0.37).sin()).collect();
        let actions = obs.chunks(2).map(|o| o[0] - o[1]).collect();
        data.push(EpisodeRecord {
            observations: obs,
            actions,
            rewards: vec![0.0; 10],
            terminated: false,
            initial_state: Vec::new(),
            condition: 0,
            success: true,
        })?;
    }
    let path = dir.join("toy.npz");
    data.save(&path)?;
    let loaded = Dataset::load(&path)?;
    println!(
        "dataset: {} episodes, {} steps",
        loaded.episodes().len(),
        loaded.steps()
    );
    anyhow::ensure!(
        loaded.episodes() == data.episodes(),
        "the dataset round-trips"
    );

    let (obs, act) = loaded.flat();
    let settings = BcSettings {
        hidden: vec![16],
        epochs: 400,
        ..BcSettings::default()
    };
    let (policy, losses) = fit(
        &obs,
        &act,
        2,
        1,
        &settings,
        &mut seeds::rng(0, Stream::Init, 0),
    )?;
    println!(
        "bc_final_loss: {:.5}",
        losses.last().copied().unwrap_or(f64::NAN)
    );
    let ckpt = dir.join("policy.safetensors");
    save_policy(
        &ckpt,
        &policy,
        Some("toy"),
        serde_json::json!({"algorithm": "bc"}),
    )?;
    let (back, meta) = load_policy(&ckpt)?;
    let (mut a, mut b) = ([0.0], [0.0]);
    let mut ws = PolicyWorkspace::default();
    policy.act(&[0.3, -0.2], &mut a, &mut ws)?;
    back.act(&[0.3, -0.2], &mut b, &mut ws)?;
    println!(
        "checkpoint: {} → {:?}, act(0.3, −0.2) = {:.4}",
        ckpt.display(),
        meta.task,
        b[0]
    );
    anyhow::ensure!(a == b, "the checkpoint acts the same");
    std::fs::remove_dir_all(&dir)?;
    Ok(())
}

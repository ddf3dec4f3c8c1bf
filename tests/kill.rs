//! Kill tests (slow, `#[ignore]`): a learning command killed with SIGKILL at random moments,
//! rerun on the same `--out` after each kill until it finishes, must end with the numbers of
//! an uninterrupted run: the same metrics (timings aside), summary and final weights.
//!
//! `cargo test --release --test kill -- --ignored --nocapture --test-threads 1` (about 5 minutes on 2 cores).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("apprentice-kill-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn command(bin: &str, args: &[&str], out: &Path) -> Command {
    let mut c = Command::new(bin);
    c.args(args)
        .arg("--out")
        .arg(out)
        .arg("--threads")
        .arg("2")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

/// Runs to completion without interruption; returns the wall time.
fn uninterrupted(bin: &str, args: &[&str], out: &Path) -> Duration {
    let start = Instant::now();
    let status = command(bin, args, out).status().unwrap();
    assert!(status.success(), "{bin} {args:?}: {status}");
    start.elapsed()
}

/// Kills the command `kills` times, each at a random moment `window` (fractions of `full`)
/// after its start, rerunning it after each kill, then lets it finish. Returns how many kills
/// hit a running process (a rerun that resumed near the end may finish first).
fn with_kills(
    bin: &str,
    args: &[&str],
    out: &Path,
    kills: usize,
    full: Duration,
    window: std::ops::Range<f64>,
    seed: u64,
) -> usize {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut landed = 0;
    for _ in 0..kills {
        let mut child = command(bin, args, out).spawn().unwrap();
        let delay = full.mul_f64(rng.random_range(window.clone()));
        let start = Instant::now();
        loop {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            if start.elapsed() >= delay {
                child.kill().unwrap();
                landed += 1;
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = child.wait();
    }
    let status = command(bin, args, out).status().unwrap();
    assert!(
        status.success(),
        "the final rerun of {bin} {args:?}: {status}"
    );
    landed
}

/// Removes the timing fields (`time*`, `seconds*`) at every depth.
fn untimed(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(o) => {
            o.retain(|k, _| !k.starts_with("time") && !k.starts_with("seconds"));
            o.values_mut().for_each(untimed);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(untimed),
        _ => {}
    }
}

/// Every JSON line of `name`, timings removed.
fn metrics(dir: &Path, name: &str) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join(name)).unwrap();
    text.lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            untimed(&mut v);
            v
        })
        .collect()
}

fn same_results(a: &Path, b: &Path, metrics_file: &str, checkpoints: &[&str]) {
    assert_eq!(
        metrics(a, metrics_file),
        metrics(b, metrics_file),
        "{metrics_file}"
    );
    let summary = |d: &Path| -> serde_json::Value {
        let mut v = serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap())
            .unwrap();
        untimed(&mut v);
        v
    };
    assert_eq!(summary(a), summary(b), "summary.json");
    for ckpt in checkpoints {
        let (pa, _) = apprentice::io::checkpoint::load_policy(&a.join(ckpt)).unwrap();
        let (pb, _) = apprentice::io::checkpoint::load_policy(&b.join(ckpt)).unwrap();
        assert_eq!(pa.params, pb.params, "{ckpt}");
        assert_eq!(pa.log_std(), pb.log_std(), "{ckpt}");
    }
}

/// The kill test of one command: an uninterrupted run, then 20 kills `window` into reruns
/// (at least `min_landed` must hit a running process), then the same results.
fn kill_test(
    name: &str,
    bin: &str,
    args: &[&str],
    window: std::ops::Range<f64>,
    seed: u64,
    min_landed: usize,
    checkpoints: &[&str],
) {
    let (clean, killed) = (
        scratch(&format!("{name}-clean")),
        scratch(&format!("{name}-killed")),
    );
    let full = uninterrupted(bin, args, &clean);
    let landed = with_kills(bin, args, &killed, 20, full, window, seed);
    eprintln!("{name}: {landed} of 20 kills hit a running process (full run {full:.1?})");
    assert!(landed >= min_landed, "most kills must land: {landed}");
    same_results(&clean, &killed, "metrics.jsonl", checkpoints);
}

/// Short windows for the learners, so that 20 kills spread over the whole run (each rerun
/// resumes where the last one was killed).
const LEARNER_WINDOW: std::ops::Range<f64> = 0.01..0.07;

const PENDULUM_BUDGET: [&str; 6] = [
    "--pg-iterations",
    "60",
    "--trajectories",
    "40",
    "--eval-episodes",
    "10",
];

#[test]
#[ignore = "slow: about 2 minutes"]
fn dagger_killed_20_times_ends_with_the_numbers_of_an_uninterrupted_run() {
    // DAgger plans its experts at every start: kills anywhere in the run.
    kill_test(
        "dagger",
        env!("CARGO_BIN_EXE_peg2d"),
        &["dagger", "--expert", "tvlg"],
        0.02..1.0,
        1,
        10,
        &["dagger_policy.safetensors"],
    );
}

#[test]
#[ignore = "slow: about 1 minute"]
fn npg_killed_20_times_ends_with_the_numbers_of_an_uninterrupted_run() {
    let mut args = vec!["npg"];
    args.extend(PENDULUM_BUDGET);
    kill_test(
        "npg",
        env!("CARGO_BIN_EXE_pendulum"),
        &args,
        LEARNER_WINDOW,
        2,
        15,
        &["policy.safetensors"],
    );
}

#[test]
#[ignore = "slow: about 1 minute"]
fn dapg_killed_20_times_ends_with_the_numbers_of_an_uninterrupted_run() {
    let bin = env!("CARGO_BIN_EXE_pendulum");
    let demos = scratch("dapg-demos");
    let status = command(bin, &["demos", "--episodes", "4"], &demos)
        .status()
        .unwrap();
    assert!(status.success());
    let file = demos.join("demos.npz");
    let mut args = vec!["dapg", "--demos", file.to_str().unwrap()];
    args.extend(PENDULUM_BUDGET);
    kill_test(
        "dapg",
        bin,
        &args,
        LEARNER_WINDOW,
        3,
        15,
        &["policy.safetensors", "bc_policy.safetensors"],
    );
}

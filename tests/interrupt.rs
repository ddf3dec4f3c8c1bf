//! Ctrl-C (SIGINT) on the binaries: `mpc` stops after the running step and `eval` after the
//! running episodes; each saves what is complete, says so (with no backtrace, even under
//! `RUST_BACKTRACE=1`) and exits with status 1.
mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use apprentice::io::checkpoint::save_policy;
use apprentice::learn::bc::{BcSettings, new_policy};
use apprentice::task::Task;
use apprentice::task::pendulum::Pendulum;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use rand::SeedableRng;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "apprentice-interrupt-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Starts `pendulum <args> --out <out>`, waits until a line of its stdout starts with
/// `marker`, waits `delay` more, sends SIGINT, and returns its exit status and stderr.
fn interrupt_after(
    args: &[&str],
    out: &Path,
    marker: &str,
    delay: std::time::Duration,
) -> (i32, String) {
    let mut child: Child = Command::new(env!("CARGO_BIN_EXE_pendulum"))
        .args(args)
        .arg("--out")
        .arg(out)
        .arg("--threads")
        .arg("2")
        // An interruption is not a failure: no backtrace even where one is asked for.
        .env("RUST_BACKTRACE", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A thread reads stdout to the end (a closed pipe would make the binary's next print
    // fail) and says when the marker appears.
    let stdout = BufReader::new(child.stdout.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel();
    let marker_owned = marker.to_string();
    let reader = std::thread::spawn(move || {
        let mut seen = false;
        for line in stdout.lines() {
            let Ok(line) = line else { break };
            if !seen && line.starts_with(&marker_owned) {
                seen = true;
                let _ = tx.send(());
            }
        }
    });
    let seen = rx.recv().is_ok();
    assert!(seen, "`{marker}` never printed by pendulum {args:?}");
    std::thread::sleep(delay);
    kill(Pid::from_raw(child.id() as i32), Signal::SIGINT).unwrap();
    let output = child.wait_with_output().unwrap();
    reader.join().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!stderr.contains("backtrace"), "{stderr}");
    (
        output.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn mpc_interrupted_keeps_the_steps_taken() {
    let out = scratch("mpc");
    let steps = 200_000;
    let (code, stderr) = interrupt_after(
        &[
            "mpc",
            "--planner",
            "sampling",
            "--steps",
            &steps.to_string(),
        ],
        &out,
        "planner:",
        std::time::Duration::ZERO,
    );
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("interrupted: the MPC steps taken"),
        "{stderr}"
    );
    let s = summary(&out);
    assert_eq!(s["interrupted"], true);
    let taken = s["steps_taken"].as_u64().unwrap();
    assert!(taken < steps, "{taken} steps");
    assert_eq!(
        s["success"], false,
        "an unfinished episode is not judged a success"
    );
    let trajectory: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("trajectory.json")).unwrap())
            .unwrap();
    assert_eq!(trajectory["ctrl"].as_array().unwrap().len() as u64, taken);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn eval_interrupted_reports_the_finished_episodes() {
    let dir = scratch("eval");
    std::fs::create_dir_all(&dir).unwrap();
    let task = Pendulum::new(common::project_model("pendulum")).unwrap();
    let (obs_dim, act_dim) = (task.obs_dim(), task.action_dim());
    let observations: Vec<f64> = (0..obs_dim * 8).map(|i| (i as f64 * 0.7).sin()).collect();
    let actions: Vec<f64> = (0..act_dim * 8).map(|i| (i as f64 * 0.3).cos()).collect();
    let policy = new_policy(
        &observations,
        &actions,
        obs_dim,
        act_dim,
        &BcSettings::default(),
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap();
    let checkpoint = dir.join("policy.safetensors");
    save_policy(
        &checkpoint,
        &policy,
        Some("pendulum"),
        serde_json::Value::Null,
    )
    .unwrap();
    let out = dir.join("run");
    let episodes = 100_000;
    let (code, stderr) = interrupt_after(
        &[
            "eval",
            "--checkpoint",
            checkpoint.to_str().unwrap(),
            "--eval-episodes",
            &episodes.to_string(),
        ],
        &out,
        "policy:",
        // Time for the first episodes to finish (an evaluation stopped before any is an error).
        std::time::Duration::from_millis(1500),
    );
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("interrupted after"), "{stderr}");
    let s = summary(&out);
    let done = s["episodes"].as_u64().unwrap();
    assert!((1..episodes).contains(&done), "{done} episodes");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn dapg_interrupted_while_recording_its_demonstrations_says_to_rerun_it() {
    let out = scratch("dapg-demos");
    let (code, stderr) = interrupt_after(
        &["dapg", "--demo-episodes", "100000"],
        &out,
        "expert:",
        // Time for the offline plan, so that the recording has begun.
        std::time::Duration::from_millis(1500),
    );
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("interrupted while recording the demonstrations")
            && stderr.contains("rerun the same command"),
        "{stderr}"
    );
    assert!(
        !stderr.contains("--dataset"),
        "demos' own advice is not dapg's: {stderr}"
    );
    assert!(out.join("demos.partial.npz").is_file());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn dapg_recording_its_demonstrations_names_the_file_they_end_in() {
    // The recording goes to demos.partial.npz, renamed once complete: the output names only
    // the file that exists afterwards.
    let out = scratch("dapg-demos-complete");
    let run = Command::new(env!("CARGO_BIN_EXE_pendulum"))
        .args(["dapg", "--demo-episodes", "2", "--pg-iterations", "1"])
        .args(["--trajectories", "4", "--eval-episodes", "1"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let demos = out.join("demos.npz");
    assert!(
        stdout.contains(&format!("demonstrations_file: {}", demos.display())),
        "{stdout}"
    );
    assert!(!stdout.contains("partial"), "{stdout}");
    assert!(demos.is_file() && !out.join("demos.partial.npz").exists());
    let _ = std::fs::remove_dir_all(&out);
}

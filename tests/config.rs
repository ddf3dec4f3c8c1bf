//! The one config loader: a nested partial table keeps every untouched default; unknown keys,
//! non-finite and out-of-range values (in the file or from a flag) are refused with the
//! setting's name; a run's `config.toml` passed back with `--config` reproduces its numbers.
mod common;

use std::path::Path;

use apprentice::cli::config::merge_text;
use apprentice::cli::planning::{Cli, PlanningConfig, load_config};
use apprentice::task::peg::{Peg, PegKind};
use clap::Parser;

fn peg2d() -> Peg {
    Peg::new(PegKind::Planar, common::project_model("peg2d")).unwrap()
}

fn load(text: &str) -> Result<PlanningConfig, String> {
    let defaults = PlanningConfig::defaults_for(&peg2d());
    merge_text(&defaults, text, Path::new("test.toml")).map_err(|e| e.to_string())
}

#[test]
fn a_nested_partial_table_keeps_every_untouched_default() {
    let defaults = PlanningConfig::defaults_for(&peg2d());
    assert!(
        defaults.mpc.ilqg.fd_centered,
        "peg plans with centered differences"
    );
    let c = load("[mpc.ilqg]\nmax_iterations = 7\n[learn.dagger.bc]\nepochs = 3\n").unwrap();
    assert_eq!(c.mpc.ilqg.max_iterations, 7);
    assert_eq!(c.learn.dagger.bc.epochs, 3);
    let mut expected = defaults;
    expected.mpc.ilqg.max_iterations = 7;
    expected.learn.dagger.bc.epochs = 3;
    assert_eq!(c, expected, "nothing else changed (fd_centered stays on)");
}

#[test]
fn unknown_keys_are_refused_with_their_name_and_the_valid_ones() {
    let e = load("[mpc]\niterations_per_stp = 2\n").unwrap_err();
    assert!(e.contains("iterations_per_stp"), "{e}");
    assert!(
        e.contains("iterations_per_step"),
        "lists the valid keys: {e}"
    );
    let e = load("[nonsense]\nx = 1\n").unwrap_err();
    assert!(e.contains("nonsense"), "{e}");
}

#[test]
fn non_finite_and_out_of_range_values_are_refused_with_the_setting_name() {
    for (text, name) in [
        ("covariance_scale = nan\n", "covariance_scale"),
        ("[reset]\nqpos_std = inf\n", "reset.qpos_std"),
        ("[reset]\nqpos_std = -0.1\n", "reset.qpos_std"),
        ("[ilqg]\nmax_iterations = 0\n", "ilqg.max_iterations"),
        ("[learn.dagger]\nbeta0 = 2.0\n", "learn.dagger.beta0"),
        (
            "[learn.dagger]\neval_episodes = 0\n",
            "learn.dagger.eval_episodes",
        ),
        ("[learn.bc]\nhidden = [64, 0]\n", "learn.bc.hidden"),
        ("[mpc.sampling]\nsamples = 0\n", "mpc.sampling.samples"),
        ("[mpc.ilqg]\nfd_eps = -1e-6\n", "mpc.ilqg.fd_eps"),
        (
            "[learn.bc.adam]\nlearning_rate = 0.0\n",
            "learn.bc.adam.learning_rate",
        ),
        ("[run]\nepisodes = 0\n", "run.episodes"),
        (
            "[pg.learner.dapg]\nbc_std_scale = 0.0\n",
            "pg.learner.dapg.bc_std_scale",
        ),
        (
            "[learn.demo_noise]\ncorrelation = 1.5\n",
            "learn.demo_noise.correlation",
        ),
    ] {
        let e = load(text).expect_err(text);
        assert!(e.contains(name), "{text:?} → {e}");
    }
    // A wrong type names the key too.
    let e = load("[ilqg]\nmax_iterations = \"many\"\n").unwrap_err();
    assert!(e.contains("max_iterations"), "{e}");
}

#[test]
fn flags_are_validated_like_the_file() {
    let task = peg2d();
    for (args, name) in [
        (
            vec!["peg2d", "demos", "--init-noise", "-1"],
            "reset.qpos_std",
        ),
        (
            vec!["peg2d", "demos", "--init-noise", "inf"],
            "reset.qpos_std",
        ),
        (
            vec!["peg2d", "dagger", "--eval-episodes", "0"],
            "eval_episodes",
        ),
        (vec!["peg2d", "mpc", "--noise", "NaN"], "run.noise"),
        (
            vec!["peg2d", "demos", "--demo-noise", "-0.1"],
            "learn.demo_noise.std",
        ),
        (
            vec!["peg2d", "dapg", "--demo-noise-correlation", "1"],
            "learn.demo_noise.correlation",
        ),
        (
            vec!["peg2d", "dapg", "--bc-std-scale", "0"],
            "pg.learner.dapg.bc_std_scale",
        ),
        (
            vec!["peg2d", "mpc", "--iterations", "0"],
            "ilqg.max_iterations",
        ),
    ] {
        let cli = Cli::try_parse_from(&args).unwrap();
        let e = load_config(&task, &cli.common, &cli.command)
            .expect_err(&args.join(" "))
            .to_string();
        assert!(e.contains(name), "{args:?} → {e}");
    }
    assert!(Cli::try_parse_from(["peg2d", "plan", "--threads", "0"]).is_err());
}

#[test]
fn a_runs_config_passed_back_reproduces_it() {
    let dir = std::env::temp_dir().join(format!("apprentice-config-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let first = dir.join("first");
    let second = dir.join("second");
    let go = |args: &[&str]| {
        common::run_pendulum(args).unwrap();
    };
    let first_s = first.to_str().unwrap();
    go(&[
        "pendulum",
        "plan",
        "--horizon",
        "60",
        "--iterations",
        "4",
        "--seed",
        "9",
        "--out",
        first_s,
    ]);
    let config = first.join("config.toml");
    let text = std::fs::read_to_string(&config).unwrap();
    assert!(
        text.contains("horizon = 60") && text.contains("seed = 9"),
        "{text}"
    );
    go(&[
        "pendulum",
        "plan",
        "--config",
        config.to_str().unwrap(),
        "--out",
        second.to_str().unwrap(),
    ]);
    let summary = |d: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap()
    };
    let (a, b) = (summary(&first), summary(&second));
    assert_eq!(a["final_cost"], b["final_cost"]);
    assert_eq!(a["iterations"], b["iterations"]);
    assert_eq!(
        std::fs::read_to_string(second.join("config.toml")).unwrap(),
        text,
        "the same config"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_resume_with_other_settings_is_refused_naming_them_before_anything_is_overwritten() {
    let dir = std::env::temp_dir().join(format!("apprentice-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.to_str().unwrap().to_string();
    let go = |extra: &[&str]| {
        let mut args = vec![
            "pendulum",
            "reinforce",
            "--trajectories",
            "4",
            "--eval-episodes",
            "2",
            "--out",
            &out,
        ];
        args.extend_from_slice(extra);
        common::run_pendulum(&args)
    };
    go(&["--pg-iterations", "1"]).unwrap();
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let e = go(&["--pg-iterations", "1", "--seed", "3", "--init-noise", "0.2"])
        .expect_err("another seed and start noise")
        .to_string();
    assert!(e.contains("run.seed: saved 0, this run 3"), "{e}");
    assert!(e.contains("reset.qpos_std"), "{e}");
    assert_eq!(
        std::fs::read_to_string(dir.join("config.toml")).unwrap(),
        config,
        "the saved config is left as it was"
    );
    // A larger budget is the one change a resume accepts.
    go(&["--pg-iterations", "2"]).unwrap();
    let lines = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 2, "{lines}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `plan` (which does not resume) refuses a run directory that holds a run unless
/// `--overwrite`; `demos` appends to its dataset instead, numbering on.
#[test]
fn a_non_resumable_rerun_is_refused_without_overwrite_and_demos_number_on() {
    let dir = std::env::temp_dir().join(format!("apprentice-rerun-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.to_str().unwrap().to_string();
    let go = |args: &[&str]| {
        let mut all = vec!["pendulum"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["--out", &out]);
        common::run_pendulum(&all)
    };
    go(&["plan", "--iterations", "3"]).unwrap();
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let e = go(&["plan", "--iterations", "5"])
        .expect_err("a second plan on the same --out")
        .to_string();
    assert!(e.contains("--overwrite"), "{e}");
    assert_eq!(
        std::fs::read_to_string(dir.join("summary.json")).unwrap(),
        summary,
        "the first run's files are left as they were"
    );
    go(&["plan", "--iterations", "5", "--overwrite"]).unwrap();
    let replanned: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(replanned["iterations"], 5);

    // demos: two episodes, then two more into the same file.
    let demos = dir.join("demos");
    let out = demos.to_str().unwrap().to_string();
    let go = |episodes: &str| {
        common::run_pendulum(&[
            "pendulum",
            "demos",
            "--expert",
            "tvlg",
            "--init-noise",
            "0.1",
            "--episodes",
            episodes,
            "--out",
            &out,
        ])
    };
    go("2").unwrap();
    go("2").unwrap();
    let data = apprentice::io::dataset::Dataset::load(&demos.join("demos.npz")).unwrap();
    assert_eq!(data.episodes().len(), 4);
    assert_eq!(data.metadata["next_episode"], 4);
    let starts: Vec<&Vec<f64>> = data.episodes().iter().map(|e| &e.initial_state).collect();
    for i in 0..4 {
        for j in 0..i {
            assert_ne!(starts[i], starts[j], "episodes {j} and {i} start alike");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `demos --demo-noise`: the noise moves the states the demonstrations visit while the labels
/// stay the expert's; a file recorded with one noise is not extended with another.
#[test]
fn noisy_demonstrations_keep_the_experts_labels_and_their_noise_in_the_file() {
    let dir = std::env::temp_dir().join(format!("apprentice-dart-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let record = |name: &str, noise: &str| {
        let out = dir.join(name);
        common::run_pendulum(&[
            "pendulum",
            "demos",
            "--expert",
            "tvlg",
            "--episodes",
            "2",
            "--demo-noise",
            noise,
            "--demo-noise-correlation",
            "0.5",
            "--out",
            out.to_str().unwrap(),
        ])
        .map(|()| apprentice::io::dataset::Dataset::load(&out.join("demos.npz")).unwrap())
    };
    let clean = record("clean", "0").unwrap();
    let noisy = record("noisy", "0.5").unwrap();
    assert_eq!(noisy.metadata["demo_noise"]["std"], 0.5);
    for (c, n) in clean.episodes().iter().zip(noisy.episodes()) {
        assert_eq!(
            c.initial_state, n.initial_state,
            "the same seeds, the same starts"
        );
        let (o, a) = (clean.obs_dim, clean.act_dim);
        assert_eq!(c.observations[..o], n.observations[..o]);
        // The first label is the expert's action at the same state: unchanged by the noise.
        assert_eq!(c.actions[..a], n.actions[..a]);
        // The executed noise moves the states after it.
        let last = c.observations.len() - o;
        assert_ne!(c.observations[last..], n.observations[last..]);
    }
    let e = record("noisy", "0.2")
        .expect_err("extending a σ 0.5 file with σ 0.2")
        .to_string();
    assert!(e.contains("demo noise"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `demos --successful-only` records exactly the episodes of a plain run that met the success
/// rule (the same starts, in order), runs on until it has as many as asked for, and a file
/// recorded one way is not extended the other way.
#[test]
fn successful_only_demonstrations_are_the_successful_episodes_of_a_plain_run() {
    let dir = std::env::temp_dir().join(format!("apprentice-successful-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let record = |name: &str, episodes: usize, successful_only: bool| {
        let out = dir.join(name);
        let episodes = episodes.to_string();
        let mut args = vec![
            "pendulum",
            "demos",
            "--expert",
            "tvlg",
            "--init-noise",
            "0.5",
            "--episodes",
            &episodes,
            "--out",
            out.to_str().unwrap(),
        ];
        if successful_only {
            args.push("--successful-only");
        }
        common::run_pendulum(&args)
            .map(|()| apprentice::io::dataset::Dataset::load(&out.join("demos.npz")).unwrap())
    };
    let all = record("all", 6, false).unwrap();
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("all").join("summary.json")).unwrap(),
    )
    .unwrap();
    let successes: Vec<bool> = serde_json::from_value(summary["successes"].clone()).unwrap();
    let wins: Vec<usize> = (0..6).filter(|&i| successes[i]).collect();
    assert!(
        !wins.is_empty() && wins.len() < 6,
        "the start noise must make some episodes fail and some succeed: {successes:?}"
    );
    let kept = record("kept", wins.len(), true).unwrap();
    assert_eq!(kept.metadata["successful_only"], true);
    assert_eq!(kept.episodes().len(), wins.len());
    assert_eq!(kept.metadata["next_episode"], wins.last().unwrap() + 1);
    for (k, &i) in kept.episodes().iter().zip(&wins) {
        assert_eq!(
            k.initial_state,
            all.episodes()[i].initial_state,
            "episode {i}"
        );
        assert_eq!(k.actions, all.episodes()[i].actions, "episode {i}");
    }
    let e = record("kept", 1, false)
        .expect_err("extending a successful-only file with every episode")
        .to_string();
    assert!(e.contains("--successful-only"), "{e}");
    let e = record("all", 1, true)
        .expect_err("extending a plain file with successful episodes only")
        .to_string();
    assert!(e.contains("--successful-only"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_tasks_tuned_gps_settings_survive_a_partial_gps_table() {
    let swimmer =
        apprentice::task::swimmer::Swimmer::new(common::project_model("swimmer")).unwrap();
    let defaults = PlanningConfig::defaults_for(&swimmer);
    assert_eq!(
        defaults.gps.iterations, 60,
        "the swimmer's tuned iterations"
    );
    assert_eq!(defaults.gps.init_var, 0.1);
    assert_eq!(defaults.gps.smoothing, 0.0);
    assert_eq!(defaults.gps.kl_step, 0.1);
    assert_eq!(
        PlanningConfig::defaults_for(&peg2d()).gps,
        apprentice::learn::gps::GpsSettings {
            init: apprentice::learn::gps::InitKind::Lqr,
            init_final_weight: 50.0,
            ..apprentice::learn::gps::GpsSettings::default()
        },
        "peg starts from init_lqr (final weight 50) and keeps the generic rest"
    );
    let c = merge_text(&defaults, "[gps]\nsamples = 7\n", Path::new("test.toml")).unwrap();
    assert_eq!(c.gps.samples, 7);
    assert_eq!(
        (c.gps.iterations, c.gps.init_var, c.gps.smoothing),
        (60, 0.1, 0.0),
        "the file's table merges over the swimmer's defaults, not the generic ones"
    );
}

/// The binaries' error report up to its backtrace (present when `RUST_BACKTRACE` is set).
fn without_backtrace(e: &anyhow::Error) -> String {
    let report = apprentice::cli::report(e);
    report
        .split("\n\nStack backtrace:")
        .next()
        .unwrap()
        .to_string()
}

#[test]
fn the_error_report_names_a_bad_setting_once_and_keeps_a_cause_the_message_omits() {
    let defaults = PlanningConfig::defaults_for(&peg2d());
    let e = merge_text(
        &defaults,
        "[gps]\nlimit_penalty = -1.0\n",
        Path::new("bad.toml"),
    )
    .unwrap_err();
    let report = without_backtrace(&anyhow::Error::from(e));
    let first = report.lines().next().unwrap();
    assert!(
        first.starts_with("Error: config bad.toml: gps.limit_penalty = -1"),
        "{report}"
    );
    assert_eq!(
        report.matches("gps.limit_penalty").count(),
        1,
        "the cause, already in the message, is not repeated: {report}"
    );
    assert!(!report.contains("Caused by"), "{report}");
    // A context whose message does not contain its cause keeps the cause.
    let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
    let wrapped = anyhow::Error::from(io).context("reading the dataset");
    let report = without_backtrace(&wrapped);
    assert!(
        report.starts_with("Error: reading the dataset\n\nCaused by:\n    no such file"),
        "{report}"
    );
}

#[test]
fn the_error_report_indents_a_cause_of_several_lines_and_numbers_several_causes() {
    let root = std::io::Error::other("parse error 13:\nline 0");
    let e = anyhow::Error::from(root).context("loading the model");
    assert_eq!(
        without_backtrace(&e),
        "Error: loading the model\n\nCaused by:\n    parse error 13:\n    line 0"
    );
    let e = anyhow::Error::from(std::io::Error::other("disk full"))
        .context("writing demos.npz")
        .context("saving iteration 3");
    assert_eq!(
        without_backtrace(&e),
        "Error: saving iteration 3\n\nCaused by:\n    0: writing demos.npz\n    1: disk full"
    );
}

//! The main job's own flags (`apprentice` with no subcommand): validated like every other
//! setting before anything is written.

use std::process::Command;

fn run(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_apprentice"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_pipeline_settings_are_refused_by_name_before_anything_is_written() {
    let dir = std::env::temp_dir().join(format!("apprentice-pipeline-{}", std::process::id()));
    let out = dir.to_str().unwrap();
    for (flag, value, setting) in [
        ("--bc-std-scale", "-1", "pg.learner.dapg.bc_std_scale = -1"),
        (
            "--bc-std-scale",
            "NaN",
            "pg.learner.dapg.bc_std_scale = NaN",
        ),
        ("--lambda1", "1.5", "pg.learner.dapg.lambda1 = 1.5"),
        ("--step-size", "-0.1", "pg.learner.npg.step_size = -0.1"),
    ] {
        let arg = format!("{flag}={value}");
        let (code, stderr) = run(&[&arg, "--out", out]);
        assert_eq!(code, 1, "{arg}: {stderr}");
        assert!(stderr.contains(setting), "{arg}: {stderr}");
        assert!(!dir.exists(), "{arg} created {out}");
    }
}

#[test]
fn the_main_jobs_tuned_dapg_sits_under_a_config_file_and_the_flags() {
    use apprentice::cli::adroit::{Cli, load_config_over, main_job_defaults};
    use apprentice::task::adroit::AdroitKind;
    use clap::Parser;

    let dir = std::env::temp_dir().join(format!("apprentice-pipeline-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("c.toml");
    std::fs::write(&file, "[pg.learner.dapg]\nbc_std_scale = 0.5\n").unwrap();
    let file = file.to_str().unwrap();
    let config = |kind: AdroitKind, args: &[&str]| {
        let cli = Cli::try_parse_from(args).unwrap();
        let defaults = main_job_defaults(kind, &cli.common, &cli.command).unwrap();
        load_config_over(&defaults, &cli.common, &cli.command).unwrap()
    };
    let load = |kind: AdroitKind, args: &[&str]| config(kind, args).pg.learner.dapg;
    // The tuned defaults alone.
    let d = load(AdroitKind::Relocate, &["relocate", "dapg"]);
    assert_eq!((d.bc_std_scale, d.lambda1), (0.3, 0.99));
    let c = config(AdroitKind::Door, &["door", "dapg"]);
    assert!(c.learn.demos_successful_only);
    assert_eq!(c.pg.learner.npg.step_size, 0.2);
    let step = |kind, args: &[&str]| config(kind, args).pg.learner.npg.step_size;
    assert_eq!(step(AdroitKind::Relocate, &["relocate", "dapg"]), 0.2);
    assert_eq!(step(AdroitKind::Hammer, &["hammer", "dapg"]), 0.05);
    assert_eq!(step(AdroitKind::Pen, &["pen", "dapg"]), 0.1);
    assert_eq!(
        step(AdroitKind::Door, &["door", "dapg", "--step-size", "0.05"]),
        0.05
    );
    // Relocate's demonstrations are DART's (noise on the executed actions), door's clean,
    // and a flag goes over the default.
    let noise = config(AdroitKind::Relocate, &["relocate", "dapg"])
        .learn
        .demo_noise;
    assert_eq!((noise.std, noise.correlation), (0.1, 0.7));
    assert_eq!(c.learn.demo_noise.std, 0.0);
    let noise = config(
        AdroitKind::Relocate,
        &["relocate", "dapg", "--demo-noise", "0"],
    )
    .learn
    .demo_noise;
    assert_eq!((noise.std, noise.correlation), (0.0, 0.7));
    let d = load(AdroitKind::Pen, &["pen", "dapg"]);
    assert_eq!((d.bc_std_scale, d.lambda1), (1.0, 0.95));
    // A config file goes over them (and keeps the rest), a flag over the file.
    let d = load(
        AdroitKind::Relocate,
        &["relocate", "--config", file, "dapg"],
    );
    assert_eq!((d.bc_std_scale, d.lambda1), (0.5, 0.99));
    let d = load(
        AdroitKind::Relocate,
        &[
            "relocate",
            "--config",
            file,
            "dapg",
            "--bc-std-scale",
            "0.7",
        ],
    );
    assert_eq!(d.bc_std_scale, 0.7);
    std::fs::remove_dir_all(&dir).unwrap();
}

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
    ] {
        let arg = format!("{flag}={value}");
        let (code, stderr) = run(&[&arg, "--out", out]);
        assert_eq!(code, 1, "{arg}: {stderr}");
        assert!(stderr.contains(setting), "{arg}: {stderr}");
        assert!(!dir.exists(), "{arg} created {out}");
    }
}

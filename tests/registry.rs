//! The task registry: every task by name (the binaries, the benchmarks and the Python package
//! resolve the same names), an unknown name is an error listing the known ones, every task's
//! settings file fits its config and is the base layer under a user's config, and a resumed
//! run keeps the settings it recorded when a task file changes.
mod common;

use std::path::PathBuf;

use apprentice::cli::adroit::{AdroitConfig, Cli as AdroitCli, layered_defaults, load_config_over};
use apprentice::cli::config::{self, task_layers};
use apprentice::cli::planning::PlanningConfig;
use apprentice::learn::experts::ExpertSettings;
use apprentice::learn::gps::GpsSettings;
use apprentice::task::adroit::{AdroitKind, cost::CostWeights};
use apprentice::task::registry::{self, AnyTask, Family};
use apprentice::task::{PlanningTask, TaskError};
use clap::Parser;

/// The config `peg2d` loads for the command line `args` (the binary's name first).
fn peg2d_config(args: &[&str]) -> PlanningConfig {
    let cli = apprentice::cli::planning::Cli::try_parse_from(args).unwrap();
    let peg = apprentice::task::peg::Peg::new(
        apprentice::task::peg::PegKind::Planar,
        common::project_model("peg2d"),
    )
    .unwrap();
    apprentice::cli::planning::load_config(&peg, &cli.common, &cli.command).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("apprentice-registry-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn the_registry_lists_every_task_and_every_binary_resolves_its_names() {
    let names = registry::names();
    assert_eq!(
        names,
        [
            "pendulum", "cartpole", "peg2d", "peg3d", "swimmer", "walker", "octopus", "reach",
            "relocate", "door", "hammer", "pen"
        ]
    );
    // One binary per task, named as the registry names it.
    let bins = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src/bin");
    for name in &names {
        assert!(
            bins.join(format!("{name}.rs")).is_file(),
            "no binary for {name}"
        );
    }
    // Every task builds on its own model, and says its registered name.
    for info in &registry::TASKS {
        let task = info
            .load(Default::default())
            .unwrap_or_else(|e| panic!("{}: {e}", info.name));
        assert_eq!(task.name(), info.name);
        assert_eq!(registry::find(info.name).unwrap().name, info.name);
        if let Family::Adroit(kind) = info.family {
            assert_eq!(kind.name(), info.name);
        }
    }
    // The ADROIT model paths are the fetched ones, the others the project's own.
    assert!(
        registry::find("door")
            .unwrap()
            .model_path()
            .unwrap()
            .ends_with("adroit_door.xml")
    );
    assert_eq!(
        registry::find("walker").unwrap().model_path().unwrap(),
        apprentice::models::path("walker")
    );
}

#[test]
fn an_unknown_task_name_is_an_error_listing_the_known_ones() {
    let e = registry::find("peg4d").unwrap_err();
    assert!(matches!(e, TaskError::UnknownTask { .. }));
    let message = e.to_string();
    assert!(message.contains("\"peg4d\""), "{message}");
    for name in registry::names() {
        assert!(message.contains(name), "{message} lacks {name}");
    }
    // The binaries' --model resolves every registered name to its model file, and the
    // benchmarks' `--model relocate` with it.
    let (name, path) = apprentice::cli::resolve_model("relocate").unwrap();
    assert_eq!(name, "relocate");
    assert!(path.ends_with("adroit_relocate.xml"));
    let (_, path) = apprentice::cli::resolve_model("cartpole").unwrap();
    assert_eq!(path, apprentice::models::path("cartpole"));
}

#[test]
fn every_task_file_fits_its_config_and_its_tables_reach_the_library() {
    for info in &registry::TASKS {
        match info.family {
            Family::Planning => {
                let generic = match info.load(Default::default()).unwrap() {
                    AnyTask::Pendulum(t) => PlanningConfig::defaults_for(&t),
                    AnyTask::Cartpole(t) => PlanningConfig::defaults_for(&t),
                    AnyTask::Peg(t) => PlanningConfig::defaults_for(&t),
                    AnyTask::Swimmer(t) => PlanningConfig::defaults_for(&t),
                    AnyTask::Walker(t) => PlanningConfig::defaults_for(&t),
                    AnyTask::Octopus(t) => PlanningConfig::defaults_for(&t),
                    other => panic!("{} is not a planning task", other.name()),
                };
                let layered = task_layers(&generic, info, None, None)
                    .unwrap_or_else(|e| panic!("{}: {e}", info.name));
                // The accessors read the same file: layering changes nothing.
                assert_eq!(layered, generic, "{}", info.name);
            }
            Family::Adroit(kind) => {
                let generic = AdroitConfig::defaults_for(kind);
                let layered = task_layers(&generic, info, Some("apprentice"), None)
                    .unwrap_or_else(|e| panic!("{}: {e}", info.name));
                assert_eq!(layered.expert, ExpertSettings::for_task(kind));
                assert_eq!(layered.expert.weights, CostWeights::for_task(kind));
            }
            Family::Dmp => {
                assert!(info.base_layer().is_empty());
            }
        }
        // Only known command layers.
        if let Some(commands) = info.settings().get("command") {
            for (name, _) in commands.as_table().unwrap() {
                assert_eq!(name, "apprentice", "{}: [command.{name}]", info.name);
            }
        }
    }
    // What the files hold reaches the library's own accessors.
    let peg = registry::find("peg3d")
        .unwrap()
        .load(Default::default())
        .unwrap();
    let AnyTask::Peg(peg) = peg else { panic!() };
    assert!(peg.ilqg_settings().fd_centered);
    assert_eq!(peg.ilqg_settings().max_iterations, 150);
    assert_eq!(peg.sampling_settings().samples, 32);
    assert_eq!(GpsSettings::for_task("peg3d").init_final_weight, 50.0);
    assert_eq!(GpsSettings::for_task("octopus").gmm.max_trajectories, 40);
    assert_eq!(GpsSettings::for_task("pendulum"), GpsSettings::default());
    assert_eq!(GpsSettings::for_task("not a task"), GpsSettings::default());
    assert_eq!(
        ExpertSettings::for_task(AdroitKind::Pen).sampling.samples,
        32
    );
    assert_eq!(CostWeights::for_task(AdroitKind::Relocate).effort, 0.2);
    assert_eq!(
        CostWeights::for_task(AdroitKind::Pen),
        CostWeights::default()
    );
}

#[test]
fn a_task_file_is_the_base_layer_and_a_user_config_keeps_the_rest_of_it() {
    let dir = scratch("layers");
    // Planning: the user's one nested key keeps the task file's other GPS settings.
    let file = dir.join("gps.toml");
    std::fs::write(&file, "[gps]\niterations = 7\n").unwrap();
    let c = peg2d_config(&["peg2d", "gps", "--config", file.to_str().unwrap()]);
    assert_eq!(c.gps.iterations, 7);
    assert_eq!(c.gps.init, apprentice::learn::gps::InitKind::Lqr);
    assert_eq!(c.gps.init_final_weight, 50.0);
    assert!(c.ilqg.fd_centered);
    // ADROIT: a user's cost weight keeps the task's other weights and its planner noise.
    let file = dir.join("door.toml");
    std::fs::write(&file, "[expert.weights]\nlift = 2.0\n").unwrap();
    let cli =
        AdroitCli::try_parse_from(["door", "mpc", "--config", file.to_str().unwrap()]).unwrap();
    let c =
        apprentice::cli::adroit::load_config(AdroitKind::Door, &cli.common, &cli.command).unwrap();
    assert_eq!(c.expert.weights.lift, 2.0);
    assert_eq!(c.expert.weights.grasp_radius, 0.05);
    assert_eq!(c.expert.sampling.noise, 0.4);
    // A table of the task file that does not fit is an error naming the layer.
    let info = registry::find("door").unwrap();
    let mut layer = toml::Table::new();
    layer.insert("no_such_key".into(), toml::Value::Integer(1));
    let e = config::merge_layer(
        &AdroitConfig::defaults_for(AdroitKind::Door),
        layer,
        &PathBuf::from("configs/door.toml (built in)"),
    )
    .unwrap_err();
    assert!(e.to_string().contains("configs/door.toml"), "{e}");
    assert!(info.command_layer("apprentice").contains_key("pg"));
    assert!(info.command_layer("dagger").is_empty());
}

#[test]
fn a_resumed_run_keeps_the_settings_it_recorded_when_the_task_file_changed() {
    let dir = scratch("resume");
    let out = dir.join("run");
    std::fs::create_dir_all(&out).unwrap();
    let args = ["door", "dapg", "--out", out.to_str().unwrap()];
    let cli = AdroitCli::try_parse_from(args).unwrap();
    // The run as it was recorded under an older door.toml (candidate noise 0.3, not 0.4).
    let mut recorded = layered_defaults(AdroitKind::Door, &cli.common, &cli.command, None)
        .and_then(|d| load_config_over(&d, &cli.common, &cli.command))
        .unwrap();
    assert_eq!(recorded.expert.sampling.noise, 0.4);
    recorded.expert.sampling.noise = 0.3;
    std::fs::write(out.join("config.toml"), toml::to_string(&recorded).unwrap()).unwrap();
    let resumed = layered_defaults(AdroitKind::Door, &cli.common, &cli.command, None)
        .and_then(|d| load_config_over(&d, &cli.common, &cli.command))
        .unwrap();
    assert_eq!(resumed, recorded);
    // A command that does not resume starts from the task file as it is now.
    let cli = AdroitCli::try_parse_from(["door", "mpc", "--out", out.to_str().unwrap()]).unwrap();
    let fresh =
        apprentice::cli::adroit::load_config(AdroitKind::Door, &cli.common, &cli.command).unwrap();
    assert_eq!(fresh.expert.sampling.noise, 0.4);
}

#[test]
fn every_family_declares_the_shared_commands_once_and_its_flags_do_not_collide() {
    use clap::CommandFactory;
    // clap's own consistency checks (two flags with one id, a flag declared twice) on the
    // planning and ADROIT front ends, which flatten the one declaration of the learning
    // commands beside their own.
    apprentice::cli::planning::Cli::command().debug_assert();
    AdroitCli::command().debug_assert();
    let names = |c: clap::Command| -> Vec<String> {
        c.get_subcommands()
            .map(|s| s.get_name().to_string())
            .collect()
    };
    let planning = names(apprentice::cli::planning::Cli::command());
    let adroit = names(AdroitCli::command());
    for shared in [
        "demos",
        "bc",
        "dagger",
        "eval",
        "reinforce",
        "npg",
        "dapg",
        "ppo",
        "mpc",
    ] {
        assert!(
            planning.iter().any(|n| n == shared),
            "planning lacks {shared}"
        );
        assert!(adroit.iter().any(|n| n == shared), "adroit lacks {shared}");
    }
    // A learner's iteration budget and the planner's are two flags.
    let c = peg2d_config(&["peg2d", "npg", "--pg-iterations", "3", "--iterations", "7"]);
    assert_eq!((c.pg.learner.iterations, c.ilqg.max_iterations), (3, 7));
}

#[test]
fn one_run_table_serves_both_families_and_the_adroit_tasks_refuse_planning_entries() {
    let dir = scratch("run-table");
    // A config's `[run] expert` holds unless `--expert` is given (the flag used to replace it
    // with its default on every learning command).
    let file = dir.join("expert.toml");
    std::fs::write(&file, "[run]\nexpert = \"tvlg\"\n").unwrap();
    let c = peg2d_config(&["peg2d", "dagger", "--config", file.to_str().unwrap()]);
    assert_eq!(c.run.expert, apprentice::learn::experts::ExpertKind::Tvlg);
    let c = peg2d_config(&[
        "peg2d",
        "dagger",
        "--config",
        file.to_str().unwrap(),
        "--expert",
        "mpc",
    ]);
    assert_eq!(c.run.expert, apprentice::learn::experts::ExpertKind::Mpc);
    // The same type on the ADROIT side, with its own episode default.
    let cli = AdroitCli::try_parse_from(["door", "mpc"]).unwrap();
    let c =
        apprentice::cli::adroit::load_config(AdroitKind::Door, &cli.common, &cli.command).unwrap();
    assert_eq!(c.run.episodes, apprentice::cli::run::ADROIT_EPISODES);
    let _: &apprentice::cli::run::RunSettings = &c.run;
    // A planning-only entry set on an ADROIT task is refused by its dotted name, from a file
    // or from a flag.
    let file = dir.join("push.toml");
    std::fs::write(&file, "[run]\npush = 2.0\n").unwrap();
    let cli =
        AdroitCli::try_parse_from(["door", "mpc", "--config", file.to_str().unwrap()]).unwrap();
    let e = apprentice::cli::adroit::load_config(AdroitKind::Door, &cli.common, &cli.command)
        .unwrap_err()
        .to_string();
    assert!(e.contains("run.push = 2"), "{e}");
    let cli = AdroitCli::try_parse_from(["door", "dagger", "--expert", "tvlg"]).unwrap();
    let e = apprentice::cli::adroit::load_config(AdroitKind::Door, &cli.common, &cli.command)
        .unwrap_err()
        .to_string();
    assert!(e.contains("run.expert = tvlg"), "{e}");
    // An unknown key is still refused.
    std::fs::write(&file, "[run]\npushh = 2.0\n").unwrap();
    let cli =
        AdroitCli::try_parse_from(["door", "mpc", "--config", file.to_str().unwrap()]).unwrap();
    assert!(
        apprentice::cli::adroit::load_config(AdroitKind::Door, &cli.common, &cli.command)
            .unwrap_err()
            .to_string()
            .contains("pushh")
    );
}

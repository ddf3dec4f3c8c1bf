//! Checkpoints, datasets (numpy reads them), corrupt inputs, and DAgger against behaviour
//! cloning with the same label budget on peg2d.

mod common;

use std::path::PathBuf;

use apprentice::io::checkpoint::{
    Architecture, CheckpointError, load_policy, load_policy_expecting, save_policy,
};
use apprentice::io::dataset::{Dataset, DatasetError, EpisodeRecord};
use apprentice::nn::{Activation, GaussianPolicy, Normalization, PolicyWorkspace};
use apprentice::sim::{Data, Model, State};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("apprentice-learn-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn trained_looking_policy() -> GaussianPolicy<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut p =
        GaussianPolicy::<f32>::new(5, 3, &[16, 8], Activation::Tanh, -0.7, &mut rng).unwrap();
    for v in p.params.iter_mut() {
        *v = rng.random_range(-1.0..1.0);
    }
    p.set_normalization(Normalization {
        in_shift: vec![0.1, 0.2, 0.3, 0.4, 0.5],
        in_scale: vec![1.0, 2.0, 0.5, 0.25, 3.0],
        out_shift: vec![-1.0, 0.0, 1.0],
        out_scale: vec![0.5, 1.5, 2.5],
    })
    .unwrap();
    p
}

#[test]
fn checkpoint_round_trip_is_exact() {
    let dir = scratch("ckpt");
    let path = dir.join("policy.safetensors");
    let policy = trained_looking_policy();
    save_policy(
        &path,
        &policy,
        Some("peg2d"),
        serde_json::json!({"note": "test"}),
    )
    .unwrap();
    assert!(dir.join("policy.json").is_file(), "sidecar metadata");
    let (loaded, meta) = load_policy(&path).unwrap();
    assert_eq!(loaded.params, policy.params);
    assert_eq!(meta.hidden, vec![16, 8]);
    assert_eq!(meta.task.as_deref(), Some("peg2d"));
    let mut ws = PolicyWorkspace::default();
    let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
    let obs = [0.3, -0.2, 1.0, 0.5, -1.5];
    policy.act(&obs, &mut a, &mut ws).unwrap();
    loaded.act(&obs, &mut b, &mut ws).unwrap();
    assert_eq!(a, b);
}

#[test]
fn checkpoint_into_another_architecture_names_the_mismatch() {
    let dir = scratch("mismatch");
    let path = dir.join("policy.safetensors");
    save_policy(
        &path,
        &trained_looking_policy(),
        None,
        serde_json::Value::Null,
    )
    .unwrap();
    let expected = Architecture {
        obs_dim: 5,
        act_dim: 3,
        hidden: vec![64, 64],
        activation: Activation::Tanh,
    };
    match load_policy_expecting(&path, &expected) {
        Err(CheckpointError::Mismatch {
            field,
            found,
            expected,
            ..
        }) => {
            assert_eq!(field, "hidden");
            assert_eq!(found, "[16, 8]");
            assert_eq!(expected, "[64, 64]");
        }
        other => panic!("expected a mismatch, got {other:?}"),
    }
    let wrong_obs = Architecture {
        obs_dim: 7,
        hidden: vec![16, 8],
        ..expected
    };
    let err = load_policy_expecting(&path, &wrong_obs).unwrap_err();
    assert!(
        err.to_string().contains("obs_dim is 5, expected 7"),
        "{err}"
    );
}

#[test]
fn truncated_or_garbage_checkpoints_are_errors() {
    let dir = scratch("corrupt-ckpt");
    let path = dir.join("policy.safetensors");
    save_policy(
        &path,
        &trained_looking_policy(),
        None,
        serde_json::Value::Null,
    )
    .unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let truncated = dir.join("truncated.safetensors");
    std::fs::write(&truncated, &bytes[..bytes.len() - 40]).unwrap();
    assert!(matches!(
        load_policy(&truncated),
        Err(CheckpointError::Corrupt { .. })
    ));
    let garbage = dir.join("garbage.safetensors");
    std::fs::write(&garbage, b"not a checkpoint at all").unwrap();
    assert!(matches!(
        load_policy(&garbage),
        Err(CheckpointError::Corrupt { .. })
    ));
    assert!(matches!(
        load_policy(&dir.join("missing.safetensors")),
        Err(CheckpointError::Io { .. })
    ));
}

fn episode(
    rng: &mut ChaCha8Rng,
    steps: usize,
    condition: usize,
    terminated: bool,
) -> EpisodeRecord {
    EpisodeRecord {
        observations: (0..steps * 4)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect(),
        actions: (0..steps * 2)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect(),
        rewards: (0..steps).map(|_| rng.random_range(-5.0..0.0)).collect(),
        terminated,
        initial_state: (0..6).map(|i| i as f64 * 0.5).collect(),
        condition,
        success: condition % 2 == 0,
    }
}

fn small_dataset() -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut d = Dataset::new(
        4,
        2,
        6,
        serde_json::json!({"task": "test", "expert": "tvlg"}),
    );
    d.push(episode(&mut rng, 7, 0, false)).unwrap();
    d.push(episode(&mut rng, 3, 1, true)).unwrap();
    d
}

#[test]
fn dataset_round_trip_and_append() {
    let dir = scratch("dataset");
    let path = dir.join("demos.npz");
    let d = small_dataset();
    d.save(&path).unwrap();
    let loaded = Dataset::load(&path).unwrap();
    assert_eq!(loaded.episodes(), d.episodes());
    assert_eq!(loaded.metadata["task"], "test");
    // Appending keeps the old episodes and adds the new ones.
    let mut more = Dataset::new(4, 2, 6, serde_json::Value::Null);
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    more.push(episode(&mut rng, 5, 2, false)).unwrap();
    let total = more.append_to_file(&path).unwrap();
    assert_eq!(total.episodes().len(), 3);
    let reloaded = Dataset::load(&path).unwrap();
    assert_eq!(&reloaded.episodes()[..2], d.episodes());
    assert_eq!(reloaded.episodes()[2], more.episodes()[0]);
    // Wrong dimensions are refused and leave the file as it was.
    let mut other = Dataset::new(5, 2, 6, serde_json::Value::Null);
    other
        .push(EpisodeRecord {
            observations: vec![0.0; 5],
            actions: vec![0.0; 2],
            rewards: vec![0.0],
            initial_state: vec![0.0; 6],
            ..Default::default()
        })
        .unwrap();
    assert!(matches!(
        other.append_to_file(&path),
        Err(DatasetError::Dimension(_))
    ));
    assert_eq!(Dataset::load(&path).unwrap().episodes().len(), 3);
}

/// A dataset without initial states (state_dim 0, as from a source that has no full task state)
/// saves and loads.
#[test]
fn a_dataset_without_states_round_trips() {
    let dir = scratch("dataset-stateless");
    let path = dir.join("demos.npz");
    let mut d = Dataset::new(2, 1, 0, serde_json::Value::Null);
    d.push(EpisodeRecord {
        observations: vec![0.5, -0.5, 1.0, 2.0],
        actions: vec![1.0, -1.0],
        rewards: vec![0.0, 1.0],
        ..Default::default()
    })
    .unwrap();
    d.save(&path).unwrap();
    assert_eq!(Dataset::load(&path).unwrap().episodes(), d.episodes());
}

/// A Python 3 with numpy: $APPRENTICE_PYTHON, /usr/bin/python3 or python3 on PATH.
fn python_with_numpy() -> PathBuf {
    let candidates: Vec<PathBuf> = std::env::var_os("APPRENTICE_PYTHON")
        .map(PathBuf::from)
        .into_iter()
        .chain([PathBuf::from("/usr/bin/python3"), PathBuf::from("python3")])
        .collect();
    for c in &candidates {
        let ok = std::process::Command::new(c)
            .args(["-c", "import numpy"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false);
        if ok {
            return c.clone();
        }
    }
    panic!(
        "no python3 with numpy among {candidates:?}: `bash scripts/install-deps` installs python3-numpy"
    );
}

#[test]
fn numpy_reads_our_datasets() {
    let dir = scratch("numpy");
    let path = dir.join("demos.npz");
    let d = small_dataset();
    d.save(&path).unwrap();
    let script = r#"
import json, sys
import numpy as np
d = np.load(sys.argv[1])
meta = json.loads(d["metadata_json"].tobytes())
assert d["observations"].shape == (10, 4), d["observations"].shape
assert d["observations"].dtype == np.float64
assert d["actions"].shape == (10, 2)
assert d["rewards"].shape == (10,)
assert d["terminated"].dtype == np.bool_ and d["terminated"].sum() == 1 and d["terminated"][9]
assert d["truncated"].sum() == 1 and d["truncated"][6]
assert list(d["episode_starts"]) == [0, 7] and list(d["episode_lengths"]) == [7, 3]
assert d["initial_states"].shape == (2, 6)
assert list(d["conditions"]) == [0, 1] and list(d["success"]) == [True, False]
assert meta["task"] == "test" and meta["obs_dim"] == 4
print(repr(float(d["observations"][3, 2])), repr(float(d["rewards"].sum())))
"#;
    let out = std::process::Command::new(python_with_numpy())
        .args(["-c", script])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let mut numbers = text.split_whitespace().map(|v| v.parse::<f64>().unwrap());
    assert_eq!(
        numbers.next().unwrap(),
        d.episodes()[0].observations[3 * 4 + 2]
    );
    let reward_sum: f64 = d.episodes().iter().flat_map(|e| e.rewards.iter()).sum();
    assert!((numbers.next().unwrap() - reward_sum).abs() < 1e-12);
}

#[test]
fn corrupt_datasets_are_clear_errors() {
    let dir = scratch("corrupt-npz");
    let path = dir.join("demos.npz");
    small_dataset().save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    for cut in [bytes.len() / 2, bytes.len() - 10, 30] {
        let truncated = dir.join(format!("truncated-{cut}.npz"));
        std::fs::write(&truncated, &bytes[..cut]).unwrap();
        let err = Dataset::load(&truncated).unwrap_err();
        assert!(
            matches!(err, DatasetError::Corrupt { .. }),
            "cut {cut}: {err}"
        );
    }
    // Arrays of the wrong shape: rewards shorter than the observations.
    let wrong = dir.join("wrong-shape.npz");
    {
        use npyz::WriterBuilder;
        let mut npz = npyz::npz::NpzWriter::create(&wrong).unwrap();
        let opts = zip::write::FileOptions::default;
        let meta = br#"{"obs_dim": 4, "act_dim": 2, "state_dim": 6}"#;
        macro_rules! arr {
            ($name:expr, $shape:expr, $vals:expr) => {{
                let mut w = npz
                    .array($name, opts())
                    .unwrap()
                    .default_dtype()
                    .shape($shape)
                    .begin_nd()
                    .unwrap();
                w.extend($vals).unwrap();
                w.finish().unwrap();
            }};
        }
        arr!("metadata_json", &[meta.len() as u64], meta.iter().copied());
        arr!("observations", &[3, 4], vec![0.0f64; 12]);
        arr!("actions", &[3, 2], vec![0.0f64; 6]);
        arr!("rewards", &[2], vec![0.0f64; 2]);
        arr!("terminated", &[3], vec![false; 3]);
        arr!("truncated", &[3], vec![false; 3]);
        arr!("episode_starts", &[1], vec![0i64]);
        arr!("episode_lengths", &[1], vec![3i64]);
        arr!("initial_states", &[1, 6], vec![0.0f64; 6]);
        arr!("conditions", &[1], vec![0i64]);
        arr!("success", &[1], vec![true]);
        npz.zip_writer().finish().unwrap();
    }
    let err = Dataset::load(&wrong).unwrap_err();
    assert!(err.to_string().contains("array shapes disagree"), "{err}");
    assert!(matches!(
        Dataset::load(&dir.join("missing.npz")),
        Err(DatasetError::Io { .. })
    ));
    // An episode of the wrong shape is refused before it reaches a file.
    let mut d = small_dataset();
    let bad = EpisodeRecord {
        observations: vec![0.0; 7],
        actions: vec![0.0; 2],
        rewards: vec![0.0],
        initial_state: vec![0.0; 6],
        ..Default::default()
    };
    assert!(matches!(d.push(bad), Err(DatasetError::Dimension(_))));
}

#[test]
fn flat_state_round_trips() {
    let model = Model::from_xml_str(common::FREE_BODY).unwrap();
    let mut data = Data::new(&model).unwrap();
    data.qvel_mut()[2] = 1.5;
    data.step(&model).unwrap();
    let state = data.state();
    let flat = state.to_flat();
    assert_eq!(flat.len(), State::flat_len(&model.sizes()));
    assert_eq!(State::from_flat(&model, &flat).unwrap(), state);
    assert!(State::from_flat(&model, &flat[1..]).is_err());
}

/// DAgger against behaviour cloning on peg2d at the same budget of expert labels (4 iterations
/// × 4 episodes × 100 steps): both start from the same expert episodes (β₀ = 1), then DAgger
/// collects under its learner — the states differ from BC's, the labels are still the
/// expert's, and the budget is the same.
///
/// Which learner ends ahead is not asserted: at these budgets and 20 evaluation episodes the
/// order of the two success rates changes with the budget and the seed (docs/results.md).
#[test]
fn dagger_collects_expert_labels_at_the_learners_states_on_peg2d() {
    use apprentice::control::mpc::MpcSettings;
    use apprentice::env::VecEnv;
    use apprentice::learn::dagger::{DaggerSettings, dagger};
    use apprentice::learn::experts::{ExpertKind, PlannedExperts};
    use apprentice::task::PlanningTask;
    use apprentice::task::peg::{Peg, PegKind};

    let task = Peg::new(PegKind::Planar, common::project_model("peg2d")).unwrap();
    let experts = PlannedExperts::plan(
        &task,
        task.ilqg_settings(),
        1.0,
        MpcSettings::default(),
        |c, success| assert!(success, "the expert's own plan inserts the peg ({c})"),
    )
    .unwrap();
    let settings = DaggerSettings {
        iterations: 4,
        episodes_per_iteration: 4,
        eval_episodes: 4,
        ..DaggerSettings::default()
    };
    let mut envs = VecEnv::new(&task, 2).unwrap();
    let make = || experts.policy(ExpertKind::Tvlg);
    let mut run = |s: &DaggerSettings| {
        dagger(&mut envs, &make, s, 7, None, |_, _| {
            std::ops::ControlFlow::Continue(())
        })
        .unwrap()
    };
    let d = run(&settings);
    let b = run(&settings.as_bc());
    let (dl, bl) = (d.reports.last().unwrap(), b.reports.last().unwrap());
    assert_eq!(dl.labels, bl.labels, "same label budget");
    assert_eq!(d.dataset.steps(), 1600);
    let (de, be) = (d.dataset.episodes(), b.dataset.episodes());
    assert_eq!(
        &de[..4],
        &be[..4],
        "iteration 0 is the expert's alone in both"
    );
    for (x, y) in de[4..].iter().zip(&be[4..]) {
        assert_eq!(x.initial_state, y.initial_state, "the same episode starts");
        assert_ne!(x.observations, y.observations, "DAgger's learner drove");
    }
    assert_eq!(
        d.reports.iter().map(|r| r.beta).collect::<Vec<_>>(),
        [1.0, 0.5, 0.25, 0.125]
    );
    assert!(b.reports.iter().all(|r| r.beta == 1.0));
}

/// A DAgger run stopped after its first iteration and resumed from its state directory ends
/// with exactly the numbers of an uninterrupted run — and of a run on another thread count.
#[test]
fn dagger_resumes_exactly_from_its_state_directory() {
    use std::ops::ControlFlow;

    use apprentice::control::mpc::MpcSettings;
    use apprentice::env::VecEnv;
    use apprentice::learn::dagger::{DaggerSettings, dagger};
    use apprentice::learn::experts::{ExpertKind, PlannedExperts};
    use apprentice::task::pendulum::Pendulum;
    use apprentice::task::{PlanningTask, ResetNoise};

    let mut task = Pendulum::new(common::project_model("pendulum")).unwrap();
    task.set_reset_noise(ResetNoise {
        qpos_std: 0.1,
        qvel_std: 0.1,
    })
    .unwrap();
    let settings = DaggerSettings {
        iterations: 3,
        episodes_per_iteration: 2,
        epochs_per_iteration: 5,
        eval_episodes: 2,
        ..DaggerSettings::default()
    };
    let experts = PlannedExperts::plan(
        &task,
        task.ilqg_settings(),
        1.0,
        MpcSettings::default(),
        |_, _| {},
    )
    .unwrap();
    let make = || experts.policy(ExpertKind::Tvlg);
    let mut envs = VecEnv::new(&task, 2).unwrap();
    let mut one_env = VecEnv::new(&task, 1).unwrap();
    let whole = dagger(&mut envs, &make, &settings, 3, None, |_, _| {
        ControlFlow::Continue(())
    })
    .unwrap();
    let serial = dagger(&mut one_env, &make, &settings, 3, None, |_, _| {
        ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(
        serial.reports, whole.reports,
        "one worker or two: the same run"
    );
    let dir = scratch("resume");
    let first = dagger(&mut envs, &make, &settings, 3, Some(&dir), |_, _| {
        ControlFlow::Break(())
    })
    .unwrap();
    assert!(!first.complete);
    assert_eq!(first.reports.len(), 1);
    let resumed = dagger(&mut envs, &make, &settings, 3, Some(&dir), |_, _| {
        ControlFlow::Continue(())
    })
    .unwrap();
    assert!(resumed.complete);
    assert_eq!(resumed.resumed_iterations, 1);
    assert_eq!(resumed.reports, whole.reports);
    assert_eq!(resumed.policy.policy.params, whole.policy.policy.params);
    assert_eq!(resumed.dataset.episodes(), whole.dataset.episodes());
    // Another seed on the same directory is refused.
    let err = dagger(&mut envs, &make, &settings, 4, Some(&dir), |_, _| {
        ControlFlow::Continue(())
    })
    .err()
    .expect("a mismatched resume is an error");
    assert!(err.to_string().contains("seed"), "{err}");
    // So is another expert.
    let mpc = || experts.policy(ExpertKind::Mpc);
    let err = dagger(&mut envs, &mpc, &settings, 3, Some(&dir), |_, _| {
        ControlFlow::Continue(())
    })
    .err()
    .expect("another expert on the same directory is an error");
    assert!(err.to_string().contains("expert"), "{err}");
}

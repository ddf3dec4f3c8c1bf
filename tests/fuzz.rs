//! Property tests over everything that reads user input: the dataset (.npz), checkpoint
//! (safetensors) and config (TOML) loaders and the MJCF parser. Each gets random bytes and
//! mutations of a valid file (bit flips, truncation, spliced garbage); each must return a value
//! or an error, never panic or abort. A fixed number of cases from a fixed seed, so CI runs
//! the same inputs every time (`FUZZ_CASES` raises the count locally).

use std::path::{Path, PathBuf};

use apprentice::io::checkpoint::{load_policy, save_policy};
use apprentice::io::dataset::{Dataset, EpisodeRecord};
use apprentice::nn::{Activation, GaussianPolicy};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use rand::SeedableRng;

fn runner() -> TestRunner {
    let cases = std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(96);
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("apprentice-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A mutation of `bytes`: a few bytes overwritten, then a cut at some length.
fn mutation() -> impl Strategy<Value = (Vec<(usize, u8)>, Option<usize>)> {
    (
        prop::collection::vec((any::<usize>(), any::<u8>()), 0..8),
        prop::option::of(any::<usize>()),
    )
}

fn mutate(bytes: &[u8], edits: &[(usize, u8)], cut: Option<usize>) -> Vec<u8> {
    let mut out = bytes.to_vec();
    for &(at, b) in edits {
        if !out.is_empty() {
            let i = at % out.len();
            out[i] = b;
        }
    }
    if let Some(c) = cut {
        out.truncate(c % (out.len() + 1));
    }
    out
}

fn valid_dataset(path: &Path) -> Vec<u8> {
    let mut d = Dataset::new(3, 2, 4, serde_json::json!({"task": "fuzz"}));
    for e in 0..2 {
        d.push(EpisodeRecord {
            observations: (0..15).map(|i| i as f64 * 0.1).collect(),
            actions: (0..10).map(|i| i as f64 * -0.1).collect(),
            rewards: vec![-1.0; 5],
            terminated: e == 0,
            initial_state: vec![0.5; 4],
            condition: e,
            success: e == 1,
        })
        .unwrap();
    }
    d.save(path).unwrap();
    std::fs::read(path).unwrap()
}

#[test]
fn the_dataset_loader_never_panics() {
    let path = scratch("valid.npz");
    let valid = valid_dataset(&path);
    assert!(Dataset::load(&path).is_ok());
    let target = scratch("mutated.npz");
    let strategy = prop_oneof![
        mutation().prop_map(move |(e, c)| mutate(&valid, &e, c)),
        prop::collection::vec(any::<u8>(), 0..2048),
    ];
    runner()
        .run(&strategy, |bytes| {
            std::fs::write(&target, &bytes).unwrap();
            let _ = Dataset::load(&target);
            Ok(())
        })
        .unwrap();
}

#[test]
fn an_npz_header_asking_for_terabytes_is_refused_before_allocating() {
    // A 1 KB archive whose `rewards` header claims 10^13 float64 values.
    let path = scratch("huge.npz");
    let valid = valid_dataset(&path);
    let (needle, forged) = (
        b"'shape': (10, ), }           ".as_slice(),
        b"'shape': (9999999999999, ), }".as_slice(),
    );
    assert_eq!(needle.len(), forged.len(), "the header keeps its length");
    let at = valid
        .windows(needle.len())
        .position(|w| w == needle)
        .expect("the rewards header");
    let mut bytes = valid.clone();
    bytes[at..at + needle.len()].copy_from_slice(forged);
    std::fs::write(&path, &bytes).unwrap();
    let e = Dataset::load(&path)
        .expect_err("an absurd shape")
        .to_string();
    assert!(
        e.contains("shape") || e.contains("CRC") || e.contains("invalid"),
        "{e}"
    );
}

fn valid_checkpoint(path: &Path) -> Vec<u8> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let policy = GaussianPolicy::<f32>::new(3, 2, &[4], Activation::Tanh, -0.5, &mut rng).unwrap();
    save_policy(path, &policy, Some("fuzz"), serde_json::Value::Null).unwrap();
    std::fs::read(path).unwrap()
}

#[test]
fn the_checkpoint_loader_never_panics() {
    let path = scratch("valid.safetensors");
    let valid = valid_checkpoint(&path);
    assert!(load_policy(&path).is_ok());
    let target = scratch("mutated.safetensors");
    let strategy = prop_oneof![
        mutation().prop_map(move |(e, c)| mutate(&valid, &e, c)),
        prop::collection::vec(any::<u8>(), 0..1024),
    ];
    runner()
        .run(&strategy, |bytes| {
            std::fs::write(&target, &bytes).unwrap();
            let _ = load_policy(&target);
            Ok(())
        })
        .unwrap();
}

#[test]
fn checkpoint_metadata_asking_for_terabytes_is_refused_before_allocating() {
    let path = scratch("huge.safetensors");
    let valid = valid_checkpoint(&path);
    // The metadata JSON inside the header says the hidden layer has 2^36 units (the same
    // number of bytes as the 4 it replaces, padded with spaces the JSON parser skips).
    let needle = b"\\\"hidden\\\": [\\n    4\\n  ]";
    let at = valid
        .windows(needle.len())
        .position(|w| w == needle.as_slice())
        .expect("the hidden widths in the metadata");
    let forged = b"\\\"hidden\\\":[68719476736] ";
    assert_eq!(needle.len(), forged.len());
    let mut bytes = valid.clone();
    bytes[at..at + needle.len()].copy_from_slice(forged);
    std::fs::write(&path, &bytes).unwrap();
    let e = load_policy(&path).expect_err("an absurd width").to_string();
    assert!(e.contains("68719476736") && e.contains("shape"), "{e}");
}

#[test]
fn the_config_loader_never_panics() {
    use apprentice::cli::config::merge_text;
    use apprentice::cli::planning::PlanningConfig;
    use apprentice::task::peg::{Peg, PegKind};
    let peg = Peg::new(
        PegKind::Planar,
        apprentice::sim::Model::from_xml_path(apprentice::models::path("peg2d")).unwrap(),
    )
    .unwrap();
    let defaults = PlanningConfig::defaults_for(&peg);
    let valid = toml::to_string(&defaults).unwrap();
    let keys: Vec<String> = valid
        .lines()
        .filter_map(|l| l.split_once(" = ").map(|(k, _)| k.to_string()))
        .collect();
    let values = prop_oneof![
        any::<i64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        Just("nan".to_string()),
        Just("-inf".to_string()),
        Just("\"\"".to_string()),
        Just("[]".to_string()),
        Just("[0, 0]".to_string()),
        Just("{}".to_string()),
        "[a-z\\[\\]=\". ]{0,12}",
    ];
    let text = valid.clone();
    let strategy = prop_oneof![
        // One setting replaced by a value of any type and range.
        (0..keys.len(), values).prop_map(move |(k, v)| {
            text.lines()
                .map(|l| match l.split_once(" = ") {
                    Some((key, _)) if key == keys[k] => format!("{key} = {v}"),
                    _ => l.to_string(),
                })
                .collect::<Vec<_>>()
                .join("\n")
        }),
        mutation().prop_map(move |(e, c)| String::from_utf8_lossy(&mutate(
            valid.as_bytes(),
            &e,
            c
        ))
        .into_owned()),
    ];
    runner()
        .run(&strategy, |text| {
            let _ = merge_text(&defaults, &text, Path::new("fuzz.toml"));
            Ok(())
        })
        .unwrap();
}

const MJCF: &str = r#"<mujoco model="fuzz">
  <option timestep="0.01"/>
  <worldbody>
    <geom type="plane" size="1 1 0.1"/>
    <body name="arm" pos="0 0 0.5">
      <joint name="hinge" type="hinge" axis="0 1 0" limited="true" range="-90 90"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.04" mass="1"/>
      <site name="tip" pos="0.3 0 0"/>
    </body>
  </worldbody>
  <actuator>
    <motor joint="hinge" ctrllimited="true" ctrlrange="-1 1" gear="5"/>
  </actuator>
</mujoco>"#;

#[test]
fn the_mjcf_parser_never_aborts() {
    use apprentice::sim::{Data, Model};
    let valid = MJCF.as_bytes().to_vec();
    Model::from_xml_str(MJCF).unwrap();
    let strategy = prop_oneof![
        mutation().prop_map(move |(e, c)| mutate(&valid, &e, c)),
        // A number replaced by an extreme one.
        (
            0..6usize,
            prop_oneof![
                Just("nan"),
                Just("-1e308"),
                Just("1e308"),
                Just("0"),
                Just("-0.01"),
                Just("inf")
            ]
        )
            .prop_map(|(i, v)| {
                let numbers = ["0.01", "0.5", "0.3", "0.04", "-1 1", "5"];
                MJCF.replacen(numbers[i], v, 1).into_bytes()
            }),
    ];
    let file = scratch("mutated.xml");
    runner()
        .run(&strategy, |bytes| {
            // From a file (MuJoCo reads it) and from a string (through its virtual file system).
            std::fs::write(&file, &bytes).unwrap();
            let _ = Model::from_xml_path(&file);
            let xml = String::from_utf8_lossy(&bytes);
            if let Ok(model) = Model::from_xml_str(&xml) {
                let mut data = Data::new(&model).unwrap();
                for _ in 0..10 {
                    if data.step(&model).is_err() {
                        break;
                    }
                }
            }
            Ok(())
        })
        .unwrap();
}

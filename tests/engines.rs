//! Cross-engine agreement: smooth models under the same controls follow the same trajectory on
//! MuJoCo 2.2.2 and 4.0.1.
//!
//! `tests/data/engine2_trajectories.txt` holds the trajectories of MuJoCo 2.2.2 (the default
//! engine), written by this test with `APPRENTICE_WRITE_GOLDEN=1 cargo test --test engines`.
//! On 2.2.2 the test checks that they are reproduced exactly; on 4.0.1 (`--features mujoco4`)
//! that they agree within 1e-9 per step (max over qpos and qvel).
mod common;

use apprentice::sim::{Data, Model};
use common::project_model;

const GOLDEN: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/engine2_trajectories.txt"
);
const STEPS: usize = 300;

/// Deterministic, smooth controls in each model's range.
fn controls(name: &str, t: usize) -> f64 {
    let t = t as f64;
    match name {
        "pendulum" => 1.8 * (0.045 * t).sin(),
        _ => 0.7 * (0.031 * t).sin() + 0.25 * (0.11 * t).cos(),
    }
}

/// One line per step: `model step qpos... qvel...` with round-trip precision.
fn trajectory(name: &str) -> Vec<(String, Vec<f64>)> {
    let model: Model = project_model(name);
    let mut data = Data::new(&model).unwrap();
    data.qpos_mut()[model.nq() - 1] = 0.3; // start off the rest state
    (0..STEPS)
        .map(|t| {
            data.set_ctrl(&[controls(name, t)]).unwrap();
            data.step(&model).unwrap();
            let mut row = data.qpos().to_vec();
            row.extend_from_slice(data.qvel());
            (format!("{name} {t}"), row)
        })
        .collect()
}

fn render(rows: &[(String, Vec<f64>)]) -> String {
    rows.iter()
        .map(|(key, values)| {
            let values: Vec<String> = values.iter().map(|v| format!("{v:e}")).collect();
            format!("{key} {}\n", values.join(" "))
        })
        .collect()
}

fn parse(text: &str) -> Vec<(String, Vec<f64>)> {
    text.lines()
        .map(|line| {
            let mut parts = line.split_whitespace();
            let key = format!("{} {}", parts.next().unwrap(), parts.next().unwrap());
            (key, parts.map(|v| v.parse().unwrap()).collect())
        })
        .collect()
}

#[test]
fn smooth_models_agree_with_the_mujoco_2_2_2_trajectories() {
    let mut ours = trajectory("pendulum");
    ours.extend(trajectory("cartpole"));
    if std::env::var_os("APPRENTICE_WRITE_GOLDEN").is_some() {
        if cfg!(feature = "mujoco4") {
            panic!("the reference trajectories come from MuJoCo 2.2.2 (the default engine)");
        }
        std::fs::write(GOLDEN, render(&ours)).unwrap();
    }
    let golden = parse(&std::fs::read_to_string(GOLDEN).unwrap());
    assert_eq!(golden.len(), ours.len());
    let mut worst: f64 = 0.0;
    for ((key_ref, reference), (key, values)) in golden.iter().zip(&ours) {
        assert_eq!(key_ref, key);
        let diff = reference
            .iter()
            .zip(values)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        worst = worst.max(diff);
        if cfg!(feature = "mujoco4") {
            assert!(diff < 1e-9, "{key}: differs from MuJoCo 2.2.2 by {diff:e}");
        } else {
            assert_eq!(
                reference, values,
                "{key}: MuJoCo 2.2.2 no longer reproduces itself"
            );
        }
    }
    eprintln!("largest per-step difference from MuJoCo 2.2.2: {worst:e}");
    // The motion is not trivial: the pendulum swings through a large angle.
    let max_angle = ours[..STEPS]
        .iter()
        .map(|(_, v)| v[0].abs())
        .fold(0.0, f64::max);
    assert!(max_angle > 0.5, "{max_angle}");
}

#[test]
fn a_dropped_box_comes_to_rest_on_the_floor() {
    // Contact models are compared by outcome, not bit for bit: a box dropped from 0.3 m comes
    // to rest on the floor, its centre at its half-height 0.1 m, on either engine.
    let model = Model::from_xml_str(common::FREE_BODY).unwrap();
    let mut data = Data::new(&model).unwrap();
    data.qpos_mut()[2] = 0.3;
    data.qvel_mut()[3..6].copy_from_slice(&[0.4, -0.2, 0.6]);
    let steps = (1.5 / model.timestep()) as usize;
    data.step_n(&model, steps).unwrap();
    let z = data.qpos()[2];
    let speed = data.qvel()[..6].iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!((z - 0.1).abs() < 2e-3, "z = {z}");
    assert!(speed < 1e-2, "speed {speed}");
}

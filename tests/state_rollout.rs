//! State round trips, bit-exact replays, and parallel rollouts.
mod common;

use apprentice::sim::{Data, Model, RolloutSettings, SimError, State, rollout, rollout_sequential};
use common::{adroit_model, noisy_ctrl, project_model, settle};

fn replay(model: &Model, data: &mut Data, steps: usize, substeps: usize) -> Vec<f64> {
    let mut trace = Vec::new();
    let mut ctrl = vec![0.0; model.nu()];
    for t in 0..steps {
        noisy_ctrl(model, t + 1000, 0.3, &mut ctrl);
        data.control_step(model, &ctrl, substeps).unwrap();
        trace.extend_from_slice(data.qpos());
        trace.extend_from_slice(data.qvel());
        trace.extend_from_slice(data.act());
        trace.push(data.time());
    }
    trace
}

#[test]
fn state_round_trip_is_exact() {
    let model = adroit_model("relocate");
    let mut data = Data::new(&model).unwrap();
    settle(&model, &mut data, 50, 0.2);
    data.qfrc_applied_mut()[3] = 0.25;
    data.xfrc_applied_mut()[7] = -1.5;
    let state = data.state();
    let mut other = Data::new(&model).unwrap();
    other.restore_state(&model, &state).unwrap();
    assert_eq!(other.state(), state);
    let mut reused = State::zeros(&model);
    other.save_state(&mut reused);
    assert_eq!(reused, state);
}

#[test]
fn restoring_a_state_replays_bit_for_bit_in_contact() {
    for (model, substeps) in [
        (adroit_model("relocate"), 5),
        (project_model("cartpole"), 1),
    ] {
        let mut data = Data::new(&model).unwrap();
        settle(&model, &mut data, 150, 0.3);
        let saved = data.state();
        let first = replay(&model, &mut data, 50, substeps);
        // Scramble the Data (including the warm start), then restore and replay.
        settle(&model, &mut data, 37, 0.9);
        data.restore_state(&model, &saved).unwrap();
        let second = replay(&model, &mut data, 50, substeps);
        assert_eq!(first, second, "{}", model.source());
        // A fresh Data gives the same trajectory too.
        let mut fresh = Data::new(&model).unwrap();
        fresh.restore_state(&model, &saved).unwrap();
        assert_eq!(first, replay(&model, &mut fresh, 50, substeps));
    }
}

#[test]
fn without_the_warmstart_a_contact_replay_differs() {
    // Shows that qacc_warmstart is really part of the state (the replay test is not vacuous):
    // with an iterative solver (PGS) that stops before full convergence, the warm start
    // changes the contact forces.
    let xml = common::FREE_BODY.replace(
        r#"integrator="Euler""#,
        r#"integrator="Euler" solver="PGS" iterations="3""#,
    );
    let model = Model::from_xml_str(&xml).unwrap();
    let mut data = Data::new(&model).unwrap();
    data.qvel_mut()[3..6].copy_from_slice(&[0.5, -0.3, 0.8]);
    settle(&model, &mut data, 60, 0.3);
    assert!(data.ncon() > 0);
    let saved = data.state();
    let first = replay(&model, &mut data, 20, 1);
    data.restore_state(&model, &saved).unwrap();
    let again = replay(&model, &mut data, 20, 1);
    assert!(first == again, "restored replay differs");
    let mut cold = saved.clone();
    cold.qacc_warmstart.iter_mut().for_each(|v| *v = 0.0);
    data.restore_state(&model, &cold).unwrap();
    let cold_replay = replay(&model, &mut data, 20, 1);
    assert!(first != cold_replay, "the warm start made no difference");
}

fn random_law(seed: u64) -> impl Fn(usize, usize, &Model, &Data, &mut [f64]) + Sync {
    move |rollout, step, model, _data, ctrl| {
        for (j, c) in ctrl.iter_mut().enumerate() {
            let (lo, hi) = model.ctrl_range(j).unwrap().unwrap_or((-1.0, 1.0));
            let z = apprentice::seeds::uniform(seed, rollout as u64, step as u64, j as u64);
            *c = 0.5 * (lo + hi) + 0.5 * (hi - lo) * z;
        }
    }
}

#[test]
fn parallel_rollouts_equal_sequential_whatever_the_thread_count() {
    let model = adroit_model("hammer");
    let mut data = Data::new(&model).unwrap();
    let initial: Vec<State> = (0..7)
        .map(|i| {
            data.reset(&model).unwrap();
            data.qpos_mut()[0] = 0.01 * i as f64;
            data.state()
        })
        .collect();
    let settings = RolloutSettings {
        steps: 20,
        substeps: 5,
        record: true,
    };
    let law = random_law(7);
    let sequential = rollout_sequential(&model, &initial, &law, settings).unwrap();
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let parallel = pool
            .install(|| rollout(&model, &initial, &law, settings))
            .unwrap();
        assert_eq!(parallel, sequential, "{threads} threads");
    }
    let r = &sequential[3];
    assert_eq!(r.steps_done, 20);
    assert!(r.error.is_none());
    assert_eq!(r.qpos.len(), 21 * model.nq());
    assert_eq!(r.ctrl.len(), 20 * model.nu());
    // Different rollouts got different noise.
    assert_ne!(sequential[0].ctrl, sequential[1].ctrl);
}

#[test]
fn a_failing_rollout_reports_its_error_and_the_others_go_on() {
    let model = project_model("cartpole");
    let data = Data::new(&model).unwrap();
    let initial = vec![data.state(); 4];
    let law = |rollout: usize, step: usize, _: &Model, _: &Data, ctrl: &mut [f64]| {
        ctrl[0] = if rollout == 2 && step == 5 {
            f64::NAN
        } else {
            0.3
        };
    };
    let settings = RolloutSettings {
        steps: 10,
        substeps: 2,
        record: true,
    };
    let out = rollout(&model, &initial, &law, settings).unwrap();
    assert!(matches!(out[2].error, Some(SimError::NonFinite { .. })));
    assert_eq!(out[2].steps_done, 5);
    for i in [0, 1, 3] {
        assert!(out[i].error.is_none());
        assert_eq!(out[i].steps_done, 10);
    }
}

#[test]
fn forward_after_restore_keeps_the_replay_exact() {
    // Rollouts call forward() after restoring their initial state (so the control law sees
    // current kinematics); that must not disturb the replay.
    let model = adroit_model("relocate");
    let mut data = Data::new(&model).unwrap();
    settle(&model, &mut data, 150, 0.3);
    let saved = data.state();
    let first = replay(&model, &mut data, 20, 5);
    // A plain forward() overwrites the warm start with the new qacc in MuJoCo 2.2.2 (MuJoCo 4
    // copies it at the end of the step instead) ...
    data.restore_state(&model, &saved).unwrap();
    data.forward(&model).unwrap();
    let after = data.state();
    if !cfg!(feature = "mujoco4") {
        assert_ne!(after.qacc_warmstart, saved.qacc_warmstart);
    }
    assert_eq!(after.qpos, saved.qpos);
    // ... restore_state_and_forward computes the kinematics and keeps the state exact.
    data.restore_state_and_forward(&model, &saved).unwrap();
    assert_eq!(data.state(), saved, "the state changed");
    let tip = data.site_xpos().to_vec();
    assert!(first == replay(&model, &mut data, 20, 5));
    let mut fresh = Data::new(&model).unwrap();
    fresh.restore_state_and_forward(&model, &saved).unwrap();
    assert_eq!(fresh.site_xpos(), &tip[..]);
}

//! GPS's swimming, walking and octopus-arm tasks on our own models: each model loads on the
//! engine (every range with an explicit `limited`), steps, linearizes (finite, non-trivial
//! derivatives), and iLQG plans its task to success from the task's start state.
mod common;

use apprentice::sim::linearize::{FdSettings, Linearization, Linearizer, NoResidual};
use apprentice::sim::{Data, Model};
use apprentice::task::octopus::Octopus;
use apprentice::task::swimmer::Swimmer;
use apprentice::task::walker::Walker;
use apprentice::task::{PlanningTask, plan};

/// Steps the model under mid-range controls, then linearizes one control step there: A and
/// B finite, B not zero (every actuator moves something).
fn steps_and_linearizes(model: &Model, substeps: usize) {
    let mut data = Data::new(model).unwrap();
    let ranges = model.ctrl_ranges();
    let ctrl: Vec<f64> = ranges
        .iter()
        .map(|r| r.map_or(0.0, |(lo, hi)| lo + 0.7 * (hi - lo)))
        .collect();
    for _ in 0..50 {
        data.control_step(model, &ctrl, substeps).unwrap();
    }
    assert!(data.qpos().iter().all(|q| q.is_finite()));
    let state = data.state();
    let mut lin = Linearizer::new(
        model,
        FdSettings {
            substeps,
            ..FdSettings::default()
        },
    )
    .unwrap();
    let mut out = Linearization::new(model, 0);
    lin.linearize(model, &state, &ctrl, &NoResidual, &mut out)
        .unwrap();
    assert!(out.a.iter().chain(&out.b).all(|v| v.is_finite()));
    let (nx, nu) = (2 * model.nv(), model.nu());
    for j in 0..nu {
        let column = (0..nx).map(|i| out.b[i * nu + j].abs()).fold(0.0, f64::max);
        assert!(column > 1e-9, "actuator {j} moves nothing");
    }
}

/// iLQG plans `task` to success, its final figure below `max_distance`.
fn plans<T: PlanningTask>(mut task: T, max_distance: f64) {
    let settings = task.ilqg_settings();
    let p = plan(&mut task, settings, 1.0).unwrap();
    let final_state = p.states.last().unwrap();
    eprintln!(
        "{}: {:?}, {} iterations, measures {:?}",
        task.name(),
        p.outcome.status,
        p.stats.len(),
        p.measures
    );
    assert!(p.success, "{}: {:?}", task.name(), p.measures);
    let d = task.target_distance(final_state).unwrap();
    assert!(d < max_distance, "{}: {d}", task.name());
    // Not already there at the start.
    assert!(!task.success(&task.initial_state()));
}

#[test]
fn the_swimmer_swims_to_its_target() {
    let model = common::project_model("swimmer");
    assert_eq!((model.nq(), model.nv(), model.nu()), (5, 5, 2));
    steps_and_linearizes(&model, 5);
    plans(Swimmer::new(model).unwrap(), 0.1);
}

#[test]
fn the_walker_walks_without_falling() {
    let model = common::project_model("walker");
    assert_eq!((model.nq(), model.nv(), model.nu()), (9, 9, 6));
    steps_and_linearizes(&model, 4);
    // At least half of the 1.6 m the target speed asks for in 2 s.
    plans(Walker::new(model).unwrap(), 0.8);
}

#[test]
fn the_octopus_arm_reaches_its_target() {
    let model = common::project_model("octopus");
    // 25 degrees of freedom, a 50-dimensional state, 25 muscles and motors.
    assert_eq!((model.nq(), model.nv(), model.nu()), (25, 25, 25));
    steps_and_linearizes(&model, 5);
    plans(Octopus::new(model).unwrap(), 0.1);
}

//! MPC holds the cartpole upright under random pushes and sensor noise.
mod common;

use apprentice::control::mpc::{Disturbances, Mpc, MpcSettings, run_mpc};
use apprentice::task::PlanningTask;
use apprentice::task::cartpole::Cartpole;
use common::project_model;

fn wrap(angle: f64) -> f64 {
    (angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[test]
fn mpc_holds_the_cartpole_upright_under_pushes() {
    let model = project_model("cartpole");
    let mut task = Cartpole::new(model.clone()).unwrap();
    task.start_upright = true;
    task.set_horizon(60);
    let problem = task.problem().unwrap();
    let mut mpc = Mpc::new(problem, MpcSettings::default()).unwrap();
    let steps = 500;
    // The binaries' schedule: 1.5 N·m on the pole's hinge for 5 steps every 100, sensor noise.
    let Disturbances { pushes, mut noise } = Disturbances::on_dofs(11, steps, &[1], 1.5, 5e-4);
    assert_eq!(pushes.pushes.len(), 5);
    let report = run_mpc(
        &model,
        &mut mpc,
        steps,
        |step, d| pushes.apply(step, d),
        |_, state| noise.apply(state),
    )
    .unwrap();
    let nq = model.nq();
    let worst = (0..=steps)
        .map(|t| wrap(report.qpos[t * nq + 1] - std::f64::consts::PI).abs())
        .fold(0.0, f64::max);
    let last = wrap(report.qpos[steps * nq + 1] - std::f64::consts::PI).abs();
    eprintln!(
        "worst tilt {worst:.3} rad, final {last:.4}, cost {:.3}, realtime {:.1}x",
        report.cost, report.realtime_factor
    );
    assert!(worst < 0.5, "the pole fell: worst tilt {worst}");
    assert!(last < 0.1, "not upright at the end: {last}");
    assert!(report.ctrl.iter().all(|u| (-1.0..=1.0).contains(u)));
    // The pushes really disturbed it (the test is not vacuous).
    let after_push = (100..140)
        .map(|t| wrap(report.qpos[t * nq + 1] - std::f64::consts::PI).abs())
        .fold(0.0, f64::max);
    assert!(after_push > 0.015, "{after_push}");
}

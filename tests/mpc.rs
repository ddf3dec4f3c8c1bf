//! Both planners, through the one planner interface and the one MPC policy, hold the
//! cart-pole upright under the binaries' disturbance schedule (pushes and sensor noise).
mod common;

use apprentice::control::mpc::{Disturbances, MpcSettings, planner_for};
use apprentice::control::planner::PlannerKind;
use apprentice::env::TaskEnv;
use apprentice::learn::mpc::{MpcPolicy, run_disturbed};
use apprentice::task::cartpole::Cartpole;
use apprentice::task::{PlanningTask, ResetNoise};
use common::project_model;

fn wrap(angle: f64) -> f64 {
    (angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

fn hold_upright(kind: PlannerKind) {
    let model = project_model("cartpole");
    let mut task = Cartpole::new(model.clone()).unwrap();
    task.start_upright = true;
    task.set_horizon(60);
    let settings = MpcSettings {
        planner: kind,
        sampling: task.sampling_settings(),
        ..MpcSettings::default()
    };
    let planner = planner_for(task.problem().unwrap(), &settings).unwrap();
    let mut policy = MpcPolicy::new(planner, None, settings.warmup(), settings.per_step());
    let steps = 500;
    let mut env_task = task.clone();
    env_task.set_horizon(steps);
    env_task
        .set_reset_noise(ResetNoise {
            qpos_std: 0.0,
            qvel_std: 0.0,
        })
        .unwrap();
    let mut env = TaskEnv::new(env_task).unwrap();
    // The binaries' schedule: 1.5 N·m on the pole's hinge for 5 steps every 100, sensor noise.
    let mut disturbances = Disturbances::on_dofs(11, steps, &[1], 1.5, 5e-4);
    assert_eq!(disturbances.pushes.pushes.len(), 5);
    let run = run_disturbed(&mut env, &mut policy, 0, 0, &mut disturbances, |_, _, _| {
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(run.steps, steps);
    let nq = model.nq();
    let tilt = |t: usize| wrap(run.qpos[t * nq + 1] - std::f64::consts::PI).abs();
    let worst = (0..=steps).map(tilt).fold(0.0, f64::max);
    // The mean tilt over the run: the pole is held up between the pushes (both planners let
    // it swing by 0.1–0.2 rad after each).
    let mean = (0..=steps).map(tilt).sum::<f64>() / (steps + 1) as f64;
    eprintln!(
        "{kind:?}: worst tilt {worst:.3} rad, mean {mean:.4}, return {:.3}, realtime {:.1}x",
        run.episode_return, run.realtime_factor
    );
    assert!(worst < 0.5, "{kind:?}: the pole fell: worst tilt {worst}");
    assert!(mean < 0.1, "{kind:?}: not held upright: mean tilt {mean}");
    assert!(run.ctrl.iter().all(|u| (-1.0..=1.0).contains(u)));
    // The pushes really disturbed it (the test is not vacuous).
    let after_push = (100..140).map(tilt).fold(0.0, f64::max);
    assert!(after_push > 0.015, "{kind:?}: {after_push}");
}

#[test]
fn ilqg_mpc_holds_the_cartpole_upright_under_pushes() {
    hold_upright(PlannerKind::Ilqg);
}

#[test]
fn sampling_mpc_holds_the_cartpole_upright_under_pushes() {
    hold_upright(PlannerKind::Sampling);
}

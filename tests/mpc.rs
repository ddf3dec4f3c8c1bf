//! MPC holds the cartpole upright under random pushes and sensor noise.
mod common;

use apprentice::control::mpc::{Mpc, MpcSettings, run_mpc};
use apprentice::task::PlanningTask;
use apprentice::task::cartpole::Cartpole;
use common::project_model;
use rand::{Rng, SeedableRng};

fn wrap(angle: f64) -> f64 {
    (angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[test]
fn mpc_holds_the_cartpole_upright_under_pushes() {
    let model = project_model("cartpole");
    let mut task = Cartpole::new(model.clone()).unwrap();
    task.start_upright = true;
    task.set_horizon(60);
    let mut problem = task.problem().unwrap();
    let mut mpc = Mpc::new(&mut problem, MpcSettings::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let pushes: Vec<(usize, f64)> = (1..5)
        .map(|i| {
            (
                i * 100,
                rng.random_range(1.5..2.5) * if rng.random_bool(0.5) { 1.0 } else { -1.0 },
            )
        })
        .collect();
    let mut noise_rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
    let steps = 500;
    let report = run_mpc(
        &model,
        &mut mpc,
        steps,
        |step, d| {
            for &(at, torque) in &pushes {
                if (at..at + 5).contains(&step) {
                    d.qfrc_applied_mut()[1] = torque;
                }
            }
        },
        |_, state| {
            state.qpos[1] += noise_rng.random_range(-1e-3..1e-3);
        },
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

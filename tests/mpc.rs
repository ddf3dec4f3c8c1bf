//! MPC holds the cartpole upright under random pushes and sensor noise.
mod common;

use apprentice::control::cost::Term;
use apprentice::control::mpc::{Mpc, MpcSettings, run_mpc};
use apprentice::control::norm::Norm;
use apprentice::control::problem::Problem;
use apprentice::sim::linearize::FnResidual;
use apprentice::sim::{Data, Model};
use common::project_model;
use rand::{Rng, SeedableRng};

fn wrap(angle: f64) -> f64 {
    (angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[test]
fn mpc_holds_the_cartpole_upright_under_pushes() {
    let model = project_model("cartpole");
    let running = FnResidual::new(6, |_: &Model, d: &Data, r: &mut [f64]| {
        let th = d.qpos()[1];
        r[0] = d.qpos()[0];
        r[1] = 1.0 + th.cos();
        r[2] = th.sin();
        r[3] = d.qvel()[0];
        r[4] = d.qvel()[1];
        r[5] = d.ctrl()[0];
    });
    let terminal = FnResidual::new(5, |_: &Model, d: &Data, r: &mut [f64]| {
        let th = d.qpos()[1];
        r[0] = d.qpos()[0];
        r[1] = 1.0 + th.cos();
        r[2] = th.sin();
        r[3] = d.qvel()[0];
        r[4] = d.qvel()[1];
    });
    let mut data = Data::new(&model).unwrap();
    data.qpos_mut()[1] = std::f64::consts::PI - 0.1;
    let horizon = 60;
    let mut problem = Problem::new(
        &model,
        vec![
            Term::new("cart", 1, Norm::Quadratic, 0.1),
            Term::new("upright", 2, Norm::Quadratic, 5.0),
            Term::new("velocity", 2, Norm::Quadratic, 0.01),
            Term::new("effort", 1, Norm::Quadratic, 0.01),
        ],
        running,
        vec![
            Term::new("cart", 1, Norm::Quadratic, 1.0),
            Term::new("upright", 2, Norm::Quadratic, 50.0),
            Term::new("velocity", 2, Norm::Quadratic, 1.0),
        ],
        terminal,
        horizon,
        1,
        data.state(),
        vec![],
    )
    .unwrap();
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

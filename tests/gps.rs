//! Guided policy search with unknown dynamics (trajectory-centric): the sampled cost falls
//! over iterations under the fitted dynamics and the KL-constrained steps, and the peg goes in.

use apprentice::learn::gps::{GpsSettings, train};
use apprentice::sim::Model;
use apprentice::task::peg::{Peg, PegKind};

#[test]
fn gps_lowers_the_sampled_cost_and_inserts_the_peg_on_peg2d() {
    let model = Model::from_xml_path(apprentice::models::path("peg2d")).unwrap();
    let task = Peg::new(PegKind::Planar, model).unwrap();
    let settings = GpsSettings {
        iterations: 8,
        ..GpsSettings::default()
    };
    let run = train(&task, &settings, 0, |r| {
        eprintln!(
            "iteration {}: samples {}, mean cost {:.2}, KL {:.2}, η {:.3e}, step ×{:.2}, success {}, {:?}",
            r.iteration, r.samples, r.mean_cost, r.kl, r.eta, r.step_mult, r.success, r.measures
        )
    })
    .unwrap();
    let first = run.history[0].mean_cost;
    let best = run
        .history
        .iter()
        .map(|r| r.mean_cost)
        .fold(f64::INFINITY, f64::min);
    assert!(best < 0.8 * first, "first {first}, best {best}");
    assert_eq!(run.history.last().unwrap().samples, 40);
    // The peg goes in: a noise-free rollout of an updated controller meets the task's rule
    // (from the 5th iteration on MuJoCo 2.2.2, the 6th on 4.0.1).
    let first_success = run.history.iter().position(|r| r.success);
    assert!(
        first_success.is_some_and(|i| i <= 6),
        "{:?}",
        run.history.last()
    );
}

//! iLQG with general linear constraints C·u ≤ d on every knot's controls (through the QP trait).
mod common;

use apprentice::control::cost::Term;
use apprentice::control::ilqg::{Ilqg, IlqgSettings};
use apprentice::control::norm::Norm;
use apprentice::control::problem::Problem;
use apprentice::sim::linearize::FnResidual;
use apprentice::sim::{Data, Model};
use common::project_model;

type Res = FnResidual<Box<dyn Fn(&Model, &Data, &mut [f64]) + Sync>>;

/// The reaching arm brings its fingertip to the target site.
fn reach_problem(model: &Model) -> Problem<'_, Res, Res> {
    let tip = model.site_id("fingertip").unwrap();
    let target = model.site_id("target").unwrap();
    let mut data = Data::new(model).unwrap();
    data.forward(model).unwrap();
    let goal = data.site_pos(target).unwrap();
    let running: Res = FnResidual::new(
        4,
        Box::new(move |_: &Model, d: &Data, r: &mut [f64]| {
            let p = d.site_pos(tip).unwrap();
            r[0] = p[0] - goal[0];
            r[1] = p[1] - goal[1];
            r[2] = d.ctrl()[0];
            r[3] = d.ctrl()[1];
        }),
    );
    let terminal: Res = FnResidual::new(
        4,
        Box::new(move |_: &Model, d: &Data, r: &mut [f64]| {
            let p = d.site_pos(tip).unwrap();
            r[0] = p[0] - goal[0];
            r[1] = p[1] - goal[1];
            r[2] = d.qvel()[0];
            r[3] = d.qvel()[1];
        }),
    );
    Problem::new(
        model,
        vec![
            Term::new("reach", 2, Norm::Quadratic, 10.0),
            Term::new("effort", 2, Norm::Quadratic, 0.01),
        ],
        running,
        vec![
            Term::new("reach", 2, Norm::Quadratic, 1000.0),
            Term::new("velocity", 2, Norm::Quadratic, 1.0),
        ],
        terminal,
        60,
        5,
        data.state(),
        vec![],
    )
    .unwrap()
}

fn solve(problem: Problem<'_, Res, Res>) -> (f64, Vec<f64>) {
    let mut solver = Ilqg::new(
        problem,
        IlqgSettings {
            max_iterations: 60,
            ..IlqgSettings::default()
        },
    )
    .unwrap();
    solver.solve().unwrap();
    (solver.nominal().cost, solver.nominal().ctrls.clone())
}

#[test]
fn a_binding_constraint_is_respected_and_a_slack_one_changes_nothing() {
    let model = project_model("reach");
    let free = reach_problem(&model);
    let (free_cost, free_ctrls) = solve(free);
    let max_sum = free_ctrls
        .chunks(2)
        .map(|u| u[0] + u[1])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        max_sum > 0.3,
        "the unconstrained plan should use u0 + u1 > 0.3: {max_sum}"
    );

    // u0 + u1 ≤ limit, well below what the free plan uses.
    let limit = max_sum - 0.3;
    let bound = reach_problem(&model)
        .with_ctrl_constraints(vec![1.0, 1.0], vec![limit])
        .unwrap();
    let (bound_cost, bound_ctrls) = solve(bound);
    let worst = bound_ctrls
        .chunks(2)
        .map(|u| u[0] + u[1] - limit)
        .fold(f64::NEG_INFINITY, f64::max);
    eprintln!("free cost {free_cost}, constrained {bound_cost}, worst violation {worst:e}");
    assert!(worst <= 1e-7, "constraint violated by {worst}");
    assert!(worst > -1e-3, "the constraint should be active somewhere");
    assert!(bound_cost >= free_cost - 1e-9);

    // A constraint far from the plan changes nothing.
    let slack = reach_problem(&model)
        .with_ctrl_constraints(vec![1.0, 1.0], vec![100.0])
        .unwrap();
    let (slack_cost, _) = solve(slack);
    assert!(
        (slack_cost - free_cost).abs() < 1e-6 * free_cost.abs().max(1.0),
        "{slack_cost} vs {free_cost}"
    );

    // Infeasible initial controls are refused.
    assert!(
        reach_problem(&model)
            .with_ctrl_constraints(vec![1.0, 1.0], vec![-1.0])
            .is_err()
    );
}

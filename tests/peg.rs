//! iLQG with the true model inserts the peg from the start state, for each of 4 hole offsets.
//! peg3d is slow (about 2 minutes on 2 cores): `cargo test --release --test peg -- --ignored`.
use apprentice::models;
use apprentice::sim::Model;
use apprentice::task::peg::{Peg, PegKind};
use apprentice::task::{PlanningTask, Task, plan};

fn insert_every_condition(kind: PegKind, file: &str) {
    let base = Peg::new(kind, Model::from_xml_path(models::path(file)).unwrap()).unwrap();
    for (condition, offset) in Peg::conditions(kind).into_iter().enumerate() {
        let mut task = base.clone();
        task.set_condition(condition).unwrap();
        assert_eq!(task.offset(), offset);
        let settings = task.ilqg_settings();
        let result = plan(&mut task, settings, 1.0).unwrap();
        eprintln!(
            "{file} {offset:?}: {:?} {:?}",
            result.outcome.status, result.measures
        );
        assert!(
            result.success,
            "{file} offset {offset:?}: {:?}",
            result.measures
        );
        // Every control within the motor limits.
        let ranges = task.model().ctrl_ranges();
        let nu = ranges.len();
        for (i, u) in result.ctrls.iter().enumerate() {
            let (lo, hi) = ranges[i % nu].unwrap();
            assert!((lo..=hi).contains(u));
        }
    }
}

#[test]
fn peg2d_is_inserted_for_every_hole_offset() {
    insert_every_condition(PegKind::Planar, "peg2d");
}

#[test]
#[ignore = "slow: about 2 minutes; run with --ignored"]
fn peg3d_is_inserted_for_every_hole_offset() {
    insert_every_condition(PegKind::Arm3d, "peg3d");
}

#[test]
fn a_model_without_the_task_sites_is_a_clear_error() {
    let model = Model::from_xml_path(models::path("cartpole")).unwrap();
    let err = Peg::new(PegKind::Planar, model).err().unwrap();
    assert!(err.to_string().contains("slot"), "{err}");
}

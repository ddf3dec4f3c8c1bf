//! Every project model and the four ADROIT models load with the expected sizes.
mod common;

use apprentice::sim::{Data, Integrator, ObjectKind};
use common::{adroit_model, project_model};

#[test]
fn project_models_load_with_expected_sizes() {
    // (name, nq, nv, nu)
    let expected = [
        ("pendulum", 1, 1, 1),
        ("cartpole", 2, 2, 1),
        ("reach", 2, 2, 2),
        ("peg2d", 3, 3, 3),
        ("peg3d", 7, 7, 7),
    ];
    for (name, nq, nv, nu) in expected {
        let model = project_model(name);
        let s = model.sizes();
        assert_eq!((s.nq, s.nv, s.nu, s.na), (nq, nv, nu, 0), "{name}");
        let mut data = Data::new(&model).unwrap();
        data.step(&model).unwrap();
    }
}

#[test]
fn every_file_in_models_dir_loads() {
    let mut count = 0;
    for entry in std::fs::read_dir(apprentice::models::dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "xml") {
            apprentice::sim::Model::from_xml_path(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            count += 1;
        }
    }
    assert!(count >= 5, "found only {count} models");
}

#[test]
fn adroit_models_load_with_expected_sizes() {
    // (task, nq, nv, nu) from ../shared/specs/adroit.md
    for (task, nq, nv, nu) in [
        ("relocate", 36, 36, 30),
        ("door", 30, 30, 28),
        ("hammer", 33, 33, 26),
        ("pen", 30, 30, 24),
    ] {
        let model = adroit_model(task);
        let s = model.sizes();
        assert_eq!((s.nq, s.nv, s.nu), (nq, nv, nu), "{task}");
        assert_eq!(model.timestep(), 0.002, "{task}");
        assert_eq!(model.integrator(), Integrator::Euler, "{task}");
        // Named access works on the real models.
        let palm = model.site_id("S_grasp").unwrap();
        assert_eq!(model.name(ObjectKind::Site, palm), Some("S_grasp"));
    }
}

#[test]
fn peg_models_have_the_specified_geometry() {
    let model = project_model("peg3d");
    let mut data = Data::new(&model).unwrap();
    data.forward(&model).unwrap();
    let floor = data.site_pos(model.site_id("hole_floor").unwrap()).unwrap();
    assert!((floor[0] - 0.0).abs() < 1e-12 && (floor[1] - 0.3).abs() < 1e-12);
    assert!((floor[2] + 0.5).abs() < 1e-12);
    assert_eq!(model.integrator(), Integrator::Rk4);
    assert_eq!(model.gravity(), [0.0, 0.0, 0.0]);
    for j in 0..7 {
        assert_eq!(model.ctrl_range(j).unwrap(), Some((-100.0, 100.0)));
    }
    // opening 0.066 wide: inner faces of the x walls at +-0.033
    let px = model.geom_id("wall_px").unwrap();
    let pos = model.geom_pos(px).unwrap();
    let size = model.geom_size(px).unwrap();
    assert!((pos[0] - size[0] - 0.033).abs() < 1e-12);

    let model = project_model("peg2d");
    let left = model.geom_id("slot_left").unwrap();
    let right = model.geom_id("slot_right").unwrap();
    let gap = (model.geom_pos(right).unwrap()[0] - model.geom_size(right).unwrap()[0])
        - (model.geom_pos(left).unwrap()[0] + model.geom_size(left).unwrap()[0]);
    let peg_diameter = 2.0 * model.geom_size(model.geom_id("peg").unwrap()).unwrap()[0];
    // A few millimetres of clearance per side (5 mm, as the 3D hole).
    assert!(
        gap > peg_diameter && gap - peg_diameter < 0.012,
        "gap {gap}"
    );
}

#[test]
fn model_clone_is_independent_and_editable() {
    let model = project_model("peg2d");
    let mut copy = model.clone();
    let slot = copy.body_id("slot").unwrap();
    copy.set_body_pos(slot, [0.7, 0.0, -0.6]).unwrap();
    assert_eq!(model.body_pos(slot).unwrap(), [0.6, 0.0, -0.6]);
    let mut data = Data::new(&copy).unwrap();
    data.forward(&copy).unwrap();
    let floor = data.site_pos(copy.site_id("slot_floor").unwrap()).unwrap();
    assert!((floor[0] - 0.7).abs() < 1e-12);
    // Model is Send + Sync: share across threads.
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<apprentice::sim::Model>();
}

//! Bad input gets a typed error and the process lives on.
mod common;

use apprentice::sim::linearize::{
    FdSettings, Linearization, Linearizer, NoResidual, TransitionMatrices, transition_fd,
};
use apprentice::sim::{Data, Model, ObjectKind, SimError, State, Warning};
use common::project_model;

#[test]
fn missing_file_names_the_path() {
    let err = Model::from_xml_path("/nonexistent/dir/robot.xml").unwrap_err();
    match &err {
        SimError::FileNotFound { path, .. } => {
            assert_eq!(path.to_str(), Some("/nonexistent/dir/robot.xml"))
        }
        other => panic!("unexpected {other:?}"),
    }
    assert!(err.to_string().contains("/nonexistent/dir/robot.xml"));
}

#[test]
fn directory_is_not_a_model() {
    let err = Model::from_xml_path(std::env::temp_dir()).unwrap_err();
    assert!(matches!(err, SimError::FileNotFound { .. }), "{err:?}");
}

#[test]
fn malformed_xml_reports_mujocos_message_and_the_path() {
    let dir = std::env::temp_dir().join(format!("apprentice-bad-xml-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("broken.xml");
    std::fs::write(&path, "<mujoco><worldbody><body></worldbody>").unwrap();
    let err = Model::from_xml_path(&path).unwrap_err();
    match &err {
        SimError::Load {
            source_name,
            message,
        } => {
            assert!(source_name.contains("broken.xml"));
            assert!(message.to_lowercase().contains("xml"), "{message}");
        }
        other => panic!("unexpected {other:?}"),
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unknown_attribute_is_a_load_error() {
    let err = Model::from_xml_str(
        r#"<mujoco><worldbody><geom type="sphere" sizee="0.1"/></worldbody></mujoco>"#,
    )
    .unwrap_err();
    match err {
        SimError::Load { message, .. } => assert!(message.contains("sizee"), "{message}"),
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn range_without_limited_is_rejected_by_2_2_2() {
    let result = Model::from_xml_str(
        r#"<mujoco><compiler angle="radian"/><worldbody><body><joint type="hinge" range="-1 1"/>
           <geom type="sphere" size="0.1"/></body></worldbody></mujoco>"#,
    );
    if cfg!(feature = "mujoco4") {
        // MuJoCo 4 infers `limited` from the range (autolimits defaults to true).
        let model = result.unwrap();
        assert_eq!(model.joint_range(0).unwrap(), Some((-1.0, 1.0)));
    } else {
        match result.unwrap_err() {
            SimError::Load { message, .. } => assert!(message.contains("limited"), "{message}"),
            other => panic!("unexpected {other:?}"),
        }
    }
}

#[test]
fn unknown_name_names_kind_and_name() {
    let model = project_model("cartpole");
    let err = model.body_id("pol").unwrap_err();
    assert_eq!(
        err,
        SimError::UnknownName {
            kind: ObjectKind::Body,
            name: "pol".to_string()
        }
    );
    assert_eq!(err.to_string(), "the model has no body named \"pol\"");
    assert!(model.actuator_id("push").is_ok());
    assert!(matches!(
        model.sensor_id("nope"),
        Err(SimError::UnknownName {
            kind: ObjectKind::Sensor,
            ..
        })
    ));
}

#[test]
fn wrong_length_and_nan_ctrl_are_rejected_before_stepping() {
    let model = project_model("cartpole");
    let mut data = Data::new(&model).unwrap();
    let err = data.set_ctrl(&[0.1, 0.2]).unwrap_err();
    assert_eq!(
        err,
        SimError::Dimension {
            what: "ctrl",
            expected: 1,
            got: 2
        }
    );
    assert!(matches!(
        data.control_step(&model, &[f64::NAN], 5),
        Err(SimError::NonFinite { what: "ctrl", .. })
    ));
    assert_eq!(data.time(), 0.0, "nothing was stepped");
    // NaN written through the raw slice is caught by step().
    data.ctrl_mut()[0] = f64::NAN;
    assert!(matches!(data.step(&model), Err(SimError::NonFinite { .. })));
    data.ctrl_mut()[0] = 0.0;
    data.step(&model).unwrap();
}

#[test]
fn every_instability_is_reported_with_the_time_before_the_engine_reset() {
    let model = project_model("cartpole");
    let mut data = Data::new(&model).unwrap();
    let mut state = data.state();
    for (round, time) in [(1, 0.75), (2, 1.5), (3, 2.25)] {
        // On MuJoCo 2.2.2 the engine's own counter stays at 1 after the first reset; each
        // instability is still reported.
        state.time = time;
        data.restore_state(&model, &state).unwrap();
        data.qvel_mut()[0] = 1e300;
        data.qvel_mut()[1] = f64::NAN;
        match data.step_n(&model, 3) {
            Err(SimError::Unstable { time: t, .. }) => assert_eq!(t, time, "round {round}"),
            other => panic!("round {round}: {other:?}"),
        }
        assert_eq!(data.warning_count(Warning::BadQvel), round);
    }
    data.reset(&model).unwrap();
    assert_eq!(data.warning_count(Warning::BadQvel), 0);
    data.step(&model).unwrap();
}

#[test]
fn nan_state_is_reported_as_unstable() {
    let model = project_model("cartpole");
    let mut data = Data::new(&model).unwrap();
    data.qvel_mut()[1] = f64::NAN;
    let err = data.step(&model).unwrap_err();
    assert!(
        matches!(
            err,
            SimError::Unstable {
                warning: Warning::BadQvel,
                ..
            }
        ),
        "{err:?}"
    );
    assert_eq!(data.warning_count(Warning::BadQvel), 1);
    // MuJoCo reset the state: stepping on would continue from another state, so the Data
    // refuses until a state is restored (or it is reset).
    assert!(matches!(
        data.step(&model),
        Err(SimError::NeedsReset { .. })
    ));
    let start = Data::new(&model).unwrap().state();
    data.restore_state(&model, &start).unwrap();
    data.step(&model).unwrap();
    // Restoring a NaN state is refused outright.
    let mut state = data.state();
    state.qpos[0] = f64::NAN;
    assert!(matches!(
        data.restore_state(&model, &state),
        Err(SimError::NonFinite {
            what: "state.qpos",
            ..
        })
    ));
}

#[test]
fn state_of_another_model_is_rejected() {
    let cartpole = project_model("cartpole");
    let pendulum = project_model("pendulum");
    let mut data = Data::new(&cartpole).unwrap();
    let state = State::zeros(&pendulum);
    assert!(matches!(
        data.restore_state(&cartpole, &state),
        Err(SimError::Dimension { .. })
    ));
    assert!(matches!(
        data.step(&pendulum),
        Err(SimError::ModelMismatch(_))
    ));
}

/// A box above a floor with a tiny scratch memory: it compiles and steps in the air, but a step
/// in contact overflows the engine's stack ("Stack overflow" in 2.2.2's `nstack` of 150
/// mjtNums; "mj_stackAlloc: out of memory" in MuJoCo 4's 8 KB arena).
fn tiny_stack_model() -> Model {
    let size = if cfg!(feature = "mujoco4") {
        r#"<size memory="8K"/>"#
    } else {
        r#"<size nstack="150"/>"#
    };
    Model::from_xml_str(&format!(
        r#"<mujoco>{size}<worldbody><geom type="plane" size="1 1 0.1"/>
           <body pos="0 0 0.5"><freejoint/><geom type="box" size="0.1 0.1 0.1"/></body>
           </worldbody></mujoco>"#
    ))
    .unwrap()
}

#[test]
fn engine_error_under_linearization_is_an_error_and_the_process_lives() {
    let model = tiny_stack_model();
    let mut data = Data::new(&model).unwrap();
    data.step_n(&model, 10).unwrap();
    let in_air = data.state();
    let mut in_contact = in_air.clone();
    in_contact.qpos[2] = 0.095;

    data.restore_state(&model, &in_contact).unwrap();
    let mut out = TransitionMatrices::new(&model, false);
    let err = transition_fd(&model, &mut data, 1e-6, false, &mut out).unwrap_err();
    match &err {
        SimError::Engine { call, message } => {
            assert_eq!(*call, "mjd_transitionFD");
            assert!(message.to_lowercase().contains("stack"), "{message}");
        }
        other => panic!("unexpected {other:?}"),
    }
    // The Data refuses work until reset ...
    assert!(matches!(
        data.step(&model),
        Err(SimError::NeedsReset { .. })
    ));
    // ... and works after it.
    data.reset(&model).unwrap();
    data.step_n(&model, 10).unwrap();

    // Our own linearizer reports it too and stays usable: the same call fails the same way,
    // and a state in the air works.
    let mut lin = Linearizer::new(&model, FdSettings::default()).unwrap();
    let mut out = Linearization::new(&model, 0);
    for _ in 0..2 {
        let err = lin
            .linearize(&model, &in_contact, &[], &NoResidual, &mut out)
            .unwrap_err();
        assert!(matches!(err, SimError::Engine { .. }), "{err:?}");
    }
    lin.linearize(&model, &in_air, &[], &NoResidual, &mut out)
        .unwrap();
    assert!(out.a.iter().all(|v| v.is_finite()));
}

#[test]
fn bad_fd_settings_are_rejected() {
    let model = project_model("pendulum");
    for settings in [
        FdSettings {
            eps: 0.0,
            ..Default::default()
        },
        FdSettings {
            eps: f64::NAN,
            ..Default::default()
        },
        FdSettings {
            substeps: 0,
            ..Default::default()
        },
    ] {
        assert!(matches!(
            Linearizer::new(&model, settings),
            Err(SimError::InvalidArgument(_))
        ));
    }
    let mut data = Data::new(&model).unwrap();
    assert!(matches!(
        data.step_n(&model, 0),
        Err(SimError::InvalidArgument(_))
    ));
}

#[test]
fn contact_buffer_full_is_counted_not_fatal_and_nothing_goes_to_mujoco_log() {
    // A box resting on a plane makes 4 contacts; the buffer holds 1 (2.2.2's nconmax), or the
    // 2 KB arena of MuJoCo 4 holds fewer than 4.
    let size = if cfg!(feature = "mujoco4") {
        r#"<size memory="2K"/>"#
    } else {
        r#"<size nconmax="1"/>"#
    };
    let model = Model::from_xml_str(&format!(
        r#"<mujoco>{size}<worldbody><geom type="plane" size="1 1 0.1"/>
           <body pos="0 0 0.099"><freejoint/><geom type="box" size="0.1 0.1 0.1"/></body>
           </worldbody></mujoco>"#
    ))
    .unwrap();
    let log = std::path::Path::new("MUJOCO_LOG.TXT");
    let log_existed = log.exists();
    let mut data = Data::new(&model).unwrap();
    data.step_n(&model, 5).unwrap();
    assert!(data.warning_count(Warning::ContactFull) > 0);
    assert!(data.ncon() >= 1 && data.ncon() < 4, "ncon {}", data.ncon());
    let floor = 0;
    let contacts: Vec<_> = data.contacts().collect();
    assert_eq!(contacts.len(), data.ncon());
    for c in &contacts {
        assert!(c.geom1 == floor || c.geom2 == floor);
        assert!(c.dist < 0.01, "{c:?}");
        assert!((c.normal[2].abs() - 1.0).abs() < 1e-6, "{c:?}");
    }
    if !log_existed {
        assert!(!log.exists(), "MuJoCo wrote MUJOCO_LOG.TXT");
    }
    // reset clears the counters
    data.reset(&model).unwrap();
    assert_eq!(data.warning_count(Warning::ContactFull), 0);
}

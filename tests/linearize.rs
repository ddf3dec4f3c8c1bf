//! Our finite differences against MuJoCo's mjd_transitionFD, against closed forms, and their
//! residual Jacobians; trajectory linearization in parallel.
mod common;

use apprentice::sim::linearize::{
    FdSettings, FnResidual, Linearization, Linearizer, NoResidual, TrajectoryLinearizer,
    TransitionMatrices, transition_fd,
};
use apprentice::sim::{Data, Model, State};
use common::{DAMPED_SLIDER, FREE_BODY, adroit_model, project_model, rel_err, settle};

/// Linearizes one step at the current state of `data` both ways; returns (ours, MuJoCo's).
fn both(model: &Model, data: &mut Data, centered: bool) -> (Linearization, TransitionMatrices) {
    let state = data.state();
    let ctrl = state.ctrl.clone();
    let mut mjd = TransitionMatrices::new(model, false);
    transition_fd(model, data, 1e-6, centered, &mut mjd).unwrap();
    let settings = FdSettings {
        eps: 1e-6,
        centered,
        substeps: 1,
        ..FdSettings::default()
    };
    let mut lin = Linearizer::new(model, settings).unwrap();
    let mut ours = Linearization::new(model, 0);
    lin.linearize(model, &state, &ctrl, &NoResidual, &mut ours)
        .unwrap();
    (ours, mjd)
}

#[test]
fn fd_matches_mjd_transition_fd_on_cartpole() {
    let model = project_model("cartpole");
    let mut data = Data::new(&model).unwrap();
    data.qpos_mut()[1] = 0.4;
    settle(&model, &mut data, 30, 0.5);
    for centered in [false, true] {
        let (ours, mjd) = both(&model, &mut data, centered);
        assert!(rel_err(&ours.a, &mjd.a) < 1e-4, "A centered={centered}");
        assert!(rel_err(&ours.b, &mjd.b) < 1e-4, "B centered={centered}");
        // Not trivially equal to the identity:
        assert!(ours.b.iter().any(|v| v.abs() > 1e-3));
    }
}

#[test]
fn fd_matches_mjd_transition_fd_on_adroit_relocate_in_contact() {
    let model = adroit_model("relocate");
    let mut data = Data::new(&model).unwrap();
    settle(&model, &mut data, 200, 0.01);
    assert!(data.ncon() > 0, "the state should have contacts");
    let (ours, mjd) = both(&model, &mut data, false);
    let (ea, eb) = (rel_err(&ours.a, &mjd.a), rel_err(&ours.b, &mjd.b));
    assert!(ea < 1e-4 && eb < 1e-4, "A {ea:e}, B {eb:e}");
}

#[test]
fn fd_matches_mjd_transition_fd_with_a_free_joint() {
    let model = Model::from_xml_str(FREE_BODY).unwrap();
    assert_eq!((model.nq(), model.nv()), (8, 7));
    let mut data = Data::new(&model).unwrap();
    // Tilt and spin the box so that the quaternion matters, let it land.
    data.qvel_mut()[3..6].copy_from_slice(&[0.5, -0.3, 0.8]);
    settle(&model, &mut data, 40, 0.5);
    assert!(data.ncon() > 0);
    for centered in [false, true] {
        let (ours, mjd) = both(&model, &mut data, centered);
        let (ea, eb) = (rel_err(&ours.a, &mjd.a), rel_err(&ours.b, &mjd.b));
        assert!(
            ea < 1e-4 && eb < 1e-4,
            "centered={centered}: A {ea:e}, B {eb:e}"
        );
    }
}

#[test]
fn fd_is_exact_on_a_linear_system() {
    let model = Model::from_xml_str(DAMPED_SLIDER).unwrap();
    let (h, m, b) = (0.01, 2.0, 0.5);
    // Semi-implicit Euler with implicit damping: v' = (m v + h u) / (m + h b), q' = q + h v'.
    let den = m + h * b;
    let a_exact = [1.0, h * m / den, 0.0, m / den];
    let b_exact = [h * h / den, h / den];
    let mut data = Data::new(&model).unwrap();
    data.qpos_mut()[0] = 0.3;
    data.qvel_mut()[0] = -1.2;
    let state = data.state();
    for centered in [false, true] {
        let settings = FdSettings {
            eps: 1e-6,
            centered,
            substeps: 1,
            ..FdSettings::default()
        };
        let mut lin = Linearizer::new(&model, settings).unwrap();
        let mut out = Linearization::new(&model, 0);
        lin.linearize(&model, &state, &[0.7], &NoResidual, &mut out)
            .unwrap();
        for (x, y) in out.a.iter().zip(&a_exact) {
            assert!((x - y).abs() < 1e-9, "A {:?} vs {a_exact:?}", out.a);
        }
        for (x, y) in out.b.iter().zip(&b_exact) {
            assert!((x - y).abs() < 1e-9, "B {:?} vs {b_exact:?}", out.b);
        }
    }
    // k substeps: the k-th power of the one-step map.
    let mut lin = Linearizer::new(
        &model,
        FdSettings {
            substeps: 3,
            ..Default::default()
        },
    )
    .unwrap();
    let mut out = Linearization::new(&model, 0);
    lin.linearize(&model, &state, &[0.7], &NoResidual, &mut out)
        .unwrap();
    let mul = |x: [f64; 4], y: [f64; 4]| {
        [
            x[0] * y[0] + x[1] * y[2],
            x[0] * y[1] + x[1] * y[3],
            x[2] * y[0] + x[3] * y[2],
            x[2] * y[1] + x[3] * y[3],
        ]
    };
    let a2 = mul(a_exact, a_exact);
    let a3 = mul(a2, a_exact);
    // B_k = (A² + A + I) B
    let s = [
        a2[0] + a_exact[0] + 1.0,
        a2[1] + a_exact[1],
        a2[2] + a_exact[2],
        a2[3] + a_exact[3] + 1.0,
    ];
    let b3 = [
        s[0] * b_exact[0] + s[1] * b_exact[1],
        s[2] * b_exact[0] + s[3] * b_exact[1],
    ];
    for (x, y) in out.a.iter().zip(&a3) {
        assert!((x - y).abs() < 1e-9, "A3 {:?} vs {a3:?}", out.a);
    }
    for (x, y) in out.b.iter().zip(&b3) {
        assert!((x - y).abs() < 1e-9, "B3 {:?} vs {b3:?}", out.b);
    }
}

#[test]
fn nominal_next_state_equals_a_plain_step() {
    // The sweep's split step (checks, forward, residual, integrator) equals mj_step bit for bit.
    for (model, substeps) in [
        (project_model("cartpole"), 1),
        (project_model("peg3d"), 5), // RK4
        (adroit_model("relocate"), 5),
    ] {
        let mut data = Data::new(&model).unwrap();
        settle(&model, &mut data, 20, 0.1);
        let state = data.state();
        let ctrl = state.ctrl.clone();
        let mut lin = Linearizer::new(
            &model,
            FdSettings {
                substeps,
                ..Default::default()
            },
        )
        .unwrap();
        let mut out = Linearization::new(&model, 0);
        lin.linearize(&model, &state, &ctrl, &NoResidual, &mut out)
            .unwrap();
        data.step_n(&model, substeps).unwrap();
        assert_eq!(out.next_qpos, data.qpos(), "{}", model.source());
        assert_eq!(out.next_qvel, data.qvel(), "{}", model.source());
    }
}

/// Forward differences of `substeps` plain steps from `state` (each run restored from the
/// knot's own warm start, as `mjd_transitionFD` does): (A, B) row-major.
fn plain_step_differences(
    model: &Model,
    state: &State,
    substeps: usize,
    eps: f64,
) -> (Vec<f64>, Vec<f64>) {
    let (nv, nu) = (model.nv(), model.nu());
    let nx = 2 * nv;
    let mut data = Data::new(model).unwrap();
    let mut run = |perturb: &dyn Fn(&mut Data)| {
        data.restore_state(model, state).unwrap();
        perturb(&mut data);
        data.step_n(model, substeps).unwrap();
        (data.qpos().to_vec(), data.qvel().to_vec())
    };
    let base = run(&|_| {});
    let column = |next: (Vec<f64>, Vec<f64>)| {
        let mut col = vec![0.0; nx];
        model
            .differentiate_pos(&mut col[..nv], 1.0, &base.0, &next.0)
            .unwrap();
        for i in 0..nv {
            col[i] /= eps;
            col[nv + i] = (next.1[i] - base.1[i]) / eps;
        }
        col
    };
    let mut a = vec![0.0; nx * nx];
    let mut b = vec![0.0; nx * nu];
    for j in 0..nx {
        let next = run(&|d: &mut Data| {
            if j < nv {
                let mut dq = vec![0.0; nv];
                dq[j] = eps;
                model.integrate_pos(d.qpos_mut(), &dq, 1.0).unwrap();
            } else {
                d.qvel_mut()[j - nv] += eps;
            }
        });
        for (row, v) in column(next).into_iter().enumerate() {
            a[row * nx + j] = v;
        }
    }
    for j in 0..nu {
        let next = run(&|d: &mut Data| d.ctrl_mut()[j] += eps);
        for (row, v) in column(next).into_iter().enumerate() {
            b[row * nu + j] = v;
        }
    }
    (a, b)
}

#[test]
fn perturbed_runs_warm_started_from_the_unperturbed_solution_match_plain_steps() {
    // The sweep starts every perturbed substep's constraint solver from the unperturbed run's
    // solution of that substep (not from the knot's warm start, as a plain step would): the
    // derivatives must be those of plain steps to within the solver's tolerance, also over
    // several substeps and in contact.
    let model = adroit_model("relocate");
    let mut data = Data::new(&model).unwrap();
    settle(&model, &mut data, 200, 0.01);
    assert!(data.ncon() > 0, "the state should have contacts");
    let state = data.state();
    for substeps in [1, 5] {
        let settings = FdSettings {
            eps: 1e-6,
            centered: false,
            substeps,
            ..FdSettings::default()
        };
        let mut lin = Linearizer::new(&model, settings).unwrap();
        let mut ours = Linearization::new(&model, 0);
        lin.linearize(&model, &state, &state.ctrl, &NoResidual, &mut ours)
            .unwrap();
        let (a, b) = plain_step_differences(&model, &state, substeps, 1e-6);
        let (ea, eb) = (rel_err(&ours.a, &a), rel_err(&ours.b, &b));
        // Measured: ~1e-11 for both k.
        assert!(ea < 1e-8 && eb < 1e-8, "k={substeps}: A {ea:e}, B {eb:e}");
        // The control columns are not trivially zero.
        assert!(b.iter().any(|v| v.abs() > 1e-3));
    }
}

/// Unperturbed runs of a one-sided sweep: the run itself, and on MuJoCo 2.2.2 the reference
/// run warm-started like the perturbed ones.
fn reference_runs() -> usize {
    if apprentice::sim::mujoco_version().starts_with("2.") {
        2
    } else {
        1
    }
}

/// Two boxes on a floor (two kinematic trees, nv = 12), `gap` metres apart along x.
fn two_boxes(gap: f64) -> Model {
    let x2 = 0.2 + gap;
    Model::from_xml_str(&format!(
        r#"<mujoco model="two_boxes">
  <option timestep="0.005" integrator="Euler"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <body name="a" pos="0 0 0.099"><freejoint/><geom type="box" size="0.1 0.1 0.1" mass="1"/></body>
    <body name="b" pos="{x2} 0.01 0.099"><freejoint/><geom type="box" size="0.1 0.1 0.1" mass="2"/></body>
  </worldbody>
</mujoco>"#
    ))
    .unwrap()
}

/// (A, B, Rx, Ru) and the runs made, with and without grouping independent trees.
fn grouped_and_plain<R: apprentice::sim::linearize::Residual>(
    model: &Model,
    state: &State,
    residual: &R,
    centered: bool,
) -> [(Linearization, usize); 2] {
    [true, false].map(|separate_trees| {
        let settings = FdSettings {
            centered,
            separate_trees,
            ..FdSettings::default()
        };
        let mut lin = Linearizer::new(model, settings).unwrap();
        let mut out = Linearization::new(model, residual.dim());
        lin.linearize(model, state, &state.ctrl, residual, &mut out)
            .unwrap();
        (out, lin.last_runs())
    })
}

#[test]
fn independent_trees_share_runs_and_give_the_same_derivatives() {
    // ADROIT relocate with the hand above the ball: hand (30 dofs) and ball (6) are separate
    // trees that nothing couples, so 30 position and 30 velocity runs cover all 36 columns.
    let model = adroit_model("relocate");
    let mut data = Data::new(&model).unwrap();
    settle(&model, &mut data, 20, 0.05);
    let state = data.state();
    let grasp = model.site_id("S_grasp").unwrap();
    let ball = model.body_id("Object").unwrap();
    // Kinematic: palm-to-ball offset (both trees), a fingertip height, two velocities.
    let residual = FnResidual::kinematic(6, move |_m: &Model, d: &Data, r: &mut [f64]| {
        let p = d.site_pos(grasp).unwrap();
        for i in 0..3 {
            r[i] = p[i] - d.xpos()[3 * ball + i];
        }
        r[3] = p[2] * p[0];
        r[4] = d.qvel()[3];
        r[5] = d.qvel()[32] * d.qpos()[31];
    });
    for centered in [false, true] {
        let [(grouped, grouped_runs), (plain, plain_runs)] =
            grouped_and_plain(&model, &state, &residual, centered);
        // The unperturbed run, and (MuJoCo 2.2.2) again as the reference of one-sided
        // differences.
        let (per_column, unperturbed) = if centered {
            (2, 1)
        } else {
            (1, reference_runs())
        };
        assert_eq!(plain_runs, unperturbed + per_column * (30 + 2 * 36));
        assert_eq!(grouped_runs, unperturbed + per_column * (30 + 2 * 30));
        for (name, x, y) in [
            ("A", &grouped.a, &plain.a),
            ("B", &grouped.b, &plain.b),
            ("Rx", &grouped.rx, &plain.rx),
            ("Ru", &grouped.ru, &plain.ru),
        ] {
            let e = rel_err(x, y);
            assert!(e < 1e-6, "centered={centered}: {name} differs by {e:e}");
        }
        // Between the trees the grouped A is exactly 0 (the plain one is round-off).
        let nx = 72;
        for row in 0..nx {
            for col in 0..nx {
                let (r, c) = (row % 36, col % 36);
                if (r < 30) != (c < 30) {
                    assert_eq!(grouped.a[row * nx + col], 0.0);
                    assert!(plain.a[row * nx + col].abs() < 1e-6);
                }
            }
        }
        // Not trivially zero: the ball's own block and the palm-to-ball residual.
        assert!(grouped.a_at(36 + 32, 36 + 32).abs() > 0.5);
        assert!(grouped.rx[30].abs() > 0.5, "d(palm - ball)/d(ball x)");
    }
}

#[test]
fn trees_in_contact_do_not_share_runs() {
    // Apart, the two boxes are two islands; touching, their contact couples them and every
    // column gets its own run. Both agree with plain differences.
    let unperturbed = reference_runs();
    for (gap, runs) in [(0.3, unperturbed + 2 * 6), (-0.002, unperturbed + 2 * 12)] {
        let model = two_boxes(gap);
        let mut data = Data::new(&model).unwrap();
        settle(&model, &mut data, 2, 0.0);
        // Each box on the floor (4 corner contacts each, more when they touch).
        let floor_only = data.ncon() == 8;
        assert_eq!(floor_only, gap > 0.0, "gap {gap}: {} contacts", data.ncon());
        let state = data.state();
        let [(grouped, grouped_runs), (plain, plain_runs)] =
            grouped_and_plain(&model, &state, &NoResidual, false);
        assert_eq!(plain_runs, unperturbed + 24);
        assert_eq!(grouped_runs, runs, "gap {gap}");
        let e = rel_err(&grouped.a, &plain.a);
        assert!(e < 1e-6, "gap {gap}: A differs by {e:e}");
    }
}

#[test]
fn residual_jacobians_come_from_the_same_sweep() {
    let model = project_model("cartpole");
    let tip = model.site_id("tip").unwrap();
    // r = (tip x, tip z, qvel_pole, ctrl²)
    let residual = FnResidual::new(4, move |_m: &Model, d: &Data, out: &mut [f64]| {
        let p = d.site_pos(tip).unwrap();
        out[0] = p[0];
        out[1] = p[2];
        out[2] = d.qvel()[1];
        out[3] = d.ctrl()[0] * d.ctrl()[0];
    });
    let mut data = Data::new(&model).unwrap();
    data.qpos_mut()[0] = 0.2;
    data.qpos_mut()[1] = 0.7;
    data.qvel_mut()[1] = 0.3;
    let state = data.state();
    let u = 0.4;
    let mut lin = Linearizer::new(
        &model,
        FdSettings {
            centered: true,
            substeps: 4,
            ..Default::default()
        },
    )
    .unwrap();
    let mut out = Linearization::new(&model, 4);
    lin.linearize(&model, &state, &[u], &residual, &mut out)
        .unwrap();
    let (x, th) = (0.2f64, 0.7f64);
    // Tip of a pole of length 1 hanging from the cart, rotated by th about y.
    let (l, nx) = (1.0, 4);
    assert!((out.residual[0] - (x - l * th.sin())).abs() < 1e-9);
    assert!((out.residual[1] - (-l * th.cos())).abs() < 1e-9);
    // d(tip x)/d(x, th) = (1, -cos th); d(tip z)/d th = -sin th ... as measured.
    let rx = |r: usize, c: usize| out.rx[r * nx + c];
    assert!((rx(0, 0) - 1.0).abs() < 1e-6, "{}", rx(0, 0));
    assert!((rx(0, 1) + th.cos()).abs() < 1e-6, "{}", rx(0, 1));
    assert!((rx(1, 1) - th.sin()).abs() < 1e-6, "{}", rx(1, 1));
    assert!((rx(2, 3) - 1.0).abs() < 1e-6);
    assert!(rx(2, 0).abs() < 1e-6);
    assert!((out.ru[3] - 2.0 * u).abs() < 1e-6, "{}", out.ru[3]);
    assert!(out.ru[0].abs() < 1e-9);
}

#[test]
fn control_at_its_limit_is_differenced_inward() {
    let model = project_model("cartpole");
    let data = Data::new(&model).unwrap();
    let state = data.state();
    let mut lin = Linearizer::new(&model, FdSettings::default()).unwrap();
    let mut at_limit = Linearization::new(&model, 0);
    lin.linearize(&model, &state, &[1.0], &NoResidual, &mut at_limit)
        .unwrap();
    let mut inside = Linearization::new(&model, 0);
    lin.linearize(&model, &state, &[0.9], &NoResidual, &mut inside)
        .unwrap();
    // The cart velocity responds to the push; at the limit an outward perturbation would be
    // clamped away and give 0.
    let row_qvel_cart = 2;
    assert!(at_limit.b_at(row_qvel_cart, 0) > 0.05);
    assert!((at_limit.b_at(row_qvel_cart, 0) - inside.b_at(row_qvel_cart, 0)).abs() < 1e-6);
}

fn relocate_trajectory(model: &Model, knots: usize) -> (Vec<State>, Vec<f64>) {
    let mut data = Data::new(model).unwrap();
    let nu = model.nu();
    let mut states = Vec::new();
    let mut ctrls = Vec::new();
    for t in 0..knots {
        let mut ctrl = vec![0.0; nu];
        common::noisy_ctrl(model, t, 0.05, &mut ctrl);
        data.set_ctrl(&ctrl).unwrap();
        states.push(data.state());
        ctrls.extend_from_slice(&ctrl);
        data.step_n(model, 5).unwrap();
    }
    (states, ctrls)
}

#[test]
fn trajectory_linearization_is_parallel_and_thread_count_independent() {
    let model = adroit_model("relocate");
    let (states, ctrls) = relocate_trajectory(&model, 6);
    let settings = FdSettings {
        substeps: 5,
        ..Default::default()
    };
    let run = |threads: usize, workers: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut traj = TrajectoryLinearizer::new(&model, settings, workers).unwrap();
            let mut out = vec![Linearization::new(&model, 0); states.len()];
            traj.linearize(&model, &states, &ctrls, &NoResidual, &mut out)
                .unwrap();
            // Twice with the same workspaces: same numbers.
            let first = out.clone();
            traj.linearize(&model, &states, &ctrls, &NoResidual, &mut out)
                .unwrap();
            assert_eq!(first, out);
            out
        })
    };
    let one = run(1, 1);
    let two = run(2, 2);
    let three = run(2, 3);
    assert_eq!(one, two);
    assert_eq!(one, three);
    // And each knot equals a single-knot linearization.
    let mut lin = Linearizer::new(&model, settings).unwrap();
    let mut out = Linearization::new(&model, 0);
    lin.linearize(
        &model,
        &states[4],
        &ctrls[4 * 30..5 * 30],
        &NoResidual,
        &mut out,
    )
    .unwrap();
    assert_eq!(out, one[4]);
}

#[test]
fn trajectory_dimension_errors() {
    let model = project_model("pendulum");
    let mut traj = TrajectoryLinearizer::new(&model, FdSettings::default(), 2).unwrap();
    let states = vec![Data::new(&model).unwrap().state(); 3];
    let mut out = vec![Linearization::new(&model, 0); 3];
    let err = traj
        .linearize(&model, &states, &[0.0; 2], &NoResidual, &mut out)
        .unwrap_err();
    assert!(matches!(err, apprentice::sim::SimError::Dimension { .. }));
    let mut wrong = vec![Linearization::new(&model, 2); 3];
    let err = traj
        .linearize(&model, &states, &[0.0; 3], &NoResidual, &mut wrong)
        .unwrap_err();
    assert!(matches!(err, apprentice::sim::SimError::ModelMismatch(_)));
}

#[test]
fn kinematic_residual_jacobian_needs_only_the_kinematics() {
    // The terminal-cost Jacobian of a kinematic residual from kinematics-only passes equals
    // the one from full forward passes (same closure, declared not kinematic).
    let model = adroit_model("relocate");
    let mut data = Data::new(&model).unwrap();
    settle(&model, &mut data, 20, 0.05);
    let state = data.state();
    let grasp = model.site_id("S_grasp").unwrap();
    let f = move |_m: &Model, d: &Data, r: &mut [f64]| {
        let p = d.site_pos(grasp).unwrap();
        r[..3].copy_from_slice(&p);
        r[3] = d.qvel()[2] * p[1];
    };
    let mut lin = Linearizer::new(&model, FdSettings::default()).unwrap();
    let nx = 72;
    let mut jacobians = Vec::new();
    for residual in [FnResidual::kinematic(4, f), FnResidual::new(4, f)] {
        let (mut rx, mut r) = (vec![0.0; 4 * nx], vec![0.0; 4]);
        lin.residual_jacobian(&model, &state, &residual, &mut rx, &mut r)
            .unwrap();
        jacobians.push((rx, r));
    }
    assert_eq!(jacobians[0], jacobians[1]);
    // The palm moves with the arm's x slide (dof 0; its axis points along −x).
    assert!(
        (jacobians[0].0[0] + 1.0).abs() < 1e-3,
        "{}",
        jacobians[0].0[0]
    );
}

/// A two-link arm without gravity integrated with RK4 (as peg3d is).
const RK4_ARM: &str = r#"
<mujoco>
  <option timestep="0.01" gravity="0 0 0" integrator="RK4"/>
  <worldbody>
    <body>
      <joint name="a" type="hinge" axis="0 0 1" limited="false" damping="0.5"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.03"/>
      <body pos="0.5 0 0">
        <joint name="b" type="hinge" axis="0 0 1" limited="false" damping="0.5"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03"/>
        <site name="tip" pos="0.4 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="a" ctrllimited="true" ctrlrange="-5 5"/>
    <motor joint="b" ctrllimited="true" ctrlrange="-5 5"/>
  </actuator>
</mujoco>"#;

#[test]
fn rk4_residual_jacobians_do_not_read_another_runs_kinematics() {
    // RK4 recomputes the kinematics at its intermediate stages: a sweep of one substep that
    // skipped the position stage read them from the previous run, and the Jacobian of a
    // kinematic residual came out wrong (by orders of magnitude on peg3d).
    let model = Model::from_xml_str(RK4_ARM).unwrap();
    let tip = model.site_id("tip").unwrap();
    let residual = FnResidual::without_sensors(3, move |_m: &Model, d: &Data, out: &mut [f64]| {
        out.copy_from_slice(&d.site_pos(tip).unwrap());
    });
    let mut lin = Linearizer::new(&model, FdSettings::default()).unwrap();
    let mut out = Linearization::new(&model, 3);
    let mut data = Data::new(&model).unwrap();
    // Visit a few moving states with one workspace, as a trajectory's knots are.
    for k in 0..4 {
        data.set_ctrl(&[3.0, -2.0]).unwrap();
        for _ in 0..10 {
            data.step(&model).unwrap();
        }
        let state = data.state();
        let ctrl = [1.0 + k as f64, -1.0];
        lin.linearize(&model, &state, &ctrl, &residual, &mut out)
            .unwrap();
        // By hand: the tip's position against each joint angle, from kinematics.
        let (nv, nx) = (model.nv(), 2 * model.nv());
        let mut probe = Data::new(&model).unwrap();
        let at = |probe: &mut Data, q: &[f64]| -> [f64; 3] {
            let mut s = state.clone();
            s.qpos.copy_from_slice(q);
            probe.restore_state(&model, &s).unwrap();
            probe.forward(&model).unwrap();
            probe.site_pos(tip).unwrap()
        };
        for j in 0..nv {
            let (mut qp, mut qm) = (state.qpos.clone(), state.qpos.clone());
            qp[j] += 1e-6;
            qm[j] -= 1e-6;
            let (p, m) = (at(&mut probe, &qp), at(&mut probe, &qm));
            for r in 0..3 {
                let hand = (p[r] - m[r]) / 2e-6;
                let ours = out.rx[r * nx + j];
                assert!(
                    (ours - hand).abs() < 1e-4,
                    "knot {k}: d tip[{r}] / d q[{j}]: ours {ours}, by hand {hand}"
                );
                // Positions do not depend on velocities.
                assert!(out.rx[r * nx + nv + j].abs() < 1e-4, "knot {k}");
            }
        }
    }
}

/// A two-link arm with a filtered actuator (an activation state) and a limited motor, in
/// contact with the floor, for [`kinematic_residual_jacobians_equal_the_linearization_bit_for_bit`].
const FILTER_ARM: &str = r#"
<mujoco>
  <option timestep="0.01" integrator="INTEGRATOR"/>
  <worldbody>
    <geom type="plane" size="2 2 0.1"/>
    <body pos="0 0 0.3">
      <joint name="a" type="hinge" axis="0 1 0" limited="true" range="-2 2" damping="0.5"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
      <body pos="0.3 0 0">
        <joint name="b" type="hinge" axis="0 1 0" limited="true" range="-2 2" damping="0.5"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
        <site name="tip" pos="0.3 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="b" gear="2" ctrllimited="true" ctrlrange="-1 1"/>
    <general joint="a" dyntype="filter" dynprm="0.05" gainprm="5" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>"#;

#[test]
fn kinematic_residual_jacobians_equal_the_linearization_bit_for_bit() {
    // GPS quadratizes its cost with kinematics-only passes instead of linearized steps: the
    // residual's value and Jacobians must be the step linearization's exactly, for both
    // integrators, one-sided and centered, a control at its upper bound (differenced
    // downward) and one inside its range, an activation state, and the arm touching the
    // floor.
    for integrator in ["Euler", "RK4"] {
        let model = Model::from_xml_str(&FILTER_ARM.replace("INTEGRATOR", integrator)).unwrap();
        let tip = model.site_id("tip").unwrap();
        let f = move |_m: &Model, d: &Data, out: &mut [f64]| {
            let p = d.site_pos(tip).unwrap();
            out[..3].copy_from_slice(&p);
            out[3] = d.ctrl()[1] * d.qvel()[1] + d.act()[0] * p[2];
            out[4] = d.ctrl()[0] * d.ctrl()[0];
        };
        let residual = FnResidual::kinematic(5, f);
        let mut data = Data::new(&model).unwrap();
        data.qpos_mut().copy_from_slice(&[1.2, 0.4]);
        data.qvel_mut().copy_from_slice(&[0.3, -0.7]);
        data.act_mut()[0] = 0.25;
        data.forward(&model).unwrap();
        let state = data.state();
        let ctrl = [1.0, 0.3];
        for centered in [false, true] {
            let settings = FdSettings {
                centered,
                ..FdSettings::default()
            };
            let mut lin = Linearizer::new(&model, settings).unwrap();
            let mut full = Linearization::new(&model, 5);
            lin.linearize(&model, &state, &ctrl, &residual, &mut full)
                .unwrap();
            let (mut rx, mut ru, mut r) = (vec![0.0; 5 * 5], vec![0.0; 5 * 2], vec![0.0; 5]);
            lin.kinematic_residual_jacobians(
                &model, &state, &ctrl, &residual, &mut rx, &mut ru, &mut r,
            )
            .unwrap();
            let case = format!("{integrator}, centered {centered}");
            assert_eq!(r, full.residual, "{case}: value");
            assert_eq!(rx, full.rx, "{case}: rx");
            assert_eq!(ru, full.ru, "{case}: ru");
            // And they are derivatives: d out[4] / d ctrl[0] = 2 ctrl[0] (the motor at its
            // upper bound, differenced downward: 2 − eps), d out[3] / d qvel[1] = ctrl[1].
            assert!((ru[4 * 2] - 2.0).abs() < 1e-5, "{case}: {}", ru[8]);
            assert!((rx[3 * 5 + 3] - 0.3).abs() < 1e-8, "{case}: {}", rx[18]);
        }
    }
    // A residual that reads more than the kinematics is refused, not differenced wrongly.
    let model = Model::from_xml_str(&FILTER_ARM.replace("INTEGRATOR", "Euler")).unwrap();
    let data = Data::new(&model).unwrap();
    let mut lin = Linearizer::new(&model, FdSettings::default()).unwrap();
    let reads_qacc = FnResidual::new(1, |_m: &Model, d: &Data, out: &mut [f64]| {
        out[0] = d.qacc()[0]
    });
    let (mut rx, mut ru, mut r) = (vec![0.0; 5], vec![0.0; 2], vec![0.0; 1]);
    let err = lin
        .kinematic_residual_jacobians(
            &model,
            &data.state(),
            &[0.0, 0.0],
            &reads_qacc,
            &mut rx,
            &mut ru,
            &mut r,
        )
        .unwrap_err();
    assert!(
        matches!(err, apprentice::sim::SimError::InvalidArgument(_)),
        "{err}"
    );
}

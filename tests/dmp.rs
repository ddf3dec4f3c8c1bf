//! The numeric anchors of the DMP module (developer spec §6.1) and the episodic gradient
//! estimators against independent references.

use apprentice::dmp::basis::Widths;
use apprentice::dmp::coupling::{Coupling, ObstacleAvoidance};
use apprentice::dmp::discrete::{DiscreteDmp, DmpSettings, Formulation, Regression, StepInput};
use apprentice::dmp::episodic::{
    DmpTask, EpisodicTask, Objective, enac_gradient, fisher_from_features, sample_batch,
    vpg_gradient, vpg_tv_gradient,
};
use apprentice::dmp::quaternion::{CartesianDmp, QuaternionDmp};
use apprentice::dmp::rhythmic::RhythmicDmp;
use nalgebra::{UnitQuaternion, Vector3};

/// A 1-s minimum-jerk movement from `a` to `b`, sampled every `dt`.
fn min_jerk(a: f64, b: f64, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let steps = (1.0 / dt).round() as usize;
    let t: Vec<f64> = (0..=steps).map(|k| k as f64 * dt).collect();
    let y = t
        .iter()
        .map(|&s| a + (b - a) * (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5)))
        .collect();
    (t, y)
}

fn rms(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

#[test]
fn anchor_1_zero_weights_is_a_critically_damped_spring() {
    let mut dmp = DiscreteDmp::new(DmpSettings::default(), &[0.0], &[1.0], 1.0).unwrap();
    let r = dmp.rollout(0.001, 1000).unwrap();
    let end = *r.y.last().unwrap();
    let expected = (1.0 + 12.5) * (-12.5f64).exp();
    let got = (end - 1.0).abs();
    assert!(
        (got - expected).abs() / expected < 1e-3,
        "{got} vs {expected}"
    );
    // No overshoot.
    assert!(r.y.iter().all(|y| *y <= 1.0 + 1e-12));
}

#[test]
fn anchor_2_imitation_of_minimum_jerk() {
    let (t, y) = min_jerk(0.0, 1.0, 0.001);
    for (regression, widths, limit) in [
        (Regression::Lwr, Widths::Schaal, 0.01),
        (Regression::Ridge(1e-8), Widths::Overlap(0.8), 0.001),
    ] {
        let settings = DmpSettings {
            kernels: 30,
            widths,
            ..Default::default()
        };
        let mut dmp = DiscreteDmp::new(settings, &[0.0], &[1.0], 1.0).unwrap();
        dmp.learn(&[(&t, &y)], regression, false).unwrap();
        let r = dmp.rollout(0.001, 1000).unwrap();
        let err = rms(&r.y, &y);
        assert!(err < limit, "{regression:?}: RMS {err} (amplitude 1)");
    }
}

#[test]
fn anchor_3_time_scaling() {
    let (t, y) = min_jerk(0.0, 1.0, 0.001);
    let settings = DmpSettings {
        kernels: 20,
        ..Default::default()
    };
    let mut dmp = DiscreteDmp::new(settings, &[0.0], &[1.0], 1.0).unwrap();
    dmp.learn(&[(&t, &y)], Regression::Ridge(1e-8), false)
        .unwrap();
    let fast = dmp.rollout(0.001, 1000).unwrap();
    dmp.reset(&[0.0], &[1.0], 2.0).unwrap();
    let slow = dmp.rollout(0.001, 2000).unwrap();
    let worst = (0..=1000)
        .map(|k| (slow.y[2 * k] - fast.y[k]).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-4, "worst {worst}");
}

#[test]
fn anchor_4_goal_scaling_and_the_pastor_form() {
    let (t, y) = min_jerk(0.0, 1.0, 0.001);
    let mut dmp = DiscreteDmp::new(
        DmpSettings {
            kernels: 20,
            ..Default::default()
        },
        &[0.0],
        &[1.0],
        1.0,
    )
    .unwrap();
    dmp.learn(&[(&t, &y)], Regression::Ridge(1e-8), false)
        .unwrap();
    let base = dmp.rollout(0.001, 1000).unwrap();
    dmp.reset(&[0.0], &[2.5], 1.0).unwrap();
    let scaled = dmp.rollout(0.001, 1000).unwrap();
    let worst = base
        .y
        .iter()
        .zip(&scaled.y)
        .map(|(a, b)| (b - 2.5 * a).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "Ijspeert scaling is affine: {worst}");
    // Pastor: moving the goal does not change the initial acceleration (no jump; in the
    // Ijspeert form it scales with g − y0), and the rollout converges to the new goal.
    let settings = DmpSettings {
        kernels: 20,
        formulation: Formulation::Pastor,
        ..Default::default()
    };
    let mut p = DiscreteDmp::new(settings, &[0.0], &[1.0], 1.0).unwrap();
    p.learn(&[(&t, &y)], Regression::Ridge(1e-8), false)
        .unwrap();
    let ydd0 = |d: &mut DiscreteDmp, g: f64| {
        d.reset(&[0.0], &[g], 1.0).unwrap();
        d.rollout(0.001, 0).unwrap().ydd[0]
    };
    let (a, b) = (ydd0(&mut p, 1.0), ydd0(&mut p, 1.5));
    assert!(
        (a - b).abs() < 1e-9 * a.abs().max(1.0),
        "Pastor: ÿ(0) {a} vs {b}"
    );
    let (a, b) = (ydd0(&mut dmp, 1.0), ydd0(&mut dmp, 1.5));
    assert!(
        (b - 1.5 * a).abs() < 1e-9 * a.abs().max(1.0),
        "Ijspeert: ÿ(0) scales, {a} vs {b}"
    );
    p.reset(&[0.0], &[1.5], 1.0).unwrap();
    for _ in 0..2000 {
        p.step(0.001, StepInput::default()).unwrap();
    }
    assert!(
        (p.state().y[0] - 1.5).abs() < 1e-3,
        "converges to the new goal: {}",
        p.state().y[0]
    );
}

#[test]
fn anchor_5_edge_cases() {
    // g = y0 in the Ijspeert form: no NaN, a warning flag, stays at the start.
    let (t, y) = min_jerk(0.0, 1.0, 0.001);
    let mut dmp = DiscreteDmp::new(DmpSettings::default(), &[0.3], &[0.3], 1.0).unwrap();
    assert!(dmp.degenerate_goal);
    let r = dmp.rollout(0.001, 1000).unwrap();
    assert!(r.y.iter().all(|v| v.is_finite() && (v - 0.3).abs() < 1e-12));
    // Learning from a demo that returns to its start does not produce NaN either.
    let back: Vec<f64> = y.iter().map(|v| (std::f64::consts::PI * v).sin()).collect();
    let mut d2 = DiscreteDmp::new(DmpSettings::default(), &[0.0], &[0.0], 1.0).unwrap();
    d2.learn(&[(&t, &back)], Regression::Lwr, false).unwrap();
    assert!(d2.weights().iter().all(|w| w.is_finite()));
    // A sign flip of g − y0 mirrors the movement (Ijspeert), and a changed duration still
    // reaches the goal.
    let mut m = DiscreteDmp::new(
        DmpSettings {
            kernels: 20,
            ..Default::default()
        },
        &[0.0],
        &[1.0],
        1.0,
    )
    .unwrap();
    m.learn(&[(&t, &y)], Regression::Ridge(1e-8), false)
        .unwrap();
    m.reset(&[0.0], &[-1.0], 1.0).unwrap();
    let mirrored = m.rollout(0.001, 1000).unwrap();
    assert!(mirrored.y.iter().zip(&y).all(|(a, b)| (a + b).abs() < 1e-3));
    m.reset(&[0.0], &[1.0], 0.4).unwrap();
    let short = m.rollout(0.001, 800).unwrap();
    assert!((short.y.last().unwrap() - 1.0).abs() < 1e-3);
    // Bad input is an error, not a panic.
    assert!(DiscreteDmp::new(DmpSettings::default(), &[0.0], &[1.0, 2.0], 1.0).is_err());
    assert!(m.reset(&[0.0], &[1.0], 0.0).is_err());
    assert!(
        m.step(
            0.01,
            StepInput {
                noise: Some(&[1.0, 2.0]),
                ..Default::default()
            }
        )
        .is_err()
    );
}

#[test]
fn phase_stopping_slows_the_phase_while_tracking_lags() {
    let settings = DmpSettings {
        phase_stop_gain: 100.0,
        ..Default::default()
    };
    let mut free = DiscreteDmp::new(settings, &[0.0], &[1.0], 1.0).unwrap();
    let mut held = free.clone();
    for _ in 0..300 {
        free.step(0.001, StepInput::default()).unwrap();
        held.step(
            0.001,
            StepInput {
                tracking_error: Some(&[0.3]),
                ..Default::default()
            },
        )
        .unwrap();
    }
    // 1 + 100 · 0.09 = 10× slower phase.
    let expected = (-(100f64.ln()) * 0.3 / 10.0).exp();
    assert!(
        (held.state().x - expected).abs() < 1e-6,
        "{} vs {expected}",
        held.state().x
    );
    assert!(held.state().x > free.state().x);
}

#[test]
fn anchor_6_obstacle_avoidance() {
    let start = [0.0, 0.0];
    let goal = [1.0, 1.0];
    let obstacle = vec![0.5, 0.5 + 1e-3];
    let run = |coupled: bool| {
        let mut dmp = DiscreteDmp::new(DmpSettings::default(), &start, &goal, 1.0).unwrap();
        let avoid = ObstacleAvoidance::new(vec![obstacle.clone()]);
        let mut clearance = f64::INFINITY;
        let mut c = [0.0; 2];
        for _ in 0..2000 {
            let s = dmp.state().clone();
            let yd: Vec<f64> = s.z.iter().map(|z| z / dmp.tau()).collect();
            avoid.accel(&s.y, &yd, &mut c);
            let input = StepInput {
                coupling: coupled.then_some(&c[..]),
                ..Default::default()
            };
            dmp.step(0.001, input).unwrap();
            let y = &dmp.state().y;
            clearance =
                clearance.min(((y[0] - obstacle[0]).powi(2) + (y[1] - obstacle[1]).powi(2)).sqrt());
        }
        (clearance, dmp.state().y.clone())
    };
    let (free, _) = run(false);
    let (avoided, end) = run(true);
    assert!(free < 0.01, "the straight path passes the obstacle: {free}");
    assert!(avoided > 0.05, "clearance with the coupling: {avoided}");
    assert!(
        (end[0] - 1.0).abs() < 0.01 && (end[1] - 1.0).abs() < 0.01,
        "goal reached: {end:?}"
    );
}

#[test]
fn anchor_7_quaternion_dmp() {
    let q0 = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
    let goal = UnitQuaternion::from_euler_angles(1.0, 0.5, -0.7);
    let mut dmp = QuaternionDmp::new(10, q0, goal, 1.0);
    let mut worst_norm: f64 = 0.0;
    for _ in 0..1500 {
        dmp.step(0.001, None);
        worst_norm = worst_norm.max((dmp.q.norm() - 1.0).abs());
    }
    assert!(worst_norm < 1e-9, "unit norm: {worst_norm}");
    assert!(
        dmp.q.angle_to(&goal) < 1e-3,
        "goal reached: {}",
        dmp.q.angle_to(&goal)
    );
    // q and −q as goal give the same motion.
    let neg_goal = UnitQuaternion::new_unchecked(-goal.into_inner());
    let mut a = QuaternionDmp::new(10, q0, goal, 1.0);
    let mut b = QuaternionDmp::new(10, q0, neg_goal, 1.0);
    for _ in 0..500 {
        a.step(0.001, None);
        b.step(0.001, None);
    }
    assert!(a.q.angle_to(&b.q) < 1e-9);
    // Imitation of a rotation demo reproduces it.
    let times: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.001).collect();
    let demo: Vec<UnitQuaternion<f64>> = times
        .iter()
        .map(|&t| {
            let s = 10.0 * t.powi(3) - 15.0 * t.powi(4) + 6.0 * t.powi(5);
            UnitQuaternion::from_scaled_axis(Vector3::new(
                0.8 * s,
                -0.4 * s * s,
                0.3 * (std::f64::consts::PI * t).sin().powi(2),
            ))
        })
        .collect();
    let mut learned = QuaternionDmp::new(30, q0, goal, 1.0);
    learned.learn(&times, &demo).unwrap();
    let mut worst: f64 = 0.0;
    for q in demo.iter().skip(1) {
        learned.step(0.001, None);
        worst = worst.max(learned.q.angle_to(q));
    }
    assert!(worst < 0.02, "worst angle from the demo {worst} rad");
    // Cartesian: position and orientation share the phase.
    let mut cart = CartesianDmp::new(
        DmpSettings::default(),
        [0.0; 3],
        q0,
        [1.0, 0.0, 0.5],
        goal,
        1.0,
    )
    .unwrap();
    for _ in 0..100 {
        cart.step(0.01).unwrap();
    }
    assert_eq!(cart.orientation.x, cart.position.state().x);
}

#[test]
fn anchor_8_rhythmic_dmp() {
    let period = 0.8;
    let times: Vec<f64> = (0..=800).map(|k| k as f64 * 0.001).collect();
    let demo: Vec<f64> = times
        .iter()
        .map(|t| {
            let w = std::f64::consts::TAU * t / period;
            0.5 + w.sin() + 0.3 * (2.0 * w).cos()
        })
        .collect();
    let mut dmp = RhythmicDmp::new(1, 40, 1.0);
    dmp.learn_period(&times, &demo).unwrap();
    assert!((dmp.tau * std::f64::consts::TAU - period).abs() < 1e-12);
    // After a transient of 3 periods, one period matches the demo to 1 % of its range.
    dmp.reset(&[demo[0]]);
    for _ in 0..(3 * 800) {
        dmp.step(0.001);
    }
    let mut worst: f64 = 0.0;
    for d in demo.iter().skip(1) {
        dmp.step(0.001);
        worst = worst.max((dmp.y[0] - d).abs());
    }
    let range = demo.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - demo.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(worst < 0.01 * range, "worst {worst} (range {range})");
}

fn via_point_task() -> DmpTask {
    let settings = DmpSettings {
        kernels: 10,
        ..Default::default()
    };
    DmpTask {
        dmp: DiscreteDmp::new(settings, &[0.0], &[1.0], 1.0).unwrap(),
        steps: 200,
        objective: Objective::ViaPoint,
    }
}

fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb: f64 = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    dot / (na * nb)
}

/// Central differences of the noiseless return (small exploration: the expected return's
/// gradient is that of the noiseless one up to O(σ²)).
fn reference_gradient(task: &DmpTask, theta: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = task.params();
    let ret = |th: &[f64]| {
        let mut r = vec![0.0; task.steps()];
        let mut f = vec![0.0; task.steps() * n];
        task.rollout(th, &vec![0.0; task.steps()], &mut r, &mut f)
            .unwrap();
        (r.iter().sum::<f64>(), f)
    };
    let (_, features) = ret(theta);
    let grad = (0..n)
        .map(|i| {
            let (mut p, mut m) = (theta.to_vec(), theta.to_vec());
            p[i] += 1e-4;
            m[i] -= 1e-4;
            (ret(&p).0 - ret(&m).0) / 2e-4
        })
        .collect();
    (grad, features)
}

#[test]
fn gradient_estimators_point_the_right_way() {
    let task = via_point_task();
    let n = task.params();
    let theta: Vec<f64> = (0..n).map(|i| 20.0 * ((i as f64) * 0.7).sin()).collect();
    let sigma = 2.0;
    let (reference, features) = reference_gradient(&task, &theta);
    let fisher = fisher_from_features(&features, n, sigma);
    let f = nalgebra::DMatrix::from_row_slice(n, n, &fisher);
    let natural_ref = f
        .clone()
        .lu()
        .solve(&nalgebra::DVector::from_row_slice(&reference))
        .unwrap();
    let batch = sample_batch(&task, &theta, sigma, 4000, 11, 0).unwrap();
    let vpg = vpg_gradient(&batch, n);
    let tv = vpg_tv_gradient(&batch, n);
    let (w, _) = enac_gradient(&batch, n, 0.0).unwrap();
    assert!(
        cosine(&vpg, &reference) > 0.9,
        "VPG cosine {}",
        cosine(&vpg, &reference)
    );
    assert!(
        cosine(&tv, &reference) > 0.9,
        "VPG-TV cosine {}",
        cosine(&tv, &reference)
    );
    assert!(
        cosine(&w, natural_ref.as_slice()) > 0.9,
        "eNAC cosine {}",
        cosine(&w, natural_ref.as_slice())
    );
}

#[test]
fn enac_equals_the_explicit_inverse_fisher_times_the_gradient() {
    // On the same rollouts: w from eNAC's regression with offset equals F̂⁻¹ ĝ with the sample
    // Fisher F̂ = ⟨(ψ − ψ̄)(ψ − ψ̄)ᵀ⟩ and gradient ĝ = ⟨(ψ − ψ̄)(R − R̄)⟩.
    let task = via_point_task();
    let n = task.params();
    let theta = vec![5.0; n];
    let batch = sample_batch(&task, &theta, 1.0, 60, 5, 0).unwrap();
    let (w, _) = enac_gradient(&batch, n, 0.0).unwrap();
    let psi = batch.episode_scores(n);
    let ret = batch.returns();
    let m = psi.len() as f64;
    let mean_psi: Vec<f64> = (0..n)
        .map(|i| psi.iter().map(|p| p[i]).sum::<f64>() / m)
        .collect();
    let mean_r = ret.iter().sum::<f64>() / m;
    let mut fisher = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut g = nalgebra::DVector::<f64>::zeros(n);
    for (p, r) in psi.iter().zip(&ret) {
        for i in 0..n {
            g[i] += (p[i] - mean_psi[i]) * (r - mean_r) / m;
            for j in 0..n {
                fisher[(i, j)] += (p[i] - mean_psi[i]) * (p[j] - mean_psi[j]) / m;
            }
        }
    }
    let explicit = fisher.lu().solve(&g).unwrap();
    for i in 0..n {
        assert!(
            (w[i] - explicit[i]).abs() <= 1e-6 * explicit.amax(),
            "{i}: {} vs {}",
            w[i],
            explicit[i]
        );
    }
}

mod common;

fn arm_task(objective: Objective) -> apprentice::task::reach::DmpArmTask {
    use apprentice::task::reach::{DmpArmTask, Tracking};
    let model = common::project_model("reach");
    let dmp = DiscreteDmp::new(DmpSettings::default(), &[0.0, 0.0], &[1.0, 1.0], 1.0).unwrap();
    DmpArmTask::new(model, dmp, Tracking::PositionActuators, 100, objective).unwrap()
}

#[test]
fn the_simulated_arm_tracks_the_dmp() {
    let task = arm_task(Objective::MinimumMotorCommand);
    let r = apprentice::learn::dmp_policy::rollout(&task, &[0.0; 20], &[]).unwrap();
    let dofs = 2;
    let last = &r.q[100 * dofs..];
    assert!(
        last.iter().all(|q| (q - 1.0).abs() < 0.05),
        "final joints {last:?}"
    );
    let lag =
        r.q.iter()
            .zip(&r.dmp_y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
    assert!(
        lag < 0.4,
        "the servos (kp 20) follow the DMP within 0.4 rad: {lag}"
    );
    assert!(r.rewards.iter().all(|x| x.is_finite() && *x <= 0.0));
    // A DMP of the wrong dimension is refused.
    let dmp3 = DiscreteDmp::new(DmpSettings::default(), &[0.0; 3], &[1.0; 3], 1.0).unwrap();
    assert!(
        apprentice::task::reach::DmpArmTask::new(
            common::project_model("reach"),
            dmp3,
            apprentice::task::reach::Tracking::PositionActuators,
            100,
            Objective::ViaPoint
        )
        .is_err()
    );
}

#[test]
fn every_method_improves_the_via_point_return_on_the_arm() {
    use apprentice::dmp::episodic::{LearnSettings, Method, learn};
    let task = arm_task(Objective::ViaPoint);
    let theta0 = vec![0.0; task.params()];
    let settings = LearnSettings {
        rollouts: 300,
        ..Default::default()
    };
    for method in Method::ALL {
        let curve = learn(&task, &theta0, method, &settings, 3).unwrap();
        let (first, last) = (curve.returns[0], *curve.returns.last().unwrap());
        assert!(
            last > first + 0.1 * first.abs(),
            "{method:?}: {first} -> {last}"
        );
        assert!(*curve.rollouts.last().unwrap() <= 300);
    }
}

#[test]
fn the_reach_arm_is_an_environment_and_the_dmp_a_policy() {
    use apprentice::env::{EpisodeOptions, VecEnv};
    use apprentice::learn::dmp_policy::DmpPolicy;
    use apprentice::task::Task;
    let task = arm_task(Objective::ViaPoint);
    assert_eq!(
        (task.obs_dim(), task.action_dim(), task.horizon()),
        (7, 2, 100)
    );
    // Weights that bend the path; the environment's return is the simulated rollout's.
    let theta: Vec<f64> = (0..20).map(|i| 30.0 * ((i as f64) * 0.7).sin()).collect();
    let direct = apprentice::learn::dmp_policy::rollout(&task, &theta, &[]).unwrap();
    let mut envs = VecEnv::new(&task, 2).unwrap();
    let run = |envs: &mut VecEnv<_>, options: EpisodeOptions, sigma: f64| {
        envs.run_episodes(
            7,
            options,
            |_| DmpPolicy::new(&task, &theta, sigma),
            &|_| {},
        )
        .unwrap()
    };
    let episodes = run(&mut envs, EpisodeOptions::new(1).recorded(), 0.0);
    let record = episodes[0].record.as_ref().unwrap();
    assert_eq!(record.rewards.len(), 100);
    for (t, (a, b)) in record.rewards.iter().zip(&direct.rewards).enumerate() {
        assert!(
            (a - b).abs() <= 1e-9 * b.abs().max(1.0),
            "step {t}: {a} vs {b}"
        );
    }
    // The zero-weight DMP reaches its goal (1, 1) at rest: a success on the final state.
    let zero = vec![0.0; 20];
    let reached = envs
        .run_episodes(
            0,
            EpisodeOptions::new(1),
            |_| DmpPolicy::new(&task, &zero, 0.0),
            &|_| {},
        )
        .unwrap();
    assert!(reached[0].success, "{:?}", reached[0]);
    // Sampled DMPs explore: another return, the same one on a rerun with the seed.
    let a = run(&mut envs, EpisodeOptions::new(4).sampled(), 5.0);
    let b = run(&mut envs, EpisodeOptions::new(4).sampled(), 5.0);
    assert_ne!(a[0].episode_return, episodes[0].episode_return);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.episode_return, y.episode_return);
    }
    assert!(DmpPolicy::new(&task, &theta, f64::NAN).is_err());
    assert!(DmpPolicy::new(&task, &theta[..3], 0.0).is_err());
}

/// The DMP rollout as the reach task computed it before it ran on the one episode function:
/// the primitive integrated beside the arm in one direct loop (an independent reference).
fn reference_rollout(
    task: &apprentice::task::reach::DmpArmTask,
    theta: &[f64],
    noise: &[f64],
) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    use apprentice::dmp::discrete::StepInput;
    use apprentice::sim::Data;
    use apprentice::task::Task;
    use apprentice::task::reach::Tracking;
    let model = task.model();
    let mut dmp = task.dmp.clone();
    dmp.set_weights(theta).unwrap();
    let (y0, g, tau) = (dmp.start().to_vec(), dmp.goal().to_vec(), dmp.tau());
    dmp.reset(&y0, &g, tau).unwrap();
    let dofs = dmp.dofs();
    let (n, k) = (dmp.weights().len(), dmp.kernels());
    let dt = tau / task.steps as f64;
    let joints: Vec<(usize, usize)> = (0..model.nu())
        .map(|a| {
            let j = model.actuator_joint(a).unwrap().unwrap();
            (
                model.joint_qpos_address(j).unwrap(),
                model.joint_dof_address(j).unwrap(),
            )
        })
        .collect();
    let ranges = model.ctrl_ranges();
    let mut data = Data::new(model).unwrap();
    for (d, &(adr, _)) in joints.iter().enumerate() {
        data.qpos_mut()[adr] = y0[d];
    }
    data.forward(model).unwrap();
    let read = |data: &Data| -> (Vec<f64>, Vec<f64>) {
        (
            joints.iter().map(|&(a, _)| data.qpos()[a]).collect(),
            joints.iter().map(|&(_, a)| data.qvel()[a]).collect(),
        )
    };
    let (mut ys, mut qs, mut rewards, mut features) = (
        Vec::new(),
        Vec::new(),
        Vec::new(),
        vec![0.0; task.steps * n],
    );
    ys.extend_from_slice(&dmp.state().y);
    qs.extend(read(&data).0);
    let mut phi = vec![0.0; k];
    let mut ctrl = vec![0.0; dofs];
    for t in 0..task.steps {
        let x = dmp.state().x;
        for d in 0..dofs {
            dmp.features(d, x, &mut phi);
            features[t * n + d * k..t * n + (d + 1) * k].copy_from_slice(&phi);
        }
        let e = (!noise.is_empty()).then(|| &noise[t * dofs..(t + 1) * dofs]);
        dmp.step(
            dt,
            StepInput {
                noise: e,
                ..Default::default()
            },
        )
        .unwrap();
        let target = dmp.state().y.clone();
        let target_vel: Vec<f64> = dmp.state().z.iter().map(|z| z / tau).collect();
        let (q, qd) = read(&data);
        for d in 0..dofs {
            ctrl[d] = match task.tracking {
                Tracking::PositionActuators => target[d],
                Tracking::Pd { kp, kd } => kp * (target[d] - q[d]) + kd * (target_vel[d] - qd[d]),
            };
            if let Some(Some((lo, hi))) = ranges.get(d) {
                ctrl[d] = ctrl[d].clamp(*lo, *hi);
            }
        }
        data.control_step(model, &ctrl, task.substeps).unwrap();
        let (q1, qd1) = read(&data);
        let mut r = 0.0;
        for d in 0..dofs {
            let qdd = (qd1[d] - qd[d]) / dt;
            r += task
                .objective
                .reward(t, task.steps, q1[d], qd1[d], qdd, g[d]);
        }
        r -= task.effort_weight * ctrl.iter().map(|u| u * u).sum::<f64>();
        rewards.push(r);
        ys.extend_from_slice(&target);
        qs.extend_from_slice(&q1);
    }
    (ys, qs, rewards, features)
}

#[test]
fn the_dmp_rollout_on_the_episode_function_is_the_direct_loops_bit_for_bit() {
    use apprentice::learn::dmp_policy::rollout;
    use rand::{Rng, SeedableRng};
    let mut task = arm_task(Objective::ViaPoint);
    task.effort_weight = 1e-3;
    let theta: Vec<f64> = (0..20).map(|i| 30.0 * ((i as f64) * 0.7).sin()).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let noise: Vec<f64> = (0..100 * 2)
        .map(|_| rng.random_range(-20.0..20.0))
        .collect();
    for noise in [&[][..], &noise[..]] {
        let r = rollout(&task, &theta, noise).unwrap();
        let (y, q, rewards, features) = reference_rollout(&task, &theta, noise);
        assert_eq!(r.dmp_y, y);
        assert_eq!(r.q, q);
        assert_eq!(r.rewards, rewards);
        assert_eq!(r.features, features);
    }
    // Noise of a length that is not a multiple of the dofs is refused, not misread.
    assert!(rollout(&task, &theta, &noise[..3]).is_err());
}

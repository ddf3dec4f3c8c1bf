//! Guided policy search's policy half (MDGPS): the S-step's precision-weighted loss, the
//! policy's linearization, the held-out positions' task, the settings, and a short run that
//! gives the same numbers on one thread and on two.

use std::ops::ControlFlow;

use apprentice::control::dynamics::Samples;
use apprentice::control::tvlg::Shape;
use apprentice::learn::gps::GpsSettings;
use apprentice::learn::gps::mdgps::{MdgpsSettings, SStepData, linearize_policy, s_step, train};
use apprentice::nn::{Activation, AdamSettings, BcLoss, BcTrainer, GaussianPolicy};
use apprentice::sim::{Data, Model};
use apprentice::task::peg::{Peg, PegKind};
use apprentice::task::{AtParams, Task};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};

fn policy(obs: usize, act: usize, seed: u64) -> GaussianPolicy<f32> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    GaussianPolicy::new(obs, act, &[16], Activation::Tanh, 0.0, &mut rng).unwrap()
}

/// `n` points in 3-D with targets a fixed linear function of them, each with precision
/// `precision`·I (2 actions).
fn data(n: usize, precision: f64, seed: u64, shift: f64) -> SStepData {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut d = SStepData::default();
    for _ in 0..n {
        let o: Vec<f64> = (0..3).map(|_| rng.random_range(-1.0..1.0)).collect();
        d.targets.push(o[0] - 0.5 * o[1] + shift);
        d.targets.push(0.3 * o[2] - shift);
        d.precisions.extend([precision, 0.0, 0.0, precision]);
        d.obs.extend(o);
    }
    d
}

#[test]
fn the_s_step_lowers_its_loss_and_weights_each_point_by_its_precision() {
    let adam = AdamSettings {
        learning_rate: 3e-3,
        ..AdamSettings::default()
    };
    // Fixed targets: the loss falls.
    let mut p = policy(3, 2, 0);
    let mut trainer = BcTrainer::new(&p, BcLoss::Mse, adam).unwrap();
    let d = data(200, 1.0, 1, 0.0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let report = s_step(&mut p, &mut trainer, &d, 2000, 25, &mut rng).unwrap();
    assert!(
        report.loss_last < 0.05 * report.loss_first,
        "{} → {}",
        report.loss_first,
        report.loss_last
    );
    // The closed-form variance: 1 / mean precision.
    assert_eq!(report.policy_var, vec![1.0, 1.0]);
    assert_eq!(p.log_std(), &[0.0, 0.0]);
    // Zero precision everywhere (no weight decay): the network does not move at all.
    let mut p = policy(3, 2, 0);
    let before = p.network_params().to_vec();
    let mut trainer = BcTrainer::new(&p, BcLoss::Mse, adam).unwrap();
    let zero = data(200, 0.0, 1, 0.0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    // (The closed-form variance needs a positive mean precision: that is the one error.)
    assert!(s_step(&mut p, &mut trainer, &zero, 200, 25, &mut rng).is_err());
    assert_eq!(p.network_params(), &before[..]);
    // Two sets of targets at the same observations, one with precision 1 and one with 0: the
    // network learns the first and ignores the second.
    let mut p = policy(3, 2, 0);
    let mut trainer = BcTrainer::new(&p, BcLoss::Mse, adam).unwrap();
    let mut mixed = data(200, 1.0, 1, 0.0);
    let other = data(200, 0.0, 1, 5.0);
    mixed.obs.extend(&other.obs);
    mixed.targets.extend(&other.targets);
    mixed.precisions.extend(&other.precisions);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    s_step(&mut p, &mut trainer, &mixed, 3000, 25, &mut rng).unwrap();
    let mut ws = Default::default();
    let mut action = [0.0; 2];
    let mut worst: f64 = 0.0;
    for i in 0..50 {
        p.act(&mixed.obs[3 * i..3 * i + 3], &mut action, &mut ws)
            .unwrap();
        worst = worst
            .max((action[0] - mixed.targets[2 * i]).abs())
            .max((action[1] - mixed.targets[2 * i + 1]).abs());
    }
    assert!(
        worst < 0.15,
        "the precision-1 targets are off by {worst} (the others by 5)"
    );
}

#[test]
fn the_linearization_of_a_known_linear_gaussian_policy_recovers_its_gains() {
    let (dx, du, steps, n) = (4, 2, 3, 30);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let gains: Vec<DMatrix<f64>> = (0..steps)
        .map(|_| DMatrix::from_fn(du, dx, |_, _| rng.random_range(-2.0..2.0)))
        .collect();
    let biases: Vec<DVector<f64>> = (0..steps)
        .map(|_| DVector::from_fn(du, |_, _| rng.random_range(-1.0..1.0)))
        .collect();
    let (mut x, mut mu) = (Vec::new(), Vec::new());
    for _ in 0..n {
        for t in 0..steps {
            let xt = DVector::from_fn(dx, |_, _| rng.random_range(-1.0..1.0));
            let m = &gains[t] * &xt + &biases[t];
            x.extend(xt.iter());
            mu.extend(m.iter());
        }
    }
    // The network's mean actions stand where a sample's actions do.
    let samples = Samples {
        dx,
        du,
        steps,
        x: &x,
        u: &mu,
    };
    let var = [0.3, 0.05];
    let lin = linearize_policy(&samples, &var, None, 0.0, &Shape::unbounded(dx, du)).unwrap();
    for t in 0..steps {
        let k = lin.gain_matrix(t);
        assert!(
            (&k - &gains[t]).abs().max() < 1e-9,
            "t {t}: {k} vs {}",
            gains[t]
        );
        let b = lin.affine_bias(t).unwrap();
        assert!((&b - &biases[t]).abs().max() < 1e-9);
        // The conditional covariance is ~0: Σ̄ is the network's own variance.
        let cov = lin.covariance_matrix(t);
        let expected = DMatrix::from_diagonal(&DVector::from_column_slice(&var));
        assert!((&cov - &expected).abs().max() < 1e-9, "{cov}");
    }
    // With the mixture prior, over a time-invariant policy (so that the mixture of every
    // step's points holds the same relation): the gains stay, nearly (the prior counts as
    // about one more point).
    let (mut x2, mut mu2) = (Vec::new(), Vec::new());
    for _ in 0..n {
        for _ in 0..steps {
            let xt = DVector::from_fn(dx, |_, _| rng.random_range(-1.0..1.0));
            let m = &gains[0] * &xt + &biases[0];
            x2.extend(xt.iter());
            mu2.extend(m.iter());
        }
    }
    let invariant = Samples {
        x: &x2,
        u: &mu2,
        ..samples
    };
    let mut prior = apprentice::control::dynamics::MixturePrior::new(
        apprentice::control::dynamics::GmmSettings::default(),
        0,
    )
    .unwrap();
    let lin = linearize_policy(
        &invariant,
        &var,
        Some(&mut prior),
        1e-9,
        &Shape::unbounded(dx, du),
    )
    .unwrap();
    assert_eq!(prior.clusters(), 2);
    for t in 0..steps {
        let err = (lin.gain_matrix(t) - &gains[0]).abs().max();
        assert!(err < 1e-2, "t {t}: {err}");
    }
    // Too few samples, and mismatched arrays, are errors.
    let one = Samples {
        x: &x[..steps * dx],
        u: &mu[..steps * du],
        ..samples
    };
    assert!(linearize_policy(&one, &var, None, 0.0, &Shape::unbounded(dx, du)).is_err());
    assert!(linearize_policy(&samples, &[0.1], None, 0.0, &Shape::unbounded(dx, du)).is_err());
}

#[test]
fn a_held_out_position_resets_the_task_there() {
    let model = Model::from_xml_path(apprentice::models::path("peg2d")).unwrap();
    let peg = Peg::new(PegKind::Planar, model).unwrap();
    let mut at = AtParams::new(
        peg.clone(),
        vec![vec![0.0, 0.0, 0.0], vec![0.025, 0.0, 0.0]],
    )
    .unwrap();
    assert_eq!(at.conditions(), 2);
    let mut data = Data::new(peg.model()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    at.reset(1, &mut rng, &mut data).unwrap();
    assert_eq!(at.task.offset(), [0.025, 0.0, 0.0]);
    at.reset(0, &mut rng, &mut data).unwrap();
    assert_eq!(at.task.offset(), [0.0, 0.0, 0.0]);
    assert!(at.reset(2, &mut rng, &mut data).is_err());
    // Positions the task refuses, and none at all, are errors.
    assert!(AtParams::new(peg.clone(), vec![vec![f64::NAN, 0.0, 0.0]]).is_err());
    assert!(AtParams::new(peg.clone(), vec![vec![0.0]]).is_err());
    assert!(AtParams::new(peg, vec![]).is_err());
}

#[test]
fn the_settings_come_from_the_task_file_and_refuse_bad_values_by_name() {
    let peg2d = MdgpsSettings::for_task("peg2d");
    assert_eq!(peg2d.heldout.len(), 9);
    assert_eq!(MdgpsSettings::for_task("peg3d").heldout.len(), 9);
    assert!(MdgpsSettings::for_task("cartpole").heldout.is_empty());
    for (bad, name) in [
        (
            MdgpsSettings {
                batch_size: 0,
                ..peg2d.clone()
            },
            "mdgps.batch_size",
        ),
        (
            MdgpsSettings {
                min_step_mult: 4.0,
                ..peg2d.clone()
            },
            "mdgps.max_step_mult",
        ),
        (
            MdgpsSettings {
                heldout: vec![vec![f64::NAN]],
                ..peg2d.clone()
            },
            "mdgps.heldout[0]",
        ),
        (
            MdgpsSettings {
                hidden: vec![],
                ..peg2d.clone()
            },
            "mdgps.hidden",
        ),
    ] {
        let e = bad.check().unwrap_err().to_string();
        assert!(e.contains(name), "{e}");
    }
}

#[test]
fn a_short_run_gives_the_same_numbers_on_one_thread_and_on_two() {
    let model = Model::from_xml_path(apprentice::models::path("peg2d")).unwrap();
    let task = Peg::new(PegKind::Planar, model).unwrap();
    let gps = GpsSettings::for_task("peg2d");
    let settings = MdgpsSettings {
        iterations: 2,
        sstep_iterations: 300,
        eval_episodes: 2,
        heldout: vec![vec![0.0, 0.0, 0.0]],
        ..MdgpsSettings::for_task("peg2d")
    };
    let run_on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            train(&task, &gps, &settings, 3, None, |_| {
                ControlFlow::Continue(())
            })
            .unwrap()
        })
    };
    let (one, two) = (run_on(1), run_on(2));
    assert_eq!(one.policy.params, two.policy.params);
    assert_eq!(one.controllers, two.controllers);
    assert_eq!(one.history.len(), 2);
    for (a, b) in one.history.iter().zip(&two.history) {
        let strip = |it: &apprentice::learn::gps::mdgps::MdgpsIteration| {
            let mut v = serde_json::to_value(it).unwrap();
            v.as_object_mut().unwrap().remove("seconds");
            v
        };
        assert_eq!(strip(a), strip(b));
    }
    // Four conditions of 5 samples an iteration; the S-step saw all of their steps.
    let last = one.history.last().unwrap();
    assert_eq!(last.samples, 40);
    assert_eq!(last.sstep.points, 4 * 5 * task.horizon());
    assert!(one.history[0].catch_up.is_some() && last.catch_up.is_none());
    // The C-step moved each controller toward the network within its bound.
    for c in &last.conditions {
        assert!(c.kl > 0.0 && c.kl.is_finite(), "{c:?}");
    }
    // The network sees what the task observes.
    assert_eq!(one.policy.obs_dim(), task.obs_dim());
}

#[test]
fn reset_noise_replay_and_on_policy_sampling_change_what_the_s_step_sees() {
    let model = Model::from_xml_path(apprentice::models::path("peg2d")).unwrap();
    let task = Peg::new(PegKind::Planar, model).unwrap();
    let gps = GpsSettings::for_task("peg2d");
    // A short run of `iterations` with `change` applied to peg2d's settings.
    let run = |iterations: usize, change: &dyn Fn(&mut MdgpsSettings)| {
        let mut settings = MdgpsSettings {
            iterations,
            sstep_iterations: 20,
            eval_episodes: 1,
            heldout: vec![],
            ..MdgpsSettings::for_task("peg2d")
        };
        change(&mut settings);
        train(&task, &gps, &settings, 0, None, |_| {
            ControlFlow::Continue(())
        })
        .unwrap()
    };
    let cost = |r: &apprentice::learn::gps::mdgps::MdgpsRun, i: usize| {
        r.history[i].conditions[0].mean_cost
    };
    // Under the reset noise the samples start elsewhere.
    let off = run(2, &|_| {});
    let noisy = run(1, &|s| s.sample_reset_noise = true);
    assert_ne!(cost(&off, 0), cost(&noisy, 0));
    assert!(noisy.history[0].heldout.is_none());
    // Replay: the second S-step trains on both iterations' samples.
    let replayed = run(2, &|s| s.replay_iterations = 1);
    assert_eq!(
        replayed.history[1].sstep.points,
        2 * replayed.history[0].sstep.points
    );
    // On-policy: the first iteration samples the controllers, the second the network.
    let on = run(2, &|s| s.on_policy = true);
    assert_eq!(cost(&on, 0), cost(&off, 0));
    assert_ne!(cost(&on, 1), cost(&off, 1));
}

#[test]
fn training_positions_of_its_own_move_the_swimmers_target_and_each_gets_a_controller() {
    use apprentice::task::swimmer::Swimmer;
    let model = Model::from_xml_path(apprentice::models::path("swimmer")).unwrap();
    let mut task = Swimmer::new(model).unwrap();
    // The swimmer's reset parameters are its target; bad ones are refused by what they are.
    assert_eq!(task.params(), vec![0.8, 0.0]);
    task.set_params(&[0.8, 0.1]).unwrap();
    assert_eq!(task.target(), [0.8, 0.1]);
    // The model's target site moves with it (what a video shows).
    let site = task.model().site_id("target").unwrap();
    let mut data = Data::new(task.model()).unwrap();
    data.forward(task.model()).unwrap();
    let shown = data.site_pos(site).unwrap();
    assert!(
        (shown[0] - 0.8).abs() < 1e-12 && (shown[1] - 0.1).abs() < 1e-12,
        "{shown:?}"
    );
    let e = task.set_params(&[0.8]).unwrap_err().to_string();
    assert!(e.contains("target"), "{e}");
    let e = task.set_params(&[0.8, f64::NAN]).unwrap_err().to_string();
    assert!(e.contains("target") && e.contains("NaN"), "{e}");
    task.set_params(&[0.8, 0.0]).unwrap();
    let settings = MdgpsSettings {
        iterations: 1,
        sstep_iterations: 20,
        eval_episodes: 2,
        conditions: vec![vec![0.8, 0.15], vec![0.8, -0.15]],
        heldout: vec![],
        ..MdgpsSettings::for_task("swimmer")
    };
    let gps = GpsSettings::for_task("swimmer");
    let run = train(&task, &gps, &settings, 0, None, |_| {
        ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(run.controllers.len(), 2);
    let first = &run.history[0];
    assert_eq!(first.conditions.len(), 2);
    assert_eq!(first.samples, 2 * gps.samples);
    assert_eq!(first.train.episodes, 2 * 2);
    // The two targets are mirror images: the samples' costs differ.
    assert_ne!(first.conditions[0].mean_cost, first.conditions[1].mean_cost);
    // Each condition's controller and the network, measured at its own target.
    assert_eq!(run.final_distances.len(), 2);
    for d in &run.final_distances {
        let (c, n) = (d.controller.unwrap(), d.network.unwrap());
        assert!(
            c.is_finite() && c > 0.0 && n.is_finite() && n > 0.0,
            "{d:?}"
        );
    }
    // A position of the wrong length is the task's error, before anything runs.
    let bad = MdgpsSettings {
        conditions: vec![vec![0.8, 0.1, 0.0]],
        ..settings.clone()
    };
    let e = train(&task, &gps, &bad, 0, None, |_| ControlFlow::Continue(()))
        .expect_err("a 3-value target is refused")
        .to_string();
    assert!(e.contains("target"), "{e}");
}

#[test]
fn the_comparison_counts_the_experts_plans_and_races_every_method_on_the_held_out_positions() {
    use apprentice::control::mpc::MpcSettings;
    use apprentice::learn::experts::PlannedExperts;
    use apprentice::learn::gps::mdgps::{MdgpsCompareSettings, Teacher, compare};
    use apprentice::task::PlanningTask;
    let model = Model::from_xml_path(apprentice::models::path("peg2d")).unwrap();
    let task = Peg::new(PegKind::Planar, model).unwrap();
    let gps = GpsSettings {
        samples: 2,
        ..GpsSettings::for_task("peg2d")
    };
    let settings = MdgpsSettings {
        iterations: 1,
        sstep_iterations: 20,
        eval_episodes: 1,
        heldout: vec![vec![0.0, 0.0, 0.0], vec![0.025, 0.0, 0.0]],
        ..MdgpsSettings::for_task("peg2d")
    };
    let run = train(&task, &gps, &settings, 0, None, |_| {
        ControlFlow::Continue(())
    })
    .unwrap();
    let ilqg = apprentice::control::ilqg::IlqgSettings {
        max_iterations: 2,
        ..task.ilqg_settings()
    };
    let experts =
        PlannedExperts::plan(&task, ilqg, 1.0, MpcSettings::default(), |_, _| {}).unwrap();
    assert_eq!(experts.plan_iterations.len(), 4);
    let cmp = MdgpsCompareSettings {
        budget_factor: 2,
        episodes_per_iteration: 4,
        epochs_per_iteration: 1,
        ..MdgpsCompareSettings::default()
    };
    let teacher = Teacher {
        experts: &experts,
        ilqg: &ilqg,
    };
    let mut points = Vec::new();
    let result = compare(&task, &settings, &cmp, &run, teacher, 0, |p| {
        points.push((p.method, p.samples));
        ControlFlow::Continue(())
    })
    .unwrap();
    // MDGPS drew 4 conditions × 2 samples; every method runs to twice that, 4 at a time.
    assert_eq!(result.mdgps_samples, 8);
    assert_eq!(
        result.target,
        run.history[0].heldout.as_ref().unwrap().success_rate
    );
    let names: Vec<_> = result.methods.iter().map(|m| m.method).collect();
    assert_eq!(names, ["bc", "dagger", "npg"]);
    for m in &result.methods {
        let samples: Vec<_> = m.curve.iter().map(|(s, _)| *s).collect();
        assert_eq!(samples, [4, 8, 12, 16], "{}", m.method);
        assert_eq!(m.samples, 16);
        assert_eq!(m.heldout_at_mdgps_samples, m.curve[1].1);
        // Reached means at least MDGPS's held-out success, first where it happened.
        if let Some(s) = m.samples_to_reach {
            let first = m.curve.iter().find(|(_, h)| *h >= result.target).unwrap();
            assert_eq!(s, first.0);
        } else {
            assert!(m.curve.iter().all(|(_, h)| *h < result.target));
        }
    }
    assert_eq!(points.len(), 12);
    // The expert's plans: iterations × (centered differences over x and u, +1, +1).
    let sizes = task.model().sizes();
    let per_iteration = 2 * (sizes.nx() + sizes.nu) + 2;
    let planned: usize = experts.plan_iterations.iter().sum();
    assert!(planned > 0);
    assert_eq!(result.expert_planning_rollouts, planned * per_iteration);
    let ratio = result.mdgps_vs_dagger_samples().unwrap();
    let dagger = result.method("dagger").unwrap();
    let needed = dagger.samples_to_reach.unwrap_or(dagger.samples);
    assert_eq!(ratio.lower_bound, dagger.samples_to_reach.is_none());
    assert_eq!(
        ratio.value,
        (needed + result.expert_planning_rollouts) as f64 / 8.0
    );
    assert!((0.0..=1.0).contains(&result.expert_success_rate));
    // Without held-out positions there is nothing to race on.
    let none = MdgpsSettings {
        heldout: vec![],
        ..settings.clone()
    };
    let e = compare(&task, &none, &cmp, &run, teacher, 0, |_| {
        ControlFlow::Continue(())
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("mdgps.heldout"), "{e}");
}

#[test]
fn a_stopped_run_resumes_with_the_numbers_of_an_uninterrupted_one() {
    let model = Model::from_xml_path(apprentice::models::path("peg2d")).unwrap();
    let task = Peg::new(PegKind::Planar, model).unwrap();
    let gps = GpsSettings {
        samples: 2,
        ..GpsSettings::for_task("peg2d")
    };
    // Replay keeps earlier samples in the state: it must survive the resume too.
    let settings = MdgpsSettings {
        iterations: 3,
        sstep_iterations: 30,
        eval_episodes: 1,
        replay_iterations: 1,
        heldout: vec![vec![0.0, 0.0, 0.0]],
        ..MdgpsSettings::for_task("peg2d")
    };
    let go = |_: &[apprentice::learn::gps::mdgps::MdgpsIteration]| ControlFlow::Continue(());
    let whole = train(&task, &gps, &settings, 5, None, go).unwrap();
    let dir = std::env::temp_dir().join(format!("apprentice-mdgps-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // Stopped after its second iteration, then resumed.
    let first = train(&task, &gps, &settings, 5, Some(&dir), |h| {
        if h.len() == 2 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    assert!(first.stopped);
    assert_eq!(first.history.len(), 2);
    let resumed = train(&task, &gps, &settings, 5, Some(&dir), go).unwrap();
    assert_eq!(resumed.resumed_iterations, 2);
    assert!(!resumed.stopped);
    assert_eq!(resumed.policy.params, whole.policy.params);
    assert_eq!(resumed.controllers, whole.controllers);
    assert_eq!(resumed.final_distances, whole.final_distances);
    let strip = |h: &[apprentice::learn::gps::mdgps::MdgpsIteration]| {
        h.iter()
            .map(|it| {
                let mut v = serde_json::to_value(it).unwrap();
                v.as_object_mut().unwrap().remove("seconds");
                v
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&resumed.history), strip(&whole.history));
    // Another seed on the same directory is refused, naming it.
    let e = train(&task, &gps, &settings, 6, Some(&dir), go)
        .expect_err("another seed is refused")
        .to_string();
    assert!(e.contains("seed 5") && e.contains("seed 6"), "{e}");
    // So are other settings (iterations aside), by name.
    let other = MdgpsSettings {
        kl_step: 2.0,
        ..settings.clone()
    };
    let e = train(&task, &gps, &other, 5, Some(&dir), go)
        .expect_err("other settings are refused")
        .to_string();
    assert!(e.contains("kl_step"), "{e}");
    // A truncated state file is an error that names it.
    let snap = apprentice::io::state_dir::StateDir::new(&dir)
        .committed("progress.json")
        .unwrap()
        .unwrap();
    let state = snap.join("state.bin");
    let bytes = std::fs::read(&state).unwrap();
    std::fs::write(&state, &bytes[..bytes.len() / 2]).unwrap();
    let more = MdgpsSettings {
        iterations: 4,
        ..settings.clone()
    };
    let e = train(&task, &gps, &more, 5, Some(&dir), go)
        .expect_err("a truncated state is refused")
        .to_string();
    assert!(e.contains("state.bin"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_mc_step_rule_measures_the_actual_improvement_on_the_samples_costs() {
    use apprentice::learn::gps::mdgps::StepRule;
    let model = Model::from_xml_path(apprentice::models::path("peg2d")).unwrap();
    let task = Peg::new(PegKind::Planar, model).unwrap();
    let gps = GpsSettings {
        samples: 2,
        ..GpsSettings::for_task("peg2d")
    };
    let run = |rule: StepRule| {
        let settings = MdgpsSettings {
            iterations: 2,
            sstep_iterations: 20,
            eval_episodes: 1,
            heldout: vec![],
            step_rule: rule,
            ..MdgpsSettings::for_task("peg2d")
        };
        train(&task, &gps, &settings, 0, None, |_| {
            ControlFlow::Continue(())
        })
        .unwrap()
    };
    let (mc, laplace) = (run(StepRule::Mc), run(StepRule::Laplace));
    // The first iteration has no previous one: no rule, the same samples either way.
    assert!(mc.history[0].actual_improvement.is_none());
    assert_eq!(
        mc.history[1].conditions[0].mean_cost,
        laplace.history[1].conditions[0].mean_cost
    );
    // mc: the actual improvement is the drop of the samples' mean cost, averaged over the
    // conditions; the Laplace rule's is not.
    let drop = |r: &apprentice::learn::gps::mdgps::MdgpsRun| {
        let (a, b) = (&r.history[0].conditions, &r.history[1].conditions);
        a.iter()
            .zip(b)
            .map(|(a, b)| a.mean_cost - b.mean_cost)
            .sum::<f64>()
            / a.len() as f64
    };
    let actual = mc.history[1].actual_improvement.unwrap();
    assert!(
        (actual - drop(&mc)).abs() <= 1e-9 * drop(&mc).abs().max(1.0),
        "{actual}"
    );
    let other = laplace.history[1].actual_improvement.unwrap();
    assert!((other - drop(&laplace)).abs() > 1e-6, "{other}");
    // Both predict with the same Laplace estimate of the stepped controller but start from
    // different baselines.
    assert_ne!(
        mc.history[1].predicted_improvement,
        laplace.history[1].predicted_improvement
    );
}

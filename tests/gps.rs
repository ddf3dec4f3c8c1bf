//! Guided policy search with unknown dynamics (trajectory-centric): the sampled cost falls
//! over iterations under the fitted dynamics and the KL-constrained steps, and the peg goes in.

use apprentice::learn::gps::{GpsSettings, InitKind, train};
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
        );
        std::ops::ControlFlow::Continue(())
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

#[test]
fn the_plan_mpc_and_track_inits_start_from_the_true_models_controllers() {
    // `init = "plan"`: the first iteration's noise-free rollout is the iLQG plan's feedback
    // law, which swings the pendulum up; from zero gains around the (zero) initial controls,
    // one iteration does not. `init = "mpc"`: three noisy MPC demonstrations, a linear
    // controller fitted to them; its first rollout lowers the cost as the plan's law does.
    let model = Model::from_xml_path(apprentice::models::path("pendulum")).unwrap();
    let task = apprentice::task::pendulum::Pendulum::new(model).unwrap();
    let first = |init| {
        let settings = GpsSettings {
            iterations: 1,
            init,
            init_var: 0.01,
            init_demos: 3,
            ..GpsSettings::default()
        };
        let run = train(&task, &settings, 0, |_| std::ops::ControlFlow::Continue(())).unwrap();
        run.history[0].clone()
    };
    let planned = first(InitKind::Plan);
    let zero = first(InitKind::Zero);
    let fitted = first(InitKind::Mpc);
    let tracked = first(InitKind::Track);
    assert!(planned.success, "{planned:?}");
    // `init = "track"`: LQR holding the plan; its first rollout swings up as well.
    assert!(tracked.success, "{tracked:?}");
    assert!(
        tracked.rollout_cost < 0.5 * zero.rollout_cost,
        "{tracked:?} {zero:?}"
    );
    assert!(!zero.success, "{zero:?}");
    assert!(
        planned.rollout_cost < 0.5 * zero.rollout_cost,
        "{planned:?} {zero:?}"
    );
    assert!(
        fitted.rollout_cost < 0.5 * zero.rollout_cost,
        "{fitted:?} {zero:?}"
    );
    assert!(
        fitted.rollout_cost < 1.2 * planned.rollout_cost,
        "{fitted:?} {planned:?}"
    );
    // A bad setting is refused by name.
    let bad = GpsSettings {
        init: InitKind::Mpc,
        init_demos: 1,
        ..GpsSettings::default()
    };
    let err = train(&task, &bad, 0, |_| std::ops::ControlFlow::Continue(()))
        .unwrap_err()
        .to_string();
    assert!(err.contains("init_demos"), "{err}");
}

#[test]
fn the_pegs_lqr_start_inserts_peg3d_on_a_seed_zero_gains_missed() {
    // From zero gains, seed 1 ended 0.35 m from the hole floor after 15 iterations (the peg
    // beside the opening); peg3d's own defaults start from cbfinn/gps's init_lqr (final weight
    // 50) and insert on every seed of 0 – 4, first in after 20 – 30 samples on both engines.
    let model = Model::from_xml_path(apprentice::models::path("peg3d")).unwrap();
    let task = Peg::new(PegKind::Arm3d, model).unwrap();
    let settings = GpsSettings {
        iterations: 8,
        ..GpsSettings::for_task("peg3d")
    };
    assert_eq!(settings.init, InitKind::Lqr);
    let run = train(&task, &settings, 1, |_| std::ops::ControlFlow::Continue(())).unwrap();
    let last = run.history.last().unwrap();
    assert!(last.success, "{last:?}");
    assert!(last.distance.unwrap() < 0.02, "{last:?}");
}

#[test]
fn gps_inserts_the_peg_on_peg3d() {
    // Before the RK4 fix in the linearizer, the cost's quadratization on this RK4 model was off
    // by orders of magnitude and GPS never moved the peg.
    let model = Model::from_xml_path(apprentice::models::path("peg3d")).unwrap();
    let task = Peg::new(PegKind::Arm3d, model).unwrap();
    let settings = GpsSettings {
        iterations: 12,
        ..GpsSettings::default()
    };
    let run = train(&task, &settings, 0, |r| {
        eprintln!(
            "iteration {}: mean cost {:.1}, distance {:?}",
            r.iteration, r.mean_cost, r.distance
        );
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    let last = run.history.last().unwrap();
    // In: 0.005 m from the slot floor's centre on MuJoCo 2.2.2, 0.046 (still sliding down
    // the slot) on 4.0.1.
    assert!(last.success, "{last:?}");
    assert!(last.distance.unwrap() < 0.05, "{last:?}");
    // The fitted dynamics of the last iteration have the model's sizes.
    let d = run.dynamics.unwrap();
    assert_eq!((d.dx, d.du, d.fm.len()), (14, 7, 100));
}

#[test]
fn the_comparison_counts_samples_to_reach_ilqg() {
    use apprentice::learn::gps::compare::{CompareSettings, compare};
    use apprentice::task::PlanningTask;
    let model = Model::from_xml_path(apprentice::models::path("peg2d")).unwrap();
    let task = Peg::new(PegKind::Planar, model).unwrap();
    let gps = GpsSettings {
        iterations: 8,
        ..GpsSettings::default()
    };
    let settings = CompareSettings {
        budget: 200,
        ..CompareSettings::default()
    };
    let mut seen = Vec::new();
    let c = compare(&task, &gps, task.ilqg_settings(), &settings, 0, 2, |p| {
        seen.push(p.method.to_string());
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    let names: Vec<&str> = c.methods.iter().map(|m| m.method).collect();
    assert_eq!(names, ["ilqg", "gps_prior", "gps_no_prior", "cem", "npg"]);
    for m in &c.methods {
        assert!(seen.iter().any(|s| s == m.method));
        assert_eq!(m.curve[0], (0, c.start), "{}", m.method);
        if m.model_free {
            assert!(m.samples <= settings.budget, "{}: {}", m.method, m.samples);
        }
    }
    // iLQG with the model inserts the peg; the threshold sits between the start and it.
    assert!(c.ilqg < 0.01 && c.start > 1.0, "{c:?}");
    assert!(c.ilqg < c.reach && c.reach < c.start);
    // GPS with the prior reaches it within 8 iterations of 5 samples, before GPS without it.
    let with = c.method("gps_prior").unwrap().samples_to_reach.unwrap();
    assert!(with <= 40, "{with}");
    let without = c.method("gps_no_prior").unwrap();
    assert!(without.samples_to_reach.is_none_or(|n| n > with));
    // Samples to reach are the first curve point at or below the threshold.
    for m in &c.methods {
        if let Some(n) = m.samples_to_reach.filter(|_| m.method != "ilqg") {
            let first = m
                .curve
                .iter()
                .find(|(s, f)| *s > 0 && *f <= c.reach)
                .unwrap();
            assert_eq!(first.0, n);
        }
    }
    // At 200 samples neither CEM nor NPG gets the peg in: the ratio is a lower bound.
    let r = c.gps_vs_model_free().unwrap();
    let free_reached = c
        .methods
        .iter()
        .filter(|m| m.model_free)
        .any(|m| m.samples_to_reach.is_some());
    assert_eq!(r.lower_bound, !free_reached);
    if r.lower_bound {
        assert!((r.value - 200.0 / with as f64).abs() < 1e-9);
        assert!(r.to_string().starts_with('>'));
    }
}

#[test]
fn the_gps_command_writes_its_run_directory() {
    use clap::Parser;
    let dir = std::env::temp_dir().join(format!("apprentice-gps-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("run");
    let args = [
        "peg2d",
        "--out",
        out.to_str().unwrap(),
        "gps",
        "--gps-iterations",
        "2",
        "--samples",
        "4",
    ];
    let cli = apprentice::cli::planning::Cli::try_parse_from(args).unwrap();
    apprentice::cli::planning::run::<Peg>("peg2d", &cli.common, &cli.command).unwrap();
    let metrics = std::fs::read_to_string(out.join("metrics.jsonl")).unwrap();
    assert_eq!(metrics.lines().count(), 2);
    let controller: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("controller.json")).unwrap())
            .unwrap();
    assert_eq!(controller["gain"].as_array().unwrap().len(), 100);
    // T × du × dx: peg2d has 3 joints and 3 motors.
    assert_eq!(controller["gain"][0].as_array().unwrap().len(), 3);
    assert_eq!(controller["gain"][0][0].as_array().unwrap().len(), 6);
    let dynamics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("dynamics.json")).unwrap()).unwrap();
    assert_eq!(dynamics["dx"], 6);
    let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(
        config.contains("[gps]") && config.contains("samples = 4"),
        "{config}"
    );
    assert!(out.join("distance.svg").is_file() && out.join("summary.json").is_file());
    // A bad setting is refused by name.
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[gps]\nkl_stepp = 1.0\n").unwrap();
    let args = ["peg2d", "--config", bad.to_str().unwrap(), "gps"];
    let cli = apprentice::cli::planning::Cli::try_parse_from(args).unwrap();
    let err =
        apprentice::cli::planning::run::<Peg>("peg2d", &cli.common, &cli.command).unwrap_err();
    assert!(format!("{err:#}").contains("kl_stepp"), "{err:#}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// GPS samples on the one runner: the same rollouts on one thread and on two; the cost hook
/// changes nothing of the trajectory (the runner without it ends in the same state, bit for
/// bit); on the pendulum (no contacts, so no solver warm start to differ in) the cost is the
/// one GPS's former loop on the planning problem computed, bit for bit.
#[test]
fn gps_samples_are_the_same_on_any_thread_count_and_the_hook_changes_nothing() {
    use apprentice::control::tvlg::{LinearGaussianController, Shape};
    use apprentice::env::{EpisodeOptions, VecEnv};
    use apprentice::learn::experts::{ExplorationNoise, LinearGaussianPolicy};
    use apprentice::learn::gps::Sampler;
    use apprentice::sim::Data;
    use apprentice::sim::linearize::Residual;
    use apprentice::task::pendulum::Pendulum;
    use apprentice::task::{PlanningTask, ResetNoise, Task};

    fn rollouts<T: PlanningTask>(
        task: &T,
        controller: &LinearGaussianController,
        threads: usize,
    ) -> Vec<(f64, Vec<f64>, Vec<f64>)> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let problem = task.problem().unwrap();
            let mut sampler = Sampler::new(task, 0).unwrap();
            let noise = ExplorationNoise::Smoothed {
                seed: 3,
                sigma: 2.0,
            };
            sampler
                .run(
                    &problem,
                    3,
                    EpisodeOptions::new(5).starting_at(10).sampled(),
                    |_| LinearGaussianPolicy::new(controller, task.model(), noise),
                )
                .unwrap()
                .into_iter()
                .map(|(r, s)| {
                    assert_eq!(s.steps, task.horizon());
                    (r.cost, r.ctrls, r.final_state.qpos)
                })
                .collect()
        })
    }

    let model = Model::from_xml_path(apprentice::models::path("peg2d")).unwrap();
    let peg = Peg::new(PegKind::Planar, model).unwrap();
    let problem = peg.problem().unwrap();
    let shape = Shape::of(peg.model(), problem.substeps);
    let mut controller = LinearGaussianController::zero(&shape, problem.horizon, 0.5);
    controller.ctrl.copy_from_slice(&problem.initial_ctrls);
    let one = rollouts(&peg, &controller, 1);
    let two = rollouts(&peg, &controller, 2);
    assert_eq!(one, two);
    assert_ne!(one[0].1, one[1].1, "each sample draws its own noise");

    // The runner without the cost hook (only one that keeps each episode's final
    // configuration): the same final states.
    struct Last<'a>(&'a std::sync::Mutex<Vec<Vec<f64>>>, usize);
    impl apprentice::env::EpisodeHook for Last<'_> {
        fn begin(&mut self, spec: &apprentice::env::EpisodeSpec, _: &Model, _: &Data) {
            self.1 = spec.episode;
        }
        fn end(&mut self, _: usize, _: &Model, data: &Data) {
            self.0.lock().unwrap()[self.1 - 10] = data.qpos().to_vec();
        }
    }
    let mut quiet = peg.clone();
    quiet
        .set_reset_noise(ResetNoise {
            qpos_std: 0.0,
            qvel_std: 0.0,
        })
        .unwrap();
    let mut envs = VecEnv::new(&quiet, 2).unwrap();
    let noise = ExplorationNoise::Smoothed {
        seed: 3,
        sigma: 2.0,
    };
    let last = std::sync::Mutex::new(vec![Vec::new(); 5]);
    envs.run_episodes_hooked(
        3,
        EpisodeOptions::new(5)
            .starting_at(10)
            .sampled()
            .in_condition(peg.condition()),
        |_| LinearGaussianPolicy::new(&controller, peg.model(), noise),
        |_| Last(&last, 0),
        &|_| (),
        &|| false,
    )
    .unwrap();
    let last = last.into_inner().unwrap();
    for (plain, (_, _, sampled)) in last.iter().zip(&one) {
        assert_eq!(plain, sampled);
    }

    // The pendulum: the former loop's cost (restore, set the control, forward, read the
    // running cost, step; the terminal cost at the last state before the last control).
    let pendulum =
        Pendulum::new(Model::from_xml_path(apprentice::models::path("pendulum")).unwrap()).unwrap();
    let p = pendulum.problem().unwrap();
    let shape = Shape::of(pendulum.model(), p.substeps);
    let mut c = LinearGaussianController::zero(&shape, p.horizon, 0.3);
    for (k, u) in c.ctrl.iter_mut().enumerate() {
        *u = 0.5 * ((k as f64) * 0.1).sin();
    }
    let sampled = rollouts(&pendulum, &c, 2);
    let (mut r, mut rt) = (
        vec![0.0; p.running_residual.dim()],
        vec![0.0; p.terminal_residual.dim()],
    );
    let mut data = Data::new(p.model).unwrap();
    for (cost, ctrls, qpos) in &sampled {
        data.restore_state(p.model, &p.initial_state).unwrap();
        let mut total = 0.0;
        for t in 0..p.horizon {
            let u = &ctrls[t..t + 1];
            data.set_ctrl(u).unwrap();
            data.forward(p.model).unwrap();
            p.running_residual.eval(p.model, &data, &mut r);
            total += p.running.value(&r);
            if t + 1 == p.horizon {
                p.terminal_residual.eval(p.model, &data, &mut rt);
                total += p.terminal.value(&rt);
            }
            data.control_step(p.model, u, p.substeps).unwrap();
        }
        assert_eq!(*cost, total);
        assert_eq!(data.qpos(), &qpos[..]);
    }
}

/// `bench gps` in the library: one and two threads agree (or it fails), the headline ratio is
/// printed last; a task without a planner and empty options are refused by name.
#[test]
fn bench_gps_runs_both_thread_counts_and_prints_its_ratio_last() {
    use apprentice::perf::gps::{Args, run};
    let args = Args {
        task: "peg2d".into(),
        iterations: 2,
        samples: vec![3],
        rounds: 1,
    };
    let figures = run(&args).unwrap();
    assert_eq!(figures.get("identical"), Some("1"));
    let last = figures.lines().last().unwrap();
    assert_eq!(last.0, "gps_2t_vs_1t");
    assert!(last.1.parse::<f64>().unwrap() > 0.0);
    assert!(figures.get("gps_3_final_distance").is_some());
    let text = figures.to_string();
    assert!(
        text.ends_with(&format!("gps_2t_vs_1t: {}\n", last.1)),
        "{text}"
    );
    let e = run(&Args {
        task: "reach".into(),
        ..args.clone()
    })
    .unwrap_err();
    assert!(e.to_string().contains("no planner"), "{e}");
    assert!(
        run(&Args {
            samples: vec![],
            ..args.clone()
        })
        .is_err()
    );
    let e = run(&Args {
        task: "nope".into(),
        ..args
    })
    .unwrap_err();
    assert!(e.to_string().contains("peg3d"), "lists the tasks: {e}");
}

/// GPS's samples record the controls the policy commanded, the variable its controllers
/// output and the LQG step moves: the dynamics are fitted and the cost quadratized on them.
/// (They used to record the clamped controls, which differ wherever an actuator saturates.)
#[test]
fn gps_samples_record_the_commanded_controls_beyond_the_actuator_ranges() {
    use apprentice::env::EpisodeOptions;
    use apprentice::learn::gps::{OpenLoop, Sampler};
    use apprentice::task::{PlanningTask, Task};
    let model = Model::from_xml_path(apprentice::models::path("peg2d")).unwrap();
    let peg = Peg::new(PegKind::Planar, model).unwrap();
    let problem = peg.problem().unwrap();
    let nu = peg.model().nu();
    let (lo, hi) = peg.model().ctrl_ranges()[0].expect("peg2d's motors are limited");
    // Twice the upper bound on the first motor, at every step.
    let mut plan = vec![0.0; problem.horizon * nu];
    for t in 0..problem.horizon {
        plan[t * nu] = 2.0 * hi.max(-lo);
    }
    let plans = vec![plan.clone()];
    let mut sampler = Sampler::new(&peg, 1).unwrap();
    let (rollout, _) = sampler
        .run(&problem, 0, EpisodeOptions::new(1), |_| {
            Ok(OpenLoop::new(&plans, 0))
        })
        .unwrap()
        .pop()
        .unwrap();
    assert_eq!(rollout.ctrls, plan);
    assert_eq!(rollout.observations.len(), problem.horizon * peg.obs_dim());
}

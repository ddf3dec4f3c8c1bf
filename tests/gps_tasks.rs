//! GPS's swimming, walking and octopus-arm tasks on our own models: each model loads on the
//! engine (every range with an explicit `limited`), steps, linearizes (finite, non-trivial
//! derivatives), and iLQG plans its task to success from the task's start state.
mod common;

use apprentice::control::tvlg::LinearGaussianController;
use apprentice::env::{EpisodeOptions, EpisodeStart, Policy, PolicyError, PolicyInput};
use apprentice::learn::gps::{Sampler, track};
use apprentice::sim::linearize::{FdSettings, Linearization, Linearizer, NoResidual};
use apprentice::sim::{Data, Model};
use apprentice::task::octopus::Octopus;
use apprentice::task::swimmer::Swimmer;
use apprentice::task::walker::Walker;
use apprentice::task::{PlanningTask, plan};

/// Steps the model under mid-range controls, then linearizes one control step there: A and
/// B finite, B not zero (every actuator moves something).
fn steps_and_linearizes(model: &Model, substeps: usize) {
    let mut data = Data::new(model).unwrap();
    let ranges = model.ctrl_ranges();
    let ctrl: Vec<f64> = ranges
        .iter()
        .map(|r| r.map_or(0.0, |(lo, hi)| lo + 0.7 * (hi - lo)))
        .collect();
    for _ in 0..50 {
        data.control_step(model, &ctrl, substeps).unwrap();
    }
    assert!(data.qpos().iter().all(|q| q.is_finite()));
    let state = data.state();
    let mut lin = Linearizer::new(
        model,
        FdSettings {
            substeps,
            ..FdSettings::default()
        },
    )
    .unwrap();
    let mut out = Linearization::new(model, 0);
    lin.linearize(model, &state, &ctrl, &NoResidual, &mut out)
        .unwrap();
    assert!(out.a.iter().chain(&out.b).all(|v| v.is_finite()));
    let (nx, nu) = (2 * model.nv(), model.nu());
    for j in 0..nu {
        let column = (0..nx).map(|i| out.b[i * nu + j].abs()).fold(0.0, f64::max);
        assert!(column > 1e-9, "actuator {j} moves nothing");
    }
}

/// iLQG plans `task` to success, its final figure below `max_distance`; returns the plan.
fn plans<T: PlanningTask>(mut task: T, max_distance: f64) -> apprentice::task::Plan {
    let settings = task.ilqg_settings();
    let p = plan(&mut task, settings, 1.0).unwrap();
    let final_state = p.states.last().unwrap();
    eprintln!(
        "{}: {:?}, {} iterations, measures {:?}",
        task.name(),
        p.outcome.status,
        p.stats.len(),
        p.measures
    );
    assert!(p.success, "{}: {:?}", task.name(), p.measures);
    let d = task.target_distance(final_state).unwrap();
    assert!(d < max_distance, "{}: {d}", task.name());
    // Not already there at the start.
    assert!(!task.success(&task.initial_state()));
    p
}

#[test]
fn the_swimmer_swims_to_its_target() {
    let model = common::project_model("swimmer");
    assert_eq!((model.nq(), model.nv(), model.nu()), (5, 5, 2));
    steps_and_linearizes(&model, 5);
    plans(Swimmer::new(model).unwrap(), 0.1);
}

#[test]
fn the_walker_walks_without_falling() {
    let model = common::project_model("walker");
    assert_eq!((model.nq(), model.nv(), model.nu()), (9, 9, 6));
    steps_and_linearizes(&model, 4);
    // At least half of the 1.6 m the target speed asks for in 2 s.
    let walker = Walker::new(model).unwrap();
    let plan = plans(walker.clone(), 0.8);
    // GPS's initial controller (`init = "track"`): LQR tracking the plan on the true model.
    // On the plan's own states it asks for the plan's controls (to 1e-4: the linearization's
    // unperturbed step and the plan's rollout warm-start the contact solver differently); under white noise of σ 0.03
    // on every control (3 N·m at the hips) it keeps the walker standing, where the plan's own
    // feedback law, whose cost weighs only the torso, lets it fall.
    let weights = track::TrackWeights {
        position: 1.0,
        velocity: 0.5,
        final_weight: 1.0,
    };
    let tracker = track::tracker_of_plan(&walker, &plan, weights, 1e-3).unwrap();
    let du = 6;
    let model = apprentice::task::Task::model(&walker);
    for (t, state) in plan.states.iter().take(plan.ctrls.len() / du).enumerate() {
        let mut u = [0.0; 6];
        tracker
            .act(model, t, &state.qpos, &state.qvel, &state.act, &mut u)
            .unwrap();
        for (a, b) in u.iter().zip(&plan.ctrls[t * du..(t + 1) * du]) {
            assert!(
                (a - b).abs() < 1e-4,
                "step {t}: {u:?} against {:?}",
                &plan.ctrls[t * du..(t + 1) * du]
            );
        }
    }
    // Ten episodes of each law on the one runner: white noise σ 0.03 (episode i's from
    // ChaCha8(i)) added to the law's unclamped action, the sum clamped by the runner.
    struct Pushed<'a> {
        law: LinearGaussianController,
        model: &'a apprentice::sim::Model,
        rng: rand_chacha::ChaCha8Rng,
    }
    impl Policy for Pushed<'_> {
        fn name(&self) -> String {
            "law + noise".into()
        }
        fn begin(&mut self, start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
            use rand::SeedableRng;
            self.rng = rand_chacha::ChaCha8Rng::seed_from_u64(start.episode as u64);
            Ok(())
        }
        fn act(&mut self, input: &PolicyInput<'_>, u: &mut [f64]) -> Result<(), PolicyError> {
            use rand_distr::{Distribution, Normal};
            let s = input.state;
            self.law
                .act(self.model, input.step, &s.qpos, &s.qvel, &s.act, u)?;
            let normal = Normal::new(0.0, 0.03).unwrap();
            u.iter_mut()
                .for_each(|v| *v += normal.sample(&mut self.rng));
            Ok(())
        }
    }
    let problem = walker.problem().unwrap();
    let mut sampler = Sampler::new(&walker, 0).unwrap();
    let mut standing = |law: &LinearGaussianController| {
        // The law's own action unclamped (the runner clamps the noisy sum).
        let mut law = law.clone();
        law.lower = vec![None; law.nu];
        law.upper = vec![None; law.nu];
        sampler
            .run(&problem, 0, EpisodeOptions::new(10), |_| {
                use rand::SeedableRng;
                Ok(Pushed {
                    law: law.clone(),
                    model,
                    rng: rand_chacha::ChaCha8Rng::seed_from_u64(0),
                })
            })
            .unwrap()
            .iter()
            .filter(|(r, _)| walker.success(&r.final_state))
            .count()
    };
    let own = plan.controller.clone();
    let (tracked, planned) = (standing(&tracker), standing(&own));
    eprintln!("under σ 0.03: the tracker stands {tracked} of 10, the plan's law {planned}");
    // MuJoCo 2.2.2: 10 and 1; 4.0.1 (whose plan walks farther, 1.37 m): 5 and 0.
    assert!(tracked >= 4, "{tracked}");
    assert!(planned + 3 <= tracked, "{planned} {tracked}");
}

#[test]
fn the_octopus_arm_reaches_its_target() {
    let model = common::project_model("octopus");
    // 25 degrees of freedom, a 50-dimensional state, 25 muscles and motors.
    assert_eq!((model.nq(), model.nv(), model.nu()), (25, 25, 25));
    steps_and_linearizes(&model, 5);
    plans(Octopus::new(model).unwrap(), 0.1);
}

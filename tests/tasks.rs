//! Every planning task's environment and its planning cost agree: an episode's return is
//! minus the cost iLQG computes for the same controls from the same start (running costs plus
//! the terminal cost), and the episode succeeds exactly when the task's success predicate holds
//! on the rollout's final state — in every condition.
mod common;

use apprentice::control::ilqg::{Ilqg, IlqgSettings};
use apprentice::env::{EpisodeOptions, FnPolicy, VecEnv};
use apprentice::seeds::uniform;
use apprentice::task::cartpole::Cartpole;
use apprentice::task::peg::{Peg, PegKind};
use apprentice::task::pendulum::Pendulum;
use apprentice::task::{PlanningTask, ResetNoise};

/// Controls for a rollout: the task's initial guess plus noise within the control ranges.
fn ctrls_of<T: PlanningTask>(task: &T, scale: f64) -> Vec<f64> {
    let problem = task.problem().unwrap();
    let nu = task.model().nu();
    let ranges = task.model().ctrl_ranges();
    problem
        .initial_ctrls
        .iter()
        .enumerate()
        .map(|(i, u)| {
            let (lo, hi) = ranges[i % nu].unwrap();
            (u + scale * (hi - lo) * uniform(5, i as u64, 0, 0)).clamp(lo, hi)
        })
        .collect()
}

fn agree<T: PlanningTask>(mut task: T, scale: f64) {
    task.set_reset_noise(ResetNoise {
        qpos_std: 0.0,
        qvel_std: 0.0,
    })
    .unwrap();
    let nu = task.model().nu();
    for condition in 0..task.conditions() {
        task.set_condition(condition).unwrap();
        let ctrls = ctrls_of(&task, scale);
        let mut problem = task.problem().unwrap();
        problem.initial_ctrls.copy_from_slice(&ctrls);
        let solver = Ilqg::new(problem, IlqgSettings::default()).unwrap();
        let cost = solver.nominal().cost;
        let final_state = solver.nominal().states.last().unwrap().clone();
        let planned_success = task.success(&final_state);
        let mut envs = VecEnv::new(&task, 1).unwrap();
        let replay = ctrls.clone();
        let summaries = envs
            .run_episodes(
                0,
                EpisodeOptions::new(1).starting_at(condition),
                |_| {
                    let replay = replay.clone();
                    Ok(FnPolicy::new(move |_, step, _: &[f64], a: &mut [f64]| {
                        a.copy_from_slice(&replay[step * nu..(step + 1) * nu]);
                    }))
                },
                &|_| {},
            )
            .unwrap();
        let s = &summaries[0];
        assert!(s.error.is_none(), "{}: {:?}", task.name(), s.error);
        assert_eq!(s.condition, condition);
        assert_eq!(s.steps, task.horizon());
        let tol = 1e-9 * cost.abs().max(1.0);
        assert!(
            (s.episode_return + cost).abs() < tol,
            "{} condition {condition}: return {} against cost {cost}",
            task.name(),
            s.episode_return
        );
        assert_eq!(
            s.success,
            planned_success,
            "{} condition {condition}: success",
            task.name()
        );
        assert_eq!(s.goal_steps, usize::from(planned_success));
    }
}

#[test]
fn pendulum_environment_and_planning_cost_agree() {
    let mut task = Pendulum::new(common::project_model("pendulum")).unwrap();
    task.set_horizon(120);
    agree(task, 0.2);
}

#[test]
fn cartpole_environment_and_planning_cost_agree() {
    let mut task = Cartpole::new(common::project_model("cartpole")).unwrap();
    task.set_horizon(120);
    agree(task, 0.2);
}

#[test]
fn peg_environments_and_planning_costs_agree_in_every_condition() {
    agree(
        Peg::new(PegKind::Planar, common::project_model("peg2d")).unwrap(),
        0.05,
    );
    let mut peg3d = Peg::new(PegKind::Arm3d, common::project_model("peg3d")).unwrap();
    peg3d.set_horizon(30);
    agree(peg3d, 0.05);
}

#[test]
fn swimmer_walker_and_octopus_environments_and_planning_costs_agree() {
    use apprentice::task::{octopus::Octopus, swimmer::Swimmer, walker::Walker};
    let mut swimmer = Swimmer::new(common::project_model("swimmer")).unwrap();
    swimmer.set_horizon(40);
    agree(swimmer, 0.2);
    let mut walker = Walker::new(common::project_model("walker")).unwrap();
    walker.set_horizon(30);
    agree(walker, 0.1);
    let mut octopus = Octopus::new(common::project_model("octopus")).unwrap();
    octopus.set_horizon(20);
    agree(octopus, 0.2);
}

/// The success predicate is not vacuous: a planned pendulum swing-up succeeds as an episode,
/// and the same episode from a start the plan was not made for does not.
#[test]
fn a_planned_swing_up_succeeds_as_an_episode() {
    use apprentice::learn::experts::{ExpertKind, PlannedExperts};
    let mut task = Pendulum::new(common::project_model("pendulum")).unwrap();
    task.set_reset_noise(ResetNoise {
        qpos_std: 0.0,
        qvel_std: 0.0,
    })
    .unwrap();
    let experts = PlannedExperts::plan(
        &task,
        task.ilqg_settings(),
        1.0,
        Default::default(),
        |_, success| assert!(success),
    )
    .unwrap();
    let mut envs = VecEnv::new(&task, 1).unwrap();
    let s = envs
        .run_episodes(
            0,
            EpisodeOptions::new(1),
            |_| experts.policy(ExpertKind::Tvlg),
            &|_| {},
        )
        .unwrap();
    assert!(
        s[0].success,
        "the plan's controller swings it up: {:?}",
        s[0]
    );
    let nothing = envs
        .run_episodes(
            0,
            EpisodeOptions::new(1),
            |_| Ok(FnPolicy::new(|_, _, _: &[f64], a: &mut [f64]| a.fill(0.0))),
            &|_| {},
        )
        .unwrap();
    assert!(!nothing[0].success, "hanging still is no success");
}

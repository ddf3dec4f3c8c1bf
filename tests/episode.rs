//! The one episode function (`env::run_episode`) and its hook: what the hook changes reaches
//! the policy or the physics and nothing else, a hook can stop an episode, VecEnv runs the same
//! episodes through it, and the DMP learners' rollouts on it give the old direct loop's numbers
//! bit for bit.
mod common;

use std::ops::ControlFlow;

use apprentice::env::{
    EpisodeBuffers, EpisodeHook, EpisodeOptions, EpisodeSpec, FnPolicy, Policy, PolicyError,
    PolicyInput, Seen, TaskEnv, Transition, VecEnv, run_episode,
};
use apprentice::sim::{Data, Model};
use apprentice::task::pendulum::Pendulum;
use common::project_model;

fn pendulum() -> Pendulum {
    Pendulum::new(project_model("pendulum")).unwrap()
}

/// A proportional law on the observation (the pendulum's first entry), so what the policy
/// sees shows in its actions.
struct Law;

impl Policy for Law {
    fn name(&self) -> String {
        "law".into()
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        action[0] = -0.5 * input.obs[0];
        Ok(())
    }
}

fn law() -> Law {
    Law
}

/// Records the joint positions and rewards after every step, and the episode's begin and end.
#[derive(Default)]
struct Trace {
    qpos: Vec<f64>,
    rewards: Vec<f64>,
    begun: usize,
    ended: Option<usize>,
}

impl EpisodeHook for Trace {
    fn begin(&mut self, _spec: &EpisodeSpec, _model: &Model, _data: &Data) {
        self.begun += 1;
    }
    fn after_step(&mut self, _step: usize, _model: &Model, data: &Data, t: &Transition<'_>) {
        self.qpos.extend_from_slice(data.qpos());
        self.rewards.push(t.reward);
    }
    fn end(&mut self, steps: usize, _model: &Model, _data: &Data) {
        self.ended = Some(steps);
    }
}

fn run(hook: impl EpisodeHook) -> apprentice::env::EpisodeSummary {
    let mut env = TaskEnv::new(pendulum()).unwrap();
    let mut buffers = EpisodeBuffers::new(&env);
    let mut policy = law();
    let spec = EpisodeSpec {
        record: true,
        ..EpisodeSpec::new(3, 0)
    };
    run_episode(&mut env, &mut policy, &spec, hook, &mut buffers)
        .into_result()
        .unwrap()
}

#[test]
fn the_hook_sees_every_step_and_vec_env_runs_the_same_episode() {
    let mut trace = Trace::default();
    let alone = run(&mut trace);
    assert_eq!(trace.begun, 1);
    assert_eq!(trace.ended, Some(alone.steps));
    assert_eq!(trace.rewards.len(), alone.steps);
    assert_eq!(trace.rewards.iter().sum::<f64>(), alone.episode_return);
    assert!(!alone.stopped);
    // VecEnv's episode i has the seed episode_seed(seed, i): the same episode, bit for bit.
    let task = pendulum();
    let mut envs = VecEnv::new(&task, 2).unwrap();
    let summaries = envs
        .run_episodes(
            11,
            EpisodeOptions::new(1).recorded(),
            |_| Ok(law()),
            &|_| {},
        )
        .unwrap();
    let mut env = TaskEnv::new(task).unwrap();
    let mut buffers = EpisodeBuffers::new(&env);
    let spec = EpisodeSpec {
        record: true,
        ..EpisodeSpec::new(apprentice::env::episode_seed(11, 0), 0)
    };
    let direct = run_episode(&mut env, &mut law(), &spec, (), &mut buffers)
        .into_result()
        .unwrap();
    assert_eq!(summaries[0], direct);
}

/// Adds a constant to what the policy sees (a biased sensor).
struct Bias(f64);

impl EpisodeHook for Bias {
    fn before_act(
        &mut self,
        _step: usize,
        _model: &Model,
        _data: &Data,
        seen: &mut Seen<'_>,
    ) -> ControlFlow<()> {
        seen.obs[0] += self.0;
        ControlFlow::Continue(())
    }
}

/// Pushes the pendulum's hinge at every step.
struct Push(f64);

impl EpisodeHook for Push {
    fn before_step(&mut self, _step: usize, _model: &Model, data: &mut Data, _action: &[f64]) {
        data.qfrc_applied_mut()[0] = self.0;
    }
}

#[test]
fn a_hook_changes_what_the_policy_sees_or_what_the_physics_gets() {
    let clean = run(());
    let record = |s: &apprentice::env::EpisodeSummary| s.record.clone().unwrap();
    // A biased sensor: other actions, but the record keeps the true observations of step 0.
    let biased = run(Bias(0.3));
    let (c, b) = (record(&clean), record(&biased));
    assert_eq!(c.observations[..2], b.observations[..2]);
    assert_ne!(c.actions[0], b.actions[0]);
    assert!((b.actions[0] - (c.actions[0] - 0.5 * 0.3)).abs() < 1e-12);
    // A push: the same first action, another trajectory.
    let pushed = run(Push(2.0));
    let p = record(&pushed);
    assert_eq!(c.actions[0], p.actions[0]);
    assert_ne!(c.observations[2..4], p.observations[2..4]);
    assert_ne!(clean.episode_return, pushed.episode_return);
}

/// Stops the episode before step `at`.
struct StopAt(usize);

impl EpisodeHook for StopAt {
    fn before_act(
        &mut self,
        step: usize,
        _model: &Model,
        _data: &Data,
        _seen: &mut Seen<'_>,
    ) -> ControlFlow<()> {
        if step >= self.0 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}

#[test]
fn a_hook_stops_an_episode_and_it_is_not_a_success() {
    let full = run(());
    let stopped = run(StopAt(7));
    assert!(stopped.stopped && !stopped.success);
    assert_eq!(stopped.steps, 7);
    let r = stopped.record.unwrap();
    assert_eq!(r.rewards.len(), 7);
    assert_eq!(r.actions.len(), 7);
    // The steps it took are the full episode's.
    assert_eq!(r.rewards[..], full.record.unwrap().rewards[..7]);
}

#[test]
fn a_failed_reset_or_policy_is_a_typed_error_and_a_failed_summary() {
    let mut env = TaskEnv::new(pendulum()).unwrap();
    let mut buffers = EpisodeBuffers::new(&env);
    let bad = run_episode(
        &mut env,
        &mut law(),
        &EpisodeSpec::new(0, 5),
        (),
        &mut buffers,
    );
    assert!(matches!(
        bad.error,
        Some(apprentice::env::EpisodeError::Reset(_))
    ));
    assert!(!bad.summary.success && bad.summary.error.is_some());
    let mut nan = FnPolicy::new(|_, step: usize, _: &[f64], a: &mut [f64]| {
        a[0] = if step == 4 { f64::NAN } else { 0.0 }
    });
    let spec = EpisodeSpec {
        record: true,
        ..EpisodeSpec::new(0, 0)
    };
    let failed = run_episode(&mut env, &mut nan, &spec, (), &mut buffers);
    assert!(matches!(
        failed.error,
        Some(apprentice::env::EpisodeError::Step(_))
    ));
    let s = failed.summary;
    assert_eq!(s.steps, 4);
    // The record holds the four steps that ran, not the failed fifth.
    let r = s.record.unwrap();
    assert_eq!((r.actions.len(), r.rewards.len()), (4, 4));
}

//! The demonstration recorder in the library (`learn::demos::record`): appending continues the
//! episode numbering, a file recorded another way is refused before anything runs, and
//! `successful_only` gives up after its attempts with what it has.
mod common;

use apprentice::env::{EpisodeOptions, FnPolicy, Policy, PolicyError, VecEnv};
use apprentice::io::dataset::Dataset;
use apprentice::learn::LearnError;
use apprentice::learn::demos::{
    ATTEMPTS_PER_DEMO, DemoRecording, NEXT_EPISODE, RecordSpec, Skipped, record,
};
use apprentice::learn::experts::DemoNoise;
use apprentice::sim::State;
use apprentice::task::Task;
use apprentice::task::pendulum::Pendulum;

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("apprentice-demos-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn expert() -> Result<Box<dyn Policy + Send + 'static>, PolicyError> {
    Ok(Box::new(FnPolicy::new(
        |_, _, obs: &[f64], a: &mut [f64]| a[0] = -2.0 * obs[0] - 0.5 * obs[1],
    )))
}

fn spec(episodes: usize, recording: DemoRecording) -> RecordSpec {
    RecordSpec {
        episodes,
        seed: 4,
        recording,
        metadata: serde_json::json!({ "task": "pendulum" }),
    }
}

#[test]
fn appending_numbers_on_and_another_recording_is_refused() {
    let dir = scratch("append");
    let path = dir.join("demos.npz");
    let task = Pendulum::new(common::project_model("pendulum")).unwrap();
    let state_dim = State::flat_len(&task.model().sizes());
    let mut envs = VecEnv::new(&task, 2).unwrap();
    let mut skipped = Vec::new();
    let run = |envs: &mut VecEnv<Pendulum>, n, recording, skipped: &mut Vec<(usize, Skipped)>| {
        record(
            envs,
            &expert,
            &path,
            &spec(n, recording),
            state_dim,
            &mut |s, why| skipped.push((s.episode, why)),
            &|_| {},
            &|| false,
        )
    };
    let first = run(&mut envs, 3, DemoRecording::default(), &mut skipped).unwrap();
    assert_eq!((first.kept, first.dataset.episodes().len()), (3, 3));
    let second = run(&mut envs, 2, DemoRecording::default(), &mut skipped).unwrap();
    assert!(skipped.is_empty() && !second.interrupted);
    let file = Dataset::load(&path).unwrap();
    assert_eq!(file.episodes().len(), 5);
    assert_eq!(file.metadata[NEXT_EPISODE], 5);
    // The appended episodes are episodes 3 and 4 of the run: the runner's own.
    let direct = envs
        .run_episodes(
            4,
            EpisodeOptions::new(2).starting_at(3).recorded(),
            |_| expert(),
            &|_| {},
        )
        .unwrap();
    assert_eq!(
        second.summaries.iter().map(|s| s.seed).collect::<Vec<_>>(),
        direct.iter().map(|s| s.seed).collect::<Vec<_>>()
    );
    assert_eq!(
        file.episodes()[3].actions,
        direct[0].record.as_ref().unwrap().actions
    );
    // Other noise on the same file: refused before anything runs; the file is unchanged.
    let noisy = DemoRecording {
        noise: DemoNoise {
            std: 0.1,
            correlation: 0.0,
        },
        successful_only: false,
    };
    let e = run(&mut envs, 1, noisy, &mut skipped).unwrap_err();
    assert!(matches!(e, LearnError::Demos { .. }), "{e}");
    assert!(e.to_string().contains("demo noise"), "{e}");
    assert_eq!(Dataset::load(&path).unwrap().episodes().len(), 5);
    // So is a recording of nothing.
    assert!(matches!(
        run(&mut envs, 0, DemoRecording::default(), &mut skipped),
        Err(LearnError::Demos { .. })
    ));
}

#[test]
fn successful_only_gives_up_after_its_attempts_and_keeps_what_it_has() {
    let dir = scratch("successful");
    let path = dir.join("demos.npz");
    let task = Pendulum::new(common::project_model("pendulum")).unwrap();
    let state_dim = State::flat_len(&task.model().sizes());
    let mut envs = VecEnv::new(&task, 2).unwrap();
    // A law that holds the pendulum hanging never swings it up.
    let mut skipped = Vec::new();
    let recording = DemoRecording {
        noise: DemoNoise::default(),
        successful_only: true,
    };
    let out = record(
        &mut envs,
        &expert,
        &path,
        &spec(2, recording),
        state_dim,
        &mut |s, why| skipped.push((s.episode, why)),
        &|_| {},
        &|| false,
    )
    .unwrap();
    assert_eq!(out.kept, 0);
    assert_eq!(out.summaries.len(), ATTEMPTS_PER_DEMO * 2);
    assert_eq!(skipped.len(), ATTEMPTS_PER_DEMO * 2);
    assert!(skipped.iter().all(|(_, why)| *why == Skipped::Unsuccessful));
    let file = Dataset::load(&path).unwrap();
    assert_eq!(file.episodes().len(), 0);
    assert_eq!(file.metadata[NEXT_EPISODE], ATTEMPTS_PER_DEMO * 2);
    assert_eq!(DemoRecording::of(&file, &path).unwrap(), recording);
}

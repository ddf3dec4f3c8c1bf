//! `env::Lockstep`: the batched step on a team of threads gives the numbers single
//! environments give, whatever the thread count, and refuses what it cannot step.

mod common;

use apprentice::env::{Env, EnvError, Lockstep, TaskEnv, TeamSettings};
use apprentice::task::Task;
use apprentice::task::pendulum::Pendulum;

fn pendulum(horizon: usize) -> Pendulum {
    let mut task = Pendulum::new(common::project_model("pendulum")).unwrap();
    task.horizon = horizon;
    task
}

fn settings(threads: usize) -> TeamSettings {
    TeamSettings {
        threads,
        ..TeamSettings::default()
    }
}

fn action(k: usize, step: usize) -> f64 {
    ((k * 7 + step * 3) % 11) as f64 / 5.0 - 1.0
}

#[test]
fn the_batched_step_equals_single_environments_on_any_thread_count() {
    let task = pendulum(6);
    let n = 5;
    let seeds: Vec<u64> = (0..n as u64).map(|k| 100 + k).collect();
    // Reference: one TaskEnv per environment, stepped on this thread; episode 2 of env k
    // starts from seed 1000 + k.
    let mut reference = Vec::new();
    for (k, &seed) in seeds.iter().enumerate() {
        let mut env = TaskEnv::new(task.clone()).unwrap();
        let mut rows = vec![env.reset(seed).unwrap().to_vec()];
        for step in 0..9 {
            if env.is_done() {
                rows.push(env.reset(1000 + k as u64).unwrap().to_vec());
            }
            let t = env.step(&[action(k, step)]).unwrap();
            let mut row = t.obs.to_vec();
            row.push(t.reward);
            rows.push(row);
        }
        reference.push(rows);
    }
    for threads in [1, 2, 3, 8] {
        let mut lock = Lockstep::new(&task, n, settings(threads)).unwrap();
        assert_eq!(lock.threads(), threads.min(n));
        let obs_dim = task.obs_dim();
        let mut obs = vec![0.0; n * obs_dim];
        lock.reset_all(&seeds, &mut obs).unwrap();
        let mut seen: Vec<Vec<Vec<f64>>> = (0..n)
            .map(|k| vec![obs[k * obs_dim..(k + 1) * obs_dim].to_vec()])
            .collect();
        let mut row = vec![0.0; obs_dim];
        for step in 0..9 {
            for (k, rows) in seen.iter_mut().enumerate() {
                if lock.with_env(k, TaskEnv::is_done).unwrap() {
                    lock.reset_one(k, 1000 + k as u64, &mut row).unwrap();
                    rows.push(row.clone());
                }
            }
            let actions: Vec<f64> = (0..n).map(|k| action(k, step)).collect();
            let stepped = lock.step_all(&actions, &mut obs).unwrap();
            for (k, rows) in seen.iter_mut().enumerate() {
                let mut r = obs[k * obs_dim..(k + 1) * obs_dim].to_vec();
                r.push(stepped[k].0);
                rows.push(r);
                assert_eq!(
                    stepped[k].3.step,
                    lock.with_env(k, TaskEnv::steps_taken).unwrap()
                );
            }
        }
        for k in 0..n {
            assert_eq!(seen[k], reference[k], "threads {threads}, environment {k}");
        }
    }
}

#[test]
fn inactive_environments_keep_their_state_and_get_zero_rows() {
    let task = pendulum(50);
    let mut lock = Lockstep::new(&task, 3, settings(2)).unwrap();
    let d = task.obs_dim();
    let mut obs = vec![0.0; 3 * d];
    lock.reset_all(&[1, 2, 3], &mut obs).unwrap();
    let before = lock.state(1).unwrap();
    let rows = lock
        .step_where(&[0.5, 0.5, 0.5], Some(&[true, false, true]), &mut obs)
        .unwrap();
    assert_eq!(lock.state(1).unwrap(), before);
    assert!(obs[d..2 * d].iter().all(|&x| x == 0.0));
    assert_eq!(rows[1].3.step, 0);
    assert_eq!((rows[0].3.step, rows[2].3.step), (1, 1));
    assert_eq!(lock.with_env(0, TaskEnv::steps_taken), Some(1));
    assert!(lock.with_env(3, TaskEnv::steps_taken).is_none());
}

#[test]
fn what_cannot_be_stepped_is_an_error_naming_it() {
    let task = pendulum(2);
    let mut lock = Lockstep::new(&task, 2, settings(2)).unwrap();
    let d = task.obs_dim();
    let mut obs = vec![0.0; 2 * d];
    // Before any reset.
    assert!(matches!(
        lock.step_all(&[0.0, 0.0], &mut obs),
        Err(EnvError::NeedsReset)
    ));
    lock.reset_all(&[1, 2], &mut obs).unwrap();
    let e = lock.step_all(&[0.0, f64::NAN], &mut obs).unwrap_err();
    assert!(
        matches!(e, EnvError::NonFiniteAction { index: 0, .. }),
        "{e}"
    );
    assert!(matches!(
        lock.step_all(&[0.0], &mut obs),
        Err(EnvError::ActionDimension {
            expected: 2,
            got: 1
        })
    ));
    let e = lock
        .step_where(&[0.0, 0.0], Some(&[true]), &mut obs)
        .unwrap_err();
    assert!(e.to_string().contains("1 active flags for 2"), "{e}");
    let e = lock.reset_all(&[1], &mut obs).unwrap_err();
    assert!(e.to_string().contains("1 seeds"), "{e}");
    let e = lock.reset_one(2, 0, &mut obs[..d]).unwrap_err();
    assert!(e.to_string().contains("environment 2 of 2"), "{e}");
    // The failing environment did not step; the other did (a failed call still steps the
    // environments that can).
    assert_eq!(lock.with_env(0, TaskEnv::steps_taken), Some(1));
    assert_eq!(lock.with_env(1, TaskEnv::steps_taken), Some(0));
    // The episode ends after its horizon; the next step must reset first.
    lock.reset_all(&[1, 2], &mut obs).unwrap();
    lock.step_all(&[0.0, 0.0], &mut obs).unwrap();
    let rows = lock.step_all(&[0.0, 0.0], &mut obs).unwrap();
    assert!(rows.iter().all(|r| r.2), "truncated at the horizon");
    assert!(matches!(
        lock.step_all(&[0.0, 0.0], &mut obs),
        Err(EnvError::NeedsReset)
    ));
    assert!(matches!(
        Lockstep::new(&task, 2, settings(0)),
        Err(EnvError::Team(_))
    ));
}

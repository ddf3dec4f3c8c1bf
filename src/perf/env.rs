//! The environment benchmark: a random policy on the [`VecEnv`] against raw `mj_step` on the
//! same model, both over the same threads, counting 5 physics steps per environment step.

use rayon::prelude::*;

use crate::env::{EpisodeOptions, FnPolicy, VecEnv};
use crate::seeds::uniform;
use crate::sim::raw::raw_step_loop;
use crate::sim::{Data, SimResult};
use crate::task::Task;
use crate::task::adroit::Adroit;

/// Uniform random action in [−1, 1] per entry, hashed from (seed, step, entry).
fn random_action(seed: u64, step: usize, action: &mut [f64]) {
    for (k, a) in action.iter_mut().enumerate() {
        *a = uniform(seed, step as u64, k as u64, 1);
    }
}

/// Physics steps per second of a random policy on a VecEnv with one environment per thread of
/// the current pool, `episodes_per_thread` full episodes each (resets included).
pub fn env_rate(task: &Adroit, episodes_per_thread: usize, seed: u64) -> SimResult<f64> {
    let threads = rayon::current_num_threads();
    let mut vec_env = VecEnv::new(task, threads).map_err(|e| match e {
        crate::env::EnvError::Sim(s) => s,
        other => crate::sim::SimError::InvalidArgument(other.to_string()),
    })?;
    let episodes = episodes_per_thread * threads;
    let started = std::time::Instant::now();
    let summaries = vec_env
        .run_episodes(
            seed,
            EpisodeOptions::new(episodes),
            |_| {
                Ok(FnPolicy::new(|s, t, _obs: &[f64], a: &mut [f64]| {
                    random_action(s, t, a)
                }))
            },
            &|_| {},
        )
        .map_err(|e| crate::sim::SimError::InvalidArgument(e.to_string()))?;
    let seconds = started.elapsed().as_secs_f64();
    let steps: usize = summaries.iter().map(|s| s.steps).sum();
    Ok((steps * task.frame_skip()) as f64 / seconds)
}

/// Physics steps per second of raw `mj_step` on `task`'s model over the threads of the current
/// pool: random controls held for 5 steps, a reset (`mj_resetData` + `mj_forward`) every
/// horizon × 5 steps, `episodes_per_thread` such episodes per thread.
pub fn raw_rate(task: &Adroit, episodes_per_thread: usize, seed: u64) -> SimResult<f64> {
    let threads = rayon::current_num_threads();
    let model = task.model();
    let skip = task.frame_skip();
    let steps = task.horizon() * skip;
    let map = task.action_map().clone();
    let started = std::time::Instant::now();
    let results: Vec<SimResult<usize>> = (0..threads)
        .into_par_iter()
        .map(|worker| {
            let mut data = Data::new(model)?;
            let mut action = vec![0.0; model.nu()];
            for episode in 0..episodes_per_thread {
                data.reset(model)?;
                data.forward(model)?;
                let s = seed ^ ((worker * 1000 + episode) as u64);
                raw_step_loop(model, &mut data, steps, |t, ctrl| {
                    if t % skip == 0 {
                        random_action(s, t / skip, &mut action);
                        map.to_ctrl(&action, ctrl);
                    }
                })?;
            }
            Ok(episodes_per_thread * steps)
        })
        .collect();
    let seconds = started.elapsed().as_secs_f64();
    let mut total = 0;
    for r in results {
        total += r?;
    }
    Ok(total as f64 / seconds)
}

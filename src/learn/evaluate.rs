//! Evaluation: a policy's deterministic (mean) actions over a batch of episodes from the
//! task's reset distribution, on the episode runner; success rate and return.

use crate::env::{EpisodeOptions, Evaluation, Policy, PolicyError, VecEnv};
use crate::seeds::{self, Stream};
use crate::task::Task;

/// The seed of the evaluation episodes of a run seeded `seed` (never the training episodes':
/// another stream).
pub fn evaluation_seed(seed: u64) -> u64 {
    seeds::derive(seed, Stream::Evaluation, 0)
}

/// Runs `episodes` evaluation episodes of a run seeded `seed` (episode `i` from
/// [`evaluation_seed`]`(seed)`, conditions cycling) with a copy of `policy` per worker acting
/// deterministically. An episode that fails (a policy that drives the simulation unstable)
/// counts as a failure.
///
/// Errors: [`PolicyError::Unavailable`] for zero episodes (a rate of nothing is not a result).
pub fn evaluate<T: Task, P: Policy + Clone + Send + Sync>(
    envs: &mut VecEnv<T>,
    policy: &P,
    episodes: usize,
    seed: u64,
) -> Result<Evaluation, PolicyError> {
    evaluate_until(envs, policy, episodes, seed, &|_| {}, &|| false)
}

/// [`evaluate`] with a progress callback (`progress(finished)`) that starts no new episode once
/// `stop()` is true (Ctrl-C): the evaluation of the first `k ≤ episodes` episodes, each exactly
/// as in an uninterrupted run; `k` is its `episodes` field.
///
/// Errors: as [`evaluate`]; [`PolicyError::Unavailable`] also if `stop()` was true before the
/// first episode began.
pub fn evaluate_until<T: Task, P: Policy + Clone + Send + Sync>(
    envs: &mut VecEnv<T>,
    policy: &P,
    episodes: usize,
    seed: u64,
    progress: &(dyn Fn(usize) + Sync),
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Evaluation, PolicyError> {
    if episodes == 0 {
        return Err(PolicyError::Unavailable(
            "evaluation needs at least one episode".into(),
        ));
    }
    let summaries = envs.run_episodes_until(
        evaluation_seed(seed),
        EpisodeOptions::new(episodes),
        |_| Ok(policy.clone()),
        progress,
        stop,
    )?;
    if summaries.is_empty() {
        return Err(PolicyError::Unavailable(
            "the evaluation was stopped before its first episode".into(),
        ));
    }
    Ok(Evaluation::of(&summaries))
}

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

/// One call of a [`batched_rate`] executor: (environment, seed) resets, then a step of every
/// environment with its row of the actions, the observations written; which episodes ended.
type BatchedCall =
    dyn FnMut(&[(usize, u64)], &[f64], &mut [f64]) -> Result<Vec<bool>, crate::env::EnvError>;

/// How the batched-step benchmark drives its environments ([`batched_rate`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Batched {
    /// A [`crate::env::Lockstep`]: the caller and `threads − 1` spinning workers.
    Lockstep,
    /// A rayon pool of `threads` workers entered from the caller for every call
    /// (`pool.install` + a parallel iterator over the environments, the caller parked
    /// meanwhile; a reset is a call of its own): the Python package's executor before the
    /// lockstep.
    Pool,
}

/// Environment steps per second of `envs` environments stepped together, one call per step,
/// from the calling thread (as the Python `VectorEnv` does): random actions, the caller busy
/// for `gap` between calls (the work a Python caller does between steps), an environment
/// whose episode ended reset before the next call, `calls` calls after 20 warm-up calls.
/// Errors: the environments'.
pub fn batched_rate(
    task: &Adroit,
    how: Batched,
    envs: usize,
    threads: usize,
    calls: usize,
    gap: std::time::Duration,
    seed: u64,
) -> Result<f64, crate::env::EnvError> {
    use crate::env::{Env, EnvError, Lockstep, TaskEnv, TeamError, TeamSettings};
    let n = envs.max(1);
    let (obs_dim, action_dim) = (task.obs_dim(), task.action_dim());
    let mut obs = vec![0.0; n * obs_dim];
    let seeds: Vec<u64> = (0..n as u64).map(|k| seed * 1000 + k).collect();
    // One call of the executor: the resets the last call asked for, then a step of every
    // environment; returns which episodes ended.
    let mut call: Box<BatchedCall> = match how {
        Batched::Lockstep => {
            let settings = TeamSettings {
                threads,
                ..TeamSettings::default()
            };
            let mut lockstep = Lockstep::new(task, n, settings)?;
            lockstep.reset_all(&seeds, &mut obs)?;
            let mut row = vec![0.0; obs_dim];
            Box::new(move |resets, actions, obs| {
                for &(k, s) in resets {
                    lockstep.reset_one(k, s, &mut row)?;
                }
                let rows = lockstep.step_all(actions, obs)?;
                Ok(rows.iter().map(|r| r.1 || r.2).collect())
            })
        }
        Batched::Pool => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads.max(1))
                .build()
                .map_err(|e| {
                    // Rayon's pool fails when the system refuses a worker thread.
                    EnvError::Team(TeamError::Spawn {
                        index: 1,
                        source: std::io::Error::other(e),
                    })
                })?;
            let mut all: Vec<TaskEnv<Adroit>> = (0..n)
                .map(|_| TaskEnv::new(task.clone()))
                .collect::<Result<_, _>>()?;
            pool.install(|| {
                all.par_iter_mut()
                    .zip(&seeds)
                    .try_for_each(|(e, &s)| e.reset(s).map(|_| ()))
            })?;
            Box::new(move |resets, actions, obs| {
                for &(k, s) in resets {
                    let e = &mut all[k];
                    pool.install(|| e.reset(s).map(|_| ()))?;
                }
                pool.install(|| {
                    all.par_iter_mut()
                        .zip(actions.par_chunks(action_dim))
                        .zip(obs.par_chunks_mut(obs_dim))
                        .map(|((e, a), o)| {
                            let t = e.step(a)?;
                            o.copy_from_slice(t.obs);
                            Ok(t.terminated || t.truncated)
                        })
                        .collect()
                })
            })
        }
    };
    let mut actions = vec![0.0; n * action_dim];
    let mut resets = Vec::new();
    let mut episode = n as u64;
    let mut started = std::time::Instant::now();
    for k in 0..calls + 20 {
        if k == 20 {
            started = std::time::Instant::now();
        }
        let since = std::time::Instant::now();
        for (e, a) in actions.chunks_mut(action_dim).enumerate() {
            random_action(seeds[e] ^ episode, k, a);
        }
        while since.elapsed() < gap {
            std::hint::spin_loop();
        }
        let ends = call(&resets, &actions, &mut obs)?;
        resets.clear();
        for (e, end) in ends.into_iter().enumerate() {
            if end {
                episode += 1;
                resets.push((e, seed ^ episode));
            }
        }
    }
    Ok((calls * n) as f64 / started.elapsed().as_secs_f64())
}

/// An ADROIT task with Gymnasium's horizons (200 steps everywhere, no termination), like the
/// peers.
///
/// Errors: the model's (not fetched) and the task's.
pub fn gymnasium_task(
    kind: crate::task::adroit::AdroitKind,
) -> Result<Adroit, crate::task::TaskError> {
    use crate::task::adroit::{AdroitSettings, HorizonMode};
    let settings = AdroitSettings {
        horizon: HorizonMode::Gymnasium,
        ..Default::default()
    };
    Adroit::load(kind, settings)
}

/// Options of `bench env`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Episodes per thread per round.
    #[arg(long, default_value_t = 3)]
    pub episodes: usize,
    /// Interleaved rounds: ours (the raw loop, the environments) then the peer's, per task.
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Environment steps the gymnasium peer times per round.
    #[arg(long, default_value_t = 3000)]
    pub gym_steps: usize,
    /// The peers (their Python, their scripts).
    #[command(flatten)]
    pub peers: super::peers::PeerArgs,
}

/// Runs `bench env`: per ADROIT task, rounds of the raw loop, our environments and
/// gymnasium-robotics (gym_adroit.py, one process) in turn. Prints `env_vs_raw_<task>` (the
/// best round of each), `env_vs_gymnasium_<task>` (the median of the rounds' ratios, ours over
/// the peer's run right after) and the lowest of each.
///
/// Errors: the models' (not fetched), the simulator's; a peer that fails is a note.
pub fn run(args: &Args) -> Result<crate::perf::Figures, crate::perf::PerfError> {
    use crate::perf::peers::{self, PeerRounds};
    use crate::task::adroit::AdroitKind;
    let mut out = crate::perf::Figures::new();
    let (threads, pool) = peers::pool(args.threads)?;
    out.line(format!("engine: MuJoCo {}", peers::engine()));
    out.line(format!("threads: {threads}"));
    let python = peers::python(args.peers.python.as_ref());
    let (mut worst_raw, mut worst_gym): (f64, Option<f64>) = (f64::INFINITY, None);
    let mut gym_note = None;
    for kind in AdroitKind::ALL {
        let task = gymnasium_task(kind)?;
        let name = kind.name();
        let env_id = format!("AdroitHand{}{}-v1", name[..1].to_uppercase(), &name[1..]);
        let steps = args.gym_steps.to_string();
        let (mut raw, mut env) = (0.0f64, 0.0f64);
        let mut gym = PeerRounds::default();
        let mut ours = Vec::new();
        for round in 0..args.rounds.max(1) {
            let seed = round as u64;
            pool.install(|| -> Result<(), crate::perf::PerfError> {
                raw = raw.max(raw_rate(&task, args.episodes, seed)?);
                let e = env_rate(&task, args.episodes, seed)?;
                ours.push(e / 5.0);
                env = env.max(e);
                Ok(())
            })?;
            if gym.ok() {
                let script = args.peers.dir.join("gym_adroit.py");
                gym.record(
                    peers::run(&python, &script, &[&env_id, &steps]),
                    "bash ../shared/peers/setup.sh",
                );
            }
        }
        let env_steps = env / 5.0;
        out.line(format!("env_steps_per_s_{name}: {env_steps:.0}"));
        out.line(format!("raw_steps_per_s_{name}: {:.0}", raw / 5.0));
        let ratio = env / raw;
        out.line(format!("env_vs_raw_{name}: {ratio:.3}"));
        worst_raw = worst_raw.min(ratio);
        match (gym.max(), gym.note) {
            (Some(g), None) => {
                // The median of each round's ours over the peer's right after it.
                let ratios: Vec<f64> = ours.iter().zip(&gym.values).map(|(o, p)| o / p).collect();
                let ratio = peers::median(&ratios);
                out.line(format!("gym_steps_per_s_{name}: {g:.0}"));
                out.line(format!(
                    "env_vs_gymnasium_{name}_rounds: {}",
                    peers::joined(&ratios)
                ));
                out.line(format!("env_vs_gymnasium_{name}: {ratio:.3}"));
                worst_gym = Some(worst_gym.map_or(ratio, |w: f64| w.min(ratio)));
            }
            (_, note) => gym_note = note.or(Some("skipped".into())),
        }
    }
    out.line(format!("env_vs_raw: {worst_raw:.3}"));
    match (worst_gym, gym_note) {
        (Some(w), None) => out.line(format!("env_vs_gymnasium: {w:.3}")),
        (_, Some(note)) => out.line(format!("env_vs_gymnasium: {note}")),
        (None, None) => out.line("env_vs_gymnasium: skipped"),
    }
    Ok(out)
}

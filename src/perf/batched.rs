//! `bench batched`: the batched step (every environment one step per call, from the calling
//! thread, as the Python `VectorEnv` drives it) on relocate — the `Lockstep` (the caller and
//! spinning workers) and a rayon pool entered per call, against raw `mj_step` over the same
//! threads, in interleaved rounds (the caller busy `--gap-us` between calls, as a Python caller
//! is). Prints per round and then, as medians of the per-round ratios, `lockstep_vs_raw`
//! (target ≥ 0.9), `pool_vs_raw` and `lockstep_vs_pool`.

use super::{Figures, PerfError};

/// Options of `bench batched`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Threads (the caller included for the lockstep; default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Environments stepped per call.
    #[arg(long, default_value_t = 8)]
    pub envs: usize,
    /// Calls per round and executor.
    #[arg(long, default_value_t = 400)]
    pub calls: usize,
    /// Microseconds the caller is busy between calls.
    #[arg(long, default_value_t = 100)]
    pub gap_us: u64,
    /// Interleaved rounds.
    #[arg(long, default_value_t = 7)]
    pub rounds: usize,
}

/// Runs `bench batched` (see [`Args`]).
///
/// Errors: the relocate model's (not fetched), the simulator's, the team's.
pub fn run(args: &Args) -> Result<Figures, PerfError> {
    let Args {
        threads,
        envs,
        calls,
        gap_us,
        rounds,
    } = *args;
    let mut out = Figures::new();
    use crate::perf::env::{Batched, batched_rate, raw_rate};
    use crate::task::Task;
    use crate::task::adroit::AdroitKind;
    let (threads, pool) = super::peers::pool(threads)?;
    out.line(format!("engine: MuJoCo {}", super::peers::engine()));
    out.line(format!("threads: {threads}"));
    let task = super::env::gymnasium_task(AdroitKind::Relocate)?;
    let gap = std::time::Duration::from_micros(gap_us);
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (mut to_raw, mut pool_to_raw, mut to_pool) = (Vec::new(), Vec::new(), Vec::new());
    out.line(format!(
        "relocate, {envs} environments, {threads} threads, {calls} calls a round, caller busy {gap_us} us between calls"
    ));
    for round in 0..rounds.max(1) {
        let seed = round as u64;
        let lockstep = batched_rate(&task, Batched::Lockstep, envs, threads, calls, gap, seed)?;
        let raw = pool.install(|| raw_rate(&task, 4, seed))? / task.frame_skip() as f64;
        let pooled = batched_rate(&task, Batched::Pool, envs, threads, calls, gap, seed)?;
        out.line(format!(
            "round {round}: lockstep {lockstep:.0}, pool {pooled:.0}, raw {raw:.0} env steps/s"
        ));
        to_raw.push(lockstep / raw);
        pool_to_raw.push(pooled / raw);
        to_pool.push(lockstep / pooled);
    }
    out.line(format!("lockstep_vs_raw: {:.3}", median(to_raw)));
    out.line(format!("pool_vs_raw: {:.3}", median(pool_to_raw)));
    out.line(format!("lockstep_vs_pool: {:.3}", median(to_pool)));
    Ok(out)
}

//! `bench pg`: one NPG iteration on ADROIT relocate (200 trajectories × 200 steps, the value
//! baseline, GAE, CG on Fisher-vector products; the policy 32 × 32 tanh from scratch) split into
//! sampling / value / update, against ../shared/peers/torch_npg_iter.py (the same iteration in
//! PyTorch on gymnasium-robotics, one process), interleaved in rounds. Prints `sampling_vs_raw`
//! (our sampling's physics steps/s against a raw FFI mj_step loop on every thread; target ≥
//! 0.9) and `npg_iter_vs_torch` (the peer's iteration time over ours; targets ≥ 1.8 on MuJoCo
//! 2.2.2, ≥ 3.5 on 4.0.1), when the peer is set up (`bash ../shared/peers/setup.sh torch`).

use super::{Figures, PerfError};

/// Options of `bench pg`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Trajectories per iteration.
    #[arg(long, default_value_t = 200)]
    pub trajectories: usize,
    /// Interleaved rounds (ours, the raw loop, the peer); the best of each is kept.
    #[arg(long, default_value_t = 2)]
    pub rounds: usize,
    /// The peers (their Python, their scripts).
    #[command(flatten)]
    pub peers: super::peers::PeerArgs,
}

/// Runs `bench pg` (see [`Args`]).
///
/// Errors: the relocate model's (not fetched), the simulator's, the learner's; a peer that
/// fails is a note.
pub fn run(args: &Args) -> Result<Figures, PerfError> {
    let (threads, trajectories, rounds) = (args.threads, args.trajectories, args.rounds);
    let (python, peers) = (args.peers.python.as_ref(), args.peers.dir.as_path());
    let mut out = Figures::new();
    use crate::env::VecEnv;
    use crate::learn::pg::{self, Algorithm, PgSettings, PolicySettings};
    use crate::task::Task;
    use crate::task::adroit::AdroitKind;
    let (threads, pool) = super::peers::pool(threads)?;
    out.line(format!("engine: MuJoCo {}", super::peers::engine()));
    out.line(format!("threads: {threads}"));
    let python = super::peers::python(python);
    let task = super::env::gymnasium_task(AdroitKind::Relocate)?;
    let settings = PgSettings {
        iterations: 1,
        trajectories,
        eval_episodes: 0,
        policy: PolicySettings {
            init_log_std: -0.5,
            ..Default::default()
        },
        ..Default::default()
    };
    let (mut best, mut raw, mut peer): (Option<pg::IterationMetrics>, f64, Option<f64>) =
        (None, 0.0, None);
    let mut peer_note = None;
    for round in 0..rounds.max(1) {
        let m = pool.install(|| -> Result<pg::IterationMetrics, PerfError> {
            let mut envs = VecEnv::new(&task, threads)?;
            let init = pg::new_policy(&task, &settings, round as u64)?;
            let r = pg::train(
                &mut envs,
                Algorithm::Npg,
                &settings,
                init,
                None,
                round as u64,
                None,
                &|_| {},
                |_, _| std::ops::ControlFlow::Continue(()),
            )?;
            r.history
                .last()
                .cloned()
                .ok_or_else(|| PerfError::Setting("the NPG run made no iteration".into()))
        })?;
        let total = |m: &pg::IterationMetrics| m.time_sampling + m.time_value + m.time_update;
        if best.as_ref().is_none_or(|b| total(&m) < total(b)) {
            best = Some(m);
        }
        raw = raw.max(pool.install(|| crate::perf::env::raw_rate(&task, 2, round as u64))?);
        let args = [
            "AdroitHandRelocate-v1",
            "--trajectories",
            &trajectories.to_string(),
            "--horizon",
            "200",
        ];
        match super::peers::run(&python, &peers.join("torch_npg_iter.py"), &args) {
            Ok(Some(s)) => peer = Some(peer.map_or(s, |p: f64| p.min(s))),
            Ok(None) => peer_note = Some("skipped (bash ../shared/peers/setup.sh torch)".into()),
            Err(e) if e.to_string().contains("No module named 'torch'") => {
                peer_note = Some(
                    "skipped (PyTorch is not installed: bash ../shared/peers/setup.sh torch)"
                        .into(),
                )
            }
            Err(e) => peer_note = Some(format!("skipped ({e})")),
        }
    }
    let m = best.ok_or_else(|| PerfError::Setting("bench pg ran no round".into()))?;
    let ours = m.time_sampling + m.time_value + m.time_update;
    let physics_rate = (m.samples * task.frame_skip()) as f64 / m.time_sampling;
    out.line(format!("samples: {}", m.samples));
    out.line(format!("sampling_s: {:.3}", m.time_sampling));
    out.line(format!("value_s: {:.3}", m.time_value));
    out.line(format!("update_s: {:.3}", m.time_update));
    out.line(format!("npg_iteration_s: {ours:.3}"));
    out.line(format!("raw_physics_steps_per_s_all_threads: {raw:.0}"));
    out.line(format!("sampling_physics_steps_per_s: {physics_rate:.0}"));
    out.line(format!("sampling_vs_raw: {:.3}", physics_rate / raw));
    match (peer, peer_note) {
        (Some(p), _) => {
            out.line(format!("torch_npg_iteration_s: {p:.3}"));
            out.line(format!("npg_iter_vs_torch: {:.3}", p / ours));
        }
        (None, note) => out.line(format!(
            "npg_iter_vs_torch: {}",
            note.unwrap_or_else(|| "skipped".into())
        )),
    }
    Ok(out)
}

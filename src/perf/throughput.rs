//! `bench throughput` (formerly `apprentice throughput`): random actions rolled out on all
//! cores against raw MuJoCo. Prints `raw_steps_per_s_1t` (a raw FFI mj_step loop on one core),
//! `rollout_steps_per_s` (our parallel rollouts on all cores, physics steps per second) and
//! `rollout_vs_raw_all_cores` (the second over the first times the thread count: 1.0 is
//! perfect scaling with no overhead).

use super::{Figures, PerfError};
use crate::sim::Model;

/// Options of `bench throughput`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// The model: a task's name or an MJCF file.
    #[arg(long, default_value = "relocate")]
    pub model: String,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// The random actions' seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Number of rollouts.
    #[arg(long, default_value_t = 64)]
    pub rollouts: usize,
    /// Control steps per rollout (each `substeps` physics steps).
    #[arg(long, default_value_t = 200)]
    pub steps: usize,
    /// Physics steps per control step (ADROIT's frame skip is 5).
    #[arg(long, default_value_t = 5)]
    pub substeps: usize,
}

/// Runs `bench throughput` (module docs).
///
/// Errors: the model's (a name or path that does not resolve, XML the engine refuses), the
/// simulator's.
pub fn run(args: &Args) -> Result<Figures, PerfError> {
    let (_, path) = crate::task::registry::resolve_model(&args.model)?;
    let model = Model::from_xml_path(&path)?;
    let (threads, pool) = super::peers::pool(args.threads)?;
    let mut out = Figures::new();
    out.line(format!("model: {}", path.display()));
    out.line(format!("threads: {threads}"));
    let raw = super::compare_step(&model, 2000, 2)?;
    let (rate, failed) = pool.install(|| {
        super::rollout_throughput(&model, args.rollouts, args.steps, args.substeps, args.seed)
    })?;
    out.line(format!("raw_steps_per_s_1t: {:.0}", raw.raw_steps_per_s));
    out.line(format!("rollout_steps_per_s: {rate:.0}"));
    out.line(format!("rollouts_failed: {failed}"));
    out.line(format!(
        "rollout_vs_raw_all_cores: {:.3}",
        rate / (raw.raw_steps_per_s * threads as f64)
    ));
    Ok(out)
}

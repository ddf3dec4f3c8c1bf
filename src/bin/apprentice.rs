//! The main job. For now: load ADROIT relocate (or any MJCF), roll out random actions on all
//! cores, and print the throughput against raw MuJoCo on one core.
//!
//! `cargo run --release --bin apprentice -- throughput`
use anyhow::Result;
use apprentice::perf;
use apprentice::sim::Model;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    about = "apprentice: optimal-control experts teach neural-network policies (MuJoCo 2.2.2)"
)]
struct Cli {
    #[command(subcommand)]
    command: Job,
}

#[derive(Subcommand)]
enum Job {
    /// Roll out random actions on all cores and print the throughput against raw MuJoCo.
    ///
    /// Prints `raw_steps_per_s_1t` (a raw FFI mj_step loop on one core),
    /// `rollout_steps_per_s` (our parallel rollouts on all cores, physics steps per second),
    /// and `rollout_vs_raw_all_cores` (the second over the first times the thread count: 1.0
    /// means perfect scaling with no overhead).
    Throughput {
        /// An ADROIT task (relocate, door, hammer, pen) or an MJCF file.
        #[arg(long, default_value = "relocate")]
        model: String,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Number of rollouts.
        #[arg(long, default_value_t = 64)]
        rollouts: usize,
        /// Control steps per rollout (each `substeps` physics steps).
        #[arg(long, default_value_t = 200)]
        steps: usize,
        /// Physics steps per control step (ADROIT's frame skip is 5).
        #[arg(long, default_value_t = 5)]
        substeps: usize,
        /// Seed of the random actions.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

fn main() -> Result<()> {
    apprentice::cli::init_logging();
    match Cli::parse().command {
        Job::Throughput {
            model,
            threads,
            rollouts,
            steps,
            substeps,
            seed,
        } => {
            let (_, path) = apprentice::cli::resolve_model(&model)?;
            let model = Model::from_xml_path(&path)?;
            let threads = threads
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()?;
            println!("model: {}", path.display());
            println!("threads: {threads}");
            let raw = perf::compare_step(&model, 2000, 2)?;
            let (rate, failed) =
                pool.install(|| perf::rollout_throughput(&model, rollouts, steps, substeps, seed))?;
            println!("raw_steps_per_s_1t: {:.0}", raw.raw_steps_per_s);
            println!("rollout_steps_per_s: {rate:.0}");
            println!("rollouts_failed: {failed}");
            println!(
                "rollout_vs_raw_all_cores: {:.3}",
                rate / (raw.raw_steps_per_s * threads as f64)
            );
            Ok(())
        }
    }
}

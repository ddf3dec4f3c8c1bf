//! `bench gps`: guided policy search's iterations on two threads against one. Per sample
//! count, the same GPS run (the task's own settings, `iterations` iterations, seed 0) on a
//! one-thread and a two-thread pool, interleaved in `rounds` rounds (the best round of each):
//! the two must agree in every figure but the seconds (the samples run on the one runner, each
//! drawing its noise from its index), and `gps_<n>_2t_vs_1t` is the one-thread run's wall time
//! over the two-thread run's. `gps_2t_vs_1t` (the last sample count's; target ≥ 1.7 at 10
//! samples) is printed last.

use std::time::Instant;

use super::{Figures, PerfError};
use crate::learn::gps::{GpsIteration, GpsSettings, train};
use crate::task::PlanningTask;
use crate::task::registry::{self, AnyTask};

/// Options of `bench gps`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// The planning task whose GPS settings (`configs/<task>.toml`) run.
    #[arg(long, default_value = "peg3d")]
    pub task: String,
    /// GPS iterations per timed run.
    #[arg(long, default_value_t = 4)]
    pub iterations: usize,
    /// Samples per iteration, one comparison each (comma-separated; the last is the headline).
    #[arg(long, value_delimiter = ',', default_values_t = [5, 10])]
    pub samples: Vec<usize>,
    /// Interleaved rounds of the one- and the two-thread run (the best of each is compared).
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
}

/// Runs `bench gps` (module docs).
///
/// Errors: an unknown task or one without a planner ([`PerfError::Setting`]); GPS's errors;
/// [`PerfError::Mismatch`] if the two thread counts give different numbers.
pub fn run(args: &Args) -> Result<Figures, PerfError> {
    if args.samples.is_empty() || args.rounds == 0 || args.iterations == 0 {
        return Err(PerfError::Setting(
            "bench gps needs at least one sample count, round and iteration".into(),
        ));
    }
    let info = registry::find(&args.task)?;
    let any = info.load(Default::default())?;
    match any {
        AnyTask::Peg(t) => run_on(&t, args),
        AnyTask::Swimmer(t) => run_on(&t, args),
        AnyTask::Walker(t) => run_on(&t, args),
        AnyTask::Octopus(t) => run_on(&t, args),
        AnyTask::Pendulum(t) => run_on(&t, args),
        AnyTask::Cartpole(t) => run_on(&t, args),
        other => Err(PerfError::Setting(format!(
            "bench gps runs on a planning task; {} has no planner",
            other.name()
        ))),
    }
}

fn run_on<T: PlanningTask>(task: &T, args: &Args) -> Result<Figures, PerfError> {
    let pools = [
        rayon::ThreadPoolBuilder::new().num_threads(1).build()?,
        rayon::ThreadPoolBuilder::new().num_threads(2).build()?,
    ];
    let mut figures = Figures::new();
    figures.text("task", task.name());
    figures.text("iterations", args.iterations);
    let mut last = 0.0;
    for &samples in &args.samples {
        let settings = GpsSettings {
            iterations: args.iterations,
            samples,
            ..GpsSettings::for_task(task.name())
        };
        let mut best = [f64::INFINITY; 2];
        let mut histories: [Option<Vec<GpsIteration>>; 2] = [None, None];
        for _ in 0..args.rounds {
            for (k, pool) in pools.iter().enumerate() {
                let started = Instant::now();
                let run = pool.install(|| {
                    train(task, &settings, 0, |_| std::ops::ControlFlow::Continue(()))
                })?;
                best[k] = best[k].min(started.elapsed().as_secs_f64());
                let mut history = run.history;
                for it in &mut history {
                    it.seconds = 0.0;
                    it.timing = Default::default();
                }
                match &histories[k] {
                    None => histories[k] = Some(history),
                    Some(h) if *h == history => {}
                    Some(_) => {
                        return Err(PerfError::Mismatch {
                            what: format!("two runs of {samples} samples on the same pool"),
                            detail: "the histories".into(),
                        });
                    }
                }
            }
        }
        if histories[0] != histories[1] {
            let (a, b) = (histories[0].as_ref(), histories[1].as_ref());
            let first = a
                .zip(b)
                .and_then(|(a, b)| a.iter().zip(b).position(|(x, y)| x != y));
            return Err(PerfError::Mismatch {
                what: format!("GPS at {samples} samples on one and two threads"),
                detail: format!("iteration {first:?}"),
            });
        }
        let final_distance = histories[0]
            .as_ref()
            .and_then(|h| h.last())
            .and_then(|it| it.distance);
        figures.value(format!("gps_{samples}_1t_s"), best[0], 3);
        figures.value(format!("gps_{samples}_2t_s"), best[1], 3);
        if let Some(d) = final_distance {
            figures.value(format!("gps_{samples}_final_distance"), d, 6);
        }
        last = best[0] / best[1];
        figures.value(format!("gps_{samples}_2t_vs_1t"), last, 3);
    }
    figures.text("identical", 1);
    figures.value("gps_2t_vs_1t", last, 3);
    Ok(figures)
}

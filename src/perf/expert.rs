//! The ADROIT expert benchmark: the sampling expert's wall time per control step against its
//! ideal — candidates × horizon × planning substeps physics steps at the raw FFI `mj_step`
//! rate of the planning model from the states the expert visits, spread over the threads —
//! with the split of where the time goes (the planner's candidate draws, its parallel
//! rollouts, its selection, and everything else in the expert's step).

use std::time::Instant;

use super::{Figures, PerfError};
use crate::env::{
    EpisodeBuffers, EpisodeHook, EpisodeSpec, EpisodeStart, Policy, PolicyError, PolicyInput, Seen,
    TaskEnv, run_episode,
};
use crate::learn::experts::{ExpertSettings, SamplingExpert};
use crate::sim::raw::raw_step_loop;
use crate::sim::{Data, State};
use crate::task::adroit::Adroit;

/// What [`expert_timing`] measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExpertTiming {
    /// Control steps timed.
    pub steps: usize,
    /// Threads of the pool.
    pub threads: usize,
    /// Wall seconds per control step of the expert (its `act`).
    pub seconds_per_step: f64,
    /// Of which: drawing candidates.
    pub candidates: f64,
    /// Of which: the parallel rollouts.
    pub rollouts: f64,
    /// Of which: selecting the best.
    pub select: f64,
    /// Raw FFI `mj_step` rate of the planning model from the visited states (one thread).
    pub raw_steps_per_s: f64,
    /// Physics steps the planner takes per control step (candidates × horizon × substeps).
    pub planned_steps: usize,
}

impl ExpertTiming {
    /// The ideal seconds per control step: the planned steps at the raw rate over the threads.
    pub fn ideal(&self) -> f64 {
        self.planned_steps as f64 / (self.raw_steps_per_s * self.threads as f64)
    }
    /// ideal / actual (1 = no overhead at all).
    pub fn ratio(&self) -> f64 {
        self.ideal() / self.seconds_per_step
    }
}

/// The expert, its `act` timed and the candidates of every replan kept.
struct Timed {
    expert: SamplingExpert,
    acting: f64,
    plans: Vec<Vec<f64>>,
}

impl Policy for Timed {
    fn name(&self) -> String {
        self.expert.name()
    }
    fn begin(&mut self, start: &EpisodeStart<'_>) -> Result<(), PolicyError> {
        self.expert.begin(start)
    }
    fn act(&mut self, input: &PolicyInput<'_>, action: &mut [f64]) -> Result<(), PolicyError> {
        let start = Instant::now();
        self.expert.act(input, action)?;
        self.acting += start.elapsed().as_secs_f64();
        let mut candidates = Vec::new();
        self.expert.planner().candidate_ctrls(&mut candidates);
        self.plans.push(candidates);
        Ok(())
    }
}

/// The states the expert acts from, for the first `steps` control steps.
struct Visits {
    steps: usize,
    visited: Vec<State>,
}

impl EpisodeHook for Visits {
    fn before_act(
        &mut self,
        step: usize,
        _model: &crate::sim::Model,
        _data: &Data,
        seen: &mut Seen<'_>,
    ) -> std::ops::ControlFlow<()> {
        if step >= self.steps {
            return std::ops::ControlFlow::Break(());
        }
        self.visited.push(seen.state.clone());
        std::ops::ControlFlow::Continue(())
    }
}

/// Runs the expert of `task` for `steps` control steps of one episode (reset seeded `seed`)
/// on the current rayon pool, timing every step, then the raw rate of its planning model from
/// every visited state: every candidate of the replan there, replayed with raw `mj_step`
/// (`horizon × substeps` steps each) — the same physics without the planner around it. Errors: as the environment and the expert.
pub fn expert_timing(
    task: &Adroit,
    settings: ExpertSettings,
    steps: usize,
    seed: u64,
) -> Result<ExpertTiming, PerfError> {
    let mut env = TaskEnv::new(task.clone())?;
    let mut timed = Timed {
        expert: SamplingExpert::new(task, settings)?,
        acting: 0.0,
        plans: Vec::with_capacity(steps),
    };
    let mut visits = Visits {
        steps,
        visited: Vec::with_capacity(steps),
    };
    let mut buffers = EpisodeBuffers::new(&env);
    let before = timed.expert.planner().timings();
    run_episode(
        &mut env,
        &mut timed,
        &EpisodeSpec::new(seed, 0),
        &mut visits,
        &mut buffers,
    )
    .into_result()
    .map_err(crate::learn::LearnError::from)?;
    let Timed {
        expert,
        acting,
        plans,
    } = timed;
    let visited = visits.visited;
    let after = expert.planner().timings();
    let n = visited.len().max(1) as f64;
    // The raw rate of the planning model from the visited states.
    let plan_model = expert.planner().model().clone();
    let substeps = expert.planner().substeps();
    let horizon = settings.sampling.horizon * substeps;
    let nu = plan_model.nu();
    let mut data = Data::new(&plan_model)?;
    let started = Instant::now();
    let mut raw_steps = 0;
    let plan_steps = settings.sampling.horizon;
    for (s, candidates) in visited.iter().zip(&plans) {
        for plan in candidates.chunks(plan_steps * nu) {
            data.restore_state(&plan_model, s)?;
            raw_step_loop(&plan_model, &mut data, horizon, |t, ctrl| {
                let k = t / substeps;
                ctrl.copy_from_slice(&plan[k * nu..(k + 1) * nu]);
            })?;
            raw_steps += horizon;
        }
    }
    let raw_seconds = started.elapsed().as_secs_f64();
    Ok(ExpertTiming {
        steps: visited.len(),
        threads: rayon::current_num_threads(),
        seconds_per_step: acting / n,
        candidates: (after.candidates - before.candidates) / n,
        rollouts: (after.rollouts - before.rollouts) / n,
        select: (after.select - before.select) / n,
        raw_steps_per_s: raw_steps as f64 / raw_seconds,
        planned_steps: settings.sampling.samples * horizon,
    })
}

/// Options of `bench expert`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Control steps of one episode to time per task.
    #[arg(long, default_value_t = 60)]
    pub steps: usize,
    /// Tasks (default: all four).
    #[arg(long, value_delimiter = ',')]
    pub tasks: Vec<String>,
}

/// Runs `bench expert` (see [`Args`]).
///
/// Errors: an unknown task name; the models' (not fetched), the simulator's and the
/// expert's.
pub fn run(args: &Args) -> Result<Figures, PerfError> {
    let (threads, steps, tasks) = (args.threads, args.steps, &args.tasks);
    let mut out = Figures::new();
    use crate::learn::experts::ExpertSettings;
    use crate::task::adroit::{Adroit, AdroitKind, AdroitSettings};
    let (threads, pool) = super::peers::pool(threads)?;
    let kinds: Vec<AdroitKind> = if tasks.is_empty() {
        AdroitKind::ALL.to_vec()
    } else {
        tasks
            .iter()
            .map(|t| {
                AdroitKind::from_name(t).ok_or_else(|| {
                    PerfError::Setting(format!("unknown task {t:?} (relocate, door, hammer, pen)"))
                })
            })
            .collect::<Result<_, _>>()?
    };
    let mut lowest = f64::INFINITY;
    for kind in kinds {
        let task = Adroit::load(kind, AdroitSettings::default())?;
        let t = pool.install(|| expert_timing(&task, ExpertSettings::for_task(kind), steps, 0))?;
        let name = kind.name();
        let ms = |s: f64| s * 1e3;
        out.line(format!("{name}_steps: {}", t.steps));
        out.line(format!("{name}_ms_per_step: {:.3}", ms(t.seconds_per_step)));
        out.line(format!("{name}_ms_candidates: {:.3}", ms(t.candidates)));
        out.line(format!("{name}_ms_rollouts: {:.3}", ms(t.rollouts)));
        out.line(format!("{name}_ms_select: {:.3}", ms(t.select)));
        out.line(format!(
            "{name}_ms_other: {:.3}",
            ms(t.seconds_per_step - t.candidates - t.rollouts - t.select)
        ));
        out.line(format!("{name}_raw_steps_per_s: {:.0}", t.raw_steps_per_s));
        out.line(format!("{name}_ms_ideal: {:.3}", ms(t.ideal())));
        out.line(format!("expert_vs_ideal_{name}: {:.3}", t.ratio()));
        lowest = lowest.min(t.ratio());
    }
    out.line(format!("threads: {threads}"));
    out.line(format!("expert_vs_ideal: {lowest:.3}"));
    Ok(out)
}

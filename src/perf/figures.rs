//! [`Figures`]: what a benchmark prints, one `name: value` line each, in order; and
//! [`PerfError`], what can stop one.

use std::fmt;

/// A benchmark's figures, in the order they are printed (the headline ratio last).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Figures(Vec<(String, String)>);

impl Figures {
    /// No figures yet.
    pub fn new() -> Figures {
        Figures::default()
    }

    /// Adds `name: value` (a count, a label).
    pub fn text(&mut self, name: impl Into<String>, value: impl fmt::Display) {
        self.0.push((name.into(), value.to_string()));
    }

    /// Adds `name: value` with `decimals` decimals.
    pub fn value(&mut self, name: impl Into<String>, value: f64, decimals: usize) {
        self.0.push((name.into(), format!("{value:.decimals$}")));
    }

    /// Adds a printed line: `name: value` is split at its first `": "`; a line without one
    /// (a note) is kept as it is.
    pub fn line(&mut self, line: impl Into<String>) {
        let line = line.into();
        match line.split_once(": ") {
            Some((name, value)) => self.0.push((name.to_string(), value.to_string())),
            None => self.0.push((line, String::new())),
        }
    }

    /// The figure called `name`, as printed.
    pub fn get(&self, name: &str) -> Option<&str> {
        self.0
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }

    /// The lines, in order.
    pub fn lines(&self) -> impl Iterator<Item = (&str, &str)> {
        self.0.iter().map(|(n, v)| (n.as_str(), v.as_str()))
    }
}

impl fmt::Display for Figures {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (name, value) in &self.0 {
            if value.is_empty() {
                writeln!(f, "{name}")?;
            } else {
                writeln!(f, "{name}: {value}")?;
            }
        }
        Ok(())
    }
}

/// What can stop a benchmark.
#[derive(Debug, thiserror::Error)]
pub enum PerfError {
    /// The simulator failed.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// A learner, planner or sampler failed.
    #[error(transparent)]
    Learn(#[from] crate::learn::LearnError),
    /// A task could not be built.
    #[error(transparent)]
    Task(#[from] crate::task::TaskError),
    /// A benchmark's option out of range, or a task it does not run on.
    #[error("{0}")]
    Setting(String),
    /// Runs that must agree did not (thread counts, engines): `what` says which.
    #[error("{what} differ: {detail}")]
    Mismatch {
        /// The runs.
        what: String,
        /// Where they first differ.
        detail: String,
    },
    /// The worker pool could not be built.
    #[error("thread pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
    /// An environment failed.
    #[error(transparent)]
    Env(#[from] crate::env::EnvError),
    /// A network operation failed.
    #[error(transparent)]
    Nn(#[from] crate::nn::NnError),
    /// A model path could not be resolved.
    #[error(transparent)]
    ModelPath(#[from] crate::models::ModelPathError),
    /// A planner failed.
    #[error(transparent)]
    Planner(#[from] crate::control::planner::PlannerError),
    /// A policy failed.
    #[error(transparent)]
    Policy(#[from] crate::env::PolicyError),
    /// The sampling planner failed.
    #[error(transparent)]
    Sampling(#[from] crate::control::sampling::SamplingError),
    /// The iLQG solver failed.
    #[error(transparent)]
    Ilqg(#[from] crate::control::ilqg::IlqgError),
    /// A problem could not be built.
    #[error(transparent)]
    Problem(#[from] crate::control::problem::ProblemError),
    /// A peer (a Python script, another build of `bench`) could not run or said something
    /// unreadable.
    #[error("{0}")]
    Peer(String),
}

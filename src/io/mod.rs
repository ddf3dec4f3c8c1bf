//! Files a run leaves behind: run directories with configs, metrics as JSON lines, plots
//! ([`run_dir`], [`plot`]); datasets ([`dataset`]); checkpoints ([`checkpoint`]); a learner's
//! saved state as committed snapshots ([`state_dir`]); videos ([`video`]).

pub mod checkpoint;
pub mod dataset;
pub mod plot;
pub mod run_dir;
pub mod state_dir;
pub mod video;

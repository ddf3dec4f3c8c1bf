//! Files a run leaves behind: run directories with configs, metrics as JSON lines, plots.

pub mod checkpoint;
pub mod dataset;
pub mod plot;
pub mod run_dir;

//! `swimmer`: GPS's swimmer task on models/swimmer.xml (see `apprentice::task::swimmer`) — `plan`, `mpc`,
//! `gps`, `demos`, `bc`, `dagger`, `eval` and the policy-gradient learners. `--help` lists the
//! flags.
use apprentice::task::swimmer::Swimmer;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Swimmer>("swimmer"))
}

//! `walker`: GPS's walker task on models/walker.xml (see `apprentice::task::walker`) — `plan`, `mpc`,
//! `gps`, `demos`, `bc`, `dagger`, `eval` and the policy-gradient learners. `--help` lists the
//! flags.
use apprentice::task::walker::Walker;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Walker>("walker"))
}

//! `octopus`: GPS's octopus task on models/octopus.xml (see `apprentice::task::octopus`) — `plan`, `mpc`,
//! `gps`, `demos`, `bc`, `dagger`, `eval` and the policy-gradient learners. `--help` lists the
//! flags.
use apprentice::task::octopus::Octopus;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Octopus>("octopus"))
}

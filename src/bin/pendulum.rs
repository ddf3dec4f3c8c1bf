//! `pendulum`: swing-up on models/pendulum.xml — `plan`, `mpc`, `demos`, `bc`, `dagger`,
//! `eval`. `--help` lists the flags.
use apprentice::task::pendulum::Pendulum;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Pendulum>("pendulum"))
}

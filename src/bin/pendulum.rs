//! `pendulum`: swing-up on models/pendulum.xml — `plan`, `mpc`, `demos`, `bc`, `dagger`,
//! `eval`. `--help` lists the flags.
use apprentice::task::pendulum::Pendulum;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main(
        "pendulum",
        apprentice::models::path("pendulum"),
        |m| Ok(Pendulum::new(m)?),
    ))
}

//! `cartpole`: swing-up on models/cartpole.xml — `plan`, `mpc`, `demos`, `bc`, `dagger`,
//! `eval`. `--help` lists the flags.
use apprentice::task::cartpole::Cartpole;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Cartpole>("cartpole"))
}

//! `pendulum`: swing-up on models/pendulum.xml; settings in configs/pendulum.toml. Commands:
//! `plan`, `mpc`, `gps`, and the learning commands every binary has (`demos`, `bc`, `dagger`,
//! `eval`, `reinforce`, `npg`, `dapg`, `ppo`). `--help` lists the flags.
use apprentice::task::pendulum::Pendulum;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Pendulum>("pendulum"))
}

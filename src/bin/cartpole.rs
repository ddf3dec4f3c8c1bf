//! `cartpole`: swing-up and balance on models/cartpole.xml; settings in configs/cartpole.toml.
//! Commands: `plan`, `mpc`, `gps`, `mdgps`, and the learning commands every binary has (`demos`, `bc`,
//! `dagger`, `eval`, `reinforce`, `npg`, `dapg`, `ppo`). `--help` lists the flags.
use apprentice::task::cartpole::Cartpole;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Cartpole>("cartpole"))
}

//! `octopus`: GPS's octopus arm on models/octopus.xml (`apprentice::task::octopus`); settings in
//! configs/octopus.toml. Commands: `plan`, `mpc`, `gps`, `mdgps`, and the learning commands every binary
//! has (`demos`, `bc`, `dagger`, `eval`, `reinforce`, `npg`, `dapg`, `ppo`). `--help` lists the
//! flags.
use apprentice::task::octopus::Octopus;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Octopus>("octopus"))
}

//! `swimmer`: GPS's swimmer on models/swimmer.xml (`apprentice::task::swimmer`); settings in
//! configs/swimmer.toml. Commands: `plan`, `mpc`, `gps`, `mdgps`, and the learning commands every binary
//! has (`demos`, `bc`, `dagger`, `eval`, `reinforce`, `npg`, `dapg`, `ppo`). `--help` lists the
//! flags.
use apprentice::task::swimmer::Swimmer;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Swimmer>("swimmer"))
}

//! `walker`: GPS's walker on models/walker.xml (`apprentice::task::walker`); settings in
//! configs/walker.toml. Commands: `plan`, `mpc`, `gps`, `mdgps`, and the learning commands every binary
//! has (`demos`, `bc`, `dagger`, `eval`, `reinforce`, `npg`, `dapg`, `ppo`). `--help` lists the
//! flags.
use apprentice::task::walker::Walker;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Walker>("walker"))
}

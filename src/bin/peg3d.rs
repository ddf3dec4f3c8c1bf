//! `peg3d`: peg insertion by a 7-joint arm on models/peg3d.xml (4 hole offsets: `--condition
//! 0..3`); settings in configs/peg3d.toml. Commands: `plan`, `mpc`, `gps`, `mdgps`, and the learning
//! commands every binary has (`demos`, `bc`, `dagger`, `eval`, `reinforce`, `npg`, `dapg`,
//! `ppo`). `--help` lists the flags.
use apprentice::task::peg::Peg;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Peg>("peg3d"))
}

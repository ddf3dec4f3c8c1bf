//! `peg2d`: planar peg insertion on models/peg2d.xml (4 hole offsets: `--condition 0..3`);
//! settings in configs/peg2d.toml. Commands: `plan`, `mpc`, `gps`, `mdgps`, and the learning commands
//! every binary has (`demos`, `bc`, `dagger`, `eval`, `reinforce`, `npg`, `dapg`, `ppo`).
//! `--help` lists the flags.
use apprentice::task::peg::Peg;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Peg>("peg2d"))
}

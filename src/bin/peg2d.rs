//! `peg2d`: peg insertion on models/peg2d.xml (4 hole offsets: `--condition 0..3`) —
//! `plan`, `mpc`, `demos`, `bc`, `dagger`, `eval`. `--help` lists the flags.
use apprentice::task::peg::Peg;

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main::<Peg>("peg2d"))
}

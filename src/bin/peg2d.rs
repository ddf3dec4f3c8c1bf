//! `peg2d`: peg insertion on models/peg2d.xml (4 hole offsets: `--condition 0..3`) —
//! `plan`, `mpc`, `demos`, `bc`, `dagger`, `eval`. `--help` lists the flags.
use apprentice::task::peg::{Peg, PegKind};

fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::planning::main(
        "peg2d",
        apprentice::models::path("peg2d"),
        |m| Ok(Peg::new(PegKind::Planar, m)?),
    ))
}

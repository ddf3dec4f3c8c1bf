//! `door`: the ADROIT door task — `mpc` (the sampling-MPC expert over N reset seeds), `demos`
//! (expert demonstrations to .npz), `eval` (a neural checkpoint). `--help` lists the flags.
#[path = "common/adroit.rs"]
mod adroit;

fn main() -> anyhow::Result<()> {
    adroit::main(apprentice::task::adroit::AdroitKind::Door)
}

//! `pen`: the ADROIT pen task — `mpc` (the sampling-MPC expert), `demos`, `bc`, `dagger`,
//! `eval`. `--help` lists the flags.
fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::adroit::main("pen"))
}

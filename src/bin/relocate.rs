//! `relocate`: the ADROIT relocate task; settings in configs/relocate.toml. Commands: `mpc` (the
//! sampling-MPC expert), and the learning commands every binary has (`demos`, `bc`, `dagger`,
//! `eval`, `reinforce`, `npg`, `dapg`, `ppo`). `--help` lists the flags.
fn main() -> std::process::ExitCode {
    apprentice::cli::exit(apprentice::cli::adroit::main("relocate"))
}

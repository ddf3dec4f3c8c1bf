//! `pendulum`: plan (offline iLQG) and mpc (receding horizon) on models/pendulum.xml.
//! `cargo run --release --bin pendulum -- plan`; `--help` lists the flags.
#[path = "common/learning.rs"]
mod learning;
#[path = "common/planning.rs"]
mod planning;

use apprentice::task::pendulum::Pendulum;

fn main() -> anyhow::Result<()> {
    planning::main(
        "pendulum",
        apprentice::models::path("pendulum"),
        1,
        |model, _condition| Ok(Pendulum::new(model)?),
    )
}

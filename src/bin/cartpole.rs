//! `cartpole`: plan (offline iLQG) and mpc (receding horizon) on models/cartpole.xml.
//! `cargo run --release --bin cartpole -- plan`; `--help` lists the flags.
#[path = "common/learning.rs"]
mod learning;
#[path = "common/planning.rs"]
mod planning;

use apprentice::task::cartpole::Cartpole;

fn main() -> anyhow::Result<()> {
    planning::main(
        "cartpole",
        apprentice::models::path("cartpole"),
        1,
        |model, _condition| Ok(Cartpole::new(model)?),
    )
}

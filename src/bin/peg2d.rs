//! `peg2d`: plan (offline iLQG) and mpc (receding horizon) for peg insertion on
//! models/peg2d.xml; `--condition 0..3` picks the hole offset. `--help` lists the flags.
#[path = "common/learning.rs"]
mod learning;
#[path = "common/planning.rs"]
mod planning;

use anyhow::bail;
use apprentice::task::peg::{Peg, PegKind};

fn main() -> anyhow::Result<()> {
    planning::main(
        "peg2d",
        apprentice::models::path("peg2d"),
        4,
        |model, condition| {
            let conditions = Peg::conditions(PegKind::Planar);
            let Some(offset) = conditions.get(condition) else {
                bail!("--condition must be 0..{}", conditions.len() - 1);
            };
            Ok(Peg::new(PegKind::Planar, model, *offset)?)
        },
    )
}

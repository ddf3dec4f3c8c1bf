//! Tries iLQG on the peg conditions: `cargo run --release --example peg_try -- 2d|3d [iters]`.
use apprentice::control::ilqg::IlqgSettings;
use apprentice::models;
use apprentice::sim::Model;
use apprentice::task::peg::{Peg, PegKind};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let kind = match args.next().as_deref() {
        Some("3d") => PegKind::Arm3d,
        _ => PegKind::Planar,
    };
    let iters: usize = args.next().map_or(Ok(100), |s| s.parse())?;
    let file = if kind == PegKind::Planar { "peg2d" } else { "peg3d" };
    for offset in Peg::conditions(kind) {
        let task = Peg::new(kind, Model::from_xml_path(models::path(file))?, offset)?;
        let mut task = task;
        let start = std::time::Instant::now();
        let plan = apprentice::task::plan(&mut task, IlqgSettings { max_iterations: iters, fd_centered: std::env::var_os("CENTERED").is_some(), ..Default::default() }, 1.0)?;
        println!(
            "{offset:?}: {:?} it {} cost {:.3} success {} {:?} ({:.1} s)",
            plan.outcome.status, plan.stats.len(), plan.outcome.cost, plan.success, plan.measures,
            start.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

//! Plan the pendulum swing-up with iLQG from the library: build the task on the project's
//! model, plan through its stages, print the outcome and the final angle.
//!
//! `cargo run --release --example plan_pendulum`
use apprentice::models;
use apprentice::sim::Model;
use apprentice::task::pendulum::Pendulum;
use apprentice::task::{PlanningTask, plan};

fn main() -> anyhow::Result<()> {
    let model = Model::from_xml_path(models::path("pendulum"))?;
    let mut task = Pendulum::new(model)?;
    let settings = task.ilqg_settings();
    let result = plan(&mut task, settings, 1.0)?;
    println!("status: {:?}", result.outcome.status);
    println!("iterations: {}", result.stats.len());
    println!("final_cost: {:.4}", result.outcome.cost);
    for (name, value) in &result.measures {
        println!("{name}: {value:.4}");
    }
    println!("success: {}", u8::from(result.success));
    anyhow::ensure!(result.success, "the swing-up plan did not reach upright");
    Ok(())
}

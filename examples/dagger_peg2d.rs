//! DAgger on peg2d with a small budget, from the library: plan the four experts (one per hole
//! offset), run 2 DAgger iterations of 4 episodes with the linear-Gaussian teacher on the
//! episode runner, print each iteration's report.
//!
//! `cargo run --release --example dagger_peg2d`
use std::ops::ControlFlow;

use apprentice::control::mpc::MpcSettings;
use apprentice::env::VecEnv;
use apprentice::learn::dagger::{DaggerSettings, dagger};
use apprentice::learn::experts::{ExpertKind, PlannedExperts};
use apprentice::models;
use apprentice::sim::Model;
use apprentice::task::PlanningTask;
use apprentice::task::peg::{Peg, PegKind};

fn main() -> anyhow::Result<()> {
    let task = Peg::new(
        PegKind::Planar,
        Model::from_xml_path(models::path("peg2d"))?,
    )?;
    let experts = PlannedExperts::plan(
        &task,
        task.ilqg_settings(),
        1.0,
        MpcSettings::default(),
        |c, ok| println!("expert for condition {c}: plan success {}", u8::from(ok)),
    )?;
    let settings = DaggerSettings {
        iterations: 2,
        episodes_per_iteration: 4,
        epochs_per_iteration: 10,
        eval_episodes: 8,
        ..DaggerSettings::default()
    };
    let mut envs = VecEnv::new(&task, rayon::current_num_threads())?;
    let make_expert = || experts.policy(ExpertKind::Tvlg);
    let result = dagger(&mut envs, &make_expert, &settings, 0, None, |r, _| {
        println!(
            "iteration {}: beta {:.2}, labels {}, loss {:.4}, success {:.2}",
            r.iteration, r.beta, r.labels, r.train_loss, r.success_rate
        );
        ControlFlow::Continue(())
    })?;
    println!("labels: {}", result.dataset.steps());
    println!(
        "dagger_success_rate: {:.3}",
        result.reports.last().map_or(0.0, |r| r.success_rate)
    );
    Ok(())
}

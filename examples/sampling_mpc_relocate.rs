//! Sampling MPC on ADROIT relocate for a few control steps: the expert (MPC over the
//! predictive-sampling planner) drives one environment; prints the reward and the palm-to-ball
//! distance as it reaches. Needs the ADROIT models (`scripts/fetch-adroit`).
//!
//! `cargo run --release --example sampling_mpc_relocate`
use apprentice::env::{Env, EpisodeStart, Policy, PolicyInput, TaskEnv};
use apprentice::learn::experts::{ExpertSettings, SamplingExpert};
use apprentice::task::Task;
use apprentice::task::adroit::{Adroit, AdroitKind, AdroitSettings};

fn main() -> anyhow::Result<()> {
    let task = Adroit::load(AdroitKind::Relocate, AdroitSettings::default())?;
    let mut expert = SamplingExpert::new(&task, ExpertSettings::for_task(AdroitKind::Relocate))?;
    let mut env = TaskEnv::new(task)?;
    env.reset(7)?;
    let mut state = env.data().state();
    let params = env.task().params();
    expert.begin(&EpisodeStart {
        episode: 0,
        seed: 7,
        condition: 0,
        params: &params,
        state: &state,
    })?;
    let mut action = vec![0.0; env.action_dim()];
    let first = env.observation()[36..39].to_vec();
    for step in 0..30 {
        env.data().save_state(&mut state);
        let obs = env.observation().to_vec();
        expert.act(
            &PolicyInput {
                step,
                obs: &obs,
                state: &state,
            },
            &mut action,
        )?;
        let t = env.step(&action)?;
        if step % 10 == 9 {
            // Observation 30..33 is palm − ball (m).
            let d: f64 = t.obs[30..33].iter().map(|v| v * v).sum::<f64>().sqrt();
            println!(
                "step {}: reward {:.3}, palm to ball {d:.3} m",
                step + 1,
                t.reward
            );
        }
    }
    let d0: f64 = first.iter().map(|v| v * v).sum::<f64>().sqrt();
    let d: f64 = env.observation()[30..33]
        .iter()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt();
    println!("palm_to_ball_start: {d0:.3}");
    println!("palm_to_ball_after_30_steps: {d:.3}");
    Ok(())
}

use apprentice::env::VecEnv;
use apprentice::learn::adroit_expert::{ExpertSettings, SamplingExpert};
use apprentice::task::adroit::{Adroit, AdroitKind, AdroitSettings};
fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let kind = AdroitKind::from_name(&args[1]).unwrap();
    let episodes: usize = args[2].parse()?;
    let settings: ExpertSettings = match args.get(3) {
        Some(p) => toml::from_str(&std::fs::read_to_string(p)?)?,
        None => ExpertSettings::default(),
    };
    if let Ok(seed) = std::env::var("TRACE") {
        return trace(
            kind,
            apprentice::env::episode_seed(0, seed.parse()?),
            settings,
        );
    }
    let task = Adroit::load(kind, AdroitSettings::default())?;
    let mut venv = VecEnv::new(&task, 2)?;
    let t0 = std::time::Instant::now();
    let res = venv.run_episodes(
        0,
        episodes,
        false,
        |_| SamplingExpert::new(&task, settings).unwrap(),
        &|d| eprint!("{d} "),
    );
    let el = t0.elapsed().as_secs_f64();
    let mut succ = 0;
    for r in &res {
        println!(
            "ep {} goal_steps {} return {:.1} success {} err {:?}",
            r.episode, r.goal_steps, r.episode_return, r.success, r.error
        );
        succ += r.success as usize;
    }
    println!(
        "success_rate {:.3} seconds_per_episode {:.2}",
        succ as f64 / episodes as f64,
        el / episodes as f64
    );
    Ok(())
}

#[allow(dead_code)]
pub fn trace(kind: AdroitKind, seed: u64, settings: ExpertSettings) -> anyhow::Result<()> {
    use apprentice::env::{Env, EnvPolicy, TaskEnv};
    use apprentice::task::env_task::EnvTask;
    let task = Adroit::load(kind, AdroitSettings::default())?;
    let mut expert = SamplingExpert::new(&task, settings)?;
    let mut env = TaskEnv::new(task)?;
    env.reset(seed)?;
    expert.begin(0, seed, &env);
    let mut action = vec![0.0; env.action_dim()];
    let mut ret = 0.0;
    while !env.is_done() {
        expert.act(&env, &mut action).map_err(anyhow::Error::msg)?;
        let (reward, step, gs) = {
            let t = env.step(&action)?;
            (t.reward, t.info.step, t.info.goal_steps)
        };
        ret += reward;
        if step % 10 == 0 {
            let d = env.data();
            let palm = d.site_pos(env.task().palm_site())?;
            let line = match kind {
                AdroitKind::Relocate => {
                    let r = env.task().relocate().unwrap();
                    let (b, tg) = (r.ball(d), r.target_pos(d));
                    let dist = |a: [f64; 3], b: [f64; 3]| {
                        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2))
                            .sqrt()
                    };
                    format!(
                        "palm-ball {:.3} ball z {:.3} ball-target {:.3} flex {:.2}",
                        dist(palm, b),
                        b[2],
                        dist(b, tg),
                        action[10]
                    )
                }
                AdroitKind::Door => {
                    let dd = env.task().door().unwrap();
                    let h = dd.handle_pos(d);
                    let dist = ((palm[0] - h[0]).powi(2)
                        + (palm[1] - h[1]).powi(2)
                        + (palm[2] - h[2]).powi(2))
                    .sqrt();
                    format!(
                        "palm-handle {:.3} latch {:.3} hinge {:.3}",
                        dist,
                        d.qpos()[dd.latch_qpos],
                        dd.hinge(d)
                    )
                }
                AdroitKind::Hammer => {
                    let h = env.task().hammer().unwrap();
                    let hp = d.body_xpos(h.object)?;
                    let head = d.site_pos(h.tool)?;
                    let nail = d.site_pos(h.nail)?;
                    format!(
                        "hammer {:.3?} head-nail {:.3?} nail-goal {:.4} touch {:.2}",
                        hp,
                        [head[0] - nail[0], head[1] - nail[1], head[2] - nail[2]],
                        h.nail_to_goal(d),
                        d.sensordata()[h.touch_address]
                    )
                }
                AdroitKind::Pen => {
                    let p = env.task().pen().unwrap();
                    let (dist, c) = p.errors(d);
                    format!("dist {:.3} cos {:.3}", dist, c)
                }
            };
            println!("step {step:3} r {:.2} goal_steps {gs} {line}", reward);
        }
    }
    println!("return {ret:.1} goal_steps {}", env.goal_steps());
    Ok(())
}

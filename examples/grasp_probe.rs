use apprentice::env::{Env, TaskEnv};
use apprentice::task::adroit::{Adroit, AdroitKind, AdroitSettings};
use apprentice::task::env_task::EnvTask;
fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args[1].parse()?;
    let lower: f64 = args[2].parse()?; // palm height above ball center
    let thumb: f64 = args[3].parse()?;
    let task = Adroit::load(AdroitKind::Relocate, AdroitSettings::default())?;
    let m = task.model().clone();
    let map = task.action_map().clone();
    let mut env = TaskEnv::new(task)?;
    env.reset(seed)?;
    let nu = env.action_dim();
    let mut action = vec![0.0; nu];
    let id = |n: &str| m.actuator_id(n).unwrap();
    let flex: Vec<usize> = [
        "A_FFJ2", "A_FFJ1", "A_FFJ0", "A_MFJ2", "A_MFJ1", "A_MFJ0", "A_RFJ2", "A_RFJ1", "A_RFJ0",
        "A_LFJ2", "A_LFJ1", "A_LFJ0",
    ]
    .iter()
    .map(|n| id(n))
    .collect();
    let th: Vec<usize> = ["A_THJ4", "A_THJ3", "A_THJ2", "A_THJ1", "A_THJ0"]
        .iter()
        .map(|n| id(n))
        .collect();
    let mut q_target = [0.0f64; 6];
    for step in 0..200 {
        let d = env.data();
        let palm = d.site_pos(env.task().palm_site())?;
        let r = env.task().relocate().unwrap();
        let (ball, target) = (r.ball(d), r.target_pos(d));
        let qpos = d.qpos();
        // desired palm position
        let (goal, close) = if step < 50 {
            ([ball[0], ball[1], ball[2] + lower + 0.04], false)
        } else if step < 80 {
            ([ball[0], ball[1], ball[2] + lower], step >= 62)
        } else {
            (target, true)
        };
        let e = [goal[0] - palm[0], goal[1] - palm[1], goal[2] - palm[2]];
        // joint-space targets from the current joints plus the error through the known Jacobian
        q_target[0] = (qpos[0] - e[0]).clamp(-0.25, 0.25);
        q_target[2] = (qpos[2] + e[1]).clamp(-0.3, 0.5);
        // z: use ARTy (up) when e_z > 0 beyond range, else ARRx to go down
        let dz = e[2];
        let arty = (qpos[1] + dz).clamp(0.0, 0.2);
        let rem = dz - (arty - qpos[1]);
        q_target[1] = arty;
        q_target[3] = (qpos[3] - rem / 0.5).clamp(-0.75, 0.75);
        for k in 0..6 {
            let ctrl = q_target[k] / 2.5; // steady state 2.5 ctrl
            action[k] = ((ctrl - map.mid[k]) / map.half_range[k]).clamp(-1.0, 1.0);
        }
        for k in 6..nu {
            action[k] = 0.0;
        }
        for &f in &flex {
            action[f] = if close { 0.9 } else { -1.0 };
        }
        for (i, &t) in th.iter().enumerate() {
            action[t] = if close {
                [thumb, 1.0, 0.0, 0.5, -0.5][i]
            } else {
                [thumb, -1.0, 0.0, 0.0, 0.0][i]
            };
        }
        let (rew, gs) = {
            let t = env.step(&action)?;
            (t.reward, t.info.goal_steps)
        };
        if step % 10 == 9 {
            let d = env.data();
            let palm = d.site_pos(env.task().palm_site())?;
            let ball = env.task().relocate().unwrap().ball(d);
            let dist = ((palm[0] - ball[0]).powi(2)
                + (palm[1] - ball[1]).powi(2)
                + (palm[2] - ball[2]).powi(2))
            .sqrt();
            println!(
                "{step:3} palm {:.3?} ball {:.3?} d {dist:.3} r {rew:.2} gs {gs} q {:.2?}",
                palm,
                ball,
                &d.qpos()[..6]
            );
        }
    }
    Ok(())
}

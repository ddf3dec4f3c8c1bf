//! The ADROIT tasks and environments against ../shared/specs/adroit.md: sizes, the action map,
//! the S_grasp anchors, rewards and goals at hand-built states, exact mid-episode restores,
//! thread-count independence of the VecEnv, horizons and termination, and bad input.

use apprentice::env::{
    Env, EnvError, EnvState, EpisodeOptions, FnPolicy, Lockstep, TaskEnv, TeamSettings, VecEnv,
};
use apprentice::seeds::uniform;
use apprentice::task::adroit::{
    Adroit, AdroitKind, AdroitSettings, HorizonMode, RewardKind, rotations,
};
use apprentice::task::{Task, TaskError};

fn task(kind: AdroitKind) -> Adroit {
    Adroit::load(kind, AdroitSettings::default()).unwrap_or_else(|e| panic!("{kind:?}: {e}"))
}

fn env(kind: AdroitKind, settings: AdroitSettings) -> TaskEnv<Adroit> {
    TaskEnv::new(Adroit::load(kind, settings).unwrap()).unwrap()
}

/// Restores `env`'s current state with `edit` applied to its physics and parameters.
fn edited(env: &mut TaskEnv<Adroit>, edit: impl FnOnce(&mut EnvState)) {
    let mut state = env.state();
    edit(&mut state);
    env.set_state(&state).unwrap();
}

#[test]
fn sizes_observations_and_horizons_match_the_spec() {
    for (kind, nq, nu, obs, nsensor) in [
        (AdroitKind::Door, 30, 28, 39, 65),
        (AdroitKind::Hammer, 33, 26, 46, 66),
        (AdroitKind::Pen, 30, 24, 45, 65),
        (AdroitKind::Relocate, 36, 30, 39, 65),
    ] {
        let t = task(kind);
        let s = t.model().sizes();
        assert_eq!(
            (s.nq, s.nv, s.nu, s.nsensor),
            (nq, nq, nu, nsensor),
            "{kind:?}"
        );
        assert_eq!((t.obs_dim(), t.action_dim(), t.frame_skip()), (obs, nu, 5));
        assert_eq!(t.model().timestep(), 0.002);
        let paper = if kind == AdroitKind::Pen { 100 } else { 200 };
        assert_eq!(t.horizon(), paper);
        let gym = Adroit::load(
            kind,
            AdroitSettings {
                horizon: HorizonMode::Gymnasium,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(gym.horizon(), 200);
        let mut e = TaskEnv::new(t).unwrap();
        assert_eq!(e.reset(3).unwrap().len(), obs);
    }
}

#[test]
fn actions_are_clipped_and_mapped_onto_each_ctrlrange() {
    let t = task(AdroitKind::Door);
    let m = t.model();
    let nu = m.nu();
    let mut ctrl = vec![0.0; nu];
    let ranges: Vec<(f64, f64)> = m
        .ctrl_ranges()
        .into_iter()
        .map(|r| r.unwrap_or((-1.0, 1.0)))
        .collect();
    t.action_to_ctrl(&vec![-1.0; nu], &mut ctrl);
    for (c, r) in ctrl.iter().zip(&ranges) {
        assert!((c - r.0).abs() < 1e-12);
    }
    t.action_to_ctrl(&vec![5.0; nu], &mut ctrl); // clipped to +1
    for (c, r) in ctrl.iter().zip(&ranges) {
        assert!((c - r.1).abs() < 1e-12);
    }
    t.action_to_ctrl(&vec![0.5; nu], &mut ctrl);
    for (c, r) in ctrl.iter().zip(&ranges) {
        assert!((c - (r.0 + 0.75 * (r.1 - r.0))).abs() < 1e-12);
    }
    // Spot values from the spec: the wrist WRJ1 range [−0.524, 0.175], THJ4 maps onto ±1,
    // the door's ARRx onto ±0.75.
    let id = |name: &str| m.actuator_id(name).unwrap();
    assert_eq!(ranges[id("A_WRJ1")], (-0.524, 0.175));
    assert_eq!(ranges[id("A_THJ4")], (-1.0, 1.0));
    assert_eq!(ranges[id("A_ARRx")], (-0.75, 0.75));
}

#[test]
fn the_palm_starts_at_the_spec_anchor() {
    for kind in AdroitKind::ALL {
        let t = task(kind);
        let palm_site = t.palm_site();
        let mut e = TaskEnv::new(t).unwrap();
        e.reset(0).unwrap();
        let palm = e.data().site_pos(palm_site).unwrap();
        let expected = if kind == AdroitKind::Pen {
            [0.007, -0.20004, 0.250398]
        } else {
            [-0.00692, -0.19996, 0.150387]
        };
        for k in 0..3 {
            assert!((palm[k] - expected[k]).abs() < 6e-6, "{kind:?}: {palm:?}");
        }
    }
}

#[test]
fn door_reward_and_goal_at_a_hand_built_state() {
    let mut e = env(AdroitKind::Door, AdroitSettings::default());
    e.reset(1).unwrap();
    let hinge = e.task().door().unwrap().hinge_qpos;
    edited(&mut e, |s| s.physics.qpos[hinge] = 1.4);
    let door = e.task().door().unwrap();
    let palm = e.data().site_pos(e.task().palm_site()).unwrap();
    let handle = door.handle_pos(e.data());
    let d = ((palm[0] - handle[0]).powi(2)
        + (palm[1] - handle[1]).powi(2)
        + (palm[2] - handle[2]).powi(2))
    .sqrt();
    // −0.1·d − 0.1·(1.4 − 1.57)² + 2 + 8 + 10 (velocities are zero).
    let (reward, goal) = e.task().dense(e.data());
    assert!((reward - (-0.1 * d - 0.1 * 0.17f64.powi(2) + 20.0)).abs() < 1e-12);
    assert!(goal);
    // The open flag and the observed angles.
    let obs = e.observation();
    assert_eq!((obs[28], obs[38]), (1.4, 1.0));
    // Below the goal: 1.3 rad earns the first two bonuses only (the handle swings with the
    // door, so d changes a little).
    edited(&mut e, |s| s.physics.qpos[hinge] = 1.3);
    let (reward, goal) = e.task().dense(e.data());
    assert!(!goal);
    assert!((reward - (-0.1 * d - 0.1 * 0.27f64.powi(2) + 10.0)).abs() < 0.05);
}

#[test]
fn hammer_nail_goal_follows_the_nail_slide() {
    let mut e = env(AdroitKind::Hammer, AdroitSettings::default());
    e.reset(2).unwrap();
    let h = e.task().hammer().unwrap().clone();
    assert!((h.nail_to_goal(e.data()) - 0.091).abs() < 1e-9);
    let nail_qpos = 26;
    for (slide, g, bonus, goal) in [(0.085, 0.006, 100.0, true), (0.075, 0.016, 25.0, false)] {
        edited(&mut e, |s| s.physics.qpos[nail_qpos] = slide);
        assert!((h.nail_to_goal(e.data()) - g).abs() < 1e-9);
        let data = e.data();
        let palm = data.site_pos(e.task().palm_site()).unwrap();
        let hammer = data.body_xpos(h.object).unwrap();
        let head = data.site_pos(h.tool).unwrap();
        let nail = data.site_pos(h.nail).unwrap();
        let dist = |a: [f64; 3], b: [f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        // The hammer rests on the table (z = 0.035): no lift bonus; velocities are zero.
        let expected = -0.1 * dist(palm, hammer) - dist(head, nail) - 10.0 * g + bonus;
        let (reward, got_goal) = e.task().dense(data);
        assert!((reward - expected).abs() < 1e-9, "{reward} vs {expected}");
        assert_eq!(got_goal, goal);
    }
    assert_eq!(e.observation().len(), 46);
    assert_eq!(e.observation()[26], 0.075);
}

#[test]
fn relocate_reward_with_the_ball_at_the_target() {
    let mut e = env(AdroitKind::Relocate, AdroitSettings::default());
    e.reset(4).unwrap();
    let params = e.task().params();
    let (ball, target) = (
        [params[0], params[1], params[2]],
        [params[3], params[4], params[5]],
    );
    // The ball's slide joints carry it from its body position to the target.
    edited(&mut e, |s| {
        for k in 0..3 {
            s.physics.qpos[30 + k] = target[k] - ball[k];
        }
    });
    let palm = [-0.00692, -0.19996, 0.150387];
    let palm_to_target = ((palm[0] - target[0]).powi(2)
        + (palm[1] - target[1]).powi(2)
        + (palm[2] - target[2]).powi(2))
    .sqrt();
    // −0.1·‖palm − ball‖ + 1 − 0.5·‖palm − target‖ − 0.5·0 + 10 + 20, with ball = target.
    let (reward, goal) = e.task().dense(e.data());
    assert!(
        (reward - (31.0 - 0.6 * palm_to_target)).abs() < 1e-4,
        "{reward}"
    );
    assert!(goal);
    // Observation: ball − target is zero.
    for v in &e.observation()[36..39] {
        assert!(v.abs() < 1e-12);
    }
    // On the table (slides zero) the ball is not lifted: only the first term.
    edited(&mut e, |s| s.physics.qpos[30..33].fill(0.0));
    let (reward, goal) = e.task().dense(e.data());
    let palm_to_ball =
        ((palm[0] - ball[0]).powi(2) + (palm[1] - ball[1]).powi(2) + (palm[2] - ball[2]).powi(2))
            .sqrt();
    assert!((reward + 0.1 * palm_to_ball).abs() < 1e-5);
    assert!(!goal);
}

#[test]
fn pen_reward_when_aligned_with_its_target_and_when_dropped() {
    let mut e = env(AdroitKind::Pen, AdroitSettings::default());
    e.reset(5).unwrap();
    // Unrotated, the target points up (z); a quarter turn about y lays it along x like the pen.
    let half = std::f64::consts::FRAC_PI_4;
    let along_x = [half.cos(), 0.0, half.sin(), 0.0];
    edited(&mut e, |s| s.params = along_x.to_vec());
    let pen = e.task().pen().unwrap().clone();
    let (dist, c) = pen.errors(e.data());
    assert!(dist < 1e-3, "the pen starts at eps_ball: {dist}");
    assert!(c > 0.999, "{c}");
    let (reward, goal) = e.task().dense(e.data());
    assert!((reward - (-dist + c + 60.0)).abs() < 1e-12);
    assert!(goal);
    // Rotated by the reset's largest roll and pitch the target is far off: no bonus.
    let far = rotations::euler_to_quat([1.0, 1.0, 0.0]);
    edited(&mut e, |s| s.params = far.to_vec());
    let (_, c) = pen.errors(e.data());
    assert!(c < 0.9);
    // Dropped: the pen body is turned 90° about y, so its first slide (OBJTx) moves it along
    // world −z; 0.2 m takes it below 0.075 m.
    edited(&mut e, |s| s.physics.qpos[24] = 0.2);
    assert!(pen.dropped(e.data()));
    let (reward, _) = e.task().dense(e.data());
    let (dist, c) = pen.errors(e.data());
    assert!((reward - (-dist + c - 5.0)).abs() < 1e-12);
}

#[test]
fn sparse_rewards_are_ten_on_goal_steps_and_minus_a_tenth_otherwise() {
    let sparse = AdroitSettings {
        reward: RewardKind::Sparse,
        ..Default::default()
    };
    let mut e = env(AdroitKind::Door, sparse);
    e.reset(0).unwrap();
    let hinge = e.task().door().unwrap().hinge_qpos;
    let zero = vec![0.0; e.action_dim()];
    assert_eq!(e.step(&zero).unwrap().reward, -0.1);
    edited(&mut e, |s| {
        s.physics.qpos[hinge] = 1.5;
        s.physics.qvel.fill(0.0);
    });
    let t = e.step(&zero).unwrap();
    assert_eq!(t.reward, 10.0);
    assert!(t.info.success);
    assert_eq!(t.info.goal_steps, 1);
}

#[test]
fn episode_success_needs_more_than_25_goal_steps() {
    let mut e = env(AdroitKind::Door, AdroitSettings::default());
    e.reset(0).unwrap();
    let hinge = e.task().door().unwrap().hinge_qpos;
    let zero = vec![0.0; e.action_dim()];
    let mut last = None;
    for k in 0..26 {
        // Hold the door open by restoring the hinge before each step.
        edited(&mut e, |s| {
            s.physics.qpos[hinge] = 1.5;
            s.physics.qvel.fill(0.0);
        });
        let t = e.step(&zero).unwrap();
        assert!(t.info.success);
        assert_eq!(
            t.info.episode_success,
            k == 25,
            "after {} goal steps",
            k + 1
        );
        last = Some(t.info);
    }
    assert_eq!(last.unwrap().goal_steps, 26);
}

#[test]
fn reset_parameters_follow_the_reset_distributions() {
    for kind in AdroitKind::ALL {
        let mut e = env(kind, AdroitSettings::default());
        let mut seen = Vec::new();
        for seed in 0..20 {
            e.reset(seed).unwrap();
            let p = e.task().params();
            match kind {
                AdroitKind::Door => {
                    assert!((-0.3..-0.2).contains(&p[0]) && (0.25..0.35).contains(&p[1]));
                    assert!((0.252..0.35).contains(&p[2]));
                }
                AdroitKind::Hammer => {
                    assert_eq!((p[0], p[1]), (0.05, 0.0));
                    assert!((0.1..0.25).contains(&p[2]));
                }
                AdroitKind::Pen => {
                    let euler = rotations::quat_to_euler([p[0], p[1], p[2], p[3]]);
                    assert!(euler[0].abs() < 1.0 && euler[1].abs() < 1.0);
                    assert!(euler[2].abs() < 1e-12);
                }
                AdroitKind::Relocate => {
                    assert!((-0.15..0.15).contains(&p[0]) && (-0.15..0.3).contains(&p[1]));
                    assert!((-0.2..0.2).contains(&p[3]) && (-0.2..0.2).contains(&p[4]));
                    assert!((0.15..0.35).contains(&p[5]));
                }
            }
            // Hand joints start at zero.
            assert!(e.data().qpos().iter().all(|&q| q == 0.0));
            seen.push(p);
        }
        e.reset(7).unwrap();
        assert_eq!(e.task().params(), seen[7], "same seed, same episode");
        assert_ne!(seen[0], seen[1]);
    }
}

/// A deterministic exploratory action: noise hashed from the episode seed and the step.
fn noise_action(seed: u64, step: usize, action: &mut [f64]) {
    for (k, a) in action.iter_mut().enumerate() {
        *a = 0.8 * uniform(seed, step as u64, k as u64, 0);
    }
}

/// Relocate: reach down to the ball and close the fingers around it.
fn scripted_grasp(step: usize, obs: &[f64], action: &mut [f64]) {
    action.fill(0.0);
    // Arm slides toward the ball: obs[30..33] = palm − ball; steady state q ≈ 2.5·ctrl.
    let (dx, dy, dz) = (obs[30], obs[31], obs[32]);
    action[0] = (obs[0] - dx).clamp(-0.25, 0.25) / 0.25 / 2.5;
    action[1] = ((obs[1] - dy) / 0.1 - 1.0).clamp(-1.0, 1.0) / 2.5;
    action[2] = ((obs[2] - dz - 0.05) / 0.4 - 0.25).clamp(-1.0, 1.0) / 2.5;
    if step > 40 {
        for a in &mut action[8..30] {
            *a = 0.8;
        }
    }
}

#[test]
fn a_state_saved_mid_episode_replays_the_next_50_steps_bit_for_bit() {
    let mut e = env(AdroitKind::Relocate, AdroitSettings::default());
    e.reset(11).unwrap();
    let mut action = vec![0.0; e.action_dim()];
    for step in 0..70 {
        scripted_grasp(step, e.observation(), &mut action);
        e.step(&action).unwrap();
    }
    assert!(
        e.data().ncon() > 0,
        "the hand touches something mid-episode"
    );
    let saved = e.state();
    let obs_at_save = e.observation().to_vec();
    let ball_before = e.task().relocate().unwrap().ball(e.data());
    let mut reference = Vec::new();
    for step in 70..120 {
        scripted_grasp(step, e.observation(), &mut action);
        let t = e.step(&action).unwrap();
        reference.push((t.obs.to_vec(), t.reward, t.info));
    }
    // Restore into a fresh environment that ran another episode first.
    let mut other = env(AdroitKind::Relocate, AdroitSettings::default());
    other.reset(99).unwrap();
    other.set_state(&saved).unwrap();
    assert_eq!(other.steps_taken(), 70);
    let ball_after = other.task().relocate().unwrap().ball(other.data());
    for k in 0..3 {
        // The ball is where it was (no double-counted joint translation; the kinematics of a
        // restore are fresh, the saved ones one substep stale, hence the tolerance).
        assert!((ball_after[k] - ball_before[k]).abs() < 5e-3);
    }
    for (i, step) in (70..120).enumerate() {
        // The same actions as the original path (the observation right after a restore has
        // fresh kinematics, the saved one was one substep stale).
        let obs = if i == 0 {
            &obs_at_save
        } else {
            &reference[i - 1].0
        };
        scripted_grasp(step, obs, &mut action);
        let t = other.step(&action).unwrap();
        assert_eq!(t.obs, &reference[i].0[..], "step {step}");
        assert_eq!(t.reward.to_bits(), reference[i].1.to_bits());
        assert_eq!(t.info, reference[i].2);
    }
}

#[test]
fn vec_env_results_do_not_depend_on_the_thread_count() {
    let t = task(AdroitKind::Hammer);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut vec_env = VecEnv::new(&t, threads).unwrap();
            vec_env
                .run_episodes(
                    5,
                    EpisodeOptions::new(5).recorded(),
                    |_| {
                        Ok(FnPolicy::new(|seed, step, _obs: &[f64], a: &mut [f64]| {
                            noise_action(seed, step, a)
                        }))
                    },
                    &|_| {},
                )
                .unwrap()
        })
    };
    let one = run(1);
    let two = run(2);
    assert_eq!(one.len(), 5);
    for (a, b) in one.iter().zip(&two) {
        assert_eq!(a.seed, b.seed);
        assert_eq!(a.episode_return.to_bits(), b.episode_return.to_bits());
        assert_eq!(a.record, b.record);
        assert_eq!(a.initial_state, b.initial_state);
        assert!(a.error.is_none());
        assert_eq!(a.steps, 200);
    }
    assert_ne!(one[0].initial_state.params, one[1].initial_state.params);
    // The batched interface gives the same first steps as the episode runner.
    // The same steps through the batched interface, on one thread and on two.
    for threads in [1, 2] {
        let settings = TeamSettings {
            threads,
            ..TeamSettings::default()
        };
        let mut lockstep = Lockstep::new(&t, 2, settings).unwrap();
        assert_eq!(lockstep.threads(), threads);
        let seeds = [one[0].seed, one[1].seed];
        let mut obs = vec![0.0; 2 * 46];
        lockstep.reset_all(&seeds, &mut obs).unwrap();
        let mut actions = vec![0.0; 2 * 26];
        for step in 0..5 {
            for (k, row) in actions.chunks_mut(26).enumerate() {
                noise_action(seeds[k], step, row);
            }
            let steps = lockstep.step_all(&actions, &mut obs).unwrap();
            for k in 0..2 {
                let record = one[k].record.as_ref().unwrap();
                assert_eq!(
                    steps[k].0, record.rewards[step],
                    "threads {threads} step {step}"
                );
                assert_eq!(steps[k].3.step, step + 1);
                assert_eq!(
                    &obs[k * 46..(k + 1) * 46],
                    &record.observations[(step + 1) * 46..(step + 2) * 46]
                );
            }
        }
    }
}

#[test]
fn a_recorded_initial_state_restores_the_episode_start() {
    let t = task(AdroitKind::Relocate);
    let mut vec_env = VecEnv::new(&t, 1).unwrap();
    let runs = vec_env
        .run_episodes(
            3,
            EpisodeOptions::new(1).recorded(),
            |_| {
                Ok(FnPolicy::new(|seed, step, _obs: &[f64], a: &mut [f64]| {
                    noise_action(seed, step, a)
                }))
            },
            &|_| {},
        )
        .unwrap();
    let record = runs[0].record.as_ref().unwrap();
    let flat = runs[0].initial_state.to_flat();
    let restored =
        EnvState::from_flat(t.model(), AdroitKind::Relocate.params_len(), &flat).unwrap();
    let mut e = env(AdroitKind::Relocate, AdroitSettings::default());
    e.reset(12345).unwrap(); // another episode first
    e.set_state(&restored).unwrap();
    assert_eq!(e.task().params(), runs[0].initial_state.params);
    assert_eq!(e.observation(), &record.observations[..39]);
    assert!(EnvState::from_flat(t.model(), 6, &flat[1..]).is_err());
}

#[test]
fn paper_pen_ends_when_dropped_gymnasium_pen_does_not() {
    for (horizon, ends) in [(HorizonMode::Paper, true), (HorizonMode::Gymnasium, false)] {
        let mut e = env(
            AdroitKind::Pen,
            AdroitSettings {
                horizon,
                ..Default::default()
            },
        );
        e.reset(0).unwrap();
        // Drop the pen from the palm: below the drop height (OBJTx is world −z) and beside the
        // hand (OBJTz is world x).
        edited(&mut e, |s| {
            s.physics.qpos[24] = 0.3;
            s.physics.qpos[26] = -0.2;
        });
        let zero = vec![0.0; e.action_dim()];
        let t = e.step(&zero).unwrap();
        assert_eq!(t.terminated, ends, "{horizon:?}");
        assert_eq!(e.is_done(), ends);
        if ends {
            assert!(matches!(e.step(&zero), Err(EnvError::NeedsReset)));
        }
    }
}

#[test]
fn bad_input_is_a_clear_error() {
    let mut e = env(AdroitKind::Door, AdroitSettings::default());
    let zero = vec![0.0; e.action_dim()];
    assert!(matches!(e.step(&zero), Err(EnvError::NeedsReset)));
    e.reset(0).unwrap();
    assert!(matches!(
        e.step(&[0.0; 3]),
        Err(EnvError::ActionDimension {
            expected: 28,
            got: 3
        })
    ));
    let mut nan = zero.clone();
    nan[4] = f64::NAN;
    assert!(matches!(
        e.step(&nan),
        Err(EnvError::NonFiniteAction { index: 4, .. })
    ));
    // A state of another task.
    let mut relocate = env(AdroitKind::Relocate, AdroitSettings::default());
    relocate.reset(0).unwrap();
    assert!(matches!(
        e.set_state(&relocate.state()),
        Err(EnvError::StateMismatch(_))
    ));
    // A NaN state changes nothing.
    let before = e.state();
    let mut bad = before.clone();
    bad.physics.qvel[0] = f64::NAN;
    assert!(e.set_state(&bad).is_err());
    assert_eq!(e.state(), before);
    // The door model is not a relocate model.
    let door_model = task(AdroitKind::Door).model().clone();
    let err = Adroit::new(AdroitKind::Relocate, door_model, AdroitSettings::default()).unwrap_err();
    assert!(
        matches!(err, TaskError::ModelDimension { what: "nq", .. }),
        "{err}"
    );
    assert!(err.to_string().contains("relocate"));
}

/// The hammer's planning cost: the drive direction and the face normal at the reset state
/// (worked out from the board's and the hammer's quaternions in the XML), and the progress
/// residual's bonus for lining the head up behind the nail.
#[test]
fn hammer_planning_cost_pays_for_lining_the_head_up_behind_the_nail() {
    use apprentice::control::cost::Residual;
    use apprentice::task::adroit::cost::{AdroitResidual, CostWeights};
    let mut e = env(AdroitKind::Hammer, AdroitSettings::default());
    e.reset(3).unwrap();
    let h = e.task().hammer().unwrap().clone();
    // Board quat (0.583833, 0.583368, −0.399421, −0.399104): the nail's +z axis is
    // (−0.93204, −0.36236, 0.00029), so it is driven along (0.93204, 0.36236, −0.00029).
    let drive = h.drive_direction(e.data());
    for (got, want) in drive.iter().zip([0.932039, 0.362358, -0.000290]) {
        assert!((got - want).abs() < 1e-5, "{drive:?}");
    }
    // Hammer quat (0.707388, 0.706825, 0, 0) ≈ 90° about x: local −z is world +y.
    let face = h.face_normal(e.data());
    assert!(
        (face[1] - 1.0).abs() < 1e-5 && face[0].abs() < 1e-5,
        "{face:?}"
    );

    let residual =
        AdroitResidual::new(e.task(), CostWeights::for_task(AdroitKind::Hammer)).unwrap();
    let mut out = vec![0.0; residual.dim()];
    let progress = 3 + 14 + 3 + 1;
    residual.eval(e.task().model(), e.data(), &mut out);
    // Not lined up: 10·g (g = 0.091) plus the 0.2 constant; the hammer on the table adds the
    // 0.1 constant to its height error (0.1 − z).
    assert!(
        (out[progress] - (0.91 + 0.2)).abs() < 1e-9,
        "{}",
        out[progress]
    );
    let z = e.data().body_xpos(h.object).unwrap()[2];
    assert!((out[progress - 1] - (0.1 - z + 0.1)).abs() < 1e-9);

    // Translate the hammer (its three slides) so that the head sits 2 cm behind the nail head
    // on the nail's axis: the per-slide displacement of the head is measured, then inverted.
    let head0 = e.data().site_pos(h.tool).unwrap();
    let nail = e.data().site_pos(h.nail).unwrap();
    let mut columns = [[0.0; 3]; 3];
    for (j, column) in columns.iter_mut().enumerate() {
        edited(&mut e, |s| s.physics.qpos[27 + j] += 1.0);
        let head = e.data().site_pos(h.tool).unwrap();
        *column = std::array::from_fn(|i| head[i] - head0[i]);
        edited(&mut e, |s| s.physics.qpos[27 + j] -= 1.0);
    }
    let aim: [f64; 3] = std::array::from_fn(|i| nail[i] - 0.02 * drive[i] - head0[i]);
    // The columns are orthonormal (pure translations along rotated axes): invert by transpose.
    let slides: [f64; 3] =
        std::array::from_fn(|j| (0..3).map(|i| columns[j][i] * aim[i]).sum::<f64>());
    edited(&mut e, |s| {
        for (j, v) in slides.iter().enumerate() {
            s.physics.qpos[27 + j] += v;
        }
    });
    let head = e.data().site_pos(h.tool).unwrap();
    for i in 0..3 {
        assert!(
            (head[i] - (nail[i] - 0.02 * drive[i])).abs() < 1e-9,
            "{head:?}"
        );
    }
    residual.eval(e.task().model(), e.data(), &mut out);
    // Lined up: the constant is gone and the goal residual is head → the nail's goal site,
    // 0.02 + 0.091 along the axis.
    assert!((out[progress] - 0.91).abs() < 1e-9, "{}", out[progress]);
    let goal = &out[17..20];
    let goal_norm = goal.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!((goal_norm - 0.111).abs() < 1e-6, "{goal_norm}");
}

/// The arm-speed residual holds the velocities of the task's `AR*` joints (relocate six,
/// hammer two) and zeros after them; the cost term it feeds is off by default.
#[test]
fn arm_speed_residual_reads_the_arm_joint_velocities() {
    use apprentice::control::cost::Residual;
    use apprentice::task::adroit::cost::{AdroitResidual, CostWeights};
    assert_eq!(CostWeights::default().arm_speed, 0.0);
    let slot = 3 + 14 + 3 + 3;
    for (kind, joints) in [(AdroitKind::Relocate, 6), (AdroitKind::Hammer, 2)] {
        let mut e = env(kind, AdroitSettings::default());
        e.reset(1).unwrap();
        let weights = CostWeights {
            arm_speed: 1.0,
            ..CostWeights::for_task(kind)
        };
        let residual = AdroitResidual::new(e.task(), weights).unwrap();
        let term = residual
            .terms()
            .into_iter()
            .position(|t| t.name == "arm_speed")
            .unwrap();
        assert_eq!(term, 6, "{kind:?}: the seventh term");
        edited(&mut e, |s| {
            for (j, v) in s.physics.qvel.iter_mut().enumerate() {
                *v = 0.1 * (j + 1) as f64;
            }
        });
        let mut out = vec![f64::NAN; residual.dim()];
        residual.eval(e.task().model(), e.data(), &mut out);
        let speed = &out[slot..slot + 6];
        for (j, v) in speed.iter().enumerate() {
            let want = if j < joints {
                0.1 * (j + 1) as f64
            } else {
                0.0
            };
            assert!((v - want).abs() < 1e-12, "{kind:?}: {speed:?}");
        }
        assert!(out.iter().all(|v| v.is_finite()), "{kind:?}");
    }
}

/// `velocities` appends qvel to the observation and leaves its first part unchanged.
#[test]
fn the_velocities_option_appends_qvel_to_the_observation() {
    for kind in AdroitKind::ALL {
        let mut plain = env(kind, AdroitSettings::default());
        let mut with = env(
            kind,
            AdroitSettings {
                velocities: true,
                ..Default::default()
            },
        );
        let base = kind.dims().2;
        let nv = plain.task().model().nv();
        assert_eq!(with.obs_dim(), base + nv, "{kind:?}");
        plain.reset(5).unwrap();
        with.reset(5).unwrap();
        let action = vec![0.5; plain.action_dim()];
        for _ in 0..3 {
            plain.step(&action).unwrap();
            with.step(&action).unwrap();
        }
        let obs = with.observation().to_vec();
        assert_eq!(&obs[..base], plain.observation(), "{kind:?}");
        assert_eq!(&obs[base..], with.data().qvel(), "{kind:?}");
        assert!(obs[base..].iter().any(|v| *v != 0.0), "{kind:?}: moving");
    }
}

/// `[expert] action_smoothing` ρ: fed the same states with the same planner seed, the
/// smoothed expert's action is ρ × its previous action + (1 − ρ) × the plain expert's (the
/// planner's warm start is its own plan, not the executed action), the first step of an
/// episode the plain action itself; a ρ outside [0, 0.99] is refused by name.
#[test]
fn the_experts_action_smoothing_filters_the_planned_action() {
    use apprentice::env::{EpisodeStart, Policy, PolicyInput};
    use apprentice::learn::experts::{ExpertSettings, SamplingExpert};
    use apprentice::settings::Validate;

    let t = task(AdroitKind::Pen);
    let mut plain_settings = ExpertSettings::for_task(AdroitKind::Pen);
    plain_settings.sampling.samples = 4;
    plain_settings.sampling.horizon = 5;
    let rho = 0.6;
    let smoothed_settings = ExpertSettings {
        action_smoothing: rho,
        ..plain_settings
    };
    let mut plain = SamplingExpert::new(&t, plain_settings).unwrap();
    let mut smoothed = SamplingExpert::new(&t, smoothed_settings).unwrap();
    let mut e = TaskEnv::new(t).unwrap();
    e.reset(3).unwrap();
    let params = e.task().params();
    let mut state = e.data().state();
    for expert in [&mut plain, &mut smoothed] {
        expert
            .begin(&EpisodeStart {
                episode: 0,
                seed: 3,
                condition: 0,
                params: &params,
                state: &state,
            })
            .unwrap();
    }
    let n = e.action_dim();
    let (mut a, mut s, mut previous) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut moved = false;
    for step in 0..6 {
        e.data().save_state(&mut state);
        let obs = e.observation().to_vec();
        let input = PolicyInput {
            step,
            obs: &obs,
            state: &state,
        };
        plain.act(&input, &mut a).unwrap();
        smoothed.act(&input, &mut s).unwrap();
        for i in 0..n {
            let expected = if step == 0 {
                a[i]
            } else {
                rho * previous[i] + (1.0 - rho) * a[i]
            };
            assert!(
                (s[i] - expected).abs() < 1e-9,
                "step {step}, actuator {i}: {} against {expected}",
                s[i]
            );
            moved |= step > 0 && (s[i] - a[i]).abs() > 1e-6;
        }
        previous.copy_from_slice(&s);
        e.step(&a).unwrap();
    }
    assert!(moved, "the filter changed some action");
    for bad in [-0.1, 1.0, f64::NAN] {
        let settings = ExpertSettings {
            action_smoothing: bad,
            ..plain_settings
        };
        let err = settings.validate().unwrap_err().to_string();
        assert!(err.contains("action_smoothing"), "{bad}: {err}");
    }
}

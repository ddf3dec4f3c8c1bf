//! Policy gradients: the advantage estimators against hand computations, the gradient
//! estimators against the analytic gradient of a Gaussian bandit, the NPG step's KL, DAPG's
//! reduction to NPG, PPO's clipping, and resuming.
mod common;

use std::ops::ControlFlow;

use apprentice::env::VecEnv;
use apprentice::learn::pg::{
    self, Algorithm, BaselineKind, Batch, Demos, PgSettings, parallel, ppo,
};
use apprentice::nn::{Activation, GaussianPolicy, PolicyWorkspace};
use apprentice::task::PlanningTask;
use apprentice::task::pendulum::Pendulum;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn gae_and_returns_match_a_hand_computation() {
    let (r, v) = ([1.0, 2.0, 3.0], [0.5, 1.0, 1.5]);
    let (g, l) = (0.9, 0.8);
    // Returns: G2 = 3, G1 = 2 + 0.9·3 = 4.7, G0 = 1 + 0.9·4.7 = 5.23.
    let ret = pg::discounted_returns(&r, g);
    for (a, b) in ret.iter().zip([5.23, 4.7, 3.0]) {
        assert!((a - b).abs() < 1e-12, "{ret:?}");
    }
    // Terminated: δ2 = 3 − 1.5 = 1.5, δ1 = 2 + 0.9·1.5 − 1 = 2.35, δ0 = 1 + 0.9·1 − 0.5 = 1.4;
    // A2 = 1.5, A1 = 2.35 + 0.72·1.5 = 3.43, A0 = 1.4 + 0.72·3.43 = 3.8696.
    let a = pg::gae(&r, &v, g, l, true);
    for (x, y) in a.iter().zip([3.8696, 3.43, 1.5]) {
        assert!((x - y).abs() < 1e-12, "{a:?}");
    }
    // Truncated: the last value is repeated after the end: δ2 = 3 + 0.9·1.5 − 1.5 = 2.85.
    let a = pg::gae(&r, &v, g, l, false);
    let a1 = 2.35 + 0.72 * 2.85;
    for (x, y) in a.iter().zip([1.4 + 0.72 * a1, a1, 2.85]) {
        assert!((x - y).abs() < 1e-12, "{a:?}");
    }
    // λ = 1 with a zero baseline is the return; λ = 0 is the one-step TD error.
    let a = pg::gae(&r, &[0.0; 3], g, 1.0, true);
    assert!(a.iter().zip(&ret).all(|(x, y)| (x - y).abs() < 1e-12));
    let a = pg::gae(&r, &v, g, 0.0, true);
    for (x, y) in a.iter().zip([1.4, 2.35, 1.5]) {
        assert!((x - y).abs() < 1e-12);
    }
    let mut s = vec![1.0, 2.0, 3.0, 4.0];
    pg::standardize(&mut s);
    let mean: f64 = s.iter().sum::<f64>() / 4.0;
    let var: f64 = s.iter().map(|x| x * x).sum::<f64>() / 4.0;
    assert!(mean.abs() < 1e-12 && (var - 1.0).abs() < 1e-5);
}

/// A one-step Gaussian bandit: the observation is constant, the reward
/// `10 − (a − 2)²`; `J(θ) = 10 − (μ − 2)² − σ²`.
fn bandit_policy() -> GaussianPolicy<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut p = GaussianPolicy::new(1, 1, &[4], Activation::Tanh, -0.5, &mut rng).unwrap();
    // Move the mean off the optimum (the last layer starts near zero).
    let n = p.mlp().num_params();
    p.params[n - 1] = 0.5;
    p
}

/// ∂μ/∂θ of the bandit policy (one observation): the score of an action with
/// (a − μ)/σ² = 1, i.e. a = μ + σ², has the network part ∂μ/∂θ.
fn mean_jacobian(p: &GaussianPolicy<f32>, obs: &[f32]) -> (f64, Vec<f64>) {
    let mut ws = PolicyWorkspace::default();
    let mu = p.mean_normalized(obs, 1, &mut ws)[0] as f64;
    let sigma2 = (2.0 * p.log_std()[0] as f64).exp();
    let a = [(mu + sigma2) as f32];
    let mut grad = vec![0.0f32; p.num_params()];
    p.weighted_log_prob_grad(obs, &a, &[1.0], 1, 1.0, &mut ws, &mut grad);
    (mu, grad.iter().map(|g| *g as f64).collect())
}

#[test]
fn every_estimator_is_unbiased_on_a_gaussian_bandit_and_the_baselines_lower_its_variance() {
    let p = bandit_policy();
    let obs = [0.3f32];
    let (mu, dmu) = mean_jacobian(&p, &obs);
    let n_net = p.mlp().num_params();
    let sigma = (p.log_std()[0] as f64).exp();
    // Analytic: ∂J/∂θ_net = −2(μ − 2) ∂μ/∂θ, ∂J/∂log σ = −2σ².
    let mut analytic: Vec<f64> = dmu[..n_net].iter().map(|d| -2.0 * (mu - 2.0) * d).collect();
    analytic.push(-2.0 * sigma * sigma);
    let n = 4000;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut ws = PolicyWorkspace::default();
    let mut batch = Batch {
        obs_dim: 1,
        act_dim: 1,
        ..Default::default()
    };
    for i in 0..n {
        let mut a = [0.0];
        p.sample(&[0.3], &mut rng, &mut a, &mut ws).unwrap();
        batch.observations.push(0.3);
        batch.obs_normalized.push(0.3);
        batch.actions.push(a[0] as f32);
        batch.rewards.push(10.0 - (a[0] - 2.0).powi(2));
        batch.steps.push(0);
        batch.episodes.push(i..i + 1);
        batch.terminated.push(true);
    }
    let mut variances = Vec::new();
    for kind in [
        BaselineKind::None,
        BaselineKind::Constant,
        BaselineKind::TimeVarying,
    ] {
        let settings = PgSettings {
            baseline: kind,
            standardize: false,
            gamma: 1.0,
            ..Default::default()
        };
        let adv = pg::advantages(&batch, &settings, None).unwrap().advantages;
        // Per-sample gradient contributions: their mean is the estimate, their spread its
        // standard error.
        let per: Vec<Vec<f32>> = (0..n)
            .map(|i| {
                let mut g = vec![0.0f32; p.num_params()];
                p.weighted_log_prob_grad(
                    &obs,
                    &batch.actions[i..i + 1],
                    &adv[i..i + 1],
                    1,
                    1.0,
                    &mut ws,
                    &mut g,
                );
                g
            })
            .collect();
        let (estimate, _) = parallel::score_gradient(
            &p,
            &batch.obs_normalized,
            &batch.actions,
            &adv,
            1.0 / n as f64,
        );
        let mut total_var = 0.0;
        for j in 0..p.num_params() {
            let mean = per.iter().map(|g| g[j] as f64).sum::<f64>() / n as f64;
            let var = per
                .iter()
                .map(|g| (g[j] as f64 - mean).powi(2))
                .sum::<f64>()
                / (n - 1) as f64;
            total_var += var;
            let se = (var / n as f64).sqrt();
            assert!(
                (mean - estimate[j] as f64).abs() < 1e-3 * (1.0 + mean.abs()),
                "{kind:?}: the batch sum and the per-sample mean agree"
            );
            assert!(
                (mean - analytic[j]).abs() < 3.0 * se + 1e-6,
                "{kind:?} parameter {j}: estimate {mean} analytic {} (se {se})",
                analytic[j]
            );
        }
        variances.push(total_var);
    }
    // The rewards sit near 10: without a baseline the variance is far larger.
    assert!(
        variances[1] < 0.5 * variances[0] && variances[2] < 0.5 * variances[0],
        "{variances:?}"
    );
}

fn random_batch(p: &GaussianPolicy<f32>, rows: usize, seed: u64) -> (Vec<f32>, Vec<f32>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut ws = PolicyWorkspace::default();
    let od = p.obs_dim();
    let mut obs = Vec::new();
    let mut act = Vec::new();
    let mut adv = Vec::new();
    for i in 0..rows {
        let o: Vec<f64> = (0..od)
            .map(|j| apprentice::seeds::uniform(seed, i as u64, j as u64, 0))
            .collect();
        let mut a = vec![0.0; p.act_dim()];
        p.sample(&o, &mut rng, &mut a, &mut ws).unwrap();
        obs.extend(o.iter().map(|v| *v as f32));
        act.extend(a.iter().map(|v| *v as f32));
        adv.push(a[0] - 0.5 * o[0]);
    }
    pg::standardize(&mut adv);
    (obs, act, adv)
}

#[test]
fn an_npg_step_realizes_the_kl_it_aims_at() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut p =
        GaussianPolicy::<f32>::new(3, 2, &[8, 8], Activation::Tanh, -0.3, &mut rng).unwrap();
    let (obs, act, adv) = random_batch(&p, 3000, 9);
    for delta in [0.01, 0.05] {
        let settings = pg::NpgSettings {
            step_size: delta,
            cg_iterations: 50,
            ..Default::default()
        };
        let before = p.params.clone();
        let step = pg::npg::npg_step(&mut p, &obs, &act, &adv, None, &settings);
        // mjrl's normalized step aims at KL = δ / 2 (δ is twice the KL: spec adroit.md §2.4).
        let target = delta / 2.0;
        assert!(
            (step.kl - target).abs() < 0.2 * target,
            "δ {delta}: realized KL {} against {target} (predicted {})",
            step.kl,
            step.predicted_kl
        );
        assert!(
            (step.predicted_kl - target).abs() < 0.05 * target,
            "{step:?}"
        );
        assert_ne!(before, p.params);
        p.params = before;
    }
}

#[test]
fn ppo_has_no_gradient_outside_the_clip_range() {
    let clip = 0.2;
    let adv = [1.0, 1.0, -1.0, -1.0, 1.0, -1.0];
    let ratios = [1.3, 0.7, 0.7, 1.3, 1.1, 0.9];
    let (w, _) = ppo::clipped_weights(&adv, &ratios, clip);
    // Clipped: ρ > 1 + ε with Â > 0, ρ < 1 − ε with Â < 0.
    assert_eq!(w[0], 0.0);
    assert_eq!(w[2], 0.0);
    // Unclipped (the pessimistic term is the unclipped one): Â ρ.
    assert_eq!(w[1], 0.7);
    assert_eq!(w[3], -1.3);
    assert_eq!(w[4], 1.1);
    assert_eq!(w[5], -0.9);
    // A batch entirely outside the range has zero gradient; inside, not.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let p = GaussianPolicy::<f32>::new(3, 2, &[8], Activation::Tanh, -0.3, &mut rng).unwrap();
    let (obs, act, _) = random_batch(&p, 64, 2);
    let adv = vec![1.0; 64];
    let (w, _) = ppo::clipped_weights(&adv, &[1.5; 64], clip);
    let (g, _) = parallel::score_gradient(&p, &obs, &act, &w, 1.0 / 64.0);
    assert!(g.iter().all(|v| *v == 0.0));
    let (w, _) = ppo::clipped_weights(&adv, &[1.05; 64], clip);
    let (g, _) = parallel::score_gradient(&p, &obs, &act, &w, 1.0 / 64.0);
    assert!(g.iter().any(|v| *v != 0.0));
}

fn pendulum() -> Pendulum {
    let mut t = Pendulum::new(common::project_model("pendulum")).unwrap();
    t.set_horizon(40);
    t
}

fn small_settings(iterations: usize) -> PgSettings {
    PgSettings {
        iterations,
        trajectories: 6,
        eval_episodes: 2,
        policy: pg::PolicySettings {
            hidden: vec![8, 8],
            ..Default::default()
        },
        value: pg::ValueSettings {
            hidden: vec![16],
            ..Default::default()
        },
        ..Default::default()
    }
}

fn run(
    algorithm: Algorithm,
    settings: &PgSettings,
    demos: Option<&Demos>,
    state: Option<&std::path::Path>,
    stop_after: Option<usize>,
    threads: usize,
) -> pg::PgResult {
    let task = pendulum();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut envs = VecEnv::new(&task, threads).unwrap();
        let init = pg::new_policy(&task, settings, 4).unwrap();
        pg::train(
            &mut envs,
            algorithm,
            settings,
            init,
            demos,
            4,
            state,
            &|_| {},
            |m, _| {
                if Some(m.iteration) == stop_after {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            },
        )
        .unwrap()
    })
}

fn demos() -> Demos {
    let rows = 30;
    Demos {
        observations: (0..2 * rows)
            .map(|i| apprentice::seeds::uniform(1, i as u64, 0, 0))
            .collect(),
        actions: (0..rows)
            .map(|i| apprentice::seeds::uniform(2, i as u64, 0, 0))
            .collect(),
    }
}

#[test]
fn dapg_without_demonstration_weight_is_npg_bit_for_bit() {
    let npg = run(Algorithm::Npg, &small_settings(2), None, None, None, 2);
    let mut settings = small_settings(2);
    settings.dapg.lambda0 = 0.0;
    let dapg0 = run(Algorithm::Dapg, &settings, Some(&demos()), None, None, 2);
    assert_eq!(npg.policy.params, dapg0.policy.params);
    // With weight on the demonstrations the steps differ.
    settings.dapg.lambda0 = 1.0;
    let dapg = run(Algorithm::Dapg, &settings, Some(&demos()), None, None, 2);
    assert_ne!(npg.policy.params, dapg.policy.params);
    assert!(dapg.history.iter().all(|m| m.demo_weight > 0.0));
    assert!((dapg.history[1].demo_weight - 0.95).abs() < 1e-12);
}

fn strip_times(h: &[pg::IterationMetrics]) -> Vec<pg::IterationMetrics> {
    h.iter()
        .map(|m| pg::IterationMetrics {
            time_sampling: 0.0,
            time_value: 0.0,
            time_update: 0.0,
            time_eval: 0.0,
            ..m.clone()
        })
        .collect()
}

fn same(a: &[pg::IterationMetrics], b: &[pg::IterationMetrics]) -> bool {
    strip_times(a) == strip_times(b)
}

#[test]
fn an_interrupted_run_resumes_to_the_numbers_of_an_uninterrupted_one_on_any_thread_count() {
    for algorithm in [Algorithm::Npg, Algorithm::Ppo, Algorithm::Reinforce] {
        let mut settings = small_settings(3);
        settings.ppo.epochs = 2;
        settings.ppo.minibatches = 4;
        let whole = run(algorithm, &settings, None, None, None, 1);
        let dir = std::env::temp_dir().join(format!(
            "apprentice-pg-{}-{}",
            std::process::id(),
            algorithm.name()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        let first = run(algorithm, &settings, None, Some(&dir), Some(2), 2);
        assert_eq!(first.history.len(), 2);
        let resumed = run(algorithm, &settings, None, Some(&dir), None, 2);
        assert_eq!(resumed.resumed_iterations, 2, "{algorithm:?}");
        assert_eq!(resumed.history.len(), 3);
        assert!(same(&whole.history, &resumed.history), "{algorithm:?}");
        assert_eq!(whole.policy.params, resumed.policy.params, "{algorithm:?}");
        // A run with a budget of 2 extended to 3 on the same directory is the same run.
        let dir2 = dir.with_extension("budget");
        let _ = std::fs::remove_dir_all(&dir2);
        let mut two = settings.clone();
        two.iterations = 2;
        run(algorithm, &two, None, Some(&dir2), None, 1);
        let extended = run(algorithm, &settings, None, Some(&dir2), None, 1);
        assert_eq!(extended.resumed_iterations, 2);
        assert_eq!(whole.policy.params, extended.policy.params, "{algorithm:?}");
        let _ = std::fs::remove_dir_all(&dir2);
        // Another seed or settings on the same directory are refused.
        let mut other = settings.clone();
        other.trajectories = 7;
        let task = pendulum();
        let mut envs = VecEnv::new(&task, 1).unwrap();
        let init = pg::new_policy(&task, &other, 4).unwrap();
        let err = pg::train(
            &mut envs,
            algorithm,
            &other,
            init,
            None,
            4,
            Some(&dir),
            &|_| {},
            |_, _| ControlFlow::Continue(()),
        )
        .unwrap_err();
        assert!(err.to_string().contains("settings differ"), "{err}");
        assert!(
            err.to_string().contains("trajectories: saved")
                && err.to_string().contains("this run 7"),
            "the setting is named: {err}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

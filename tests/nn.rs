//! The network layer against independent references: central finite differences (f64) for
//! backward passes and JVPs, an explicitly formed Fisher matrix, a direct SPD solve.

use apprentice::nn::{
    Activation, AdamSettings, BcLoss, BcTrainer, GaussianPolicy, Mlp, Normalization,
    PolicyWorkspace, Workspace, conjugate_gradient,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_vec(rng: &mut impl Rng, n: usize, scale: f64) -> Vec<f64> {
    (0..n)
        .map(|_| scale * rng.random_range(-1.0..1.0))
        .collect()
}

fn rel_err(a: f64, b: f64) -> f64 {
    (a - b).abs() / (a.abs().max(b.abs()).max(1e-3))
}

#[test]
fn backward_matches_central_differences_for_every_activation() {
    for activation in [Activation::Tanh, Activation::Relu, Activation::Softplus] {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mlp = Mlp::new(&[5, 7, 6, 3], activation).unwrap();
        // Scale 1 on the last layer so every parameter matters.
        let params: Vec<f64> = mlp.init(&mut rng, 1.0);
        let batch = 9;
        let input = random_vec(&mut rng, batch * 5, 1.5);
        let weights = random_vec(&mut rng, batch * 3, 1.0);
        let f = |p: &[f64], x: &[f64]| -> f64 {
            let mut ws = Workspace::default();
            let y = mlp.forward(p, x, batch, &mut ws);
            y.iter().zip(&weights).map(|(a, b)| a * b).sum()
        };
        let mut ws = Workspace::default();
        mlp.forward(&params, &input, batch, &mut ws);
        let mut grad = vec![0.0; mlp.num_params()];
        let mut d_input = vec![0.0; input.len()];
        mlp.backward(
            &params,
            &input,
            &mut ws,
            &weights,
            &mut grad,
            Some(&mut d_input),
        );
        let eps = 1e-6;
        let mut worst: f64 = 0.0;
        for i in 0..params.len() {
            let (mut p, mut m) = (params.clone(), params.clone());
            p[i] += eps;
            m[i] -= eps;
            let fd = (f(&p, &input) - f(&m, &input)) / (2.0 * eps);
            worst = worst.max(rel_err(grad[i], fd));
        }
        for i in 0..input.len() {
            let (mut p, mut m) = (input.clone(), input.clone());
            p[i] += eps;
            m[i] -= eps;
            let fd = (f(&params, &p) - f(&params, &m)) / (2.0 * eps);
            worst = worst.max(rel_err(d_input[i], fd));
        }
        assert!(worst < 1e-6, "{activation:?}: worst relative error {worst}");
        // The gradient is not trivially zero.
        assert!(grad.iter().map(|g| g.abs()).sum::<f64>() > 1e-2);
    }
}

#[test]
fn jvp_matches_central_differences() {
    for activation in [Activation::Tanh, Activation::Softplus] {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mlp = Mlp::new(&[4, 8, 8, 3], activation).unwrap();
        let params: Vec<f64> = mlp.init(&mut rng, 1.0);
        let batch = 6;
        let input = random_vec(&mut rng, batch * 4, 1.0);
        let tangent = random_vec(&mut rng, mlp.num_params(), 1.0);
        let mut ws = Workspace::default();
        let jv = mlp.jvp(&params, &input, batch, &tangent, &mut ws).to_vec();
        let eps = 1e-6;
        let shifted = |s: f64| {
            let p: Vec<f64> = params
                .iter()
                .zip(&tangent)
                .map(|(a, v)| a + s * v)
                .collect();
            let mut ws = Workspace::default();
            mlp.forward(&p, &input, batch, &mut ws).to_vec()
        };
        let (yp, ym) = (shifted(eps), shifted(-eps));
        let mut worst: f64 = 0.0;
        for i in 0..jv.len() {
            worst = worst.max(rel_err(jv[i], (yp[i] - ym[i]) / (2.0 * eps)));
        }
        assert!(worst < 1e-6, "{activation:?}: worst relative error {worst}");
    }
}

#[test]
fn large_and_small_batches_agree() {
    // Batches of ≤ 4 rows take the dot-product path, larger ones gemm: same numbers.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mlp = Mlp::new(&[39, 64, 64, 30], Activation::Tanh).unwrap();
    let params: Vec<f32> = mlp.init(&mut rng, 1.0);
    let input: Vec<f32> = (0..39 * 16).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut ws = Workspace::default();
    let all = mlp.forward(&params, &input, 16, &mut ws).to_vec();
    for row in 0..16 {
        let one = mlp
            .forward(&params, &input[row * 39..(row + 1) * 39], 1, &mut ws)
            .to_vec();
        for j in 0..30 {
            assert!((one[j] - all[row * 30 + j]).abs() < 1e-5);
        }
    }
}

fn tiny_policy() -> (GaussianPolicy<f64>, Vec<f64>, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut policy =
        GaussianPolicy::<f64>::new(3, 2, &[4], Activation::Tanh, -0.3, &mut rng).unwrap();
    // A nontrivial last layer and normalization.
    let n = policy.mlp().num_params();
    for p in &mut policy.params[..n] {
        *p = rng.random_range(-0.8..0.8);
    }
    policy.log_std_mut().copy_from_slice(&[-0.5, 0.2]);
    policy
        .set_normalization(Normalization {
            in_shift: vec![0.1, -0.2, 0.3],
            in_scale: vec![0.5, 2.0, 1.0],
            out_shift: vec![0.3, -0.1],
            out_scale: vec![1.5, 0.7],
        })
        .unwrap();
    let batch = 5;
    let obs = random_vec(&mut rng, batch * 3, 1.0);
    (policy, obs, batch)
}

#[test]
fn fisher_vector_product_matches_the_explicit_fisher() {
    let (policy, obs, batch) = tiny_policy();
    let mut normalized = Vec::new();
    policy.normalize_obs(&obs, &mut normalized).unwrap();
    let n = policy.num_params();
    let n_net = policy.mlp().num_params();
    let ad = policy.act_dim();
    // Explicit Jacobian of μ (batch × ad rows) by central differences of the policy's mean.
    let mean_at = |params: &[f64]| {
        let mut p = policy.clone();
        p.params.copy_from_slice(params);
        let mut ws = PolicyWorkspace::default();
        p.mean_normalized(&normalized, batch, &mut ws).to_vec()
    };
    let eps = 1e-6;
    let mut jac = vec![0.0; batch * ad * n_net];
    for i in 0..n_net {
        let (mut pp, mut pm) = (policy.params.clone(), policy.params.clone());
        pp[i] += eps;
        pm[i] -= eps;
        let (yp, ym) = (mean_at(&pp), mean_at(&pm));
        for r in 0..batch * ad {
            jac[r * n_net + i] = (yp[r] - ym[r]) / (2.0 * eps);
        }
    }
    let sigma2: Vec<f64> = policy.log_std().iter().map(|l| (2.0 * l).exp()).collect();
    let damping = 1e-3;
    let mut fisher = vec![0.0; n * n];
    for b in 0..batch {
        for j in 0..ad {
            let row = &jac[(b * ad + j) * n_net..(b * ad + j + 1) * n_net];
            for p in 0..n_net {
                for q in 0..n_net {
                    fisher[p * n + q] += row[p] * row[q] / sigma2[j] / batch as f64;
                }
            }
        }
    }
    for j in n_net..n {
        fisher[j * n + j] += 2.0;
    }
    for i in 0..n {
        fisher[i * n + i] += damping;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let v = random_vec(&mut rng, n, 1.0);
    let mut fv = vec![0.0; n];
    let mut ws = PolicyWorkspace::default();
    policy
        .fisher_vector_product(&normalized, batch, &v, damping, &mut ws, &mut fv)
        .unwrap();
    let mut worst: f64 = 0.0;
    for i in 0..n {
        let explicit: f64 = (0..n).map(|q| fisher[i * n + q] * v[q]).sum();
        worst = worst.max(rel_err(fv[i], explicit));
    }
    assert!(worst < 1e-6, "worst relative error {worst}");
}

#[test]
fn bc_loss_gradients_match_central_differences() {
    let (policy, obs, batch) = tiny_policy();
    let mut normalized = Vec::new();
    policy.normalize_obs(&obs, &mut normalized).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let actions = random_vec(&mut rng, batch * 2, 1.0);
    for loss in [BcLoss::Mse, BcLoss::Nll] {
        let value = |params: &[f64]| {
            let mut p = policy.clone();
            p.params.copy_from_slice(params);
            let mut ws = PolicyWorkspace::default();
            let mut g = vec![0.0; params.len()];
            p.bc_loss_grad(
                &normalized,
                &actions,
                batch,
                loss,
                1.0 / batch as f64,
                &mut ws,
                &mut g,
            )
        };
        let mut ws = PolicyWorkspace::default();
        let mut grad = vec![0.0; policy.num_params()];
        policy.bc_loss_grad(
            &normalized,
            &actions,
            batch,
            loss,
            1.0 / batch as f64,
            &mut ws,
            &mut grad,
        );
        let eps = 1e-6;
        let n_net = policy.mlp().num_params();
        for i in 0..policy.num_params() {
            let (mut pp, mut pm) = (policy.params.clone(), policy.params.clone());
            pp[i] += eps;
            pm[i] -= eps;
            let fd = (value(&pp) - value(&pm)) / (2.0 * eps);
            if loss == BcLoss::Mse && i >= n_net {
                assert!(fd.abs() < 1e-9, "MSE does not depend on log σ");
                continue;
            }
            assert!(
                rel_err(grad[i], fd) < 1e-6,
                "{loss:?} parameter {i}: {} vs {fd}",
                grad[i]
            );
        }
    }
}

#[test]
fn conjugate_gradient_solves_an_spd_system() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n = 12;
    let m = random_vec(&mut rng, n * n, 1.0);
    // A = Mᵀ M + I
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            a[i * n + j] = (0..n).map(|k| m[k * n + i] * m[k * n + j]).sum::<f64>()
                + if i == j { 1.0 } else { 0.0 };
        }
    }
    let b = random_vec(&mut rng, n, 1.0);
    let mut x = vec![0.0; n];
    let report = conjugate_gradient(
        |v: &[f64], out: &mut [f64]| {
            for i in 0..n {
                out[i] = (0..n).map(|j| a[i * n + j] * v[j]).sum();
            }
        },
        &b,
        &mut x,
        50,
        1e-20,
    );
    assert!(report.converged, "{report:?}");
    let a_mat = nalgebra::DMatrix::from_row_slice(n, n, &a);
    let direct = a_mat
        .lu()
        .solve(&nalgebra::DVector::from_row_slice(&b))
        .unwrap();
    for i in 0..n {
        assert!((x[i] - direct[i]).abs() < 1e-8, "{} vs {}", x[i], direct[i]);
    }
}

#[test]
fn behaviour_cloning_fits_a_known_function() {
    // a = (sin(2 s0) + s1 s2, cos(s0) − s2): MSE on held-out points falls below 2 % of the
    // target's variance.
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let target = |s: &[f64]| [(2.0 * s[0]).sin() + s[1] * s[2], s[0].cos() - s[2]];
    let make = |rng: &mut ChaCha8Rng, n: usize| {
        let obs = random_vec(rng, n * 3, 1.0);
        let acts: Vec<f64> = obs.chunks(3).flat_map(target).collect();
        (obs, acts)
    };
    let (obs, acts) = make(&mut rng, 4000);
    let (test_obs, test_acts) = make(&mut rng, 500);
    let mut policy =
        GaussianPolicy::<f32>::new(3, 2, &[64, 64], Activation::Tanh, 0.0, &mut rng).unwrap();
    policy
        .set_normalization(Normalization::from_data(&obs, &acts, 3, 2, 1e-2).unwrap())
        .unwrap();
    let mut normalized = Vec::new();
    policy.normalize_obs(&obs, &mut normalized).unwrap();
    let actions: Vec<f32> = acts.iter().map(|a| *a as f32).collect();
    let mut trainer = BcTrainer::new(&policy, BcLoss::Mse, AdamSettings::default()).unwrap();
    let first = trainer
        .epoch(&mut policy, &normalized, &actions, 64, &mut rng)
        .unwrap();
    for _ in 0..60 {
        trainer
            .epoch(&mut policy, &normalized, &actions, 64, &mut rng)
            .unwrap();
    }
    let mut ws = PolicyWorkspace::default();
    let mut a = [0.0; 2];
    let (mut err, mut var) = (0.0, 0.0);
    let mean = [
        test_acts.iter().step_by(2).sum::<f64>() / 500.0,
        test_acts.iter().skip(1).step_by(2).sum::<f64>() / 500.0,
    ];
    for (s, t) in test_obs.chunks(3).zip(test_acts.chunks(2)) {
        policy.act(s, &mut a, &mut ws).unwrap();
        for j in 0..2 {
            err += (a[j] - t[j]).powi(2);
            var += (t[j] - mean[j]).powi(2);
        }
    }
    assert!(
        err / var < 0.02,
        "relative MSE {} (first epoch loss {first})",
        err / var
    );
}

#[test]
fn bad_inputs_are_errors() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    assert!(Mlp::new(&[3], Activation::Tanh).is_err());
    assert!(Mlp::new(&[3, 0, 2], Activation::Tanh).is_err());
    let policy = GaussianPolicy::<f32>::new(3, 2, &[8], Activation::Tanh, 0.0, &mut rng).unwrap();
    let mut ws = PolicyWorkspace::default();
    let mut a = [0.0; 2];
    assert!(policy.act(&[0.0, 1.0], &mut a, &mut ws).is_err());
    assert!(policy.act(&[0.0, f64::NAN, 1.0], &mut a, &mut ws).is_err());
    assert!(
        AdamSettings {
            learning_rate: -1.0,
            ..Default::default()
        }
        .validate()
        .is_err()
    );
}

#[test]
fn nll_behaviour_cloning_learns_the_noise_level() {
    // a = 0.5 s0 − s1 + 0.3 ε: the NLL fit recovers σ ≈ 0.3 in log σ (MSE leaves it alone).
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let n = 3000;
    let obs = random_vec(&mut rng, n * 2, 1.0);
    let acts: Vec<f64> = obs
        .chunks(2)
        .map(|s| {
            let eps: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut rng);
            0.5 * s[0] - s[1] + 0.3 * eps
        })
        .collect();
    let mut policy =
        GaussianPolicy::<f32>::new(2, 1, &[32], Activation::Tanh, 0.0, &mut rng).unwrap();
    let mut normalized = Vec::new();
    policy.normalize_obs(&obs, &mut normalized).unwrap();
    let actions: Vec<f32> = acts.iter().map(|a| *a as f32).collect();
    let mut trainer = BcTrainer::new(
        &policy,
        BcLoss::Nll,
        AdamSettings {
            learning_rate: 3e-3,
            ..Default::default()
        },
    )
    .unwrap();
    for _ in 0..40 {
        trainer
            .epoch(&mut policy, &normalized, &actions, 64, &mut rng)
            .unwrap();
    }
    let sigma = (policy.log_std()[0] as f64).exp();
    assert!((sigma - 0.3).abs() < 0.05, "σ = {sigma}");
    let mut mse_policy =
        GaussianPolicy::<f32>::new(2, 1, &[32], Activation::Tanh, 0.0, &mut rng).unwrap();
    let mut mse = BcTrainer::new(&mse_policy, BcLoss::Mse, AdamSettings::default()).unwrap();
    mse.epoch(&mut mse_policy, &normalized, &actions, 64, &mut rng)
        .unwrap();
    assert_eq!(mse_policy.log_std()[0], 0.0, "MSE does not move log σ");
}

#[test]
fn value_function_regresses_a_smooth_target() {
    use apprentice::nn::ValueFunction;
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let n = 2000;
    let features: Vec<f32> = (0..n * 3).map(|_| rng.random_range(-1.0..1.0)).collect();
    let targets: Vec<f32> = features
        .chunks(3)
        .map(|f| f[0] * f[1] + (2.0 * f[2]).sin())
        .collect();
    let mean = targets.iter().sum::<f32>() / n as f32;
    let variance = targets
        .iter()
        .map(|t| ((t - mean) as f64).powi(2))
        .sum::<f64>()
        / n as f64;
    let mut vf = ValueFunction::new(
        3,
        &[64, 64],
        Activation::Relu,
        AdamSettings::default(),
        &mut rng,
    )
    .unwrap();
    let before = vf.mse(&features, &targets).unwrap();
    let after = vf.fit(&features, &targets, 60, 64, &mut rng).unwrap();
    assert!(
        after < 0.02 * variance,
        "MSE {after} (before {before}, variance {variance})"
    );
}

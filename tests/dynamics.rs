//! Fitted dynamics (GPS): the fit recovers a known linear-Gaussian system from samples; with
//! fewer samples than dim(x) + dim(u) the GMM prior makes the fit well posed and closer than
//! the plain ridge; bad input is an error naming it.

use apprentice::control::dynamics::{
    DynamicsError, DynamicsPrior, FitSettings, GmmSettings, Samples, fit,
};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// A stable time-invariant system x' = A x + B u + c + noise (dx = 3, du = 2).
struct System {
    f: DMatrix<f64>,
    c: DVector<f64>,
    noise: f64,
}

fn system() -> System {
    let a = DMatrix::from_row_slice(3, 3, &[0.9, 0.1, 0.0, -0.1, 0.95, 0.05, 0.0, 0.0, 0.8]);
    let b = DMatrix::from_row_slice(3, 2, &[0.5, 0.0, 0.0, 0.3, 0.2, -0.4]);
    let mut f = DMatrix::zeros(3, 5);
    f.view_mut((0, 0), (3, 3)).copy_from(&a);
    f.view_mut((0, 3), (3, 2)).copy_from(&b);
    System {
        f,
        c: DVector::from_row_slice(&[0.05, -0.02, 0.1]),
        noise: 0.01,
    }
}

/// `n` trajectories of `steps` steps: x0 and u drawn from unit Gaussians.
fn sample(sys: &System, n: usize, steps: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let unit = Normal::new(0.0, 1.0).unwrap();
    let (mut xs, mut us) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let mut x = DVector::from_fn(3, |_, _| unit.sample(&mut rng));
        for _ in 0..steps {
            let u = DVector::from_fn(2, |_, _| unit.sample(&mut rng));
            xs.extend(x.iter());
            us.extend(u.iter());
            let xu = DVector::from_iterator(5, x.iter().chain(u.iter()).copied());
            let w = DVector::from_fn(3, |_, _| sys.noise * unit.sample(&mut rng));
            x = &sys.f * xu + &sys.c + w;
        }
    }
    (xs, us)
}

fn samples<'a>(x: &'a [f64], u: &'a [f64], steps: usize) -> Samples<'a> {
    Samples {
        dx: 3,
        du: 2,
        steps,
        x,
        u,
    }
}

/// Mean over the fitted steps of ‖F̂_t − F‖_F.
fn error(fitted: &apprentice::control::dynamics::LinearGaussianDynamics, sys: &System) -> f64 {
    let steps = fitted.fm.len() - 1;
    (0..steps)
        .map(|t| (&fitted.fm[t] - &sys.f).norm())
        .sum::<f64>()
        / steps as f64
}

#[test]
fn the_fit_recovers_a_known_linear_gaussian_system() {
    let sys = system();
    let (x, u) = sample(&sys, 200, 6, 1);
    let d = fit(&samples(&x, &u, 6), None, &FitSettings::default()).unwrap();
    assert_eq!((d.fm.len(), d.fv.len(), d.cov.len()), (6, 6, 6));
    for t in 0..5 {
        let e = (&d.fm[t] - &sys.f).norm();
        assert!(e < 0.01, "step {t}: ‖F̂ − F‖ = {e}");
        assert!(
            (&d.fv[t] - &sys.c).norm() < 0.01,
            "step {t}: f̂ = {}",
            d.fv[t]
        );
        // The noise covariance: 1e-4 on the diagonal.
        for i in 0..3 {
            let w = d.cov[t][(i, i)];
            assert!((w - 1e-4).abs() < 4e-5, "step {t}: W[{i},{i}] = {w}");
        }
    }
    // The last step has no successor.
    assert_eq!(d.fm[5].norm(), 0.0);
    // Unit-Gaussian start states: x0 mean ≈ 0, variance ≈ 1.
    assert!(d.x0_mean.norm() < 0.3, "{}", d.x0_mean);
    assert!((d.x0_cov[(0, 0)] - 1.0).abs() < 0.3, "{}", d.x0_cov);
    let next = d.predict(0, &x[0..3], &u[0..2]);
    assert!((&next - DVector::from_column_slice(&x[3..6])).norm() < 0.1);
}

#[test]
fn with_fewer_samples_than_dx_plus_du_the_prior_makes_the_fit_well_posed_and_closer() {
    let sys = system();
    let steps = 10;
    // The prior has seen 20 earlier trajectories of the same system.
    let (px, pu) = sample(&sys, 20, steps, 2);
    let mut prior = DynamicsPrior::new(
        3,
        2,
        steps,
        GmmSettings {
            min_samples_per_cluster: 40,
            ..GmmSettings::default()
        },
        7,
    )
    .unwrap();
    prior.update(&samples(&px, &pu, steps)).unwrap();
    assert_eq!(prior.trajectories(), 20);
    assert!(prior.clusters() >= 2);
    // Now 3 trajectories: 3 < dx + du = 5, the [x, u] covariance has rank ≤ 2 without a ridge.
    let (x, u) = sample(&sys, 3, steps, 3);
    let current = samples(&x, &u, steps);
    let unridged = fit(
        &current,
        None,
        &FitSettings {
            ridge: 0.0,
            ..FitSettings::default()
        },
    );
    assert!(
        matches!(unridged, Err(DynamicsError::NotPositiveDefinite { .. })),
        "{unridged:?}"
    );
    let ridge = fit(&current, None, &FitSettings::default()).unwrap();
    let with_prior = fit(
        &current,
        Some(&prior),
        &FitSettings {
            ridge: 0.0,
            ..FitSettings::default()
        },
    )
    .unwrap();
    let (e_ridge, e_prior) = (error(&ridge, &sys), error(&with_prior, &sys));
    eprintln!("‖F̂ − F‖: ridge {e_ridge:.3}, GMM prior {e_prior:.3}");
    assert!(
        e_prior < 0.5 * e_ridge,
        "prior {e_prior} against ridge {e_ridge}"
    );
    assert!(e_prior < 0.3, "prior {e_prior}");
    // The window keeps the most recent trajectories.
    for seed in 10..14 {
        let (x, u) = sample(&sys, 5, steps, seed);
        prior.update(&samples(&x, &u, steps)).unwrap();
    }
    assert_eq!(prior.trajectories(), 20);
}

#[test]
fn bad_input_is_an_error_naming_it() {
    let sys = system();
    let (mut x, u) = sample(&sys, 4, 5, 4);
    // The trajectories counted from x (2 here), u holds 4.
    let e = fit(&samples(&x[..30], &u, 5), None, &FitSettings::default()).unwrap_err();
    assert!(
        matches!(
            e,
            DynamicsError::Dimension {
                what: "u",
                expected: 20,
                got: 40
            }
        ),
        "{e}"
    );
    let e = fit(&samples(&x[..31], &u, 5), None, &FitSettings::default()).unwrap_err();
    assert!(
        matches!(e, DynamicsError::Dimension { what: "x", .. }),
        "{e}"
    );
    x[7] = f64::NAN;
    let e = fit(&samples(&x, &u, 5), None, &FitSettings::default()).unwrap_err();
    assert_eq!(
        e,
        DynamicsError::NonFinite {
            what: "x",
            index: 7
        }
    );
    let (x, u) = sample(&sys, 1, 5, 5);
    let e = fit(&samples(&x, &u, 5), None, &FitSettings::default()).unwrap_err();
    assert_eq!(e, DynamicsError::TooFewSamples { got: 1 });
    let e = FitSettings {
        ridge: -1.0,
        ..FitSettings::default()
    }
    .validate()
    .unwrap_err();
    assert!(e.to_string().contains("ridge -1"), "{e}");
    let e = DynamicsPrior::new(
        3,
        2,
        5,
        GmmSettings {
            max_clusters: 1,
            ..GmmSettings::default()
        },
        0,
    )
    .unwrap_err();
    assert!(e.to_string().contains("max_clusters 1"), "{e}");
}

#[test]
fn a_mixture_whose_covariance_overflows_is_an_error_not_an_endless_loop() {
    // Points of magnitude 1e200: their moments overflow to infinity, which no diagonal
    // jitter makes positive definite (the factorization used to add jitter forever).
    use apprentice::control::dynamics::MixturePrior;
    let points: Vec<nalgebra::DVector<f64>> = (0..100)
        .map(|i| nalgebra::DVector::from_row_slice(&[1e200 * (i % 7) as f64, -1e200, i as f64]))
        .collect();
    let mut prior = MixturePrior::new(GmmSettings::default(), 0).unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(prior.fit(&points));
    });
    let result = rx
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("the fit ends");
    match result {
        Err(DynamicsError::NonFinite { what, .. }) => {
            assert!(what.contains("covariance"), "{what}")
        }
        other => panic!("{other:?}"),
    }
    // Ordinary points still fit.
    let points: Vec<nalgebra::DVector<f64>> = (0..100)
        .map(|i| nalgebra::DVector::from_row_slice(&[(i % 7) as f64, (i % 3) as f64, i as f64]))
        .collect();
    let mut prior = MixturePrior::new(GmmSettings::default(), 0).unwrap();
    prior.fit(&points).unwrap();
    assert_eq!(prior.clusters(), 2);
}

//! The predictive-sampling planner: it drives a damped slider to a target under receding
//! horizon, never leaves the control bounds, gives the same plan on one and two threads, and
//! refuses bad settings; the ADROIT synergy spaces map parameters to controls and back.

mod common;

use apprentice::control::cost::Term;
use apprentice::control::cost::{Residual, Terms};
use apprentice::control::norm::Norm;
use apprentice::control::sampling::{
    ControlSpace, PredictiveSampler, SamplingError, SamplingProblem, SamplingSettings,
};
use apprentice::sim::{Data, Model};
use apprentice::task::adroit::synergy::synergy_space;
use apprentice::task::adroit::{Adroit, AdroitKind, AdroitSettings};

/// Position error of the slider from x = 1 m, and the control.
struct ToOne;

impl Residual for ToOne {
    fn dim(&self) -> usize {
        2
    }
    fn needs_sensors(&self) -> bool {
        false
    }
    fn eval(&self, _model: &Model, data: &Data, out: &mut [f64]) {
        out[0] = data.qpos()[0] - 1.0;
        out[1] = data.ctrl()[0];
    }
}

fn terms() -> Terms {
    Terms::new(
        vec![
            Term::new("position", 1, Norm::Quadratic, 10.0),
            Term::new("effort", 1, Norm::Quadratic, 1e-3),
        ],
        2,
    )
    .unwrap()
}

fn settings() -> SamplingSettings {
    SamplingSettings {
        samples: 16,
        horizon: 30,
        knots: 3,
        noise: 0.3,
    }
}

/// The slider problem: one control step per physics step, the same terms running and final.
fn slider_problem<'a>(
    model: &'a Model,
    terms: &'a Terms,
    space: &'a ControlSpace,
) -> SamplingProblem<'a, ToOne, ToOne> {
    SamplingProblem {
        model,
        substeps: 1,
        running: terms,
        running_residual: &ToOne,
        terminal: terms,
        terminal_residual: &ToOne,
        space,
    }
}

/// Runs `steps` receding-horizon steps; returns the final position and the largest |ctrl|.
fn run(model: &Model, steps: usize, limit: f64) -> (f64, f64, Vec<f64>) {
    let space = ControlSpace::identity(&[-limit], &[limit]);
    let terms = terms();
    let problem = slider_problem(model, &terms, &space);
    let mut sampler = PredictiveSampler::new(model, settings(), &space, &[0.0]).unwrap();
    let mut data = Data::new(model).unwrap();
    let mut ctrl = [0.0];
    let mut max_ctrl: f64 = 0.0;
    let mut costs = Vec::new();
    for step in 0..steps {
        if step > 0 {
            sampler.shift(1.0);
        }
        let stats = sampler
            .replan(&problem, &data.state(), step as u64)
            .unwrap();
        assert!(
            stats.best_cost <= stats.nominal_cost,
            "never worse than the nominal"
        );
        costs.push(stats.best_cost);
        sampler.ctrl(&space, 0.0, &mut ctrl);
        max_ctrl = max_ctrl.max(ctrl[0].abs());
        data.control_step(model, &ctrl, 1).unwrap();
    }
    (data.qpos()[0], max_ctrl, costs)
}

#[test]
fn receding_horizon_sampling_drives_the_slider_to_its_target_within_bounds() {
    let model = Model::from_xml_str(common::DAMPED_SLIDER).unwrap();
    let (x, max_ctrl, costs) = run(&model, 300, 4.0);
    assert!((x - 1.0).abs() < 0.05, "ended at {x}");
    assert!(max_ctrl <= 4.0 + 1e-12);
    assert!(costs.last().unwrap() < &(0.1 * costs[0]));
}

#[test]
fn the_plan_does_not_depend_on_the_thread_count() {
    let model = Model::from_xml_str(common::DAMPED_SLIDER).unwrap();
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run(&model, 40, 2.0))
    };
    let (x1, _, c1) = on(1);
    let (x2, _, c2) = on(2);
    assert_eq!(x1.to_bits(), x2.to_bits());
    assert_eq!(c1, c2);
}

#[test]
fn bad_settings_and_states_are_errors() {
    let model = Model::from_xml_str(common::DAMPED_SLIDER).unwrap();
    let space = ControlSpace::identity(&[-1.0], &[1.0]);
    for bad in [
        SamplingSettings {
            samples: 0,
            ..settings()
        },
        SamplingSettings {
            noise: f64::NAN,
            ..settings()
        },
    ] {
        assert!(matches!(
            PredictiveSampler::new(&model, bad, &space, &[0.0]),
            Err(SamplingError::Settings(_))
        ));
    }
    assert!(PredictiveSampler::new(&model, settings(), &space, &[0.0, 1.0]).is_err());
    let inverted = ControlSpace {
        lo: vec![1.0],
        hi: vec![-1.0],
        ..space.clone()
    };
    assert!(PredictiveSampler::new(&model, settings(), &inverted, &[0.0]).is_err());
    // A NaN state.
    let terms = terms();
    let problem = slider_problem(&model, &terms, &space);
    let mut sampler = PredictiveSampler::new(&model, settings(), &space, &[0.0]).unwrap();
    let mut state = Data::new(&model).unwrap().state();
    state.qvel[0] = f64::NAN;
    assert!(matches!(
        sampler.replan(&problem, &state, 0),
        Err(SamplingError::Sim(_))
    ));
}

#[test]
fn synergy_spaces_map_parameters_to_bounded_controls_and_back() {
    for kind in [AdroitKind::Relocate, AdroitKind::Door, AdroitKind::Hammer] {
        let task = Adroit::load(kind, AdroitSettings::default()).unwrap();
        let space = synergy_space(&task).unwrap();
        let nu = space.nu();
        let expected_dim = match kind {
            AdroitKind::Relocate => 11,
            AdroitKind::Door => 9,
            _ => 7,
        };
        assert_eq!(space.dim, expected_dim);
        let z: Vec<f64> = (0..space.dim).map(|k| ((k as f64) * 0.37).sin()).collect();
        let mut ctrl = vec![0.0; nu];
        space.to_ctrl(&z, &mut ctrl);
        for ((c, lo), hi) in ctrl.iter().zip(&space.ctrl_lo).zip(&space.ctrl_hi) {
            assert!(*c >= lo - 1e-12 && *c <= hi + 1e-12);
        }
        let mut back = vec![0.0; space.dim];
        space.fit(&ctrl, &mut back);
        for (a, b) in z.iter().zip(&back) {
            assert!((a - b).abs() < 1e-9, "{kind:?}: {z:?} vs {back:?}");
        }
        // One parameter moves all twelve finger-flexion actuators together.
        let fingers = space.dim - 3;
        let moved = (0..nu)
            .filter(|j| space.basis[j * space.dim + fingers] != 0.0)
            .count();
        assert_eq!(moved, 12);
    }
}

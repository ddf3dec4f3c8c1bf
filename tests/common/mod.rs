//! Shared helpers for the integration tests: model paths, inline MJCF, matrix comparisons.
#![allow(dead_code)]

use apprentice::models;
use apprentice::sim::{Data, Model};

/// A project model by stem (`models/<name>.xml`).
pub fn project_model(name: &str) -> Model {
    Model::from_xml_path(models::path(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// An ADROIT model; fails (not skips) with the fetch instructions when it is missing.
pub fn adroit_model(task: &str) -> Model {
    let path = models::adroit_path(task).unwrap_or_else(|e| panic!("{e}"));
    Model::from_xml_path(path).unwrap_or_else(|e| panic!("{task}: {e}"))
}

/// A slider of mass 2 kg with viscous damping 0.5 N·s/m, pushed by an unlimited motor along x:
/// a linear system (Euler integrates the damping implicitly, still linear).
pub const DAMPED_SLIDER: &str = r#"
<mujoco model="damped_slider">
  <option timestep="0.01" integrator="Euler" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="block">
      <joint name="slide" type="slide" axis="1 0 0" damping="0.5" armature="0" limited="false"/>
      <geom type="box" size="0.1 0.1 0.1" mass="2" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="slide" gear="1" ctrllimited="false"/>
  </actuator>
</mujoco>
"#;

/// A free-floating box (quaternion joint: nq = 7 + 1, nv = 6 + 1) next to an actuated
/// pendulum, and a ground plane the box rests on (contacts).
pub const FREE_BODY: &str = r#"
<mujoco model="free_body">
  <option timestep="0.005" integrator="Euler"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <body name="box" pos="0 0 0.099">
      <freejoint name="free"/>
      <geom type="box" size="0.1 0.07 0.1" mass="1"/>
    </body>
    <body name="arm" pos="1 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0" limited="true" range="-3 3" damping="0.1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="hinge" joint="hinge" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
"#;

/// ‖a − b‖_F / max(‖b‖_F, tiny).
pub fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let diff: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt();
    let norm: f64 = b.iter().map(|y| y * y).sum::<f64>().sqrt();
    diff / norm.max(1e-300)
}

/// Max |a − b|.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Simulates `steps` steps with the smooth pseudo-random controls of `noisy_ctrl`, so that a
/// contact model has its contacts active.
pub fn settle(model: &Model, data: &mut Data, steps: usize, scale: f64) {
    for t in 0..steps {
        noisy_ctrl(model, t, scale, data.ctrl_mut());
        data.step(model).unwrap();
    }
}

/// Controls at the centre of each actuator's range plus `scale` × half-range × a deterministic
/// pattern in [-1, 1].
pub fn noisy_ctrl(model: &Model, t: usize, scale: f64, ctrl: &mut [f64]) {
    for (j, c) in ctrl.iter_mut().enumerate() {
        let (mid, half) = match model.ctrl_range(j).unwrap() {
            Some((lo, hi)) => ((lo + hi) / 2.0, (hi - lo) / 2.0),
            None => (0.0, 1.0),
        };
        let wave = ((t as f64) * 0.07 + j as f64 * 1.3).sin();
        *c = mid + scale * half * wave;
    }
}

/// Runs the `pendulum` binary's logic in this process with `args` (the binary name first, as
/// on a command line), on the project's pendulum model.
pub fn run_pendulum(args: &[&str]) -> anyhow::Result<()> {
    use clap::Parser;
    let cli = apprentice::cli::planning::Cli::try_parse_from(args)?;
    apprentice::cli::planning::run::<apprentice::task::pendulum::Pendulum>(
        "pendulum",
        &cli.common,
        &cli.command,
    )
}

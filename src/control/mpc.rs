//! Receding-horizon control: iLQG re-planned from the current state at every control step,
//! warm-started by shifting the previous plan and re-rolling its feedback policy.

use std::time::Instant;

use super::cost::Residual;
use super::ilqg::{Ilqg, IlqgSettings};
use super::problem::Problem;
use crate::sim::{Data, Model, SimResult, State};

/// Settings of [`Mpc`]. In a config file, missing fields take their defaults.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MpcSettings {
    /// iLQG iterations per control step. Default 1 (MJPC's choice).
    pub iterations_per_step: usize,
    /// iLQG settings (its `max_iterations` is ignored; see `warmup_iterations`).
    pub ilqg: IlqgSettings,
    /// Iterations of the very first plan, from the initial guess. Default 20.
    pub warmup_iterations: usize,
}

impl Default for MpcSettings {
    fn default() -> Self {
        MpcSettings {
            iterations_per_step: 1,
            ilqg: IlqgSettings::default(),
            warmup_iterations: 20,
        }
    }
}

/// An MPC agent around an iLQG solver.
pub struct Mpc<'m, R: Residual, RT: Residual> {
    solver: Ilqg<'m, R, RT>,
    settings: MpcSettings,
    steps: usize,
}

impl<'m, R: Residual, RT: Residual> Mpc<'m, R, RT> {
    /// Makes the agent and its first plan (from the problem's start state and initial
    /// controls, `warmup_iterations` iterations).
    ///
    /// Errors: [`crate::sim::SimError`] from the simulator.
    pub fn new(problem: Problem<'m, R, RT>, settings: MpcSettings) -> SimResult<Self> {
        let mut solver = Ilqg::new(problem, settings.ilqg)?;
        for _ in 0..settings.warmup_iterations {
            if solver.iterate()?.is_some() {
                break;
            }
        }
        Ok(Mpc {
            solver,
            settings,
            steps: 0,
        })
    }

    /// Re-plans from `state`: shift, re-roll, then `iterations_per_step` iterations.
    /// Errors: [`crate::sim::SimError`] from the simulator.
    pub fn plan(&mut self, state: &State) -> SimResult<()> {
        self.solver.shift_and_reroll(state)?;
        for _ in 0..self.settings.iterations_per_step {
            if self.solver.iterate()?.is_some() {
                break;
            }
        }
        self.steps += 1;
        Ok(())
    }

    /// Starts over from `state` with the nominal controls `ctrls` (T × nu): open-loop roll-out,
    /// then `warmup_iterations` iterations (a new episode).
    /// Errors: [`crate::sim::SimError`] from the simulator.
    pub fn restart(&mut self, state: &State, ctrls: &[f64]) -> SimResult<()> {
        self.solver.reset_start(state, ctrls)?;
        for _ in 0..self.settings.warmup_iterations {
            if self.solver.iterate()?.is_some() {
                break;
            }
        }
        self.steps = 0;
        Ok(())
    }

    /// The control to apply now: the first control of the current plan.
    pub fn action(&self) -> &[f64] {
        let nu = self.solver.problem().model.nu();
        &self.solver.nominal().ctrls[..nu]
    }

    /// The underlying solver (plan, gains, statistics).
    pub fn solver(&self) -> &Ilqg<'m, R, RT> {
        &self.solver
    }
}

/// What [`run_mpc`] measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MpcReport {
    /// Control steps simulated.
    pub steps: usize,
    /// Sum of the running cost along the executed trajectory, plus the terminal cost at the end.
    pub cost: f64,
    /// Simulated seconds per wall-clock second (planning included).
    pub realtime_factor: f64,
    /// Executed states (qpos) at every control step, steps + 1 rows.
    pub qpos: Vec<f64>,
    /// Executed controls, steps rows.
    pub ctrl: Vec<f64>,
    /// The executed velocities at the end (nv).
    pub final_qvel: Vec<f64>,
}

/// The MPC disturbance schedule the binaries and the tests share: [`Pushes`] on the simulated
/// system and [`SensorNoise`] on the state the planner sees, both drawn from one seed
/// ([`crate::seeds::Stream::Disturbance`]).
#[derive(Debug, Clone)]
pub struct Disturbances {
    /// The pushes.
    pub pushes: Pushes,
    /// The sensor noise.
    pub noise: SensorNoise,
}

impl Disturbances {
    /// Pushes of magnitude `push` on any of the `nv` dofs over `steps` control steps, and
    /// sensor noise of standard deviation `noise`.
    pub fn new(seed: u64, steps: usize, nv: usize, push: f64, noise: f64) -> Disturbances {
        let dofs: Vec<usize> = (0..nv).collect();
        Disturbances::on_dofs(seed, steps, &dofs, push, noise)
    }

    /// The same with pushes only on `dofs` (none if empty).
    pub fn on_dofs(seed: u64, steps: usize, dofs: &[usize], push: f64, noise: f64) -> Disturbances {
        Disturbances {
            pushes: Pushes::new(seed, steps, dofs, push),
            noise: SensorNoise::new(seed, noise),
        }
    }
}

/// Pushes: a generalized force of magnitude `push` (N or N·m, random sign) on one of the
/// candidate dofs (drawn at random) for [`Pushes::DURATION`] control steps every
/// [`Pushes::PERIOD`] steps, the first at step 100.
#[derive(Debug, Clone, PartialEq)]
pub struct Pushes {
    /// (first step, dof, generalized force) of every push.
    pub pushes: Vec<(usize, usize, f64)>,
}

impl Pushes {
    /// Control steps between the starts of two pushes.
    pub const PERIOD: usize = 100;
    /// Control steps a push lasts.
    pub const DURATION: usize = 5;

    /// The pushes of a run seeded `seed` over `steps` control steps.
    pub fn new(seed: u64, steps: usize, dofs: &[usize], push: f64) -> Pushes {
        use rand::Rng;
        let mut rng = crate::seeds::rng(seed, crate::seeds::Stream::Disturbance, 0);
        let pushes = if dofs.is_empty() || push == 0.0 {
            Vec::new()
        } else {
            (1..=steps / Self::PERIOD)
                .map(|k| {
                    let dof = dofs[rng.random_range(0..dofs.len())];
                    let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                    (k * Self::PERIOD, dof, sign * push)
                })
                .collect()
        };
        Pushes { pushes }
    }

    /// Writes the push of control step `step` into `data`'s `qfrc_applied` (which the caller
    /// cleared).
    pub fn apply(&self, step: usize, data: &mut Data) {
        for &(at, dof, f) in &self.pushes {
            if (at..at + Self::DURATION).contains(&step) {
                data.qfrc_applied_mut()[dof] = f;
            }
        }
    }
}

/// Gaussian sensor noise added to every qpos and qvel entry of the planner's state.
#[derive(Debug, Clone)]
pub struct SensorNoise {
    normal: Option<rand_distr::Normal<f64>>,
    rng: rand_chacha::ChaCha8Rng,
}

impl SensorNoise {
    /// Noise of standard deviation `std` (no noise unless finite and > 0; the config loader
    /// refuses a negative or non-finite value before it gets here).
    pub fn new(seed: u64, std: f64) -> SensorNoise {
        SensorNoise {
            normal: (std.is_finite() && std > 0.0)
                .then(|| rand_distr::Normal::new(0.0, std).expect("finite, > 0")),
            rng: crate::seeds::rng(seed, crate::seeds::Stream::Disturbance, 1),
        }
    }

    /// Adds the noise to `state`.
    pub fn apply(&mut self, state: &mut State) {
        use rand_distr::Distribution;
        if let Some(normal) = &self.normal {
            for v in state.qpos.iter_mut().chain(state.qvel.iter_mut()) {
                *v += normal.sample(&mut self.rng);
            }
        }
    }
}

/// Runs MPC against the simulator for `steps` control steps from the problem's start state.
/// `disturb(step, data)` may push the simulated system (write `qfrc_applied` /
/// `xfrc_applied`; they are cleared before each call); `observe(step, state)` may corrupt the
/// planner's copy of the state (sensor noise) before planning.
///
/// Errors: [`crate::sim::SimError`] from the simulator or planner.
pub fn run_mpc<R: Residual, RT: Residual>(
    model: &Model,
    mpc: &mut Mpc<'_, R, RT>,
    steps: usize,
    mut disturb: impl FnMut(usize, &mut Data),
    mut observe: impl FnMut(usize, &mut State),
) -> SimResult<MpcReport> {
    let problem = mpc.solver.problem();
    let substeps = problem.substeps;
    let nr = problem.running_residual.dim();
    let nrt = problem.terminal_residual.dim();
    let mut sim = Data::new(model)?;
    sim.restore_state(model, &problem.initial_state)?;
    let mut residual = vec![0.0; nr];
    let mut terminal_residual = vec![0.0; nrt];
    let mut observed = sim.state();
    let mut report = MpcReport {
        steps,
        cost: 0.0,
        realtime_factor: 0.0,
        qpos: Vec::with_capacity((steps + 1) * model.nq()),
        ctrl: Vec::with_capacity(steps * model.nu()),
        final_qvel: Vec::new(),
    };
    let start = Instant::now();
    let sim_start = sim.time();
    let mut ctrl = vec![0.0; model.nu()];
    for step in 0..steps {
        report.qpos.extend_from_slice(sim.qpos());
        sim.save_state(&mut observed);
        observe(step, &mut observed);
        if step > 0 {
            mpc.plan(&observed)?;
        }
        ctrl.copy_from_slice(mpc.action());
        sim.qfrc_applied_mut().fill(0.0);
        sim.xfrc_applied_mut().fill(0.0);
        disturb(step, &mut sim);
        let problem = mpc.solver.problem();
        let (running, running_residual) = (&problem.running, &problem.running_residual);
        let r = &mut residual;
        sim.control_step_observed(model, &ctrl, substeps, |m, d| {
            running_residual.eval(m, d, r)
        })?;
        report.cost += running.value(&residual);
        report.ctrl.extend_from_slice(&ctrl);
    }
    report.qpos.extend_from_slice(sim.qpos());
    report.final_qvel = sim.qvel().to_vec();
    sim.forward(model)?;
    let problem = mpc.solver.problem();
    problem
        .terminal_residual
        .eval(model, &sim, &mut terminal_residual);
    report.cost += problem.terminal.value(&terminal_residual);
    let wall = start.elapsed().as_secs_f64();
    report.realtime_factor = (sim.time() - sim_start) / wall.max(1e-12);
    Ok(report)
}

impl crate::settings::Validate for MpcSettings {
    fn validate(&self) -> Result<(), crate::settings::SettingError> {
        crate::settings::at_least("iterations_per_step", self.iterations_per_step, 1)?;
        self.ilqg.validate().map_err(|e| e.within("ilqg"))
    }
}

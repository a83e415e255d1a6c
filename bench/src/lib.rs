//! The in-process floor of docs/design.md §10 B1: the same Rust controller and plant as the FMUs, called
//! directly in one process (no FMI boundary, no dynamic loading), with the FMUs' semantics:
//! per communication step the controller samples the plant state and commits, then the plant
//! integrates one step with the held voltages.

use dynamics::reference::{DEFAULT_OMEGA, DEFAULT_PSI_AMP, DEFAULT_THETA_AMP, Reference};
use dynamics::{
    DormandPrince, Helicopter, HelicopterParams, IntegratorSettings, SinusoidalReference,
};
use learning_controller::{
    ControllerConfig, LearningController, MismatchFactors, Network, controller_model,
};
use std::path::{Path, PathBuf};

/// The seed-42 network shipped under `tests/data/reference/`.
pub fn seed42_network_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/reference/seed42_network.json")
}

/// The original scenario's controller (mismatch M 1.2, Jy 0.2, Jp 0.1, Kpy 1.35, Kyy 0.4,
/// seed-42 network), learning on or off.
pub fn original_controller(learning: bool) -> anyhow::Result<LearningController<Helicopter>> {
    let mut config = ControllerConfig::helicopter_default();
    config.learning = learning;
    let model = controller_model(
        &HelicopterParams::default(),
        &MismatchFactors::original_scenario(),
    )?;
    let network = Network::from_json_file(seed42_network_path())?;
    Ok(LearningController::new(model, config, network)?)
}

/// Result of a floor run.
pub struct FloorRun {
    /// Plant state at `t_end`.
    pub final_state: [f64; 4],
    /// Number of communication steps.
    pub steps: usize,
}

/// Run the closed loop in-process for `steps` steps of `h` (t_k = k·h).
pub fn run_floor(learning: bool, steps: usize, h: f64) -> anyhow::Result<FloorRun> {
    let mut controller = original_controller(learning)?;
    let plant = Helicopter::new(HelicopterParams::default());
    let mut integrator = DormandPrince::<4>::new(IntegratorSettings::default())?;
    let reference =
        SinusoidalReference::helicopter(DEFAULT_THETA_AMP, DEFAULT_PSI_AMP, DEFAULT_OMEGA);
    let (mut xd, mut dxd, mut ddxd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    let mut x = [0.0; 4];
    let tau = [0.0; 2];
    for k in 0..steps {
        let t = k as f64 * h;
        reference.sample(t, &mut xd, &mut dxd, &mut ddxd);
        let out = controller.compute(t, &x, &xd, &dxd, &ddxd)?;
        let u = [out.u[0], out.u[1]];
        controller.commit()?;
        plant.integrate(&mut integrator, t, &mut x, &u, &tau, h)?;
    }
    Ok(FloorRun {
        final_state: x,
        steps,
    })
}

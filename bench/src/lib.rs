//! The in-process floor of docs/design.md §10 B1: the same Rust controller and plant as the FMUs, called
//! directly in one process (no FMI boundary, no dynamic loading), with the FMUs' semantics:
//! per communication step the controller samples the plant state and commits, then the plant
//! integrates one step with the held inputs. Generic over the environment.

use dynamics::integrator::{Integrate, StateArray};
use dynamics::{IntegratorSettings, Reference};
use environments::environment::{Environment, nominal};
use environments::{Model, believed_model, demo_factors};
use learning_controller::{LearningController, Network};
use std::path::{Path, PathBuf};

/// The seed-42 network shipped under `tests/data/reference/` (the helicopter's original).
pub fn seed42_network_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/reference/seed42_network.json")
}

/// The demo scenario's controller of `E` (its mismatch factors, its default constants),
/// learning on or off, with the network from `network_file` or else the random network of
/// seed 42 (as the FMU's defaults).
pub fn demo_controller<E: Environment>(
    learning: bool,
    network_file: Option<&Path>,
) -> anyhow::Result<LearningController<Model<E>>> {
    let mut config = E::controller();
    config.learning = learning;
    let model =
        believed_model::<E>(&nominal::<E>(), &demo_factors::<E>()).map_err(anyhow::Error::msg)?;
    let network = match network_file {
        Some(path) => Network::from_json_file(path)?,
        None => Network::random(
            42,
            config.nc,
            config.na,
            &config.critic_bounds,
            &config.actor_bounds,
            E::POSITIONS.len(),
        )?,
    };
    Ok(LearningController::new(model, config, network)?)
}

/// Result of a floor run.
pub struct FloorRun {
    /// Plant state at `t_end`.
    pub final_state: Vec<f64>,
    /// Number of communication steps.
    pub steps: usize,
}

/// Run the closed loop of `E` in-process for `steps` steps of `h` (t_k = k·h), from the
/// environment's initial state, with its default reference.
pub fn run_floor<E: Environment>(
    learning: bool,
    network_file: Option<&Path>,
    steps: usize,
    h: f64,
) -> anyhow::Result<FloorRun> {
    let mut controller = demo_controller::<E>(learning, network_file)?;
    let plant = Model::<E>::new(nominal::<E>());
    let mut integrator =
        <E::State as StateArray>::Integrator::with_settings(IntegratorSettings::default())?;
    let reference = E::reference();
    let (n, m) = (E::POSITIONS.len(), E::INPUTS.len());
    let (mut xd, mut dxd, mut ddxd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut u = vec![0.0; m];
    let d = vec![0.0; E::DISTURBANCES.len()];
    let mut x = E::initial_state();
    for k in 0..steps {
        let t = k as f64 * h;
        reference.sample(t, &mut xd, &mut dxd, &mut ddxd);
        let out = controller.compute(t, x.as_ref(), &xd, &dxd, &ddxd)?;
        u.copy_from_slice(out.u.as_slice());
        controller.commit()?;
        plant.integrate(&mut integrator, t, &mut x, &u, &d, h)?;
    }
    Ok(FloorRun {
        final_state: x.as_ref().to_vec(),
        steps,
    })
}

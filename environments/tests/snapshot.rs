//! Saving and restoring the helicopter controller (its committed state alone, or the whole
//! controller through serde) reproduces the run bit for bit.

use dynamics::{DormandPrince, IntegratorSettings, Reference};
use environments::environment::{Environment, nominal};
use environments::{Helicopter, Model, believed_model, demo_factors};
use learning_controller::{ControllerConfig, LearningController, Network, Outputs};

const H: f64 = 0.001;

/// Runs samples `from..to` of the closed loop starting at plant state `x`; returns the outputs.
fn run(
    c: &mut LearningController<Model<Helicopter>>,
    x: &mut [f64; 4],
    from: usize,
    to: usize,
) -> Vec<Outputs> {
    let plant = Model::<Helicopter>::new(nominal::<Helicopter>());
    let reference = Helicopter::reference();
    let mut integrator = DormandPrince::<4>::new(IntegratorSettings::default()).unwrap();
    let (mut xd, mut dxd, mut ddxd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    let mut outs = Vec::new();
    for k in from..to {
        let t = k as f64 * H;
        reference.sample(t, &mut xd, &mut dxd, &mut ddxd);
        let out = c
            .compute_with_interval(t, H, x, &xd, &dxd, &ddxd)
            .unwrap()
            .clone();
        c.commit().unwrap();
        let u = [out.u[0], out.u[1]];
        plant
            .integrate(&mut integrator, t, x, &u, &[0.0, 0.0], H)
            .unwrap();
        outs.push(out);
    }
    outs
}

#[test]
fn state_and_whole_controller_round_trip_bit_exactly() {
    let config = ControllerConfig::helicopter_default();
    let network = Network::random(
        7,
        config.nc,
        config.na,
        &config.critic_bounds,
        &config.actor_bounds,
        2,
    )
    .unwrap();
    let model =
        believed_model::<Helicopter>(&nominal::<Helicopter>(), &demo_factors::<Helicopter>())
            .unwrap();
    let mut c = LearningController::new(model, config, network).unwrap();
    let mut x = [0.0; 4];
    run(&mut c, &mut x, 0, 500);

    let state_json = serde_json::to_string(c.state()).unwrap();
    let whole_json = serde_json::to_string(&c).unwrap();
    let x_saved = x;
    let first = run(&mut c, &mut x, 500, 1000);

    c.restore_state(&serde_json::from_str(&state_json).unwrap())
        .unwrap();
    let mut x2 = x_saved;
    assert_eq!(run(&mut c, &mut x2, 500, 1000), first);

    let mut d: LearningController<Model<Helicopter>> = serde_json::from_str(&whole_json).unwrap();
    let mut x3 = x_saved;
    assert_eq!(run(&mut d, &mut x3, 500, 1000), first);
    assert_eq!(x3, x);
}

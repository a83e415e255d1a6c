//! Every shipped environment's demo scenario, run in-process (the same controller and plant
//! code as its FMUs, sampled every 1 ms for 25 s): learning cuts the RMS tracking error at least
//! threefold on every position, and with learning on the error never reaches the barrier.
//! (The numbers through the FMUs and the orchestrator are in docs/environments.md.)

use dynamics::integrator::{Integrate, StateArray};
use dynamics::{IntegratorSettings, Reference};
use environments::environment::{Environment, nominal};
use environments::{Arm2, Attitude, Helicopter, Model, believed_model, demo_factors};
use learning_controller::{LearningController, Network};

/// RMS tracking error per position over the run, and whether any sample reached the barrier.
fn demo_run<E: Environment>(learning: bool, network: Option<Network>) -> (Vec<f64>, bool) {
    let mut config = E::controller();
    config.learning = learning;
    let n = E::POSITIONS.len();
    let network = network.unwrap_or_else(|| {
        Network::random(
            42,
            config.nc,
            config.na,
            &config.critic_bounds,
            &config.actor_bounds,
            n,
        )
        .unwrap()
    });
    let model = believed_model::<E>(&nominal::<E>(), &demo_factors::<E>()).unwrap();
    let mut controller = LearningController::new(model, config, network).unwrap();
    let plant = Model::<E>::new(nominal::<E>());
    let mut integrator =
        <E::State as StateArray>::Integrator::with_settings(IntegratorSettings::default()).unwrap();
    let reference = E::reference();
    let (mut xd, mut dxd, mut ddxd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let d = vec![0.0; E::DISTURBANCES.len()];
    let mut x = E::initial_state();
    let (steps, h) = (25_000, 1e-3);
    let mut sum_sq = vec![0.0; n];
    let mut barrier = false;
    for k in 0..=steps {
        let t = k as f64 * h;
        reference.sample(t, &mut xd, &mut dxd, &mut ddxd);
        let out = controller.compute(t, x.as_ref(), &xd, &dxd, &ddxd).unwrap();
        barrier |= out.barrier_reached;
        for (s, z) in sum_sq.iter_mut().zip(out.z1.iter()) {
            *s += z * z;
        }
        let u = out.u.as_slice().to_vec();
        controller.commit().unwrap();
        if k < steps {
            plant
                .integrate(&mut integrator, t, &mut x, &u, &d, h)
                .unwrap();
        }
    }
    let rms = sum_sq
        .iter()
        .map(|s| (s / (steps + 1) as f64).sqrt())
        .collect();
    (rms, barrier)
}

fn assert_learning_wins<E: Environment>(network: Option<Network>) {
    let (on, barrier_on) = demo_run::<E>(true, network.clone());
    let (off, _) = demo_run::<E>(false, network);
    for (q, (on, off)) in E::POSITIONS.iter().zip(on.iter().zip(&off)) {
        eprintln!(
            "{} {}: RMS error off {off:.3e}, on {on:.3e}, ratio {:.1}",
            E::NAME,
            q.name,
            off / on
        );
        assert!(
            off / on >= 3.0,
            "{}: learning cuts the {} error only {:.2}×",
            E::NAME,
            q.name,
            off / on
        );
    }
    assert!(
        !barrier_on,
        "{}: the error reached the barrier with learning on",
        E::NAME
    );
}

#[test]
fn helicopter_learning_wins_threefold() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/data/reference/seed42_network.json"
    );
    assert_learning_wins::<Helicopter>(Some(Network::from_json_file(path).unwrap()));
}

#[test]
fn arm2_learning_wins_threefold() {
    assert_learning_wins::<Arm2>(None);
}

#[test]
fn attitude_learning_wins_threefold() {
    assert_learning_wins::<Attitude>(None);
}

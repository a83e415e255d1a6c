//! The controller's per-sample work does not allocate: `compute`, `compute_with_interval`,
//! `commit`, `held_outputs`, `discard`, `reset` and `restore_state` are counted with a counting
//! global allocator (this test binary only).

use fmi2::testing::{CountingAllocator, allocations_on_this_thread};

use dynamics::{DormandPrince, IntegratorSettings, Reference};
use environments::environment::{Environment, nominal};
use environments::{Helicopter, Model, believed_model, demo_factors};
use learning_controller::{ControllerConfig, LearningController, Network};

/// Counts allocations of the current thread (other test threads do not disturb the count).
#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

fn allocations() -> u64 {
    allocations_on_this_thread()
}

#[test]
fn the_counter_counts() {
    let before = allocations();
    let v = std::hint::black_box(vec![1.0f64; 8]);
    assert!(allocations() > before);
    drop(v);
}

#[test]
fn a_closed_loop_step_does_not_allocate() {
    let config = ControllerConfig::helicopter_default();
    let network = Network::random(
        42,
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
    let mut controller = LearningController::new(model, config, network).unwrap();
    let plant = Model::<Helicopter>::new(nominal::<Helicopter>());
    let reference = Helicopter::reference();
    let mut integrator = DormandPrince::<4>::new(IntegratorSettings::default()).unwrap();
    let saved = controller.state().clone();

    let mut x = [0.0; 4];
    let (mut xd, mut dxd, mut ddxd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    let h = 0.001;
    let mut controller_allocations = 0;
    let mut plant_allocations = 0;
    for k in 0..2000 {
        let t = k as f64 * h;
        let before = allocations();
        reference.sample(t, &mut xd, &mut dxd, &mut ddxd);
        // Tentative twice (the FMU may be asked several times), a discard, then the commit.
        controller.compute(t, &x, &xd, &dxd, &ddxd).unwrap();
        controller.discard();
        let u = {
            let out = controller
                .compute_with_interval(t, h, &x, &xd, &dxd, &ddxd)
                .unwrap();
            [out.u[0], out.u[1]]
        };
        controller.commit().unwrap();
        let held = controller.held_outputs();
        assert!(held.u.iter().all(|v| v.is_finite()));
        if k == 1000 {
            controller.reset();
            controller.restore_state(&saved).unwrap();
        }
        controller_allocations += allocations() - before;

        let before = allocations();
        plant
            .integrate(&mut integrator, t, &mut x, &u, &[0.0, 0.0], h)
            .unwrap();
        plant_allocations += allocations() - before;
    }
    assert_eq!(controller_allocations, 0, "the controller allocated");
    assert_eq!(plant_allocations, 0, "the plant integration allocated");
}

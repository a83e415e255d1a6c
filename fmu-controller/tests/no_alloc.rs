//! The controller's per-sample work does not allocate: `compute`, `compute_with_interval`,
//! `commit`, `held_outputs`, `discard`, `reset` and `restore_state` are counted with a counting
//! global allocator (this test binary only).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use dynamics::{
    DormandPrince, Helicopter, HelicopterParams, IntegratorSettings, Reference, SinusoidalReference,
};
use learning_controller::{
    ControllerConfig, LearningController, MismatchFactors, Network, controller_model,
};

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

/// Counts allocations of the current thread (other test threads do not disturb the count).
struct Counting;

// SAFETY: every call is forwarded unchanged to the system allocator; the counter is a
// const-initialised thread-local `Cell` without destructor, so touching it never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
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
    let model = controller_model(
        &HelicopterParams::default(),
        &MismatchFactors::original_scenario(),
    )
    .unwrap();
    let mut controller = LearningController::new(model, config, network).unwrap();
    let plant = Helicopter::default();
    let reference = SinusoidalReference::default();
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

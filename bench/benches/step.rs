//! docs/design.md §10 B2: where a step's time goes. Run with `cargo bench -p bench` (or through
//! `cargo xtask bench`, which also prints the end-to-end table).

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use dynamics::reference::Reference;
use dynamics::{DormandPrince, IntegratorSettings};
use environments::environment::{Environment, nominal};
use environments::{Helicopter, Model};
use nalgebra::DVector;

fn reference_at(t: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
    let r = Helicopter::reference();
    let (mut a, mut b, mut c) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    r.sample(t, &mut a, &mut b, &mut c);
    (a, b, c)
}

fn controller(c: &mut Criterion) {
    let x = [0.05, 0.2, 0.1, -0.3];
    let (xd, dxd, ddxd) = reference_at(0.5);
    // Control law only: the first sample does no learning update.
    let mut first =
        bench::demo_controller::<Helicopter>(true, Some(&bench::seed42_network_path())).unwrap();
    c.bench_function("control law (first sample, no learning)", |b| {
        b.iter(|| {
            black_box(first.compute(0.0, black_box(&x), &xd, &dxd, &ddxd).unwrap());
        })
    });
    // Learning update + control law: a controller with one committed sample.
    let mut ctl =
        bench::demo_controller::<Helicopter>(true, Some(&bench::seed42_network_path())).unwrap();
    ctl.compute(0.0, &[0.0; 4], &xd, &dxd, &ddxd).unwrap();
    ctl.commit().unwrap();
    c.bench_function("controller step (learning update + control law)", |b| {
        b.iter(|| {
            black_box(ctl.compute(1e-3, black_box(&x), &xd, &dxd, &ddxd).unwrap());
        })
    });
    let net = learning_controller::Network::from_json_file(bench::seed42_network_path()).unwrap();
    let mut h = DVector::zeros(net.na());
    c.bench_function("RBF basis, 64 actor nodes", |b| {
        b.iter(|| {
            learning_controller::rbf::rbf_basis(black_box(&x), &net.actor_centers, 20.0, &mut h)
        })
    });
    // The same layer through the platform's scalar `exp` (the reference form, within 1 ulp):
    // what the crate's own vectorised `exp` saves.
    c.bench_function("RBF basis, 64 actor nodes (platform exp, reference)", |b| {
        b.iter(|| {
            learning_controller::rbf::rbf_basis_libm(
                black_box(&x),
                &net.actor_centers,
                20.0,
                &mut h,
            )
        })
    });
}

fn plant(c: &mut Criterion) {
    let plant = Model::<Helicopter>::new(nominal::<Helicopter>());
    let mut integrator = DormandPrince::<4>::new(IntegratorSettings::default()).unwrap();
    let u = [10.0, 30.0];
    c.bench_function("plant integration, one 1 ms step", |b| {
        b.iter(|| {
            let mut x = [0.05, 0.2, 0.1, -0.3];
            plant
                .integrate(&mut integrator, 0.5, &mut x, &u, &[0.0; 2], 1e-3)
                .unwrap();
            black_box(x)
        })
    });
    // As in a simulation loop: each step starts where the previous one ended, with the same
    // integrator (restarted every 1000 steps to stay near the reference trajectory's range).
    let (mut x, mut k) = ([0.05, 0.2, 0.1, -0.3], 0u64);
    let u = [2.0, 3.0];
    c.bench_function("plant integration, one 1 ms step, continuing", |b| {
        b.iter(|| {
            if k % 1000 == 0 {
                x = [0.05, 0.2, 0.1, -0.3];
            }
            plant
                .integrate(
                    &mut integrator,
                    k as f64 * 1e-3,
                    &mut x,
                    &u,
                    &[0.0; 2],
                    1e-3,
                )
                .unwrap();
            k += 1;
            black_box(x)
        })
    });
}

fn fmi_exchange(c: &mut Criterion) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let path = root.join("target/fmu/HelicopterPlant.fmu");
    let Ok(fmu) = fmi2::import::Fmu::open(&path) else {
        eprintln!(
            "skipping the FMI exchange benchmark: {} missing (cargo xtask fmu)",
            path.display()
        );
        return;
    };
    let mut inst = fmu.instantiate("bench", false).unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let inputs = [
        fmu.value_reference("Vp").unwrap(),
        fmu.value_reference("Vy").unwrap(),
    ];
    let outputs: Vec<u32> = ["theta", "psi", "dtheta", "dpsi"]
        .iter()
        .map(|n| fmu.value_reference(n).unwrap())
        .collect();
    let mut k = 0u64;
    let mut x = [0.0; 4];
    c.bench_function("FMI exchange: set 2 + get 4 + doStep (plant)", |b| {
        b.iter(|| {
            inst.set_real(&inputs, &[1.0, 2.0]).unwrap();
            inst.do_step(k as f64 * 1e-3, 1e-3, true).unwrap();
            inst.get_real(&outputs, &mut x).unwrap();
            k += 1;
        })
    });
}

criterion_group!(benches, controller, plant, fmi_exchange);
criterion_main!(benches);

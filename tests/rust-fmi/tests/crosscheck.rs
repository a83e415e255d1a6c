//! Our FMUs under the rust-fmi importer (`fmi` crate 0.8, FMI 2.0 co-simulation): they must
//! parse with its (strict) model-description reader, load, initialize and step.

use std::ffi::CString;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::traits::{FmiImport, FmiStatus};
use rust_fmi_crosscheck::{fmu_path, repo_root};

fn vr(import: &Fmi2Import, name: &str) -> u32 {
    import
        .model_description()
        .model_variable_by_name(name)
        .unwrap_or_else(|e| panic!("variable {name}: {e}"))
        .value_reference
}

fn get(inst: &mut InstanceCS, vrs: &[u32]) -> Vec<f64> {
    let mut v = vec![f64::NAN; vrs.len()];
    inst.get_real(vrs, &mut v).expect("fmi2GetReal");
    v
}

fn init(inst: &mut InstanceCS) {
    Common::setup_experiment(inst, None, 0.0, None).expect("fmi2SetupExperiment");
    Common::enter_initialization_mode(inst).expect("fmi2EnterInitializationMode");
}

const H: f64 = 0.001;

/// Linear pendulum-with-damping estimate of the plant from rest at θ = ψ = 0 under constant
/// voltages, docs/design.md §2 with cos θ ≈ 1, sin θ ≈ 0 (|θ| stays below 0.02 rad over 0.1 s, so the
/// neglected terms — 1 − cos θ, the ψ̇² and ψ̇·θ̇ couplings — are below 1e-3 relative): each axis is `x'' = a − c·x'` with
/// `a = (drift + G·u)` at the start and `c` the viscous coefficient over the inertia, so
/// `x(t) = (a/c)·(t − (1 − e^{−ct})/c)`.
fn linear_estimate(vp: f64, vy: f64, t: f64) -> (f64, f64) {
    let (jp, jy, dp, dy) = (0.0215, 0.0237, 0.0171, 0.232);
    let (kpp, kpy, kyp, kyy) = (0.0015, 0.0021, -0.0027, 0.0014);
    let (lcm, m, g) = (0.0071, 1.075, 9.81);
    let beta1 = jp + m * lcm * lcm;
    let gamma1 = jy + m * lcm * lcm;
    let a_theta = (-m * g * lcm + kpp * vp + kpy * vy) / beta1;
    let a_psi = (kyp * vp + kyy * vy) / gamma1;
    let x = |a: f64, c: f64| (a / c) * (t - (1.0 - (-c * t).exp()) / c);
    (x(a_theta, dp / beta1), x(a_psi, dy / gamma1))
}

#[test]
fn plant_loads_and_steps_in_rust_fmi() {
    let import: Fmi2Import = fmi::import::from_path(fmu_path("HelicopterPlant"))
        .expect("rust-fmi cannot import HelicopterPlant.fmu");
    let md = import.model_description();
    assert_eq!(md.fmi_version, "2.0");
    assert_eq!(
        md.co_simulation
            .as_ref()
            .map(|cs| cs.model_identifier.as_str()),
        Some("HelicopterPlant")
    );
    let state = ["theta", "psi", "dtheta", "dpsi"].map(|n| vr(&import, n));
    let inputs = [vr(&import, "Vp"), vr(&import, "Vy")];

    let mut inst = import
        .instantiate_cs("plant", false, false)
        .expect("fmi2Instantiate");
    init(&mut inst);
    Common::exit_initialization_mode(&mut inst).expect("fmi2ExitInitializationMode");
    assert_eq!(
        get(&mut inst, &state),
        vec![0.0; 4],
        "initial state = the <state>_0 defaults (0)"
    );

    let (vp, vy) = (2.5, -1.5);
    inst.set_real(&inputs, &[vp, vy])
        .expect("fmi2SetReal(Vp, Vy)");
    let mut saved = None;
    let mut at_50 = Vec::new();
    for k in 0..100 {
        if k == 50 {
            let s = inst.get_fmu_state().expect("fmi2GetFMUstate");
            at_50 = get(&mut inst, &state);
            saved = Some(inst.serialize_fmu_state(&s).expect("fmi2SerializeFMUstate"));
        }
        inst.do_step(k as f64 * H, H, true).expect("fmi2DoStep");
    }
    let x = get(&mut inst, &state);
    println!("rust-fmi: plant state after 100 steps of 1 ms: {x:?}");
    assert!(x.iter().all(|v| v.is_finite()), "{x:?}");

    let (theta_est, psi_est) = linear_estimate(vp, vy, 0.1);
    println!("linear estimate: theta {theta_est:e}, psi {psi_est:e}");
    // The nose falls (gravity beats the pitch motor at 2.5 V) and the yaw turns negative.
    assert!(
        x[0] < 0.0 && x[2] < 0.0 && x[1] < 0.0 && x[3] < 0.0,
        "{x:?}"
    );
    assert!(
        (x[0] - theta_est).abs() <= 2e-3 * theta_est.abs(),
        "theta(0.1) = {} vs estimate {theta_est}",
        x[0]
    );
    assert!(
        (x[1] - psi_est).abs() <= 2e-3 * psi_est.abs(),
        "psi(0.1) = {} vs estimate {psi_est}",
        x[1]
    );

    // A serialized state restores everything: the second half replays bit for bit.
    let bytes = saved.expect("state saved at step 50");
    let restored = inst
        .deserialize_fmu_state(&bytes)
        .expect("fmi2DeSerializeFMUstate");
    inst.set_fmu_state(&restored).ok().expect("fmi2SetFMUstate");
    assert_eq!(get(&mut inst, &state), at_50);
    for k in 50..100 {
        inst.do_step(k as f64 * H, H, true).expect("fmi2DoStep");
    }
    let replay = get(&mut inst, &state);
    assert_eq!(
        replay.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        x.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        "replay after restoring the state differs"
    );

    // h <= 0 is an error (docs/design.md §4), reported as such through this importer too.
    assert!(inst.do_step(0.1, 0.0, true).is_err());
    Common::terminate(&mut inst).ok();
}

/// Vp, Vy of the reference's first row (state 0 at t = 0, the original mismatch scenario).
fn reference_first_voltages() -> (f64, f64) {
    let path = repo_root().join("tests/data/reference/default_on/trajectory.csv");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let row: Vec<f64> = lines
        .next()
        .expect("first row")
        .split(',')
        .map(|s| s.parse().expect("number"))
        .collect();
    let col = |name: &str| row[header.iter().position(|h| *h == name).expect(name)];
    assert_eq!(col("t"), 0.0);
    (col("Vp"), col("Vy"))
}

#[test]
fn controller_loads_and_steps_in_rust_fmi() {
    let import: Fmi2Import = fmi::import::from_path(fmu_path("LearningController"))
        .expect("rust-fmi cannot import LearningController.fmu");
    assert!(
        import.resource_path().join("seed42_network.json").is_file(),
        "the controller FMU ships resources/seed42_network.json"
    );
    let state_in = ["theta", "psi", "dtheta", "dpsi"].map(|n| vr(&import, n));
    let out = [vr(&import, "Vp"), vr(&import, "Vy")];
    let network_file = vr(&import, "network_file");
    let mismatch = [
        ("mismatch.M", 1.2),
        ("mismatch.Jy", 0.2),
        ("mismatch.Jp", 0.1),
        ("mismatch.Kpy", 1.35),
        ("mismatch.Kyy", 0.4),
    ];

    let mut inst = import
        .instantiate_cs("controller", false, false)
        .expect("fmi2Instantiate");
    inst.set_string(
        &[network_file],
        &[CString::new("seed42_network.json").unwrap()],
    )
    .expect("fmi2SetString(network_file)");
    for (name, value) in mismatch {
        inst.set_real(&[vr(&import, name)], &[value])
            .unwrap_or_else(|e| panic!("fmi2SetReal({name}): {e}"));
    }
    init(&mut inst);
    inst.set_real(&state_in, &[0.0; 4])
        .expect("fmi2SetReal(state)");
    Common::exit_initialization_mode(&mut inst).expect("fmi2ExitInitializationMode");
    let mut s = [CString::default()];
    inst.get_string(&[network_file], &mut s)
        .expect("fmi2GetString");
    assert_eq!(s[0].to_str().unwrap(), "seed42_network.json");

    let u0 = get(&mut inst, &out);
    inst.do_step(0.0, H, true).expect("fmi2DoStep");
    // No new sample since the step: the controller holds the voltages of t = 0.
    let u1 = get(&mut inst, &out);
    println!("rust-fmi: controller voltages at t = 0: {u0:?}, held after one step: {u1:?}");
    assert!(u0.iter().chain(&u1).all(|v| v.is_finite()));
    assert_eq!(u0, u1);
    let (vp, vy) = reference_first_voltages();
    assert!(
        (u0[0] - vp).abs() <= 1e-9,
        "Vp(0) = {} vs reference {vp}",
        u0[0]
    );
    assert!(
        (u0[1] - vy).abs() <= 1e-9,
        "Vy(0) = {} vs reference {vy}",
        u0[1]
    );

    // A new sample (the state after the step) gives new, finite, bounded voltages.
    inst.set_real(&state_in, &[-5e-8, 7e-7, -1e-4, 1.4e-3])
        .expect("fmi2SetReal(state)");
    let u2 = get(&mut inst, &out);
    assert!(
        u2.iter().all(|v| v.is_finite() && v.abs() <= 50.0),
        "{u2:?}"
    );
    assert_ne!(u2, u1);
    inst.do_step(H, H, true).expect("fmi2DoStep");
    Common::terminate(&mut inst).ok();
}

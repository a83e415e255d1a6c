//! The [`FmuSlave`] adapter on the real packaged plant FMU (`cargo xtask fmu` first).

use std::path::{Path, PathBuf};

use fmi2::import::Fmu;
use orchestrator::fmu_slave::FmuSlave;
use orchestrator::slave::{FailStatus, Slave};

fn plant_fmu() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmu/HelicopterPlant.fmu");
    assert!(
        p.is_file(),
        "{} is missing: build the FMUs first with `cargo xtask fmu`",
        p.display()
    );
    p
}

fn vr(s: &FmuSlave, name: &str) -> u32 {
    s.model_info().variable(name).unwrap().value_reference
}

#[test]
fn saved_states_restore_bit_identical_trajectories_and_errors_carry_the_log() {
    let fmu = Fmu::open(plant_fmu()).unwrap();
    let mut s = FmuSlave::new(&fmu, "plant", false).unwrap();
    let (vp, vy) = (vr(&s, "Vp"), vr(&s, "Vy"));
    let state: Vec<u32> = ["theta", "psi", "dtheta", "dpsi"]
        .iter()
        .map(|n| vr(&s, n))
        .collect();
    s.setup_experiment(0.0, Some(1.0), None).unwrap();
    s.set_real(&[vp, vy], &[5.0, 20.0]).unwrap();
    s.enter_initialization_mode().unwrap();
    s.exit_initialization_mode().unwrap();
    let h = 1e-3;
    for k in 0..100 {
        s.do_step(k as f64 * h, h).unwrap();
    }
    let saved = s.save_state().unwrap();
    let run = |s: &mut FmuSlave| -> Vec<f64> {
        for k in 100..200 {
            s.do_step(k as f64 * h, h).unwrap();
        }
        let mut x = vec![0.0; 4];
        s.get_real(&state, &mut x).unwrap();
        x
    };
    let first = run(&mut s);
    s.restore_state(saved).unwrap();
    let second = run(&mut s);
    assert_eq!(first, second);
    assert!(first[0] != 0.0);
    s.release_state(saved).unwrap();
    assert_eq!(
        s.restore_state(saved).unwrap_err().status,
        FailStatus::NotCalled
    );
    // A refused call comes back with function, status and the FMU's log lines.
    let e = s.do_step(0.2, -1.0).unwrap_err();
    assert_eq!(e.function, "fmi2DoStep");
    assert_eq!(e.status, FailStatus::Error);
    assert!(!e.log.is_empty(), "the FMU's message is quoted: {e}");
    assert!(e.to_string().contains("fmi2DoStep"), "{e}");
}

//! The [`FmuSlave`] adapter on the real packaged FMUs, and the master driving them directly
//! or wrapped in another [`Slave`] (the master has no FMU-specific path: both give the same
//! bits and the same errors).

use std::path::PathBuf;

use fmi2::import::Fmu;
use orchestrator::fmu_slave::FmuSlave;
use orchestrator::master::{Algorithm, Master, MasterError, RunSettings, SystemBuilder};
use orchestrator::results::TimeSeries;
use orchestrator::slave::{FailStatus, Slave, SlaveDescription, SlaveResult, Value};

mod common;

fn plant_fmu() -> PathBuf {
    common::fmu("HelicopterPlant")
}

fn vr(s: &FmuSlave, name: &str) -> u32 {
    s.description().variable(name).unwrap().value_reference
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

fn controller_fmu() -> PathBuf {
    common::fmu("LearningController")
}

/// An [`FmuSlave`] wrapped in another [`Slave`] that forwards every call.
struct TraitOnly(FmuSlave);

impl Slave for TraitOnly {
    fn description(&self) -> &SlaveDescription {
        self.0.description()
    }
    fn setup_experiment(&mut self, start: f64, stop: Option<f64>, tol: Option<f64>) -> SlaveResult {
        self.0.setup_experiment(start, stop, tol)
    }
    fn enter_initialization_mode(&mut self) -> SlaveResult {
        self.0.enter_initialization_mode()
    }
    fn exit_initialization_mode(&mut self) -> SlaveResult {
        self.0.exit_initialization_mode()
    }
    fn do_step(&mut self, t: f64, h: f64) -> SlaveResult {
        self.0.do_step(t, h)
    }
    fn terminate(&mut self) -> SlaveResult {
        self.0.terminate()
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> SlaveResult {
        self.0.get_real(vrs, values)
    }
    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> SlaveResult {
        self.0.get_integer(vrs, values)
    }
    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> SlaveResult {
        self.0.get_boolean(vrs, values)
    }
    fn get_string(&mut self, vrs: &[u32], values: &mut [String]) -> SlaveResult {
        self.0.get_string(vrs, values)
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult {
        self.0.set_real(vrs, values)
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult {
        self.0.set_integer(vrs, values)
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult {
        self.0.set_boolean(vrs, values)
    }
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult {
        self.0.set_string(vrs, values)
    }
}

/// The helicopter loop with the packaged FMUs, seen directly (`trait_only` false) or only
/// through the trait, with `plant_starts` applied to the plant.
fn helicopter(trait_only: bool, algorithm: Algorithm, plant_starts: &[(&str, Value)]) -> Master {
    let plant = Fmu::open(plant_fmu()).unwrap();
    let controller = Fmu::open(controller_fmu()).unwrap();
    let wrap = |s: FmuSlave| -> Box<dyn Slave> {
        if trait_only {
            Box::new(TraitOnly(s))
        } else {
            Box::new(s)
        }
    };
    let mut sys = SystemBuilder::new();
    sys.add_component(
        "plant",
        wrap(FmuSlave::new(&plant, "plant", false).unwrap()),
    )
    .unwrap();
    let c = FmuSlave::new(&controller, "controller", false).unwrap();
    sys.add_component("controller", wrap(c)).unwrap();
    for x in ["theta", "psi", "dtheta", "dpsi"] {
        sys.connect("plant", x, "controller", x).unwrap();
    }
    for u in ["Vp", "Vy"] {
        sys.connect("controller", u, "plant", u).unwrap();
    }
    for (name, value) in plant_starts {
        sys.set_start("plant", name, value.clone()).unwrap();
    }
    sys.build(algorithm).unwrap()
}

const EXPERIMENT: RunSettings = RunSettings {
    start: 0.0,
    stop: 0.3,
    step: 1e-3,
    tolerance: None,
};

#[test]
fn a_wrapped_fmu_slave_gives_the_same_bits() {
    for algorithm in [Algorithm::GaussSeidel, Algorithm::Jacobi] {
        let run = |trait_only: bool| {
            let mut every = TimeSeries::new();
            let mut third = TimeSeries::every(3);
            helicopter(trait_only, algorithm, &[])
                .run(&EXPERIMENT, &mut [&mut every, &mut third])
                .unwrap();
            (every, third)
        };
        let (direct, trait_path) = (run(false), run(true));
        for (d, t) in [(&direct.0, &trait_path.0), (&direct.1, &trait_path.1)] {
            assert_eq!(d.labels, t.labels);
            assert_eq!(d.steps, t.steps);
            for label in &d.labels {
                let (a, b) = (d.column(label).unwrap(), t.column(label).unwrap());
                let same = a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(same, "{algorithm}: {label} differs");
            }
        }
        assert_eq!(direct.0.steps.len(), 301);
        assert!(direct.0.column("plant.theta").unwrap()[300] != 0.0);
    }
}

#[test]
fn a_failing_step_reads_the_same_wrapped_or_not() {
    let starts = [("max_internal_steps", Value::Integer(1))];
    let fail = |trait_only: bool| {
        let mut series = TimeSeries::new();
        helicopter(trait_only, Algorithm::GaussSeidel, &starts)
            .run(&EXPERIMENT, &mut [&mut series])
            .unwrap_err()
    };
    let (direct, trait_path) = (fail(false), fail(true));
    let MasterError::Slave {
        component,
        error,
        time,
    } = &direct
    else {
        panic!("{direct:?}")
    };
    assert_eq!((component.as_str(), *time), ("plant", 0.0));
    assert_eq!(
        (error.function, error.status),
        ("fmi2DoStep", FailStatus::Discard)
    );
    assert!(
        error
            .log
            .iter()
            .any(|l| l.contains("max_internal_steps = 1")),
        "{direct}"
    );
    assert_eq!(direct.to_string(), trait_path.to_string());
}

//! LearningController through its C ABI and our importer (the cdylib of this test build, opened
//! as an FMU): the sampling rule of docs/design.md §3, the interface of §4.2, parameter validation,
//! FMU state, and the robustness contract of §4.

use dynamics::{DormandPrince, IntegratorSettings};
use environments::environment::{Environment, nominal};
use environments::{Helicopter, Model, believed_model, demo_factors};
use fmi2::import::{ErrorStatus, Fmu, FmuInstance, Status};
use helicopter_controller::fmi2_exports::meta;
use std::path::{Path, PathBuf};

const STATE: [&str; 4] = ["theta", "psi", "dtheta", "dpsi"];
const OUTPUTS: [&str; 9] = [
    "Vp",
    "Vy",
    "fhat_theta",
    "fhat_psi",
    "J_hat",
    "phi",
    "residual_norm",
    "theta_d",
    "psi_d",
];

fn network_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/reference/seed42_network.json")
}

fn fmu() -> Fmu {
    let xml = meta().xml.to_str().unwrap();
    fmi2::testing::fmu_from_cdylib(
        Path::new(env!("CARGO_MANIFEST_DIR")),
        "helicopter_controller",
        "LearningController",
        xml,
        &[&network_file()],
    )
    .unwrap()
}

struct Controller {
    fmu: Fmu,
    inst: FmuInstance,
    state_vrs: Vec<u32>,
    out_vrs: Vec<u32>,
}

impl Controller {
    fn new(fmu: &Fmu, name: &str) -> Controller {
        let inst = fmu.instantiate(name, false).unwrap();
        let vrs = |names: &[&str]| {
            names
                .iter()
                .map(|n| fmu.value_reference(n).unwrap())
                .collect()
        };
        Controller {
            fmu: fmu.clone(),
            inst,
            state_vrs: vrs(&STATE),
            out_vrs: vrs(&OUTPUTS),
        }
    }

    /// The original scenario with the seed-42 network.
    fn original(fmu: &Fmu, name: &str, learning: bool) -> Controller {
        let mut c = Controller::new(fmu, name);
        c.set_str("network_file", "seed42_network.json");
        for (n, v) in [
            ("mismatch.M", 1.2),
            ("mismatch.Jy", 0.2),
            ("mismatch.Jp", 0.1),
            ("mismatch.Kpy", 1.35),
            ("mismatch.Kyy", 0.4),
        ] {
            c.set(n, v).unwrap();
        }
        let vr = fmu.value_reference("learning").unwrap();
        c.inst.set_boolean(&[vr], &[learning]).unwrap();
        c
    }

    fn set(&mut self, name: &str, v: f64) -> Result<Status, fmi2::import::FmiError> {
        let vr = self.fmu.value_reference(name).unwrap();
        self.inst.set_real(&[vr], &[v])
    }

    fn set_int(&mut self, name: &str, v: i32) {
        let vr = self.fmu.value_reference(name).unwrap();
        self.inst.set_integer(&[vr], &[v]).unwrap();
    }

    fn set_str(&mut self, name: &str, v: &str) {
        let vr = self.fmu.value_reference(name).unwrap();
        self.inst.set_string(&[vr], &[v]).unwrap();
    }

    fn init(&mut self) -> Result<Status, fmi2::import::FmiError> {
        self.inst.setup_experiment(None, 0.0, None).unwrap();
        self.inst.enter_initialization_mode().unwrap();
        self.inst.exit_initialization_mode()
    }

    fn set_state(&mut self, x: &[f64; 4]) {
        self.inst.set_real(&self.state_vrs, x).unwrap();
    }

    fn outputs(&self) -> [f64; 9] {
        let mut o = [0.0; 9];
        self.inst.get_real(&self.out_vrs, &mut o).unwrap();
        o
    }
}

/// The nominal helicopter integrated in-process, one communication step at a time.
struct Plant {
    model: Model<Helicopter>,
    x: [f64; 4],
}

impl Plant {
    fn new() -> Plant {
        Plant {
            model: Model::new(nominal::<Helicopter>()),
            x: [0.0; 4],
        }
    }
    fn step(&mut self, t: f64, h: f64, u: [f64; 2]) {
        let m = &self.model;
        DormandPrince::<4>::new(IntegratorSettings::default())
            .unwrap()
            .integrate(|_, x| m.derivative(x, &u, &[0.0, 0.0]), t, &mut self.x, h)
            .unwrap();
    }
}

/// Gauss–Seidel closed loop for `steps` steps of `h` from step `from`; `extra_gets` more
/// `fmi2GetReal` calls (and one redundant re-set of the inputs) per step. Returns the outputs
/// at every step, as bits.
fn closed_loop(
    c: &mut Controller,
    p: &mut Plant,
    from: usize,
    steps: usize,
    h: f64,
    extra_gets: usize,
) -> Vec<[u64; 9]> {
    let mut rows = Vec::new();
    for k in from..from + steps {
        let t = k as f64 * h;
        c.set_state(&p.x);
        let mut o = c.outputs();
        for _ in 0..extra_gets {
            c.set_state(&p.x);
            let again = c.outputs();
            assert_eq!(again.map(f64::to_bits), o.map(f64::to_bits));
            o = c.outputs();
        }
        rows.push(o.map(f64::to_bits));
        c.inst.do_step(t, h, true).unwrap();
        p.step(t, h, [o[0], o[1]]);
    }
    rows
}

#[test]
fn get_real_is_idempotent_between_steps() {
    let fmu = fmu();
    let mut a = Controller::original(&fmu, "once", true);
    a.init().unwrap();
    let once = closed_loop(&mut a, &mut Plant::new(), 0, 300, 1e-3, 0);
    let mut b = Controller::original(&fmu, "many", true);
    b.init().unwrap();
    let many = closed_loop(&mut b, &mut Plant::new(), 0, 300, 1e-3, 3);
    assert_eq!(once, many);
    // Learning happened: f̂ and the critic moved away from their initial zeros.
    let last = once.last().unwrap().map(f64::from_bits);
    assert!(last[2] != 0.0 && last[4] != 0.0, "{last:?}");
}

#[test]
fn the_first_sample_matches_the_reference_and_is_available_in_initialization_mode() {
    let fmu = fmu();
    let mut c = Controller::original(&fmu, "first", true);
    c.inst.setup_experiment(None, 0.0, None).unwrap();
    c.inst.enter_initialization_mode().unwrap();
    c.set_state(&[0.0; 4]);
    let o = c.outputs();
    // Row t = 0 of tests/data/reference/default_on/trajectory.csv.
    assert!((o[0] - 3.7621429348197957).abs() < 1e-12, "{o:?}");
    assert!((o[1] - 31.84125793910562).abs() < 1e-12, "{o:?}");
    assert_eq!(&o[2..7], &[0.0; 5]);
    assert!((o[8] - 0.2617993877991494).abs() < 1e-15);
}

#[test]
fn save_restore_reproduces_one_second_exactly_also_through_bytes() {
    let fmu = fmu();
    let mut c = Controller::original(&fmu, "state", true);
    c.init().unwrap();
    let mut p = Plant::new();
    closed_loop(&mut c, &mut p, 0, 500, 1e-3, 0);
    let saved = c.inst.get_fmu_state().unwrap();
    let bytes = c.inst.serialize_fmu_state(&saved).unwrap();
    let plant_at_save = p.x;
    let first = closed_loop(&mut c, &mut p, 500, 1000, 1e-3, 0);

    c.inst.set_fmu_state(&saved).unwrap();
    p.x = plant_at_save;
    assert_eq!(closed_loop(&mut c, &mut p, 500, 1000, 1e-3, 0), first);

    let mut other = Controller::original(&fmu, "copy", true);
    other.init().unwrap();
    let restored = other.inst.deserialize_fmu_state(&bytes).unwrap();
    other.inst.set_fmu_state(&restored).unwrap();
    p.x = plant_at_save;
    assert_eq!(closed_loop(&mut other, &mut p, 500, 1000, 1e-3, 0), first);
}

/// Issue 15 item 1: a state taken between `fmi2GetReal` and `fmi2DoStep` (a tentative result
/// pending) and restored through bytes must let the next step commit it, exactly as the state
/// restored in memory does: the same outputs at once, bit for bit, and the same continuation.
#[test]
fn a_state_taken_between_get_and_step_restores_through_bytes_too() {
    let fmu = fmu();
    let mut c = Controller::original(&fmu, "pending", true);
    c.init().unwrap();
    let mut p = Plant::new();
    closed_loop(&mut c, &mut p, 0, 200, 1e-3, 0);
    // The sampling cycle of step 200, stopped after the get: a tentative result is pending.
    c.set_state(&p.x);
    let at_save = c.outputs();
    let saved = c.inst.get_fmu_state().unwrap();
    let bytes = c.inst.serialize_fmu_state(&saved).unwrap();
    let t = 200.0 * 1e-3;
    let plant_at_save = p.x;
    c.inst.do_step(t, 1e-3, true).unwrap();
    p.step(t, 1e-3, [at_save[0], at_save[1]]);
    let first = closed_loop(&mut c, &mut p, 201, 300, 1e-3, 0);

    let mut copy = Controller::original(&fmu, "restored", true);
    copy.init().unwrap();
    let from_bytes = copy.inst.deserialize_fmu_state(&bytes).unwrap();
    c.inst.set_fmu_state(&saved).unwrap();
    copy.inst.set_fmu_state(&from_bytes).unwrap();
    for (how, other) in [("in memory", &mut c), ("through bytes", &mut copy)] {
        assert_eq!(
            other.outputs().map(f64::to_bits),
            at_save.map(f64::to_bits),
            "outputs right after the restore {how}"
        );
        other
            .inst
            .do_step(t, 1e-3, true)
            .unwrap_or_else(|e| panic!("step after the restore {how}: {e}"));
        p.x = plant_at_save;
        p.step(t, 1e-3, [at_save[0], at_save[1]]);
        assert_eq!(
            closed_loop(other, &mut p, 201, 300, 1e-3, 0),
            first,
            "{how}"
        );
    }
    // The step also commits without a get in between (the bytes restored, then stepped).
    let mut fresh = Controller::original(&fmu, "no-get", true);
    fresh.init().unwrap();
    let state = fresh.inst.deserialize_fmu_state(&bytes).unwrap();
    fresh.inst.set_fmu_state(&state).unwrap();
    fresh.inst.do_step(t, 1e-3, true).unwrap();
    p.x = plant_at_save;
    p.step(t, 1e-3, [at_save[0], at_save[1]]);
    assert_eq!(closed_loop(&mut fresh, &mut p, 201, 300, 1e-3, 0), first);
}

#[test]
fn bad_parameters_fail_initialization_with_a_message_naming_variable_and_value() {
    let fmu = fmu();
    let malformed = std::env::temp_dir().join(format!("malformed-{}.json", std::process::id()));
    std::fs::write(&malformed, "{ \"critic_centers\": [[1, 2], [3]] ").unwrap();
    type Case = (Box<dyn Fn(&mut Controller)>, &'static str);
    let cases: Vec<Case> = vec![
        (
            Box::new(|c| c.set("bc", 0.0).map(|_| ()).unwrap()),
            "bc = 0",
        ),
        (
            Box::new(|c| c.set("ba", -2.0).map(|_| ()).unwrap()),
            "ba = -2",
        ),
        (
            Box::new(|c| c.set("kb[2]", -1.0).map(|_| ()).unwrap()),
            "kb[2] = -1",
        ),
        (Box::new(|c| c.set_int("Nc", 0)), "Nc = 0"),
        (Box::new(|c| c.set_int("reference", 3)), "reference = 3"),
        (
            Box::new(|c| c.set_str("network_file", "no/such/file.json")),
            "network_file = \"no/such/file.json\"",
        ),
        (
            Box::new(move |c| c.set_str("network_file", malformed.to_str().unwrap())),
            "network_file",
        ),
        (
            Box::new(|c| {
                c.set_str("network_file", "seed42_network.json");
                c.set_int("Nc", 10);
            }),
            "Nc = 10 does not match network_file",
        ),
        // Issue 15 item 10: a device is refused before it is read (it used to allocate GBs).
        (
            Box::new(|c| c.set_str("network_file", "/dev/zero")),
            "network_file = \"/dev/zero\" (resolved to /dev/zero): network_file /dev/zero is \
             a character device, not a regular file; only regular files of at most 64 MiB",
        ),
    ];
    for (apply, needle) in cases {
        let mut c = Controller::new(&fmu, "bad");
        apply(&mut c);
        let err = c.init().unwrap_err();
        assert_eq!(err.status, ErrorStatus::Error);
        let text = err.to_string();
        assert!(text.contains(needle), "expected {needle:?} in: {text}");
    }
}

#[test]
fn a_non_finite_input_fails_the_step_and_leaves_the_committed_state() {
    let fmu = fmu();
    let mut c = Controller::original(&fmu, "nan", true);
    c.init().unwrap();
    let mut p = Plant::new();
    closed_loop(&mut c, &mut p, 0, 10, 1e-3, 0);
    let held = c.outputs();
    let saved = c.inst.get_fmu_state().unwrap();
    let bytes_before = c.inst.serialize_fmu_state(&saved).unwrap();
    let vr = c.state_vrs[2];
    assert!(matches!(
        c.inst.set_real(&[vr], &[f64::NAN]),
        Ok(Status::Warning)
    ));
    let err = c.inst.do_step(0.01, 1e-3, true).unwrap_err();
    assert_eq!(err.status, ErrorStatus::Error);
    assert!(
        err.to_string().contains("dtheta = NaN is not finite"),
        "{err}"
    );
    // The held outputs (readable in the Error state) are those of the last committed sample.
    assert_eq!(c.outputs().map(f64::to_bits), held.map(f64::to_bits));
    // Reset recovers the instance.
    c.inst.reset().unwrap();
    assert!(!bytes_before.is_empty());
}

#[test]
fn without_a_new_sample_a_step_holds_and_learning_spans_the_whole_interval() {
    let fmu = fmu();
    let mut c = Controller::original(&fmu, "hold", true);
    c.init().unwrap();
    let mut p = Plant::new();
    closed_loop(&mut c, &mut p, 0, 5, 1e-3, 0);
    // Step 5: inputs set, outputs computed and committed.
    c.set_state(&p.x);
    let u5 = c.outputs();
    c.inst.do_step(0.005, 1e-3, true).unwrap();
    p.step(0.005, 1e-3, [u5[0], u5[1]]);
    // Step 6: no inputs set (a Jacobi master reading right after a step): held voltages.
    assert_eq!(c.outputs().map(f64::to_bits), u5.map(f64::to_bits));
    c.inst.do_step(0.006, 1e-3, true).unwrap();
    p.step(0.006, 1e-3, [u5[0], u5[1]]);
    assert_eq!(c.outputs().map(f64::to_bits), u5.map(f64::to_bits));

    // The library controller fed samples at t = 0..5 ms and then 7 ms gives the same result.
    let mut lib = library_controller(true);
    let mut q = Plant::new();
    for k in 0..6 {
        let t = k as f64 * 1e-3;
        let u = lib_step(&mut lib, t, 1e-3, &q.x);
        q.step(t, 1e-3, u);
    }
    let u = lib.held_outputs().u.clone();
    q.step(0.006, 1e-3, [u[0], u[1]]);
    assert_eq!(q.x, p.x);
    let u7 = lib_step(&mut lib, 0.007, 1e-3 + 1e-3, &q.x);
    c.set_state(&p.x);
    let o = c.outputs();
    assert_eq!([o[0], o[1]], u7);
}

fn library_controller(
    learning: bool,
) -> learning_controller::LearningController<Model<Helicopter>> {
    use learning_controller::{ControllerConfig, Network};
    let mut config = ControllerConfig::helicopter_default();
    config.learning = learning;
    let model =
        believed_model::<Helicopter>(&nominal::<Helicopter>(), &demo_factors::<Helicopter>())
            .unwrap();
    let net = Network::from_json_file(network_file()).unwrap();
    learning_controller::LearningController::new(model, config, net).unwrap()
}

/// One committed library sample at `t` with learning interval `h` (the FMU passes the sum of
/// the communication step sizes since the last sample).
fn lib_step(
    c: &mut learning_controller::LearningController<Model<Helicopter>>,
    t: f64,
    h: f64,
    x: &[f64; 4],
) -> [f64; 2] {
    use dynamics::reference::Reference;
    let r = Helicopter::reference();
    let (mut xd, mut dxd, mut ddxd) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    r.sample(t, &mut xd, &mut dxd, &mut ddxd);
    let u = c
        .compute_with_interval(t, h, x, &xd, &dxd, &ddxd)
        .unwrap()
        .u
        .clone();
    c.commit().unwrap();
    [u[0], u[1]]
}

#[test]
fn variable_communication_steps_use_the_actual_interval_like_the_library() {
    let fmu = fmu();
    let mut c = Controller::original(&fmu, "variable", false);
    c.init().unwrap();
    let mut lib = library_controller(false);
    let (mut p, mut q) = (Plant::new(), Plant::new());
    let mut t = 0.0;
    let mut h_prev = 0.0;
    for k in 0..200 {
        let h = if k % 3 == 0 { 2e-3 } else { 1e-3 };
        c.set_state(&p.x);
        let o = c.outputs();
        let u = lib_step(&mut lib, t, h_prev, &q.x);
        assert_eq!([o[0], o[1]], u, "k = {k}");
        c.inst.do_step(t, h, true).unwrap();
        p.step(t, h, [o[0], o[1]]);
        q.step(t, h, u);
        t += h;
        h_prev = h;
    }
}

#[test]
fn reaching_the_barrier_is_warned_once_per_episode() {
    let fmu = fmu();
    let mut c = Controller::new(&fmu, "barrier");
    c.init().unwrap();
    let warnings = |c: &Controller| {
        c.inst
            .last_log_messages()
            .iter()
            .filter(|m| m.message.contains("reached the barrier"))
            .count()
    };
    let mut statuses = Vec::new();
    for (k, theta) in [0.0, 0.9, 0.9, 0.9, 0.0, 0.9].iter().enumerate() {
        c.set_state(&[*theta, 0.0, 0.0, 0.0]);
        c.outputs();
        statuses.push(c.inst.do_step(k as f64 * 1e-3, 1e-3, true).unwrap());
    }
    assert_eq!(warnings(&c), 2);
    assert_eq!(statuses[1], Status::Warning);
    assert_eq!(statuses[2], Status::Ok);
    assert_eq!(statuses[5], Status::Warning);
    let m = c.inst.last_log_messages();
    let text = &m
        .iter()
        .find(|m| m.message.contains("barrier"))
        .unwrap()
        .message;
    assert!(
        text.contains("z1[1]") && text.contains("kb[1] = 0.5"),
        "{text}"
    );
}

#[test]
fn the_external_reference_is_used_when_reference_is_2() {
    let fmu = fmu();
    let mut c = Controller::new(&fmu, "external");
    c.set_int("reference", 2);
    c.init().unwrap();
    for (n, v) in [("theta_ref", 0.1), ("psi_ref", -0.2), ("dtheta_ref", 0.3)] {
        c.set(n, v).unwrap();
    }
    let o = c.outputs();
    assert_eq!((o[7], o[8]), (0.1, -0.2));
    let mut internal = Controller::new(&fmu, "internal");
    internal.init().unwrap();
    assert_ne!(internal.outputs()[0], o[0]);
}

#[test]
fn the_description_declares_direct_feedthrough_from_all_ten_inputs() {
    let fmu = fmu();
    let md = fmu.model_description();
    let vp = md.index_of("Vp").unwrap();
    let out = md
        .model_structure
        .outputs
        .iter()
        .find(|u| u.index == vp)
        .unwrap();
    let deps: Vec<&str> = out
        .dependencies
        .as_ref()
        .unwrap()
        .iter()
        .map(|&i| md.model_variables[i - 1].name.as_str())
        .collect();
    assert_eq!(
        deps,
        [
            "theta",
            "psi",
            "dtheta",
            "dpsi",
            "theta_ref",
            "psi_ref",
            "dtheta_ref",
            "dpsi_ref",
            "ddtheta_ref",
            "ddpsi_ref"
        ]
    );
    for name in [
        "K1[1]",
        "kb[2]",
        "network_file",
        "mismatch.Kyy",
        "model.g",
        "ref.omega",
        "Nc",
    ] {
        assert!(md.variable(name).is_some(), "{name}");
    }
}

//! HelicopterPlant through its C ABI and our importer (the cdylib of this test build, opened as
//! an FMU): the contract of docs/design.md §4.1 and the robustness contract of §4.

use dynamics::{DormandPrince, IntegratorSettings};
use environments::environment::nominal;
use environments::{Helicopter, Model};
use fmi2::import::{ErrorStatus, Fmu, FmuInstance, Status};
use helicopter_plant::fmi2_exports::meta;
use std::path::Path;

fn fmu() -> Fmu {
    let xml = meta().xml.to_str().unwrap();
    fmi2::testing::fmu_from_cdylib(
        Path::new(env!("CARGO_MANIFEST_DIR")),
        "helicopter_plant",
        "HelicopterPlant",
        xml,
        &[],
    )
    .unwrap()
}

struct Plant {
    fmu: Fmu,
    inst: FmuInstance,
}

impl Plant {
    fn new(name: &str) -> Plant {
        let fmu = fmu();
        let inst = fmu.instantiate(name, false).unwrap();
        Plant { fmu, inst }
    }
    fn vr(&self, name: &str) -> u32 {
        self.fmu.value_reference(name).unwrap()
    }
    fn set(&mut self, name: &str, v: f64) -> Result<Status, fmi2::import::FmiError> {
        let vr = self.vr(name);
        self.inst.set_real(&[vr], &[v])
    }
    fn init(&mut self) {
        self.inst.setup_experiment(None, 0.0, None).unwrap();
        self.inst.enter_initialization_mode().unwrap();
        self.inst.exit_initialization_mode().unwrap();
    }
    fn state(&self) -> [f64; 4] {
        let vrs: Vec<u32> = ["theta", "psi", "dtheta", "dpsi"]
            .iter()
            .map(|n| self.vr(n))
            .collect();
        let mut x = [0.0; 4];
        self.inst.get_real(&vrs, &mut x).unwrap();
        x
    }
}

#[test]
fn a_step_equals_the_model_integrated_in_process_bit_for_bit() {
    let mut p = Plant::new("plant");
    p.set("theta_0", 0.1).unwrap();
    p.set("dpsi_0", -0.2).unwrap();
    p.set("M", 1.1).unwrap();
    p.set("Dp", 0.02).unwrap();
    p.set("Vp", 2.5).unwrap();
    p.set("Vy", -1.5).unwrap();
    p.set("tau_y", 0.001).unwrap();
    p.init();

    let mut params = nominal::<Helicopter>();
    (params[9], params[2]) = (1.1, 0.02); // M, Dp
    let plant = Model::<Helicopter>::new(params);
    let mut x = [0.1, 0.0, 0.0, -0.2];
    let (u, tau) = ([2.5, -1.5], [0.0, 0.001]);
    let h = 0.002;
    for k in 0..500 {
        let t = k as f64 * h;
        p.inst.do_step(t, h, true).unwrap();
        DormandPrince::<4>::new(IntegratorSettings::default())
            .unwrap()
            .integrate(|_, x| plant.derivative(x, &u, &tau), t, &mut x, h)
            .unwrap();
    }
    assert_eq!(p.state(), x);
    assert!(x[0] != 0.1 && x.iter().all(|v| v.is_finite()));
}

#[test]
fn the_description_declares_the_interface_of_design_4_1() {
    let fmu = fmu();
    let md = fmu.model_description();
    let cs = md.co_simulation.as_ref().unwrap();
    assert!(cs.can_handle_variable_communication_step_size);
    assert!(cs.can_get_and_set_fmu_state && cs.can_serialize_fmu_state);
    assert!(!cs.can_be_instantiated_only_once_per_process && !cs.needs_execution_tool);
    for out in &md.model_structure.outputs {
        assert_eq!(out.dependencies, Some(vec![]), "no direct feedthrough");
    }
    let names: Vec<&str> = md.model_variables.iter().map(|v| v.name.as_str()).collect();
    for n in [
        "Vp", "Vy", "tau_p", "tau_y", "theta", "psi", "dtheta", "dpsi", "Jp", "Jy", "Dp", "Dy",
        "Kpp", "Kpy", "Kyp", "Kyy", "Lcm", "M", "g", "max_step", "rtol", "atol", "theta_0",
        "psi_0", "dtheta_0", "dpsi_0",
    ] {
        assert!(names.contains(&n), "{n} missing");
    }
    // The states are calculated from the initial-state parameters `<state>_0`.
    let initial: Vec<&str> = md
        .model_structure
        .initial_unknowns
        .iter()
        .map(|u| md.model_variables[u.index - 1].name.as_str())
        .collect();
    assert_eq!(initial, ["theta", "psi", "dtheta", "dpsi"]);
}

#[test]
fn a_non_finite_input_is_an_error_with_a_message_and_the_state_is_kept() {
    let mut p = Plant::new("nan");
    p.init();
    p.set("Vp", 1.0).unwrap();
    p.inst.do_step(0.0, 0.01, true).unwrap();
    let before = p.state();
    assert!(matches!(p.set("Vy", f64::INFINITY), Ok(Status::Warning)));
    let err = p.inst.do_step(0.01, 0.01, true).unwrap_err();
    assert_eq!(err.status, ErrorStatus::Error);
    let text = err.to_string();
    assert!(text.contains("input Vy = inf is not finite"), "{text}");
    assert_eq!(p.state(), before);
}

#[test]
fn a_step_needing_too_many_internal_steps_is_discarded_instead_of_hanging() {
    let mut p = Plant::new("long");
    let vr = p.vr("max_internal_steps");
    p.inst.set_integer(&[vr], &[1000]).unwrap();
    p.init();
    let err = p.inst.do_step(0.0, 1e6, true).unwrap_err();
    assert_eq!(err.status, ErrorStatus::Discard);
    assert!(err.to_string().contains("1000"), "{err}");
    assert_eq!(p.state(), [0.0; 4]);
    assert_eq!(p.inst.last_successful_time().unwrap(), 0.0);
}

#[test]
fn bad_parameters_fail_initialization_naming_the_variable() {
    let fmu = fmu();
    for (name, value, needle) in [
        ("M", -1.0, "M"),
        ("Jp", 0.0, "Jp"),
        ("max_step", 0.0, "max_step"),
        ("g", f64::NAN, "g"),
        ("theta_0", f64::NAN, "theta"),
    ] {
        let inst = fmu.instantiate("bad", false).unwrap();
        let mut p = Plant {
            fmu: fmu.clone(),
            inst,
        };
        let _ = p.set(name, value);
        p.inst.enter_initialization_mode().unwrap();
        let err = p.inst.exit_initialization_mode().unwrap_err();
        assert_eq!(err.status, ErrorStatus::Error);
        let text = err.to_string();
        assert!(text.contains(needle), "{name}: {text}");
    }
    let mut p = Plant {
        inst: fmu.instantiate("negative", false).unwrap(),
        fmu: fmu.clone(),
    };
    let vr = p.vr("max_internal_steps");
    p.inst.set_integer(&[vr], &[-5]).unwrap();
    p.inst.enter_initialization_mode().unwrap();
    let err = p.inst.exit_initialization_mode().unwrap_err();
    assert!(
        err.to_string()
            .contains("max_internal_steps = -5 must be >= 1"),
        "{err}"
    );
}

#[test]
fn extreme_finite_inputs_never_give_silent_nan() {
    let mut p = Plant::new("extreme");
    p.init();
    p.set("Vp", 1e300).unwrap();
    match p.inst.do_step(0.0, 0.01, true) {
        Ok(_) => assert!(p.state().iter().all(|v| v.is_finite())),
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

#[test]
fn state_save_restore_and_bytes_reproduce_the_outputs() {
    let mut p = Plant::new("state");
    p.set("Vp", 3.0).unwrap();
    p.set("Vy", 20.0).unwrap();
    p.init();
    for k in 0..100 {
        p.inst.do_step(k as f64 * 0.01, 0.01, true).unwrap();
    }
    let s = p.inst.get_fmu_state().unwrap();
    let bytes = p.inst.serialize_fmu_state(&s).unwrap();
    let run = |p: &mut Plant| {
        for k in 100..200 {
            p.inst.do_step(k as f64 * 0.01, 0.01, true).unwrap();
        }
        p.state()
    };
    let first = run(&mut p);
    p.inst.set_fmu_state(&s).unwrap();
    assert_eq!(run(&mut p), first);
    let s2 = p.inst.deserialize_fmu_state(&bytes).unwrap();
    p.inst.set_fmu_state(&s2).unwrap();
    assert_eq!(run(&mut p), first);
    assert!(p.inst.deserialize_fmu_state(&bytes[..10]).is_err());
}

#[test]
fn two_instances_in_one_process_step_independently() {
    let fmu = fmu();
    let vp = fmu.value_reference("Vp").unwrap();
    let theta = fmu.value_reference("theta").unwrap();
    let alone = {
        let mut a = fmu.instantiate("alone", false).unwrap();
        a.enter_initialization_mode().unwrap();
        a.exit_initialization_mode().unwrap();
        a.set_real(&[vp], &[5.0]).unwrap();
        for k in 0..100 {
            a.do_step(k as f64 * 0.01, 0.01, true).unwrap();
        }
        let mut v = [0.0];
        a.get_real(&[theta], &mut v).unwrap();
        v[0]
    };
    let mut a = fmu.instantiate("a", false).unwrap();
    let mut b = fmu.instantiate("b", false).unwrap();
    for i in [&mut a, &mut b] {
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
    }
    a.set_real(&[vp], &[5.0]).unwrap();
    b.set_real(&[vp], &[-7.0]).unwrap();
    for k in 0..100 {
        a.do_step(k as f64 * 0.01, 0.01, true).unwrap();
        b.do_step(k as f64 * 0.01, 0.01, true).unwrap();
    }
    let mut v = [0.0];
    a.get_real(&[theta], &mut v).unwrap();
    assert_eq!(v[0], alone);
    b.get_real(&[theta], &mut v).unwrap();
    assert_ne!(v[0], alone);
}

/// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), bit by bit from its definition: what
/// the serialized state's header carries over the payload.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// Offset of the payload in a serialized state: magic 8, format 4, two length-prefixed
/// texts, payload length 8, CRC 4.
fn payload_offset(bytes: &[u8]) -> usize {
    let text = |at: usize| usize::from(u16::from_le_bytes([bytes[at], bytes[at + 1]]));
    let guid_at = 12 + 2 + text(12);
    guid_at + 2 + text(guid_at) + 8 + 4
}

/// Issue 15 item 11 (FMU part): a serialized state claiming to be initialized with a negative
/// inertia (header and checksum valid: a CRC is no signature) is refused with the message of
/// `fmi2ExitInitializationMode`, and the instance that was asked to read it is unchanged.
#[test]
fn a_deserialized_state_is_validated_like_initialization() {
    // The bytes: a state of an instance that was given Jp = -1 but not initialized yet (the
    // parameter is only checked then), relabelled StepComplete, checksum recomputed.
    let mut donor = Plant::new("donor");
    donor.set("Jp", -1.0).unwrap();
    let state = donor.inst.get_fmu_state().unwrap();
    let mut bytes = donor.inst.serialize_fmu_state(&state).unwrap();
    let at = payload_offset(&bytes);
    assert_eq!(
        bytes[at], 0,
        "the payload starts with the state Instantiated"
    );
    bytes[at] = 2; // StepComplete
    let crc = crc32(&bytes[at..]);
    bytes[at - 4..at].copy_from_slice(&crc.to_le_bytes());

    let mut p = Plant::new("victim");
    p.set("Vp", 2.0).unwrap();
    p.init();
    p.inst.do_step(0.0, 0.01, true).unwrap();
    let before = p.state();
    let err = p.inst.deserialize_fmu_state(&bytes).unwrap_err();
    assert_eq!(err.status, ErrorStatus::Error);
    let text = err.to_string();
    assert!(
        text.contains("the state is invalid: Jp = -1 must be > 0"),
        "the message of exit-initialization: {text}"
    );
    // Unchanged: same outputs, and it steps on exactly as an instance that never saw the bytes.
    assert_eq!(p.state(), before);
    p.inst.do_step(0.01, 0.01, true).unwrap();
    let mut q = Plant::new("reference");
    q.set("Vp", 2.0).unwrap();
    q.init();
    q.inst.do_step(0.0, 0.01, true).unwrap();
    q.inst.do_step(0.01, 0.01, true).unwrap();
    assert_eq!(p.state(), q.state());
    // The same bytes, left Instantiated, are fine: initialization checks them later.
    bytes[at] = 0;
    let crc = crc32(&bytes[at..]);
    bytes[at - 4..at].copy_from_slice(&crc.to_le_bytes());
    let s = p.inst.deserialize_fmu_state(&bytes).unwrap();
    p.inst.set_fmu_state(&s).unwrap();
    p.inst.enter_initialization_mode().unwrap();
    let err = p.inst.exit_initialization_mode().unwrap_err();
    assert!(err.to_string().contains("Jp = -1 must be > 0"));
}

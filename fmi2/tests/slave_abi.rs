//! The slave runtime through its C ABI: a small test model exported with `export_fmu!` into this
//! test binary, driven by calling the exported `fmi2*` functions exactly as a host would, with
//! the importer's variadic C logger (`csrc/logger.c`) capturing the messages.
//!
//! Covers the robustness contract of docs/design.md §4: the state table (and randomized call sequences
//! checked against a reference model of it), GUID and fmuType checks, the panic guard, FMU state
//! save/restore and checked serialization, step-size checks, independent instances.

use fmi2::ffi::*;
use fmi2::slave::{Context, Model, ModelError, ModelInfo, Variable};
use serde::{Deserialize, Serialize};
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::Path;
use std::sync::Mutex;

/// Integrates `x' = u`; `p` = 666 makes the next step panic (fault injection), a step longer
/// than 10 s is discarded, a non-finite input is an error.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Integrator {
    u: f64,
    x: f64,
    p: f64,
    q: f64,
    n: i32,
    b: bool,
    s: String,
    steps: u64,
}

impl Model for Integrator {
    const MODEL_IDENTIFIER: &'static str = "Integrator";

    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "Integrator",
            description: "test model".into(),
            ..Default::default()
        }
    }

    fn variables() -> Vec<Variable<Self>> {
        let none: [&str; 0] = [];
        vec![
            Variable::real_input("u", |m: &Self| m.u, |m, v| m.u = v),
            Variable::real_output_exact("x", |m: &Self| m.x, |m, v| m.x = v).depends_on(none),
            Variable::real_parameter("p", |m: &Self| m.p, |m, v| m.p = v),
            Variable::real_parameter("q", |m: &Self| m.q, |m, v| m.q = v).tunable(),
            Variable::integer_parameter("n", |m: &Self| m.n, |m, v| m.n = v),
            Variable::boolean_parameter("b", |m: &Self| m.b, |m, v| m.b = v),
            Variable::string_parameter("s", |m: &Self| m.s.clone(), |m, v| m.s = v.into()),
            Variable::real_output("y", |m: &Self| m.x * m.q).depends_on(["u"]),
        ]
    }

    fn new(_: Option<&Path>) -> Self {
        Integrator {
            u: 0.0,
            x: 0.0,
            p: 1.0,
            q: 2.0,
            n: 3,
            b: true,
            s: "hello".into(),
            steps: 0,
        }
    }

    fn exit_initialization_mode(&mut self, _: &Context) -> Result<(), ModelError> {
        if self.p < 0.0 {
            return Err(ModelError::error(format!("p = {} must be >= 0", self.p)));
        }
        Ok(())
    }

    fn do_step(&mut self, _t: f64, h: f64, _: &Context) -> Result<(), ModelError> {
        if self.p == 666.0 {
            panic!("injected panic");
        }
        if !self.u.is_finite() {
            return Err(ModelError::error(format!("u = {} is not finite", self.u)));
        }
        if h > 10.0 {
            return Err(ModelError::discard("step too long"));
        }
        self.x += self.u * h;
        self.steps += 1;
        Ok(())
    }
}

fmi2::export_fmu!(Integrator);
use fmi2_exports::*;

const U: u32 = 0;
const X: u32 = 1;
const P: u32 = 2;
const Q: u32 = 3;
const N: u32 = 4;
const B: u32 = 5;
const S: u32 = 6;
const Y: u32 = 7;

unsafe extern "C" {
    fn fmi2rs_import_logger(
        env: fmi2ComponentEnvironment,
        instance_name: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    );
}

/// Layout the C shim expects: the sink first.
#[repr(C)]
struct Env {
    sink: unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char),
    messages: Mutex<Vec<(c_int, String)>>,
}

unsafe extern "C" fn sink(
    env: *mut c_void,
    _name: *const c_char,
    status: c_int,
    _category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: env is the Env we passed as componentEnvironment; message is NUL-terminated.
    let env = unsafe { &*(env as *const Env) };
    let text = unsafe { CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    env.messages.lock().unwrap().push((status, text));
}

/// One instance plus its captured log.
struct Fmu {
    c: fmi2Component,
    env: Box<Env>,
    _callbacks: Box<fmi2CallbackFunctions>,
}

impl Fmu {
    fn try_new(name: Option<&str>, guid: &str, fmu_type: c_int) -> (fmi2Component, Box<Env>) {
        let env = Box::new(Env {
            sink,
            messages: Mutex::new(Vec::new()),
        });
        let callbacks = fmi2CallbackFunctions {
            logger: Some(fmi2rs_import_logger),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*env as *const Env as *mut c_void,
        };
        let name = name.map(|n| CString::new(n).unwrap());
        let guid = CString::new(guid).unwrap();
        // SAFETY: all pointers are valid for the call; the callbacks are copied.
        let c = unsafe {
            fmi2Instantiate(
                name.as_ref().map_or(std::ptr::null(), |n| n.as_ptr()),
                fmu_type,
                guid.as_ptr(),
                c"file:///tmp/resources".as_ptr(),
                &callbacks,
                fmi2False,
                fmi2False,
            )
        };
        (c, env)
    }

    fn new(name: &str) -> Fmu {
        let (c, env) = Self::try_new(Some(name), meta().guid(), 1);
        assert!(!c.is_null(), "instantiate failed: {:?}", env.messages);
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        });
        Fmu {
            c,
            env,
            _callbacks: callbacks,
        }
    }

    fn initialized(name: &str) -> Fmu {
        let f = Fmu::new(name);
        // SAFETY: live instance.
        unsafe {
            assert_eq!(
                fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0),
                fmi2Status::fmi2OK
            );
            assert_eq!(fmi2EnterInitializationMode(f.c), fmi2Status::fmi2OK);
            assert_eq!(fmi2ExitInitializationMode(f.c), fmi2Status::fmi2OK);
        }
        f
    }

    fn last_message(&self) -> String {
        self.env
            .messages
            .lock()
            .unwrap()
            .last()
            .map(|m| m.1.clone())
            .unwrap_or_default()
    }

    fn set_real(&self, vr: u32, v: f64) -> fmi2Status {
        // SAFETY: live instance, one value.
        unsafe { fmi2SetReal(self.c, &vr, 1, &v) }
    }

    fn get_real(&self, vr: u32) -> (fmi2Status, f64) {
        let mut v = f64::NAN;
        // SAFETY: live instance, one value.
        let s = unsafe { fmi2GetReal(self.c, &vr, 1, &mut v) };
        (s, v)
    }

    fn step(&self, t: f64, h: f64) -> fmi2Status {
        // SAFETY: live instance.
        unsafe { fmi2DoStep(self.c, t, h, fmi2True) }
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        // SAFETY: live instance, freed once.
        unsafe { fmi2FreeInstance(self.c) };
    }
}

#[test]
fn calls_out_of_order_are_errors_that_name_function_and_state_and_change_nothing() {
    let f = Fmu::new("order");
    assert_eq!(f.step(0.0, 0.1), fmi2Status::fmi2Error);
    assert_eq!(
        f.last_message(),
        "fmi2DoStep is not allowed in state Instantiated"
    );
    assert_eq!(f.get_real(X).0, fmi2Status::fmi2Error);
    assert!(
        f.last_message()
            .contains("fmi2GetReal is not allowed in state Instantiated")
    );
    // SAFETY: live instance.
    unsafe {
        assert_eq!(fmi2ExitInitializationMode(f.c), fmi2Status::fmi2Error);
        assert!(f.last_message().contains("state Instantiated"));
        assert_eq!(fmi2Terminate(f.c), fmi2Status::fmi2Error);
        assert_eq!(
            fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0),
            fmi2Status::fmi2OK
        );
        assert_eq!(fmi2EnterInitializationMode(f.c), fmi2Status::fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(f.c), fmi2Status::fmi2Error);
        assert!(f.last_message().contains("state InitializationMode"));
        assert_eq!(fmi2ExitInitializationMode(f.c), fmi2Status::fmi2OK);
    }
    // A fixed parameter after initialization: refused, value unchanged, instance still usable.
    assert_eq!(f.set_real(P, 5.0), fmi2Status::fmi2Error);
    assert_eq!(
        f.last_message(),
        "fmi2SetReal: p (Parameter Fixed) may not be set in state StepComplete"
    );
    assert_eq!(f.get_real(P), (fmi2Status::fmi2OK, 1.0));
    // A tunable parameter and an input may be set; an exact output may not after init.
    assert_eq!(f.set_real(Q, 4.0), fmi2Status::fmi2OK);
    assert_eq!(f.set_real(X, 4.0), fmi2Status::fmi2Error);
    // Wrong type for a value reference, unknown value reference.
    let mut i = 0;
    // SAFETY: live instance, one value.
    unsafe {
        assert_eq!(fmi2GetInteger(f.c, &U, 1, &mut i), fmi2Status::fmi2Error);
        assert!(f.last_message().contains("u of type Real, not Integer"));
        assert_eq!(fmi2GetInteger(f.c, &99, 1, &mut i), fmi2Status::fmi2Error);
        assert!(f.last_message().contains("unknown value reference 99"));
    }
    assert_eq!(f.set_real(U, 1.0), fmi2Status::fmi2OK);
    assert_eq!(f.step(0.0, 0.5), fmi2Status::fmi2OK);
    assert_eq!(f.get_real(X), (fmi2Status::fmi2OK, 0.5));
    assert_eq!(f.get_real(Y), (fmi2Status::fmi2OK, 2.0));
}

#[test]
fn all_four_types_get_and_set_by_value_reference() {
    let f = Fmu::new("types");
    let (n, b) = (7, fmi2True);
    let s = c"world";
    // SAFETY: live instance, one value each; strings read before the next GetString.
    unsafe {
        assert_eq!(fmi2SetInteger(f.c, &N, 1, &n), fmi2Status::fmi2OK);
        assert_eq!(fmi2SetBoolean(f.c, &B, 1, &b), fmi2Status::fmi2OK);
        assert_eq!(fmi2SetString(f.c, &S, 1, &s.as_ptr()), fmi2Status::fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(f.c), fmi2Status::fmi2OK);
        let (mut n2, mut b2, mut s2) = (0, 0, std::ptr::null());
        assert_eq!(fmi2GetInteger(f.c, &N, 1, &mut n2), fmi2Status::fmi2OK);
        assert_eq!(fmi2GetBoolean(f.c, &B, 1, &mut b2), fmi2Status::fmi2OK);
        assert_eq!(fmi2GetString(f.c, &S, 1, &mut s2), fmi2Status::fmi2OK);
        assert_eq!((n2, b2), (7, fmi2True));
        assert_eq!(CStr::from_ptr(s2).to_str().unwrap(), "world");
    }
}

#[test]
fn a_batch_with_one_bad_reference_sets_nothing() {
    let f = Fmu::initialized("batch");
    let vrs = [U, P];
    let vals = [7.0, 9.0];
    // SAFETY: live instance, two values.
    assert_eq!(
        unsafe { fmi2SetReal(f.c, vrs.as_ptr(), 2, vals.as_ptr()) },
        fmi2Status::fmi2Error
    );
    assert_eq!(f.get_real(U), (fmi2Status::fmi2OK, 0.0));
}

#[test]
fn instantiate_rejects_wrong_guid_type_and_null_name_with_a_message() {
    let (c, env) = Fmu::try_new(Some("g"), "{not-the-guid}", 1);
    assert!(c.is_null());
    let msgs = env.messages.lock().unwrap();
    assert_eq!(msgs.len(), 1);
    assert_eq!(msgs[0].0, fmi2Status::fmi2Error as c_int);
    assert!(
        msgs[0].1.contains("GUID \"{not-the-guid}\" does not match"),
        "{msgs:?}"
    );
    drop(msgs);

    let (c, env) = Fmu::try_new(Some("me"), meta().guid(), 0);
    assert!(c.is_null());
    assert!(
        env.messages.lock().unwrap()[0]
            .1
            .contains("is not fmi2CoSimulation")
    );

    let (c, env) = Fmu::try_new(None, meta().guid(), 1);
    assert!(c.is_null());
    assert!(
        env.messages.lock().unwrap()[0]
            .1
            .contains("instanceName is NULL")
    );

    // NULL callback struct: NULL, no crash.
    // SAFETY: NULL functions pointer is handled by the runtime.
    let c = unsafe {
        fmi2Instantiate(
            c"x".as_ptr(),
            1,
            CString::new(meta().guid()).unwrap().as_ptr(),
            std::ptr::null(),
            std::ptr::null(),
            0,
            0,
        )
    };
    assert!(c.is_null());
}

#[test]
fn a_null_logger_is_fine() {
    let guid = CString::new(meta().guid()).unwrap();
    let callbacks = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    // SAFETY: valid arguments.
    unsafe {
        let c = fmi2Instantiate(
            c"q".as_ptr(),
            1,
            guid.as_ptr(),
            std::ptr::null(),
            &callbacks,
            0,
            1,
        );
        assert!(!c.is_null());
        assert_eq!(fmi2DoStep(c, 0.0, 1.0, 0), fmi2Status::fmi2Error);
        fmi2FreeInstance(c);
    }
}

#[test]
fn an_injected_panic_becomes_fatal_with_a_message_and_reset_recovers() {
    let f = Fmu::new("panic");
    assert_eq!(f.set_real(P, 666.0), fmi2Status::fmi2OK);
    // SAFETY: live instance.
    unsafe {
        assert_eq!(fmi2EnterInitializationMode(f.c), fmi2Status::fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(f.c), fmi2Status::fmi2OK);
    }
    assert_eq!(f.step(0.0, 0.1), fmi2Status::fmi2Fatal);
    let msg = f.last_message();
    assert!(
        msg.contains("fmi2DoStep: internal error (panic): injected panic"),
        "{msg}"
    );
    assert_eq!(f.step(0.0, 0.1), fmi2Status::fmi2Error);
    assert_eq!(f.get_real(X).0, fmi2Status::fmi2Error);
    // SAFETY: live instance.
    unsafe {
        assert_eq!(fmi2Reset(f.c), fmi2Status::fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(f.c), fmi2Status::fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(f.c), fmi2Status::fmi2OK);
    }
    assert_eq!(
        f.get_real(P),
        (fmi2Status::fmi2OK, 1.0),
        "start values restored"
    );
    assert_eq!(f.step(0.0, 0.1), fmi2Status::fmi2OK);
}

#[test]
fn model_errors_enter_the_error_state_and_discards_the_step_failed_state() {
    let f = Fmu::initialized("errors");
    assert_eq!(f.set_real(U, f64::NAN), fmi2Status::fmi2Warning);
    assert!(f.last_message().contains("u = NaN is not finite"));
    assert_eq!(f.step(0.0, 0.1), fmi2Status::fmi2Error);
    assert_eq!(f.last_message(), "fmi2DoStep: u = NaN is not finite");
    assert_eq!(f.get_real(X), (fmi2Status::fmi2OK, 0.0), "state untouched");
    assert_eq!(f.set_real(U, 1.0), fmi2Status::fmi2Error, "Error state");

    let f = Fmu::initialized("discard");
    assert_eq!(f.step(0.0, 11.0), fmi2Status::fmi2Discard);
    let mut t = 0.0;
    // SAFETY: live instance.
    unsafe {
        assert_eq!(
            fmi2GetRealStatus(f.c, fmi2StatusKind::fmi2LastSuccessfulTime as c_int, &mut t),
            fmi2Status::fmi2OK
        );
        assert_eq!(fmi2Terminate(f.c), fmi2Status::fmi2OK);
    }
    assert_eq!(t, 0.0);

    let f = Fmu::new("bad-param");
    assert_eq!(f.set_real(P, -1.0), fmi2Status::fmi2OK);
    // SAFETY: live instance.
    unsafe {
        assert_eq!(fmi2EnterInitializationMode(f.c), fmi2Status::fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(f.c), fmi2Status::fmi2Error);
    }
    assert_eq!(
        f.last_message(),
        "fmi2ExitInitializationMode: p = -1 must be >= 0"
    );
}

#[test]
fn step_sizes_and_communication_points_are_checked() {
    let f = Fmu::initialized("steps");
    assert_eq!(f.step(0.0, 0.0), fmi2Status::fmi2Error);
    assert!(
        f.last_message()
            .contains("communicationStepSize = 0 must be finite and > 0")
    );
    assert_eq!(f.step(0.0, -1.0), fmi2Status::fmi2Error);
    assert_eq!(f.step(0.0, f64::NAN), fmi2Status::fmi2Error);
    assert_eq!(f.step(5.0, 0.1), fmi2Status::fmi2Error);
    assert!(f.last_message().contains("differs from the FMU's time 0"));
    // Accumulated and k*h communication points both pass.
    // The step size fmpy passes for a nominal 0.01 (one ulp below).
    let h = 0.01f64.next_down();
    let mut t = 0.0;
    for k in 0..1000 {
        assert_eq!(
            f.step(if k % 2 == 0 { t } else { k as f64 * h }, h),
            fmi2Status::fmi2OK
        );
        t += h;
    }
}

fn run_steps(f: &Fmu, from: usize, n: usize) -> Vec<u64> {
    (from..from + n)
        .map(|k| {
            assert_eq!(f.set_real(U, (k as f64 * 0.37).sin()), fmi2Status::fmi2OK);
            assert_eq!(f.step(k as f64 * 0.01, 0.01), fmi2Status::fmi2OK);
            f.get_real(Y).1.to_bits()
        })
        .collect()
}

#[test]
fn restoring_a_saved_state_gives_bit_identical_outputs_also_through_bytes() {
    let f = Fmu::initialized("state");
    run_steps(&f, 0, 10);
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    // SAFETY: live instance; s is written by the FMU.
    unsafe { assert_eq!(fmi2GetFMUstate(f.c, &mut s), fmi2Status::fmi2OK) };
    let first = run_steps(&f, 10, 20);
    // SAFETY: s is a live state of this FMU.
    unsafe { assert_eq!(fmi2SetFMUstate(f.c, s), fmi2Status::fmi2OK) };
    assert_eq!(run_steps(&f, 10, 20), first);

    let mut size = 0usize;
    // SAFETY: as above; buffers sized per the FMU's answer.
    let bytes = unsafe {
        assert_eq!(
            fmi2SerializedFMUstateSize(f.c, s, &mut size),
            fmi2Status::fmi2OK
        );
        let mut bytes = vec![0 as c_char; size];
        assert_eq!(
            fmi2SerializeFMUstate(f.c, s, bytes.as_mut_ptr(), size - 1),
            fmi2Status::fmi2Error
        );
        assert_eq!(
            fmi2SerializeFMUstate(f.c, s, bytes.as_mut_ptr(), size),
            fmi2Status::fmi2OK
        );
        assert_eq!(fmi2FreeFMUstate(f.c, &mut s), fmi2Status::fmi2OK);
        assert!(s.is_null());
        bytes
    };
    // Another instance restores from the bytes.
    let g = Fmu::initialized("state-copy");
    let mut t: fmi2FMUstate = std::ptr::null_mut();
    // SAFETY: bytes/len valid; t written by the FMU.
    unsafe {
        assert_eq!(
            fmi2DeSerializeFMUstate(g.c, bytes.as_ptr(), bytes.len(), &mut t),
            fmi2Status::fmi2OK
        );
        assert_eq!(fmi2SetFMUstate(g.c, t), fmi2Status::fmi2OK);
        fmi2FreeFMUstate(g.c, &mut t);
    }
    assert_eq!(run_steps(&g, 10, 20), first);

    // Garbage, truncated and corrupted bytes are rejected with a message.
    for (bad, why) in [
        (
            b"garbage garbage garbage".map(|b| b as c_char).to_vec(),
            "no valid header",
        ),
        (bytes[..bytes.len() - 1].to_vec(), "truncated"),
        (
            {
                let mut c = bytes.clone();
                let last = c.len() - 1;
                c[last] ^= 0x11;
                c
            },
            "checksum",
        ),
    ] {
        let mut t: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: bytes/len valid.
        let st = unsafe { fmi2DeSerializeFMUstate(g.c, bad.as_ptr(), bad.len(), &mut t) };
        assert_eq!(st, fmi2Status::fmi2Error);
        assert!(t.is_null());
        assert!(g.last_message().contains(why), "{}", g.last_message());
    }
}

#[test]
fn two_instances_stepped_alternately_match_each_alone() {
    let alone_a = run_steps(&Fmu::initialized("a"), 0, 50);
    let a = Fmu::initialized("a2");
    let b = Fmu::initialized("b2");
    assert_eq!(b.set_real(Q, 3.0), fmi2Status::fmi2OK);
    let mut got_a = Vec::new();
    for k in 0..50 {
        got_a.extend(run_steps(&a, k, 1));
        run_steps(&b, k, 1);
    }
    assert_eq!(got_a, alone_a);
}

/// The state table as the test understands it (FMI 2.0 §4.2.4), independent of the runtime.
#[derive(Debug, Clone, Copy, PartialEq)]
enum St {
    Instantiated,
    Init,
    Stepping,
    Failed,
    Terminated,
    Error,
    /// Never reached here (only a panic leads there; see the panic test).
    #[allow(dead_code)]
    Fatal,
}

/// Random call sequences: every call must return what the reference state table predicts, and
/// nothing may crash. Seeded, so a failure is reproducible.
#[test]
fn randomized_call_sequences_follow_the_state_table() {
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = move |n: u64| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed % n
    };
    for _round in 0..50 {
        let f = Fmu::new("random");
        let mut st = St::Instantiated;
        let mut t = 0.0;
        let mut saved: Vec<(fmi2FMUstate, St, f64, bool)> = Vec::new();
        let mut u_nan = false;
        for _ in 0..200 {
            let call = next(14);
            use fmi2Status::*;
            // SAFETY: f.c is live; pointers are valid locals.
            let (got, want) = unsafe {
                match call {
                    0 => {
                        let ok = st == St::Instantiated;
                        (
                            fmi2SetupExperiment(f.c, 0, 0.0, 0.0, 0, 0.0),
                            if ok { fmi2OK } else { fmi2Error },
                        )
                    }
                    1 => {
                        let ok = st == St::Instantiated;
                        let r = fmi2EnterInitializationMode(f.c);
                        if ok {
                            st = St::Init;
                            t = 0.0;
                        }
                        (r, if ok { fmi2OK } else { fmi2Error })
                    }
                    2 => {
                        let ok = st == St::Init;
                        let r = fmi2ExitInitializationMode(f.c);
                        if ok {
                            st = St::Stepping;
                        }
                        (r, if ok { fmi2OK } else { fmi2Error })
                    }
                    3 => {
                        let h = [0.1, 0.0, 11.0][next(3) as usize];
                        let r = f.step(t, h);
                        let want = match (st, h) {
                            (St::Stepping, 0.0) => fmi2Error,
                            (St::Stepping, _) if u_nan => {
                                st = St::Error;
                                fmi2Error
                            }
                            (St::Stepping, h) if h > 10.0 => {
                                st = St::Failed;
                                fmi2Discard
                            }
                            (St::Stepping, h) => {
                                t += h;
                                fmi2OK
                            }
                            _ => fmi2Error,
                        };
                        (r, want)
                    }
                    4 => {
                        let ok = matches!(
                            st,
                            St::Init | St::Stepping | St::Failed | St::Terminated | St::Error
                        );
                        (f.get_real(X).0, if ok { fmi2OK } else { fmi2Error })
                    }
                    5 => {
                        let ok = matches!(st, St::Instantiated | St::Init | St::Stepping);
                        if ok {
                            u_nan = false;
                        }
                        (f.set_real(U, 0.5), if ok { fmi2OK } else { fmi2Error })
                    }
                    6 => {
                        let ok = matches!(st, St::Instantiated | St::Init);
                        (f.set_real(P, 2.0), if ok { fmi2OK } else { fmi2Error })
                    }
                    7 => {
                        let ok = matches!(st, St::Stepping | St::Failed);
                        let r = fmi2Terminate(f.c);
                        if ok {
                            st = St::Terminated;
                        }
                        (r, if ok { fmi2OK } else { fmi2Error })
                    }
                    8 => {
                        st = St::Instantiated;
                        t = 0.0;
                        u_nan = false;
                        (fmi2Reset(f.c), fmi2OK)
                    }
                    9 => {
                        let ok = st != St::Fatal;
                        let mut s: fmi2FMUstate = std::ptr::null_mut();
                        let r = fmi2GetFMUstate(f.c, &mut s);
                        if ok {
                            saved.push((s, st, t, u_nan));
                        }
                        (r, if ok { fmi2OK } else { fmi2Error })
                    }
                    10 if !saved.is_empty() => {
                        let (s, sst, stime, snan) = saved[next(saved.len() as u64) as usize];
                        let ok = st != St::Fatal;
                        if ok {
                            st = sst;
                            t = stime;
                            u_nan = snan;
                        }
                        (fmi2SetFMUstate(f.c, s), if ok { fmi2OK } else { fmi2Error })
                    }
                    11 => {
                        // An illegal argument: NULL value array for one reference.
                        (fmi2GetReal(f.c, &X, 1, std::ptr::null_mut()), fmi2Error)
                    }
                    12 => {
                        let ok = matches!(st, St::Instantiated | St::Init | St::Stepping);
                        if ok {
                            u_nan = true;
                        }
                        (
                            f.set_real(U, f64::NAN),
                            if ok { fmi2Warning } else { fmi2Error },
                        )
                    }
                    _ => (fmi2CancelStep(f.c), fmi2Error),
                }
            };
            assert_eq!(got, want, "call {call} in {st:?}: {}", f.last_message());
        }
        for (mut s, ..) in saved {
            // SAFETY: states of this instance.
            unsafe { fmi2FreeFMUstate(f.c, &mut s) };
        }
    }
}

#[test]
fn debug_logging_of_log_calls_traces_every_call_and_unknown_categories_are_errors() {
    let f = Fmu::initialized("trace");
    let cats = [c"logCalls".as_ptr()];
    let bad = [c"noSuchCategory".as_ptr()];
    // SAFETY: live instance; category arrays of the given lengths.
    unsafe {
        assert_eq!(f.step(0.0, 0.1), fmi2Status::fmi2OK);
        assert!(
            !f.last_message().contains("fmi2DoStep (state"),
            "no trace while off"
        );
        assert_eq!(
            fmi2SetDebugLogging(f.c, fmi2True, 1, cats.as_ptr()),
            fmi2Status::fmi2OK
        );
        assert_eq!(f.step(0.1, 0.1), fmi2Status::fmi2OK);
        assert_eq!(f.last_message(), "fmi2DoStep (state StepComplete, t = 0.1)");
        assert_eq!(
            fmi2SetDebugLogging(f.c, fmi2True, 1, bad.as_ptr()),
            fmi2Status::fmi2Error
        );
        assert!(
            f.last_message()
                .contains("unknown log categories [\"noSuchCategory\"]")
        );
        assert_eq!(
            fmi2SetDebugLogging(f.c, fmi2False, 0, std::ptr::null()),
            fmi2Status::fmi2OK
        );
        let before = f.env.messages.lock().unwrap().len();
        assert_eq!(f.step(0.2, 0.1), fmi2Status::fmi2OK);
        assert_eq!(f.env.messages.lock().unwrap().len(), before);
    }
}

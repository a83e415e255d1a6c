//! Randomized FMI call sequences through the C ABI of an FMU binary, checked against the
//! robustness contract of docs/design.md §4 (for FMUs built on [`crate::slave`]).
//!
//! - [`call_sequences`]: random calls of every kind (life cycle, set/get of every type with
//!   non-finite and extreme values and wrong or unknown value references, steps of odd sizes
//!   and from wrong times, FMU state get/set/free/serialize/deserialize, status queries,
//!   unsupported functions) on one instance while a second one runs its own sequence
//!   interleaved. Checked after every call: a call the state table forbids returns `fmi2Error`,
//!   logs a message naming the function and changes nothing (the serialized state is the same
//!   bytes); an allowed call's status is honest (the state it leaves, read from the serialized
//!   state, is the one the status implies); no call returns `fmi2Fatal` (the panic guard's
//!   status); every `fmi2Error` reaches the logger; an output read after initialization is
//!   finite. Then the first instance's sequence is replayed alone on a fresh instance: the
//!   same statuses and values, bit for bit (no global state).
//! - [`state_round_trips`]: FMU states taken at random points of the sampling cycle (after a
//!   set, after a get, after a step), restored in memory and through bytes into another
//!   instance, continue bit-identically.
//! - [`corrupted_states`]: truncated, bit-flipped, extended and random serialized states are
//!   refused with `fmi2Error` and change nothing.
//!
//! Deterministic for a seed (a small generator of its own, no dependency); a failure panics
//! with the seed, the sequence and the call.

use crate::ffi::*;
use crate::import::Library;
use crate::import::library::Functions;
use crate::model_description::{BaseType, Causality, ModelDescription};
use crate::slave::InstanceState;
use crate::slave::state::Call;
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::Path;
use std::sync::Mutex;

unsafe extern "C" {
    /// The importer's variadic logger (`csrc/logger.c`): formats the message and calls the
    /// sink that the first field of the component environment holds.
    fn fmi2rs_import_logger(
        componentEnvironment: fmi2ComponentEnvironment,
        instanceName: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    );
}

/// The component environment of one instance: the sink first (the C shim's layout), then the
/// messages since the last [`LogEnv::clear`] as (status, text).
#[repr(C)]
struct LogEnv {
    sink: unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char),
    records: Mutex<Vec<(c_int, String)>>,
}

/// Record one message (called by the C shim with the environment we gave).
unsafe extern "C" fn record(
    env: *mut c_void,
    _instance: *const c_char,
    status: c_int,
    _category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: `env` is the `LogEnv` given at instantiation, alive until after the instance
    // is freed; `message` is NULL or NUL-terminated.
    let (env, text) = unsafe {
        (
            &*(env as *const LogEnv),
            if message.is_null() {
                String::new()
            } else {
                CStr::from_ptr(message).to_string_lossy().into_owned()
            },
        )
    };
    env.records
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push((status, text));
}

impl LogEnv {
    fn new() -> Box<LogEnv> {
        Box::new(LogEnv {
            sink: record,
            records: Mutex::new(Vec::new()),
        })
    }
    fn clear(&self) {
        self.records
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clear();
    }
    /// The first error message since the last clear.
    fn error(&self) -> Option<String> {
        let records = self.records.lock().unwrap_or_else(|e| e.into_inner());
        records
            .iter()
            .find(|(s, _)| *s == STATUS_ERROR || *s == STATUS_FATAL)
            .map(|(_, m)| m.clone())
    }
}

/// The FMU under test.
pub struct Target<'a> {
    /// The shared library (loaded once per run).
    pub library: &'a Path,
    /// Its model description (variables and GUID).
    pub description: &'a ModelDescription,
    /// `fmuResourceLocation` to instantiate with (`None`: NULL).
    pub resource_uri: Option<&'a str>,
    /// Parameters [`call_sequences`] sets after every instantiation and reset and never
    /// changes: e.g. a smaller step budget, so that a step the model may legitimately spend
    /// its whole (large) budget on stays short in a debug build.
    pub fixed: &'a [Param],
}

/// A parameter value set in Instantiated before initialization (value reference, value).
#[derive(Debug, Clone)]
pub enum Param {
    /// An `fmi2Real`.
    Real(u32, f64),
    /// An `fmi2Integer`.
    Integer(u32, i32),
    /// An `fmi2Boolean`.
    Boolean(u32, bool),
    /// An `fmi2String`.
    String(u32, String),
}

impl Param {
    fn vr(&self) -> u32 {
        match self {
            Param::Real(vr, _)
            | Param::Integer(vr, _)
            | Param::Boolean(vr, _)
            | Param::String(vr, _) => *vr,
        }
    }

    fn op(&self) -> Op {
        match self {
            Param::Real(vr, v) => Op::SetReal(vec![*vr], vec![*v]),
            Param::Integer(vr, v) => Op::SetInteger(vec![*vr], vec![*v]),
            Param::Boolean(vr, v) => Op::SetBoolean(vec![*vr], vec![*v]),
            Param::String(vr, v) => Op::SetString(vec![*vr], vec![v.clone()]),
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Report {
    /// FMI calls made and checked (the replays included).
    pub calls: usize,
    /// Calls the state table forbids (refused as it requires).
    pub refused: usize,
    /// Allowed calls that returned `fmi2Error` or `fmi2Discard` (bad arguments, model errors).
    pub failed: usize,
    /// FMU states restored and compared (in memory and through bytes).
    pub round_trips: usize,
    /// Corrupted serialized states refused.
    pub corrupted_refused: usize,
}

impl std::ops::AddAssign for Report {
    fn add_assign(&mut self, o: Report) {
        self.calls += o.calls;
        self.refused += o.refused;
        self.failed += o.failed;
        self.round_trips += o.round_trips;
        self.corrupted_refused += o.corrupted_refused;
    }
}

/// SplitMix64: a 64-bit state, a Weyl increment and a bit mixer.
#[derive(Debug, Clone)]
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.below(xs.len())]
    }
}

const STATUS_OK: i32 = 0;
const STATUS_WARNING: i32 = 1;
const STATUS_DISCARD: i32 = 2;
const STATUS_ERROR: i32 = 3;
const STATUS_FATAL: i32 = 4;

/// Real values a fuzzer should try: the specials and extremes.
const EXTREME_REALS: [f64; 14] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    1e300,
    -1e300,
    f64::MAX,
    f64::MIN,
    f64::MIN_POSITIVE,
    5e-324,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e-300,
];
const EXTREME_INTS: [i32; 8] = [0, -1, 1, 2, i32::MAX, i32::MIN, 1000, -1000];

/// One variable of the description.
#[derive(Debug, Clone)]
struct Var {
    vr: u32,
    ty: BaseType,
    causality: Causality,
    start: Start,
}

#[derive(Debug, Clone)]
enum Start {
    Real(f64),
    Int(i32),
    Text(String),
    None,
}

fn variables(md: &ModelDescription) -> Vec<Var> {
    use crate::model_description::VariableType as T;
    md.model_variables
        .iter()
        .map(|v| Var {
            vr: v.value_reference,
            ty: v.kind.base_type(),
            causality: v.causality,
            start: match &v.kind {
                T::Real { start: Some(s), .. } => Start::Real(*s),
                T::Integer { start: Some(s), .. } => Start::Int(*s),
                T::String { start: Some(s), .. } => Start::Text(s.clone()),
                _ => Start::None,
            },
        })
        .collect()
}

/// One FMI call with its arguments (data, so that a sequence can be replayed).
#[derive(Debug, Clone)]
enum Op {
    SetupExperiment(Option<f64>, f64, Option<f64>),
    Enter,
    Exit,
    Terminate,
    Reset,
    SetDebugLogging(bool, Vec<String>),
    Get(BaseType, Vec<u32>),
    SetReal(Vec<u32>, Vec<f64>),
    SetInteger(Vec<u32>, Vec<i32>),
    SetBoolean(Vec<u32>, Vec<bool>),
    SetString(Vec<u32>, Vec<String>),
    /// `fmi2DoStep(time + dt, h)`.
    DoStep(f64, f64),
    GetState,
    UpdateState(usize),
    SetState(usize),
    FreeState(usize),
    Serialize(usize),
    Deserialize(usize),
    LastSuccessfulTime,
    Unsupported,
}

impl Op {
    fn call(&self) -> Call {
        match self {
            Op::SetupExperiment(..) => Call::SetupExperiment,
            Op::Enter => Call::EnterInitializationMode,
            Op::Exit => Call::ExitInitializationMode,
            Op::Terminate => Call::Terminate,
            Op::Reset => Call::Reset,
            Op::SetDebugLogging(..) => Call::SetDebugLogging,
            Op::Get(..) => Call::Get,
            Op::SetReal(..) | Op::SetInteger(..) | Op::SetBoolean(..) | Op::SetString(..) => {
                Call::Set
            }
            Op::DoStep(..) => Call::DoStep,
            Op::GetState
            | Op::UpdateState(_)
            | Op::SetState(_)
            | Op::FreeState(_)
            | Op::Serialize(_)
            | Op::Deserialize(_) => Call::FmuState,
            Op::LastSuccessfulTime => Call::GetStatus,
            Op::Unsupported => Call::Unsupported,
        }
    }

    fn function(&self) -> &'static str {
        match self {
            Op::SetupExperiment(..) => "fmi2SetupExperiment",
            Op::Enter => "fmi2EnterInitializationMode",
            Op::Exit => "fmi2ExitInitializationMode",
            Op::Terminate => "fmi2Terminate",
            Op::Reset => "fmi2Reset",
            Op::SetDebugLogging(..) => "fmi2SetDebugLogging",
            Op::Get(BaseType::Real, _) => "fmi2GetReal",
            Op::Get(BaseType::Integer, _) => "fmi2GetInteger",
            Op::Get(BaseType::Boolean, _) => "fmi2GetBoolean",
            Op::Get(BaseType::String, _) => "fmi2GetString",
            Op::SetReal(..) => "fmi2SetReal",
            Op::SetInteger(..) => "fmi2SetInteger",
            Op::SetBoolean(..) => "fmi2SetBoolean",
            Op::SetString(..) => "fmi2SetString",
            Op::DoStep(..) => "fmi2DoStep",
            Op::GetState | Op::UpdateState(_) => "fmi2GetFMUstate",
            Op::SetState(_) => "fmi2SetFMUstate",
            Op::FreeState(_) => "fmi2FreeFMUstate",
            Op::Serialize(_) => "fmi2SerializeFMUstate",
            Op::Deserialize(_) => "fmi2DeSerializeFMUstate",
            Op::LastSuccessfulTime => "fmi2GetRealStatus",
            Op::Unsupported => "fmi2GetDirectionalDerivative",
        }
    }
}

/// A generator of random calls for one model.
struct Gen {
    vars: Vec<Var>,
    rng: Rng,
}

/// The variables a sequence may set: all but the [`Target::fixed`] ones.
fn free_variables(target: &Target) -> Vec<Var> {
    let fixed: Vec<u32> = target.fixed.iter().map(Param::vr).collect();
    variables(target.description)
        .into_iter()
        .filter(|v| !fixed.contains(&v.vr))
        .collect()
}

impl Gen {
    fn vrs(&mut self, ty: BaseType) -> Vec<u32> {
        let n = self.rng.below(4) + 1;
        (0..n)
            .map(|_| {
                if self.rng.chance(0.05) {
                    // Unknown, or of another type.
                    let any = self.rng.below(64) as u32;
                    return self.rng.pick(&[self.vars.len() as u32, u32::MAX, any]);
                }
                let of_type: Vec<u32> = self
                    .vars
                    .iter()
                    .filter(|v| v.ty == ty)
                    .map(|v| v.vr)
                    .collect();
                if of_type.is_empty() {
                    0
                } else {
                    self.rng.pick(&of_type)
                }
            })
            .collect()
    }

    fn var(&self, vr: u32) -> Option<&Var> {
        self.vars.iter().find(|v| v.vr == vr)
    }

    fn real_value(&mut self, vr: u32) -> f64 {
        let start = match self.var(vr).map(|v| (&v.start, v.causality)) {
            Some((Start::Real(s), _)) => *s,
            _ => 0.0,
        };
        match self.rng.below(10) {
            0 | 1 => self.rng.pick(&EXTREME_REALS),
            // Near the start value: what keeps a model running.
            2..=5 => {
                if start == 0.0 {
                    (self.rng.unit() - 0.5) * 0.4
                } else {
                    start * (0.5 + 1.5 * self.rng.unit())
                }
            }
            _ => start,
        }
    }

    fn op(&mut self, n_states: usize, n_bytes: usize) -> Op {
        let r = &mut self.rng;
        match r.below(100) {
            0..=2 => Op::SetupExperiment(
                r.chance(0.5).then(|| r.pick(&[1e-6, 0.0, -1.0, f64::NAN])),
                r.pick(&[0.0, 0.0, 0.0, 1.0, -5.0, f64::NAN, 1e300]),
                r.chance(0.5)
                    .then(|| r.pick(&[25.0, 0.0, -1.0, f64::INFINITY])),
            ),
            3..=5 => Op::Enter,
            6..=8 => Op::Exit,
            9 => Op::Terminate,
            10 => Op::Reset,
            11 => Op::SetDebugLogging(
                r.chance(0.5),
                if r.chance(0.5) {
                    vec![]
                } else {
                    vec![
                        r.pick(&["logStatusError", "logCalls", "noSuchCategory"])
                            .into(),
                    ]
                },
            ),
            12..=26 => {
                let ty = if r.chance(0.7) {
                    BaseType::Real
                } else {
                    r.pick(&[BaseType::Integer, BaseType::Boolean, BaseType::String])
                };
                Op::Get(ty, self.vrs(ty))
            }
            27..=46 => {
                let vrs = self.vrs(BaseType::Real);
                let values = vrs.iter().map(|&vr| self.real_value(vr)).collect();
                Op::SetReal(vrs, values)
            }
            47..=50 => {
                let vrs = self.vrs(BaseType::Integer);
                let values = vrs
                    .iter()
                    .map(
                        |&vr| match (self.rng.chance(0.5), self.var(vr).map(|v| &v.start)) {
                            (true, Some(Start::Int(s))) => *s,
                            _ => self.rng.pick(&EXTREME_INTS),
                        },
                    )
                    .collect();
                Op::SetInteger(vrs, values)
            }
            51..=52 => {
                let vrs = self.vrs(BaseType::Boolean);
                let values = vrs.iter().map(|_| self.rng.chance(0.5)).collect();
                Op::SetBoolean(vrs, values)
            }
            53 => {
                let vrs = self.vrs(BaseType::String);
                let values = vrs
                    .iter()
                    .map(
                        |&vr| match (self.rng.chance(0.5), self.var(vr).map(|v| &v.start)) {
                            (true, Some(Start::Text(s))) => s.clone(),
                            _ => self
                                .rng
                                .pick(&["", "no/such/file.json", "/dev/zero", "/", "ü\u{7f}"])
                                .into(),
                        },
                    )
                    .collect();
                Op::SetString(vrs, values)
            }
            54..=79 => {
                let h = match r.below(12) {
                    0 => r.pick(&[0.0, -1e-3, f64::NAN, f64::INFINITY, 5e-324]),
                    1 => r.pick(&[1e-9, 3.3e-7, 1e300, 1e7]),
                    2 => r.pick(&[0.0123, 0.05, 7e-4]),
                    _ => 1e-3,
                };
                let dt = if r.chance(0.05) {
                    r.pick(&[1.0, -1e-3, f64::NAN, 1e-12])
                } else {
                    0.0
                };
                Op::DoStep(dt, h)
            }
            80..=83 => Op::GetState,
            84 => Op::UpdateState(r.below(n_states.max(1))),
            85..=87 => Op::SetState(r.below(n_states.max(1))),
            88 => Op::FreeState(r.below(n_states.max(1))),
            89..=91 => Op::Serialize(r.below(n_states.max(1))),
            92..=94 => Op::Deserialize(r.below(n_bytes.max(1))),
            95..=97 => Op::LastSuccessfulTime,
            _ => Op::Unsupported,
        }
    }
}

/// The state machine state recorded in serialized FMU state bytes (the payload's first byte,
/// postcard's index of [`InstanceState`]), with the header layout of
/// [`crate::slave::fmu_state`].
fn state_in(bytes: &[u8]) -> InstanceState {
    let text = |at: usize| usize::from(u16::from_le_bytes([bytes[at], bytes[at + 1]]));
    let guid_at = 12 + 2 + text(12);
    let payload = guid_at + 2 + text(guid_at) + 8 + 4;
    InstanceState::ALL[usize::from(bytes[payload])]
}

/// One live instance, called through raw function pointers.
struct Raw<'l> {
    f: &'l Functions,
    c: fmi2Component,
    env: Box<LogEnv>,
    _callbacks: Box<fmi2CallbackFunctions>,
    /// FMU states this instance made (NULL once freed).
    states: Vec<fmi2FMUstate>,
    /// The state machine state each of `states` was taken in.
    state_of: Vec<InstanceState>,
    /// Serialized states (and corrupted ones).
    bytes: Vec<Vec<u8>>,
    /// The FMU's time as the reference model tracks it.
    time: f64,
    times: Vec<f64>,
}

impl<'l> Raw<'l> {
    fn new(lib: &'l Library, target: &Target, name: &str) -> Raw<'l> {
        let env = LogEnv::new();
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: Some(fmi2rs_import_logger),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*env as *const LogEnv as *mut c_void,
        });
        let name_c = CString::new(name).expect("no NUL");
        let guid = CString::new(target.description.guid.as_str()).expect("no NUL");
        let uri = target
            .resource_uri
            .map(|u| CString::new(u).expect("no NUL"));
        let f = lib.functions();
        // SAFETY: NUL-terminated strings that outlive the call; the callbacks and the logger
        // environment are boxed in the returned value, which frees the instance before them.
        let c = unsafe {
            (f.instantiate)(
                name_c.as_ptr(),
                fmi2Type::fmi2CoSimulation,
                guid.as_ptr(),
                uri.as_ref().map_or(std::ptr::null(), |u| u.as_ptr()),
                &*callbacks,
                0,
                0,
            )
        };
        assert!(!c.is_null(), "fmi2Instantiate returned NULL");
        Raw {
            f,
            c,
            env,
            _callbacks: callbacks,
            states: Vec::new(),
            state_of: Vec::new(),
            bytes: Vec::new(),
            time: 0.0,
            times: Vec::new(),
        }
    }

    /// The whole instance as bytes (`None` in Fatal, where FMU state calls are refused).
    fn snapshot(&self) -> Option<Vec<u8>> {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: a live instance; the state made here is freed before returning.
        unsafe {
            if (self.f.get_fmu_state)(self.c, &mut s) != STATUS_OK {
                return None;
            }
            let bytes = self.serialize(s);
            (self.f.free_fmu_state)(self.c, &mut s);
            bytes
        }
    }

    /// # Safety
    /// `s` a live state of this instance.
    unsafe fn serialize(&self, s: fmi2FMUstate) -> Option<Vec<u8>> {
        let mut size = 0usize;
        // SAFETY: per contract; `size` and the buffer are valid.
        unsafe {
            if (self.f.serialized_fmu_state_size)(self.c, s, &mut size) != STATUS_OK {
                return None;
            }
            let mut bytes = vec![0u8; size];
            if (self.f.serialize_fmu_state)(self.c, s, bytes.as_mut_ptr().cast(), size) != STATUS_OK
            {
                return None;
            }
            Some(bytes)
        }
    }

    /// # Safety
    /// Only the FMI contract's: every pointer passed is valid for the call.
    unsafe fn deserialize(&self, bytes: &[u8]) -> (i32, fmi2FMUstate) {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: `bytes` valid for its length; `s` a valid out-pointer.
        let code = unsafe {
            (self.f.de_serialize_fmu_state)(self.c, bytes.as_ptr().cast(), bytes.len(), &mut s)
        };
        (code, s)
    }

    /// Run `op`; return its status and what it read (as bits, for the replay comparison).
    fn run(&mut self, op: &Op) -> (i32, Vec<u64>) {
        let f = self.f;
        let c = self.c;
        let mut read = Vec::new();
        // SAFETY: every pointer passed is valid for its call: slices of the right length,
        // NUL-terminated strings kept alive across the call, states this instance made and
        // has not freed (freed ones are skipped).
        let code = unsafe {
            match op {
                Op::SetupExperiment(tol, start, stop) => (f.setup_experiment)(
                    c,
                    i32::from(tol.is_some()),
                    tol.unwrap_or(0.0),
                    *start,
                    i32::from(stop.is_some()),
                    stop.unwrap_or(0.0),
                ),
                Op::Enter => (f.enter_initialization_mode)(c),
                Op::Exit => (f.exit_initialization_mode)(c),
                Op::Terminate => (f.terminate)(c),
                Op::Reset => (f.reset)(c),
                Op::SetDebugLogging(on, cats) => {
                    let cs: Vec<CString> = cats
                        .iter()
                        .map(|s| CString::new(s.as_str()).unwrap())
                        .collect();
                    let ps: Vec<*const c_char> = cs.iter().map(|s| s.as_ptr()).collect();
                    (f.set_debug_logging)(c, i32::from(*on), ps.len(), ps.as_ptr())
                }
                Op::Get(ty, vrs) => match ty {
                    BaseType::Real => {
                        let mut v = vec![0.0; vrs.len()];
                        let code = (f.get_real)(c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr());
                        read = v.iter().map(|x| x.to_bits()).collect();
                        code
                    }
                    BaseType::Integer => {
                        let mut v = vec![0; vrs.len()];
                        let code = (f.get_integer)(c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr());
                        read = v.iter().map(|&x| x as u64).collect();
                        code
                    }
                    BaseType::Boolean => {
                        let mut v = vec![0; vrs.len()];
                        let code = (f.get_boolean)(c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr());
                        read = v.iter().map(|&x| x as u64).collect();
                        code
                    }
                    BaseType::String => {
                        let mut v: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
                        let code = (f.get_string)(c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr());
                        if code <= STATUS_WARNING {
                            for p in &v {
                                assert!(!p.is_null(), "fmi2GetString returned NULL");
                                let s = CStr::from_ptr(*p).to_bytes();
                                read.push(s.len() as u64);
                                read.extend(s.iter().map(|&b| u64::from(b)));
                            }
                        }
                        code
                    }
                },
                Op::SetReal(vrs, v) => (f.set_real)(c, vrs.as_ptr(), vrs.len(), v.as_ptr()),
                Op::SetInteger(vrs, v) => (f.set_integer)(c, vrs.as_ptr(), vrs.len(), v.as_ptr()),
                Op::SetBoolean(vrs, v) => {
                    let v: Vec<fmi2Boolean> = v.iter().map(|&b| i32::from(b)).collect();
                    (f.set_boolean)(c, vrs.as_ptr(), vrs.len(), v.as_ptr())
                }
                Op::SetString(vrs, v) => {
                    let cs: Vec<CString> = v
                        .iter()
                        .map(|s| CString::new(s.as_str()).unwrap())
                        .collect();
                    let ps: Vec<fmi2String> = cs.iter().map(|s| s.as_ptr()).collect();
                    (f.set_string)(c, vrs.as_ptr(), vrs.len(), ps.as_ptr())
                }
                Op::DoStep(dt, h) => (f.do_step)(c, self.time + dt, *h, 1),
                Op::GetState => {
                    let mut s: fmi2FMUstate = std::ptr::null_mut();
                    let code = (f.get_fmu_state)(c, &mut s);
                    if code == STATUS_OK {
                        self.states.push(s);
                    }
                    code
                }
                Op::UpdateState(i) => match self.states.get_mut(*i) {
                    Some(s) if !s.is_null() => (f.get_fmu_state)(c, s),
                    _ => return (-1, read),
                },
                Op::SetState(i) => match self.states.get(*i) {
                    Some(s) if !s.is_null() => (f.set_fmu_state)(c, *s),
                    _ => return (-1, read),
                },
                Op::FreeState(i) => match self.states.get_mut(*i) {
                    Some(s) if !s.is_null() => (f.free_fmu_state)(c, s),
                    _ => return (-1, read),
                },
                Op::Serialize(i) => match self.states.get(*i) {
                    Some(s) if !s.is_null() => match self.serialize(*s) {
                        Some(b) => {
                            read = b.iter().map(|&x| u64::from(x)).collect();
                            self.bytes.push(b);
                            STATUS_OK
                        }
                        None => STATUS_ERROR,
                    },
                    _ => return (-1, read),
                },
                Op::Deserialize(i) => match self.bytes.get(*i) {
                    Some(b) => {
                        let (code, s) = self.deserialize(b);
                        if code == STATUS_OK {
                            self.states.push(s);
                        }
                        code
                    }
                    None => return (-1, read),
                },
                Op::LastSuccessfulTime => {
                    let mut t = 0.0;
                    let code =
                        (f.get_real_status)(c, fmi2StatusKind::fmi2LastSuccessfulTime, &mut t);
                    read.push(t.to_bits());
                    code
                }
                Op::Unsupported => (f.get_directional_derivative)(
                    c,
                    std::ptr::null(),
                    0,
                    std::ptr::null(),
                    0,
                    std::ptr::null(),
                    std::ptr::null_mut(),
                ),
            }
        };
        (code, read)
    }
}

impl Drop for Raw<'_> {
    fn drop(&mut self) {
        // SAFETY: states this instance made and has not freed; then the instance itself.
        unsafe {
            for s in &mut self.states {
                if !s.is_null() {
                    (self.f.free_fmu_state)(self.c, s);
                }
            }
            (self.f.free_instance)(self.c);
        }
    }
}

/// The reference model's view of one instance.
struct Checked<'l> {
    raw: Raw<'l>,
    fixed: Vec<Op>,
    state: InstanceState,
    outputs: Vec<u32>,
    trace: Vec<(i32, Vec<u64>)>,
}

impl<'l> Checked<'l> {
    fn new(lib: &'l Library, target: &Target, name: &str) -> Checked<'l> {
        let outputs = variables(target.description)
            .iter()
            .filter(|v| v.causality == Causality::Output && v.ty == BaseType::Real)
            .map(|v| v.vr)
            .collect();
        let mut c = Checked {
            raw: Raw::new(lib, target, name),
            fixed: target.fixed.iter().map(Param::op).collect(),
            state: InstanceState::Instantiated,
            outputs,
            trace: Vec::new(),
        };
        c.apply_fixed();
        c
    }

    /// Set the fixed parameters (in Instantiated: after creation and every reset).
    fn apply_fixed(&mut self) {
        for op in &self.fixed {
            let (code, _) = self.raw.run(op);
            assert!(
                code <= STATUS_WARNING,
                "fixed parameter {op:?}: status {code}"
            );
        }
    }

    /// Run `op` and check the contract; `ctx` names the run in a failure.
    fn step(&mut self, op: &Op, report: &mut Report, ctx: &dyn Fn() -> String) {
        let before = self.raw.snapshot();
        self.raw.env.clear();
        let (code, read) = self.raw.run(op);
        if code == -1 {
            return; // refers to a state or bytes that do not exist: not called
        }
        report.calls += 1;
        let fail =
            |why: String| -> ! { panic!("{why}\n  call {op:?} -> status {code}\n  {}", ctx()) };
        let logged = self.raw.env.error();
        if code == STATUS_FATAL || !(STATUS_OK..=STATUS_FATAL).contains(&code) {
            fail(format!(
                "status {code} (fmi2Fatal is the panic guard's); log: {logged:?}"
            ));
        }
        let after = self.raw.snapshot();
        let actual = after.as_deref().map(state_in);
        if code == STATUS_ERROR && logged.is_none() {
            fail("fmi2Error without an error message to the logger".into());
        }
        let allowed = self.state.allows(op.call());
        if !allowed {
            report.refused += 1;
            if code != STATUS_ERROR {
                fail(format!(
                    "allowed in state {} against the state table",
                    self.state
                ));
            }
            if before != after {
                fail(format!(
                    "a refused call in state {} changed the instance",
                    self.state
                ));
            }
            let msg = logged.unwrap_or_default();
            if !msg.contains(op.function()) {
                fail(format!("the refusal does not name the function: {msg:?}"));
            }
            self.trace.push((code, read));
            return;
        }
        let expected = match code {
            STATUS_OK | STATUS_WARNING => match op {
                Op::Enter => InstanceState::InitializationMode,
                Op::Exit => InstanceState::StepComplete,
                Op::Terminate => InstanceState::Terminated,
                Op::Reset => InstanceState::Instantiated,
                Op::SetState(i) => self.raw.state_of[*i],
                _ => self.state,
            },
            STATUS_DISCARD if matches!(op, Op::DoStep(..)) => InstanceState::StepFailed,
            STATUS_DISCARD => InstanceState::Error,
            // Refused for its arguments: nothing changed. (A get may have computed and cached
            // a tentative result before it met the bad value reference: not a change of state.)
            _ if actual == Some(self.state) && (before == after || matches!(op, Op::Get(..))) => {
                self.state
            }
            _ => InstanceState::Error,
        };
        if code >= STATUS_DISCARD {
            report.failed += 1;
        }
        if let Some(actual) = actual
            && actual != expected
        {
            fail(format!(
                "left the instance in {actual}, status implies {expected} (was {}); log: \
                 {logged:?}",
                self.state
            ));
        }
        // Bookkeeping of the reference model.
        match (op, code) {
            (Op::GetState, STATUS_OK) => {
                self.raw.state_of.push(self.state);
                self.raw.times.push(self.raw.time);
            }
            (Op::UpdateState(i), STATUS_OK) => {
                self.raw.state_of[*i] = self.state;
                self.raw.times[*i] = self.raw.time;
            }
            (Op::FreeState(i), STATUS_OK) => self.raw.states[*i] = std::ptr::null_mut(),
            (Op::SetState(i), STATUS_OK) => self.raw.time = self.raw.times[*i],
            (Op::Deserialize(i), STATUS_OK) => {
                let b = &self.raw.bytes[*i];
                self.raw.state_of.push(state_in(b));
                // Its time: the f64 after the state's index.
                let at = b.len() - payload_len(b);
                let t = f64::from_le_bytes(b[at + 1..at + 9].try_into().unwrap());
                self.raw.times.push(t);
            }
            (Op::SetupExperiment(_, start, _), STATUS_OK) => self.raw.time = *start,
            (Op::Reset, _) => self.raw.time = 0.0,
            (Op::DoStep(dt, h), STATUS_OK | STATUS_WARNING) => {
                self.raw.time = (self.raw.time + dt) + h
            }
            _ => {}
        }
        if let Op::Get(BaseType::Real, vrs) = op
            && code <= STATUS_WARNING
            && matches!(
                expected,
                InstanceState::StepComplete | InstanceState::StepFailed | InstanceState::Terminated
            )
        {
            for (vr, bits) in vrs.iter().zip(&read) {
                if self.outputs.contains(vr) && !f64::from_bits(*bits).is_finite() {
                    fail(format!(
                        "output {vr} = {} after initialization",
                        f64::from_bits(*bits)
                    ));
                }
            }
        }
        self.state = expected;
        self.trace.push((code, read));
        if matches!(op, Op::Reset) {
            self.apply_fixed();
        }
    }
}

fn payload_len(bytes: &[u8]) -> usize {
    let text = |at: usize| usize::from(u16::from_le_bytes([bytes[at], bytes[at + 1]]));
    let guid_at = 12 + 2 + text(12);
    let len_at = guid_at + 2 + text(guid_at);
    u64::from_le_bytes(bytes[len_at..len_at + 8].try_into().unwrap()) as usize
}

/// `sequences` random sequences of `calls` calls each, from `seed` (see the module
/// documentation for what is checked). Panics on the first break of the contract.
pub fn call_sequences(target: &Target, seed: u64, sequences: usize, calls: usize) -> Report {
    let lib = Library::load(target.library).expect("the FMU binary loads");
    let mut report = Report::default();
    for k in 0..sequences {
        let seq_seed = seed.wrapping_add(k as u64);
        let mut gen_a = Gen {
            vars: free_variables(target),
            rng: Rng(seq_seed),
        };
        let mut gen_b = Gen {
            vars: free_variables(target),
            rng: Rng(!seq_seed),
        };
        let ctx = || format!("seed {seed}, sequence {k} (sequence seed {seq_seed})");
        let mut a = Checked::new(&lib, target, "a");
        let mut b = Checked::new(&lib, target, "b");
        let mut ops = Vec::with_capacity(calls);
        for _ in 0..calls {
            let op = gen_a.op(a.raw.states.len(), a.raw.bytes.len());
            a.step(&op, &mut report, &ctx);
            ops.push(op);
            let op_b = gen_b.op(b.raw.states.len(), b.raw.bytes.len());
            b.step(&op_b, &mut report, &ctx);
        }
        drop(b);
        // Alone, on a fresh instance: the same statuses and values.
        let mut alone = Checked::new(&lib, target, "a");
        for op in &ops {
            alone.step(op, &mut report, &ctx);
        }
        if alone.trace != a.trace {
            let at = alone
                .trace
                .iter()
                .zip(&a.trace)
                .position(|(x, y)| x != y)
                .unwrap_or(alone.trace.len().min(a.trace.len()));
            panic!(
                "{}: interleaved with a second instance, call {at} ({:?}) gave {:?}; alone {:?}",
                ctx(),
                ops.get(at),
                a.trace.get(at),
                alone.trace.get(at)
            );
        }
    }
    report
}

/// An action of the sampling cycle.
#[derive(Debug, Clone)]
enum Cycle {
    Set(Vec<u32>, Vec<f64>),
    Get,
    Step(f64),
}

/// Run `actions` on `inst` from its tracked time; the trace of statuses and output bits.
fn run_cycle(inst: &mut Raw, actions: &[Cycle], outputs: &[u32]) -> Vec<(i32, Vec<u64>)> {
    actions
        .iter()
        .map(|a| match a {
            Cycle::Set(vrs, v) => inst.run(&Op::SetReal(vrs.clone(), v.clone())),
            Cycle::Get => inst.run(&Op::Get(BaseType::Real, outputs.to_vec())),
            Cycle::Step(h) => {
                let r = inst.run(&Op::DoStep(0.0, *h));
                if r.0 <= STATUS_WARNING {
                    inst.time += h;
                }
                r
            }
        })
        .collect()
}

/// `trials` times: initialize an instance, run a random sampling cycle (set inputs, get
/// outputs, step, in random order and counts), take an FMU state at a random point, run on;
/// then restore it in memory, and through bytes into a second instance, and run the same
/// actions: the traces must be bit-identical. `setup` sets parameters in Instantiated.
pub fn state_round_trips(target: &Target, seed: u64, trials: usize, setup: &[Param]) -> Report {
    let lib = Library::load(target.library).expect("the FMU binary loads");
    let vars = variables(target.description);
    let inputs: Vec<u32> = vars
        .iter()
        .filter(|v| v.causality == Causality::Input && v.ty == BaseType::Real)
        .map(|v| v.vr)
        .collect();
    let outputs: Vec<u32> = vars
        .iter()
        .filter(|v| v.causality == Causality::Output && v.ty == BaseType::Real)
        .map(|v| v.vr)
        .collect();
    let mut report = Report::default();
    let mut rng = Rng(seed);
    let init = |inst: &mut Raw| {
        for p in setup {
            assert!(inst.run(&p.op()).0 <= STATUS_WARNING, "setup {p:?}");
        }
        for op in [Op::SetupExperiment(None, 0.0, None), Op::Enter, Op::Exit] {
            assert!(inst.run(&op).0 <= STATUS_WARNING, "{op:?}");
        }
        inst.time = 0.0;
    };
    for trial in 0..trials {
        let mut actions = Vec::new();
        for _ in 0..rng.below(60) + 20 {
            actions.push(match rng.below(5) {
                0 | 1 => {
                    let n = rng.below(inputs.len()) + 1;
                    let vrs: Vec<u32> = (0..n).map(|_| rng.pick(&inputs)).collect();
                    let v = vrs.iter().map(|_| (rng.unit() - 0.5) * 0.4).collect();
                    Cycle::Set(vrs, v)
                }
                2 | 3 => Cycle::Get,
                _ => Cycle::Step(rng.pick(&[1e-3, 1e-3, 5e-4, 2e-3, 1.7e-3])),
            });
        }
        let at = rng.below(actions.len());
        let mut a = Raw::new(&lib, target, "a");
        init(&mut a);
        let head = run_cycle(&mut a, &actions[..at], &outputs);
        let saved = a.run(&Op::GetState);
        assert_eq!(saved.0, STATUS_OK, "trial {trial}: fmi2GetFMUstate");
        let s = a.states[0];
        // SAFETY: `s` is a live state of `a`.
        let bytes = unsafe { a.serialize(s) }.expect("serializes");
        let time_at = a.time;
        let tail = run_cycle(&mut a, &actions[at..], &outputs);
        report.calls += head.len() + 2 * tail.len() + 2;

        a.run(&Op::SetState(0));
        a.time = time_at;
        let again = run_cycle(&mut a, &actions[at..], &outputs);
        let mut b = Raw::new(&lib, target, "b");
        init(&mut b);
        // SAFETY: `bytes` is valid for its length.
        let (code, s_b) = unsafe { b.deserialize(&bytes) };
        assert_eq!(code, STATUS_OK, "trial {trial}: fmi2DeSerializeFMUstate");
        b.states.push(s_b);
        assert_eq!(b.run(&Op::SetState(0)).0, STATUS_OK);
        b.time = time_at;
        let through_bytes = run_cycle(&mut b, &actions[at..], &outputs);
        report.calls += through_bytes.len() + 2;
        report.round_trips += 2;
        let ctx = format!(
            "seed {seed}, trial {trial}: state taken after {:?} (action {at} of {:?})",
            at.checked_sub(1).map(|i| &actions[i]),
            actions
        );
        for (how, got) in [("in memory", &again), ("through bytes", &through_bytes)] {
            if let Some(i) = (0..tail.len()).find(|&i| got.get(i) != tail.get(i)) {
                panic!(
                    "restored {how}, action {} ({:?}) gave {:?}, the original run {:?}; {ctx}",
                    at + i,
                    actions[at + i],
                    got.get(i),
                    tail[i]
                );
            }
        }
    }
    report
}

/// `trials` corruptions of a state serialized after `setup`, initialization and a few steps:
/// every prefix shorter than the whole (sampled), single bit flips, a byte appended, random
/// bytes of random length, and the magic followed by random bytes. Each must be refused with
/// `fmi2Error`, logged, and leave the instance unchanged (in StepComplete, stepping on).
pub fn corrupted_states(target: &Target, seed: u64, trials: usize, setup: &[Param]) -> Report {
    let lib = Library::load(target.library).expect("the FMU binary loads");
    let mut inst = Raw::new(&lib, target, "corrupt");
    let init = [Op::SetupExperiment(None, 0.0, None), Op::Enter, Op::Exit];
    for op in setup.iter().map(Param::op).chain(init) {
        let op = &op;
        assert!(inst.run(op).0 <= STATUS_WARNING, "{op:?}");
    }
    for _ in 0..3 {
        assert!(inst.run(&Op::DoStep(0.0, 1e-3)).0 <= STATUS_WARNING);
        inst.time += 1e-3;
    }
    let valid = inst.snapshot().expect("serializes");
    let mut rng = Rng(seed);
    let mut report = Report::default();
    for trial in 0..trials {
        let mut b = valid.clone();
        let kind = trial % 5;
        match kind {
            0 => b.truncate(rng.below(valid.len())),
            1 => {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
            2 => b.push(rng.next() as u8),
            3 => {
                b = (0..rng.below(2 * valid.len()))
                    .map(|_| rng.next() as u8)
                    .collect()
            }
            _ => b[8..].iter_mut().for_each(|x| *x = rng.next() as u8),
        }
        let before = inst.snapshot();
        inst.env.clear();
        // SAFETY: `b` is valid for its length.
        let (code, s) = unsafe { inst.deserialize(&b) };
        report.calls += 1;
        if code != STATUS_ERROR {
            if !s.is_null() {
                inst.states.push(s);
            }
            panic!(
                "seed {seed}, trial {trial} (corruption {kind}): {} bytes accepted with status \
                 {code}",
                b.len()
            );
        }
        assert!(inst.env.error().is_some(), "refused without a message");
        assert_eq!(
            inst.snapshot(),
            before,
            "a refused state changed the instance"
        );
        report.corrupted_refused += 1;
    }
    assert!(
        inst.run(&Op::DoStep(0.0, 1e-3)).0 <= STATUS_WARNING,
        "steps on"
    );
    report
}

//! One FMU instance: the state machine around a [`Model`], in Rust types. The C ABI layer
//! ([`super::abi`]) converts pointers to slices and calls these methods. The one `unsafe` block
//! skips a second lookup of setters [`Instance::set_real`] and its siblings have just checked.

use super::describe::ModelMeta;
use super::dispatch::{Dispatch, TypedDispatch};
use super::fmu_state::{self, STATE_TAG, SavedState};
use super::logger::{Context, Environment, Experiment, Logger, Severity};
use super::state::{Call, InstanceState};
use super::variable::{Access, SetPhase, Variable};
use super::{Model, ModelError};
use crate::model_description::BaseType;
use std::ffi::CString;
use std::path::PathBuf;

/// Marks a live instance allocation, to catch foreign or freed pointers early.
pub const INSTANCE_TAG: u64 = 0x464d_4932_5253_494e;

/// How a call failed: a [`FailureDetail`] behind one pointer, so that a [`CallResult`] is
/// two words and comes back in registers on the path every successful call takes (the
/// allocation happens only when a call fails).
#[derive(Debug, Clone, PartialEq)]
pub struct Failure(Box<FailureDetail>);

/// What a [`Failure`] says (reached through it by `Deref`).
#[derive(Debug, Clone, PartialEq)]
pub struct FailureDetail {
    /// `fmi2Discard`, `fmi2Error` or `fmi2Fatal`.
    pub severity: Severity,
    /// What went wrong.
    pub message: String,
    /// `true`: the call was refused and changed nothing (wrong state, bad argument); `false`:
    /// the model failed and the instance changes state accordingly.
    pub rejected: bool,
}

impl std::ops::Deref for Failure {
    type Target = FailureDetail;

    fn deref(&self) -> &FailureDetail {
        &self.0
    }
}

impl Failure {
    /// A refused call: `fmi2Error`, nothing changed.
    #[cold]
    pub fn reject(message: impl Into<String>) -> Self {
        Failure(Box::new(FailureDetail {
            severity: Severity::Error,
            message: message.into(),
            rejected: true,
        }))
    }
}

impl From<ModelError> for Failure {
    #[cold]
    fn from(e: ModelError) -> Self {
        Failure(Box::new(FailureDetail {
            severity: e.severity,
            message: e.message,
            rejected: false,
        }))
    }
}

/// The outcome of a call: the worst severity of what it logged, or a failure.
pub type CallResult = Result<Severity, Failure>;

/// Relative tolerance when comparing the master's communication point with the FMU's time
/// (masters compute `k*h` or accumulate `t += h`; both drift by rounding only).
const TIME_TOLERANCE: f64 = 1e-9;

/// `"{function}: {n_vr} value references but {room}{n_values} values"`.
#[cold]
#[inline(never)]
fn count_mismatch(function: &str, n_vr: usize, n_values: usize, room: &str) -> Failure {
    Failure::reject(format!(
        "{function}: {n_vr} value references but {room}{n_values} values"
    ))
}

#[cold]
fn wrong_reference<M>(
    function: &str,
    vr: u32,
    ty: BaseType,
    found: Option<&Variable<M>>,
) -> Failure {
    match found {
        None => Failure::reject(format!("{function}: unknown value reference {vr}")),
        Some(v) => Failure::reject(format!(
            "{function}: value reference {vr} is {} of type {:?}, not {ty:?}",
            v.name,
            v.access.base_type()
        )),
    }
}

/// `0 < x < ∞` (NaN fails) on the bits: the positive finite non-zero doubles are exactly the
/// bit patterns `1 ..= f64::MAX.to_bits()`. One subtraction and one comparison; written as
/// two float comparisons, LLVM makes a longer bit-class test of it.
#[inline]
fn positive_finite(x: f64) -> bool {
    x.to_bits().wrapping_sub(1) < f64::MAX.to_bits()
}

/// Which setters `state` allows.
#[inline]
fn set_phase_of(state: InstanceState) -> SetPhase {
    match state {
        InstanceState::Instantiated => SetPhase::Instantiated,
        InstanceState::InitializationMode => SetPhase::Initialization,
        _ => SetPhase::Stepping,
    }
}

/// Whether `fmi2DoStep(t, h)` may go ahead at the FMU's time `time`: `h` finite and > 0, `t`
/// finite, and `|t − time|` not beyond [`TIME_TOLERANCE`] relative to `max(|t|, |time|, 1)`.
#[inline]
fn step_accepted(t: f64, h: f64, time: f64) -> bool {
    let h_ok = positive_finite(h);
    // Fast accept, what every step of a master on its grid takes: `|t − time| ≤ tolerance`
    // implies both finite (otherwise the difference is ±inf or NaN) and, as the scale is at
    // least 1 and rounding is monotonic, `≤ tolerance · scale`. Saves the scale computation.
    if h_ok && (t - time).abs() <= TIME_TOLERANCE {
        return true;
    }
    // The full rule. (Written as a rejection: with a NaN or infinite `time` the difference
    // compares false, and such a step has always been accepted.)
    let t_ok = t.abs() < f64::INFINITY;
    let scale = t.abs().max(time.abs()).max(1.0);
    let rejected = !(h_ok && t_ok) || (t - time).abs() > TIME_TOLERANCE * scale;
    !rejected
}

/// An FMU instance.
pub struct Instance<M: Model> {
    tag: u64,
    meta: &'static ModelMeta<M>,
    /// Logger, experiment and resources: what a [`Context`] borrows.
    env: Environment,
    state: InstanceState,
    time: f64,
    model: M,
    strings: Vec<CString>,
}

impl<M: Model> Instance<M> {
    /// A new instance holding the model's start values, in state Instantiated.
    pub fn new(meta: &'static ModelMeta<M>, logger: Logger, resources: Option<PathBuf>) -> Self {
        Instance {
            tag: INSTANCE_TAG,
            meta,
            model: M::new(resources.as_deref()),
            env: Environment {
                logger,
                experiment: Experiment::default(),
                resources,
            },
            state: InstanceState::Instantiated,
            time: 0.0,
            strings: Vec::new(),
        }
    }

    /// Whether this allocation still carries the live-instance tag.
    pub fn is_live(&self) -> bool {
        self.tag == INSTANCE_TAG
    }

    /// Clear the tag before the allocation is freed.
    pub fn retire(&mut self) {
        self.tag = 0;
    }

    /// The logger (for the ABI layer's trace and failure messages).
    pub fn logger(&self) -> &Logger {
        &self.env.logger
    }

    /// The logger, mutably (for `fmi2SetDebugLogging`).
    pub fn logger_mut(&mut self) -> &mut Logger {
        &mut self.env.logger
    }

    /// The current state.
    pub fn state(&self) -> InstanceState {
        self.state
    }

    /// The FMU's current time.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The model (read-only, e.g. for tests).
    pub fn model(&self) -> &M {
        &self.model
    }

    /// Move to the state a failure implies (refused calls change nothing).
    pub fn apply_failure(&mut self, f: &Failure, call: Call) {
        if f.rejected {
            return;
        }
        self.state = match f.severity {
            Severity::Fatal => InstanceState::Fatal,
            Severity::Error => InstanceState::Error,
            Severity::Discard if call == Call::DoStep => InstanceState::StepFailed,
            Severity::Discard => InstanceState::Error,
            Severity::Ok | Severity::Warning => self.state,
        };
    }

    /// Enter the Fatal state (after a caught panic).
    pub fn set_fatal(&mut self) {
        self.state = InstanceState::Fatal;
    }

    /// Refuse `call` unless the state table allows it.
    #[inline]
    pub fn check(&self, call: Call, function: &str) -> Result<(), Failure> {
        if self.state.allows(call) {
            Ok(())
        } else {
            Err(self.not_allowed(function))
        }
    }

    /// Why [`Self::check`] refused (out of line: the check inlines into every call).
    #[cold]
    #[inline(never)]
    fn not_allowed(&self, function: &str) -> Failure {
        Failure::reject(format!("{function} is not allowed in state {}", self.state))
    }

    fn run_model<R>(
        &mut self,
        f: impl FnOnce(&mut M, &Context) -> Result<R, ModelError>,
    ) -> Result<(R, Severity), Failure> {
        let ctx = Context::new(&self.env, self.time);
        let r = f(&mut self.model, &ctx)?;
        Ok((r, ctx.worst()))
    }

    /// `fmi2SetupExperiment`.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> CallResult {
        self.check(Call::SetupExperiment, "fmi2SetupExperiment")?;
        if !start_time.is_finite() {
            return Err(Failure::reject(format!(
                "fmi2SetupExperiment: startTime = {start_time} is not finite"
            )));
        }
        if let Some(stop) = stop_time
            && (stop.is_nan() || stop < start_time)
        {
            return Err(Failure::reject(format!(
                "fmi2SetupExperiment: stopTime = {stop} is before startTime = {start_time}"
            )));
        }
        self.env.experiment = Experiment {
            tolerance,
            start_time,
            stop_time,
        };
        self.time = start_time;
        Ok(Severity::Ok)
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> CallResult {
        self.check(Call::EnterInitializationMode, "fmi2EnterInitializationMode")?;
        let ((), worst) = self.run_model(|m, ctx| m.enter_initialization_mode(ctx))?;
        self.state = InstanceState::InitializationMode;
        Ok(worst)
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> CallResult {
        self.check(Call::ExitInitializationMode, "fmi2ExitInitializationMode")?;
        let ((), worst) = self.run_model(|m, ctx| m.exit_initialization_mode(ctx))?;
        self.state = InstanceState::StepComplete;
        self.env.logger.log_in(
            Severity::Ok,
            "logEvents",
            &format!("initialized at t = {}", self.time),
        );
        Ok(worst)
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> CallResult {
        self.check(Call::Terminate, "fmi2Terminate")?;
        let ((), worst) = self.run_model(|m, ctx| m.terminate(ctx))?;
        self.state = InstanceState::Terminated;
        Ok(worst)
    }

    /// `fmi2Reset`: back to Instantiated with the start values (allowed in every state).
    pub fn reset(&mut self) -> CallResult {
        self.model = M::new(self.env.resources.as_deref());
        self.state = InstanceState::Instantiated;
        self.time = 0.0;
        self.env.experiment = Experiment::default();
        self.env.logger.log_in(Severity::Ok, "logEvents", "reset");
        Ok(Severity::Ok)
    }

    /// The variable behind `vr`, checked to be of type `ty`. Inlined into the get/set loops
    /// (it runs for every value of every call); the messages are built out of line.
    #[inline]
    fn variable(&self, vr: u32, ty: BaseType, function: &str) -> Result<&Variable<M>, Failure> {
        match self.meta.variables.get(vr as usize) {
            Some(v) if v.access.base_type() == ty => Ok(v),
            found => Err(wrong_reference(function, vr, ty, found)),
        }
    }

    #[inline]
    fn prepare_get(&mut self, function: &str, n_vr: usize, n_values: usize) -> CallResult {
        self.check(Call::Get, function)?;
        if n_vr != n_values {
            return Err(count_mismatch(function, n_vr, n_values, "room for "));
        }
        if matches!(
            self.state,
            InstanceState::InitializationMode | InstanceState::StepComplete
        ) {
            let ((), worst) = self.run_model(|m, ctx| m.update_outputs(ctx))?;
            return Ok(worst);
        }
        Ok(Severity::Ok)
    }

    /// Read `vrs` into `values` through the getters of one base type. Generic over the
    /// numeric types: `fmi2GetReal`, `fmi2GetInteger` and `fmi2GetBoolean` differ only in it.
    #[inline]
    fn get_values<T: 'static>(
        &mut self,
        function: &'static str,
        ty: BaseType,
        table: impl Fn(&'static Dispatch<M>) -> &'static TypedDispatch<M, T>,
        vrs: &[u32],
        values: &mut [T],
    ) -> CallResult {
        let worst = self.prepare_get(function, vrs.len(), values.len())?;
        let table = table(&self.meta.dispatch);
        for (vr, out) in vrs.iter().zip(values.iter_mut()) {
            match table.getter(*vr) {
                Some(get) => *out = get(&self.model),
                None => return Err(self.refused_reference(function, *vr, ty)),
            }
        }
        Ok(worst)
    }

    /// `fmi2GetReal`.
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> CallResult {
        self.get_values("fmi2GetReal", BaseType::Real, |d| &d.real, vrs, values)
    }

    /// `fmi2GetInteger`.
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> CallResult {
        self.get_values(
            "fmi2GetInteger",
            BaseType::Integer,
            |d| &d.integer,
            vrs,
            values,
        )
    }

    /// `fmi2GetBoolean`.
    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> CallResult {
        self.get_values(
            "fmi2GetBoolean",
            BaseType::Boolean,
            |d| &d.boolean,
            vrs,
            values,
        )
    }

    /// Why the dispatch tables refused `vr`: unknown, of another type, or not settable now.
    #[cold]
    #[inline(never)]
    fn refused_reference(&self, function: &str, vr: u32, ty: BaseType) -> Failure {
        match self.variable(vr, ty, function) {
            Err(f) => f,
            Ok(v) => Failure::reject(format!(
                "{function}: {} ({:?} {:?}) may not be set in state {}",
                v.name, v.causality, v.variability, self.state
            )),
        }
    }

    /// `fmi2GetString`: the returned strings stay valid until the next `fmi2GetString`.
    pub fn get_string(&mut self, vrs: &[u32]) -> Result<(Severity, &[CString]), Failure> {
        let worst = self.prepare_get("fmi2GetString", vrs.len(), vrs.len())?;
        let mut strings = Vec::with_capacity(vrs.len());
        for vr in vrs {
            match &self
                .variable(*vr, BaseType::String, "fmi2GetString")?
                .access
            {
                Access::String(get, _) => {
                    strings.push(super::logger::to_cstring(&get(&self.model)))
                }
                _ => unreachable!("type checked by variable()"),
            }
        }
        self.strings = strings;
        Ok((worst, &self.strings))
    }

    /// Check every value reference before setting any, so a refused call changes nothing
    /// (the string path; the numeric types go through [`Self::set_values`]).
    fn check_settable(
        &self,
        function: &str,
        vrs: &[u32],
        n_values: usize,
        ty: BaseType,
    ) -> Result<(), Failure> {
        self.check_set_call(function, vrs.len(), n_values)?;
        let phase = set_phase_of(self.state);
        for vr in vrs {
            let v = self.variable(*vr, ty, function)?;
            if !v.settable(phase) {
                return Err(self.refused_reference(function, *vr, ty));
            }
        }
        Ok(())
    }

    #[inline]
    fn check_set_call(&self, function: &str, n_vr: usize, n_values: usize) -> Result<(), Failure> {
        self.check(Call::Set, function)?;
        if n_vr != n_values {
            return Err(count_mismatch(function, n_vr, n_values, ""));
        }
        Ok(())
    }

    /// Set `vrs` to `values` through the setters of one base type allowed in the current
    /// phase. Every value reference is checked before any is set, so a refused call changes
    /// nothing. A value `suspicious` flags (a non-finite Real) is stored and logged as a
    /// warning: the model reports it when it uses it.
    #[inline]
    fn set_values<T: Copy + std::fmt::Display + 'static>(
        &mut self,
        function: &'static str,
        ty: BaseType,
        table: impl Fn(&'static Dispatch<M>) -> &'static TypedDispatch<M, T>,
        vrs: &[u32],
        values: &[T],
        suspicious: impl Fn(T) -> bool,
    ) -> CallResult {
        self.check_set_call(function, vrs.len(), values.len())?;
        let setters = table(&self.meta.dispatch).setters_in(self.state);
        if let Some(vr) = vrs
            .iter()
            .find(|vr| !matches!(setters.get(**vr as usize), Some(Some(_))))
        {
            return Err(self.refused_reference(function, *vr, ty));
        }
        let mut worst = Severity::Ok;
        for (vr, value) in vrs.iter().zip(values) {
            if suspicious(*value) {
                worst = Severity::Warning;
                self.warn_value(function, *vr, value);
            }
            // SAFETY: the search above found every `vr` in bounds of `setters` with a setter
            // there; `setters` is a `'static` table nothing can change in between. (Looking
            // again would cost a bounds check and a `None` test per value, on every step.)
            let set = unsafe {
                setters
                    .get_unchecked(*vr as usize)
                    .as_ref()
                    .unwrap_unchecked()
            };
            set(&mut self.model, *value);
        }
        Ok(worst)
    }

    #[cold]
    #[inline(never)]
    fn warn_value(&self, function: &str, vr: u32, value: &dyn std::fmt::Display) {
        let name = &self.meta.variables[vr as usize].name;
        self.env.logger.log(
            Severity::Warning,
            &format!("{function}: {name} = {value} is not finite"),
        );
    }

    /// `fmi2SetReal`. A non-finite value is stored (the model reports it when it uses it) and
    /// logged as a warning.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> CallResult {
        self.set_values(
            "fmi2SetReal",
            BaseType::Real,
            |d| &d.real,
            vrs,
            values,
            |v| !v.is_finite(),
        )
    }

    /// `fmi2SetInteger`.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> CallResult {
        self.set_values(
            "fmi2SetInteger",
            BaseType::Integer,
            |d| &d.integer,
            vrs,
            values,
            |_| false,
        )
    }

    /// `fmi2SetBoolean`.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> CallResult {
        self.set_values(
            "fmi2SetBoolean",
            BaseType::Boolean,
            |d| &d.boolean,
            vrs,
            values,
            |_| false,
        )
    }

    /// `fmi2SetString`.
    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> CallResult {
        self.check_settable("fmi2SetString", vrs, values.len(), BaseType::String)?;
        for (vr, value) in vrs.iter().zip(values) {
            if let Access::String(_, Some(set)) = &self.meta.variables[*vr as usize].access {
                set(&mut self.model, value);
            }
        }
        Ok(Severity::Ok)
    }

    /// `fmi2DoStep` from `t` by `h`. Always inlined into the exported function (its one
    /// caller), so the result does not go through memory.
    #[inline(always)]
    pub fn do_step(&mut self, t: f64, h: f64) -> CallResult {
        self.check(Call::DoStep, "fmi2DoStep")?;
        if !step_accepted(t, h, self.time) {
            return Err(self.refused_step(t, h));
        }
        let ((), worst) = self.run_model(|m, ctx| m.do_step(t, h, ctx))?;
        self.time = t + h;
        Ok(worst)
    }

    /// Why [`Self::do_step`] refused `(t, h)`.
    #[cold]
    #[inline(never)]
    fn refused_step(&self, t: f64, h: f64) -> Failure {
        if !(h > 0.0 && h < f64::INFINITY) {
            Failure::reject(format!(
                "fmi2DoStep: communicationStepSize = {h} must be finite and > 0"
            ))
        } else if !t.is_finite() {
            Failure::reject(format!(
                "fmi2DoStep: currentCommunicationPoint = {t} is not finite"
            ))
        } else {
            Failure::reject(format!(
                "fmi2DoStep: currentCommunicationPoint = {t} differs from the FMU's time {} \
                 (restore an FMU state to step from another time)",
                self.time
            ))
        }
    }

    /// `fmi2GetRealStatus(fmi2LastSuccessfulTime)`.
    pub fn last_successful_time(&self) -> Result<f64, Failure> {
        self.check(Call::GetStatus, "fmi2GetRealStatus")?;
        Ok(self.time)
    }

    /// `fmi2GetFMUstate`.
    pub fn save_state(&self) -> Result<SavedState<M>, Failure> {
        self.check(Call::FmuState, "fmi2GetFMUstate")?;
        Ok(SavedState {
            tag: STATE_TAG,
            state: self.state,
            time: self.time,
            experiment: self.env.experiment,
            model: self.model.clone(),
        })
    }

    /// `fmi2SetFMUstate`.
    pub fn restore_state(&mut self, s: &SavedState<M>) -> CallResult {
        self.check(Call::FmuState, "fmi2SetFMUstate")?;
        check_restorable(s, "fmi2SetFMUstate")?;
        self.state = s.state;
        self.time = s.time;
        self.env.experiment = s.experiment;
        self.model = s.model.clone();
        Ok(Severity::Ok)
    }

    /// `fmi2SerializeFMUstate`'s bytes for a saved state.
    pub fn serialize_state(&self, s: &SavedState<M>) -> Result<Vec<u8>, Failure> {
        self.check(Call::FmuState, "fmi2SerializeFMUstate")?;
        fmu_state::serialize(s, M::MODEL_IDENTIFIER, self.meta.guid())
            .map_err(|e| Failure::reject(format!("fmi2SerializeFMUstate: {e}")))
    }

    /// `fmi2DeSerializeFMUstate`.
    pub fn deserialize_state(&self, bytes: &[u8]) -> Result<SavedState<M>, Failure> {
        self.check(Call::FmuState, "fmi2DeSerializeFMUstate")?;
        let s = fmu_state::deserialize(bytes, M::MODEL_IDENTIFIER, self.meta.guid())
            .map_err(|e| Failure::reject(format!("fmi2DeSerializeFMUstate: {e}")))?;
        check_restorable(&s, "fmi2DeSerializeFMUstate")?;
        Ok(s)
    }
}

/// Refuse a saved state that the instance could not have been in: a non-finite time, or (past
/// initialization) a model [`Model::check_restored`] rejects.
fn check_restorable<M: Model>(s: &SavedState<M>, function: &str) -> Result<(), Failure> {
    if !s.time.is_finite() {
        return Err(Failure::reject(format!(
            "{function}: the state's time {} is not finite",
            s.time
        )));
    }
    if matches!(
        s.state,
        InstanceState::StepComplete | InstanceState::StepFailed | InstanceState::Terminated
    ) {
        s.model.check_restored().map_err(|e| {
            Failure::reject(format!("{function}: the state is invalid: {}", e.message))
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{InstanceState, TIME_TOLERANCE, positive_finite, set_phase_of, step_accepted};

    /// The rule as it was written before the fast accept: the reference for the tests.
    fn reference_rule(t: f64, h: f64, time: f64) -> bool {
        let h_ok = h > 0.0 && h < f64::INFINITY;
        let t_ok = t.abs() < f64::INFINITY;
        let scale = t.abs().max(time.abs()).max(1.0);
        !(!(h_ok && t_ok) || (t - time).abs() > TIME_TOLERANCE * scale)
    }

    #[test]
    fn the_time_check_keeps_its_accept_and_reject_rule() {
        let specials = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            25.0,
            1e-300,
            f64::MIN_POSITIVE,
            f64::EPSILON,
            1e6,
            1e300,
            f64::MAX,
            -f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        let mut times: Vec<f64> = specials.to_vec();
        // Drifted times around a few communication points: within and beyond the tolerance,
        // on both sides, absolute (|t| < 1) and relative (|t| > 1).
        for base in [0.0, 0.003, 0.7, 1.0, 3.0, 24.999, 1e4] {
            let scale = f64::max(base, 1.0);
            for k in [0.0, 0.5, 0.999, 1.0, 1.001, 2.0, 1e3] {
                let d = k * TIME_TOLERANCE * scale;
                times.extend([base + d, base - d, -base + d, -base - d]);
            }
            times.extend([base.next_up(), base.next_down(), 3.0 * base - 2.0 * base]);
        }
        let steps = [
            0.001,
            0.5,
            1.0,
            0.0,
            -0.0,
            -1.0,
            1e-300,
            f64::MAX,
            f64::INFINITY,
            f64::NAN,
        ];
        let mut accepted = 0;
        for &t in &times {
            for &time in &times {
                for &h in &steps {
                    let want = reference_rule(t, h, time);
                    assert_eq!(
                        step_accepted(t, h, time),
                        want,
                        "t = {t:e}, h = {h:e}, time = {time:e}"
                    );
                    accepted += usize::from(want);
                }
            }
        }
        assert!(accepted > 0);
    }

    #[test]
    fn the_bit_test_matches_the_float_test() {
        let mut xs = vec![
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            f64::from_bits(1),
            -f64::from_bits(1),
            f64::MAX,
            -f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
            f64::from_bits(0x7ff0_0000_0000_0001),
            f64::from_bits(u64::MAX),
            1.0,
            -1.0,
            0.001,
        ];
        xs.extend(xs.clone().iter().map(|x| x.next_up()));
        xs.extend(xs.clone().iter().map(|x| x.next_down()));
        for x in xs {
            assert_eq!(positive_finite(x), x > 0.0 && x < f64::INFINITY, "{x:e}");
        }
    }

    #[test]
    fn the_set_phase_index_is_the_state_capped_at_two() {
        // `TypedDispatch::setters_in` indexes the phase tables by `min(state, 2)`.
        for s in InstanceState::ALL {
            assert_eq!(set_phase_of(s) as usize, (s as usize).min(2), "{s}");
        }
    }

    #[test]
    fn the_time_check_edge_cases() {
        // On the grid, drifted by rounding, and drifted within the tolerance: accepted.
        assert!(step_accepted(0.004, 0.001, 0.003 + 0.001));
        assert!(step_accepted(1.0, 0.001, 1.0 + 0.5 * TIME_TOLERANCE));
        assert!(step_accepted(
            1e4,
            0.001,
            1e4 * (1.0 + 0.5 * TIME_TOLERANCE)
        ));
        // Beyond it, absolute below 1 and relative above: refused.
        assert!(!step_accepted(0.5, 0.001, 0.5 + 2.0 * TIME_TOLERANCE));
        assert!(!step_accepted(
            1e4,
            0.001,
            1e4 * (1.0 + 2.0 * TIME_TOLERANCE)
        ));
        // Non-finite or non-positive arguments: refused.
        for t in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(!step_accepted(t, 0.001, 0.0));
            assert!(!step_accepted(t, 0.001, t));
        }
        for h in [0.0, -0.001, f64::NAN, f64::INFINITY] {
            assert!(!step_accepted(0.0, h, 0.0));
        }
        // A NaN or infinite FMU time compares false against any finite `t`: the old rule
        // accepted such a step, and so does the new one.
        assert!(step_accepted(1.0, 0.001, f64::NAN));
        assert!(step_accepted(1.0, 0.001, f64::INFINITY));
    }
}

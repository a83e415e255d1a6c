//! In-process slaves for tests and examples: a [`Slave`] whose behaviour is given by closures.
//!
//! A [`MockSlave`] holds Real, Integer and Boolean variables by value reference (= declaration
//! index per type), computes its outputs from its values with an `outputs` closure whenever they
//! are read (direct feedthrough as declared), advances with a `step` closure, records every call
//! in a shared [`CallLog`], and can be told to fail a given call.

use std::cell::RefCell;
use std::rc::Rc;

use fmi2::model_description::{BaseType, Causality, Initial, Variability};

use crate::slave::{
    FailStatus, Slave, SlaveDescription, SlaveError, SlaveResult, Value, VariableInfo,
};

/// Calls made to mock slaves, shared between them to check the order across slaves.
pub type CallLog = Rc<RefCell<Vec<String>>>;

/// The Real values of a mock slave, indexed by value reference (= order of declaration among
/// the Real variables).
pub type Reals = [f64];

type OutputsFn = Box<dyn FnMut(&mut Reals)>;
type StepFn = Box<dyn FnMut(&mut Reals, f64, f64)>;

/// A configurable in-process slave.
pub struct MockSlave {
    name: String,
    info: SlaveDescription,
    reals: Vec<f64>,
    integers: Vec<i32>,
    booleans: Vec<bool>,
    strings: Vec<String>,
    outputs: OutputsFn,
    step: StepFn,
    log: CallLog,
    fail: Option<(&'static str, f64)>,
    time: f64,
    saved: Vec<(Vec<f64>, f64)>,
    /// The values at build time, restored by `reset`.
    initial: (Vec<f64>, Vec<i32>, Vec<bool>, Vec<String>),
}

/// Builds a [`MockSlave`].
pub struct MockBuilder {
    name: String,
    info: SlaveDescription,
    reals: Vec<f64>,
    integers: Vec<i32>,
    booleans: Vec<bool>,
    strings: Vec<String>,
    pending_deps: Vec<(usize, Option<Vec<String>>)>,
}

impl MockBuilder {
    fn add(
        &mut self,
        name: &str,
        value: Value,
        causality: Causality,
        deps: Option<Option<&[&str]>>,
    ) {
        let (base_type, vr) = match &value {
            Value::Real(v) => {
                self.reals.push(*v);
                (BaseType::Real, self.reals.len() - 1)
            }
            Value::Integer(v) => {
                self.integers.push(*v);
                (BaseType::Integer, self.integers.len() - 1)
            }
            Value::Boolean(v) => {
                self.booleans.push(*v);
                (BaseType::Boolean, self.booleans.len() - 1)
            }
            Value::String(v) => {
                self.strings.push(v.clone());
                (BaseType::String, self.strings.len() - 1)
            }
        };
        let (variability, initial, start) = match causality {
            Causality::Input => (Variability::Continuous, None, Some(value)),
            Causality::Parameter => (Variability::Fixed, Some(Initial::Exact), Some(value)),
            _ => (Variability::Continuous, Some(Initial::Calculated), None),
        };
        self.info.variables.push(VariableInfo {
            name: name.to_owned(),
            value_reference: vr as u32,
            base_type,
            causality,
            variability,
            initial,
            start,
            dependencies: None,
            unit: None,
            description: None,
        });
        if let Some(deps) = deps {
            self.pending_deps.push((
                self.info.variables.len() - 1,
                deps.map(|d| d.iter().map(|s| s.to_string()).collect()),
            ));
        }
    }

    /// A Real input with start value `start`.
    pub fn input(mut self, name: &str, start: f64) -> Self {
        self.add(name, Value::Real(start), Causality::Input, None);
        self
    }

    /// A Real output. `depends_on`: `None` = may depend on every input (dependencies absent),
    /// `Some(&[])` = no direct feedthrough, `Some(&["u"])` = depends directly on input `u`.
    pub fn output(mut self, name: &str, depends_on: Option<&[&str]>) -> Self {
        self.add(name, Value::Real(0.0), Causality::Output, Some(depends_on));
        self
    }

    /// A parameter of any type with start value `start`.
    pub fn parameter(mut self, name: &str, start: Value) -> Self {
        self.add(name, start, Causality::Parameter, None);
        self
    }

    /// An output of any type (no direct feedthrough).
    pub fn typed_output(mut self, name: &str, value: Value) -> Self {
        self.add(name, value, Causality::Output, Some(Some(&[])));
        self
    }

    /// An input of any type.
    pub fn typed_input(mut self, name: &str, start: Value) -> Self {
        self.add(name, start, Causality::Input, None);
        self
    }

    /// Finish with the two behaviours: `outputs` recomputes outputs from the Real values (called
    /// before every get), `step(values, t, h)` advances over [t, t+h].
    pub fn build(
        mut self,
        log: &CallLog,
        outputs: impl FnMut(&mut Reals) + 'static,
        step: impl FnMut(&mut Reals, f64, f64) + 'static,
    ) -> MockSlave {
        for (i, deps) in std::mem::take(&mut self.pending_deps) {
            self.info.variables[i].dependencies = deps.map(|names| {
                names
                    .iter()
                    .map(|n| {
                        self.info
                            .index_of(n)
                            .unwrap_or_else(|| panic!("mock dependency {n:?} is not declared"))
                    })
                    .collect()
            });
        }
        let initial = (
            self.reals.clone(),
            self.integers.clone(),
            self.booleans.clone(),
            self.strings.clone(),
        );
        MockSlave {
            initial,
            name: self.name,
            info: self.info,
            reals: self.reals,
            integers: self.integers,
            booleans: self.booleans,
            strings: self.strings,
            outputs: Box::new(outputs),
            step: Box::new(step),
            log: log.clone(),
            fail: None,
            time: 0.0,
            saved: Vec::new(),
        }
    }
}

impl MockSlave {
    /// Start building a mock of model `name`.
    pub fn builder(name: &str) -> MockBuilder {
        MockBuilder {
            name: name.to_owned(),
            info: SlaveDescription {
                model_name: name.to_owned(),
                ..Default::default()
            },
            reals: Vec::new(),
            integers: Vec::new(),
            booleans: Vec::new(),
            strings: Vec::new(),
            pending_deps: Vec::new(),
        }
    }

    /// Make `function` (e.g. `"fmi2DoStep"`) fail with `fmi2Error` once the slave's time has
    /// reached `at_time`.
    pub fn fail_at(mut self, function: &'static str, at_time: f64) -> Self {
        self.fail = Some((function, at_time));
        self
    }

    fn check(&mut self, function: &'static str, detail: String) -> SlaveResult {
        self.log
            .borrow_mut()
            .push(format!("{}:{function}{detail}", self.name));
        match self.fail {
            Some((f, t)) if f == function && self.time >= t - 1e-12 => Err(SlaveError {
                function,
                status: FailStatus::Error,
                message: format!("injected failure at t = {}", self.time),
                log: vec![format!("[{}] error: mock failure", self.name)],
            }),
            _ => Ok(()),
        }
    }

    fn names(&self, ty: BaseType, vrs: &[u32]) -> String {
        let names: Vec<&str> = vrs
            .iter()
            .map(|&vr| {
                self.info
                    .variables
                    .iter()
                    .find(|v| v.base_type == ty && v.value_reference == vr)
                    .map_or("?", |v| v.name.as_str())
            })
            .collect();
        format!("({})", names.join(","))
    }
}

fn out_of_range(function: &'static str) -> SlaveError {
    SlaveError::new(function, FailStatus::Error, "value reference out of range")
}

impl Slave for MockSlave {
    fn description(&self) -> &SlaveDescription {
        &self.info
    }

    fn setup_experiment(
        &mut self,
        start: f64,
        _stop: Option<f64>,
        _tol: Option<f64>,
    ) -> SlaveResult {
        self.time = start;
        self.check("fmi2SetupExperiment", String::new())
    }

    fn enter_initialization_mode(&mut self) -> SlaveResult {
        self.check("fmi2EnterInitializationMode", String::new())
    }

    fn exit_initialization_mode(&mut self) -> SlaveResult {
        self.check("fmi2ExitInitializationMode", String::new())
    }

    fn do_step(&mut self, t: f64, h: f64) -> SlaveResult {
        self.check("fmi2DoStep", format!("({t:?},{h:?})"))?;
        (self.step)(&mut self.reals, t, h);
        self.time = t + h;
        Ok(())
    }

    fn terminate(&mut self) -> SlaveResult {
        self.check("fmi2Terminate", String::new())
    }

    /// Restores the values the slave was built with (state captured by the closures is not
    /// reset).
    fn reset(&mut self) -> SlaveResult {
        self.check("fmi2Reset", String::new())?;
        self.reals.clone_from(&self.initial.0);
        self.integers.clone_from(&self.initial.1);
        self.booleans.clone_from(&self.initial.2);
        self.strings.clone_from(&self.initial.3);
        self.time = 0.0;
        Ok(())
    }

    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> SlaveResult {
        let detail = self.names(BaseType::Real, vrs);
        self.check("fmi2GetReal", detail)?;
        (self.outputs)(&mut self.reals);
        for (v, &vr) in values.iter_mut().zip(vrs) {
            *v = *self
                .reals
                .get(vr as usize)
                .ok_or_else(|| out_of_range("fmi2GetReal"))?;
        }
        Ok(())
    }

    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> SlaveResult {
        self.check("fmi2GetInteger", self.names(BaseType::Integer, vrs))?;
        for (v, &vr) in values.iter_mut().zip(vrs) {
            *v = *self
                .integers
                .get(vr as usize)
                .ok_or_else(|| out_of_range("fmi2GetInteger"))?;
        }
        Ok(())
    }

    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> SlaveResult {
        self.check("fmi2GetBoolean", self.names(BaseType::Boolean, vrs))?;
        for (v, &vr) in values.iter_mut().zip(vrs) {
            *v = *self
                .booleans
                .get(vr as usize)
                .ok_or_else(|| out_of_range("fmi2GetBoolean"))?;
        }
        Ok(())
    }

    fn get_string(&mut self, vrs: &[u32], values: &mut [String]) -> SlaveResult {
        self.check("fmi2GetString", self.names(BaseType::String, vrs))?;
        for (v, &vr) in values.iter_mut().zip(vrs) {
            v.clone_from(
                self.strings
                    .get(vr as usize)
                    .ok_or_else(|| out_of_range("fmi2GetString"))?,
            );
        }
        Ok(())
    }

    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult {
        self.check("fmi2SetReal", self.names(BaseType::Real, vrs))?;
        for (&v, &vr) in values.iter().zip(vrs) {
            *self
                .reals
                .get_mut(vr as usize)
                .ok_or_else(|| out_of_range("fmi2SetReal"))? = v;
        }
        Ok(())
    }

    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult {
        self.check("fmi2SetInteger", self.names(BaseType::Integer, vrs))?;
        for (&v, &vr) in values.iter().zip(vrs) {
            *self
                .integers
                .get_mut(vr as usize)
                .ok_or_else(|| out_of_range("fmi2SetInteger"))? = v;
        }
        Ok(())
    }

    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult {
        self.check("fmi2SetBoolean", self.names(BaseType::Boolean, vrs))?;
        for (&v, &vr) in values.iter().zip(vrs) {
            *self
                .booleans
                .get_mut(vr as usize)
                .ok_or_else(|| out_of_range("fmi2SetBoolean"))? = v;
        }
        Ok(())
    }

    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult {
        self.check("fmi2SetString", self.names(BaseType::String, vrs))?;
        for (&v, &vr) in values.iter().zip(vrs) {
            *self
                .strings
                .get_mut(vr as usize)
                .ok_or_else(|| out_of_range("fmi2SetString"))? = v.to_owned();
        }
        Ok(())
    }

    fn save_state(&mut self) -> SlaveResult<usize> {
        self.saved.push((self.reals.clone(), self.time));
        Ok(self.saved.len() - 1)
    }

    fn restore_state(&mut self, state: usize) -> SlaveResult {
        let (r, t) = self.saved.get(state).cloned().ok_or_else(|| {
            SlaveError::new("fmi2SetFMUstate", FailStatus::Error, "no such state")
        })?;
        self.reals = r;
        self.time = t;
        Ok(())
    }
}

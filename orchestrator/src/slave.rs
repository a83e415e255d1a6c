//! The abstract co-simulation slave the master algorithm drives.
//!
//! Like libcosim's `slave` interface, [`Slave`] is the only thing the [`algorithm`](crate::master)
//! talks to: batches of values by value reference, the initialization calls, `do_step`, and
//! FMU-state save/restore. The FMU importer implements it in
//! [`fmu_slave`](crate::fmu_slave); unit tests implement it with in-process mock slaves.
//!
//! A slave describes its variables once, as a [`SlaveDescription`] (names, value references, types,
//! causalities, start values and the direct-feedthrough dependencies of its outputs). The master
//! resolves every name to a value reference before the first step, so the stepping loop makes no
//! name lookups.

use std::fmt;

use fmi2::model_description::{
    BaseType, Causality, DefaultExperiment, Initial, ModelDescription, Variability, VariableType,
    read::effective_initial,
};

/// A value of one of the four FMI 2.0 base types.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `fmi2Real`.
    Real(f64),
    /// `fmi2Integer` (also enumerations).
    Integer(i32),
    /// `fmi2Boolean`.
    Boolean(bool),
    /// `fmi2String`.
    String(String),
}

impl Value {
    /// The base type of this value.
    pub fn base_type(&self) -> BaseType {
        match self {
            Value::Real(_) => BaseType::Real,
            Value::Integer(_) => BaseType::Integer,
            Value::Boolean(_) => BaseType::Boolean,
            Value::String(_) => BaseType::String,
        }
    }

    /// Parse `text` as a value of base type `ty`: Real as a floating-point number, Integer as a
    /// 32-bit integer, Boolean as `true` or `false`, String verbatim.
    pub fn parse(ty: BaseType, text: &str) -> Result<Value, String> {
        let t = text.trim();
        match ty {
            BaseType::Real => t
                .parse::<f64>()
                .map(Value::Real)
                .map_err(|_| format!("{text:?} is not a Real (floating-point number)")),
            BaseType::Integer => t
                .parse::<i32>()
                .map(Value::Integer)
                .map_err(|_| format!("{text:?} is not an Integer (32-bit whole number)")),
            BaseType::Boolean => match t {
                "true" => Ok(Value::Boolean(true)),
                "false" => Ok(Value::Boolean(false)),
                _ => Err(format!("{text:?} is not a Boolean (write true or false)")),
            },
            BaseType::String => Ok(Value::String(text.to_owned())),
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Real(v) => write!(f, "{v:?}"),
            Value::Integer(v) => write!(f, "{v}"),
            Value::Boolean(v) => write!(f, "{v}"),
            Value::String(v) => write!(f, "{v:?}"),
        }
    }
}

/// Name of a base type as written in `modelDescription.xml`.
pub fn base_type_name(ty: BaseType) -> &'static str {
    match ty {
        BaseType::Real => "Real",
        BaseType::Integer => "Integer",
        BaseType::Boolean => "Boolean",
        BaseType::String => "String",
    }
}

/// Name of a causality as written in `modelDescription.xml`.
pub fn causality_name(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
        Causality::Independent => "independent",
    }
}

/// One variable of a slave, as the master needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct VariableInfo {
    /// Variable name, unique within the slave.
    pub name: String,
    /// Value reference (unique per base type).
    pub value_reference: u32,
    /// Base type through which it is read and written.
    pub base_type: BaseType,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// Effective `initial` (explicit or the FMI default), `None` where undefined (inputs).
    pub initial: Option<Initial>,
    /// Declared start value, if any.
    pub start: Option<Value>,
    /// For outputs: the inputs this output depends on directly, as indices into
    /// [`SlaveDescription::variables`]. `None` means "may depend on every input" (attribute absent, or
    /// the output is not listed in `ModelStructure`); `Some(vec![])` means no direct feedthrough.
    pub dependencies: Option<Vec<usize>>,
    /// Unit, if declared (Real only).
    pub unit: Option<String>,
    /// Description, if any.
    pub description: Option<String>,
}

impl VariableInfo {
    /// Whether the master may set this variable before initialization (a start value or a
    /// parameter override): inputs, and non-constant variables with `initial` exact or approx.
    pub fn settable_before_init(&self) -> bool {
        if self.causality == Causality::Input {
            return true;
        }
        self.variability != Variability::Constant
            && matches!(self.initial, Some(Initial::Exact | Initial::Approx))
            && self.causality != Causality::Independent
    }
}

/// What the master knows about a slave's model: its name, variables and default experiment.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SlaveDescription {
    /// Model name (`modelName`).
    pub model_name: String,
    /// Variables in `ModelVariables` order.
    pub variables: Vec<VariableInfo>,
    /// The model's `DefaultExperiment`, if any.
    pub default_experiment: Option<DefaultExperiment>,
}

impl SlaveDescription {
    /// The index into [`variables`](Self::variables) of the variable named `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.variables.iter().position(|v| v.name == name)
    }

    /// The variable named `name`.
    pub fn variable(&self, name: &str) -> Option<&VariableInfo> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// Indices of the variables with causality input, in declaration order.
    pub fn inputs(&self) -> impl Iterator<Item = usize> + '_ {
        self.variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality == Causality::Input)
            .map(|(i, _)| i)
    }

    /// The inputs that output `output` (an index into `variables`) depends on directly: its
    /// declared dependencies that are inputs, or every input if none are declared.
    pub fn feedthrough_inputs(&self, output: usize) -> Vec<usize> {
        match &self.variables[output].dependencies {
            Some(deps) => deps
                .iter()
                .copied()
                .filter(|&d| {
                    self.variables
                        .get(d)
                        .is_some_and(|v| v.causality == Causality::Input)
                })
                .collect(),
            None => self.inputs().collect(),
        }
    }

    /// Build from a parsed `modelDescription.xml`. Output dependencies come from
    /// `ModelStructure/Outputs`, faithfully: an absent `dependencies` attribute (or an output not
    /// listed) means "depends on every input"; an empty one means "on none".
    pub fn from_description(md: &ModelDescription) -> SlaveDescription {
        let n = md.model_variables.len();
        let mut variables: Vec<VariableInfo> = md
            .model_variables
            .iter()
            .map(|v| {
                let (start, unit) = match &v.kind {
                    VariableType::Real { start, unit, .. } => {
                        (start.map(Value::Real), unit.clone())
                    }
                    VariableType::Integer { start, .. }
                    | VariableType::Enumeration { start, .. } => (start.map(Value::Integer), None),
                    VariableType::Boolean { start, .. } => (start.map(Value::Boolean), None),
                    VariableType::String { start, .. } => (start.clone().map(Value::String), None),
                };
                VariableInfo {
                    name: v.name.clone(),
                    value_reference: v.value_reference,
                    base_type: v.kind.base_type(),
                    causality: v.causality,
                    variability: v.variability,
                    initial: effective_initial(v),
                    start,
                    dependencies: None,
                    unit,
                    description: v.description.clone(),
                }
            })
            .collect();
        for unknown in &md.model_structure.outputs {
            let Some(i) = unknown.index.checked_sub(1).filter(|&i| i < n) else {
                continue;
            };
            variables[i].dependencies = unknown.dependencies.as_ref().map(|deps| {
                deps.iter()
                    .filter_map(|&d| d.checked_sub(1).filter(|&d| d < n))
                    .collect()
            });
        }
        SlaveDescription {
            model_name: md.model_name.clone(),
            variables,
            default_experiment: md.default_experiment.clone(),
        }
    }
}

/// How an FMI call failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FailStatus {
    /// `fmi2Discard`.
    Discard,
    /// `fmi2Error`.
    Error,
    /// `fmi2Fatal`.
    Fatal,
    /// `fmi2Pending` or a status outside the enumeration.
    Other,
    /// The call was not made (unsupported, or refused by the importer).
    NotCalled,
}

impl fmt::Display for FailStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FailStatus::Discard => "fmi2Discard",
            FailStatus::Error => "fmi2Error",
            FailStatus::Fatal => "fmi2Fatal",
            FailStatus::Other => "invalid status",
            FailStatus::NotCalled => "not called",
        })
    }
}

/// A slave call that failed: which FMI function, with which status, what the importer adds, and
/// the FMU's most recent log lines. The master adds the component name and simulation time.
#[derive(Debug, Clone, PartialEq)]
pub struct SlaveError {
    /// The FMI function, e.g. `"fmi2DoStep"`.
    pub function: &'static str,
    /// What it returned.
    pub status: FailStatus,
    /// Extra explanation (may be empty).
    pub message: String,
    /// The FMU's last log lines, oldest first.
    pub log: Vec<String>,
}

impl SlaveError {
    /// An error of `function` with `status` and `message`, no log lines.
    pub fn new(function: &'static str, status: FailStatus, message: impl Into<String>) -> Self {
        SlaveError {
            function,
            status,
            message: message.into(),
            log: Vec::new(),
        }
    }
}

impl fmt::Display for SlaveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} returned {}", self.function, self.status)?;
        if !self.message.is_empty() {
            write!(f, ": {}", self.message)?;
        }
        if !self.log.is_empty() {
            write!(f, "\n  last log messages of the FMU:")?;
            for line in &self.log {
                write!(f, "\n    {line}")?;
            }
        }
        Ok(())
    }
}

impl std::error::Error for SlaveError {}

/// Result of a slave call.
pub type SlaveResult<T = ()> = Result<T, SlaveError>;

/// A co-simulation slave: one instantiated FMU, or an in-process stand-in.
///
/// Calls follow the FMI 2.0 co-simulation sequence: [`setup_experiment`](Self::setup_experiment),
/// sets of start values, [`enter_initialization_mode`](Self::enter_initialization_mode), sets and
/// gets, [`exit_initialization_mode`](Self::exit_initialization_mode), then gets, sets and
/// [`do_step`](Self::do_step) per communication step, and finally [`terminate`](Self::terminate).
/// `vrs` and the value slices always have equal lengths.
pub trait Slave {
    /// The model's variables (used once, to resolve names; never per step).
    fn description(&self) -> &SlaveDescription;

    /// `fmi2SetupExperiment`.
    fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> SlaveResult;
    /// `fmi2EnterInitializationMode`.
    fn enter_initialization_mode(&mut self) -> SlaveResult;
    /// `fmi2ExitInitializationMode`.
    fn exit_initialization_mode(&mut self) -> SlaveResult;
    /// `fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true)`.
    fn do_step(&mut self, t: f64, h: f64) -> SlaveResult;
    /// `fmi2Terminate`. The default does nothing.
    fn terminate(&mut self) -> SlaveResult {
        Ok(())
    }
    /// `fmi2Reset`: back to the Instantiated state with the start values restored, so the slave
    /// can run another experiment without being instantiated again. The default reports it
    /// unsupported.
    fn reset(&mut self) -> SlaveResult {
        Err(SlaveError::new(
            "fmi2Reset",
            FailStatus::NotCalled,
            "this slave cannot be reset",
        ))
    }

    /// `fmi2GetReal`.
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> SlaveResult;
    /// `fmi2GetInteger`.
    fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> SlaveResult;
    /// `fmi2GetBoolean`.
    fn get_boolean(&mut self, vrs: &[u32], values: &mut [bool]) -> SlaveResult;
    /// `fmi2GetString`.
    fn get_string(&mut self, vrs: &[u32], values: &mut [String]) -> SlaveResult;
    /// `fmi2SetReal`.
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult;
    /// `fmi2SetInteger`.
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult;
    /// `fmi2SetBoolean`.
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult;
    /// `fmi2SetString`.
    fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> SlaveResult;

    /// `fmi2GetFMUstate`: save the current state, returning a handle for
    /// [`restore_state`](Self::restore_state). The default reports it unsupported.
    fn save_state(&mut self) -> SlaveResult<usize> {
        Err(SlaveError::new(
            "fmi2GetFMUstate",
            FailStatus::NotCalled,
            "this slave cannot save its state",
        ))
    }
    /// `fmi2SetFMUstate` with a handle from [`save_state`](Self::save_state).
    fn restore_state(&mut self, _state: usize) -> SlaveResult {
        Err(SlaveError::new(
            "fmi2SetFMUstate",
            FailStatus::NotCalled,
            "this slave cannot restore a state",
        ))
    }
    /// `fmi2FreeFMUstate` of a handle from [`save_state`](Self::save_state).
    fn release_state(&mut self, _state: usize) -> SlaveResult {
        Ok(())
    }

    /// Set one value of any type (used for start values and overrides, not per step).
    fn set_value(&mut self, vr: u32, value: &Value) -> SlaveResult {
        match value {
            Value::Real(v) => self.set_real(&[vr], &[*v]),
            Value::Integer(v) => self.set_integer(&[vr], &[*v]),
            Value::Boolean(v) => self.set_boolean(&[vr], &[*v]),
            Value::String(v) => self.set_string(&[vr], &[v.as_str()]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_parse_by_declared_type() {
        assert_eq!(
            Value::parse(BaseType::Real, "1.2").unwrap(),
            Value::Real(1.2)
        );
        assert_eq!(
            Value::parse(BaseType::Real, " -3e-4 ").unwrap(),
            Value::Real(-3e-4)
        );
        assert_eq!(
            Value::parse(BaseType::Integer, "42").unwrap(),
            Value::Integer(42)
        );
        assert_eq!(
            Value::parse(BaseType::Boolean, "true").unwrap(),
            Value::Boolean(true)
        );
        assert_eq!(
            Value::parse(BaseType::Boolean, "false").unwrap(),
            Value::Boolean(false)
        );
        assert_eq!(
            Value::parse(BaseType::String, "seed42_network.json").unwrap(),
            Value::String("seed42_network.json".into())
        );
        assert_eq!(
            Value::parse(BaseType::String, "").unwrap(),
            Value::String(String::new())
        );
        let e = Value::parse(BaseType::Real, "fast").unwrap_err();
        assert!(e.contains("\"fast\"") && e.contains("Real"), "{e}");
        assert!(
            Value::parse(BaseType::Integer, "3.5")
                .unwrap_err()
                .contains("Integer")
        );
        assert!(Value::parse(BaseType::Integer, "99999999999").is_err());
        assert!(
            Value::parse(BaseType::Boolean, "1")
                .unwrap_err()
                .contains("true or false")
        );
        assert!(Value::parse(BaseType::Boolean, "yes").is_err());
    }

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{x}">
  <CoSimulation modelIdentifier="m"/>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="u1" valueReference="0" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="u2" valueReference="1" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y_all" valueReference="2" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="y_none" valueReference="3" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="y_u2" valueReference="0" causality="output"><Integer/></ScalarVariable>
    <ScalarVariable name="y_unlisted" valueReference="4" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="s" valueReference="0" causality="parameter" variability="tunable"><String start="a"/></ScalarVariable>
    <ScalarVariable name="x0" valueReference="5" causality="output" initial="exact"><Real start="1.5"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3"/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies="2"/>
      <Unknown index="9" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn model_info_keeps_dependencies_absent_versus_empty() {
        let md = fmi2::model_description::parse(XML).unwrap();
        let info = SlaveDescription::from_description(&md);
        let idx = |n: &str| info.index_of(n).unwrap();
        // absent → may depend on every input
        assert_eq!(info.variables[idx("y_all")].dependencies, None);
        assert_eq!(
            info.feedthrough_inputs(idx("y_all")),
            [idx("u1"), idx("u2")]
        );
        // empty → none
        assert_eq!(info.variables[idx("y_none")].dependencies, Some(vec![]));
        assert!(info.feedthrough_inputs(idx("y_none")).is_empty());
        // explicit (1-based index 2 = u2)
        assert_eq!(info.feedthrough_inputs(idx("y_u2")), [idx("u2")]);
        // not listed in Outputs → treated as depending on everything
        assert_eq!(info.feedthrough_inputs(idx("y_unlisted")).len(), 2);
        // types, start values and settability
        assert_eq!(info.variables[idx("y_u2")].base_type, BaseType::Integer);
        assert_eq!(info.variables[idx("k")].start, Some(Value::Boolean(true)));
        assert_eq!(
            info.variables[idx("s")].start,
            Some(Value::String("a".into()))
        );
        assert!(info.variables[idx("u1")].settable_before_init());
        assert!(info.variables[idx("k")].settable_before_init());
        assert!(info.variables[idx("x0")].settable_before_init());
        assert!(!info.variables[idx("y_all")].settable_before_init());
        assert_eq!(
            info.default_experiment.as_ref().and_then(|d| d.step_size),
            Some(0.01)
        );
    }
}
